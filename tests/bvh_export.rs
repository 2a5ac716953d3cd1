//! `fuse --bvh` and `export::bvh`, checked through our BVH reader,
//! whose forward kinematics is independent of the writer: the joint
//! positions it computes from the file must be the ones the file was made
//! from.

use std::path::Path;
use std::process::Command;

use nalgebra::{UnitQuaternion, Vector3};
use skelfuse::export::bvh::{animate, write_bvh, write_text, FUSED_BVH_METRES_PER_UNIT};
use skelfuse::mocap::bvh::{parse_bvh, read_bvh_with, Units};
use skelfuse::session::shared_session_dir;
use skelfuse::skeleton::{Joint, JOINT_TREE};

/// The name our reader gives the BVH joint at `joint`: the head, hands and
/// feet end their chains, and an End Site is called after its parent.
fn read_back_name(joint: Joint) -> String {
    let end_of = match joint {
        Joint::Head => Some(Joint::Neck),
        Joint::RightHand => Some(Joint::RightElbow),
        Joint::LeftHand => Some(Joint::LeftElbow),
        Joint::RightFoot => Some(Joint::RightKnee),
        Joint::LeftFoot => Some(Joint::LeftKnee),
        _ => None,
    };
    match end_of {
        Some(parent) => format!("{parent}_end"),
        None => joint.as_str().to_string(),
    }
}

type Row = [Option<Vector3<f64>>; Joint::COUNT];

/// skeleton.csv: times and per row the 15 joints, `None` where empty.
fn read_skeleton_csv(path: &Path) -> (Vec<f64>, Vec<Row>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut times = Vec::new();
    let mut rows = Vec::new();
    for line in text.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 1 + 3 * Joint::COUNT, "{line}");
        times.push(fields[0].parse::<f64>().unwrap());
        rows.push(std::array::from_fn(|j| {
            let xyz = &fields[1 + 3 * j..4 + 3 * j];
            (!xyz.contains(&"")).then(|| {
                Vector3::new(
                    xyz[0].parse().unwrap(),
                    xyz[1].parse().unwrap(),
                    xyz[2].parse().unwrap(),
                )
            })
        }));
    }
    (times, rows)
}

/// The bones of the fused skeleton as (proximal, distal) joints.
fn bones() -> impl Iterator<Item = (Joint, Joint)> {
    JOINT_TREE
        .iter()
        .filter_map(|(joint, parent)| parent.map(|p| (p, *joint)))
}

fn fuse(session: &Path, out: &Path, bvh: bool) {
    let mut command = Command::new(env!("CARGO_BIN_EXE_skelfuse"));
    command.arg("fuse").arg(session).arg("--out").arg(out);
    if bvh {
        command.args(["--bvh", "--frame", "camera"]);
    }
    let status = command.status().unwrap();
    assert!(status.success(), "{command:?}");
}

