//! A motion-capture clip in memory: a joint hierarchy and, per frame, every
//! joint's global position and orientation. The readers of
//! [`crate::mocap`] (BVH, ASF/AMC) make it; the simulator consumes it.

use nalgebra::{UnitQuaternion, Vector3};

/// A clip, in metres and seconds, in the capture's world frame with y up
/// (the BVH and CMU ASF/AMC convention).
#[derive(Debug, Clone, PartialEq)]
pub struct MotionClip {
    /// The file it came from, for messages and provenance.
    pub source: String,
    /// Seconds between frames.
    pub frame_time_s: f64,
    /// Joint names as in the file, e.g. `LeftUpLeg` (BVH) or `lfemur` (ASF).
    pub joint_names: Vec<String>,
    /// Each joint's parent, `None` for the root; parents come before children.
    pub parents: Vec<Option<usize>>,
    /// Per frame, per joint: global position, metres.
    pub positions: Vec<Vec<Vector3<f64>>>,
    /// Per frame, per joint: the joint frame's rotation into the world.
    pub rotations: Vec<Vec<UnitQuaternion<f64>>>,
    /// Metres per file unit that was applied, and how it was decided.
    pub metres_per_unit: f64,
    /// How `metres_per_unit` was decided (given, from the file's units, or from
    /// the skeleton's height), in words.
    pub unit_note: String,
}

impl MotionClip {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.positions.len()
    }

    /// Time from the first frame to the last, s.
    pub fn duration_s(&self) -> f64 {
        self.frames().saturating_sub(1) as f64 * self.frame_time_s
    }

    /// The index of the joint with this name.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }
}
