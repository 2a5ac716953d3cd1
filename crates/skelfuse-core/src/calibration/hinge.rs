//! Functional hinge axes of the knee and the elbow from two sensors' angular
//! rates, and the sensor → segment mounting rotation they give with the
//! bone direction.
//!
//! # Method
//!
//! Seel, Schauer & Raisch, "Joint axis and position estimation from inertial
//! measurement data for motion analysis", 2012; the same method in Seel,
//! Raisch & Schauer, "IMU-based joint angle measurement for gait analysis",
//! Sensors 14 (2014) 6891–6909, section 3.1. For a hinge with unit axis j1 in
//! the proximal sensor's frame and j2 in the distal one's, the two angular
//! rates differ only by the flexion rate about that axis, so their
//! components *perpendicular* to the axis have the same length at every
//! instant:
//!
//! ```text
//!     e_i = |ω1_i × j1| − |ω2_i × j2| = 0.
//! ```
//!
//! The axes are the least-squares solution of that, found by
//! Levenberg–Marquardt over two spherical coordinates per axis. The
//! coordinates are re-centred on the current estimate every step (the
//! estimate sits on their equator), so the parametrisation never reaches its
//! poles, whatever the axis' direction in the sensor frame.
//!
//! What the method cannot tell, and what is done about it:
//!
//! * Signs. `e_i` does not change when either axis is negated, so each
//!   sign is a convention: every axis is returned pointing to the sensor's
//!   own +z side (`j·z ≥ 0`). With the nominal mounting (sensor axes =
//!   segment axes; segment z medial, the flexion axis) that is the medial
//!   direction, and it stays so for any mounting misalignment below 90°.
//!   With that sign a knee's flexion is a positive rotation of the shank
//!   about j (x along the bone, y = z × x points posteriorly, and the shank
//!   swings backward); an elbow's flexion is negative about j.
//! * Poor excitation. When the proximal segment barely turns, or turns only
//!   about the hinge, one or both axes are undetermined. The fit returns the
//!   information it had ([`Observability`]: the normal matrix' weakest
//!   direction and the axes' standard deviations) so a caller can refuse it;
//!   [`HingeFit::is_well_determined`] is one such test.
//! * Outliers (gyro spikes, a sensor knocked on its strap): the fit is
//!   iteratively reweighted with Huber weights at a scale from the residuals'
//!   median absolute deviation, so a few wild samples weigh as little as a
//!   few ordinary ones.
//!
//! Samples at near rest carry no information about the axes (both sides of
//! `e_i` vanish) and are skipped; long recordings are thinned to a bounded
//! number of evenly spread samples, which bounds the cost.

use nalgebra::{Matrix3, Matrix4, Rotation3, SymmetricEigen, UnitQuaternion, Vector3, Vector4};

use crate::imu::ImuSample;

/// Why no hinge fit (or mounting) could be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HingeError {
    /// A slice of samples and its slice of times differ in length.
    #[error("sample and time slices differ in length: {samples} samples, {times} times")]
    LengthMismatch {
        /// How many samples were given.
        samples: usize,
        /// How many sample times were given.
        times: usize,
    },
    /// Too few usable sample pairs (moving, finite, time-aligned) for a fit.
    #[error("{usable} usable sample pairs (moving, finite, time-aligned), need at least {needed}")]
    TooFewSamples {
        /// Usable sample pairs found.
        usable: usize,
        /// The fewest the fit takes.
        needed: usize,
    },
    /// The fit's normal matrix is singular or not finite: the motion does not excite the axes.
    #[error(
        "the fit's normal matrix is singular or not finite: the motion does not excite the axes"
    )]
    Unobservable,
    /// The bone direction or the hinge axis given to [`mounting_rotation`] is zero or not finite.
    #[error("{what} is zero or not finite")]
    BadVector {
        /// Which vector: the bone direction or the hinge axis.
        what: &'static str,
    },
    /// The hinge axis lies within about 6° of the bone (`angle_deg`, degrees), so it gives no twist about the bone.
    #[error("the hinge axis is within {angle_deg:.1}° of the bone: no segment frame from them")]
    AxisAlongBone {
        /// The angle between the hinge axis and the bone, degrees.
        angle_deg: f64,
    },
}

