//! The torso joint's path: the camera gives it absolutely but at
//! 30 Hz with centimetre noise, outliers and drop-outs; the torso sensor's
//! accelerometer, turned into the camera frame and relieved of gravity,
//! gives its second derivative at 256 Hz. A Kalman filter per axis with
//! state (position, velocity, accelerometer bias) is driven by the sensor
//! and corrected by every camera frame whose innovation is within a gate;
//! a Rauch–Tung–Striebel pass backward then gives every instant the frames
//! after it too. The result is smooth where the camera jitters, has no lag
//! (a low-pass of the camera alone would trail every jump by its window)
//! and bridges short tracking losses on the sensor.
//!
//! The sensor sits on the chest, a hand's width from the camera's torso
//! joint; the lever arm's tangential and centripetal accelerations (about
//! 0.1 m/s² for trunk rates of 1 rad/s) and the filter's tilt error (2° is
//! 0.3 m/s² of gravity leaking in) are slow next to the camera's rate, so
//! they go into the process noise and the bias state rather than a model.
//!
//! Written here: three decoupled 3-state filters with a smoother are a few
//! dozen lines of nalgebra, and no Kalman crate carries the RTS pass.

use nalgebra::{Matrix3, RowVector3, Vector3};

/// Settings, with units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorsoSettings {
    /// Acceleration error, m/s² per √Hz: sensor noise plus the lever arm
    /// and tilt effects above.
    pub acceleration_noise: f64,
    /// How fast the accelerometer's error (bias, gravity leak) may wander,
    /// m/s² per √s.
    pub bias_walk: f64,
    /// Spread of one camera frame's torso joint, metres.
    pub camera_sd_m: f64,
    /// Camera frames further than this many standard deviations from the
    /// prediction are left out.
    pub gate_sigmas: f64,
    /// Positions are given only within this of a used camera frame,
    /// seconds: beyond it the double integral is no longer a position.
    pub bridge_s: f64,
}

impl Default for TorsoSettings {
    fn default() -> Self {
        Self {
            acceleration_noise: 0.5,
            bias_walk: 0.05,
            camera_sd_m: 0.01,
            gate_sigmas: 4.0,
            bridge_s: 2.0,
        }
    }
}

/// One accelerometer reading of the torso sensor in the camera frame with
/// gravity removed: the torso's acceleration, m/s², session clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorsoAcceleration {
    /// Time of the reading, s, session clock.
    pub time_s: f64,
    /// The torso's acceleration, m/s², camera frame, gravity removed.
    pub acc: Vector3<f64>,
}

/// One camera frame's torso joint, metres, session clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorsoSighting {
    /// Time of the camera frame, s, session clock.
    pub time_s: f64,
    /// The torso joint's position, metres, camera frame.
    pub position: Vector3<f64>,
}

/// The fused path at the accelerometer's instants.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TorsoPath {
    /// The accelerometer's instants, s, session clock.
    pub time_s: Vec<f64>,
    /// `None` farther than `bridge_s` from any camera frame used.
    pub position: Vec<Option<Vector3<f64>>>,
    /// Camera frames that passed the gate and entered the filter.
    pub used: usize,
    /// Camera frames left out by the gate (farther than `gate_sigmas` from the prediction) or not finite.
    pub rejected: usize,
}

/// The filters' state at one instant: each axis's (position, velocity,
/// bias), and their covariance. The three filters share one: it depends on
/// the steps and on which camera frames were used, never on the values,
/// and a frame is used on every axis or none.
type State = ([Vector3<f64>; 3], Matrix3<f64>);

