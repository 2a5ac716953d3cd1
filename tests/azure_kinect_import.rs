//! `skelfuse import azure-kinect`: a simulated session's camera frames
//! written as the Body Tracking SDK's offline processor writes its JSON
//! (Microsoft's Azure-Kinect-Samples, body-tracking-samples/offline_processor:
//! `joint_names`, `frames[].timestamp_usec`, `bodies[].body_id`,
//! `joint_positions` in mm, depth camera frame x right, y down, z forward),
//! with a second person passing through and frames where nobody is tracked,
//! then imported: the subject's joints come back where they were, the
//! frames without them as tracking losses, and the session fuses with them.
//! Not yet checked on a real Azure Kinect recording (none in ../shared).

mod report_support;
mod sim_support;

use std::path::Path;
use std::process::Command;

use report_support::{fuse_cli, read_report, scores};
use skelfuse::devices::azure_kinect::{sources, SDK_JOINT_NAMES};
use skelfuse::session::read_session;
use skelfuse::sim::{write_session, Preset, SimSettings};
use skelfuse::skeleton::{Joint, KinectFrame};

/// A body's `joint_positions` from a camera frame (spec frame, m) in the
/// depth camera's frame (mm); joints the frame lacks borrow the torso's.
fn joint_positions(frame: &KinectFrame, shift_m: f64) -> String {
    let torso = frame.position(Joint::Torso).expect("torso");
    let mut sdk = [torso; 32];
    for joint in Joint::ALL {
        let k = SDK_JOINT_NAMES
            .iter()
            .position(|n| *n == sources(joint).0)
            .expect("name");
        sdk[k] = frame.position(joint).unwrap_or(torso);
    }
    // The torso as the midpoint of the two spine joints around it.
    let up = nalgebra::Vector3::new(0.0, 0.08, 0.0);
    sdk[1] = torso - up;
    sdk[2] = torso + up;
    let mm: Vec<String> = sdk
        .iter()
        .map(|p| {
            format!(
                "[{:.3}, {:.3}, {:.3}]",
                -(p.x + shift_m) * 1e3,
                -p.y * 1e3,
                p.z * 1e3
            )
        })
        .collect();
    mm.join(", ")
}

/// The offline processor's JSON for these frames: the subject (body 1) in
/// every frame the camera tracked its torso, a passer-by (body 2, 1.5 m to
/// the side) in a few.
fn offline_processor_json(frames: &[KinectFrame]) -> (String, usize) {
    let names: Vec<String> = SDK_JOINT_NAMES.iter().map(|n| format!("\"{n}\"")).collect();
    let mut without = 0;
    let rows: Vec<String> = frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let mut bodies = Vec::new();
            if f.position(Joint::Torso).is_some() && f.joint(Joint::Torso).confidence > 0.0 {
                bodies.push(format!(
                    "{{\"body_id\": 1, \"joint_positions\": [{}], \"joint_orientations\": []}}",
                    joint_positions(f, 0.0)
                ));
                if k % 50 < 10 {
                    bodies.push(format!(
                        "{{\"body_id\": 2, \"joint_positions\": [{}], \"joint_orientations\": []}}",
                        joint_positions(f, 1.5)
                    ));
                }
            } else {
                without += 1;
            }
            format!(
                "{{\"timestamp_usec\": {}, \"frame_id\": {k}, \"num_bodies\": {}, \"bodies\": [{}]}}",
                (f.time_s * 1e6).round() as u64,
                bodies.len(),
                bodies.join(", ")
            )
        })
        .collect();
    (
        format!(
            "{{\"k4abt_sdk_version\": \"1.1.2\", \"source_file\": \"session.mkv\", \"joint_names\": [{}], \"bone_list\": [], \"frames\": [{}]}}",
            names.join(", "),
            rows.join(",\n")
        ),
        without,
    )
}

fn import(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["import", "azure-kinect"])
        .arg(file)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .expect("run skelfuse")
}

