//! Drift correction from the camera: the Kinect sees each limb
//! bone's direction, absolutely but noisily; the sensor's orientation is
//! smooth but drifts (gyro bias left after the plank, scale errors, the
//! accelerometer's tilt pull during fast motion, heading unobserved by a
//! 6-axis filter). A small error-state Kalman filter per sensor estimates the
//! camera-frame rotation δ(t) that takes the sensor's orientation onto what
//! the camera shows, `R'(t) = exp(δ(t))·R(t)`:
//!
//! - state δ (rotation vector, camera frame) and its rate: δ follows its
//!   rate and walks a little on its own, the rate walks as a gyro's bias
//!   does (an integrated random walk), so a heading that drifts by hundreds
//!   of degrees over an hour is followed without following the camera's
//!   noise on a minute;
//! - each confident camera frame observes the bone direction u; the
//!   prediction is exp(δ)·R·b (b the bone in the sensor frame), so the
//!   innovation, in the plane across the bone, is linear in δ with
//!   H = −`[p]×` (the rotation about the bone itself is not observed by one
//!   bone, and stays where the gyro put it);
//! - a frame is used only when both joints are tracked (confidence 1), the
//!   seen length is plausible and the innovation lies within a χ² gate, so
//!   outliers, wrong-direction knees and occlusions fall back on the IMU.
//!
//! The forward pass is causal, what a live view runs. Offline, the recording
//! is complete, and a Rauch–Tung–Striebel pass backward gives every instant
//! the frames after it as well: no lag, and a drift is taken out evenly
//! instead of in a saw-tooth behind each frame.
//!
//! Written here rather than taken from a crate: the filter is 6 states with
//! a rank-2 measurement, a few dozen lines on nalgebra; the Kalman crates
//! offer generic dense filters without the smoother or the gating we need.

use crate::seek::Seeker;
use nalgebra::{
    Matrix2, Matrix2x3, Matrix2x6, Matrix3, Matrix6, Rotation3, UnitQuaternion, Vector2, Vector3,
    Vector6,
};

use super::track::RotationTrack;

/// Settings of the correction, with units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraAidSettings {
    /// How fast the orientation error may wander: random-walk density,
    /// degrees per √s. 0.3°/√s lets 10 s of drift grow about 1°, what the
    /// filters here drift in fast motion after the plank's bias is removed.
    pub drift_deg_per_sqrt_s: f64,
    /// How fast the orientation error's *rate* may wander: the gyro bias's
    /// random walk, degrees per second per √s. A bias that wanders
    /// integrates into a heading error growing as t^1.5 (hundreds of degrees
    /// in an hour at 0.002-0.005 °/s/√s, consumer MEMS gyros), which a
    /// random walk of the error alone cannot follow without following the
    /// camera's noise too; the error's rate is a second state.
    pub rate_drift_deg_per_s_sqrt_s: f64,
    /// The rate's spread at the start, degrees per second: what is left of
    /// the gyro bias after the plank or stand measured it.
    pub initial_rate_sd_deg_s: f64,
    /// Spread of one camera frame's bone direction, degrees (joint-centre
    /// noise of 2–4 cm on a 20–45 cm bone, and correlated over several
    /// frames, hence more than one frame's white noise).
    pub sighting_sd_deg: f64,
    /// Innovations beyond this many standard deviations (χ² with two degrees
    /// of freedom, as a radius) are left out.
    pub gate_sigmas: f64,
    /// A frame whose bone length differs from the fitted one by more than
    /// this fraction is left out (a joint jumped, or the tracker guessed).
    pub length_tolerance: f64,
    /// The correction starts at zero with this spread, degrees.
    pub initial_sd_deg: f64,
    /// `Some(up)` (camera frame): correct only the heading, the rotation
    /// about the vertical, which gravity leaves unobserved; the filter's
    /// tilt, held by the accelerometer, is better than the camera's.
    /// `None`: all three axes.
    pub heading_only: Option<Vector3<f64>>,
}

impl Default for CameraAidSettings {
    fn default() -> Self {
        Self {
            drift_deg_per_sqrt_s: 0.3,
            rate_drift_deg_per_s_sqrt_s: 0.005,
            initial_rate_sd_deg_s: 0.05,
            sighting_sd_deg: 6.0,
            gate_sigmas: 3.0,
            length_tolerance: 0.2,
            initial_sd_deg: 1.0,
            heading_only: None,
        }
    }
}

