//! Fusion with exact sensor orientations (the filter bypassed) reproduces
//! the true joint angles: equations 5-6 lose nothing when the orientations
//! and the reference skeleton are right, whatever the sensors' mounting.
//!
//! The motion is built in closed form: the torso turns and sways, each hip
//! and shoulder flexes, each knee and elbow flexes by a known angle θ(t);
//! every sensor sits on its segment with its own misalignment. The fused
//! skeleton's flexion must equal θ(t) to 1e-6 degrees.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use skelfuse::angles::FlexionAngles;
use skelfuse::fusion::{fused_pose, segment_index, Motions, SegmentMotion};
use skelfuse::skeleton::{Joint, Segment};

/// Segment rotations (segment → camera) at time t, and the true flexions.
struct Motion {
    rotation: [UnitQuaternion<f64>; 9],
    knee_deg: [f64; 2],
    elbow_deg: [f64; 2],
}

fn about(axis: Vector3<f64>, deg: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), deg.to_radians())
}

/// Segments hang along −y at rest; flexion is about the x axis (the
/// subject's medio-lateral axis when facing the camera).
fn motion(t: f64) -> Motion {
    let torso =
        about(Vector3::y(), 25.0 * (0.3 * t).sin()) * about(Vector3::z(), 4.0 * (1.1 * t).sin());
    let knee = [
        30.0 + 25.0 * (1.7 * t).sin(),
        50.0 + 40.0 * (0.9 * t + 1.0).sin(),
    ];
    let elbow = [70.0 + 60.0 * (1.3 * t).sin(), 20.0 + 15.0 * (2.1 * t).cos()];
    let hip = [20.0 * (0.7 * t).sin(), -10.0 + 15.0 * (1.4 * t).cos()];
    let shoulder = [35.0 * (0.5 * t).cos(), 10.0 * t.sin()];
    let mut rotation = [torso; 9];
    let set =
        |rotation: &mut [UnitQuaternion<f64>; 9], s: Segment, q| rotation[segment_index(s)] = q;
    // Knees bend backwards, elbows forwards: opposite signs about x.
    let thigh = |k: usize| torso * about(Vector3::x(), -hip[k]);
    let upper = |k: usize| torso * about(Vector3::x(), -shoulder[k]);
    set(&mut rotation, Segment::RightThigh, thigh(0));
    set(&mut rotation, Segment::LeftThigh, thigh(1));
    set(
        &mut rotation,
        Segment::RightShank,
        thigh(0) * about(Vector3::x(), knee[0]),
    );
    set(
        &mut rotation,
        Segment::LeftShank,
        thigh(1) * about(Vector3::x(), knee[1]),
    );
    set(&mut rotation, Segment::RightUpperArm, upper(0));
    set(&mut rotation, Segment::LeftUpperArm, upper(1));
    set(
        &mut rotation,
        Segment::RightForearm,
        upper(0) * about(Vector3::x(), -elbow[0]),
    );
    set(
        &mut rotation,
        Segment::LeftForearm,
        upper(1) * about(Vector3::x(), -elbow[1]),
    );
    Motion {
        rotation,
        knee_deg: knee,
        elbow_deg: elbow,
    }
}

/// The skeleton at rest (all segment rotations identity), camera frame.
fn rest_skeleton() -> [Vector3<f64>; Joint::COUNT] {
    let mut p = [Vector3::zeros(); Joint::COUNT];
    let mut put = |j: Joint, x: f64, y: f64, z: f64| p[j.index()] = Vector3::new(x, y, z);
    put(Joint::Head, 0.0, 0.75, 2.5);
    put(Joint::Neck, 0.0, 0.6, 2.5);
    put(Joint::Torso, 0.0, 0.35, 2.52);
    put(Joint::RightShoulder, 0.18, 0.6, 2.5);
    put(Joint::RightElbow, 0.18, 0.31, 2.5);
    put(Joint::RightHand, 0.18, 0.05, 2.5);
    put(Joint::LeftShoulder, -0.18, 0.6, 2.5);
    put(Joint::LeftElbow, -0.18, 0.31, 2.5);
    put(Joint::LeftHand, -0.18, 0.05, 2.5);
    put(Joint::RightHip, 0.1, 0.05, 2.5);
    put(Joint::RightKnee, 0.1, -0.4, 2.5);
    put(Joint::RightFoot, 0.1, -0.83, 2.5);
    put(Joint::LeftHip, -0.1, 0.05, 2.5);
    put(Joint::LeftKnee, -0.1, -0.4, 2.5);
    put(Joint::LeftFoot, -0.1, -0.83, 2.5);
    p
}

/// Forward kinematics: the true skeleton for given segment rotations.
fn true_skeleton(
    rotation: &[UnitQuaternion<f64>; 9],
    torso_at: Vector3<f64>,
) -> [Vector3<f64>; Joint::COUNT] {
    let rest = rest_skeleton();
    let mut p = rest;
    let torso_rest = rest[Joint::Torso.index()];
    for j in skelfuse::fusion::TORSO_JOINTS {
        p[j.index()] = torso_at + rotation[0] * (rest[j.index()] - torso_rest);
    }
    for s in skelfuse::fusion::LIMBS {
        let b = s.bone();
        p[b.distal.index()] = p[b.proximal.index()]
            + rotation[segment_index(s)] * (rest[b.distal.index()] - rest[b.proximal.index()]);
    }
    p
}

#[test]
fn exact_orientations_reproduce_the_true_angles() {
    // Each sensor is strapped with its own misalignment of several degrees.
    let mounting: [UnitQuaternion<f64>; 9] = std::array::from_fn(|k| {
        about(
            Vector3::new(1.0, k as f64 - 4.0, 0.5 * k as f64),
            3.0 + k as f64,
        )
    });
    let sensor = |m: &Motion| -> [UnitQuaternion<f64>; 9] {
        std::array::from_fn(|k| m.rotation[k] * mounting[k])
    };
    let t_ref = 0.8;
    let at_ref = motion(t_ref);
    let reference = true_skeleton(&at_ref.rotation, Vector3::new(0.0, 0.35, 2.52));
    let sensor_ref = sensor(&at_ref);
    let mut worst: f64 = 0.0;
    for k in 0..2000 {
        let t = k as f64 * 0.01;
        let m = motion(t);
        let now = sensor(&m);
        let motions: Motions =
            std::array::from_fn(|i| SegmentMotion::Rotated(now[i] * sensor_ref[i].inverse()));
        let torso = Vector3::new(0.2 * t.sin(), 0.35, 2.5 + 0.1 * t.cos());
        let pose = fused_pose(&reference, &motions, Some(torso));
        let angles = FlexionAngles::from_pose(&pose);
        let truth = [m.knee_deg[0], m.knee_deg[1], m.elbow_deg[0], m.elbow_deg[1]];
        for (got, want) in angles.values().iter().zip(truth) {
            worst = worst.max((got - want).abs());
        }
        // The positions too: the fused skeleton is the true one.
        let expected = true_skeleton(&m.rotation, torso);
        for j in Joint::ALL {
            let error = (pose.position(j).expect("known") - expected[j.index()]).norm();
            assert!(error < 1e-12, "{j} at t={t}: {error} m");
        }
    }
    eprintln!("largest flexion error with exact orientations: {worst:.2e} deg");
    assert!(worst < 1e-6, "largest error {worst} deg");
}