/// Settings of the fit, with units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeSettings {
    /// A sample pair is used only when at least one of the two rates is
    /// above this, rad/s: at rest both sides of `e_i` are noise.
    pub min_rate_rad_s: f64,
    /// Largest gap between two distal samples that is interpolated across
    /// when the distal rates are resampled onto the proximal times, s.
    pub max_gap_s: f64,
    /// Only samples in this interval of the callers' (session) clock, s;
    /// `None`: all. The sensors must be on the body throughout (not on the
    /// plank or being strapped on). On the shared simulated sessions the
    /// sync jumps turn the limbs too little (weakest direction 0.004–0.024
    /// rad/s, axes 3–80° off) and the simulator's jump knees hinge about the
    /// segment z, its clip knees about the clip's own axis (up to 14° from
    /// it): fit over the motion.
    pub window_s: Option<(f64, f64)>,
    /// At most this many sample pairs go into the fit (evenly spread).
    pub max_samples: usize,
    /// Fewest usable sample pairs for a fit.
    pub min_samples: usize,
    /// Levenberg–Marquardt steps per weighting round.
    pub max_iterations: usize,
    /// Rounds of Huber reweighting after the unweighted fit.
    pub robust_rounds: usize,
    /// Huber threshold in robust standard deviations (1.345: 95 % efficiency
    /// on Gaussian residuals).
    pub huber_k: f64,
}

impl Default for HingeSettings {
    fn default() -> Self {
        Self {
            // 0.1 rad/s is ~60 times the simulated gyro noise (0.0017 rad/s)
            // and well below a limb's swing (several rad/s).
            min_rate_rad_s: 0.1,
            // Three samples at 256 Hz: a single dropped sample is bridged,
            // a burst of drops is not.
            max_gap_s: 0.012,
            window_s: None,
            max_samples: 6000,
            min_samples: 200,
            max_iterations: 60,
            robust_rounds: 4,
            huber_k: 1.345,
        }
    }
}

/// How well the data determined the axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observability {
    /// sqrt(smallest eigenvalue of JᵀWJ / Σw), rad/s per rad: how much the
    /// residual changes per radian of the least-determined axis change. Near
    /// zero: some axis direction is not seen in the data.
    pub weakest_rad_s: f64,
    /// Largest over smallest eigenvalue of the normal matrix.
    pub condition_number: f64,
    /// 1-σ angular uncertainty of each axis from the residual variance and
    /// the normal matrix, degrees. Optimistic when the residuals are
    /// correlated in time (they are, at 256 Hz): a floor, not a confidence
    /// interval.
    pub proximal_axis_sd_deg: f64,
    /// 1-σ angular uncertainty of the distal axis, degrees (as `proximal_axis_sd_deg`).
    pub distal_axis_sd_deg: f64,
}

/// A fitted hinge.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeFit {
    /// Unit hinge axis in the proximal sensor's frame, `z ≥ 0`.
    pub proximal_axis: Vector3<f64>,
    /// Unit hinge axis in the distal sensor's frame, `z ≥ 0`.
    pub distal_axis: Vector3<f64>,
    /// RMS of `e_i` over the used samples (unweighted), rad/s.
    pub residual_rms_rad_s: f64,
    /// Sample pairs in the fit, after thinning.
    pub used: usize,
    /// Usable sample pairs (moving, finite, time-aligned) before thinning.
    pub usable: usize,
    /// Sample pairs offered (the proximal sensor's samples).
    pub offered: usize,
    /// Share of the used samples down-weighted as outliers (Huber weight < 1).
    pub outlier_fraction: f64,
    /// How well the data determined the axes.
    pub observability: Observability,
}

impl HingeFit {
    /// Whether both axes are known to within `max_sd_deg` (1 σ) and the
    /// weakest direction is excited by at least `min_weakest_rad_s`.
    pub fn is_well_determined(&self, max_sd_deg: f64, min_weakest_rad_s: f64) -> bool {
        let o = &self.observability;
        o.proximal_axis_sd_deg <= max_sd_deg
            && o.distal_axis_sd_deg <= max_sd_deg
            && o.weakest_rad_s >= min_weakest_rad_s
    }
}

