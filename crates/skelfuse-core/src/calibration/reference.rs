//! The reference skeleton of paper section 2.4: the Kinect skeleton while the
//! subject stands still, from which the fused skeleton starts. One noisy
//! frame would do for the paper; a robust average over the stand (the median
//! of every coordinate over the confident frames) is steadier and ignores the
//! tracker's outliers. When no stand is given, the most stable window of the
//! recording is chosen, as the paper proposes.

use nalgebra::Vector3;

use crate::skeleton::{Joint, KinectFrame};

/// Why no reference skeleton could be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// No camera frame lies in the interval given (`start_s`, `end_s`: s, session clock).
    #[error("no camera frame between {start_s:.3} s and {end_s:.3} s (session clock)")]
    NoFrames {
        /// Start of the stand interval, s, session clock.
        start_s: f64,
        /// End of the stand interval, s, session clock.
        end_s: f64,
    },
    /// A joint is never tracked within the interval.
    #[error(
        "joint {joint} is never tracked between {start_s:.3} s and {end_s:.3} s (session clock)"
    )]
    JointNeverTracked {
        /// The joint.
        joint: Joint,
        /// Start of the interval, s, session clock.
        start_s: f64,
        /// End of the interval, s, session clock.
        end_s: f64,
    },
    /// No window of `window_s` seconds has every joint tracked, so no stand can be chosen automatically.
    #[error("no window of {window_s} s in which every joint is tracked: cannot choose a reference stand")]
    NoStableWindow {
        /// The length of the still window searched for, s.
        window_s: f64,
    },
}

/// One joint of the reference skeleton.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceJoint {
    /// Metres, camera frame.
    pub position: Vector3<f64>,
    /// Frames that entered the median.
    pub frames: usize,
    /// Median distance of those frames from the median, metres: how still
    /// the stand was and how noisy the tracker.
    pub spread_m: f64,
}

/// The reference skeleton: where every joint stood, and when.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferencePose {
    /// Every joint's place in the stand, in [`Joint::ALL`] order (index by [`Joint::index`]).
    pub joints: [ReferenceJoint; Joint::COUNT],
    /// The interval it was taken from, session clock.
    pub interval_s: (f64, f64),
}

impl ReferencePose {
    /// The reference position of `joint`, metres, camera frame.
    pub fn position(&self, joint: Joint) -> Vector3<f64> {
        self.joints[joint.index()].position
    }

    /// The middle of the stand: the instant the sensors' reference
    /// orientations are taken at.
    pub fn time_s(&self) -> f64 {
        0.5 * (self.interval_s.0 + self.interval_s.1)
    }
}

/// Fewest fully confident observations of a joint before half-confident
/// (occluded) ones are used too.
const MIN_CONFIDENT_FRAMES: usize = 5;

/// The robust average of the skeleton over `interval_s`. `frames` carry
/// session-clock times.
pub fn reference_pose(
    frames: &[KinectFrame],
    interval_s: (f64, f64),
) -> Result<ReferencePose, ReferenceError> {
    let (start_s, end_s) = interval_s;
    let inside: Vec<&KinectFrame> = frames
        .iter()
        .filter(|f| f.time_s >= start_s && f.time_s <= end_s)
        .collect();
    if inside.is_empty() {
        return Err(ReferenceError::NoFrames { start_s, end_s });
    }
    let mut joints = [ReferenceJoint {
        position: Vector3::zeros(),
        frames: 0,
        spread_m: 0.0,
    }; Joint::COUNT];
    for joint in Joint::ALL {
        let observed = |min_confidence: f64| -> Vec<Vector3<f64>> {
            inside
                .iter()
                .filter(|f| f.joint(joint).confidence >= min_confidence)
                .filter_map(|f| f.position(joint))
                .collect()
        };
        let mut positions = observed(1.0);
        if positions.len() < MIN_CONFIDENT_FRAMES {
            positions = observed(0.5);
        }
        let position = median_point(&positions).ok_or(ReferenceError::JointNeverTracked {
            joint,
            start_s,
            end_s,
        })?;
        let mut distances: Vec<f64> = positions.iter().map(|p| (p - position).norm()).collect();
        joints[joint.index()] = ReferenceJoint {
            position,
            frames: positions.len(),
            spread_m: median(&mut distances).unwrap_or(0.0),
        };
    }
    Ok(ReferencePose { joints, interval_s })
}

