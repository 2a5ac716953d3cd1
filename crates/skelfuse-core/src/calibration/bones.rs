//! Each limb bone's direction in its sensor's frame, fitted over the whole
//! session (the paper's future work): wherever the camera sees the
//! bone confidently, its direction d(t) (camera frame) and the sensor's
//! orientation R(t) (sensor → camera) give one observation R(t)ᵀ·d(t) of the
//! fixed direction b in the sensor frame. The Kinect's joint-centre errors
//! wander with the pose while b does not, so thousands of observations
//! average to b where one still stand cannot.
//!
//! The camera's joint centres also carry errors that stay put in the camera
//! frame while the limb turns (the tracker places a joint a few cm off, the
//! same way, pose after pose). Such an error adds one constant vector c to
//! every observed bone: d(t) = R(t)·v + c, linear in the bone v (sensor
//! frame) and c (camera frame), so both come from one least-squares fit over
//! the session, and c no longer tilts the bone. The fit is repeated over the
//! observations whose residual is within a gate (wrong-direction knees,
//! outliers and occluded frames fall outside).

use std::ops::AddAssign;

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

/// Settings of the fit, with units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneFitSettings {
    /// Observations further than this from the current estimate are left
    /// out of the next pass, degrees.
    pub gate_deg: f64,
    /// Passes of the gated mean.
    pub passes: usize,
    /// Fewest observations for a fit.
    pub min_observations: usize,
    /// Weight of the prior that the camera offset is zero, in observations'
    /// worth. A limb that turns little, or about one axis only (walking),
    /// leaves part of the offset indistinguishable from the bone; the prior
    /// settles that part at zero instead of letting the noise decide. Chosen
    /// on the shared sessions (1 lets the stance leg of a kick drift by
    /// several degrees, 1000 undoes the offset's benefit on the arms).
    pub offset_prior_observations: f64,
}

impl Default for BoneFitSettings {
    fn default() -> Self {
        Self {
            gate_deg: 15.0,
            passes: 4,
            min_observations: 30,
            offset_prior_observations: 30.0,
        }
    }
}

/// A fitted bone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneFit {
    /// The camera's constant error on this bone (camera frame), metres.
    pub camera_offset_m: Vector3<f64>,
    /// Unit direction in the sensor frame.
    pub direction: Vector3<f64>,
    /// Median of the observed lengths, metres.
    pub length_m: f64,
    /// Observations in the final pass.
    pub used: usize,
    /// Observations offered to the fit.
    pub offered: usize,
    /// RMS angle of the used observations from the fit, degrees.
    pub spread_deg: f64,
}

/// Fits one bone from pairs (sensor → camera rotation, camera bone vector).
pub fn fit_bone(
    observations: &[(UnitQuaternion<f64>, Vector3<f64>)],
    settings: &BoneFitSettings,
) -> Option<BoneFit> {
    let usable: Vec<(Matrix3<f64>, Vector3<f64>)> = observations
        .iter()
        .filter(|(_, d)| d.norm() > 0.0 && d.iter().all(|c| c.is_finite()))
        .map(|(r, d)| (r.to_rotation_matrix().into_inner(), *d))
        .collect();
    if usable.len() < settings.min_observations {
        return None;
    }
    let mut used: Vec<&(Matrix3<f64>, Vector3<f64>)> = usable.iter().collect();
    let (mut v, mut c) = solve(&used, settings.offset_prior_observations)?;
    // The gate is an angle at the bone's length: a residual of |v|·tan(gate).
    for _ in 0..settings.passes {
        let gate = v.norm() * settings.gate_deg.to_radians().tan();
        used = usable
            .iter()
            .filter(|(r, d)| (r * v + c - d).norm() <= gate)
            .collect();
        if used.len() < settings.min_observations {
            return None;
        }
        (v, c) = solve(&used, settings.offset_prior_observations)?;
    }
    let spread = (used
        .iter()
        .map(|(r, d)| (d - c).angle(&(r * v)).powi(2))
        .sum::<f64>()
        / used.len() as f64)
        .sqrt();
    Some(BoneFit {
        camera_offset_m: c,
        direction: v.normalize(),
        length_m: v.norm(),
        used: used.len(),
        offered: observations.len(),
        spread_deg: spread.to_degrees(),
    })
}