/// Causal (live) or forward–backward (offline) correction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum CameraAidPass {
    /// Each instant from the frames up to it.
    Causal,
    /// Each instant from the whole recording (Rauch–Tung–Striebel).
    Smoothed,
}

/// One camera frame's view of a bone: the vector from its proximal to its
/// distal joint, camera frame, metres, with the camera's constant error on
/// that bone already taken off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    /// Time of the camera frame, s, session clock.
    pub time_s: f64,
    /// The bone vector (proximal → distal joint), metres, camera frame, the camera's constant error taken off.
    pub bone_m: Vector3<f64>,
}

/// The correction of one sensor's orientation over time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Correction {
    /// Times of the frames the filter stepped through, session clock.
    pub time_s: Vec<f64>,
    /// δ at those times (rotation vector, camera frame, radians).
    pub delta: Vec<Vector3<f64>>,
    /// Frames used.
    pub used: usize,
    /// Frames left out by the gates.
    pub rejected: usize,
}

impl Correction {
    /// δ at `t`: linear between the filter's instants, held beyond its ends
    /// (the drift's last estimate is the best guess until the camera sees
    /// the bone again).
    pub fn at(&self, t: f64) -> Vector3<f64> {
        self.at_from(&mut Seeker::default(), t)
    }

    /// As [`Correction::at`], the instant found onward from where `seeker`
    /// last found one (the same instant, so the same rotation vector).
    pub fn at_from(&self, seeker: &mut Seeker, t: f64) -> Vector3<f64> {
        let (Some(first), Some(last)) = (self.time_s.first(), self.time_s.last()) else {
            return Vector3::zeros();
        };
        if t <= *first {
            return self.delta[0];
        }
        if t >= *last {
            return self.delta[self.delta.len() - 1];
        }
        let after = seeker.partition_point(&self.time_s, |x| x <= t);
        let (i, j) = (after - 1, after);
        let w = (t - self.time_s[i]) / (self.time_s[j] - self.time_s[i]);
        self.delta[i].lerp(&self.delta[j], w)
    }

    /// The track with every orientation corrected.
    pub fn apply(&self, track: &RotationTrack) -> RotationTrack {
        let mut corrected = track.clone();
        self.apply_in_place(&mut corrected);
        corrected
    }

    /// Every orientation of `track` corrected where it is, as
    /// [`Correction::apply`] without a second track.
    pub fn apply_in_place(&self, track: &mut RotationTrack) {
        let mut seeker = Seeker::default();
        for (&t, r) in track.time_s.iter().zip(&mut track.rotation) {
            *r = UnitQuaternion::from_scaled_axis(self.at_from(&mut seeker, t)) * *r;
        }
    }

    /// RMS of the correction over the filter's instants, degrees: how far
    /// the sensor's orientation is from the camera's view of its bone,
    /// drift and constant error alike.
    pub fn rms_deg(&self) -> f64 {
        if self.delta.is_empty() {
            return 0.0;
        }
        let sum: f64 = self.delta.iter().map(|d| d.norm_squared()).sum();
        (sum / self.delta.len() as f64).sqrt().to_degrees()
    }

    /// Largest correction, degrees.
    pub fn max_deg(&self) -> f64 {
        self.delta
            .iter()
            .map(|d| d.norm().to_degrees())
            .fold(0.0, f64::max)
    }
}

/// Filter state after one frame, kept for the backward pass. The
/// prediction before it is made again from the step before (the same
/// arithmetic, so the same bits): kept, it doubled the smoother's memory,
/// the largest thing an hour's drift correction holds.
struct Step {
    time_s: f64,
    /// Time since the step before, s (the prediction's transition).
    dt: f64,
    /// The estimate after the frame: the error δ and its rate.
    posterior: (Vector6<f64>, Matrix6<f64>),
}

/// How δ and its rate wander between frames.
#[derive(Debug, Clone, Copy)]
struct Wander {
    /// The axes δ may turn about.
    shape: Matrix3<f64>,
    /// δ's random walk, rad²/s.
    q: f64,
    /// Its rate's, rad²/s³.
    q_rate: f64,
}

