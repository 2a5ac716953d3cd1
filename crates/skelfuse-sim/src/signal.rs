//! Numerical building blocks of the simulator: a zero-phase Gaussian
//! low-pass, natural cubic splines on a uniform grid (C2: continuous
//! acceleration, which the accelerometer model differentiates twice),
//! quintic blends, and small rotation helpers.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// The Gaussian kernel's standard deviation, seconds, whose response is
/// -3 dB at `cutoff_hz`: `H(f) = exp(-2 pi^2 sigma^2 f^2) = 1/sqrt 2`.
/// A Gaussian has no overshoot and no ringing, so a low-pass mocap
/// trajectory stays a plausible human motion.
pub fn gaussian_sigma_for_cutoff(cutoff_hz: f64) -> f64 {
    (std::f64::consts::LN_2 / 2.0).sqrt()
        / (std::f64::consts::PI * std::f64::consts::SQRT_2)
        / cutoff_hz
}

pub use skelfuse_core::signal::gaussian_smooth;

/// A natural cubic spline through values on a uniform grid `t0 + i * step`.
/// Outside the grid it is held at its end values (constant extrapolation,
/// zero slope): callers only evaluate inside, or want the motion frozen.
#[derive(Debug, Clone)]
pub struct Spline {
    t0: f64,
    step: f64,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    /// The spline through `y[i]` at `t0 + i * step` (natural: zero second
    /// derivative at both ends).
    pub fn new(t0: f64, step: f64, y: Vec<f64>) -> Self {
        let n = y.len();
        let mut m = vec![0.0; n];
        if n >= 3 {
            // Tridiagonal system (Thomas algorithm) for a uniform grid:
            // m[i-1] + 4 m[i] + m[i+1] = 6 (y[i-1] - 2 y[i] + y[i+1]) / h^2.
            let h2 = step * step;
            let mut c = vec![0.0; n];
            let mut d = vec![0.0; n];
            for i in 1..n - 1 {
                let rhs = 6.0 * (y[i - 1] - 2.0 * y[i] + y[i + 1]) / h2;
                let denom = 4.0 - c[i - 1];
                c[i] = 1.0 / denom;
                d[i] = (rhs - d[i - 1]) / denom;
            }
            for i in (1..n - 1).rev() {
                m[i] = d[i] - c[i] * m[i + 1];
            }
        }
        Spline { t0, step, y, m }
    }

    /// Number of knots.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether the spline has no knots.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// Time of the last knot (`t0` when there are fewer than two).
    pub fn end_time(&self) -> f64 {
        self.t0 + self.step * (self.y.len().saturating_sub(1)) as f64
    }

    /// The value at `t`, held at the end values outside the grid; 0 for an
    /// empty spline.
    pub fn eval(&self, t: f64) -> f64 {
        let n = self.y.len();
        match n {
            0 => return 0.0,
            1 => return self.y[0],
            _ => {}
        }
        let x = (t - self.t0) / self.step;
        if x <= 0.0 {
            return self.y[0];
        }
        if x >= (n - 1) as f64 {
            return self.y[n - 1];
        }
        let i = (x.floor() as usize).min(n - 2);
        let a = x - i as f64;
        let b = 1.0 - a;
        let h2 = self.step * self.step;
        b * self.y[i]
            + a * self.y[i + 1]
            + ((b * b * b - b) * self.m[i] + (a * a * a - a) * self.m[i + 1]) * h2 / 6.0
    }
}

/// Several splines sharing one grid, evaluated together.
#[derive(Debug, Clone)]
pub struct SplineSet {
    /// One spline per channel, all on the same grid.
    pub channels: Vec<Spline>,
}

impl SplineSet {
    /// `rows[i]` holds every channel's value at grid point i.
    pub fn from_rows(t0: f64, step: f64, rows: &[Vec<f64>]) -> Self {
        let width = rows.first().map_or(0, Vec::len);
        let channels = (0..width)
            .map(|c| Spline::new(t0, step, rows.iter().map(|r| r[c]).collect()))
            .collect();
        SplineSet { channels }
    }

    /// Every channel's value at `t` into `out` (as many as both have).
    pub fn eval_into(&self, t: f64, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(&self.channels) {
            *o = s.eval(t);
        }
    }
}

