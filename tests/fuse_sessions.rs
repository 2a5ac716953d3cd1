//! `skelfuse fuse` on the shared simulated sessions (real CMU motion, with a
//! realistic sensor and Kinect model): the fused skeleton must beat the
//! Kinect alone on every joint, and stay within the paper's range. Also the
//! normal field conditions: a missing sensor, bad input. Needs ../shared;
//! skips with a message without it.

mod report_support;
mod truth_support;

use std::fs;
use std::path::Path;
use std::process::{Command, Output};

use report_support::{copy_session, read_report as report, scores, scores_in};
use skelfuse::results::angles_csv::read_angles_csv;
use skelfuse::results::skeleton_csv::read_skeleton_csv;
use skelfuse::session::{read_session, REFERENCE_COLUMNS};
use skelfuse::skeleton::Joint;
use truth_support::shared_session;

const SESSIONS: [&str; 2] = ["kick_cmu11_01", "walk_cmu131_01"];

fn skelfuse(args: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(args)
        .output()
        .expect("run skelfuse")
}

/// `skelfuse fuse SESSION --out OUT` with `extra` arguments after.
fn fuse(session: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![Path::new("fuse"), session, Path::new("--out"), out];
    args.extend(extra.iter().map(Path::new));
    skelfuse(&args)
}

