//! One heading for the two segments of a knee or an elbow, from the hinge
//! they make.
//!
//! A 6-axis filter does not observe a sensor's heading (its rotation about
//! the vertical); the camera aid ([`super::camera_aid`]) turns each limb
//! sensor's heading onto the camera's view of its bone alone. That view is
//! biased bone by bone (the camera's joint centres sit 1–4 cm off, Wang et
//! al. 2015; a shank or forearm hanging near vertical shows its heading
//! poorly), so each segment of a joint keeps a heading error of its own,
//! constant over the session, and the joint's angle takes their
//! *difference*: on a simulated 20-minute walk the headings of the two
//! segments of each knee and elbow differed from the truth by 2–11°, and the
//! joints' angle errors followed that difference.
//!
//! A knee or an elbow turns about one axis fixed in both segments
//! (`calibration::hinge` finds it in each sensor's frame from the rates,
//! without any heading): carried into the camera frame through either
//! sensor's orientation, it must be one direction at every instant. The
//! turn about the vertical that takes the distal sensor's view of the axis
//! onto the proximal's, over the whole motion, is the pair's relative
//! heading error (the magnetometer-free joint-constraint heading of Laidig,
//! Seel et al. 2017, "Exploiting kinematic constraints to compensate
//! magnetic disturbances when calculating joint angles of approximate hinge
//! joints from orientation estimates of inertial sensors", ICORR). It is
//! taken out half from each segment: the camera keeps the pair's common
//! heading, which the hinge does not tell, and neither segment's view is
//! trusted over the other's.

use nalgebra::Vector3;

use super::camera_aid::Correction;
use super::dropouts::{heading_fit, hinge_axis_pairs, ReanchorSettings};
use super::track::RotationTrack;

/// What [`share_hinge_heading`] found for one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct HingeHeading {
    /// The turn about the vertical from the distal sensor's view of the
    /// axis onto the proximal's, degrees (positive counter-clockwise seen
    /// from above), at the middle of each window that showed it; half of it
    /// was taken from each segment, linear in between. Empty: the axis was
    /// too near vertical, or too briefly seen, to tell.
    pub relative_deg: Vec<(f64, f64)>,
    /// Windows fitted.
    pub windows: usize,
    /// Instants that went into the fits.
    pub instants: usize,
}

impl HingeHeading {
    /// The relative heading's mean over the windows, degrees.
    pub fn mean_deg(&self) -> Option<f64> {
        let n = self.relative_deg.len();
        (n > 0).then(|| self.relative_deg.iter().map(|(_, a)| a).sum::<f64>() / n as f64)
    }

    /// Its smallest and largest over the windows, degrees.
    pub fn range_deg(&self) -> Option<(f64, f64)> {
        let angles = self.relative_deg.iter().map(|&(_, a)| a);
        let low = angles.clone().reduce(f64::min)?;
        Some((low, angles.reduce(f64::max)?))
    }
}