/// Quintic smoothstep 0→1 on [0, 1] (zero slope and curvature at both
/// ends: C2 blends).
pub fn smoothstep5(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// A C2 bump on [0, 1]: 0 with zero slope and curvature at both ends, 1 at
/// the middle.
pub fn bump(u: f64) -> f64 {
    if !(0.0..=1.0).contains(&u) {
        return 0.0;
    }
    64.0 * (u * (1.0 - u)).powi(3)
}

/// The quintic on [0, duration] that starts at (p0, v0, a0) and ends at
/// (p1, v1, a1) (position, velocity, acceleration), evaluated at `t`.
pub fn quintic_hermite(start: (f64, f64, f64), end: (f64, f64, f64), duration: f64, t: f64) -> f64 {
    let (p0, v0, a0) = start;
    let (p1, v1, a1) = end;
    let s = (t / duration).clamp(0.0, 1.0);
    let tt = duration;
    let (s2, s3) = (s * s, s * s * s);
    let (s4, s5) = (s3 * s, s3 * s2);
    let h0 = 1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5;
    let h1 = s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5;
    let h2 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5;
    let h3 = 0.5 * s3 - s4 + 0.5 * s5;
    let h4 = -4.0 * s3 + 7.0 * s4 - 3.0 * s5;
    let h5 = 10.0 * s3 - 15.0 * s4 + 6.0 * s5;
    h0 * p0 + h1 * v0 * tt + h2 * a0 * tt * tt + h3 * a1 * tt * tt + h4 * v1 * tt + h5 * p1
}

/// The rotation whose columns are the frame's x, y, z axes written in the
/// parent frame, built from an x axis and a hint for z (orthogonalised; y =
/// z × x). `None` when they are (nearly) parallel.
pub fn frame_from_xz(x: Vector3<f64>, z_hint: Vector3<f64>) -> Option<UnitQuaternion<f64>> {
    let x = x.try_normalize(1e-12)?;
    let z = (z_hint - x * x.dot(&z_hint)).try_normalize(1e-9)?;
    let y = z.cross(&x);
    let m = Matrix3::from_columns(&[x, y, z]);
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// A rotation of `angle` radians about the (unit) axis.
pub fn axis_angle(axis: Vector3<f64>, angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(axis.normalize() * angle)
}

/// The rotation about +y (the vertical of both the mocap world and the
/// camera) by `angle` radians.
pub fn yaw(angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(Vector3::y() * angle)
}

/// Heading angle of a horizontal direction: the rotation about +y that
/// carries +z onto it (`atan2(x, z)`).
pub fn heading_of(forward: Vector3<f64>) -> f64 {
    forward.x.atan2(forward.z)
}

/// Slerp that always takes the short way.
pub fn slerp(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>, w: f64) -> UnitQuaternion<f64> {
    if w <= 0.0 {
        return *a;
    }
    if w >= 1.0 {
        return *b;
    }
    let b = if a.coords.dot(&b.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-b.into_inner())
    } else {
        *b
    };
    a.try_slerp(&b, w, 1e-12).unwrap_or(b)
}

/// The quaternion (as four numbers) on the side of `previous`, for channel
/// continuity.
pub fn continuous(q: &UnitQuaternion<f64>, previous: Option<[f64; 4]>) -> [f64; 4] {
    let c = [q.w, q.i, q.j, q.k];
    match previous {
        Some(p) if p.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>() < 0.0 => c.map(|v| -v),
        _ => c,
    }
}

/// A quaternion from four (not necessarily unit) numbers w, x, y, z.
pub fn quat_from(c: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(nalgebra::Quaternion::new(c[0], c[1], c[2], c[3]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_interpolates_and_is_c2() {
        let step = 0.1;
        let y: Vec<f64> = (0..50).map(|i| (i as f64 * step * 2.0).sin()).collect();
        let s = Spline::new(0.0, step, y.clone());
        for (i, v) in y.iter().enumerate() {
            assert!((s.eval(i as f64 * step) - v).abs() < 1e-12);
        }
        // Second differences across a knot agree from both sides.
        let h = 1e-4;
        let t = 2.0;
        let acc = |t: f64| (s.eval(t + h) - 2.0 * s.eval(t) + s.eval(t - h)) / (h * h);
        assert!((acc(t - 2.0 * h) - acc(t + 2.0 * h)).abs() < 1e-2);
        assert!((acc(t) + 4.0 * (2.0 * t).sin()).abs() < 0.05);
    }

    #[test]
    fn quintic_meets_its_end_conditions() {
        let (start, end, d) = ((0.1, -0.5, 2.0), (0.3, 1.5, -9.8), 0.2);
        let f = |t: f64| quintic_hermite(start, end, d, t);
        let h = 1e-5;
        assert!((f(0.0) - 0.1).abs() < 1e-12);
        assert!((f(d) - 0.3).abs() < 1e-12);
        let v = |t: f64| (f(t + h) - f(t - h)) / (2.0 * h);
        let a = |t: f64| (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h);
        assert!((v(h) + 0.5).abs() < 1e-3);
        assert!((v(d - h) - 1.5).abs() < 1e-3);
        assert!((a(2.0 * h) - 2.0).abs() < 0.05);
        assert!((a(d - 2.0 * h) + 9.8).abs() < 0.05);
    }

    #[test]
    fn gaussian_cutoff_is_minus_3_db() {
        let sigma = gaussian_sigma_for_cutoff(8.0);
        let h = (-2.0 * std::f64::consts::PI.powi(2) * sigma * sigma * 64.0).exp();
        assert!((h - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12, "{h}");
    }

    #[test]
    fn frames_are_right_handed() {
        let q = frame_from_xz(Vector3::new(0.0, -1.0, 0.0), Vector3::new(0.0, 0.0, 1.0)).unwrap();
        assert!((q * Vector3::x() - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((q * Vector3::z() - Vector3::z()).norm() < 1e-12);
        assert!((q * Vector3::y() - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }
}