/// Both shared sessions: every known joint of every frame of skeleton.csv
/// against the reader's forward kinematics of fused.bvh, and the other
/// outputs unchanged by --bvh.
#[test]
fn fused_bvh_reproduces_skeleton_csv_on_the_shared_sessions() {
    for name in ["walk_cmu131_01", "kick_cmu11_01"] {
        let Some(session) = shared_session_dir(name) else {
            return;
        };
        let tmp = tempfile::tempdir().unwrap();
        let (with, without) = (tmp.path().join("with"), tmp.path().join("without"));
        fuse(&session, &with, true);
        fuse(&session, &without, false);
        assert!(!without.join("fused.bvh").exists());
        for file in [
            "angles.csv",
            "kinect_angles.csv",
            "skeleton.csv",
            "orientations.csv",
        ] {
            let (a, b) = (with.join(file), without.join(file));
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{name}: --bvh changed {file}"
            );
        }
        // The report gains its Exports section, and nothing else.
        let md = |dir: &Path| std::fs::read_to_string(dir.join("report.md")).unwrap();
        let (with_md, without_md) = (md(&with), md(&without));
        let (before, exports) = with_md
            .split_once("## Exports\n")
            .expect("an Exports section");
        let after = exports
            .split_once("\n## ")
            .map_or(String::new(), |(_, rest)| format!("## {rest}"));
        assert_eq!(
            format!("{before}{after}"),
            without_md,
            "{name}: --bvh changed report.md"
        );
        assert!(exports.contains("fused_bvh_filled.csv"), "{exports}");
        check_filled_sidecar(name, &with);

        let (times, rows) = read_skeleton_csv(&with.join("skeleton.csv"));
        let bvh = with.join("fused.bvh");
        let clip = read_bvh_with(&bvh, Units::MetresPerUnit(FUSED_BVH_METRES_PER_UNIT)).unwrap();
        assert_eq!(clip.frames(), rows.len(), "{name}: one frame per sample");
        // skeleton.csv prints times to 1 µs; the grid is the IMU's 256 Hz.
        let step = (times[times.len() - 1] - times[0]) / (times.len() - 1) as f64;
        assert!((clip.frame_time_s - step).abs() < 1e-8, "{name}: {step}");
        assert_eq!(clip.frame_time_s, 1.0 / 256.0);
        let detected = read_bvh_with(&bvh, Units::Detect).unwrap();
        assert_eq!(detected.metres_per_unit, 0.01, "{}", detected.unit_note);

        // BVH offsets are fixed: the test of positions needs bones of
        // constant length (the fused skeleton turns rigid bones).
        let mut length_spread: f64 = 0.0;
        for (a, b) in bones() {
            let lengths: Vec<f64> = rows
                .iter()
                .filter_map(|r| Some((r[b.index()]? - r[a.index()]?).norm()))
                .collect();
            let (lo, hi) = lengths
                .iter()
                .fold((f64::INFINITY, 0.0_f64), |(lo, hi), l| {
                    (lo.min(*l), hi.max(*l))
                });
            length_spread = length_spread.max(hi - lo);
        }
        assert!(
            length_spread < 1e-5,
            "{name}: bone lengths vary by {length_spread} m"
        );

        let index: Vec<usize> = Joint::ALL
            .iter()
            .map(|j| clip.joint(&read_back_name(*j)).unwrap())
            .collect();
        let (mut worst, mut worst_root, mut worst_angle) = (0.0_f64, 0.0_f64, 0.0_f64);
        let mut compared = 0;
        for (f, row) in rows.iter().enumerate() {
            let at = |j: Joint| clip.positions[f][index[j.index()]];
            for joint in Joint::ALL {
                let Some(want) = row[joint.index()] else {
                    continue;
                };
                let error = (at(joint) - want).norm();
                worst = worst.max(error);
                if joint == Joint::Torso {
                    worst_root = worst_root.max(error);
                }
                compared += 1;
            }
            for (a, b) in bones() {
                if let (Some(pa), Some(pb)) = (row[a.index()], row[b.index()]) {
                    let angle = (at(b) - at(a)).angle(&(pb - pa)).to_degrees();
                    worst_angle = worst_angle.max(angle);
                }
            }
        }
        eprintln!(
            "{name}: {} frames, {compared} joint positions: worst {:.2e} m (root {:.2e} m), worst bone direction {:.2e}°, bone lengths constant to {:.1e} m; {}",
            rows.len(),
            worst,
            worst_root,
            worst_angle,
            length_spread,
            detected.unit_note
        );
        assert!(worst < 1e-3, "{name}: {worst} m");
        // Both files print the root to 1 µm or better.
        assert!(worst_root < 2e-6, "{name}: root {worst_root} m");
        assert!(worst_angle < 0.1, "{name}: {worst_angle}°");
    }
}

