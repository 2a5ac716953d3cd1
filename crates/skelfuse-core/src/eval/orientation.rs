//! Orientation error metrics of the BROAD benchmark (Laidig et al., Data
//! 6(7):72, 2021): total, heading and inclination RMSE of an estimated
//! orientation against an optical ground truth, over the movement phase.
//!
//! Both orientations rotate sensor-frame vectors into one earth frame with z
//! up. The error quaternion is taken in the earth frame,
//! `e = q_est ⊗ q_truth⁻¹`, and split into a rotation about the vertical
//! (heading) and the rest (inclination).

use nalgebra::{UnitQuaternion, Vector3};

/// RMSE in degrees of the three BROAD error angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrientationErrors {
    /// RMSE of the total error angle (2·acos|w|), degrees.
    pub total_deg: f64,
    /// RMSE of the heading error (rotation about the vertical), degrees.
    pub heading_deg: f64,
    /// RMSE of the inclination error (the rest of the rotation), degrees.
    pub inclination_deg: f64,
    /// Samples that entered the RMSE (movement phase, both orientations known).
    pub samples: usize,
    /// The constant heading offset removed before the RMSE, degrees (zero
    /// unless heading alignment was asked for).
    pub heading_offset_deg: f64,
}

/// One sample of the comparison: the estimate, the truth (`None` where the
/// optical system lost the markers) and whether it is in the movement phase.
#[derive(Debug, Clone, Copy)]
pub struct Paired {
    /// Estimated orientation, sensor → earth frame of the truth (z up).
    pub estimate: UnitQuaternion<f64>,
    /// True orientation, sensor → earth frame (z up); `None` where the optical system lost the markers.
    pub truth: Option<UnitQuaternion<f64>>,
    /// Whether the sample is in the movement phase, the only samples scored.
    pub movement: bool,
}

/// Why an estimate and a truth could not be paired row by row. Rows count
/// from 0 (the first data row).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PairingError {
    #[error(
        "the estimate has {estimate} rows but the truth has {truth}: one row per sample is needed"
    )]
    /// The estimate and the truth have different numbers of rows.
    RowCount {
        /// Rows of the estimate.
        estimate: usize,
        /// Rows of the ground truth.
        truth: usize,
    },
    /// A row's time differs between estimate and truth by more than the tolerance.
    #[error("data row {row}: time {estimate} in the estimate but {truth} in the truth")]
    TimeMismatch {
        /// The data row, from 0.
        row: usize,
        /// The estimate's time at that row, s.
        estimate: f64,
        /// The truth's time at that row, s.
        truth: f64,
    },
    /// A row of the estimate has no orientation.
    #[error("data row {row}: the estimate has no orientation")]
    MissingEstimate {
        /// The truth row (from 0) with no estimate.
        row: usize,
    },
}

/// Pairs an estimate with a truth recorded at the same samples, row by row,
/// after turning the estimate's earth frame into the truth's
/// (`estimate_to_truth_earth ⊗ q_est`).
pub fn pair_by_row(
    estimate: (&[f64], &[Option<UnitQuaternion<f64>>]),
    truth: (&[f64], &[Option<UnitQuaternion<f64>>]),
    movement: &[bool],
    estimate_to_truth_earth: UnitQuaternion<f64>,
    time_tolerance_s: f64,
) -> Result<Vec<Paired>, PairingError> {
    let (est_t, est_q) = estimate;
    let (truth_t, truth_q) = truth;
    if est_t.len() != truth_t.len() {
        return Err(PairingError::RowCount {
            estimate: est_t.len(),
            truth: truth_t.len(),
        });
    }
    (0..est_t.len())
        .map(|row| {
            if (est_t[row] - truth_t[row]).abs() > time_tolerance_s {
                return Err(PairingError::TimeMismatch {
                    row,
                    estimate: est_t[row],
                    truth: truth_t[row],
                });
            }
            let q = est_q[row].ok_or(PairingError::MissingEstimate { row })?;
            Ok(Paired {
                estimate: estimate_to_truth_earth * q,
                truth: truth_q[row],
                movement: movement.get(row).copied().unwrap_or(false),
            })
        })
        .collect()
}

/// The BROAD errors over the movement samples. With `align_heading`, one
/// constant heading offset (the circular mean of the signed heading error) is
/// removed first: a 6-axis filter cannot observe heading, so only its change
/// over the trial is an error.
pub fn orientation_errors(samples: &[Paired], align_heading: bool) -> Option<OrientationErrors> {
    let errors: Vec<UnitQuaternion<f64>> = samples
        .iter()
        .filter(|p| p.movement)
        .filter_map(|p| p.truth.map(|truth| p.estimate * truth.inverse()))
        .collect();
    if errors.is_empty() {
        return None;
    }
    let offset = if align_heading {
        mean_heading(&errors)
    } else {
        0.0
    };
    let undo = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -offset);
    let (mut total, mut heading, mut inclination) = (0.0, 0.0, 0.0);
    for e in &errors {
        let (t, h, i) = error_angles(&(undo * e));
        total += t * t;
        heading += h * h;
        inclination += i * i;
    }
    let n = errors.len() as f64;
    Some(OrientationErrors {
        total_deg: (total / n).sqrt().to_degrees(),
        heading_deg: (heading / n).sqrt().to_degrees(),
        inclination_deg: (inclination / n).sqrt().to_degrees(),
        samples: errors.len(),
        heading_offset_deg: offset.to_degrees(),
    })
}

/// Total, heading and inclination angle (radians) of one earth-frame error
/// quaternion, as BROAD defines them: 2·acos|w|, 2·atan(|z|/|w|),
/// 2·acos√(w² + z²).
pub fn error_angles(e: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let (w, z) = (e.w.abs(), e.k.abs());
    let total = 2.0 * w.min(1.0).acos();
    let heading = 2.0 * z.atan2(w);
    let inclination = 2.0 * (w * w + z * z).sqrt().min(1.0).acos();
    (total, heading, inclination)
}

