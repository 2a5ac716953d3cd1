//! The skeleton model: the 15 OpenNI2/NiTE2 joints, the nine body segments
//! that carry sensors, the bones between joints and their hierarchy (torso
//! -> upper arms / thighs -> forearms / shanks).

use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The 15 joints of the OpenNI2/NiTE2 skeleton, in kinect.csv order. Left
/// and right are the subject's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joint {
    /// The head.
    Head,
    /// The neck, between the shoulders.
    Neck,
    /// The torso joint, mid-trunk: the root the fused skeleton is placed by.
    Torso,
    /// The right shoulder.
    RightShoulder,
    /// The right elbow.
    RightElbow,
    /// The right hand.
    RightHand,
    /// The left shoulder.
    LeftShoulder,
    /// The left elbow.
    LeftElbow,
    /// The left hand.
    LeftHand,
    /// The right hip.
    RightHip,
    /// The right knee.
    RightKnee,
    /// The right foot: the ankle joint centre.
    RightFoot,
    /// The left hip.
    LeftHip,
    /// The left knee.
    LeftKnee,
    /// The left foot: the ankle joint centre.
    LeftFoot,
}

impl Joint {
    /// Number of joints.
    pub const COUNT: usize = 15;

    /// All joints in file order; `Joint::ALL[j.index()] == j`.
    pub const ALL: [Joint; Joint::COUNT] = [
        Joint::Head,
        Joint::Neck,
        Joint::Torso,
        Joint::RightShoulder,
        Joint::RightElbow,
        Joint::RightHand,
        Joint::LeftShoulder,
        Joint::LeftElbow,
        Joint::LeftHand,
        Joint::RightHip,
        Joint::RightKnee,
        Joint::RightFoot,
        Joint::LeftHip,
        Joint::LeftKnee,
        Joint::LeftFoot,
    ];

    /// The name used in column headers, e.g. `right_shoulder`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Joint::Head => "head",
            Joint::Neck => "neck",
            Joint::Torso => "torso",
            Joint::RightShoulder => "right_shoulder",
            Joint::RightElbow => "right_elbow",
            Joint::RightHand => "right_hand",
            Joint::LeftShoulder => "left_shoulder",
            Joint::LeftElbow => "left_elbow",
            Joint::LeftHand => "left_hand",
            Joint::RightHip => "right_hip",
            Joint::RightKnee => "right_knee",
            Joint::RightFoot => "right_foot",
            Joint::LeftHip => "left_hip",
            Joint::LeftKnee => "left_knee",
            Joint::LeftFoot => "left_foot",
        }
    }

    /// Position in [`Joint::ALL`] and in a frame's `joints`.
    pub const fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for Joint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Joint {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Joint::ALL
            .into_iter()
            .find(|j| j.as_str() == s)
            .ok_or_else(|| format!("'{s}' is not a joint name"))
    }
}

/// One joint in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinectJoint {
    /// Metres, camera frame; `None` when the confidence is 0.
    pub position: Option<Vector3<f64>>,
    /// The tracker's confidence: 0, 0.5 or 1.
    pub confidence: f64,
}

/// One depth-camera frame: the tracker's skeleton.
#[derive(Debug, Clone, PartialEq)]
pub struct KinectFrame {
    /// Seconds on the camera's own clock.
    pub time_s: f64,
    /// Indexed by [`Joint::index`].
    pub joints: [KinectJoint; Joint::COUNT],
}

impl KinectFrame {
    /// The unit direction from `from` to `to`, when the tracker is confident
    /// of both joints.
    pub fn confident_direction(&self, (from, to): (Joint, Joint)) -> Option<Vector3<f64>> {
        if self.joint(from).confidence < 1.0 || self.joint(to).confidence < 1.0 {
            return None;
        }
        (self.position(to)? - self.position(from)?).try_normalize(1e-6)
    }

    /// The joint's position and confidence in this frame.
    pub fn joint(&self, joint: Joint) -> &KinectJoint {
        &self.joints[joint.index()]
    }

    /// The joint's position when it has one.
    pub fn position(&self, joint: Joint) -> Option<Vector3<f64>> {
        self.joint(joint).position
    }
}

/// The body segments a sensor can be strapped to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Segment {
    /// The trunk; its rotation carries the neck, head, shoulders and hips.
    Torso,
    /// The right upper arm, shoulder to elbow.
    RightUpperArm,
    /// The left upper arm, shoulder to elbow.
    LeftUpperArm,
    /// The right forearm, elbow to hand.
    RightForearm,
    /// The left forearm, elbow to hand.
    LeftForearm,
    /// The right thigh, hip to knee.
    RightThigh,
    /// The left thigh, hip to knee.
    LeftThigh,
    /// The right shank, knee to foot.
    RightShank,
    /// The left shank, knee to foot.
    LeftShank,
}

