//! The plank frame of paper section 2.3. While all sensors lie still on one
//! rigid plank they share one orientation, the plank frame P, whatever each
//! filter believes. Filter i reports `q_i`: sensor → its own earth frame E_i
//! (z up, heading its own). At the plank, sensor = P, so `q_i(plank)` is
//! P → E_i, and with the known `plank_to_kinect` (P → camera) every filter's
//! earth frame is tied to the camera:
//!
//! `E_i → camera = plank_to_kinect ⊗ q_i(plank)*`,
//! `sensor_i(t) → camera = plank_to_kinect ⊗ q_i(plank)* ⊗ q_i(t)`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::imu::ImuSample;

/// The rotation that carries filter i's earth frame into the camera frame.
pub fn earth_to_camera(
    plank_to_kinect: UnitQuaternion<f64>,
    at_plank: UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    plank_to_kinect * at_plank.inverse()
}

/// The mean of rotations that lie close together (a still sensor's
/// estimates over an interval): the normalised sum after putting every
/// quaternion in the hemisphere of the first. For spreads of a few degrees
/// this equals the eigenvector mean of Markley et al. (2007) to second order.
/// `None` for no rotations.
pub fn mean_rotation(rotations: &[UnitQuaternion<f64>]) -> Option<UnitQuaternion<f64>> {
    let first = rotations.first()?.into_inner();
    let sum = rotations
        .iter()
        .fold(Quaternion::new(0.0, 0.0, 0.0, 0.0), |acc, q| {
            let q = q.into_inner();
            if q.dot(&first) < 0.0 {
                acc - q
            } else {
                acc + q
            }
        });
    (sum.norm() > 0.0).then(|| UnitQuaternion::new_normalize(sum))
}

/// When the plank interval is not given: what "all sensors lie still on one
/// plank" looks like in the data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlankDetection {
    /// Length of the windows tested, seconds.
    pub window_s: f64,
    /// Step between window starts, seconds.
    pub step_s: f64,
    /// Largest mean gyro norm of a still sensor, rad/s (above bias and
    /// noise of MEMS gyros, far below any handling).
    pub max_gyro_rad_s: f64,
    /// Largest standard deviation of a still sensor's acceleration norm, m/s².
    pub max_acc_std_m_s2: f64,
    /// Largest angle between two sensors' gravity directions, degrees: on
    /// one plank they share one orientation, on a body they do not.
    pub max_disagreement_deg: f64,
}

impl Default for PlankDetection {
    fn default() -> Self {
        Self {
            window_s: 1.0,
            step_s: 0.25,
            max_gyro_rad_s: 0.05,
            max_acc_std_m_s2: 0.15,
            max_disagreement_deg: 5.0,
        }
    }
}

/// The first stretch of the session in which every sensor is still and all
/// sensors feel gravity along the same axis: the plank (paper 2.3). Each
/// sensor comes as (session-clock times, samples). Returns the union of the
/// first run of consecutive qualifying windows.
pub fn detect_plank(
    sensors: &[(&[f64], &[ImuSample])],
    settings: &PlankDetection,
) -> Option<(f64, f64)> {
    let start = sensors
        .iter()
        .filter_map(|(t, _)| t.first())
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let end = sensors
        .iter()
        .filter_map(|(t, _)| t.last())
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut run: Option<(f64, f64)> = None;
    let mut t = start;
    while t + settings.window_s <= end {
        let window = (t, t + settings.window_s);
        if plank_like(sensors, window, settings) {
            run = Some(run.map_or(window, |(s, _)| (s, window.1)));
        } else if run.is_some() {
            break;
        }
        t += settings.step_s;
    }
    run
}

fn plank_like(
    sensors: &[(&[f64], &[ImuSample])],
    window: (f64, f64),
    settings: &PlankDetection,
) -> bool {
    let Some(directions) = still_gravity(sensors, window, settings) else {
        return false;
    };
    let limit = settings.max_disagreement_deg.to_radians();
    directions.iter().all(|d| d.angle(&directions[0]) <= limit)
}