/// The hinge axes of the joint between a proximal and a distal sensor (knee:
/// thigh, shank; elbow: upper arm, forearm). `proximal_times` and
/// `distal_times` are each sensor's sample times on one common (session)
/// clock, parallel to the samples; the distal rates are interpolated onto the
/// proximal times.
pub fn hinge_axes(
    proximal: &[ImuSample],
    proximal_times: &[f64],
    distal: &[ImuSample],
    distal_times: &[f64],
    settings: &HingeSettings,
) -> Result<HingeFit, HingeError> {
    if proximal.len() != proximal_times.len() {
        return Err(HingeError::LengthMismatch {
            samples: proximal.len(),
            times: proximal_times.len(),
        });
    }
    let resampled = resample_gyro(distal, distal_times, proximal_times, settings.max_gap_s)?;
    let pairs: Vec<(Vector3<f64>, Vector3<f64>)> = proximal
        .iter()
        .zip(proximal_times)
        .zip(resampled)
        .filter(|((_, &t), _)| settings.window_s.is_none_or(|(a, b)| t >= a && t <= b))
        .filter_map(|((p, _), d)| d.map(|d| (p.gyr, d)))
        .collect();
    let mut fit = hinge_axes_from_rates(&pairs, settings)?;
    fit.offered = proximal.len();
    Ok(fit)
}

/// The distal gyro rates at the times `at`, by linear interpolation between
/// the two samples around each time; `None` outside the recording, across
/// a gap longer than `max_gap_s`, or next to a non-finite sample or time.
/// `times` must be increasing (a sample out of order ends the bracket
/// search for it and gives `None` around it).
pub fn resample_gyro(
    samples: &[ImuSample],
    times: &[f64],
    at: &[f64],
    max_gap_s: f64,
) -> Result<Vec<Option<Vector3<f64>>>, HingeError> {
    if samples.len() != times.len() {
        return Err(HingeError::LengthMismatch {
            samples: samples.len(),
            times: times.len(),
        });
    }
    let mut out = Vec::with_capacity(at.len());
    // One forward pass: `at` is normally increasing too; when it is not,
    // the bracket is searched afresh (binary search) for that time.
    let mut k = 0usize;
    for &t in at {
        if !t.is_finite() || times.len() < 2 {
            out.push(None);
            continue;
        }
        if k + 1 >= times.len() || times[k] > t {
            k = times.partition_point(|&s| s <= t).saturating_sub(1);
        }
        while k + 2 < times.len() && times[k + 1] <= t {
            k += 1;
        }
        let (t0, t1) = (times[k], times[k + 1]);
        let value = if t0 <= t && t <= t1 && t1 > t0 && t1 - t0 <= max_gap_s {
            let f = (t - t0) / (t1 - t0);
            let g = samples[k].gyr * (1.0 - f) + samples[k + 1].gyr * f;
            g.iter().all(|c| c.is_finite()).then_some(g)
        } else {
            None
        };
        out.push(value);
    }
    Ok(out)
}