/// The torso's path from the accelerations (time order) and the camera's
/// sightings (time order). Empty when either is empty.
pub fn fuse_torso(
    accelerations: &[TorsoAcceleration],
    sightings: &[TorsoSighting],
    settings: &TorsoSettings,
) -> TorsoPath {
    let mut path = TorsoPath::default();
    let (Some(first), Some(first_acc)) = (sightings.first(), accelerations.first()) else {
        return path;
    };
    let h = RowVector3::new(1.0, 0.0, 0.0);
    let r = settings.camera_sd_m.powi(2);
    let gate = settings.gate_sigmas.powi(2);
    // Start at the first frame, at rest, with a loose velocity and bias.
    let start_cov = Matrix3::from_diagonal(&Vector3::new(r, 1.0, 1.0));
    let mut state: State = (
        std::array::from_fn(|k| Vector3::new(first.position[k], 0.0, 0.0)),
        start_cov,
    );
    // Only the posteriors are kept: the smoother predicts each prior
    // again from the posterior before it, the same arithmetic as here.
    let mut posteriors: Vec<State> = Vec::with_capacity(accelerations.len());
    // The used frames' times, one entry for each run of samples that last
    // saw the same frame.
    let mut used_times: Vec<f64> = Vec::new();
    let mut next_sighting = sightings.partition_point(|s| s.time_s < first_acc.time_s);
    let mut previous: Option<&TorsoAcceleration> = None;
    let mut used_at: Option<f64> = None;
    for sample in accelerations {
        state = predict(&state, previous, sample, settings).1;
        let (x, p) = &mut state;
        // Camera frames up to this sample correct it (at most one sample
        // early, 4 ms at 256 Hz, well inside the camera's own jitter).
        while let Some(seen) = sightings.get(next_sighting) {
            if seen.time_s > sample.time_s {
                break;
            }
            next_sighting += 1;
            let s = (h * *p * h.transpose())[0] + r;
            let innovations: [f64; 3] = std::array::from_fn(|k| seen.position[k] - (h * x[k])[0]);
            let distance: f64 = innovations.iter().map(|y| y * y / s).sum();
            // The three axes' squared normalised innovations, summed,
            // against the gate on each.
            if !distance.is_finite() || distance > gate * 3.0 {
                path.rejected += 1;
                continue;
            }
            let gain = *p * h.transpose() / s;
            for (x, y) in x.iter_mut().zip(innovations) {
                *x += gain * y;
            }
            let keep = Matrix3::identity() - gain * h;
            *p = keep * *p * keep.transpose() + gain * gain.transpose() * r;
            path.used += 1;
            used_at = Some(seen.time_s);
        }
        posteriors.push(state);
        if let Some(t) = used_at {
            if used_times.last() != Some(&t) {
                used_times.push(t);
            }
        }
        previous = Some(sample);
    }
    path.time_s = accelerations.iter().map(|a| a.time_s).collect();
    let mut position = vec![None; accelerations.len()];
    smooth(&posteriors, accelerations, settings, |k, (x, _)| {
        position[k] = near_a_frame(&used_times, path.time_s[k], settings.bridge_s)
            .then(|| Vector3::new(x[0][0], x[1][0], x[2][0]));
    });
    path.position = position;
    path
}

/// One step of the filters from the state at the sample before
/// (`previous`; `None` at the first sample) to `sample`: the transition
/// and the prior.
fn predict(
    (x, p): &State,
    previous: Option<&TorsoAcceleration>,
    sample: &TorsoAcceleration,
    settings: &TorsoSettings,
) -> (Matrix3<f64>, State) {
    let dt = previous.map_or(0.0, |p| (sample.time_s - p.time_s).max(0.0));
    let acc = previous.map_or(sample.acc, |p| (p.acc + sample.acc) * 0.5);
    let f = Matrix3::new(1.0, dt, -0.5 * dt * dt, 0.0, 1.0, -dt, 0.0, 0.0, 1.0);
    let q = process_noise(dt, settings);
    let x = std::array::from_fn(|k| f * x[k] + Vector3::new(0.5 * dt * dt, dt, 0.0) * acc[k]);
    (f, (x, f * *p * f.transpose() + q))
}

/// Process noise of one step: white acceleration error integrated over
/// position and velocity, and the bias's random walk.
fn process_noise(dt: f64, settings: &TorsoSettings) -> Matrix3<f64> {
    let a = settings.acceleration_noise.powi(2);
    let b = settings.bias_walk.powi(2) * dt;
    Matrix3::new(
        a * dt.powi(3) / 3.0,
        a * dt.powi(2) / 2.0,
        0.0,
        a * dt.powi(2) / 2.0,
        a * dt,
        0.0,
        0.0,
        0.0,
        b,
    )
}

/// Rauch–Tung–Striebel backward over every axis: gives `each` the
/// smoothed state of every sample, last first. `posteriors` are the
/// filters' at each of `accelerations`.
fn smooth(
    posteriors: &[State],
    accelerations: &[TorsoAcceleration],
    settings: &TorsoSettings,
    mut each: impl FnMut(usize, &State),
) {
    let Some((last, before)) = posteriors.split_last() else {
        return;
    };
    let mut next = *last;
    each(before.len(), &next);
    for (k, posterior) in before.iter().enumerate().rev() {
        let (f, (x_prior, p_prior)) = predict(
            posterior,
            Some(&accelerations[k]),
            &accelerations[k + 1],
            settings,
        );
        let (x, p) = posterior;
        next = match p_prior.try_inverse() {
            Some(inverse) => {
                let gain = p * f.transpose() * inverse;
                let (x_next, p_next) = next;
                (
                    std::array::from_fn(|axis| x[axis] + gain * (x_next[axis] - x_prior[axis])),
                    p + gain * (p_next - p_prior) * gain.transpose(),
                )
            }
            None => *posterior,
        };
        each(k, &next);
    }
}

