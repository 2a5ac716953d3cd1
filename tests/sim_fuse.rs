//! `skelfuse fuse` on simulated sessions: it runs, and its report shows the
//! fused knees closer to the truth than the Kinect's. On the synthetic clip
//! always; on real CMU clips (BVH and ASF/AMC, through the readers) when the
//! shared data folder is there.

mod report_support;
mod sim_support;

use std::process::Command;

use report_support::scores;
use sim_support::{shared_mocap, synthetic_clip};
use skelfuse::mocap::clip::MotionClip;
use skelfuse::sim::{write_session, Preset, SimSettings};

/// Simulates, fuses with the binary, returns (joint, fused RMSE, Kinect RMSE).
fn simulate_and_fuse(
    name: &str,
    clip: &MotionClip,
    settings: &SimSettings,
) -> Vec<(String, f64, f64)> {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join(name);
    write_session(clip, settings, &dir, &|_| {}).unwrap();
    let out = tmp.path().join("fused");
    let run = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("fuse")
        .arg(&dir)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run skelfuse");
    assert!(
        run.status.success(),
        "fuse failed on {name}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    for f in [
        "angles.csv",
        "kinect_angles.csv",
        "skeleton.csv",
        "report.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let fused = scores(&report, "fused");
    let kinect = scores(&report, "Kinect");
    fused
        .iter()
        .zip(&kinect)
        .map(|((joint, f, fc), (_, k, kc))| {
            eprintln!("{name} {joint}: fused {f:.2}° (C {fc:.3}), Kinect {k:.2}° (C {kc:.3})");
            (joint.clone(), *f, *k)
        })
        .collect()
}

fn check_knees(name: &str, rows: &[(String, f64, f64)]) {
    assert_eq!(rows.len(), 4);
    for (joint, fused, kinect) in rows {
        assert!(fused.is_finite() && kinect.is_finite(), "{name} {joint}");
        if joint.contains("knee") {
            assert!(
                fused < kinect,
                "{name} {joint}: fused {fused:.2}° vs Kinect {kinect:.2}°"
            );
        }
    }
}

#[test]
fn sim_fuse_beats_the_kinect_on_the_knees_of_a_synthetic_session() {
    let clip = synthetic_clip(4.0);
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed: 31,
        duration_s: Some(20.0),
        ..SimSettings::default()
    };
    let rows = simulate_and_fuse("synthetic_walk", &clip, &settings);
    check_knees("synthetic_walk", &rows);
}

#[test]
fn sim_fuse_beats_the_kinect_on_the_knees_of_real_cmu_clips() {
    let Some(mocap) = shared_mocap() else {
        skelfuse::session::skip_without_shared(
            "../shared/data/mocap/cmu not found (set SKELFUSE_SHARED)",
        );
        return;
    };
    type Reader<'a> = Box<dyn Fn() -> MotionClip + 'a>;
    let clips: Vec<(&str, Reader)> = vec![
        (
            "kick_cmu11_01",
            Box::new(|| {
                skelfuse::mocap::asf_amc::read_asf_amc(
                    mocap.join("11.asf"),
                    mocap.join("11_01.amc"),
                )
                .unwrap()
            }),
        ),
        (
            "walk_cmu131_01",
            Box::new(|| skelfuse::mocap::bvh::read_bvh(mocap.join("131_01.bvh")).unwrap()),
        ),
    ];
    for (name, read) in clips {
        let clip = read();
        let settings = SimSettings {
            preset: Preset::Realistic,
            seed: 7,
            ..SimSettings::default()
        };
        let rows = simulate_and_fuse(name, &clip, &settings);
        check_knees(name, &rows);
    }
}
