//! Fusion (paper section 2.4, equations 5-6): the fused skeleton starts as
//! the reference skeleton, its torso joint follows the camera, and every bone
//! is rotated, root first, by its sensor's rotation since the reference
//! time: torso -> upper arms / thighs -> forearms / shanks.
//!
//! The paper composes the rotation step by step (`Δq_{t+1} = q_t* ⊗ q_{t+1}`,
//! equation 5, applied to the bone of the previous step, equation 6). The
//! product of all steps since the reference is the rotation since the
//! reference, so the bone is rotated once by that (`B_t = R_t R_ref⁻¹ B_ref`
//! with R the sensor-to-camera rotation): the same bones without the
//! rounding that thousands of small steps accumulate, and with no drift of
//! the bone length.

pub mod camera;
pub mod camera_aid;
pub mod dropouts;
pub mod hinge_heading;
pub mod step;
pub mod torso;
pub mod track;

use nalgebra::{UnitQuaternion, Vector3};

use crate::skeleton::{Joint, Pose, Segment};

/// How one segment moves at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SegmentMotion {
    /// Its sensor's rotation since the reference time, in the camera frame:
    /// `R_sensor(t) ⊗ R_sensor(t_ref)⁻¹`.
    Rotated(UnitQuaternion<f64>),
    /// No sensor: the bone points along this direction (from the camera),
    /// keeping its reference length.
    Along(Vector3<f64>),
    /// Neither: the segment's distal joints are unknown.
    Unknown,
}

/// The motion of every segment, indexed by [`Segment::ALL`] order.
pub type Motions = [SegmentMotion; 9];

/// The joints the torso carries: every joint that is not the distal end of
/// a limb. Their offsets from the torso joint turn with the torso sensor.
pub const TORSO_JOINTS: [Joint; 7] = [
    Joint::Head,
    Joint::Neck,
    Joint::Torso,
    Joint::RightShoulder,
    Joint::LeftShoulder,
    Joint::RightHip,
    Joint::LeftHip,
];

/// Limb segments in hierarchical order: parents before children.
pub const LIMBS: [Segment; 8] = [
    Segment::RightUpperArm,
    Segment::LeftUpperArm,
    Segment::RightThigh,
    Segment::LeftThigh,
    Segment::RightForearm,
    Segment::LeftForearm,
    Segment::RightShank,
    Segment::LeftShank,
];

/// Position of `segment` in [`Segment::ALL`] (0 for a segment not listed there).
pub fn segment_index(segment: Segment) -> usize {
    Segment::ALL.iter().position(|s| *s == segment).unwrap_or(0)
}

/// The fused skeleton at one instant (equations 5-6 as a whole rotation):
/// the torso joint at `torso`, the torso-carried joints turned about it by
/// the torso's motion, then each limb bone turned by its own motion and
/// hung from its parent's end.
pub fn fused_pose(
    reference: &[Vector3<f64>; Joint::COUNT],
    motions: &Motions,
    torso: Option<Vector3<f64>>,
) -> Pose {
    let mut pose = Pose::default();
    let reference_torso = reference[Joint::Torso.index()];
    // Angles do not depend on where the skeleton stands: without a torso
    // track the skeleton is built at the reference place, and the caller
    // decides whether positions are reported.
    let root = torso.unwrap_or(reference_torso);
    for joint in TORSO_JOINTS {
        let offset = reference[joint.index()] - reference_torso;
        let moved = move_bone(offset, &motions[segment_index(Segment::Torso)]);
        pose.set(joint, moved.map(|v| root + v));
    }
    pose.set(Joint::Torso, Some(root));
    for segment in LIMBS {
        let bone = segment.bone();
        let reference_bone = reference[bone.distal.index()] - reference[bone.proximal.index()];
        let distal = pose
            .position(bone.proximal)
            .zip(move_bone(reference_bone, &motions[segment_index(segment)]))
            .map(|(start, v)| start + v);
        pose.set(bone.distal, distal);
    }
    pose
}

