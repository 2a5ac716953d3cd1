//! Flexion from bone vectors: the angle of the spec's `reference.csv`
//! ("the angle between the proximal bone and the distal bone: 0 with the
//! limb straight, growing as it bends"), computed the same way for the
//! Kinect skeleton, the fused skeleton and any skeleton a test builds, and
//! the four column names that `reference.csv`, `angles.csv` and
//! `kinect_angles.csv` share.
//!
//! This angle has no sign and no plane: it cannot tell flexion from
//! hyperextension, nor a knee bending backwards from one bending sideways
//! (the paper's remark that the Kinect "allows the knee joint to bend in any
//! direction", section 3.2). The signed, three-axis angles are in
//! [`super::jcs`].

use nalgebra::{UnitQuaternion, Vector3};

use crate::skeleton::{KinectFrame, Pose, Segment};

/// The angle in degrees between two bone directions, in [0, 180]: 0 when
/// they point the same way (limb straight), 180 when folded back.
///
/// Computed as `atan2(|a × b|, a · b)` rather than `acos` of the normalised
/// dot product: near 0° and 180° the cosine is flat, so `acos` loses half
/// the digits (an angle of 1e-8 rad has a cosine that rounds to exactly 1),
/// while the sine carried by the cross product keeps them. Both vectors are
/// normalised first so that the products cannot overflow or underflow
/// whatever the units. NaN when either vector is zero or not finite: a bone
/// of zero length has no direction.
pub fn flexion_deg(proximal: Vector3<f64>, distal: Vector3<f64>) -> f64 {
    match (direction(proximal), direction(distal)) {
        (Some(a), Some(b)) => a.cross(&b).norm().atan2(a.dot(&b)).to_degrees(),
        _ => f64::NAN,
    }
}

/// The unit vector along `v`; `None` when `v` is zero or not finite. Scaled
/// by its largest component first, so that the squares in the norm can
/// neither overflow nor underflow.
fn direction(v: Vector3<f64>) -> Option<Vector3<f64>> {
    let largest = v.amax();
    if !(largest > 0.0 && largest.is_finite()) {
        return None;
    }
    Some((v / largest).normalize())
}

/// The flexion between two segments of a pose: [`flexion_deg`] of their
/// bone vectors (proximal joint to distal joint, [`Segment::bone`]); NaN
/// when any of the joints is unknown, so that a lost joint shows as a gap
/// rather than as a made-up angle.
pub fn segment_flexion_deg(pose: &Pose, proximal: Segment, distal: Segment) -> f64 {
    match (pose.bone_vector(proximal), pose.bone_vector(distal)) {
        (Some(p), Some(d)) => flexion_deg(p, d),
        _ => f64::NAN,
    }
}

/// The same flexion from two segment orientations (segment frame → global,
/// see [`super`]): the angle between the segments' x axes, which the sensor
/// mounting puts along the bones. This is the bone-vector angle of a
/// skeleton whose bones follow the sensors exactly.
pub fn axis_flexion_deg(q_proximal: &UnitQuaternion<f64>, q_distal: &UnitQuaternion<f64>) -> f64 {
    flexion_deg(
        q_proximal * Vector3::x_axis().into_inner(),
        q_distal * Vector3::x_axis().into_inner(),
    )
}

/// The four flexion angles of `reference.csv`, in degrees; NaN where a
/// joint is unknown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlexionAngles {
    /// Right knee flexion, degrees (0 straight); NaN when unknown.
    pub right_knee: f64,
    /// Left knee flexion, degrees (0 straight); NaN when unknown.
    pub left_knee: f64,
    /// Right elbow flexion, degrees (0 straight); NaN when unknown.
    pub right_elbow: f64,
    /// Left elbow flexion, degrees (0 straight); NaN when unknown.
    pub left_elbow: f64,
}

