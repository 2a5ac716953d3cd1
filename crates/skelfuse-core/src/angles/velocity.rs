//! Joint angular velocities, deg/s: what the IMUs' high rate is for (paper
//! section 1: the Kinect's low, varying rate ruins differentiated angles).
//!
//! The differentiator is the slope of a least-squares quadratic fitted to the
//! samples within ±`half_window_s` of each instant (a Savitzky–Golay filter,
//! Savitzky & Golay 1964, written for irregular times so that the Kinect's
//! jittery frames and missing samples need no resampling). The window is
//! symmetric, so the derivative has no lag; the quadratic keeps peaks that a
//! plain moving-average slope would flatten.

/// Settings of the differentiator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocitySettings {
    /// Half width of the fitting window, seconds. ±30 ms keeps movements up
    /// to ~5 Hz (kicks, running strides) while averaging ~15 IMU samples.
    pub half_window_s: f64,
    /// Fewest samples on each side of the instant for a derivative.
    pub min_each_side: usize,
}

impl Default for VelocitySettings {
    fn default() -> Self {
        Self {
            half_window_s: 0.03,
            min_each_side: 1,
        }
    }
}

/// The time derivative of `values` (per second), NaN where the window has
/// too few finite samples on either side. `times` strictly increasing.
pub fn derivative(times: &[f64], values: &[f64], settings: &VelocitySettings) -> Vec<f64> {
    let n = times.len().min(values.len());
    let mut out = vec![f64::NAN; n];
    let (mut lo, mut hi) = (0, 0);
    for i in 0..n {
        let t = times[i];
        while times[lo] < t - settings.half_window_s {
            lo += 1;
        }
        while hi < n && times[hi] <= t + settings.half_window_s {
            hi += 1;
        }
        out[i] = quadratic_slope(
            &times[lo..hi],
            &values[lo..hi],
            t,
            settings.half_window_s,
            settings.min_each_side,
        );
    }
    out
}

/// Slope at `t` of the least-squares quadratic through the finite points.
/// Times are centred at `t` and scaled by the half window, so the normal
/// equations are well conditioned and Cramer's rule (a fifth of an LU's
/// cost, and this runs once per sample and angle) is as exact.
fn quadratic_slope(
    times: &[f64],
    values: &[f64],
    t: f64,
    half_window_s: f64,
    min_each_side: usize,
) -> f64 {
    let scale = if half_window_s > 0.0 {
        half_window_s
    } else {
        1.0
    };
    let points = times
        .iter()
        .zip(values)
        .filter(|(_, v)| v.is_finite())
        .map(|(x, v)| ((x - t) / scale, *v));
    let (mut before, mut after) = (0, 0);
    // Sums of x^k (k = 0..4) and x^k·y (k = 0..2), x centred at t.
    let (mut s, mut sy) = ([0.0; 5], [0.0; 3]);
    for (x, y) in points {
        before += (x < 0.0) as usize;
        after += (x > 0.0) as usize;
        let mut xk = 1.0;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += xk;
            if k < 3 {
                sy[k] += xk * y;
            }
            xk *= x;
        }
    }
    if before < min_each_side || after < min_each_side || s[0] < 3.0 {
        return f64::NAN;
    }
    // Normal equations for y = a + b·x + c·x²; the slope at x = 0 is b,
    // det(M with its middle column replaced by the right side) / det(M).
    let det3 = |c0: [f64; 3], c1: [f64; 3], c2: [f64; 3]| {
        c0[0] * (c1[1] * c2[2] - c1[2] * c2[1]) - c1[0] * (c0[1] * c2[2] - c0[2] * c2[1])
            + c2[0] * (c0[1] * c1[2] - c0[2] * c1[1])
    };
    let columns = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det = det3(columns[0], columns[1], columns[2]);
    let slope = det3(columns[0], sy, columns[2]) / det / scale;
    if det.abs() > 1e-12 * s[0].powi(3) && slope.is_finite() {
        slope
    } else {
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_quadratic_is_differentiated_exactly_on_irregular_times() {
        let times: Vec<f64> = (0..200)
            .map(|k| k as f64 * 0.01 + 0.003 * ((k * 7) % 5) as f64)
            .collect();
        let values: Vec<f64> = times.iter().map(|t| 3.0 + 20.0 * t - 7.0 * t * t).collect();
        let d = derivative(&times, &values, &VelocitySettings::default());
        for (i, t) in times.iter().enumerate().skip(5).take(190) {
            assert_relative_eq!(d[i], 20.0 - 14.0 * t, epsilon = 1e-6);
        }
    }

    #[test]
    fn a_sine_has_no_lag_and_little_attenuation() {
        // 2 Hz at 256 Hz: the symmetric ±30 ms quadratic keeps the phase
        // exactly and the amplitude within 2 %.
        let f = 2.0;
        let times: Vec<f64> = (0..1024).map(|k| k as f64 / 256.0).collect();
        let values: Vec<f64> = times
            .iter()
            .map(|t| 30.0 * (2.0 * std::f64::consts::PI * f * t).sin())
            .collect();
        let d = derivative(&times, &values, &VelocitySettings::default());
        let peak = 30.0 * 2.0 * std::f64::consts::PI * f;
        for (i, t) in times.iter().enumerate().skip(20).take(980) {
            let truth = peak * (2.0 * std::f64::consts::PI * f * t).cos();
            assert!(
                (d[i] - truth).abs() < 0.02 * peak,
                "t={t}: {} vs {truth}",
                d[i]
            );
        }
    }

    #[test]
    fn gaps_and_ends_give_nan_not_garbage() {
        let times: Vec<f64> = (0..50).map(|k| k as f64 * 0.01).collect();
        let mut values: Vec<f64> = times.iter().map(|t| 5.0 * t).collect();
        for v in &mut values[20..30] {
            *v = f64::NAN;
        }
        let d = derivative(&times, &values, &VelocitySettings::default());
        assert!(d[0].is_nan() && d[49].is_nan());
        assert!(d[25].is_nan());
        assert_relative_eq!(d[10], 5.0, epsilon = 1e-9);
    }
}