/// fused_bvh_filled.csv lists exactly the frames in which a joint of the
/// hierarchy has no rotation from skeleton.csv: the joint unknown, or all
/// its children (the root also when it is unknown itself).
fn check_filled_sidecar(name: &str, out: &Path) {
    let (_, rows) = read_skeleton_csv(&out.join("skeleton.csv"));
    let text = std::fs::read_to_string(out.join("fused_bvh_filled.csv")).unwrap();
    let mut listed = std::collections::BTreeSet::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (first, last): (usize, usize) = (f[1].parse().unwrap(), f[2].parse().unwrap());
        assert_eq!(f[5].parse::<usize>().unwrap(), last - first + 1, "{line}");
        for k in first..=last {
            listed.insert((f[0].to_string(), k));
        }
    }
    let mut expected = std::collections::BTreeSet::new();
    for (k, row) in rows.iter().enumerate() {
        for (joint, _) in JOINT_TREE.iter() {
            let children: Vec<Joint> = JOINT_TREE
                .iter()
                .filter(|(_, p)| *p == Some(*joint))
                .map(|(c, _)| *c)
                .collect();
            if children.is_empty() {
                continue;
            }
            let turned =
                row[joint.index()].is_some() && children.iter().any(|c| row[c.index()].is_some());
            if !turned {
                expected.insert((joint.as_str().to_string(), k));
            }
        }
    }
    assert_eq!(listed, expected, "{name}: fused_bvh_filled.csv");
    assert!(
        !expected.is_empty(),
        "{name}: the Kinect loses joints: some frames are filled"
    );
    eprintln!(
        "{name}: fused_bvh_filled.csv lists {} joint-frames carried over",
        listed.len()
    );
}

/// A small hierarchy whose root has two children: a pelvis with a spine
/// (ending at a head tip) and a hip (knee, then an ankle).
const NAMES: [&str; 6] = ["pelvis", "spine", "head_tip", "hip", "knee", "ankle"];
const PARENTS: [Option<usize>; 6] = [None, Some(0), Some(1), Some(0), Some(3), Some(4)];

fn rest_offsets() -> [Vector3<f64>; 6] {
    [
        Vector3::new(0.1, 0.9, 0.2),
        Vector3::new(0.0, 0.3, 0.0),
        Vector3::new(0.02, 0.25, 0.01),
        Vector3::new(0.15, -0.05, 0.02),
        Vector3::new(0.0, -0.4, 0.05),
        Vector3::new(0.0, -0.38, -0.02),
    ]
}

const FRAMES: usize = 60;
const FRAME_TIME_S: f64 = 0.01;

/// Frame `k`'s local rotations: the root turns a full circle about y (the
/// vertical) while tilting, so its heading wraps past ±180°; the spine, hip and knee swing about
/// axes perpendicular to their child bones, rotations a BVH of positions
/// determines in closed form.
fn known_locals(k: usize) -> [UnitQuaternion<f64>; 6] {
    let s = k as f64 / FRAMES as f64;
    let tau = std::f64::consts::TAU;
    let offsets = rest_offsets();
    let swing_about = |child: usize, towards: Vector3<f64>, angle: f64| {
        let axis = nalgebra::Unit::new_normalize(offsets[child].cross(&towards));
        UnitQuaternion::from_axis_angle(&axis, angle)
    };
    let id = UnitQuaternion::identity();
    [
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tau * s)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.3 * (tau * s).sin())
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.2),
        swing_about(2, Vector3::z(), 0.5 * (tau * s).sin()),
        id,
        swing_about(4, Vector3::z(), 0.8 * s),
        swing_about(5, Vector3::x(), -1.2 * s),
        id,
    ]
}

/// The test's own forward kinematics: world rotations and positions.
fn pose(k: usize) -> (Vec<UnitQuaternion<f64>>, Vec<Vector3<f64>>) {
    let offsets = rest_offsets();
    let locals = known_locals(k);
    let mut world = Vec::new();
    let mut at: Vec<Vector3<f64>> = Vec::new();
    for j in 0..NAMES.len() {
        let (r, p) = match PARENTS[j] {
            None => (locals[j], offsets[j]),
            Some(p) => (world[p] * locals[j], at[p] + world[p] * offsets[j]),
        };
        world.push(r);
        at.push(p);
    }
    (world, at)
}