/// The signed heading of an earth-frame error, radians in (−π, π]: the angle
/// of its rotation about the vertical.
fn signed_heading(e: &UnitQuaternion<f64>) -> f64 {
    // q and −q are one rotation: take the representative with w ≥ 0.
    let sign = if e.w < 0.0 { -1.0 } else { 1.0 };
    2.0 * (sign * e.k).atan2(sign * e.w)
}

fn mean_heading(errors: &[UnitQuaternion<f64>]) -> f64 {
    let (s, c) = errors
        .iter()
        .map(signed_heading)
        .fold((0.0, 0.0), |(s, c), h| (s + h.sin(), c + h.cos()));
    s.atan2(c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn about(axis: Vector3<f64>, deg: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians())
    }

    #[test]
    fn a_pure_heading_error_is_all_heading() {
        let (t, h, i) = error_angles(&about(Vector3::z(), 12.0));
        assert_relative_eq!(t.to_degrees(), 12.0, epsilon = 1e-12);
        assert_relative_eq!(h.to_degrees(), 12.0, epsilon = 1e-12);
        assert!(i.abs() < 1e-7);
    }

    #[test]
    fn a_pure_tilt_error_is_all_inclination() {
        let (t, h, i) = error_angles(&about(Vector3::new(1.0, 2.0, 0.0), 7.0));
        assert_relative_eq!(t.to_degrees(), 7.0, epsilon = 1e-12);
        assert!(h.abs() < 1e-12);
        assert_relative_eq!(i.to_degrees(), 7.0, epsilon = 1e-12);
    }

    #[test]
    fn heading_alignment_removes_a_constant_offset_only() {
        // Estimates = truth turned 40° about the vertical, plus a 3° tilt on
        // half of them: after alignment only the tilt remains.
        let truths: Vec<_> = (0..100)
            .map(|k| about(Vector3::new(0.3, -1.0, 0.4), k as f64 * 3.0))
            .collect();
        let samples: Vec<Paired> = truths
            .iter()
            .enumerate()
            .map(|(k, truth)| {
                let tilt = if k % 2 == 0 {
                    about(Vector3::x(), 3.0)
                } else {
                    UnitQuaternion::identity()
                };
                Paired {
                    estimate: tilt * about(Vector3::z(), 40.0) * truth,
                    truth: Some(*truth),
                    movement: true,
                }
            })
            .collect();
        let raw = orientation_errors(&samples, false).unwrap();
        assert!(raw.heading_deg > 35.0);
        let aligned = orientation_errors(&samples, true).unwrap();
        assert_relative_eq!(
            aligned.inclination_deg,
            (9.0f64 / 2.0).sqrt(),
            epsilon = 0.05
        );
        assert!(aligned.heading_deg < 0.2, "{aligned:?}");
        assert_relative_eq!(aligned.heading_offset_deg, 40.0, epsilon = 0.2);
    }

    #[test]
    fn rest_and_lost_markers_are_not_counted() {
        let q = about(Vector3::y(), 5.0);
        let samples = [
            Paired {
                estimate: q,
                truth: Some(UnitQuaternion::identity()),
                movement: true,
            },
            Paired {
                estimate: about(Vector3::y(), 90.0),
                truth: Some(UnitQuaternion::identity()),
                movement: false,
            },
            Paired {
                estimate: about(Vector3::y(), 90.0),
                truth: None,
                movement: true,
            },
        ];
        let e = orientation_errors(&samples, false).unwrap();
        assert_eq!(e.samples, 1);
        assert_relative_eq!(e.total_deg, 5.0, epsilon = 1e-12);
        assert!(orientation_errors(&samples[1..2], false).is_none());
    }

    #[test]
    fn pairing_checks_rows_and_times() {
        let q = Some(UnitQuaternion::identity());
        let ok = pair_by_row(
            (&[0.0, 1.0], &[q, q]),
            (&[0.0, 1.0], &[q, None]),
            &[true, true],
            UnitQuaternion::identity(),
            1e-6,
        )
        .unwrap();
        assert_eq!(ok.len(), 2);
        assert_eq!(ok[1].truth, None);
        let e = pair_by_row(
            (&[0.0], &[q]),
            (&[0.0, 1.0], &[q, q]),
            &[true, true],
            UnitQuaternion::identity(),
            1e-6,
        );
        assert_eq!(
            e.unwrap_err(),
            PairingError::RowCount {
                estimate: 1,
                truth: 2
            }
        );
        let e = pair_by_row(
            (&[0.0, 1.1], &[q, q]),
            (&[0.0, 1.0], &[q, q]),
            &[true, true],
            UnitQuaternion::identity(),
            1e-6,
        );
        assert!(matches!(
            e.unwrap_err(),
            PairingError::TimeMismatch { row: 1, .. }
        ));
        let e = pair_by_row(
            (&[0.0], &[None]),
            (&[0.0], &[q]),
            &[true],
            UnitQuaternion::identity(),
            1e-6,
        );
        assert_eq!(e.unwrap_err(), PairingError::MissingEstimate { row: 0 });
    }

    #[test]
    fn sign_of_the_quaternion_does_not_matter() {
        let e = about(Vector3::new(0.2, 0.1, 1.0), 30.0);
        let flipped = UnitQuaternion::new_unchecked(-e.into_inner());
        assert_eq!(error_angles(&e), error_angles(&flipped));
        assert_relative_eq!(
            signed_heading(&e),
            signed_heading(&flipped),
            epsilon = 1e-15
        );
    }
}
