//! Shared by the tests that run `fuse` or `demo`: reading the scores out of
//! report.json (the layout of `skelfuse::report::session::Report`).

// Each test binary uses only some of these.
#![allow(dead_code)]

use std::fs;
use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// Runs `skelfuse fuse SESSION --out OUT EXTRA...`, failing the test with
/// its stderr when it fails.
pub fn fuse_cli(session: &Path, out: &Path, extra: &[&str]) {
    let run = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("fuse")
        .arg(session)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run skelfuse");
    assert!(
        run.status.success(),
        "fuse {}: {}",
        session.display(),
        String::from_utf8_lossy(&run.stderr)
    );
}

/// report.json of a results folder.
pub fn read_report(out: &Path) -> Value {
    serde_json::from_str(&fs::read_to_string(out.join("report.json")).expect("report.json"))
        .expect("valid JSON")
}

/// (column, RMSE, C) of one method's joint angles.
pub fn scores(report: &Value, method: &str) -> Vec<(String, f64, f64)> {
    scores_in(report, "methods", method)
}

/// (column, RMSE, C) of one method in one table (`methods` in degrees,
/// `velocities` in deg/s, each under its unit's key).
pub fn scores_in(report: &Value, table: &str, method: &str) -> Vec<(String, f64, f64)> {
    let rmse = match table {
        "velocities" => "rmse_dps",
        _ => "rmse_deg",
    };
    report[table]
        .as_array()
        .expect("a table of methods")
        .iter()
        .find(|m| m["name"] == method)
        .unwrap_or_else(|| panic!("no method {method} in the report's {table}"))["scores"]
        .as_array()
        .expect("scores")
        .iter()
        .map(|s| {
            (
                s["column"].as_str().unwrap_or_default().to_string(),
                s[rmse].as_f64().unwrap_or(f64::NAN),
                s["pearson_c"].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect()
}

/// A writable copy of a shared session, for tests that alter it.
pub fn copy_session(from: &Path, to: &Path) {
    fs::create_dir_all(to.join("imu")).unwrap();
    for entry in ["session.toml", "kinect.csv", "reference.csv"] {
        fs::copy(from.join(entry), to.join(entry)).unwrap();
    }
    for entry in fs::read_dir(from.join("imu")).unwrap() {
        let entry = entry.unwrap();
        fs::copy(entry.path(), to.join("imu").join(entry.file_name())).unwrap();
    }
}