/// The hinge axes from time-aligned pairs (proximal rate, distal rate),
/// rad/s, each in its own sensor's frame.
pub fn hinge_axes_from_rates(
    pairs: &[(Vector3<f64>, Vector3<f64>)],
    settings: &HingeSettings,
) -> Result<HingeFit, HingeError> {
    let usable: Vec<(Vector3<f64>, Vector3<f64>)> = pairs
        .iter()
        .copied()
        .filter(|(a, b)| {
            a.iter().chain(b.iter()).all(|c| c.is_finite())
                && a.norm().max(b.norm()) >= settings.min_rate_rad_s
        })
        .collect();
    let needed = settings.min_samples.max(8);
    if usable.len() < needed {
        return Err(HingeError::TooFewSamples {
            usable: usable.len(),
            needed,
        });
    }
    let data = thin(&usable, settings.max_samples.max(needed));

    // The cost has local minima (Seel et al. 2012 start from random axes);
    // a handful of starts along the sensor axes reaches the global one on
    // every case tried. The starts are searched on a small subset, the best
    // is then refined on all the data.
    let probe = thin(&data, 600);
    let ones = vec![1.0; probe.len()];
    let mut best: Option<(f64, Vector3<f64>, Vector3<f64>)> = None;
    for a in axis_starts() {
        for b in axis_starts() {
            let (j1, j2) = levenberg_marquardt(&probe, &ones, a, b, settings.max_iterations);
            let c = cost(&probe, &ones, &j1, &j2);
            if best.is_none_or(|(bc, _, _)| c < bc) {
                best = Some((c, j1, j2));
            }
        }
    }
    let (_, mut j1, mut j2) = best.ok_or(HingeError::Unobservable)?;

    let mut weights = vec![1.0; data.len()];
    (j1, j2) = levenberg_marquardt(&data, &weights, j1, j2, settings.max_iterations);
    for _ in 0..settings.robust_rounds {
        weights = huber_weights(&data, &j1, &j2, settings.huber_k);
        (j1, j2) = levenberg_marquardt(&data, &weights, j1, j2, settings.max_iterations);
    }

    let residuals: Vec<f64> = data.iter().map(|(a, b)| residual(a, b, &j1, &j2)).collect();
    let rms = (residuals.iter().map(|e| e * e).sum::<f64>() / residuals.len() as f64).sqrt();
    let observability = observability(&data, &weights, &j1, &j2)?;
    let outliers = weights.iter().filter(|&&w| w < 1.0).count();
    Ok(HingeFit {
        proximal_axis: toward_plus_z(j1),
        distal_axis: toward_plus_z(j2),
        residual_rms_rad_s: rms,
        used: data.len(),
        usable: usable.len(),
        offered: pairs.len(),
        outlier_fraction: outliers as f64 / data.len() as f64,
        observability,
    })
}

/// A sensor's mounting on its segment, from the bone direction and the
/// hinge axis in the sensor's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mounting {
    /// The sensor frame in the segment frame (v_segment = q · v_sensor);
    /// the simulator's `misalignment_wxyz` means the same (see the tests).
    pub sensor_to_segment: UnitQuaternion<f64>,
    /// Angle of that rotation: the mounting's misalignment from the nominal
    /// (sensor axes = segment axes), degrees.
    pub misalignment_deg: f64,
    /// Angle between the bone and the hinge axis as given, degrees (90 for
    /// a bone perpendicular to its hinge); the axis' component along the
    /// bone was removed to build the frame.
    pub bone_to_axis_deg: f64,
}

/// The segment frame in the sensor frame by Gram–Schmidt: x along the bone
/// (toward the distal joint), z the hinge axis made perpendicular to x
/// (medial when the axis is, as [`HingeFit`]'s are), y = z × x. The bone is
/// kept exactly because the camera measures it, while the hinge axis
/// supplies only the twist about it.
pub fn mounting_rotation(
    bone_in_sensor: &Vector3<f64>,
    axis_in_sensor: &Vector3<f64>,
) -> Result<Mounting, HingeError> {
    let x = unit(bone_in_sensor, "bone direction")?;
    let axis = unit(axis_in_sensor, "hinge axis")?;
    let bone_to_axis_deg = x.angle(&axis).to_degrees();
    let z_raw = axis - x * x.dot(&axis);
    // Within ~6° of the bone the twist would be mostly noise.
    if z_raw.norm() < 0.1 {
        return Err(HingeError::AxisAlongBone {
            angle_deg: bone_to_axis_deg.min(180.0 - bone_to_axis_deg),
        });
    }
    let z = z_raw.normalize();
    let y = z.cross(&x);
    // Columns: the segment axes in sensor coordinates, i.e. segment →
    // sensor; its inverse is sensor → segment.
    let segment_to_sensor = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let q = UnitQuaternion::from_rotation_matrix(&segment_to_sensor).inverse();
    Ok(Mounting {
        sensor_to_segment: q,
        misalignment_deg: q.angle().to_degrees(),
        bone_to_axis_deg,
    })
}

fn unit(v: &Vector3<f64>, what: &'static str) -> Result<Vector3<f64>, HingeError> {
    let n = v.norm();
    if n.is_finite() && n > 0.0 {
        Ok(v / n)
    } else {
        Err(HingeError::BadVector { what })
    }
}

