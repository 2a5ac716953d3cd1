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
    Head,
    Neck,
    Torso,
    RightShoulder,
    RightElbow,
    RightHand,
    LeftShoulder,
    LeftElbow,
    LeftHand,
    RightHip,
    RightKnee,
    RightFoot,
    LeftHip,
    LeftKnee,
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
    Torso,
    RightUpperArm,
    LeftUpperArm,
    RightForearm,
    LeftForearm,
    RightThigh,
    LeftThigh,
    RightShank,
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
