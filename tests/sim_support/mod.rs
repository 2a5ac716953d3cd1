//! Shared by the sim_* tests: a synthetic walking clip built here (BVH
//! names and conventions, our own forward kinematics, so the tests need
//! neither /work/shared nor the readers), the same motion as BVH text, and
//! file helpers.

#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{UnitQuaternion, Vector3};
use skelfuse::mocap::clip::MotionClip;

pub const FRAME_TIME_S: f64 = 1.0 / 120.0;

/// name, parent, offset (m), y up, the subject facing +z, left = +x.
fn hierarchy() -> Vec<(&'static str, Option<&'static str>, [f64; 3])> {
    vec![
        ("Hips", None, [0.0, 0.0, 0.0]),
        ("LeftUpLeg", Some("Hips"), [0.09, -0.06, 0.0]),
        ("LeftLeg", Some("LeftUpLeg"), [0.0, -0.42, 0.0]),
        ("LeftFoot", Some("LeftLeg"), [0.0, -0.41, 0.0]),
        ("LeftFoot_end", Some("LeftFoot"), [0.0, -0.05, 0.14]),
        ("RightUpLeg", Some("Hips"), [-0.09, -0.06, 0.0]),
        ("RightLeg", Some("RightUpLeg"), [0.0, -0.42, 0.0]),
        ("RightFoot", Some("RightLeg"), [0.0, -0.41, 0.0]),
        ("RightFoot_end", Some("RightFoot"), [0.0, -0.05, 0.14]),
        ("Spine", Some("Hips"), [0.0, 0.12, -0.02]),
        ("Spine1", Some("Spine"), [0.0, 0.2, 0.0]),
        ("Neck", Some("Spine1"), [0.0, 0.22, 0.0]),
        ("Head", Some("Neck"), [0.0, 0.1, 0.02]),
        ("Head_end", Some("Head"), [0.0, 0.18, 0.0]),
        ("LeftShoulder", Some("Spine1"), [0.03, 0.17, 0.0]),
        ("LeftArm", Some("LeftShoulder"), [0.15, 0.0, 0.0]),
        ("LeftForeArm", Some("LeftArm"), [0.0, -0.29, 0.0]),
        ("LeftHand", Some("LeftForeArm"), [0.0, -0.26, 0.0]),
        ("LeftHand_end", Some("LeftHand"), [0.0, -0.08, 0.0]),
        ("RightShoulder", Some("Spine1"), [-0.03, 0.17, 0.0]),
        ("RightArm", Some("RightShoulder"), [-0.15, 0.0, 0.0]),
        ("RightForeArm", Some("RightArm"), [0.0, -0.29, 0.0]),
        ("RightHand", Some("RightForeArm"), [0.0, -0.26, 0.0]),
        ("RightHand_end", Some("RightHand"), [0.0, -0.08, 0.0]),
    ]
}

/// Per joint, the (yaw about y, pitch about x, roll about z) channels in
/// degrees at time t: a 1 Hz gait with arm swing, knee and elbow flexion.
fn channels(name: &str, t: f64) -> [f64; 3] {
    let w = std::f64::consts::TAU;
    let s = |f: f64, p: f64| (w * f * t + p).sin();
    let c = |f: f64, p: f64| (w * f * t + p).cos();
    let pi = std::f64::consts::PI;
    match name {
        "Hips" => [10.0 * s(0.25, 0.0), 3.0 * s(2.0, 0.0), 2.0 * s(1.0, 0.3)],
        // Negative pitch swings the leg forward (hip flexion).
        "LeftUpLeg" => [0.0, -(10.0 + 25.0 * s(1.0, 0.0)), 0.0],
        "RightUpLeg" => [0.0, -(10.0 + 25.0 * s(1.0, pi)), 0.0],
        // Positive pitch bends the knee (shank backward): 5-65 degrees.
        "LeftLeg" => [0.0, 5.0 + 30.0 * (1.0 - c(1.0, 1.0)), 0.0],
        "RightLeg" => [0.0, 5.0 + 30.0 * (1.0 - c(1.0, 1.0 + pi)), 0.0],
        "Spine" => [0.0, 2.0 * s(2.0, 0.5), 0.0],
        "Spine1" => [5.0 * s(1.0, 0.0), 0.0, 0.0],
        "Head" => [0.0, 3.0 * s(0.5, 0.0), 0.0],
        "LeftArm" => [0.0, 20.0 * s(1.0, pi), 8.0],
        "RightArm" => [0.0, 20.0 * s(1.0, 0.0), -8.0],
        // Negative pitch bends the elbow (forearm forward): 15-55 degrees.
        "LeftForeArm" => [
            10.0 * s(1.0, 0.0),
            -(15.0 + 20.0 * (1.0 - c(1.0, 0.2))),
            0.0,
        ],
        "RightForeArm" => [
            -10.0 * s(1.0, 0.0),
            -(15.0 + 20.0 * (1.0 - c(1.0, 0.2 + pi))),
            0.0,
        ],
        _ => [0.0; 3],
    }
}