fn toward_plus_z(j: Vector3<f64>) -> Vector3<f64> {
    if j.z < 0.0 {
        -j
    } else {
        j
    }
}

fn axis_starts() -> [Vector3<f64>; 3] {
    [Vector3::z(), Vector3::x(), Vector3::y()]
}

/// At most `n` items, evenly spread over the slice (so the whole session,
/// not its first part, decides).
fn thin<T: Copy>(items: &[T], n: usize) -> Vec<T> {
    if items.len() <= n || n == 0 {
        return items.to_vec();
    }
    (0..n).map(|k| items[k * items.len() / n]).collect()
}

/// Two unit vectors perpendicular to `j` and to each other: the tangent
/// directions of the spherical coordinates centred on `j`.
fn tangent_basis(j: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if j.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let u = j.cross(&helper).normalize();
    let v = j.cross(&u);
    (u, v)
}

/// The point at spherical coordinates (a, b) about `j`: a along `u`, b
/// along `v` (both angles, radians).
fn spherical(j: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>, a: f64, b: f64) -> Vector3<f64> {
    (j * (a.cos() * b.cos()) + u * (a.sin() * b.cos()) + v * b.sin()).normalize()
}

fn residual(w1: &Vector3<f64>, w2: &Vector3<f64>, j1: &Vector3<f64>, j2: &Vector3<f64>) -> f64 {
    w1.cross(j1).norm() - w2.cross(j2).norm()
}

/// d|ω × j| along the tangent direction t at j: −(ω·j)(ω·t)/|ω × j|
/// (Seel 2012's gradient ((ω × j) × ω)/|ω × j| projected on t). Where ω is
/// along j the norm has a kink; the floor keeps the step finite there.
fn norm_derivative(w: &Vector3<f64>, j: &Vector3<f64>, t: &Vector3<f64>) -> f64 {
    let n = w.cross(j).norm().max(1e-9);
    -w.dot(j) * w.dot(t) / n
}

fn cost(
    data: &[(Vector3<f64>, Vector3<f64>)],
    weights: &[f64],
    j1: &Vector3<f64>,
    j2: &Vector3<f64>,
) -> f64 {
    data.iter()
        .zip(weights)
        .map(|((a, b), w)| w * residual(a, b, j1, j2).powi(2))
        .sum()
}

/// JᵀWJ and JᵀWe at (j1, j2) in the tangent coordinates
/// (u1, v1, u2, v2).
fn normal_equations(
    data: &[(Vector3<f64>, Vector3<f64>)],
    weights: &[f64],
    j1: &Vector3<f64>,
    j2: &Vector3<f64>,
) -> (Matrix4<f64>, Vector4<f64>) {
    let (u1, v1) = tangent_basis(j1);
    let (u2, v2) = tangent_basis(j2);
    let mut h = Matrix4::zeros();
    let mut g = Vector4::zeros();
    for ((a, b), w) in data.iter().zip(weights) {
        let e = residual(a, b, j1, j2);
        let row = Vector4::new(
            norm_derivative(a, j1, &u1),
            norm_derivative(a, j1, &v1),
            -norm_derivative(b, j2, &u2),
            -norm_derivative(b, j2, &v2),
        );
        h += row * row.transpose() * *w;
        g += row * (e * w);
    }
    (h, g)
}

