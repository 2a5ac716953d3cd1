//! `skelfuse eval` as a user runs it: the per-column table on files with
//! known answers, the JSON report, and errors that name the file and the
//! column with a non-zero exit.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const COLUMNS: [&str; 4] = [
    "right_knee_flexion_deg",
    "left_knee_flexion_deg",
    "right_elbow_flexion_deg",
    "left_elbow_flexion_deg",
];

fn skelfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(args)
        .output()
        .expect("run skelfuse")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 temp path")
}

/// Writes `time_s` + the four flexion columns (+ `extra`), column `c` of row
/// time `t` given by `f(t, c)`.
fn write_angles(
    dir: &Path,
    name: &str,
    rate_hz: f64,
    extra: &[&str],
    f: impl Fn(f64, usize) -> f64,
) -> PathBuf {
    let names: Vec<&str> = COLUMNS.iter().chain(extra).copied().collect();
    let mut csv = format!("time_s,{}\n", names.join(","));
    for i in 0..=(10.0 * rate_hz) as usize {
        let t = i as f64 / rate_hz;
        csv.push_str(&t.to_string());
        for c in 0..names.len() {
            write!(csv, ",{}", f(t, c)).unwrap();
        }
        csv.push('\n');
    }
    let file = dir.join(name);
    fs::write(&file, csv).unwrap();
    file
}

fn sine(t: f64, c: usize) -> f64 {
    45.0 + 30.0 * (std::f64::consts::TAU * 0.4 * t + c as f64).sin()
}

/// The printed row of `column`, as numbers after the name.
fn row(stdout: &str, column: &str) -> Vec<f64> {
    let line = stdout
        .lines()
        .find(|l| l.split_whitespace().next() == Some(column))
        .unwrap_or_else(|| panic!("no row {column} in\n{stdout}"));
    line.split_whitespace()
        .skip(1)
        .map(|w| w.parse().expect("number"))
        .collect()
}

#[test]
fn a_two_degree_offset_scores_rmse_2_c_1_offset_2() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 250.0, &[], sine);
    let angles = write_angles(dir.path(), "angles.csv", 100.0, &[], |t, c| {
        sine(t, c) + 2.0
    });
    let json = dir.path().join("out/scores.json");
    let out = skelfuse(&[
        "eval",
        path(&angles),
        path(&reference),
        "--json",
        path(&json),
    ]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(stdout.starts_with("column"), "{stdout}");
    for column in COLUMNS {
        // samples, RMSE, C, offset, RMSE after offset, lag (ms), limits of
        // agreement: a constant offset of 2° has both limits at 2°.
        let r = row(&stdout, column);
        assert!(
            (r[6] - 2.0).abs() < 0.1 && (r[7] - 2.0).abs() < 0.1,
            "{stdout}"
        );
        assert_eq!(r[0], 2501.0, "{stdout}");
        assert!((r[1] - 2.0).abs() < 0.02, "{stdout}");
        assert!(r[2] > 0.9999, "{stdout}");
        assert!((r[3] - 2.0).abs() < 0.01, "{stdout}");
        assert!(r[4] < 0.05, "{stdout}");
        assert_eq!(r[5], 0.0);
    }
    let report: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    let scores = &report["methods"][0]["scores"];
    assert_eq!(scores.as_array().unwrap().len(), 4);
    assert_eq!(scores[0]["column"], COLUMNS[0]);
    assert!((scores[0]["mean_offset_deg"].as_f64().unwrap() - 2.0).abs() < 0.01);
}

#[test]
fn the_lag_of_a_late_estimate_is_found_within_the_interval() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 250.0, &[], sine);
    let angles = write_angles(dir.path(), "angles.csv", 100.0, &[], |t, c| {
        sine(t - 0.05, c)
    });
    let out = skelfuse(&[
        "eval",
        path(&angles),
        path(&reference),
        "--max-lag",
        "0.2",
        "--from",
        "2",
        "--to",
        "8",
        "--columns",
        "left_elbow_flexion_deg",
    ]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let r = row(&stdout, "left_elbow_flexion_deg");
    assert_eq!(r[0], 1501.0, "{stdout}");
    assert!((r[5] - 50.0).abs() < 1.0, "{stdout}");
    assert!(r[1] < 0.05, "{stdout}");
    assert_eq!(stdout.lines().count(), 2, "{stdout}");
}

#[test]
fn extra_columns_can_be_asked_for_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 50.0, &["hip_deg"], sine);
    let angles = write_angles(dir.path(), "angles.csv", 50.0, &["hip_deg"], |t, c| {
        2.0 * sine(t, c)
    });
    let out = skelfuse(&[
        "eval",
        path(&angles),
        path(&reference),
        "--columns",
        "hip_deg",
    ]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(row(&stdout, "hip_deg")[2] > 0.99999, "{stdout}");
}

#[test]
fn a_missing_column_names_the_file_and_the_column() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 50.0, &["hip_deg"], sine);
    let angles = write_angles(dir.path(), "angles.csv", 50.0, &[], sine);
    let json = dir.path().join("scores.json");
    let out = skelfuse(&[
        "eval",
        path(&angles),
        path(&reference),
        "--columns",
        "right_knee_flexion_deg,hip_deg",
        "--json",
        path(&json),
    ]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains(path(&angles)) && stderr.contains("'hip_deg'"),
        "{stderr}"
    );
    assert!(!json.exists());
}

#[test]
fn a_file_without_the_flexion_columns_is_rejected_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 50.0, &[], sine);
    let angles = dir.path().join("kinect_angles.csv");
    fs::write(&angles, "time_s,right_knee_flexion_deg\n0,1\n").unwrap();
    let out = skelfuse(&["eval", path(&angles), path(&reference)]);
    let stderr = text(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("kinect_angles.csv") && stderr.contains("left_knee_flexion_deg"),
        "{stderr}"
    );
}

#[test]
fn a_bad_interval_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let reference = write_angles(dir.path(), "reference.csv", 50.0, &[], sine);
    let out = skelfuse(&[
        "eval",
        path(&reference),
        path(&reference),
        "--from",
        "5",
        "--to",
        "1",
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("--from"),
        "{}",
        text(&out.stderr)
    );
}
