//! Each limb bone's direction in its sensor's frame, fitted over the whole
//! session (issue 5; the paper's future work): wherever the camera sees the
//! bone confidently, its direction d(t) (camera frame) and the sensor's
//! orientation R(t) (sensor → camera) give one observation R(t)ᵀ·d(t) of the
//! fixed direction b in the sensor frame. The Kinect's joint-centre errors
//! wander with the pose while b does not, so thousands of observations
//! average to b where one still stand cannot.
//!
//! The fit is a robust mean on the sphere: the normalised mean of the unit
//! observations, then again over those within a gate around it
//! (wrong-direction knees, outliers and occluded frames fall outside).

use nalgebra::{UnitQuaternion, Vector3};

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
}

impl Default for BoneFitSettings {
    fn default() -> Self {
        Self {
            gate_deg: 15.0,
            passes: 4,
            min_observations: 30,
        }
    }
}

/// A fitted bone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoneFit {
    /// Unit direction in the sensor frame.
    pub direction: Vector3<f64>,
    /// Median of the observed lengths, metres.
    pub length_m: f64,
    /// Observations in the final pass, and all offered.
    pub used: usize,
    pub offered: usize,
    /// RMS angle of the used observations from the fit, degrees.
    pub spread_deg: f64,
}

/// Fits one bone from pairs (sensor → camera rotation, camera bone vector).
pub fn fit_bone(observations: &[(UnitQuaternion<f64>, Vector3<f64>)], settings: &BoneFitSettings) -> Option<BoneFit> {
    let in_sensor: Vec<Vector3<f64>> = observations
        .iter()
        .filter(|(_, d)| d.norm() > 0.0 && d.iter().all(|c| c.is_finite()))
        .map(|(r, d)| r.inverse() * d.normalize())
        .collect();
    if in_sensor.len() < settings.min_observations {
        return None;
    }
    let mut direction = mean_direction(in_sensor.iter())?;
    let gate = settings.gate_deg.to_radians();
    let mut used: Vec<&Vector3<f64>> = in_sensor.iter().collect();
    for _ in 0..settings.passes {
        used = in_sensor.iter().filter(|v| v.angle(&direction) <= gate).collect();
        if used.len() < settings.min_observations {
            return None;
        }
        direction = mean_direction(used.iter().copied())?;
    }
    let spread = (used.iter().map(|v| v.angle(&direction).powi(2)).sum::<f64>() / used.len() as f64).sqrt();
    let mut lengths: Vec<f64> = observations.iter().map(|(_, d)| d.norm()).filter(|l| l.is_finite() && *l > 0.0).collect();
    lengths.sort_by(f64::total_cmp);
    Some(BoneFit {
        direction,
        length_m: lengths[lengths.len() / 2],
        used: used.len(),
        offered: observations.len(),
        spread_deg: spread.to_degrees(),
    })
}

fn mean_direction<'a>(vectors: impl Iterator<Item = &'a Vector3<f64>>) -> Option<Vector3<f64>> {
    let sum: Vector3<f64> = vectors.sum();
    (sum.norm() > 0.0).then(|| sum.normalize())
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
            let r = UnitQuaternion::from_euler_angles(0.8 * t.sin(), 0.5 * (0.7 * t).cos(), 0.3 * t);
            // The camera sees the bone with a few degrees of wandering error,
            // and every tenth frame is a gross outlier.
            let wobble = UnitQuaternion::from_euler_angles(0.04 * (3.1 * t).sin(), 0.03 * (2.3 * t).cos(), 0.0);
            let seen = if k % 10 == 0 { Vector3::new(0.0, 1.0, 0.0) } else { wobble * (r * truth) };
            observations.push((r, seen * 0.42));
        }
        let fit = fit_bone(&observations, &BoneFitSettings::default()).unwrap();
        assert!(fit.direction.angle(&truth).to_degrees() < 0.5, "{fit:?}");
        assert!((fit.length_m - 0.42).abs() < 1e-9);
        assert!(fit.used < 560 && fit.used > 500, "{fit:?}");
    }

    #[test]
    fn too_few_observations_give_no_fit() {
        let obs = vec![(UnitQuaternion::identity(), Vector3::x()); 5];
        assert!(fit_bone(&obs, &BoneFitSettings::default()).is_none());
    }
}