fn levenberg_marquardt(
    data: &[(Vector3<f64>, Vector3<f64>)],
    weights: &[f64],
    mut j1: Vector3<f64>,
    mut j2: Vector3<f64>,
    iterations: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    let mut lambda = 1e-3;
    let mut current = cost(data, weights, &j1, &j2);
    for _ in 0..iterations {
        let (h, g) = normal_equations(data, weights, &j1, &j2);
        let mut improved = false;
        // Raise the damping until a step lowers the cost (or give up: the
        // estimate is at a minimum to the precision of the arithmetic).
        for _ in 0..12 {
            let mut damped = h;
            for k in 0..4 {
                damped[(k, k)] += lambda * h[(k, k)].max(1e-12);
            }
            let Some(step) = damped.cholesky().map(|c| c.solve(&(-g))) else {
                lambda *= 10.0;
                continue;
            };
            if !step.iter().all(|s| s.is_finite()) {
                lambda *= 10.0;
                continue;
            }
            let (u1, v1) = tangent_basis(&j1);
            let (u2, v2) = tangent_basis(&j2);
            let n1 = spherical(&j1, &u1, &v1, step[0], step[1]);
            let n2 = spherical(&j2, &u2, &v2, step[2], step[3]);
            let c = cost(data, weights, &n1, &n2);
            if c < current {
                let tiny = step.norm() < 1e-10;
                (j1, j2, current) = (n1, n2, c);
                lambda = (lambda / 3.0).max(1e-9);
                improved = !tiny;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (j1, j2)
}

/// Huber weights at the robust scale 1.4826·MAD of the residuals.
fn huber_weights(
    data: &[(Vector3<f64>, Vector3<f64>)],
    j1: &Vector3<f64>,
    j2: &Vector3<f64>,
    k: f64,
) -> Vec<f64> {
    let residuals: Vec<f64> = data.iter().map(|(a, b)| residual(a, b, j1, j2)).collect();
    let mut abs: Vec<f64> = residuals.iter().map(|e| e.abs()).collect();
    let mid = abs.len() / 2;
    let (_, mad, _) = abs.select_nth_unstable_by(mid, f64::total_cmp);
    // A floor, so that a noise-free fit (MAD ~ 1e-15) does not call every
    // sample an outlier.
    let threshold = (k * 1.4826 * *mad).max(1e-9);
    residuals
        .iter()
        .map(|e| {
            if e.abs() <= threshold {
                1.0
            } else {
                threshold / e.abs()
            }
        })
        .collect()
}

fn observability(
    data: &[(Vector3<f64>, Vector3<f64>)],
    weights: &[f64],
    j1: &Vector3<f64>,
    j2: &Vector3<f64>,
) -> Result<Observability, HingeError> {
    let (h, _) = normal_equations(data, weights, j1, j2);
    let total_weight: f64 = weights.iter().sum();
    if !h.iter().all(|x| x.is_finite()) || total_weight <= 0.0 {
        return Err(HingeError::Unobservable);
    }
    let eigen = SymmetricEigen::new(h).eigenvalues;
    let (min, max) = eigen.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
        (lo.min(e), hi.max(e))
    });
    if max <= 0.0 {
        return Err(HingeError::Unobservable);
    }
    // Weighted residual variance with 4 parameters used up.
    let dof = (data.len() as f64 - 4.0).max(1.0);
    let sigma2 = cost(data, weights, j1, j2) / total_weight * (data.len() as f64 / dof);
    let sd = |block: usize| -> f64 {
        match h.try_inverse() {
            // The tangent coordinates are angles along orthonormal
            // directions, so the axis' angular variance is their trace.
            Some(inv) if min > 0.0 => {
                let var = sigma2 * (inv[(block, block)] + inv[(block + 1, block + 1)]);
                var.max(0.0).sqrt().to_degrees()
            }
            _ => f64::INFINITY,
        }
    };
    Ok(Observability {
        weakest_rad_s: (min.max(0.0) / total_weight).sqrt(),
        condition_number: if min > 0.0 { max / min } else { f64::INFINITY },
        proximal_axis_sd_deg: sd(0),
        distal_axis_sd_deg: sd(2),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hinge whose proximal segment turns about all three axes; closed-form
    /// body rates (see `tests/hinge_axes.rs` for the full derivation).
    fn hinge_rates(
        j1: &Vector3<f64>,
        j2: &Vector3<f64>,
        n: usize,
    ) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        // Frames in which the hinge is z: sensor 1 = R1 · hinge frame.
        let r1 = UnitQuaternion::rotation_between(&Vector3::z(), j1).unwrap();
        let r2 = UnitQuaternion::rotation_between(&Vector3::z(), j2).unwrap();
        (0..n)
            .map(|k| {
                let t = k as f64 / 100.0;
                // Proximal rate in its hinge frame, any direction; the distal
                // one is it seen through the flexion, plus the flexion rate.
                let w = Vector3::new(1.5 * (1.3 * t).sin(), 1.1 * (0.7 * t).cos(), 0.9 * t.sin());
                let theta = 0.8 + 0.7 * (2.0 * t).sin();
                let theta_dot = 1.4 * (2.0 * t).cos();
                let flex = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
                let w2 = flex.inverse() * w + Vector3::z() * theta_dot;
                (r1 * w, r2 * w2)
            })
            .collect()
    }

    #[test]
    fn noise_free_axes_are_recovered() {
        let j1 = Vector3::new(0.3, -0.5, 0.8).normalize();
        let j2 = Vector3::new(-0.6, 0.1, 0.4).normalize();
        let fit =
            hinge_axes_from_rates(&hinge_rates(&j1, &j2, 3000), &HingeSettings::default()).unwrap();
        assert!(fit.proximal_axis.angle(&j1).to_degrees() < 0.01, "{fit:?}");
        assert!(fit.distal_axis.angle(&j2).to_degrees() < 0.01, "{fit:?}");
        assert!(fit.residual_rms_rad_s < 1e-6, "{fit:?}");
    }

    #[test]
    fn axes_point_to_plus_z() {
        let j1 = Vector3::new(0.2, 0.1, -0.9).normalize();
        let j2 = Vector3::new(0.1, -0.3, -0.9).normalize();
        let fit =
            hinge_axes_from_rates(&hinge_rates(&j1, &j2, 2000), &HingeSettings::default()).unwrap();
        assert!(fit.proximal_axis.angle(&-j1).to_degrees() < 0.01, "{fit:?}");
        assert!(fit.distal_axis.angle(&-j2).to_degrees() < 0.01, "{fit:?}");
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let s = HingeSettings::default();
        assert!(matches!(
            hinge_axes_from_rates(&[], &s),
            Err(HingeError::TooFewSamples { .. })
        ));
        let nan = vec![(Vector3::repeat(f64::NAN), Vector3::x()); 1000];
        assert!(matches!(
            hinge_axes_from_rates(&nan, &s),
            Err(HingeError::TooFewSamples { usable: 0, .. })
        ));
        let still = vec![(Vector3::zeros(), Vector3::zeros()); 1000];
        assert!(hinge_axes_from_rates(&still, &s).is_err());
        let sample = ImuSample::new(0.0, Vector3::zeros(), Vector3::x());
        assert!(matches!(
            hinge_axes(&[sample], &[], &[], &[], &s),
            Err(HingeError::LengthMismatch { .. })
        ));
        assert!(mounting_rotation(&Vector3::zeros(), &Vector3::z()).is_err());
        assert!(mounting_rotation(&Vector3::x(), &Vector3::repeat(f64::NAN)).is_err());
        assert!(matches!(
            mounting_rotation(&Vector3::x(), &Vector3::new(1.0, 0.0, 0.01)),
            Err(HingeError::AxisAlongBone { .. })
        ));
    }

    #[test]
    fn resampling_is_linear_and_skips_gaps() {
        // gyr = (t, 2t, -t) is linear, so interpolation is exact.
        let times = [0.0, 0.01, 0.02, 0.03, 0.10, 0.11];
        let samples: Vec<_> = times
            .iter()
            .map(|&t| ImuSample::new(t, Vector3::zeros(), Vector3::new(t, 2.0 * t, -t)))
            .collect();
        let at = [-0.005, 0.0, 0.015, 0.025, 0.05, 0.105, 0.2, f64::NAN];
        let out = resample_gyro(&samples, &times, &at, 0.012).unwrap();
        for (&t, v) in at.iter().zip(&out) {
            let inside = (0.0..=0.03).contains(&t) || (0.10..=0.11).contains(&t);
            match v {
                Some(v) => {
                    assert!(inside, "{t}");
                    assert!((v - Vector3::new(t, 2.0 * t, -t)).norm() < 1e-12, "{t}");
                }
                None => assert!(!inside, "{t}"),
            }
        }
    }

    #[test]
    fn nominal_mounting_is_the_identity() {
        let m = mounting_rotation(&Vector3::x(), &Vector3::z()).unwrap();
        assert!(m.misalignment_deg < 1e-9, "{m:?}");
        assert!((m.bone_to_axis_deg - 90.0).abs() < 1e-9);
    }
}
