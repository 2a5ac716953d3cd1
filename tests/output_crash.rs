//! `skelfuse fuse` killed (SIGKILL, no chance to clean up) while it works
//! on a real shared session, then run again: the folder it leaves is one
//! complete set (manifest.json's sizes and hashes match every file), with
//! no temporary file and none of the earlier run's files it did not write
//! (needs ../shared; skips with a message without it). And `view` warns of
//! a folder that is no complete set, rather than show a mix of two runs.

use std::fs;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use skelfuse::results::output_set::{check_output_set, MANIFEST};
use skelfuse::session::shared_session_dir;

fn fuse(session: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_skelfuse"));
    command
        .arg("fuse")
        .arg(session)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

fn temp_files(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with(".skelfuse-") && n.ends_with(".part"))
        .collect()
}

#[test]
fn a_run_killed_mid_write_is_told_apart_and_the_next_run_leaves_one_complete_set() {
    let Some(session) = shared_session_dir("kick_cmu11_01") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // An earlier complete run, with a C3D the later runs do not write.
    let started = Instant::now();
    let first = fuse(&session, &out, &["--c3d"]).output().unwrap();
    let full_run = started.elapsed();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    assert!(out.join("fused.c3d").is_file());
    fs::write(out.join("notes.txt"), "the user's own").unwrap();

    // Killed at points spread over the run, the last ones in its writing.
    for fraction in [0.5, 0.75, 0.9] {
        let mut child = fuse(&session, &out, &[]).spawn().unwrap();
        std::thread::sleep(full_run.mul_f64(fraction));
        let _ = child.kill();
        let status = child.wait().unwrap();
        eprintln!(
            "killed at {fraction} of a run ({status}): manifest {}, temporary files {:?}",
            out.join(MANIFEST).exists(),
            temp_files(&out)
        );
        // A folder with a manifest is a complete set, or there is none.
        if out.join(MANIFEST).exists() {
            let set = check_output_set(&out);
            assert!(
                set.is_ok(),
                "killed at {fraction} ({status}): {:?}",
                set.err()
            );
        }
    }
    // What a kill during a large write leaves, whether or not one of the
    // kills above landed there.
    fs::write(out.join(".skelfuse-k1LLed.part"), vec![0u8; 4096]).unwrap();

    let again = fuse(&session, &out, &[]).output().unwrap();
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(temp_files(&out), Vec::<String>::new());
    let manifest = check_output_set(&out).expect("a complete set");
    let names: Vec<&str> = manifest.files.iter().map(|f| f.name.as_str()).collect();
    for file in [
        "angles.csv",
        "skeleton.csv",
        "report.json",
        "bland_altman.png",
    ] {
        assert!(names.contains(&file), "{names:?}");
    }
    assert!(
        !out.join("fused.c3d").exists(),
        "the earlier run's C3D outlived the kills"
    );
    assert_eq!(manifest.stale, ["notes.txt"]);
    assert_eq!(
        fs::read_to_string(out.join("notes.txt")).unwrap(),
        "the user's own"
    );
    // Every file in the folder is the set's, the note, or the manifest.
    let mut present: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    present.sort();
    let mut expected: Vec<String> = names.iter().map(|n| n.to_string()).collect();
    expected.extend(["notes.txt".to_string(), MANIFEST.to_string()]);
    expected.sort();
    assert_eq!(present, expected);
}

/// `skelfuse view` on `dir` until it says where it serves: its stderr so
/// far (it is stopped then).
fn view_warnings(dir: &Path) -> String {
    use std::io::{BufRead, BufReader, Read};
    let mut view = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("view")
        .arg(dir)
        .args(["--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(view.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.starts_with("viewer: http://"), "{first:?}");
    let _ = view.kill();
    view.wait().unwrap();
    let mut stderr = String::new();
    view.stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    stderr
}

#[test]
fn view_says_when_a_folder_is_not_one_complete_set() {
    use skelfuse::results::output_set::{OutputSet, RunInfo};
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("fused");
    let times: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
    let pose = skelfuse::skeleton::Pose::from_positions(
        [nalgebra::Vector3::new(0.0, 1.0, 2.0); skelfuse::skeleton::Joint::COUNT],
    );
    let angles = skelfuse::eval::angles::AngleSeries {
        time_s: times.clone(),
        columns: skelfuse::session::REFERENCE_COLUMNS
            .iter()
            .map(|c| (c.to_string(), vec![10.0; times.len()]))
            .collect(),
    };
    let mut set = OutputSet::begin(&out).unwrap();
    skelfuse::results::skeleton_csv::write_skeleton_csv(
        &set.file("skeleton.csv"),
        &times,
        &vec![pose; times.len()],
    )
    .unwrap();
    skelfuse::results::angles_csv::write_angles_csv(&set.file("angles.csv"), &angles).unwrap();
    set.finish(&RunInfo {
        input: tmp.path().join("session"),
        options: serde_json::Value::Null,
    })
    .unwrap();
    assert_eq!(view_warnings(&out), "", "a complete set");

    // A later run's angles.csv beside the first's skeleton.csv.
    skelfuse::results::angles_csv::write_angles_csv(
        &out.join("angles.csv"),
        &skelfuse::eval::angles::AngleSeries {
            columns: angles
                .columns
                .iter()
                .map(|(n, v)| (n.clone(), v.iter().map(|x| x + 1.0).collect()))
                .collect(),
            ..angles.clone()
        },
    )
    .unwrap();
    let warned = view_warnings(&out);
    assert!(
        warned.starts_with("warning: ")
            && warned.contains("angles.csv does not match manifest.json")
            && warned.contains("may mix files of different runs"),
        "{warned}"
    );
    // A killed run's folder: no manifest.
    fs::remove_file(out.join(MANIFEST)).unwrap();
    let warned = view_warnings(&out);
    assert!(
        warned.contains("no manifest.json: the run that wrote this folder did not finish"),
        "{warned}"
    );
}
