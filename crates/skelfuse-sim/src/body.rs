//! The simulated subject: eleven rigid bodies (pelvis, chest, head, upper
//! arms, forearms, thighs, shanks) whose frames are the spec's segment
//! frames, constant bone vectors in them, and the forward kinematics that
//! gives the 15 NiTE joints and the nine sensor segments' orientations.
//!
//! Body frames follow the sensor mounting of the session format: a limb's x
//! axis runs along its bone toward the distal joint and its z axis points
//! medially; the chest (the torso segment) and the pelvis have x pointing
//! down (from the neck toward the torso joint) and z toward the back. So the
//! true segment orientation of a sensor's segment *is* its body's rotation,
//! and a limb's bone is `length * x` in its own frame, exactly, at every
//! instant: the true skeleton is rigid, with constant bone lengths.

use nalgebra::{UnitQuaternion, Vector3};

use super::signal::slerp;
use skelfuse_core::skeleton::{Joint, Pose, Segment};

/// Number of rigid bodies; body indices run `0..BODIES`, parents first.
pub const BODIES: usize = 11;

/// Index of the pelvis, the root body (frame x down, z toward the back).
pub const PELVIS: usize = 0;
/// Index of the chest: the torso segment (frame x down, z toward the back).
pub const CHEST: usize = 1;
/// Index of the head.
pub const HEAD: usize = 2;
/// Index of the right upper arm.
pub const R_UPPER_ARM: usize = 3;
/// Index of the left upper arm.
pub const L_UPPER_ARM: usize = 4;
/// Index of the right forearm.
pub const R_FOREARM: usize = 5;
/// Index of the left forearm.
pub const L_FOREARM: usize = 6;
/// Index of the right thigh.
pub const R_THIGH: usize = 7;
/// Index of the left thigh.
pub const L_THIGH: usize = 8;
/// Index of the right shank.
pub const R_SHANK: usize = 9;
/// Index of the left shank.
pub const L_SHANK: usize = 10;

/// Each body's parent; parents come first.
pub const PARENT: [Option<usize>; BODIES] = [
    None,
    Some(PELVIS),
    Some(CHEST),
    Some(CHEST),
    Some(CHEST),
    Some(R_UPPER_ARM),
    Some(L_UPPER_ARM),
    Some(PELVIS),
    Some(PELVIS),
    Some(R_THIGH),
    Some(L_THIGH),
];

/// Each body's name, by index.
pub const BODY_NAMES: [&str; BODIES] = [
    "pelvis",
    "chest",
    "head",
    "right_upper_arm",
    "left_upper_arm",
    "right_forearm",
    "left_forearm",
    "right_thigh",
    "left_thigh",
    "right_shank",
    "left_shank",
];

/// The body that is a sensor segment.
pub const fn segment_body(segment: Segment) -> usize {
    match segment {
        Segment::Torso => CHEST,
        Segment::RightUpperArm => R_UPPER_ARM,
        Segment::LeftUpperArm => L_UPPER_ARM,
        Segment::RightForearm => R_FOREARM,
        Segment::LeftForearm => L_FOREARM,
        Segment::RightThigh => R_THIGH,
        Segment::LeftThigh => L_THIGH,
        Segment::RightShank => R_SHANK,
        Segment::LeftShank => L_SHANK,
    }
}

/// The limb bodies, each with its proximal and distal joint.
pub const LIMBS: [(usize, Joint, Joint); 8] = [
    (R_UPPER_ARM, Joint::RightShoulder, Joint::RightElbow),
    (L_UPPER_ARM, Joint::LeftShoulder, Joint::LeftElbow),
    (R_FOREARM, Joint::RightElbow, Joint::RightHand),
    (L_FOREARM, Joint::LeftElbow, Joint::LeftHand),
    (R_THIGH, Joint::RightHip, Joint::RightKnee),
    (L_THIGH, Joint::LeftHip, Joint::LeftKnee),
    (R_SHANK, Joint::RightKnee, Joint::RightFoot),
    (L_SHANK, Joint::LeftKnee, Joint::LeftFoot),
];

/// The body whose frame a joint is fixed in (for tracker biases).
pub const fn joint_body(joint: Joint) -> usize {
    match joint {
        Joint::Head => HEAD,
        Joint::Neck | Joint::Torso | Joint::RightShoulder | Joint::LeftShoulder => CHEST,
        Joint::RightHip | Joint::LeftHip => PELVIS,
        Joint::RightElbow => R_UPPER_ARM,
        Joint::LeftElbow => L_UPPER_ARM,
        Joint::RightHand => R_FOREARM,
        Joint::LeftHand => L_FOREARM,
        Joint::RightKnee => R_THIGH,
        Joint::LeftKnee => L_THIGH,
        Joint::RightFoot => R_SHANK,
        Joint::LeftFoot => L_SHANK,
    }
}

/// The subject's dimensions: constant vectors in body frames, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct Dims {
    /// Pelvis origin → right / left hip, pelvis frame.
    pub hips: [Vector3<f64>; 2],
    /// Pelvis origin → torso joint, pelvis frame.
    pub torso: Vector3<f64>,
    /// Torso joint → neck: `-neck_length * x` of the chest.
    pub neck_length: f64,
    /// Torso joint → right / left shoulder, chest frame.
    pub shoulders: [Vector3<f64>; 2],
    /// Neck → head centre, head frame.
    pub head: Vector3<f64>,
    /// Bone lengths of the limb bodies, indexed by body (0 for the others).
    pub lengths: [f64; BODIES],
}