/// A column of an angles file: its name and the field it holds.
pub type FlexionColumn = (&'static str, fn(&FlexionAngles) -> f64);

/// The columns of `reference.csv` / `angles.csv` / `kinect_angles.csv`
/// after `time_s`, in the spec's order, each with the field it holds, so
/// that writers and evaluators cannot disagree on names or order.
pub const FLEXION_COLUMNS: [FlexionColumn; 4] = [
    ("right_knee_flexion_deg", |a| a.right_knee),
    ("left_knee_flexion_deg", |a| a.left_knee),
    ("right_elbow_flexion_deg", |a| a.right_elbow),
    ("left_elbow_flexion_deg", |a| a.left_elbow),
];

impl FlexionAngles {
    /// Every angle unknown.
    pub const NAN: FlexionAngles = FlexionAngles {
        right_knee: f64::NAN,
        left_knee: f64::NAN,
        right_elbow: f64::NAN,
        left_elbow: f64::NAN,
    };

    /// The angles of a pose, each from its proximal and distal bones
    /// (thigh/shank, upper arm/forearm), as the spec defines them.
    pub fn from_pose(pose: &Pose) -> Self {
        use Segment as S;
        FlexionAngles {
            right_knee: segment_flexion_deg(pose, S::RightThigh, S::RightShank),
            left_knee: segment_flexion_deg(pose, S::LeftThigh, S::LeftShank),
            right_elbow: segment_flexion_deg(pose, S::RightUpperArm, S::RightForearm),
            left_elbow: segment_flexion_deg(pose, S::LeftUpperArm, S::LeftForearm),
        }
    }

    /// The angles of the tracker's skeleton (confidence-0 joints unknown):
    /// what `kinect_angles.csv` holds.
    pub fn from_kinect(frame: &KinectFrame) -> Self {
        Self::from_pose(&Pose::from(frame))
    }

    /// The values in [`FLEXION_COLUMNS`] order.
    pub fn values(&self) -> [f64; 4] {
        FLEXION_COLUMNS.map(|(_, get)| get(self))
    }

    /// The inverse of [`FlexionAngles::values`] (e.g. a row read back).
    pub fn from_values(v: [f64; 4]) -> Self {
        FlexionAngles {
            right_knee: v[0],
            left_knee: v[1],
            right_elbow: v[2],
            left_elbow: v[3],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::{Joint, KinectJoint};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    /// A subject standing straight 2.5 m in front of the camera, facing it,
    /// arms hanging: camera x is the subject's right, y up, z away from the
    /// camera (so the subject's back is +z).
    fn standing() -> Pose {
        let p = |x, y| Vector3::new(x, y, 2.5);
        let mut pose = Pose::default();
        for (joint, pos) in [
            (Joint::Head, p(0.0, 0.65)),
            (Joint::Neck, p(0.0, 0.45)),
            (Joint::Torso, p(0.0, 0.2)),
            (Joint::RightShoulder, p(0.18, 0.45)),
            (Joint::RightElbow, p(0.18, 0.17)),
            (Joint::RightHand, p(0.18, -0.1)),
            (Joint::LeftShoulder, p(-0.18, 0.45)),
            (Joint::LeftElbow, p(-0.18, 0.17)),
            (Joint::LeftHand, p(-0.18, -0.1)),
            (Joint::RightHip, p(0.1, -0.05)),
            (Joint::RightKnee, p(0.1, -0.5)),
            (Joint::RightFoot, p(0.1, -0.92)),
            (Joint::LeftHip, p(-0.1, -0.05)),
            (Joint::LeftKnee, p(-0.1, -0.5)),
            (Joint::LeftFoot, p(-0.1, -0.92)),
        ] {
            pose.set(joint, Some(pos));
        }
        pose
    }

    fn deg(v: f64) -> f64 {
        v.to_radians()
    }

    #[test]
    fn vectors_at_known_angles() {
        let x = Vector3::x();
        assert_eq!(flexion_deg(x, x), 0.0);
        assert_eq!(flexion_deg(x, 3.0 * x), 0.0);
        assert_eq!(flexion_deg(x, -x), 180.0);
        assert_relative_eq!(flexion_deg(x, Vector3::y()), 90.0, epsilon = 1e-12);
        assert_relative_eq!(
            flexion_deg(x, Vector3::new(1.0, 3f64.sqrt(), 0.0)),
            60.0,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            flexion_deg(Vector3::new(0.0, -2.0, 0.0), Vector3::new(0.0, -1.0, -1.0)),
            45.0,
            epsilon = 1e-12
        );
        assert_relative_eq!(
            flexion_deg(Vector3::new(1.0, 1.0, 1.0), Vector3::new(-1.0, -1.0, 1.0)),
            (-1f64 / 3.0).acos().to_degrees(),
            epsilon = 1e-12
        );
    }

    #[test]
    fn nearly_parallel_and_antiparallel_keep_their_digits() {
        // cos(1e-8) rounds to exactly 1.0, so acos would answer 0.
        let t: f64 = 1e-8;
        assert_eq!(t.cos(), 1.0);
        let a = Vector3::new(0.3, -0.4, 0.0);
        let b = Vector3::new(
            t.cos() * 0.6 + t.sin() * 0.8,
            t.sin() * 0.6 - t.cos() * 0.8,
            0.0,
        );
        assert_relative_eq!(flexion_deg(a, b).to_radians(), t, max_relative = 1e-7);
        assert_relative_eq!(
            flexion_deg(a, -b).to_radians(),
            std::f64::consts::PI - t,
            max_relative = 1e-15
        );
        // Out of plane too.
        let c = Vector3::new(1.0, 0.0, 0.0);
        let d = Vector3::new(t.cos(), 0.0, t.sin());
        assert_relative_eq!(flexion_deg(c, d).to_radians(), t, max_relative = 1e-7);
    }

    #[test]
    fn degenerate_vectors_give_nan() {
        let x = Vector3::x();
        assert!(flexion_deg(Vector3::zeros(), x).is_nan());
        assert!(flexion_deg(x, Vector3::zeros()).is_nan());
        assert!(flexion_deg(x, Vector3::new(f64::NAN, 0.0, 0.0)).is_nan());
        assert!(flexion_deg(Vector3::new(f64::INFINITY, 0.0, 0.0), x).is_nan());
        // Tiny and huge bones still have a direction.
        assert_relative_eq!(flexion_deg(1e-300 * x, 1e300 * Vector3::y()), 90.0);
    }

    #[test]
    fn standing_pose_is_straight() {
        let a = FlexionAngles::from_pose(&standing());
        for v in a.values() {
            assert!(v.abs() < 1e-6, "{a:?}");
        }
    }

    #[test]
    fn knee_bent_90_in_the_sagittal_plane() {
        let mut pose = standing();
        let knee = pose.position(Joint::RightKnee).unwrap();
        // Shank pointing backwards (+z is the subject's back).
        pose.set(Joint::RightFoot, Some(knee + Vector3::new(0.0, 0.0, 0.42)));
        let a = FlexionAngles::from_pose(&pose);
        assert_relative_eq!(a.right_knee, 90.0, epsilon = 1e-12);
        assert!(a.left_knee.abs() < 1e-6);
        assert!(a.right_elbow.abs() < 1e-6 && a.left_elbow.abs() < 1e-6);
    }

    #[test]
    fn left_elbow_bent_45_and_right_knee_bent_sideways() {
        let mut pose = standing();
        let elbow = pose.position(Joint::LeftElbow).unwrap();
        let fore = Vector3::new(0.0, -deg(45.0).cos(), -deg(45.0).sin()) * 0.27;
        pose.set(Joint::LeftHand, Some(elbow + fore));
        // The bone angle has no plane: a knee bent 30° outward reads 30.
        let knee = pose.position(Joint::RightKnee).unwrap();
        let shank = Vector3::new(deg(30.0).sin(), -deg(30.0).cos(), 0.0) * 0.42;
        pose.set(Joint::RightFoot, Some(knee + shank));
        let a = FlexionAngles::from_pose(&pose);
        assert_relative_eq!(a.left_elbow, 45.0, epsilon = 1e-12);
        assert_relative_eq!(a.right_knee, 30.0, epsilon = 1e-12);
        assert!(a.right_elbow.abs() < 1e-6);
    }

    #[test]
    fn missing_joints_give_nan_for_their_angles_only() {
        for (missing, affected) in [
            (Joint::RightHip, 0),
            (Joint::RightKnee, 0),
            (Joint::RightFoot, 0),
            (Joint::LeftHip, 1),
            (Joint::LeftKnee, 1),
            (Joint::LeftFoot, 1),
            (Joint::RightShoulder, 2),
            (Joint::RightElbow, 2),
            (Joint::RightHand, 2),
            (Joint::LeftShoulder, 3),
            (Joint::LeftElbow, 3),
            (Joint::LeftHand, 3),
        ] {
            let mut pose = standing();
            pose.set(missing, None);
            let v = FlexionAngles::from_pose(&pose).values();
            for (i, x) in v.iter().enumerate() {
                assert_eq!(x.is_nan(), i == affected, "{missing}: {v:?}");
            }
        }
        for joint in [Joint::Head, Joint::Neck, Joint::Torso] {
            let mut pose = standing();
            pose.set(joint, None);
            assert!(FlexionAngles::from_pose(&pose)
                .values()
                .iter()
                .all(|v| !v.is_nan()));
        }
        assert!(FlexionAngles::from_pose(&Pose::default())
            .values()
            .iter()
            .all(|v| v.is_nan()));
    }

    #[test]
    fn kinect_frame_confidence_zero_is_a_gap() {
        let pose = standing();
        let mut frame = KinectFrame {
            time_s: 1.0,
            joints: pose.joints.map(|p| KinectJoint {
                position: p,
                confidence: 1.0,
            }),
        };
        frame.joints[Joint::LeftKnee.index()] = KinectJoint {
            position: None,
            confidence: 0.0,
        };
        let a = FlexionAngles::from_kinect(&frame);
        assert!(a.left_knee.is_nan());
        assert!(a.right_knee.abs() < 1e-6);
    }

    #[test]
    fn columns_are_the_specs_and_pick_their_fields() {
        let names = FLEXION_COLUMNS.map(|(n, _)| n);
        assert_eq!(
            names,
            [
                "right_knee_flexion_deg",
                "left_knee_flexion_deg",
                "right_elbow_flexion_deg",
                "left_elbow_flexion_deg"
            ]
        );
        assert_eq!(names, crate::session::REFERENCE_COLUMNS);
        let a = FlexionAngles {
            right_knee: 1.0,
            left_knee: 2.0,
            right_elbow: 3.0,
            left_elbow: 4.0,
        };
        assert_eq!(a.values(), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(FlexionAngles::from_values(a.values()), a);
        assert!(FlexionAngles::NAN.values().iter().all(|v| v.is_nan()));
    }

    #[test]
    fn axis_flexion_is_the_angle_between_x_axes() {
        let id = UnitQuaternion::identity();
        assert_eq!(axis_flexion_deg(&id, &id), 0.0);
        let bent = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg(70.0));
        assert_relative_eq!(axis_flexion_deg(&id, &bent), 70.0, epsilon = 1e-12);
        // Rotation about the bone itself changes nothing.
        let twisted = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), deg(50.0));
        assert!(axis_flexion_deg(&id, &twisted).abs() < 1e-12);
        // Nor does a common rotation of both segments.
        let g = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        assert_relative_eq!(axis_flexion_deg(&g, &(g * bent)), 70.0, epsilon = 1e-12);
    }

    proptest! {
        #[test]
        fn flexion_of_a_vector_rotated_by_a_known_angle(
            (ax, ay, az) in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
            (px, py, pz) in (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64),
            angle in 0.0..180.0f64,
            scale in 1e-3..1e3f64,
        ) {
            let a = Vector3::new(ax, ay, az);
            let axis = a.cross(&Vector3::new(px, py, pz));
            prop_assume!(a.norm() > 1e-3 && axis.norm() > 1e-3);
            // Rotating about an axis perpendicular to `a` turns it by exactly `angle`.
            let r = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle.to_radians());
            let b = r * a * scale;
            prop_assert!((flexion_deg(a, b) - angle).abs() < 1e-9);
            prop_assert!((flexion_deg(b, a) - angle).abs() < 1e-9);
        }
    }
}