/// A reference bone vector after the segment's motion.
fn move_bone(reference_bone: Vector3<f64>, motion: &SegmentMotion) -> Option<Vector3<f64>> {
    match motion {
        SegmentMotion::Rotated(delta) => Some(delta * reference_bone),
        SegmentMotion::Along(direction) => {
            let norm = direction.norm();
            (norm > 0.0 && norm.is_finite()).then(|| direction * (reference_bone.norm() / norm))
        }
        SegmentMotion::Unknown => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// A standing skeleton facing the camera: y up, subject's right on +x.
    fn standing() -> [Vector3<f64>; Joint::COUNT] {
        let mut p = [Vector3::zeros(); Joint::COUNT];
        let mut put = |j: Joint, x: f64, y: f64| p[j.index()] = Vector3::new(x, y, 2.5);
        put(Joint::Head, 0.0, 0.75);
        put(Joint::Neck, 0.0, 0.6);
        put(Joint::Torso, 0.0, 0.35);
        put(Joint::RightShoulder, 0.18, 0.6);
        put(Joint::RightElbow, 0.2, 0.3);
        put(Joint::RightHand, 0.21, 0.05);
        put(Joint::LeftShoulder, -0.18, 0.6);
        put(Joint::LeftElbow, -0.2, 0.3);
        put(Joint::LeftHand, -0.21, 0.05);
        put(Joint::RightHip, 0.1, 0.05);
        put(Joint::RightKnee, 0.1, -0.4);
        put(Joint::RightFoot, 0.1, -0.85);
        put(Joint::LeftHip, -0.1, 0.05);
        put(Joint::LeftKnee, -0.1, -0.4);
        put(Joint::LeftFoot, -0.1, -0.85);
        p
    }

    fn still() -> Motions {
        [SegmentMotion::Rotated(UnitQuaternion::identity()); 9]
    }

    #[test]
    fn no_rotation_is_the_reference_moved_with_the_torso() {
        let reference = standing();
        let shift = Vector3::new(0.3, 0.0, -0.2);
        let pose = fused_pose(
            &reference,
            &still(),
            Some(reference[Joint::Torso.index()] + shift),
        );
        for joint in Joint::ALL {
            assert_relative_eq!(
                pose.position(joint).unwrap(),
                reference[joint.index()] + shift,
                epsilon = 1e-12
            );
        }
    }

    #[test]
    fn a_thigh_rotation_carries_the_shank_with_it() {
        // Hip flexion of 90° about the subject's right (−x… here the x axis):
        // the whole right leg swings forward (toward the camera, −z).
        let reference = standing();
        let mut motions = still();
        let flex = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        motions[segment_index(Segment::RightThigh)] = SegmentMotion::Rotated(flex);
        motions[segment_index(Segment::RightShank)] = SegmentMotion::Rotated(flex);
        let pose = fused_pose(&reference, &motions, None);
        let hip = pose.position(Joint::RightHip).unwrap();
        let knee = pose.position(Joint::RightKnee).unwrap();
        let foot = pose.position(Joint::RightFoot).unwrap();
        assert_relative_eq!(knee - hip, Vector3::new(0.0, 0.0, -0.45), epsilon = 1e-12);
        assert_relative_eq!(foot - knee, Vector3::new(0.0, 0.0, -0.45), epsilon = 1e-12);
        // The other leg did not move.
        assert_eq!(
            pose.position(Joint::LeftFoot),
            Some(reference[Joint::LeftFoot.index()])
        );
    }

    #[test]
    fn a_torso_rotation_moves_every_bone_hanging_from_it() {
        let reference = standing();
        let mut motions = still();
        let turn = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 0.5);
        motions = motions.map(|_| SegmentMotion::Rotated(turn));
        let pose = fused_pose(&reference, &motions, None);
        let torso = reference[Joint::Torso.index()];
        for joint in Joint::ALL {
            assert_relative_eq!(
                pose.position(joint).unwrap(),
                torso + turn * (reference[joint.index()] - torso),
                epsilon = 1e-12
            );
        }
    }

    #[test]
    fn a_segment_without_sensor_follows_the_camera_direction_at_reference_length() {
        let reference = standing();
        let mut motions = still();
        motions[segment_index(Segment::LeftForearm)] =
            SegmentMotion::Along(Vector3::new(0.0, 0.0, -3.0));
        motions[segment_index(Segment::RightShank)] = SegmentMotion::Unknown;
        let pose = fused_pose(&reference, &motions, None);
        let elbow = pose.position(Joint::LeftElbow).unwrap();
        let length =
            (reference[Joint::LeftHand.index()] - reference[Joint::LeftElbow.index()]).norm();
        assert_relative_eq!(
            pose.position(Joint::LeftHand).unwrap(),
            elbow + Vector3::new(0.0, 0.0, -length),
            epsilon = 1e-12
        );
        assert_eq!(pose.position(Joint::RightFoot), None);
    }
}