/// Least squares of R_i·v + c = d_i over (v, c) with the prior w·|c|²: the
/// 6×6 normal equations [[n·I, ΣR_iᵀ], [ΣR_i, (n + w)·I]]·[v; c] =
/// [ΣR_iᵀ d_i; Σd_i].
fn solve(
    observations: &[&(Matrix3<f64>, Vector3<f64>)],
    offset_prior: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let n = observations.len() as f64;
    let mut normal = Matrix6::zeros();
    let mut rhs = Vector6::zeros();
    for (r, d) in observations {
        normal
            .fixed_view_mut::<3, 3>(0, 3)
            .add_assign(r.transpose());
        normal.fixed_view_mut::<3, 3>(3, 0).add_assign(r);
        rhs.fixed_rows_mut::<3>(0).add_assign(r.transpose() * d);
        rhs.fixed_rows_mut::<3>(3).add_assign(d);
    }
    normal.fixed_view_mut::<3, 3>(0, 0).fill_diagonal(n);
    normal
        .fixed_view_mut::<3, 3>(3, 3)
        .fill_diagonal(n + offset_prior);
    let x = normal.lu().solve(&rhs)?;
    let (v, c): (Vector3<f64>, Vector3<f64>) =
        (x.fixed_rows::<3>(0).into(), x.fixed_rows::<3>(3).into());
    (v.norm() > 0.0 && x.iter().all(|e| e.is_finite())).then_some((v, c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fixed_direction_is_recovered_through_noise_and_outliers() {
        let truth = Vector3::new(0.98, 0.1, -0.17).normalize();
        let mut observations = Vec::new();
        for k in 0..600 {
            let t = k as f64 * 0.05;
            let r =
                UnitQuaternion::from_euler_angles(0.8 * t.sin(), 0.5 * (0.7 * t).cos(), 0.3 * t);
            // The camera sees the bone with a few degrees of wandering error,
            // and every tenth frame is a gross outlier.
            let wobble = UnitQuaternion::from_euler_angles(
                0.04 * (3.1 * t).sin(),
                0.03 * (2.3 * t).cos(),
                0.0,
            );
            let seen = if k % 10 == 0 {
                Vector3::new(0.0, 1.0, 0.0)
            } else {
                wobble * (r * truth)
            };
            observations.push((r, seen * 0.42));
        }
        let fit = fit_bone(&observations, &BoneFitSettings::default()).unwrap();
        assert!(fit.direction.angle(&truth).to_degrees() < 0.5, "{fit:?}");
        assert!((fit.length_m - 0.42).abs() < 2e-3, "{fit:?}");
        assert!(fit.used < 560 && fit.used > 500, "{fit:?}");
    }

    #[test]
    fn a_constant_camera_error_is_separated_from_the_bone() {
        // The camera sees every bone 3 cm off in one direction: without the
        // offset term that would tilt a 25 cm bone by several degrees.
        let truth = Vector3::new(1.0, 0.05, 0.1).normalize() * 0.25;
        let offset = Vector3::new(0.02, -0.015, 0.015);
        let observations: Vec<_> = (0..3000)
            .map(|k| {
                let t = k as f64 * 0.05;
                let r = UnitQuaternion::from_euler_angles(
                    2.5 * t.sin(),
                    1.2 * (0.7 * t).cos(),
                    3.0 * (0.3 * t).sin(),
                );
                (r, r * truth + offset)
            })
            .collect();
        let fit = fit_bone(&observations, &BoneFitSettings::default()).unwrap();
        // The zero-offset prior (30 observations' worth against 3000 that
        // turn every way) pulls the offset in by about one per cent.
        assert!(fit.direction.angle(&truth).to_degrees() < 0.1, "{fit:?}");
        assert!((fit.camera_offset_m - offset).norm() < 1e-3, "{fit:?}");
    }

    #[test]
    fn an_outlier_frame_changes_nothing() {
        // A gross Kinect outlier (a 40 cm jump of a joint) among
        // ordinary frames is gated out and leaves the fit as it was.
        let truth = Vector3::new(0.97, -0.1, 0.2).normalize() * 0.4;
        let offset = Vector3::new(0.01, 0.02, -0.01);
        let clean: Vec<_> = (0..500)
            .map(|k| {
                let t = k as f64 * 0.04;
                let r = UnitQuaternion::from_euler_angles(
                    1.0 * t.sin(),
                    0.7 * (0.6 * t).cos(),
                    0.8 * (0.4 * t).sin(),
                );
                let noise = Vector3::new((7.1 * t).sin(), (5.3 * t).cos(), (3.7 * t).sin()) * 0.01;
                (r, r * truth + offset + noise)
            })
            .collect();
        let mut with_outlier = clean.clone();
        with_outlier[250].1 += Vector3::new(0.4, -0.3, 0.1);
        // The same frames without the spoiled one: what the fit should equal.
        let mut without = clean.clone();
        without.remove(250);
        let a = fit_bone(&without, &BoneFitSettings::default()).unwrap();
        let b = fit_bone(&with_outlier, &BoneFitSettings::default()).unwrap();
        assert_eq!(b.used, a.used, "the outlier is left out");
        assert!(a.direction.angle(&b.direction) < 1e-12, "{a:?} vs {b:?}");
        assert!((a.length_m - b.length_m).abs() < 1e-12);
    }

    #[test]
    fn too_few_observations_give_no_fit() {
        let obs = vec![(UnitQuaternion::identity(), Vector3::x()); 5];
        assert!(fit_bone(&obs, &BoneFitSettings::default()).is_none());
    }
}
