//! What the camera alone says about a segment, for segments whose sensor is
//! absent or has a gap (the spec: "the missing segments then follow the
//! Kinect alone"): a limb's bone direction from its two joints, the torso's
//! rotation since the reference from the joints it carries. The camera's
//! tracks are smoothed first (zero-phase local lines, outliers dropped).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::track::PositionTrack;
use super::{SegmentMotion, TORSO_JOINTS};
use crate::skeleton::{Joint, KinectFrame, Segment};

/// Every joint's camera track, session clock, tracked frames only.
#[derive(Debug, Clone)]
pub struct CameraJoints {
    tracks: Vec<PositionTrack>,
    max_gap_s: f64,
    /// The torso's rotation is bridged across longer losses: see
    /// [`CameraJoints::with_torso_max_gap`].
    torso_max_gap_s: f64,
}

impl CameraJoints {
    /// From frames on the session clock; drop-outs longer than `max_gap_s`
    /// are not bridged.
    pub fn new(frames: &[KinectFrame], max_gap_s: f64) -> Self {
        use rayon::prelude::*;
        // Each joint's track is smoothed over the whole session on its own:
        // the joints side by side.
        let tracks = Joint::ALL
            .par_iter()
            .map(|&joint| {
                let raw = PositionTrack::from_samples(
                    frames.iter().map(|f| (f.time_s, f.position(joint))),
                );
                smooth_track(&raw, SMOOTHING_HALF_WINDOW_S, OUTLIER_DISTANCE_M)
            })
            .collect();
        Self {
            tracks,
            max_gap_s,
            torso_max_gap_s: max_gap_s,
        }
    }

    /// Bridges the torso's rotation across camera losses up to `max_gap_s`
    /// (for a torso without a working sensor, where no other source has
    /// it). A trunk turns slowly next to the limbs (its rotation's power
    /// lies below 2 Hz in walking and most sport), so a second or two of
    /// interpolation stays close, and without it the whole skeleton, which
    /// hangs from the torso, would be unknown.
    pub fn with_torso_max_gap(mut self, max_gap_s: f64) -> Self {
        self.torso_max_gap_s = max_gap_s.max(self.max_gap_s);
        self
    }

    /// The joint's smoothed camera position at `t` (s, session clock), metres, camera frame; `None` outside the track or across a gap longer than `max_gap_s`.
    pub fn position(&self, joint: Joint, t: f64) -> Option<Vector3<f64>> {
        self.tracks[joint.index()].at(t, self.max_gap_s)
    }

    /// The camera's motion for `segment` at `t`, relative to the reference
    /// positions.
    pub fn motion(
        &self,
        segment: Segment,
        t: f64,
        reference: &[Vector3<f64>; Joint::COUNT],
    ) -> SegmentMotion {
        let max_gap_s = match segment {
            Segment::Torso => self.torso_max_gap_s,
            _ => self.max_gap_s,
        };
        let position = |joint: Joint| self.tracks[joint.index()].at(t, max_gap_s);
        motion_from(position, segment, reference)
    }
}

/// The motion of `segment` that camera joints (`position`, e.g. one frame's
/// or smoothed tracks at one instant) show, relative to the reference
/// positions: the live engine asks its latest frame, offline fusion the
/// smoothed tracks, through the same arithmetic.
pub fn motion_from(
    position: impl Fn(Joint) -> Option<Vector3<f64>>,
    segment: Segment,
    reference: &[Vector3<f64>; Joint::COUNT],
) -> SegmentMotion {
    let found = match segment {
        Segment::Torso => torso_rotation(&position, reference).map(SegmentMotion::Rotated),
        _ => {
            let bone = segment.bone();
            position(bone.distal)
                .zip(position(bone.proximal))
                .map(|(d, p)| SegmentMotion::Along(d - p))
        }
    };
    found.unwrap_or(SegmentMotion::Unknown)
}

/// The rotation that best carries the torso joints' reference offsets
/// (from the torso joint) onto their offsets now: the least-squares
/// rotation of Kabsch (1976) / Horn, from the SVD of the cross-covariance.
fn torso_rotation(
    position: &impl Fn(Joint) -> Option<Vector3<f64>>,
    reference: &[Vector3<f64>; Joint::COUNT],
) -> Option<UnitQuaternion<f64>> {
    let torso_now = position(Joint::Torso)?;
    let torso_ref = reference[Joint::Torso.index()];
    let mut covariance = Matrix3::zeros();
    let mut pairs = 0;
    for joint in TORSO_JOINTS.iter().filter(|j| **j != Joint::Torso) {
        if let Some(now) = position(*joint) {
            covariance += (now - torso_now) * (reference[joint.index()] - torso_ref).transpose();
            pairs += 1;
        }
    }
    // Three non-collinear offsets fix a rotation; fewer leave it free.
    if pairs < 3 {
        return None;
    }
    kabsch(&covariance)
}

/// The rotation R maximising tr(Rᵀ H) for H = Σ now·refᵀ, a proper rotation
/// (determinant +1) even when the points are noisy or nearly planar.
pub(crate) fn kabsch(covariance: &Matrix3<f64>) -> Option<UnitQuaternion<f64>> {
    let svd = covariance.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let d = (u * v_t).determinant().signum();
    let correction = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d));
    let r = u * correction * v_t;
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(r),
    ))
}