fn synthetic_animation() -> skelfuse::export::bvh::BvhAnimation {
    let names: Vec<String> = NAMES.iter().map(|n| n.to_string()).collect();
    let rest: Vec<Vector3<f64>> = {
        // The rest pose: every rotation the identity.
        let offsets = rest_offsets();
        let mut at: Vec<Vector3<f64>> = Vec::new();
        for j in 0..NAMES.len() {
            let base = PARENTS[j].map_or_else(Vector3::zeros, |p| at[p]);
            at.push(base + offsets[j]);
        }
        at
    };
    let times: Vec<f64> = (0..FRAMES).map(|k| 2.0 + k as f64 * FRAME_TIME_S).collect();
    let frames: Vec<Vec<Option<Vector3<f64>>>> = (0..FRAMES)
        .map(|k| pose(k).1.into_iter().map(Some).collect())
        .collect();
    animate(&names, &PARENTS, &rest, &times, &frames).unwrap()
}

#[test]
fn a_known_motion_of_a_small_chain_round_trips_to_1e_6() {
    let animation = synthetic_animation();
    let mut text = Vec::new();
    write_text(&mut text, &animation, FUSED_BVH_METRES_PER_UNIT).unwrap();
    let text = String::from_utf8(text).unwrap();
    let clip = parse_bvh(&text, "chain.bvh", Units::MetresPerUnit(0.01)).unwrap();
    // Our reader calls the End Sites after their parents.
    let read_names = ["pelvis", "spine", "spine_end", "hip", "knee", "knee_end"];
    assert_eq!(clip.joint_names, read_names);
    assert_eq!(clip.parents, PARENTS);
    let (mut worst_m, mut worst_rad) = (0.0_f64, 0.0_f64);
    for k in 0..FRAMES {
        let (world, at) = pose(k);
        for j in 0..NAMES.len() {
            worst_m = worst_m.max((clip.positions[k][j] - at[j]).norm());
            // An End Site carries no rotation of its own.
            if PARENTS.contains(&Some(j)) {
                worst_rad = worst_rad.max(clip.rotations[k][j].angle_to(&world[j]));
            }
        }
    }
    eprintln!(
        "synthetic chain: worst position {worst_m:.1e} m, worst rotation {worst_rad:.1e} rad"
    );
    assert!(worst_m < 1e-6, "{worst_m} m");
    assert!(worst_rad < 1e-6, "{worst_rad} rad");
    // Every angle moves little from frame to frame: the heading crossing
    // ±180° is written unwrapped, and ZXY has no lock on the way.
    let lines: Vec<Vec<f64>> = text
        .lines()
        .skip_while(|l| !l.starts_with("Frame Time"))
        .skip(1)
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let jump = lines
        .windows(2)
        .flat_map(|w| w[0].iter().zip(&w[1]).skip(3).map(|(a, b)| (b - a).abs()))
        .fold(0.0_f64, f64::max);
    assert!(jump < 15.0, "{jump}°");
    let heading = lines[FRAMES - 1][5] - lines[0][5];
    assert!(heading.abs() > 300.0, "{heading}°");
}

#[test]
fn the_written_header_reads_back_with_its_units_frames_and_frame_time() {
    let animation = synthetic_animation();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("chain.bvh");
    write_bvh(&path, &animation, FUSED_BVH_METRES_PER_UNIT).unwrap();
    for units in [
        Units::MetresPerUnit(FUSED_BVH_METRES_PER_UNIT),
        Units::Detect,
    ] {
        let clip = read_bvh_with(&path, units).unwrap();
        assert_eq!(clip.metres_per_unit, 0.01, "{}", clip.unit_note);
        assert_eq!(clip.frames(), FRAMES);
        assert!((clip.frame_time_s - FRAME_TIME_S).abs() < 1e-15);
        assert_eq!(clip.joint_names.len(), NAMES.len());
    }
    // The same motion in metres reads back the same.
    let metres = dir.path().join("chain_m.bvh");
    write_bvh(&metres, &animation, 1.0).unwrap();
    let (cm, m) = (
        read_bvh_with(&path, Units::MetresPerUnit(0.01)).unwrap(),
        read_bvh_with(&metres, Units::Detect).unwrap(),
    );
    assert_eq!(m.metres_per_unit, 1.0, "{}", m.unit_note);
    // Offsets in metres are printed to 1 µm.
    for (a, b) in cm
        .positions
        .iter()
        .flatten()
        .zip(m.positions.iter().flatten())
    {
        assert!((a - b).norm() < 1e-5);
    }
}