impl Segment {
    /// All segments, in the spec's order.
    pub const ALL: [Segment; 9] = [
        Segment::Torso,
        Segment::RightUpperArm,
        Segment::LeftUpperArm,
        Segment::RightForearm,
        Segment::LeftForearm,
        Segment::RightThigh,
        Segment::LeftThigh,
        Segment::RightShank,
        Segment::LeftShank,
    ];

    /// The manifest name, e.g. `right_upper_arm`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Segment::Torso => "torso",
            Segment::RightUpperArm => "right_upper_arm",
            Segment::LeftUpperArm => "left_upper_arm",
            Segment::RightForearm => "right_forearm",
            Segment::LeftForearm => "left_forearm",
            Segment::RightThigh => "right_thigh",
            Segment::LeftThigh => "left_thigh",
            Segment::RightShank => "right_shank",
            Segment::LeftShank => "left_shank",
        }
    }

    /// An upper arm or a forearm.
    pub const fn is_arm(self) -> bool {
        matches!(
            self,
            Segment::RightUpperArm
                | Segment::LeftUpperArm
                | Segment::RightForearm
                | Segment::LeftForearm
        )
    }

    /// The names joined for messages.
    pub fn names() -> String {
        Segment::ALL.map(Segment::as_str).join(", ")
    }
}

impl std::fmt::Display for Segment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Segment {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Segment::ALL
            .into_iter()
            .find(|seg| seg.as_str() == s)
            .ok_or_else(|| format!("'{s}' is not a segment name"))
    }
}

// ---- bones (angles helper) ----

/// The subject's side of a limb.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The subject's right.
    Right,
    /// The subject's left.
    Left,
}

impl Side {
    /// Both sides, right first as in the file orders.
    pub const ALL: [Side; 2] = [Side::Right, Side::Left];

    /// `right` or `left`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Side::Right => "right",
            Side::Left => "left",
        }
    }

    /// The other side.
    pub const fn mirror(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A knee or an elbow: the joints the angles, the hinge fits and the stand
/// prior speak of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HingeJoint {
    /// `right_knee`, … : the stem of the joint's column names.
    pub key: &'static str,
    /// `right knee`, … : for the report.
    pub name: &'static str,
    /// The segment above the joint (thigh or upper arm).
    pub proximal: Segment,
    /// The segment below the joint (shank or forearm).
    pub distal: Segment,
    /// The side of the body the joint is on.
    pub side: Side,
    /// `true` for a knee, `false` for an elbow.
    pub knee: bool,
}

/// The fused skeleton's joints as a tree, (joint, parent): the torso
/// joint is the root (the joint the fused skeleton is placed by); the neck
/// hangs from it, and head and shoulders from the neck, as the torso
/// sensor's rotation carries them; the hips hang from the torso joint. The
/// head, hands and feet end their chains. Depth-first order: the BVH
/// export's hierarchy, the viewer's lines, the bones a test measures.
pub const JOINT_TREE: [(Joint, Option<Joint>); Joint::COUNT] = [
    (Joint::Torso, None),
    (Joint::Neck, Some(Joint::Torso)),
    (Joint::Head, Some(Joint::Neck)),
    (Joint::RightShoulder, Some(Joint::Neck)),
    (Joint::RightElbow, Some(Joint::RightShoulder)),
    (Joint::RightHand, Some(Joint::RightElbow)),
    (Joint::LeftShoulder, Some(Joint::Neck)),
    (Joint::LeftElbow, Some(Joint::LeftShoulder)),
    (Joint::LeftHand, Some(Joint::LeftElbow)),
    (Joint::RightHip, Some(Joint::Torso)),
    (Joint::RightKnee, Some(Joint::RightHip)),
    (Joint::RightFoot, Some(Joint::RightKnee)),
    (Joint::LeftHip, Some(Joint::Torso)),
    (Joint::LeftKnee, Some(Joint::LeftHip)),
    (Joint::LeftFoot, Some(Joint::LeftKnee)),
];

/// The four hinge joints, in the order of the flexion columns
/// (`angles::FLEXION_COLUMNS`): right knee, left knee, right elbow, left
/// elbow.
pub const HINGE_JOINTS: [HingeJoint; 4] = [
    HingeJoint {
        key: "right_knee",
        name: "right knee",
        proximal: Segment::RightThigh,
        distal: Segment::RightShank,
        side: Side::Right,
        knee: true,
    },
    HingeJoint {
        key: "left_knee",
        name: "left knee",
        proximal: Segment::LeftThigh,
        distal: Segment::LeftShank,
        side: Side::Left,
        knee: true,
    },
    HingeJoint {
        key: "right_elbow",
        name: "right elbow",
        proximal: Segment::RightUpperArm,
        distal: Segment::RightForearm,
        side: Side::Right,
        knee: false,
    },
    HingeJoint {
        key: "left_elbow",
        name: "left elbow",
        proximal: Segment::LeftUpperArm,
        distal: Segment::LeftForearm,
        side: Side::Left,
        knee: false,
    },
];