/// Whether every sensor lies still over `window` (session clock), by the
/// thresholds of `settings`; the orientation agreement is not asked for.
pub fn all_still(
    sensors: &[(&[f64], &[ImuSample])],
    window: (f64, f64),
    settings: &PlankDetection,
) -> bool {
    still_gravity(sensors, window, settings).is_some()
}

/// Each sensor's mean accelerometer vector over `window` when every sensor
/// is still there, `None` when one moves or has too few samples.
fn still_gravity(
    sensors: &[(&[f64], &[ImuSample])],
    window: (f64, f64),
    settings: &PlankDetection,
) -> Option<Vec<Vector3<f64>>> {
    sensors
        .iter()
        .map(|(times, samples)| {
            let inside: Vec<&ImuSample> = times
                .iter()
                .zip(samples.iter())
                .filter(|(t, _)| (window.0..=window.1).contains(*t))
                .map(|(_, s)| s)
                .filter(|s| s.acc.iter().chain(s.gyr.iter()).all(|c| c.is_finite()))
                .collect();
            if inside.len() < 3 {
                return None;
            }
            let n = inside.len() as f64;
            let gyro = inside.iter().map(|s| s.gyr.norm()).sum::<f64>() / n;
            let norms: Vec<f64> = inside.iter().map(|s| s.acc.norm()).collect();
            let mean_norm = norms.iter().sum::<f64>() / n;
            let std = (norms.iter().map(|a| (a - mean_norm).powi(2)).sum::<f64>() / n).sqrt();
            let still = gyro <= settings.max_gyro_rad_s && std <= settings.max_acc_std_m_s2;
            still.then(|| inside.iter().map(|s| s.acc).sum::<Vector3<f64>>() / n)
        })
        .collect()
}