/// Puts the joint's two sensors on one heading: the relative heading of
/// `distal` to `proximal`, fitted through their hinge axes (each in its
/// sensor frame, with `calibration::hinge`'s sign convention) over each
/// `window_len_s` of `window_s`, taken out half from each whole track
/// (linear between the windows' middles, the first's and the last's
/// before and after them).
pub fn share_hinge_heading(
    proximal: &mut RotationTrack,
    proximal_axis: Vector3<f64>,
    distal: &mut RotationTrack,
    distal_axis: Vector3<f64>,
    window_s: (f64, f64),
    window_len_s: f64,
    settings: &ReanchorSettings,
) -> HingeHeading {
    let times = &distal.time_s;
    let first = times.partition_point(|&t| t < window_s.0);
    let last = times.partition_point(|&t| t <= window_s.1);
    let mut found = HingeHeading {
        relative_deg: Vec::new(),
        windows: 0,
        instants: 0,
    };
    let Some(span) = times
        .get(first)
        .zip(last.checked_sub(1).and_then(|l| times.get(l)))
    else {
        return found;
    };
    // Windows of equal length filling the span, at least one.
    let count = (((span.1 - span.0) / window_len_s).round() as usize).max(1);
    let length = (span.1 - span.0) / count as f64;
    let mut curve = Vec::new();
    let mut start = first;
    for k in 1..=count {
        let end_s = span.0 + k as f64 * length;
        let end = match k == count {
            true => last,
            false => times.partition_point(|&t| t < end_s),
        };
        let pairs = hinge_axis_pairs(
            distal,
            distal_axis,
            proximal,
            proximal_axis,
            start..end,
            settings,
        );
        found.windows += 1;
        found.instants += pairs.len();
        if let Some(angle) = heading_fit(&pairs, settings) {
            curve.push((end_s - length / 2.0, angle));
        }
        start = end;
    }
    if curve.is_empty() {
        return found;
    }
    // Half the relative heading off each segment, as a rotation about the
    // camera's vertical (y) over time: the camera aid's correction, linear
    // between the windows' middles and held beyond them.
    let half = |sign: f64| Correction {
        time_s: curve.iter().map(|&(t, _)| t).collect(),
        delta: curve
            .iter()
            .map(|&(_, a)| Vector3::y() * (sign * a / 2.0))
            .collect(),
        ..Correction::default()
    };
    half(1.0).apply_in_place(distal);
    half(-1.0).apply_in_place(proximal);
    found.relative_deg = curve.iter().map(|&(t, a)| (t, a.to_degrees())).collect();
    found
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::UnitQuaternion;

    /// A knee flexing about its axis (the segments' z) while the thigh
    /// swings and the whole leg turns, with a heading error on each sensor.
    fn knee(
        thigh_error_deg: impl Fn(f64) -> f64,
        shank_error_deg: impl Fn(f64) -> f64,
    ) -> (RotationTrack, RotationTrack, RotationTrack, RotationTrack) {
        let mut truth = (RotationTrack::default(), RotationTrack::default());
        let mut erred = (RotationTrack::default(), RotationTrack::default());
        let error =
            |deg: f64| UnitQuaternion::from_axis_angle(&Vector3::y_axis(), deg.to_radians());
        for i in 0..2000 {
            let t = i as f64 / 100.0;
            let facing = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.3 * t);
            let hip = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5 * (1.3 * t).sin());
            let flex =
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -0.8 * (1.0 + (2.1 * t).sin()));
            let thigh = facing * hip;
            let shank = thigh * flex;
            for (track, q) in [(&mut truth.0, thigh), (&mut truth.1, shank)] {
                track.time_s.push(t);
                track.rotation.push(q);
            }
            erred.0.time_s.push(t);
            erred.0.rotation.push(error(thigh_error_deg(t)) * thigh);
            erred.1.time_s.push(t);
            erred.1.rotation.push(error(shank_error_deg(t)) * shank);
        }
        (truth.0, truth.1, erred.0, erred.1)
    }

    /// [`share_hinge_heading`] on a knee whose axis is both sensors' z.
    fn share_about_z(
        thigh: &mut RotationTrack,
        shank: &mut RotationTrack,
        window_s: (f64, f64),
        window_len_s: f64,
    ) -> HingeHeading {
        let settings = ReanchorSettings::default();
        share_hinge_heading(
            thigh,
            Vector3::z(),
            shank,
            Vector3::z(),
            window_s,
            window_len_s,
            &settings,
        )
    }

    #[test]
    fn the_relative_heading_is_taken_out_half_from_each_segment() {
        let (_, _, mut thigh, mut shank) = knee(|_| 3.0, |_| -8.0);
        let found = share_about_z(&mut thigh, &mut shank, (0.0, f64::INFINITY), 5.0);
        // The shank's view of the axis is 11° clockwise of the thigh's, in
        // every window.
        assert_eq!(found.windows, 4);
        assert_relative_eq!(found.mean_deg().unwrap(), 11.0, epsilon = 1e-6);
        let (low, high) = found.range_deg().unwrap();
        assert_relative_eq!(high - low, 0.0, epsilon = 1e-6);
        // Both now carry the mean error, −2.5°: the joint's relative
        // rotation is the truth's.
        let (true_thigh, true_shank, _, _) = knee(|_| 0.0, |_| 0.0);
        for i in (0..2000).step_by(97) {
            let relative = thigh.rotation[i].inverse() * shank.rotation[i];
            let true_relative = true_thigh.rotation[i].inverse() * true_shank.rotation[i];
            assert!(relative.angle_to(&true_relative) < 1e-9);
            let common = thigh.rotation[i] * true_thigh.rotation[i].inverse();
            assert_relative_eq!(common.angle().to_degrees(), 2.5, epsilon = 1e-6);
        }
    }

    #[test]
    fn a_relative_heading_that_drifts_is_followed_window_by_window() {
        // The shank's heading drifts from 2° to 12° over the 20 s.
        let drift = |t: f64| 2.0 + 0.5 * t;
        let (true_thigh, true_shank, mut thigh, mut shank) = knee(|_| 0.0, drift);
        let found = share_about_z(&mut thigh, &mut shank, (0.0, f64::INFINITY), 2.0);
        assert_eq!(found.windows, 10);
        let (low, high) = found.range_deg().unwrap();
        // Turning the shank back: −2.5° in the first window, −11.5° in the last.
        assert!(low < -11.0 && high > -3.0, "{low} {high}");
        // Linear between the windows' middles (1 s to 19 s); before the
        // first and after the last it stays at their value, half a second of
        // the drift's 0.5°/s off at the ends.
        for i in 0..2000 {
            let relative = thigh.rotation[i].inverse() * shank.rotation[i];
            let true_relative = true_thigh.rotation[i].inverse() * true_shank.rotation[i];
            let off = relative.angle_to(&true_relative).to_degrees();
            let t = thigh.time_s[i];
            let bound = match (1.0..=19.0).contains(&t) {
                true => 0.1,
                false => 0.5 * (1.0 - t).max(t - 19.0) + 0.1,
            };
            assert!(off < bound, "{off}° at {t}");
        }
    }

    #[test]
    fn only_the_window_is_fitted_and_an_unseen_axis_leaves_the_tracks() {
        let (_, _, mut thigh, mut shank) = knee(|_| 0.0, |_| 6.0);
        let before = (thigh.clone(), shank.clone());
        // A window with no samples: nothing to tell.
        let found = share_about_z(&mut thigh, &mut shank, (100.0, 200.0), 5.0);
        assert_eq!(found.mean_deg(), None);
        assert_eq!(thigh.rotation, before.0.rotation);
        assert_eq!(shank.rotation, before.1.rotation);
        // A moment of motion is too little to tell.
        let found = share_about_z(&mut thigh, &mut shank, (0.0, 0.05), 5.0);
        assert_eq!(found.mean_deg(), None);
        assert_eq!(thigh.rotation, before.0.rotation);
    }
}