/// Half the window of the camera tracks' smoothing, seconds: ±0.1 s holds
/// 7 frames at 30 Hz, enough to average the tracker's jitter, short next
/// to a limb's motion, which a local line follows without lag.
const SMOOTHING_HALF_WINDOW_S: f64 = 0.1;
/// A frame further than this from its window's median is an outlier (the
/// tracker jumping to another body part), metres.
const OUTLIER_DISTANCE_M: f64 = 0.1;

/// Each position replaced by a local straight line through the frames within
/// `half_window_s` of it, least squares, evaluated at its own time: zero
/// phase (the window is centred), so the track does not lag. Frames further
/// than `outlier_m` from the window's component-wise median are left out of
/// every fit and dropped from the track (their instant is bridged by its
/// neighbours).
pub fn smooth_track(track: &PositionTrack, half_window_s: f64, outlier_m: f64) -> PositionTrack {
    let times = &track.time_s;
    let window = |t: f64| {
        let from = times.partition_point(|&x| x < t - half_window_s);
        let to = times.partition_point(|&x| x <= t + half_window_s);
        from..to
    };
    let median_of = |range: std::ops::Range<usize>| {
        Vector3::from_fn(|k, _| {
            let mut v: Vec<f64> = track.position[range.clone()].iter().map(|p| p[k]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        })
    };
    let inlier: Vec<bool> = times
        .iter()
        .zip(&track.position)
        .map(|(&t, p)| (p - median_of(window(t))).norm() <= outlier_m)
        .collect();
    let samples = times
        .iter()
        .zip(&track.position)
        .zip(&inlier)
        .filter(|(_, ok)| **ok)
        .map(|((&t, _), _)| {
            let used: Vec<usize> = window(t).filter(|&j| inlier[j]).collect();
            (t, Some(local_line(&used, times, &track.position, t)))
        });
    PositionTrack::from_samples(samples)
}

/// The least-squares line through the positions at `indices`, at `t`.
fn local_line(
    indices: &[usize],
    times: &[f64],
    positions: &[Vector3<f64>],
    t: f64,
) -> Vector3<f64> {
    let n = indices.len() as f64;
    let mean_t = indices.iter().map(|&j| times[j]).sum::<f64>() / n;
    let mean_p = indices.iter().map(|&j| positions[j]).sum::<Vector3<f64>>() / n;
    let spread: f64 = indices.iter().map(|&j| (times[j] - mean_t).powi(2)).sum();
    if spread <= 0.0 {
        return mean_p;
    }
    let slope = indices
        .iter()
        .map(|&j| (positions[j] - mean_p) * (times[j] - mean_t))
        .sum::<Vector3<f64>>()
        / spread;
    mean_p + slope * (t - mean_t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::KinectJoint;
    use approx::assert_relative_eq;

    fn frames(positions: &[Vector3<f64>; Joint::COUNT], times: &[f64]) -> Vec<KinectFrame> {
        times
            .iter()
            .map(|&t| KinectFrame {
                time_s: t,
                joints: positions.map(|p| KinectJoint {
                    position: Some(p),
                    confidence: 1.0,
                }),
            })
            .collect()
    }

    fn skeleton() -> [Vector3<f64>; Joint::COUNT] {
        std::array::from_fn(|k| {
            Vector3::new(
                (k as f64 * 0.37).sin() * 0.3,
                1.0 - 0.1 * k as f64,
                2.5 + 0.05 * (k % 3) as f64,
            )
        })
    }

    #[test]
    fn smoothing_follows_a_line_exactly_and_drops_an_outlier() {
        let times: Vec<f64> = (0..60).map(|k| k as f64 / 30.0).collect();
        let line = |t: f64| Vector3::new(0.5 * t, 1.0 - 0.2 * t, 2.5);
        let mut track = PositionTrack {
            time_s: times.clone(),
            position: times.iter().map(|&t| line(t)).collect(),
        };
        track.position[30] += Vector3::new(0.0, 0.4, 0.0);
        let smoothed = smooth_track(&track, 0.1, 0.1);
        assert_eq!(smoothed.time_s.len(), 59, "the outlier frame is dropped");
        for (&t, p) in smoothed.time_s.iter().zip(&smoothed.position) {
            assert_relative_eq!(*p, line(t), epsilon = 1e-12);
        }
    }

    #[test]
    fn torso_rotation_is_recovered_from_the_carried_joints() {
        let reference = skeleton();
        let turn = UnitQuaternion::from_euler_angles(0.1, 0.6, -0.2);
        let torso = reference[Joint::Torso.index()];
        let moved: [Vector3<f64>; Joint::COUNT] = std::array::from_fn(|k| {
            torso + Vector3::new(0.1, 0.0, 0.0) + turn * (reference[k] - torso)
        });
        let camera = CameraJoints::new(&frames(&moved, &[0.0, 1.0]), 2.0);
        match camera.motion(Segment::Torso, 0.5, &reference) {
            SegmentMotion::Rotated(q) => assert!(q.angle_to(&turn) < 1e-9),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn limb_direction_comes_from_its_two_joints_and_gaps_are_unknown() {
        let reference = skeleton();
        let camera = CameraJoints::new(&frames(&reference, &[0.0, 0.1, 2.0]), 0.5);
        let bone = reference[Joint::LeftFoot.index()] - reference[Joint::LeftKnee.index()];
        match camera.motion(Segment::LeftShank, 0.05, &reference) {
            SegmentMotion::Along(d) => assert_relative_eq!(d, bone, epsilon = 1e-12),
            other => panic!("{other:?}"),
        }
        assert_eq!(
            camera.motion(Segment::LeftShank, 1.0, &reference),
            SegmentMotion::Unknown
        );
    }
}