impl HingeJoint {
    /// The knee whose thigh or shank `segment` is.
    pub fn knee_of(segment: Segment) -> Option<HingeJoint> {
        HINGE_JOINTS
            .into_iter()
            .find(|j| j.knee && (j.proximal == segment || j.distal == segment))
    }
}

/// A bone: the long axis of one segment, from its proximal joint (the one
/// it turns about) to its distal joint, and the segment it hangs from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Bone {
    /// The segment whose long axis the bone is.
    pub segment: Segment,
    /// The joint the segment rotates about in the hierarchy.
    pub proximal: Joint,
    /// The joint the segment's rotation carries.
    pub distal: Joint,
    /// The segment whose rotation moves `proximal`; `None` for the root.
    pub parent: Option<Segment>,
}

impl Segment {
    /// The segment's bone. Limbs run toward the distal joint, which is the
    /// direction of the sensor's x axis (spec, sensor mounting). The torso
    /// is the root of the hierarchy: its bone runs from the torso joint (the
    /// one the fused skeleton follows, paper section 2.4) up to the neck, so
    /// it points along -x of the torso sensor (whose x points to the
    /// ground). The torso's rotation also carries the shoulders and hips,
    /// which are the proximal joints of its children.
    pub const fn bone(self) -> Bone {
        use Joint as J;
        let (proximal, distal, parent) = match self {
            Segment::Torso => (J::Torso, J::Neck, None),
            Segment::RightUpperArm => (J::RightShoulder, J::RightElbow, Some(Segment::Torso)),
            Segment::LeftUpperArm => (J::LeftShoulder, J::LeftElbow, Some(Segment::Torso)),
            Segment::RightForearm => (J::RightElbow, J::RightHand, Some(Segment::RightUpperArm)),
            Segment::LeftForearm => (J::LeftElbow, J::LeftHand, Some(Segment::LeftUpperArm)),
            Segment::RightThigh => (J::RightHip, J::RightKnee, Some(Segment::Torso)),
            Segment::LeftThigh => (J::LeftHip, J::LeftKnee, Some(Segment::Torso)),
            Segment::RightShank => (J::RightKnee, J::RightFoot, Some(Segment::RightThigh)),
            Segment::LeftShank => (J::LeftKnee, J::LeftFoot, Some(Segment::LeftThigh)),
        };
        Bone {
            segment: self,
            proximal,
            distal,
            parent,
        }
    }

    /// The joint the bone starts at (see [`Segment::bone`]).
    pub const fn proximal_joint(self) -> Joint {
        self.bone().proximal
    }

    /// The joint the bone ends at (see [`Segment::bone`]).
    pub const fn distal_joint(self) -> Joint {
        self.bone().distal
    }

    /// The parent segment in the hierarchy torso -> upper arms / thighs ->
    /// forearms / shanks; `None` for the torso.
    pub const fn parent(self) -> Option<Segment> {
        self.bone().parent
    }

    /// The segments whose parent is this one, in [`Segment::ALL`] order.
    pub fn children(self) -> impl Iterator<Item = Segment> {
        Segment::ALL
            .into_iter()
            .filter(move |s| s.parent() == Some(self))
    }

    /// The same segment on the other side; `None` for the torso.
    pub const fn mirror(self) -> Option<Segment> {
        Some(match self {
            Segment::Torso => return None,
            Segment::RightUpperArm => Segment::LeftUpperArm,
            Segment::LeftUpperArm => Segment::RightUpperArm,
            Segment::RightForearm => Segment::LeftForearm,
            Segment::LeftForearm => Segment::RightForearm,
            Segment::RightThigh => Segment::LeftThigh,
            Segment::LeftThigh => Segment::RightThigh,
            Segment::RightShank => Segment::LeftShank,
            Segment::LeftShank => Segment::RightShank,
        })
    }

    /// The side of a limb segment; `None` for the torso.
    pub const fn side(self) -> Option<Side> {
        match self {
            Segment::Torso => None,
            Segment::RightUpperArm
            | Segment::RightForearm
            | Segment::RightThigh
            | Segment::RightShank => Some(Side::Right),
            Segment::LeftUpperArm
            | Segment::LeftForearm
            | Segment::LeftThigh
            | Segment::LeftShank => Some(Side::Left),
        }
    }
}

/// A skeleton's joint positions at one instant (metres, camera frame),
/// indexed by [`Joint::index`]; `None` where a joint is unknown (the Kinect
/// lost it), so that everything computed from it can say so.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Joint positions, metres, camera frame, indexed by [`Joint::index`];
    /// `None`: unknown.
    pub joints: [Option<Vector3<f64>>; Joint::COUNT],
}

