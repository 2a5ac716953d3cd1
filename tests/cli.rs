//! The `skelfuse` command as a user runs it: outputs, exit codes, and the
//! errors for bad input (file, line, column; no partial output file).

mod report_support;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use report_support::{read_report, scores};

fn skelfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(args)
        .output()
        .expect("run skelfuse")
}

/// Writes `csv` as an IMU file, runs `orient` on it with `extra` arguments;
/// returns the run, the folder (kept alive) and the output path.
fn orient_text(name: &str, csv: &str, extra: &[&str]) -> (Output, tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let imu = dir.path().join(name);
    fs::write(&imu, csv).unwrap();
    let q = dir.path().join("q.csv");
    let mut args = vec![
        "orient",
        imu.to_str().unwrap(),
        "--out",
        q.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    (skelfuse(&args), dir, q)
}

fn excerpt(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/broad_excerpt")
        .join(file)
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The "total" RMSE that eval-orientation prints.
fn total_rmse(report: &str) -> f64 {
    let line = report
        .lines()
        .find(|l| l.starts_with("RMSE"))
        .expect("RMSE line");
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words.iter().position(|w| *w == "total").expect("total");
    words[at + 1].parse().expect("number")
}

#[test]
fn help_lists_the_commands() {
    let out = skelfuse(&["--help"]);
    assert!(out.status.success());
    for command in ["orient", "eval-orientation"] {
        assert!(stdout(&out).contains(command), "{}", stdout(&out));
    }
}

#[test]
fn orient_writes_one_row_per_sample_and_scores_like_the_peer() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.csv");
    let imu = excerpt("imu.csv");
    let out = skelfuse(&[
        "orient",
        imu.to_str().unwrap(),
        "--out",
        q.to_str().unwrap(),
        "--mag",
        "--beta",
        "0.041",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let written = fs::read_to_string(&q).unwrap();
    let input_rows = fs::read_to_string(&imu).unwrap().lines().count();
    assert_eq!(written.lines().count(), input_rows);
    assert_eq!(written.lines().next(), Some("time_s,qw,qx,qy,qz"));

    // The same metric on the ahrs output for the same excerpt: the filters
    // agree to rounding, so the figures must too.
    let truth = excerpt("truth.csv");
    let ours = skelfuse(&[
        "eval-orientation",
        q.to_str().unwrap(),
        truth.to_str().unwrap(),
    ]);
    assert!(ours.status.success(), "{}", stderr(&ours));
    let peer_file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/peers/excerpt_madgwick9d.csv");
    let peer = skelfuse(&[
        "eval-orientation",
        peer_file.to_str().unwrap(),
        truth.to_str().unwrap(),
    ]);
    assert!(peer.status.success(), "{}", stderr(&peer));
    let (ours, peer) = (total_rmse(&stdout(&ours)), total_rmse(&stdout(&peer)));
    assert!(
        ours > 0.1 && (ours - peer).abs() < 0.01,
        "ours {ours}, peer {peer}"
    );
}

#[test]
fn vqf_orients_the_excerpt() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.csv");
    let out = skelfuse(&[
        "orient",
        excerpt("imu.csv").to_str().unwrap(),
        "--out",
        q.to_str().unwrap(),
        "--filter",
        "vqf",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let truth = excerpt("truth.csv");
    let eval = skelfuse(&[
        "eval-orientation",
        q.to_str().unwrap(),
        truth.to_str().unwrap(),
        "--heading-align",
    ]);
    assert!(eval.status.success(), "{}", stderr(&eval));
    // VQF 6D on the whole trial 07 scores 1.55° total (data README); on the
    // excerpt, with only 2 s of rest first, 1.66°, and Madgwick 2.35°: the
    // bound lies between, so a --filter that is not honoured fails.
    let total = total_rmse(&stdout(&eval));
    assert!(total < 2.0, "{}", stdout(&eval));
    let madgwick = dir.path().join("madgwick.csv");
    let out = skelfuse(&[
        "orient",
        excerpt("imu.csv").to_str().unwrap(),
        "--out",
        madgwick.to_str().unwrap(),
        "--filter",
        "madgwick",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let eval = skelfuse(&[
        "eval-orientation",
        madgwick.to_str().unwrap(),
        truth.to_str().unwrap(),
        "--heading-align",
    ]);
    assert!(
        total_rmse(&stdout(&eval)) > total + 0.3,
        "{}",
        stdout(&eval)
    );
}

#[test]
fn bad_field_names_file_line_and_column_and_writes_nothing() {
    let csv =
        "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n0.0,0,0,9.8,0,0,0\n0.01,0,zero,9.8,0,0,0\n";
    let (out, dir, q) = orient_text("bad.csv", csv, &[]);
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(
        message.contains("bad.csv line 3, column acc_y"),
        "{message}"
    );
    assert!(!q.exists());
    assert_eq!(
        fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temp file left behind"
    );
}

#[test]
fn asking_for_a_missing_magnetometer_is_an_error() {
    let csv = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n0.0,0,0,9.8,0,0,0\n0.01,0,0,9.8,0,0,0\n";
    let (out, _dir, q) = orient_text("six_axis.csv", csv, &["--mag"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("no mag_x,mag_y,mag_z columns"),
        "{}",
        stderr(&out)
    );
    assert!(!q.exists());
}

#[test]
fn missing_input_file_is_named() {
    let out = skelfuse(&["orient", "/nonexistent/imu.csv", "--out", "/tmp/never.csv"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("/nonexistent/imu.csv"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn eval_orientation_rejects_files_of_different_samples() {
    let dir = tempfile::tempdir().unwrap();
    let q = dir.path().join("q.csv");
    fs::write(&q, "time_s,qw,qx,qy,qz\n24.5070000,1,0,0,0\n").unwrap();
    let out = skelfuse(&[
        "eval-orientation",
        q.to_str().unwrap(),
        excerpt("truth.csv").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("1 rows but the truth has 4000"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn demo_runs_the_whole_method_on_the_bundled_clip() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let run = skelfuse(&["demo", "--out", out.to_str().unwrap(), "--duration", "8"]);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(stdout(&run).contains("What you are looking at"));
    for file in [
        "kick_cmu11_01/session.toml",
        "kick_cmu11_01.truth/truth.json",
        "fused/angles.csv",
        "fused/events.csv",
        "fused/angles.png",
        "fused/bland_altman.png",
        "fused/skeletons.png",
        "fused/report.html",
        "README.txt",
    ] {
        assert!(out.join(file).exists(), "no {file}");
    }
    let report = read_report(&out.join("fused"));
    for ((joint, fused, _), (_, kinect, _)) in scores(&report, "fused")
        .iter()
        .zip(scores(&report, "Kinect"))
    {
        assert!(*fused < kinect, "{joint}: fused {fused} vs Kinect {kinect}");
    }
    fuse_says_each_steps_time(&out.join("kick_cmu11_01"), &dir.path().join("timed"));
}

/// `fuse --timings`: one line per step, in the order the steps run, each
/// a time no longer than the whole run took.
fn fuse_says_each_steps_time(session: &Path, out: &Path) {
    let start = std::time::Instant::now();
    let run = skelfuse(&[
        "fuse",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--timings",
    ]);
    let whole_s = start.elapsed().as_secs_f64();
    assert!(run.status.success(), "{}", stderr(&run));
    let steps: Vec<(f64, String)> = stderr(&run)
        .lines()
        .filter_map(|line| {
            let (seconds, step) = line.trim().split_once(" s  ")?;
            Some((seconds.parse().ok()?, step.to_string()))
        })
        .collect();
    let names: Vec<&str> = steps.iter().map(|(_, name)| name.as_str()).collect();
    assert_eq!(names.first(), Some(&"reading the session"), "{names:?}");
    assert_eq!(names.last(), Some(&"writing results"), "{names:?}");
    for step in [
        "synchronising clocks by the jumps and the motion",
        "orienting the sensors",
        "fusing the skeleton",
    ] {
        assert!(names.contains(&step), "{step} not in {names:?}");
    }
    let sum: f64 = steps.iter().map(|(s, _)| s).sum();
    assert!(steps.iter().all(|(s, _)| *s >= 0.0));
    assert!(sum <= whole_s, "steps {sum} s, the run {whole_s} s");
    assert!(out.join("manifest.json").is_file());
}

/// A chosen impact sensor the session does not have is named in the
/// error, with the ones it has, and nothing is written.
#[test]
fn fuse_refuses_an_unknown_impact_sensor() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let session = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/session_small");
    let run = skelfuse(&[
        "fuse",
        session.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--events",
        "--impact-sensor",
        "RS",
        "--impact-sensor",
        "LF",
    ]);
    assert!(!run.status.success());
    let err = stderr(&run);
    assert!(err.contains("--impact-sensor LF"), "{err}");
    let known = err.split("it has ").nth(1).unwrap_or("");
    for name in ["T", "RT", "RS"] {
        assert!(
            known.split([',', ' ', ')']).any(|n| n == name),
            "{name}: {err}"
        );
    }
    assert!(!out.exists(), "wrote {}", out.display());
}

#[test]
fn fuse_refuses_options_that_cannot_work_together() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    // Checked before the session is read: any folder will do.
    let session = env!("CARGO_MANIFEST_DIR");
    let cases: [(&[&str], &str); 4] = [
        (&["--kick"], "--events"),
        (&["--impact-sensor", "RS"], "--events"),
        (
            &["--camera-aid", "smoothed", "--no-bone-fit"],
            "needs the bone fit",
        ),
        (
            &["--camera-aid", "causal", "--method", "paper"],
            "needs the bone fit",
        ),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["fuse", session, "--out", out];
        args.extend_from_slice(extra);
        let run = skelfuse(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{extra:?} succeeded");
        assert!(stderr.contains(expected), "{extra:?}: {stderr}");
        assert!(!Path::new(out).exists(), "{extra:?} wrote {out}");
    }
}

/// `view` refuses what it cannot replay, naming why, before it listens.
#[test]
fn view_names_what_it_cannot_replay() {
    let dir = tempfile::tempdir().unwrap();
    let missing = skelfuse(&["view", dir.path().to_str().unwrap(), "--port", "0"]);
    assert!(!missing.status.success());
    assert!(
        stderr(&missing).contains("skeleton.csv"),
        "{}",
        stderr(&missing)
    );
    let bad_speed = skelfuse(&["view", dir.path().to_str().unwrap(), "--speed", "0"]);
    assert!(
        stderr(&bad_speed).contains("--speed must be > 0"),
        "{}",
        stderr(&bad_speed)
    );
}