impl Wander {
    /// The prediction `dt` after `(state, cov)`.
    fn predict(
        &self,
        (state, cov): &(Vector6<f64>, Matrix6<f64>),
        dt: f64,
    ) -> (Vector6<f64>, Matrix6<f64>) {
        // δ walks (q) and follows its rate, which walks too (q_rate): the
        // integrated random walk's covariance over dt.
        let f = transition(dt);
        let (q, q_rate) = (self.q, self.q_rate);
        let noise = blocks(
            &self.shape,
            q * dt + q_rate * dt.powi(3) / 3.0,
            q_rate * dt.powi(2) / 2.0,
            q_rate * dt,
        );
        (f * state, f * cov * f.transpose() + noise)
    }
}

/// The transition of δ and its rate over `dt`: δ += rate·dt.
fn transition(dt: f64) -> Matrix6<f64> {
    let mut f = Matrix6::identity();
    f.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&(Matrix3::identity() * dt));
    f
}

/// The two blocks `[[a, b], [b, c]]` of a 6×6 matrix, each times `shape`.
fn blocks(shape: &Matrix3<f64>, a: f64, b: f64, c: f64) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(shape * a));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(shape * b));
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(shape * b));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(shape * c));
    m
}

/// Estimates the correction of `track` (sensor → camera) from the camera's
/// sightings of the bone `bone_in_sensor` (sensor frame, metres). Sightings
/// where the track has no orientation within `max_gap_s` are skipped.
pub fn estimate_correction(
    track: &RotationTrack,
    bone_in_sensor: &Vector3<f64>,
    sightings: &[Sighting],
    max_gap_s: f64,
    pass: CameraAidPass,
    settings: &CameraAidSettings,
) -> Correction {
    let length = bone_in_sensor.norm();
    let mut correction = Correction::default();
    if !(length > 0.0 && length.is_finite()) {
        return correction;
    }
    let q = settings.drift_deg_per_sqrt_s.to_radians().powi(2);
    let q_rate = settings.rate_drift_deg_per_s_sqrt_s.to_radians().powi(2);
    let r = settings.sighting_sd_deg.to_radians().powi(2);
    let gate = settings.gate_sigmas.powi(2);
    let mut state = Vector6::zeros();
    // The axes the correction may turn about: a covariance confined to the
    // vertical (plus a trace, so the smoother can invert it) keeps every
    // update on it.
    let shape = match settings.heading_only.and_then(|up| up.try_normalize(1e-12)) {
        Some(up) => up * up.transpose() + Matrix3::identity() * 1e-9,
        None => Matrix3::identity(),
    };
    let wander = Wander { shape, q, q_rate };
    let mut cov = blocks(
        &shape,
        settings.initial_sd_deg.to_radians().powi(2),
        0.0,
        settings.initial_rate_sd_deg_s.to_radians().powi(2),
    );
    let mut last_time: Option<f64> = None;
    let mut steps: Vec<Step> = Vec::new();
    let mut seeker = Seeker::default();
    for sighting in sightings {
        let seen_length = sighting.bone_m.norm();
        let plausible = seen_length.is_finite()
            && (seen_length / length - 1.0).abs() <= settings.length_tolerance;
        let Some(rotation) = track.at_from(&mut seeker, sighting.time_s, max_gap_s) else {
            continue;
        };
        if !plausible {
            correction.rejected += 1;
            continue;
        }
        let dt = last_time.map_or(0.0, |t| (sighting.time_s - t).max(0.0));
        let prior = wander.predict(&(state, cov), dt);
        let delta: Vector3<f64> = prior.0.fixed_rows::<3>(0).into();
        let predicted = Rotation3::from_scaled_axis(delta) * (rotation * bone_in_sensor);
        let p = predicted.normalize();
        let u = sighting.bone_m / seen_length;
        let (e1, e2) = across(&p);
        let basis = Matrix2x3::from_rows(&[e1.transpose(), e2.transpose()]);
        let innovation: Vector2<f64> = basis * (u - p);
        // exp(δ + ε)·x ≈ x + ε × x near the prediction: ∂p/∂ε = −[p]×; the
        // rate is not seen directly.
        let mut h = Matrix2x6::zeros();
        h.fixed_view_mut::<2, 3>(0, 0)
            .copy_from(&(basis * (-p.cross_matrix())));
        let s = h * prior.1 * h.transpose() + Matrix2::identity() * r;
        let Some(s_inv) = s.try_inverse() else {
            correction.rejected += 1;
            continue;
        };
        if (innovation.transpose() * s_inv * innovation)[(0, 0)] > gate {
            correction.rejected += 1;
            continue;
        }
        let gain = prior.1 * h.transpose() * s_inv;
        state = prior.0 + gain * innovation;
        // Joseph form: the covariance stays symmetric and positive.
        let keep = Matrix6::identity() - gain * h;
        cov =
            keep * prior.1 * keep.transpose() + gain * (Matrix2::identity() * r) * gain.transpose();
        last_time = Some(sighting.time_s);
        correction.used += 1;
        steps.push(Step {
            time_s: sighting.time_s,
            dt,
            posterior: (state, cov),
        });
    }
    let estimates = match pass {
        CameraAidPass::Causal => steps
            .iter()
            .map(|s| s.posterior.0.fixed_rows::<3>(0).into())
            .collect(),
        CameraAidPass::Smoothed => smooth(&steps, &wander),
    };
    correction.time_s = steps.iter().map(|s| s.time_s).collect();
    correction.delta = estimates;
    correction
}