#[test]
fn fused_beats_the_kinect_on_every_joint_of_every_session() {
    for name in SESSIONS {
        let Some(session) = shared_session(name) else {
            continue;
        };
        let out = tempfile::tempdir().unwrap();
        let run = fuse(&session, out.path(), &[]);
        assert!(
            run.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        for file in [
            "angles.csv",
            "kinect_angles.csv",
            "skeleton.csv",
            "report.md",
            "report.json",
            "angles.png",
            "bland_altman.png",
            "skeletons.png",
            "kinect_skeleton.csv",
            "report.html",
        ] {
            assert!(out.path().join(file).exists(), "{name}: no {file}");
        }
        // report.html carries report.json's Table 1 and its three figures.
        let html = fs::read_to_string(out.path().join("report.html")).unwrap();
        for method in ["fused", "Kinect"] {
            for (joint, rmse, c) in scores(&report(out.path()), method) {
                let cells = [format!(">{rmse:.2}</td>"), format!(">{c:.3}</td>")];
                assert!(
                    html.lines()
                        .any(|row| row.starts_with("<tr>") && cells.iter().all(|c| row.contains(c))),
                    "{name} {method} {joint}: no row with {cells:?}"
                );
            }
        }
        assert_eq!(html.matches("<img src=\"data:image/png;base64,").count(), 3);
        kinect_skeleton_is_the_camera_s_on_the_session_clock(&session, out.path());
        // angles.csv has the reference's columns, at the IMU rate.
        let angles = read_angles_csv(&out.path().join("angles.csv")).unwrap();
        let steps: Vec<f64> = angles.time_s.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(steps.iter().all(|dt| (dt - 1.0 / 256.0).abs() < 1e-9));
        for column in REFERENCE_COLUMNS {
            assert!(
                angles.column(column).is_some(),
                "{name}: angles.csv lacks {column}"
            );
        }
        let report = report(out.path());
        let fused = scores(&report, "fused");
        let kinect = scores(&report, "Kinect");
        assert_eq!(fused.len(), 4);
        for ((joint, rmse, c), (_, kinect_rmse, kinect_c)) in fused.iter().zip(&kinect) {
            eprintln!("{name} {joint}: fused {rmse:.2}° C {c:.3}, Kinect {kinect_rmse:.2}° C {kinect_c:.3}");
            assert!(
                rmse < kinect_rmse && c > kinect_c,
                "{name} {joint}: fused does not beat the Kinect"
            );
            // The paper's fused range is 3.8-14.2° and C 0.50-0.99.
            assert!(
                *rmse < 14.2 && *c > 0.5,
                "{name} {joint}: outside the paper's range"
            );
        }
        // What the 256 Hz sensors are for: angular velocities the 30 Hz
        // camera cannot give (the project aims at several times smaller errors).
        let fused = scores_in(&report, "velocities", "fused");
        let kinect = scores_in(&report, "velocities", "Kinect");
        assert_eq!(fused.len(), 4);
        for ((joint, rmse, _), (_, kinect_rmse, _)) in fused.iter().zip(&kinect) {
            eprintln!("{name} {joint}: fused {rmse:.1} deg/s, Kinect {kinect_rmse:.1} deg/s");
            assert!(rmse * 5.0 < *kinect_rmse, "{name} {joint}");
        }
    }
}

/// kinect_skeleton.csv holds kinect.csv's joints as they are, one row per
/// camera frame, the camera's times moved onto the session clock by one
/// affine map (offset and a rate within 100 ppm of 1).
fn kinect_skeleton_is_the_camera_s_on_the_session_clock(session: &Path, out: &Path) {
    let raw = read_session(session).unwrap().kinect;
    let (times, poses) = read_skeleton_csv(&out.join("kinect_skeleton.csv")).unwrap();
    assert_eq!(times.len(), raw.len());
    let rate = (times[times.len() - 1] - times[0]) / (raw[raw.len() - 1].time_s - raw[0].time_s);
    assert!((rate - 1.0).abs() < 1e-4, "{rate}");
    for ((t, pose), frame) in times.iter().zip(&poses).zip(&raw) {
        let mapped = times[0] + rate * (frame.time_s - raw[0].time_s);
        assert!((t - mapped).abs() < 1e-6, "{t} vs {mapped}");
        for joint in Joint::ALL {
            match (pose.position(joint), frame.position(joint)) {
                (Some(a), Some(b)) => assert!((a - b).amax() <= 5e-7, "{joint} at {t}"),
                (a, b) => assert_eq!(a.is_some(), b.is_some(), "{joint} at {t}"),
            }
        }
    }
    // The scored interval in report.json lies inside the recording, after
    // the camera's first frame.
    let report = report(out);
    let motion = report["motion_s"].as_array().expect("motion_s");
    let (from, to) = (motion[0].as_f64().unwrap(), motion[1].as_f64().unwrap());
    assert!(times[0] < from && from < to && to <= times[times.len() - 1] + 1.0);
}

#[test]
fn the_paper_method_is_kept_and_the_calibrations_improve_on_it() {
    for name in SESSIONS {
        let Some(session) = shared_session(name) else {
            continue;
        };
        let (paper_dir, full_dir) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        assert!(fuse(&session, paper_dir.path(), &["--method", "paper"])
            .status
            .success());
        assert!(fuse(&session, full_dir.path(), &[]).status.success());
        let paper = scores(&report(paper_dir.path()), "fused");
        let full = scores(&report(full_dir.path()), "fused");
        let mean = |s: &[(String, f64, f64)]| {
            s.iter().map(|(_, rmse, _)| rmse).sum::<f64>() / s.len() as f64
        };
        eprintln!(
            "{name}: mean flexion RMSE paper {:.2}°, full {:.2}°",
            mean(&paper),
            mean(&full)
        );
        // The paper's own range, and a clear gain from the calibrations.
        assert!(
            paper.iter().all(|(_, rmse, c)| *rmse < 14.2 && *c > 0.5),
            "{paper:?}"
        );
        assert!(
            mean(&full) < 0.6 * mean(&paper),
            "{name}: full {full:?} vs paper {paper:?}"
        );
        assert!(full.iter().all(|(_, _, c)| *c > 0.99), "{name}: {full:?}");
    }
}

/// Fuses a session that must succeed; returns its report.md.
fn fuse_successfully(session: &Path, out: &Path) -> String {
    let run = fuse(session, out, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    fs::read_to_string(out.join("report.md")).unwrap()
}

/// The four limb bones' lengths in skeleton.csv's first row, right then
/// left: upper arm, forearm, thigh, shank.
fn limb_lengths(out: &Path) -> [(f64, f64); 4] {
    let (_, poses) = read_skeleton_csv(&out.join("skeleton.csv")).unwrap();
    let pose = poses
        .iter()
        .find(|p| p.joints.iter().all(|j| j.is_some()))
        .unwrap();
    let length =
        |a: Joint, b: Joint| (pose.position(a).unwrap() - pose.position(b).unwrap()).norm();
    use Joint::*;
    [
        (
            length(RightShoulder, RightElbow),
            length(LeftShoulder, LeftElbow),
        ),
        (length(RightElbow, RightHand), length(LeftElbow, LeftHand)),
        (length(RightHip, RightKnee), length(LeftHip, LeftKnee)),
        (length(RightKnee, RightFoot), length(LeftKnee, LeftFoot)),
    ]
}

/// By default a bone and its other side's one have one length, the mean
/// of the two sides' fits; `--asymmetric-bones` keeps each side's (on the
/// walk more than 1 cm apart where the simulated subject's sides differ by
/// under 5 mm: the camera's error).
#[test]
fn mirrored_bones_share_the_mean_length_unless_asked_otherwise() {
    let Some(session) = shared_session("walk_cmu131_01") else {
        return;
    };
    let (both, own) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    fuse_successfully(&session, both.path());
    let run = fuse(&session, own.path(), &["--asymmetric-bones"]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (both, own) = (limb_lengths(both.path()), limb_lengths(own.path()));
    for ((right, left), (own_right, own_left)) in both.iter().zip(&own) {
        assert!((right - left).abs() < 1e-5, "{right} vs {left}");
        assert!((right - 0.5 * (own_right + own_left)).abs() < 1e-5);
    }
    let widest = own.iter().map(|(r, l)| (r - l).abs()).fold(0.0, f64::max);
    assert!(widest > 0.01, "the sides' own fits differ by {widest} m");
}

#[test]
fn a_missing_sensor_falls_back_to_the_kinect() {
    let Some(session) = shared_session("kick_cmu11_01") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("session");
    copy_session(&session, &copy);
    let manifest = fs::read_to_string(copy.join("session.toml")).unwrap();
    let without_rf = manifest.replace(
        "[imu.sensors.RF]\nfile = \"imu/RF.csv\"\nsegment = \"right_forearm\"\n",
        "",
    );
    assert_ne!(manifest, without_rf, "the manifest layout changed");
    fs::write(copy.join("session.toml"), without_rf).unwrap();
    fs::remove_file(copy.join("imu/RF.csv")).unwrap();
    let out = dir.path().join("out");
    let report = fuse_successfully(&copy, &out);
    assert!(
        report.contains("right_forearm follow the Kinect alone"),
        "{report}"
    );
    let angles = read_angles_csv(&out.join("angles.csv")).unwrap();
    let elbow = angles.column("right_elbow_flexion_deg").unwrap();
    let known = elbow.iter().filter(|v| v.is_finite()).count();
    assert!(
        known > elbow.len() / 2,
        "right elbow mostly unknown: {known} of {}",
        elbow.len()
    );
}

#[test]
fn a_sensor_that_dies_mid_session_is_followed_by_the_kinect_and_reported() {
    let Some(session) = shared_session("walk_cmu131_01") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("session");
    copy_session(&session, &copy);
    // The right shank's sensor stops for good at 85 % of its recording,
    // in the middle of the walking.
    let rs = fs::read_to_string(copy.join("imu/RS.csv")).unwrap();
    let lines: Vec<&str> = rs.lines().collect();
    let kept = lines.len() * 85 / 100;
    fs::write(copy.join("imu/RS.csv"), lines[..kept].join("\n") + "\n").unwrap();
    let out = dir.path().join("out");
    let report = fuse_successfully(&copy, &out);
    assert!(
        report.contains("RS (right_shank): its recording stops at"),
        "{report}"
    );
    // After the sensor stops, the knee still has an angle (from the
    // camera's shank) nearly everywhere.
    let angles = read_angles_csv(&out.join("angles.csv")).unwrap();
    let reference = read_angles_csv(&copy.join("reference.csv")).unwrap();
    let knee = angles.column("right_knee_flexion_deg").unwrap();
    let n = knee.len();
    let tail = &knee[n * 9 / 10..];
    let known = tail.iter().filter(|v| v.is_finite()).count();
    assert!(known > tail.len() * 9 / 10, "{known} of {}", tail.len());
    let truth = reference.column("right_knee_flexion_deg").unwrap();
    let at = |t: f64| {
        let i = reference
            .time_s
            .partition_point(|&x| x < t)
            .min(truth.len() - 1);
        truth[i]
    };
    let from = angles.time_s[n * 9 / 10];
    let rmse = |times: &[f64], values: &[f64]| {
        let errors: Vec<f64> = times
            .iter()
            .zip(values)
            .filter(|(t, v)| **t >= from && v.is_finite())
            .map(|(&t, v)| (v - at(t)).powi(2))
            .collect();
        (errors.iter().sum::<f64>() / errors.len() as f64).sqrt()
    };
    let fused = rmse(&angles.time_s, knee);
    let kinect = read_angles_csv(&out.join("kinect_angles.csv")).unwrap();
    let raw = rmse(
        &kinect.time_s,
        kinect.column("right_knee_flexion_deg").unwrap(),
    );
    eprintln!("right knee after the sensor died: fused {fused:.2}°, raw Kinect {raw:.2}°");
    // The thigh keeps its sensor and the shank follows the camera's
    // smoothed joints: no worse than the camera's own knee.
    assert!(fused < raw, "fused {fused}° vs raw Kinect {raw}°");
}

#[test]
fn jumps_that_are_not_there_are_a_clear_error_and_write_nothing() {
    let Some(session) = shared_session("walk_cmu131_01") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("session");
    copy_session(&session, &copy);
    // A jump window over the plank, where nobody jumps.
    let manifest = fs::read_to_string(copy.join("session.toml")).unwrap();
    let plank = manifest
        .lines()
        .find_map(|l| l.strip_prefix("plank = "))
        .expect("the session gives its plank")
        .to_string();
    let window = manifest
        .lines()
        .find(|l| l.starts_with("window = "))
        .expect("the session gives its jump window");
    fs::write(
        copy.join("session.toml"),
        manifest.replace(window, &format!("window = {plank}")),
    )
    .unwrap();
    let out = dir.path().join("out");
    let run = fuse(&copy, &out, &[]);
    assert!(!run.status.success());
    let message = String::from_utf8_lossy(&run.stderr);
    assert!(message.contains("expected 5 in the window"), "{message}");
    assert!(!out.exists() || fs::read_dir(&out).unwrap().count() == 0);
}

#[test]
fn more_jumps_announced_than_made_are_said_and_the_rest_used() {
    let Some(session) = shared_session("walk_cmu131_01") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("session");
    copy_session(&session, &copy);
    let manifest = fs::read_to_string(copy.join("session.toml")).unwrap();
    fs::write(
        copy.join("session.toml"),
        manifest.replace("jumps = 5", "jumps = 8"),
    )
    .unwrap();
    let out = dir.path().join("out");
    let run = fuse(&copy, &out, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report = fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("the manifest announces 8 jumps; the clock sensor shows 5"),
        "{report}"
    );
}

#[test]
fn a_folder_that_is_not_a_session_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let run = fuse(dir.path(), &out, &[]);
    assert!(!run.status.success());
    let message = String::from_utf8_lossy(&run.stderr);
    assert!(message.contains("no session.toml"), "{message}");
    assert!(!out.exists());
}

#[test]
fn every_jump_landing_is_found_on_every_sensor_within_one_sample() {
    for name in SESSIONS {
        let Some(session) = shared_session(name) else {
            continue;
        };
        let out = tempfile::tempdir().unwrap();
        let run = fuse(&session, out.path(), &["--events"]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let truth: serde_json::Value = serde_json::from_str(
            &fs::read_to_string(session.with_extension("truth").join("truth.json")).unwrap(),
        )
        .unwrap();
        let landings: Vec<f64> = truth["landings_session_s"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let events = fs::read_to_string(out.path().join("events.csv")).unwrap();
        let mut lines = events.lines();
        assert!(lines
            .next()
            .unwrap()
            .starts_with("time_s,kind,sensor,peak_acc_m_s2,right_knee_flexion_deg"));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        for sensor in ["T", "RA", "LA", "RF", "LF", "RT", "LT", "RS", "LS"] {
            let times: Vec<f64> = rows
                .iter()
                .filter(|r| r[1] == "landing" && r[2] == sensor)
                .map(|r| r[0].parse().unwrap())
                .collect();
            for truth_s in &landings {
                let nearest = times
                    .iter()
                    .map(|t| t - truth_s)
                    .min_by(|a, b| a.abs().total_cmp(&b.abs()))
                    .expect("a landing");
                assert!(
                    nearest.abs() <= 1.0 / 256.0,
                    "{name} {sensor}: landing at {truth_s} found {:.2} samples off",
                    nearest * 256.0
                );
            }
        }
    }
}