fn root_position(t: f64) -> Vector3<f64> {
    let w = std::f64::consts::TAU;
    Vector3::new(
        0.1 * (w * 0.25 * t).sin(),
        0.95 + 0.015 * (w * 2.0 * t).cos(),
        0.6 * t,
    )
}

fn local_rotation(ch: [f64; 3]) -> UnitQuaternion<f64> {
    let r =
        |axis: Vector3<f64>, deg: f64| UnitQuaternion::from_scaled_axis(axis * deg.to_radians());
    // Channel order "Yrotation Xrotation Zrotation": R = Ry Rx Rz.
    r(Vector3::y(), ch[0]) * r(Vector3::x(), ch[1]) * r(Vector3::z(), ch[2])
}

/// The synthetic clip: `seconds` long at 120 Hz.
pub fn synthetic_clip(seconds: f64) -> MotionClip {
    let h = hierarchy();
    let names: Vec<String> = h.iter().map(|j| j.0.to_string()).collect();
    let parents: Vec<Option<usize>> = h
        .iter()
        .map(|j| j.1.map(|p| names.iter().position(|n| n == p).unwrap()))
        .collect();
    let frames = (seconds / FRAME_TIME_S).round() as usize + 1;
    let mut positions = Vec::with_capacity(frames);
    let mut rotations = Vec::with_capacity(frames);
    for f in 0..frames {
        let t = f as f64 * FRAME_TIME_S;
        let mut p = vec![Vector3::zeros(); h.len()];
        let mut r = vec![UnitQuaternion::identity(); h.len()];
        for (k, (name, _, offset)) in h.iter().enumerate() {
            let local = local_rotation(channels(name, t));
            match parents[k] {
                None => {
                    p[k] = root_position(t);
                    r[k] = local;
                }
                Some(pa) => {
                    p[k] = p[pa] + r[pa] * Vector3::from(*offset);
                    r[k] = r[pa] * local;
                }
            }
        }
        positions.push(p);
        rotations.push(r);
    }
    MotionClip {
        source: "synthetic_walk.bvh".into(),
        frame_time_s: FRAME_TIME_S,
        joint_names: names,
        parents,
        positions,
        rotations,
        metres_per_unit: 1.0,
        unit_note: "synthetic, metres".into(),
    }
}

/// The same motion as BVH text (end sites as `End Site`).
pub fn synthetic_bvh(seconds: f64) -> String {
    let h = hierarchy();
    let mut out = String::from("HIERARCHY\n");
    fn write(
        out: &mut String,
        h: &[(&str, Option<&str>, [f64; 3])],
        k: usize,
        depth: usize,
        order: &mut Vec<usize>,
    ) {
        let pad = "  ".repeat(depth);
        let (name, parent, o) = h[k];
        let children: Vec<usize> = (0..h.len()).filter(|&c| h[c].1 == Some(name)).collect();
        if name.ends_with("_end") {
            out.push_str(&format!(
                "{pad}End Site\n{pad}{{\n{pad}  OFFSET {} {} {}\n{pad}}}\n",
                o[0], o[1], o[2]
            ));
            return;
        }
        order.push(k);
        let kind = if parent.is_none() { "ROOT" } else { "JOINT" };
        out.push_str(&format!("{pad}{kind} {name}\n{pad}{{\n"));
        out.push_str(&format!("{pad}  OFFSET {} {} {}\n", o[0], o[1], o[2]));
        if parent.is_none() {
            out.push_str(&format!(
                "{pad}  CHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation\n"
            ));
        } else {
            out.push_str(&format!(
                "{pad}  CHANNELS 3 Yrotation Xrotation Zrotation\n"
            ));
        }
        for c in children {
            write(out, h, c, depth + 1, order);
        }
        out.push_str(&format!("{pad}}}\n"));
    }
    let mut order = Vec::new();
    write(&mut out, &h, 0, 0, &mut order);
    let frames = (seconds / FRAME_TIME_S).round() as usize + 1;
    out.push_str(&format!(
        "MOTION\nFrames: {frames}\nFrame Time: {FRAME_TIME_S:.10}\n"
    ));
    for f in 0..frames {
        let t = f as f64 * FRAME_TIME_S;
        let mut values: Vec<String> = Vec::new();
        for &k in &order {
            if k == 0 {
                let p = root_position(t);
                values.extend([p.x, p.y, p.z].iter().map(|v| format!("{v:.6}")));
            }
            let c = channels(h[k].0, t);
            values.extend(c.iter().map(|v| format!("{v:.6}")));
        }
        out.push_str(&values.join(" "));
        out.push('\n');
    }
    out
}

/// Every file under `dir`, relative path → bytes.
pub fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    walk(dir, dir, &mut out);
    out
}

/// The shared mocap folder, when present.
pub fn shared_mocap() -> Option<PathBuf> {
    let found = skelfuse::session::shared_data_dir()
        .map(|d| d.join("data/mocap/cmu"))
        .filter(|d| d.is_dir());
    if found.is_none() {
        skelfuse::session::skip_without_shared("../shared/data/mocap/cmu not found");
    }
    found
}