impl Pose {
    /// A pose with every joint known.
    pub fn from_positions(positions: [Vector3<f64>; Joint::COUNT]) -> Self {
        Pose {
            joints: positions.map(Some),
        }
    }

    /// The joint's position when known.
    pub fn position(&self, joint: Joint) -> Option<Vector3<f64>> {
        self.joints[joint.index()]
    }

    /// Sets (or, with `None`, forgets) a joint's position.
    pub fn set(&mut self, joint: Joint, position: Option<Vector3<f64>>) {
        self.joints[joint.index()] = position;
    }

    /// The segment's bone as a vector, distal joint minus proximal joint;
    /// `None` when either joint is unknown.
    pub fn bone_vector(&self, segment: Segment) -> Option<Vector3<f64>> {
        let bone = segment.bone();
        Some(self.position(bone.distal)? - self.position(bone.proximal)?)
    }
}

impl From<&KinectFrame> for Pose {
    /// The tracker's skeleton: every joint it placed, inferred ones
    /// (confidence 0.5) among them, as the camera's own software draws
    /// them; confidence-0 joints are unknown.
    fn from(frame: &KinectFrame) -> Self {
        Pose {
            joints: frame.joints.map(|j| j.position),
        }
    }
}

#[cfg(test)]
mod bones_tests {
    use super::*;

    #[test]
    fn limb_bones_run_from_proximal_to_distal_joint() {
        use Joint as J;
        use Segment as S;
        for (seg, p, d) in [
            (S::Torso, J::Torso, J::Neck),
            (S::RightUpperArm, J::RightShoulder, J::RightElbow),
            (S::LeftForearm, J::LeftElbow, J::LeftHand),
            (S::RightThigh, J::RightHip, J::RightKnee),
            (S::LeftShank, J::LeftKnee, J::LeftFoot),
        ] {
            assert_eq!((seg.proximal_joint(), seg.distal_joint()), (p, d));
            assert_eq!(seg.bone().segment, seg);
        }
        // A distal segment starts where its parent ends.
        for seg in Segment::ALL {
            if let Some(parent) = seg.parent().filter(|p| *p != S::Torso) {
                assert_eq!(parent.distal_joint(), seg.proximal_joint(), "{seg}");
                assert_eq!(parent.side(), seg.side());
            }
        }
    }

    #[test]
    fn hierarchy_is_torso_then_upper_then_lower() {
        use Segment as S;
        assert_eq!(S::Torso.parent(), None);
        assert_eq!(
            S::Torso.children().collect::<Vec<_>>(),
            [
                S::RightUpperArm,
                S::LeftUpperArm,
                S::RightThigh,
                S::LeftThigh
            ]
        );
        assert_eq!(
            S::RightThigh.children().collect::<Vec<_>>(),
            [S::RightShank]
        );
        assert_eq!(
            S::LeftUpperArm.children().collect::<Vec<_>>(),
            [S::LeftForearm]
        );
        assert_eq!(S::RightForearm.children().count(), 0);
        for seg in Segment::ALL {
            // Every chain reaches the torso in at most two steps.
            let root = seg.parent().and_then(|p| p.parent().or(Some(p)));
            assert!(seg == S::Torso || root == Some(S::Torso), "{seg}");
            assert_eq!(seg.side().is_none(), seg == S::Torso);
            if let Some(side) = seg.side() {
                assert!(seg.as_str().starts_with(side.as_str()));
                assert_eq!(side.mirror().mirror(), side);
            }
        }
    }

    #[test]
    fn pose_bone_vectors_and_missing_joints() {
        let mut positions = [Vector3::zeros(); Joint::COUNT];
        for (i, p) in positions.iter_mut().enumerate() {
            *p = Vector3::new(i as f64, 0.0, 0.0);
        }
        let mut pose = Pose::from_positions(positions);
        let v = pose.bone_vector(Segment::RightShank).unwrap();
        let want = (Joint::RightFoot.index() - Joint::RightKnee.index()) as f64;
        assert_eq!(v, Vector3::new(want, 0.0, 0.0));
        pose.set(Joint::RightKnee, None);
        assert_eq!(pose.bone_vector(Segment::RightShank), None);
        assert_eq!(pose.bone_vector(Segment::RightThigh), None);
        assert!(pose.bone_vector(Segment::LeftShank).is_some());

        let frame = KinectFrame {
            time_s: 0.0,
            joints: pose.joints.map(|position| KinectJoint {
                position,
                confidence: if position.is_some() { 1.0 } else { 0.0 },
            }),
        };
        assert_eq!(Pose::from(&frame), pose);
    }
}