/// Rauch–Tung–Striebel for a random walk (transition = identity):
/// x_k^s = x_k + P_k·P_{k+1|k}⁻¹·(x_{k+1}^s − x_{k+1|k}).
fn smooth(steps: &[Step], wander: &Wander) -> Vec<Vector3<f64>> {
    let Some(last) = steps.last() else {
        return Vec::new();
    };
    let n = steps.len();
    let mut smoothed = vec![Vector6::zeros(); n];
    smoothed[n - 1] = last.posterior.0;
    for k in (0..n - 1).rev() {
        let (x, p) = steps[k].posterior;
        let next = &steps[k + 1];
        let (x_next_prior, p_next_prior) = wander.predict(&steps[k].posterior, next.dt);
        let gain = p_next_prior.try_inverse().map_or(Matrix6::zeros(), |inv| {
            p * transition(next.dt).transpose() * inv
        });
        smoothed[k] = x + gain * (smoothed[k + 1] - x_next_prior);
    }
    smoothed
        .iter()
        .map(|x| x.fixed_rows::<3>(0).into())
        .collect()
}

/// Two unit vectors across `p` (which is unit), right-handed with it.
fn across(p: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if p.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = p.cross(&helper).normalize();
    (e1, p.cross(&e1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A limb swinging about two axes for `seconds` at 100 Hz, its sensor
    /// drifting in heading at `drift_dps`; the camera sees the bone at 30 Hz
    /// with `noise_deg` of direction noise (and optionally a gap).
    struct Scene {
        truth: RotationTrack,
        drifting: RotationTrack,
        sightings: Vec<Sighting>,
        bone: Vector3<f64>,
    }

    fn scene(seconds: f64, drift_dps: f64, noise_deg: f64, gap: Option<(f64, f64)>) -> Scene {
        let bone = Vector3::new(0.4, 0.02, -0.03);
        let rate = 100.0;
        let n = (seconds * rate) as usize;
        let (mut truth, mut drifting) = (RotationTrack::default(), RotationTrack::default());
        for k in 0..=n {
            let t = k as f64 / rate;
            let r = UnitQuaternion::from_euler_angles(
                0.9 * (1.3 * t).sin(),
                0.0,
                0.6 * (0.7 * t).cos(),
            ) * UnitQuaternion::from_euler_angles(0.0, 0.0, -1.4);
            let drift =
                UnitQuaternion::from_axis_angle(&Vector3::y_axis(), (drift_dps * t).to_radians());
            truth.time_s.push(t);
            truth.rotation.push(r);
            drifting.time_s.push(t);
            drifting.rotation.push(drift * r);
        }
        let mut rng = Rng::stream(7, "camera_aid");
        let sightings = (0..(seconds * 30.0) as usize)
            .map(|k| k as f64 / 30.0)
            .filter(|t| gap.is_none_or(|(a, b)| *t < a || *t > b))
            .map(|t| {
                let noise =
                    Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise_deg.to_radians();
                let seen =
                    UnitQuaternion::from_scaled_axis(noise) * (truth.at(t, 1.0).unwrap() * bone);
                Sighting {
                    time_s: t,
                    bone_m: seen,
                }
            })
            .collect();
        Scene {
            truth,
            drifting,
            sightings,
            bone,
        }
    }

    /// The smoothed correction of the scene's drifting track from `sightings`,
    /// default settings.
    fn smoothed(scene: &Scene, sightings: &[Sighting]) -> Correction {
        estimate_correction(
            &scene.drifting,
            &scene.bone,
            sightings,
            0.05,
            CameraAidPass::Smoothed,
            &CameraAidSettings::default(),
        )
    }

    /// Largest angle between the corrected and the true bone over `span`.
    fn worst_bone_error_deg(scene: &Scene, corrected: &RotationTrack, span: (f64, f64)) -> f64 {
        scene
            .truth
            .time_s
            .iter()
            .zip(&scene.truth.rotation)
            .zip(&corrected.rotation)
            .filter(|((t, _), _)| **t >= span.0 && **t <= span.1)
            .map(|((_, truth), fixed)| {
                (truth * scene.bone)
                    .angle(&(fixed * scene.bone))
                    .to_degrees()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_heading_drift_is_removed_while_the_camera_tracks() {
        // 0.2°/s of heading drift is 6° after 30 s: from frames with 3° of
        // noise each, the smoothed pass keeps the bone within a degree of
        // the truth throughout; the causal one trails a steady drift by its
        // rate times the filter's time constant (a few seconds), so within
        // two.
        let scene = scene(30.0, 0.2, 3.0, None);
        let uncorrected = worst_bone_error_deg(&scene, &scene.drifting, (20.0, 30.0));
        assert!(uncorrected > 3.5, "the drift is visible: {uncorrected}");
        // Both with all three axes free and with the heading alone (the
        // drift here is about the vertical, y).
        let variants = [None, Some(Vector3::y())];
        for (pass, heading_only) in [CameraAidPass::Causal, CameraAidPass::Smoothed]
            .into_iter()
            .flat_map(|p| variants.map(|v| (p, v)))
        {
            let settings = CameraAidSettings {
                heading_only,
                ..CameraAidSettings::default()
            };
            let correction = estimate_correction(
                &scene.drifting,
                &scene.bone,
                &scene.sightings,
                0.05,
                pass,
                &settings,
            );
            let corrected = correction.apply(&scene.drifting);
            let error = worst_bone_error_deg(&scene, &corrected, (5.0, 30.0));
            let allowed = match pass {
                CameraAidPass::Causal => 2.0,
                CameraAidPass::Smoothed => 1.0,
            };
            assert!(
                error < allowed,
                "{pass:?}, heading only {heading_only:?}: {error}° after correction"
            );
            assert_eq!(correction.rejected, 0);
            if heading_only.is_some() {
                let off_axis = correction.delta.iter().map(|d| d.x.abs().max(d.z.abs()));
                assert!(off_axis.fold(0.0, f64::max) < 1e-5, "turned about y only");
            }
        }
    }

    #[test]
    fn outlier_frames_are_gated_out() {
        let mut scene = scene(20.0, 0.1, 2.0, None);
        let clean = smoothed(&scene, &scene.sightings);
        // A joint jumping 30° off, and one with half the bone's length.
        let wrong = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5);
        scene.sightings[200].bone_m = wrong * scene.sightings[200].bone_m;
        scene.sightings[300].bone_m *= 0.5;
        let with_outliers = smoothed(&scene, &scene.sightings);
        assert_eq!(with_outliers.rejected, 2);
        // Equal to the fit without those frames, not merely close to it.
        let mut without = scene.sightings.clone();
        without.remove(300);
        without.remove(200);
        let reference = smoothed(&scene, &without);
        for t in [1.0, 6.7, 10.0, 19.0] {
            assert!((with_outliers.at(t) - reference.at(t)).norm() < 1e-12);
        }
        assert!(clean.used > 590);
    }

    #[test]
    fn without_sightings_nothing_changes() {
        let scene = scene(5.0, 0.5, 0.0, None);
        let correction = smoothed(&scene, &[]);
        assert_eq!(
            correction.apply(&scene.drifting).rotation,
            scene.drifting.rotation
        );
    }

    #[test]
    fn the_smoothed_pass_bridges_a_gap_better_than_the_causal_one() {
        let scene = scene(40.0, 0.3, 2.0, Some((15.0, 25.0)));
        let error = |pass| {
            let c = estimate_correction(
                &scene.drifting,
                &scene.bone,
                &scene.sightings,
                0.05,
                pass,
                &CameraAidSettings::default(),
            );
            worst_bone_error_deg(&scene, &c.apply(&scene.drifting), (15.0, 25.0))
        };
        let (causal, smoothed) = (error(CameraAidPass::Causal), error(CameraAidPass::Smoothed));
        // Causal holds the last estimate through the gap (3° of drift by
        // its end); smoothed interpolates between both sides.
        assert!(
            smoothed < 0.6 * causal,
            "smoothed {smoothed}°, causal {causal}°"
        );
    }
}
