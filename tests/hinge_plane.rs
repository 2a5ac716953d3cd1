//! A physical invariant of the fused skeleton: each limb bone of a knee or
//! elbow with a trusted hinge fit stays perpendicular to that hinge axis,
//! every sample, through every calibration step (bone fit, hinge plane,
//! mounting prior, neutral-stand prior). A stand prior turning the forearm
//! in the plane of the two bones would take it partly out of its hinge
//! plane (5° on a simulated session). Checked on the shared sessions.

mod report_support;
mod truth_support;

use std::collections::HashMap;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use report_support::fuse_cli;
use truth_support::shared_session;

/// Each sensor's hinge axis (sensor frame) from report.md's lines
/// `  RA: axis (x, y, z) in the sensor frame; ...` under a hinge that is
/// `used`.
fn trusted_axes(report: &str) -> HashMap<String, Vector3<f64>> {
    let mut axes = HashMap::new();
    let mut trusted = false;
    for line in report.lines() {
        if line.starts_with("- ") && line.contains("hinge fit over") {
            trusted = line.ends_with(": used");
            continue;
        }
        let Some(rest) = line.trim_start_matches(['-', ' ']).split_once(": axis (") else {
            continue;
        };
        if !trusted {
            continue;
        }
        let numbers: Vec<f64> = rest
            .1
            .split(')')
            .next()
            .expect("axis")
            .split(',')
            .map(|v| v.trim().parse().expect("number"))
            .collect();
        axes.insert(
            rest.0.trim().to_string(),
            Vector3::new(numbers[0], numbers[1], numbers[2]),
        );
    }
    axes
}

/// A CSV's columns by name.
fn columns(path: &Path) -> HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let mut out: HashMap<String, Vec<f64>> =
        header.iter().map(|h| (h.clone(), Vec::new())).collect();
    for line in lines {
        for (h, cell) in header.iter().zip(line.split(',')) {
            out.get_mut(h)
                .expect("column")
                .push(cell.parse().unwrap_or(f64::NAN));
        }
    }
    out
}

/// (sensor, proximal joint, distal joint) of each limb.
const LIMBS: [(&str, &str, &str); 8] = [
    ("RA", "right_shoulder", "right_elbow"),
    ("LA", "left_shoulder", "left_elbow"),
    ("RF", "right_elbow", "right_hand"),
    ("LF", "left_elbow", "left_hand"),
    ("RT", "right_hip", "right_knee"),
    ("LT", "left_hip", "left_knee"),
    ("RS", "right_knee", "right_foot"),
    ("LS", "left_knee", "left_foot"),
];

fn check(name: &str) {
    let Some(dir) = shared_session(name) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tmp");
    fuse_cli(&dir, tmp.path(), &[]);
    let report = std::fs::read_to_string(tmp.path().join("report.md")).expect("report");
    let axes = trusted_axes(&report);
    let skeleton = columns(&tmp.path().join("skeleton.csv"));
    let orientations = columns(&tmp.path().join("orientations.csv"));
    assert_eq!(
        skeleton["time_s"], orientations["time_s"],
        "{name}: one time grid"
    );
    let mut checked = 0;
    for (sensor, proximal, distal) in LIMBS {
        let Some(axis) = axes.get(sensor) else {
            continue;
        };
        let q = |c: &str, i: usize| orientations[&format!("{sensor}_q{c}")][i];
        let p = |j: &str, i: usize| {
            Vector3::new(
                skeleton[&format!("{j}_x")][i],
                skeleton[&format!("{j}_y")][i],
                skeleton[&format!("{j}_z")][i],
            )
        };
        let mut worst: f64 = 0.0;
        for i in 0..skeleton["time_s"].len() {
            let bone = p(distal, i) - p(proximal, i);
            let rotation = UnitQuaternion::from_quaternion(Quaternion::new(
                q("w", i),
                q("x", i),
                q("y", i),
                q("z", i),
            ));
            if !bone
                .iter()
                .chain(rotation.coords.iter())
                .all(|v| v.is_finite())
            {
                continue;
            }
            let off = (rotation * axis).angle(&bone).to_degrees() - 90.0;
            worst = worst.max(off.abs());
        }
        eprintln!("{name} {sensor}: bone at most {worst:.3}° off the plane across its hinge axis");
        // The report's axes have three decimals (0.06°).
        assert!(
            worst < 0.3,
            "{name} {sensor}: bone {worst:.2}° off its hinge plane"
        );
        checked += 1;
    }
    assert!(
        checked >= 6,
        "{name}: only {checked} limbs with a trusted hinge"
    );
}

#[test]
fn the_walks_limb_bones_stay_on_their_hinge_planes() {
    check("walk_cmu131_01");
}

#[test]
fn the_kicks_limb_bones_stay_on_their_hinge_planes() {
    check("kick_cmu11_01");
}
