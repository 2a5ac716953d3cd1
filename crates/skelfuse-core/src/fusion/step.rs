//! The per-instant fusion step: equations 5-6 at one instant from each
//! sensor's current orientation, and the angles of the result (the four
//! flexions from the pose, equation 7 from the segment orientations). The
//! offline pipeline calls it at every output instant and the live engine at
//! every instant it emits, so the two cannot compute an instant differently.

use nalgebra::{UnitQuaternion, Vector3};

use super::{fused_pose, segment_index, Motions, SegmentMotion};
use crate::angles::{elbow_isb, knee_grood_suntay, FlexionAngles, JointAngles3, FLEXION_COLUMNS};
use crate::skeleton::{Joint, Pose, Segment, HINGE_JOINTS};

/// What fusion knows from calibration: the sensors' segments and
/// orientations at the reference instant, and the reference skeleton.
#[derive(Debug, Clone, Copy)]
pub struct FusionStep<'a> {
    /// Each sensor's segment, in sensor order.
    pub segments: &'a [Segment],
    /// Each sensor's orientation (sensor → camera) at the reference time.
    pub at_reference: &'a [UnitQuaternion<f64>],
    /// The reference skeleton's joints, camera frame.
    pub reference_positions: &'a [Vector3<f64>; Joint::COUNT],
}

/// One fused instant: the skeleton and its angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedInstant {
    /// The fused skeleton: joint positions, metres, camera frame (y up).
    pub pose: Pose,
    /// The angles of the fused skeleton and segment orientations.
    pub angles: InstantAngles,
}

/// The angles of one instant: the four flexions in [`FLEXION_COLUMNS`]
/// order, then equation 7 per hinge joint in [`HINGE_JOINTS`] order (NaN
/// where either segment has no sensor orientation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstantAngles {
    /// Knee and elbow flexion, degrees, in [`FLEXION_COLUMNS`] order.
    pub flexion_deg: [f64; 4],
    /// Equation 7's three angles per hinge joint, in [`HINGE_JOINTS`] order (Grood & Suntay for knees, ISB for elbows).
    pub joint: [JointAngles3; 4],
}

impl FusionStep<'_> {
    /// The fused instant from each sensor's orientation now (sensor order,
    /// `None` in a gap), the camera's motion for any segment without one,
    /// and the torso joint's position (`None`: the reference place; angles
    /// do not depend on it).
    pub fn fuse(
        &self,
        now: &[Option<UnitQuaternion<f64>>],
        camera: impl Fn(Segment) -> SegmentMotion,
        torso: Option<Vector3<f64>>,
    ) -> FusedInstant {
        let mut motions: Motions = [SegmentMotion::Unknown; 9];
        let mut segment_rotation = [None; 9];
        for ((segment, now), reference) in self.segments.iter().zip(now).zip(self.at_reference) {
            if let Some(now) = now {
                motions[segment_index(*segment)] =
                    SegmentMotion::Rotated(now * reference.inverse());
                segment_rotation[segment_index(*segment)] = Some(*now);
            }
        }
        // A segment follows its sensor; without one (absent, or in a gap)
        // it follows the camera.
        for (segment, motion) in Segment::ALL.iter().zip(&mut motions) {
            if *motion == SegmentMotion::Unknown {
                *motion = camera(*segment);
            }
        }
        let pose = fused_pose(self.reference_positions, &motions, torso);
        let angles = InstantAngles::of(&pose, &segment_rotation);
        FusedInstant { pose, angles }
    }
}

impl InstantAngles {
    /// The flexions of `pose` and equation 7 from the segments' orientations
    /// (indexed by [`Segment::ALL`] order).
    pub fn of(pose: &Pose, rotation: &[Option<UnitQuaternion<f64>>; 9]) -> Self {
        let joint = HINGE_JOINTS.map(|joint| {
            match (
                rotation[segment_index(joint.proximal)],
                rotation[segment_index(joint.distal)],
            ) {
                (Some(p), Some(d)) if joint.knee => knee_grood_suntay(&p, &d, joint.side),
                (Some(p), Some(d)) => elbow_isb(&p, &d, joint.side),
                _ => JointAngles3 {
                    flexion_deg: f64::NAN,
                    abduction_deg: f64::NAN,
                    rotation_deg: f64::NAN,
                },
            }
        });
        Self {
            flexion_deg: FlexionAngles::from_pose(pose).values(),
            joint,
        }
    }

    /// Every angle in [`angle_column_names`] order (no allocation: it
    /// runs once per output instant).
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.flexion_deg.iter().copied().chain(
            self.joint
                .iter()
                .flat_map(|joint| ANGLE_PARTS.iter().map(move |(_, get)| get(joint))),
        )
    }
}

/// The three angles of a joint rotation, as column-name parts.
type AnglePart = (&'static str, fn(&JointAngles3) -> f64);
/// Each joint rotation angle's column-name part (`flexion`, `abduction`, `rotation`) and how to take it from a [`JointAngles3`].
pub const ANGLE_PARTS: [AnglePart; 3] = [
    ("flexion", |a| a.flexion_deg),
    ("abduction", |a| a.abduction_deg),
    ("rotation", |a| a.rotation_deg),
];

/// The angle columns of a fused run, in [`InstantAngles::values`] order:
/// the four flexion columns, then `<joint>_<gs|isb>_<part>_deg` per hinge
/// joint (equation 7 decomposed: Grood & Suntay for knees, ISB for elbows).
pub fn angle_column_names() -> Vec<String> {
    let mut names: Vec<String> = FLEXION_COLUMNS.iter().map(|(n, _)| n.to_string()).collect();
    for joint in HINGE_JOINTS {
        let convention = if joint.knee { "gs" } else { "isb" };
        for (part, _) in ANGLE_PARTS {
            names.push(format!("{}_{convention}_{part}_deg", joint.key));
        }
    }
    names
}