/// The window of `window_s` seconds in which the skeleton moves least: the
/// summed per-joint RMS distance from the median, over the windows that
/// `allowed` accepts and in which every joint is fully tracked in every
/// frame. Windows start at every frame.
pub fn most_stable_window(
    frames: &[KinectFrame],
    window_s: f64,
    allowed: impl Fn((f64, f64)) -> bool,
) -> Result<(f64, f64), ReferenceError> {
    let mut best: Option<(f64, (f64, f64))> = None;
    for (i, first) in frames.iter().enumerate() {
        let end = first.time_s + window_s;
        let window: Vec<&KinectFrame> =
            frames[i..].iter().take_while(|f| f.time_s <= end).collect();
        let spans_window = frames.get(i + window.len()).is_some()
            || window
                .last()
                .is_some_and(|f| f.time_s >= end - 0.1 * window_s);
        let fully_tracked = window.iter().all(|f| {
            f.joints
                .iter()
                .all(|j| j.confidence >= 1.0 && j.position.is_some())
        });
        if window.len() < MIN_CONFIDENT_FRAMES
            || !spans_window
            || !fully_tracked
            || !allowed((first.time_s, end))
        {
            continue;
        }
        let Ok(pose) = reference_pose(frames, (first.time_s, end)) else {
            continue;
        };
        let motion = rms_motion(&window, &pose);
        if best.is_none_or(|(m, _)| motion < m) {
            best = Some((motion, (first.time_s, end)));
        }
    }
    best.map(|(_, w)| w)
        .ok_or(ReferenceError::NoStableWindow { window_s })
}

/// The summed root-mean-square distance of the joints from the pose: unlike
/// the median spread, a window that is only half still scores as moving.
fn rms_motion(window: &[&KinectFrame], pose: &ReferencePose) -> f64 {
    Joint::ALL
        .iter()
        .map(|&joint| {
            let centre = pose.position(joint);
            let squares: Vec<f64> = window
                .iter()
                .filter_map(|f| f.position(joint))
                .map(|p| (p - centre).norm_squared())
                .collect();
            (squares.iter().sum::<f64>() / squares.len().max(1) as f64).sqrt()
        })
        .sum()
}

/// The coordinate-wise median.
fn median_point(points: &[Vector3<f64>]) -> Option<Vector3<f64>> {
    let axis = |k: usize| median(&mut points.iter().map(|p| p[k]).collect::<Vec<_>>());
    Some(Vector3::new(axis(0)?, axis(1)?, axis(2)?))
}

fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    Some(if values.len() % 2 == 0 {
        0.5 * (values[mid - 1] + values[mid])
    } else {
        values[mid]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::KinectJoint;

    fn frame(t: f64, offset: f64, confidence: f64) -> KinectFrame {
        let joints = std::array::from_fn(|k| KinectJoint {
            position: (confidence > 0.0)
                .then(|| Vector3::new(k as f64 * 0.1 + offset, 1.0 - k as f64 * 0.05, 2.5)),
            confidence,
        });
        KinectFrame { time_s: t, joints }
    }

    #[test]
    fn median_ignores_an_outlier_frame_and_lost_frames() {
        let mut frames: Vec<KinectFrame> =
            (0..30).map(|k| frame(k as f64 / 30.0, 0.0, 1.0)).collect();
        frames[10] = frame(10.0 / 30.0, 0.5, 1.0); // a 50 cm outlier
        frames[11] = frame(11.0 / 30.0, 0.0, 0.0); // tracking lost
        let pose = reference_pose(&frames, (0.0, 1.0)).unwrap();
        assert_eq!(pose.position(Joint::Torso), Vector3::new(0.2, 0.9, 2.5));
        assert_eq!(pose.joints[0].frames, 29);
        assert_eq!(pose.joints[0].spread_m, 0.0);
        assert!((pose.time_s() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn occluded_observations_are_used_only_when_needed() {
        let frames: Vec<KinectFrame> = (0..10)
            .map(|k| frame(k as f64 * 0.1, 0.01 * k as f64, 0.5))
            .collect();
        let pose = reference_pose(&frames, (0.0, 1.0)).unwrap();
        assert_eq!(pose.joints[3].frames, 10);
    }

    #[test]
    fn errors_say_what_is_missing() {
        let frames: Vec<KinectFrame> = (0..10).map(|k| frame(k as f64 * 0.1, 0.0, 0.0)).collect();
        assert_eq!(
            reference_pose(&frames, (0.0, 1.0)),
            Err(ReferenceError::JointNeverTracked {
                joint: Joint::Head,
                start_s: 0.0,
                end_s: 1.0
            })
        );
        assert!(matches!(
            reference_pose(&frames, (5.0, 6.0)),
            Err(ReferenceError::NoFrames { .. })
        ));
        assert!(matches!(
            most_stable_window(&frames, 1.0, |_| true),
            Err(ReferenceError::NoStableWindow { .. })
        ));
    }

    #[test]
    fn the_stillest_window_is_chosen() {
        // Moving for 3 s, still from 3 s to 5 s, moving again.
        let frames: Vec<KinectFrame> = (0..240)
            .map(|k| {
                let t = k as f64 / 30.0;
                let wobble = if (3.0..5.0).contains(&t) {
                    0.0
                } else {
                    0.05 * (7.0 * t).sin()
                };
                frame(t, wobble, 1.0)
            })
            .collect();
        let (start, end) = most_stable_window(&frames, 1.0, |_| true).unwrap();
        assert!(start >= 3.0 - 1e-9 && end <= 5.0 + 1e-9, "{start}..{end}");
    }
}