impl Dims {
    /// The bone length of limb body `body`, m (0 for pelvis, chest and head).
    pub fn length(&self, body: usize) -> f64 {
        self.lengths[body]
    }
}

/// A pose: the pelvis origin, the pelvis rotation (body → world) and every
/// other body's rotation relative to its parent. Blends and transforms
/// work on this form (slerp per body, so limbs stay coherent).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPose {
    /// The pelvis origin, world frame, m.
    pub root: Vector3<f64>,
    /// The pelvis rotation (body → world) at [`PELVIS`], every other body's
    /// relative to its parent.
    pub rot: [UnitQuaternion<f64>; BODIES],
}

impl LocalPose {
    /// `w = 0` gives `self`, `1` gives `other`.
    pub fn blend(&self, other: &LocalPose, w: f64) -> LocalPose {
        if w <= 0.0 {
            return *self;
        }
        if w >= 1.0 {
            return *other;
        }
        let mut rot = self.rot;
        for (r, o) in rot.iter_mut().zip(&other.rot) {
            *r = slerp(r, o, w);
        }
        LocalPose {
            root: self.root + (other.root - self.root) * w,
            rot,
        }
    }

    /// The pose moved rigidly: `x -> q x + t` for every point.
    pub fn transformed(&self, q: &UnitQuaternion<f64>, t: &Vector3<f64>) -> LocalPose {
        let mut out = *self;
        out.root = q * self.root + t;
        out.rot[PELVIS] = q * self.rot[PELVIS];
        out
    }

    /// From global rotations (body → world).
    pub fn from_globals(root: Vector3<f64>, global: &[UnitQuaternion<f64>; BODIES]) -> LocalPose {
        let mut rot = *global;
        for b in 1..BODIES {
            if let Some(p) = PARENT[b] {
                rot[b] = global[p].inverse() * global[b];
            }
        }
        LocalPose { root, rot }
    }

    /// Global rotations (body → world).
    pub fn globals(&self) -> [UnitQuaternion<f64>; BODIES] {
        let mut g = self.rot;
        for b in 1..BODIES {
            if let Some(p) = PARENT[b] {
                g[b] = g[p] * self.rot[b];
            }
        }
        g
    }
}

/// Where everything is at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// The 15 NiTE joints, [`Joint::index`] order, metres, world frame.
    pub joints: [Vector3<f64>; Joint::COUNT],
    /// Body → world, per body.
    pub rot: [UnitQuaternion<f64>; BODIES],
    /// The pelvis origin.
    pub root: Vector3<f64>,
}

impl BodyState {
    /// The joint's position, world frame, m.
    pub fn joint(&self, j: Joint) -> Vector3<f64> {
        self.joints[j.index()]
    }

    /// The 15 joints as a [`Pose`], every joint known.
    pub fn pose(&self) -> Pose {
        Pose::from_positions(self.joints)
    }

    /// The segment's frame: its origin (the proximal joint of its bone;
    /// the torso joint for the torso) and its rotation.
    pub fn segment(&self, segment: Segment) -> (Vector3<f64>, UnitQuaternion<f64>) {
        (
            self.joint(segment.proximal_joint()),
            self.rot[segment_body(segment)],
        )
    }
}

/// Forward kinematics.
pub fn forward(dims: &Dims, pose: &LocalPose) -> BodyState {
    let g = pose.globals();
    let p = pose.root;
    let mut j = [Vector3::zeros(); Joint::COUNT];
    let set = |j: &mut [Vector3<f64>; Joint::COUNT], joint: Joint, v: Vector3<f64>| {
        j[joint.index()] = v;
    };
    let torso = p + g[PELVIS] * dims.torso;
    set(&mut j, Joint::Torso, torso);
    set(&mut j, Joint::RightHip, p + g[PELVIS] * dims.hips[0]);
    set(&mut j, Joint::LeftHip, p + g[PELVIS] * dims.hips[1]);
    let neck = torso + g[CHEST] * Vector3::new(-dims.neck_length, 0.0, 0.0);
    set(&mut j, Joint::Neck, neck);
    set(
        &mut j,
        Joint::RightShoulder,
        torso + g[CHEST] * dims.shoulders[0],
    );
    set(
        &mut j,
        Joint::LeftShoulder,
        torso + g[CHEST] * dims.shoulders[1],
    );
    set(&mut j, Joint::Head, neck + g[HEAD] * dims.head);
    for (body, prox, dist) in LIMBS {
        let start = j[prox.index()];
        let end = start + g[body] * Vector3::new(dims.lengths[body], 0.0, 0.0);
        set(&mut j, dist, end);
    }
    BodyState {
        joints: j,
        rot: g,
        root: p,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limbs_follow_their_parents() {
        for (b, parent) in PARENT.iter().enumerate() {
            if let Some(p) = parent {
                assert!(*p < b);
            }
        }
        for (body, prox, _) in LIMBS {
            let seg = Segment::ALL
                .into_iter()
                .find(|s| segment_body(*s) == body)
                .unwrap();
            assert_eq!(seg.proximal_joint(), prox);
        }
    }
}