#[test]
fn an_offline_processor_file_becomes_the_sessions_kinect_csv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("session");
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed: 4,
        duration_s: Some(10.0),
        ..SimSettings::default()
    };
    write_session(&sim_support::synthetic_clip(4.0), &settings, &dir, &|_| {}).expect("simulate");
    let original = read_session(&dir).expect("session");
    let (json, without) = offline_processor_json(&original.kinect);
    assert!(
        without > 0,
        "the simulated camera loses the subject somewhere"
    );
    let file = tmp.path().join("body.json");
    std::fs::write(&file, json).expect("write json");

    let out = tmp.path().join("imported");
    let run = import(&file, &out, &[]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let said = String::from_utf8_lossy(&run.stdout);
    assert!(
        said.contains("body 1:") && said.contains("other bodies left out: 2"),
        "{said}"
    );
    assert!(said.contains(&format!("{without} without it")), "{said}");

    // The imported camera file in place of the simulated one.
    std::fs::copy(out.join("kinect.csv"), dir.join("kinect.csv")).expect("copy");
    let imported = read_session(&dir).expect("session with the imported camera");
    assert_eq!(imported.kinect.len(), original.kinect.len());
    let mut compared = 0;
    for (a, b) in original.kinect.iter().zip(&imported.kinect) {
        assert!(
            (a.time_s - b.time_s).abs() <= 2e-6,
            "{} vs {}",
            a.time_s,
            b.time_s
        );
        let tracked = a.joint(Joint::Torso).confidence > 0.0;
        for joint in Joint::ALL {
            let (ja, jb) = (a.joint(joint), b.joint(joint));
            if !tracked {
                assert_eq!(jb.confidence, 0.0, "{joint:?} at {}", a.time_s);
                continue;
            }
            // Every joint of a tracked body has confidence 1 (the file has
            // none); where the camera had a position it comes back to the
            // CSV's 0.1 mm.
            assert_eq!(jb.confidence, 1.0);
            if let (Some(pa), true) = (ja.position, ja.confidence > 0.0) {
                let pb = jb.position.expect("position");
                assert!(
                    (pa - pb).norm() <= 2e-4,
                    "{joint:?} at {}: {pa:?} vs {pb:?}",
                    a.time_s
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 1000, "{compared}");

    // The session fuses with it, and its angles stay those of the simulated
    // camera's session within a degree (its occluded joints now count as
    // confident).
    let (with_original, with_imported) = (tmp.path().join("fused_a"), tmp.path().join("fused_b"));
    std::fs::copy(out.join("kinect.csv"), dir.join("kinect.csv")).expect("copy");
    fuse_cli(&dir, &with_imported, &[]);
    write_session(&sim_support::synthetic_clip(4.0), &settings, &dir, &|_| {})
        .expect("simulate again");
    fuse_cli(&dir, &with_original, &[]);
    let mean = |d: &Path| {
        let s = scores(&read_report(d), "fused");
        s.iter().map(|r| r.1).sum::<f64>() / s.len() as f64
    };
    let (a, b) = (mean(&with_original), mean(&with_imported));
    eprintln!("mean fused flexion RMSE: simulated camera {a:.2}°, imported {b:.2}°");
    assert!((a - b).abs() <= 1.0, "{a:.2}° vs {b:.2}°");
}

#[test]
fn a_broken_file_is_refused_with_its_line_and_nothing_is_written() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = tmp.path().join("broken.json");
    std::fs::write(
        &file,
        "{\"joint_names\": [\"PELVIS\"],\n \"frames\": [\n {\"timestamp_usec\": 5, \"bodies\": [{\"body_id\": 1, \"joint_positions\": [[1, null, 3]]}]}]}",
    )
    .expect("write");
    let out = tmp.path().join("out");
    let run = import(&file, &out, &[]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        err.contains("broken.json") && err.contains("line 3"),
        "{err}"
    );
    assert!(!out.join("kinect.csv").exists());

    // A body that is not there is named with the ones that are.
    let file = tmp.path().join("one.json");
    let names: Vec<String> = SDK_JOINT_NAMES.iter().map(|n| format!("\"{n}\"")).collect();
    let positions = vec!["[0, 0, 2000]"; 32].join(", ");
    std::fs::write(
        &file,
        format!(
            "{{\"joint_names\": [{}], \"frames\": [{{\"timestamp_usec\": 5, \"bodies\": [{{\"body_id\": 4, \"joint_positions\": [{positions}]}}]}}]}}",
            names.join(", ")
        ),
    )
    .expect("write");
    let run = import(&file, &out, &["--body", "9"]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("no body 9") && err.contains("{4: 1}"), "{err}");
}