/// Whether a used frame lies within `bridge_s` of `t` (`times` sorted).
fn near_a_frame(times: &[f64], t: f64, bridge_s: f64) -> bool {
    let i = times.partition_point(|&x| x < t);
    let before = i.checked_sub(1).map(|j| t - times[j]);
    let after = times.get(i).map(|x| x - t);
    before.into_iter().chain(after).any(|d| d <= bridge_s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A torso bobbing and drifting (a jump-like vertical motion) sampled
    /// at 256 Hz with a biased, noisy accelerometer; the camera sees it at
    /// 30 Hz with 1 cm of noise, an outlier and a 1.5 s loss.
    fn scene() -> (
        Vec<TorsoAcceleration>,
        Vec<TorsoSighting>,
        impl Fn(f64) -> Vector3<f64>,
    ) {
        let truth = |t: f64| {
            Vector3::new(
                0.3 * (0.4 * t).sin(),
                0.9 + 0.15 * (3.0 * t).sin().powi(2),
                2.5 + 0.1 * t,
            )
        };
        let acceleration = |t: f64| {
            // d²/dt² of the truth above.
            Vector3::new(
                -0.3 * 0.16 * (0.4 * t).sin(),
                0.15 * 2.0 * 9.0 * (6.0 * t).cos(),
                0.0,
            )
        };
        let mut rng = Rng::stream(5, "torso");
        let bias = Vector3::new(0.08, -0.12, 0.05);
        let accelerations = (0..(20.0 * 256.0) as usize)
            .map(|k| {
                let t = k as f64 / 256.0;
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.05;
                TorsoAcceleration {
                    time_s: t,
                    acc: acceleration(t) + bias + noise,
                }
            })
            .collect();
        let sightings = (0..600)
            .map(|k| k as f64 / 30.0)
            .filter(|t| !(10.0..11.5).contains(t))
            .map(|t| {
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.01;
                let outlier = if (t - 5.0).abs() < 0.01 {
                    Vector3::new(0.0, 0.3, 0.0)
                } else {
                    Vector3::zeros()
                };
                TorsoSighting {
                    time_s: t,
                    position: truth(t) + noise + outlier,
                }
            })
            .collect();
        (accelerations, sightings, truth)
    }

    fn rms(values: impl Iterator<Item = f64>) -> f64 {
        let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
        (sum / n as f64).sqrt()
    }

    #[test]
    fn the_path_is_smoother_than_the_camera_and_bridges_its_loss() {
        let (accelerations, sightings, truth) = scene();
        let path = fuse_torso(&accelerations, &sightings, &TorsoSettings::default());
        assert_eq!(path.rejected, 1, "the 30 cm outlier");
        let fused_error = rms(path
            .time_s
            .iter()
            .zip(&path.position)
            .filter(|(t, _)| **t > 1.0)
            .map(|(&t, p)| (p.unwrap() - truth(t)).norm()));
        let camera_error = rms(sightings
            .iter()
            .filter(|s| s.time_s > 1.0 && (s.time_s - 5.0).abs() > 0.01)
            .map(|s| (s.position - truth(s.time_s)).norm()));
        // 1 cm per axis is 1.7 cm in 3-D for the camera; fused at under
        // half of that, loss included (the settings allow for 0.5 m/s² of
        // acceleration error, ten times this scene's, so the camera keeps
        // much of its say).
        assert!(camera_error > 0.015, "{camera_error}");
        assert!(
            fused_error < 0.5 * camera_error,
            "fused {fused_error} m, camera {camera_error} m"
        );
        let in_loss = rms(path
            .time_s
            .iter()
            .zip(&path.position)
            .filter(|(t, _)| (10.0..11.5).contains(*t))
            .map(|(&t, p)| (p.unwrap() - truth(t)).norm()));
        assert!(in_loss < 0.02, "{in_loss} m through the 1.5 s loss");
    }

    #[test]
    fn the_path_does_not_lag_a_jump() {
        // The vertical motion's peak speed is 1.35 m/s: a 30 ms lag would
        // put the fused height 4 cm behind. The error at the fastest
        // instants stays at the noise level.
        let (accelerations, sightings, truth) = scene();
        let path = fuse_torso(&accelerations, &sightings, &TorsoSettings::default());
        let fastest = rms(path
            .time_s
            .iter()
            .zip(&path.position)
            .filter(|(t, _)| **t > 1.0 && (6.0 * **t).sin().abs() > 0.95)
            .map(|(&t, p)| (p.unwrap().y - truth(t).y).abs()));
        assert!(fastest < 0.006, "{fastest} m at the fastest instants");
    }

    #[test]
    fn far_from_any_frame_there_is_no_position() {
        let (accelerations, sightings, _) = scene();
        let early: Vec<TorsoSighting> = sightings.into_iter().filter(|s| s.time_s < 5.0).collect();
        let path = fuse_torso(&accelerations, &early, &TorsoSettings::default());
        let t_last = path
            .time_s
            .iter()
            .zip(&path.position)
            .filter(|(_, p)| p.is_some())
            .map(|(t, _)| *t)
            .fold(0.0, f64::max);
        assert!(
            (t_last - (early.last().unwrap().time_s + 2.0)).abs() < 0.01,
            "{t_last}"
        );
        assert!(fuse_torso(&accelerations, &[], &TorsoSettings::default())
            .position
            .is_empty());
    }
}
