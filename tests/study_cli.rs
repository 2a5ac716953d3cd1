//! `skelfuse study` as a user runs it on a folder of sessions: each session
//! is fused exactly as `fuse` fuses it alone, study.csv holds every
//! session's scores, study.md their spread, and a session that cannot be
//! fused is named with its reason while the others are still scored.
//! Sessions are simulated from the bundled clip, so no ../shared is needed.

use std::path::Path;
use std::process::{Command, Output};

fn skelfuse(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(args)
        .output()
        .expect("run skelfuse")
}

fn simulate(dir: &Path, seed: u64) {
    let root = env!("CARGO_MANIFEST_DIR");
    let run = skelfuse(&[
        "simulate",
        "--motion",
        &format!("{root}/assets/mocap/11_01.amc"),
        "--asf",
        &format!("{root}/assets/mocap/11.asf"),
        "--out",
        dir.to_str().expect("path"),
        "--seed",
        &seed.to_string(),
        "--duration",
        "6",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for entry in std::fs::read_dir(from).expect("read dir") {
        let path = entry.expect("entry").path();
        let target = to.join(path.file_name().expect("name"));
        if path.is_dir() {
            copy_dir(&path, &target);
        } else {
            std::fs::copy(&path, &target).expect("copy");
        }
    }
}

/// (column, rmse) of the `fused` method in a report.json.
fn fused_rmse(report: &Path) -> Vec<(String, f64)> {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report).expect("report.json")).expect("json");
    json["methods"]
        .as_array()
        .expect("methods")
        .iter()
        .find(|m| m["name"] == "fused")
        .expect("fused")["scores"]
        .as_array()
        .expect("scores")
        .iter()
        .map(|s| {
            (
                s["column"].as_str().expect("column").to_string(),
                s["rmse_deg"].as_f64().expect("rmse"),
            )
        })
        .collect()
}

#[test]
fn study_scores_every_session_as_fuse_does_and_names_the_broken_one() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let sessions = tmp.path().join("sessions");
    for seed in [1, 2] {
        simulate(&sessions.join(format!("kick_{seed}")), seed);
    }
    // A recording without a gold standard is fused all the same.
    let unlabelled = sessions.join("unlabelled");
    copy_dir(&sessions.join("kick_1"), &unlabelled);
    std::fs::remove_file(unlabelled.join("reference.csv")).expect("no reference");
    let broken = sessions.join("broken");
    std::fs::create_dir_all(&broken).expect("mkdir");
    std::fs::write(broken.join("session.toml"), "format = \"session/1\"\n").expect("write");

    let out = tmp.path().join("study");
    let run = skelfuse(&[
        "study",
        sessions.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "--jobs",
        "2",
        "--bvh",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "a failed session makes the run fail");
    assert!(
        stderr.contains("1 session(s) could not be fused"),
        "{stderr}"
    );
    assert!(
        out.join("unlabelled/angles.csv").is_file(),
        "the unlabelled session is fused"
    );

    // Each session as `fuse` alone scores it.
    let csv = std::fs::read_to_string(out.join("study.csv")).expect("study.csv");
    for seed in [1, 2] {
        let name = format!("kick_{seed}");
        let alone = tmp.path().join(format!("alone_{seed}"));
        let run = skelfuse(&[
            "fuse",
            sessions.join(&name).to_str().expect("path"),
            "--out",
            alone.to_str().expect("path"),
        ]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let expected = fused_rmse(&alone.join("report.json"));
        assert_eq!(expected.len(), 4);
        assert_eq!(
            fused_rmse(&out.join(&name).join("report.json")),
            expected,
            "{name}: the study's report is fuse's"
        );
        for (column, rmse) in expected {
            let row = csv
                .lines()
                .find(|l| l.starts_with(&format!("{name},fused,{column},")))
                .unwrap_or_else(|| panic!("no row for {name} {column}"));
            let value: f64 = row
                .split(',')
                .nth(4)
                .expect("rmse")
                .parse()
                .expect("number");
            assert!((value - rmse).abs() < 1e-9, "{row} vs {rmse}");
        }
    }
    for seed in [1, 2] {
        let bvh = out.join(format!("kick_{seed}")).join("fused.bvh");
        assert!(
            bvh.is_file(),
            "--bvh reaches every session: {}",
            bvh.display()
        );
    }
    let md = std::fs::read_to_string(out.join("study.md")).expect("study.md");
    assert!(md.contains("2 session(s) scored"), "{md}");
    assert!(md.contains("## fused") && md.contains("## Kinect"), "{md}");
    assert!(md.contains("- broken: "), "{md}");
    assert!(
        md.contains("## Fused without a reference (not scored)\n\n- unlabelled\n"),
        "{md}"
    );
    assert!(!csv.contains("unlabelled,"), "nothing to score: {csv}");
    assert!(
        md.contains("session.toml"),
        "the reason names the file: {md}"
    );
}

#[test]
fn study_of_a_folder_without_sessions_is_an_error() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("out");
    let run = skelfuse(&[
        "study",
        tmp.path().to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("no session folder"));
    assert!(!out.exists());
}