/// A still sensor's gyroscope bias: the mean rate over the samples (times
/// on any one clock) within `interval`, where the sensor does not turn, so
/// the mean is the bias and the noise averages away (0.1°/s of white noise
/// at 256 Hz over 2 s leaves 0.005°/s). Non-finite rates are skipped;
/// `None` when no sample lies in the interval.
pub fn gyro_bias_at_rest(
    times: &[f64],
    samples: &[ImuSample],
    interval: (f64, f64),
) -> Option<Vector3<f64>> {
    let (sum, count) = times
        .iter()
        .zip(samples)
        .filter(|(t, s)| {
            (interval.0..=interval.1).contains(*t) && s.gyr.iter().all(|c| c.is_finite())
        })
        .fold((Vector3::zeros(), 0usize), |(sum, n), (_, s)| {
            (sum + s.gyr, n + 1)
        });
    (count > 0).then(|| sum / count as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still(t0: f64, t1: f64, acc: Vector3<f64>, moving_until: f64) -> (Vec<f64>, Vec<ImuSample>) {
        let times: Vec<f64> = (0..)
            .map(|k| t0 + k as f64 / 100.0)
            .take_while(|t| *t <= t1)
            .collect();
        let samples = times
            .iter()
            .map(|&t| {
                let gyr = if t < moving_until {
                    Vector3::new(0.5 * (3.0 * t).sin(), 0.3, 0.0)
                } else {
                    Vector3::new(0.002, -0.001, 0.003)
                };
                ImuSample::new(t, acc, gyr)
            })
            .collect();
        (times, samples)
    }

    #[test]
    fn filters_with_different_headings_agree_in_the_camera_frame() {
        // Two sensors on the plank: each filter started with its own heading.
        let plank_to_kinect = UnitQuaternion::from_euler_angles(-1.2, 0.3, 0.8);
        let heading_a = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4);
        let heading_b = UnitQuaternion::from_euler_angles(0.0, 0.0, -2.1);
        let plank_in_earth = UnitQuaternion::from_euler_angles(0.05, -0.02, 0.0);
        let (at_plank_a, at_plank_b) = (heading_a * plank_in_earth, heading_b * plank_in_earth);
        // Later both sensors turn by the same rotation in the world.
        let turn = UnitQuaternion::from_euler_angles(0.7, 0.1, -0.3);
        let now_a = heading_a * turn * plank_in_earth;
        let now_b = heading_b * turn * plank_in_earth;
        let cam_a = earth_to_camera(plank_to_kinect, at_plank_a) * now_a;
        let cam_b = earth_to_camera(plank_to_kinect, at_plank_b) * now_b;
        assert!(cam_a.angle_to(&cam_b) < 1e-12);
        // At the plank itself, the sensor frame is the plank frame.
        let at_plank_cam = earth_to_camera(plank_to_kinect, at_plank_a) * at_plank_a;
        assert!(at_plank_cam.angle_to(&plank_to_kinect) < 1e-12);
    }

    #[test]
    fn mean_of_close_rotations_ignores_the_sign_of_each_quaternion() {
        let centre = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let spread: Vec<_> = [-0.01, 0.0, 0.01]
            .iter()
            .map(|d| centre * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *d))
            .collect();
        let mut flipped = spread.clone();
        flipped[1] = UnitQuaternion::new_unchecked(-flipped[1].into_inner());
        let mean = mean_rotation(&flipped).unwrap();
        assert!(mean.angle_to(&centre) < 1e-12);
        assert!(mean_rotation(&[]).is_none());
    }

    #[test]
    fn the_plank_is_where_all_are_still_and_agree_on_gravity() {
        let up = Vector3::new(0.0, 0.0, 9.81);
        // Two sensors handled until 2 s, still on the plank from 2 s to 6 s;
        // then a third phase where both are still but strapped differently.
        let (ta, a) = still(0.0, 6.0, up, 2.0);
        let (tb, b) = still(0.3, 6.0, up, 2.0);
        let plank = detect_plank(&[(&ta, &a), (&tb, &b)], &PlankDetection::default()).unwrap();
        assert!(plank.0 >= 2.0 && plank.0 <= 2.3, "{plank:?}");
        assert!(plank.1 >= 5.5 && plank.1 <= 6.0, "{plank:?}");
        let tilted = Vector3::new(9.81, 0.0, 0.0);
        let (tc, c) = still(0.0, 6.0, tilted, 0.0);
        assert_eq!(
            detect_plank(&[(&ta, &a), (&tc, &c)], &PlankDetection::default()),
            None
        );
    }

    #[test]
    fn a_known_gyro_bias_is_recovered_within_a_tenth_of_a_degree_per_second() {
        use crate::rng::Rng;
        let bias = Vector3::new(0.4, -0.7, 0.25).map(f64::to_radians);
        let mut rng = Rng::stream(3, "gyro_bias");
        // 3 s at 256 Hz with the realistic preset's noise (0.0017 rad/s),
        // every 50th sample dropped to NaN; the interval is the middle 2 s.
        let samples: Vec<ImuSample> = (0..768)
            .map(|k| {
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.0017;
                let gyr = match k % 50 {
                    0 => Vector3::repeat(f64::NAN),
                    _ => bias + noise,
                };
                ImuSample {
                    time_s: k as f64 / 256.0,
                    acc: Vector3::new(0.0, 0.0, 9.81),
                    gyr,
                }
            })
            .collect();
        let times: Vec<f64> = samples.iter().map(|s| s.time_s + 100.0).collect();
        let found = gyro_bias_at_rest(&times, &samples, (100.5, 102.5)).unwrap();
        assert!((found - bias).norm().to_degrees() < 0.1, "{found:?}");
        assert!(gyro_bias_at_rest(&times, &samples, (0.0, 1.0)).is_none());
    }
}
