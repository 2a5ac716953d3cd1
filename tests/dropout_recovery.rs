//! Radio drop-outs (`fusion::dropouts`): sessions of the simulator's
//! `wireless` preset (every sensor loses its link one to three times, 0.3–
//! 2.5 s, during the motion) fused with and without the recovery, against
//! the same seed's `realistic` session (the same draws, no drop-outs). On
//! the synthetic clip always; on CMU 131_01 (turning on the spot: the
//! heading changes most during a drop-out) when the shared data is there.

mod report_support;
mod sim_support;

use std::path::Path;

use report_support::{fuse_cli as fuse, read_report, scores};
use sim_support::{shared_mocap, synthetic_clip};
use skelfuse::mocap::bvh::read_bvh;
use skelfuse::mocap::clip::MotionClip;
use skelfuse::sim::{write_session, Preset, SimSettings};

/// Mean fused flexion RMSE over the four joints, each printed.
fn mean_rmse(label: &str, out: &Path) -> f64 {
    let rows = scores(&read_report(out), "fused");
    assert_eq!(rows.len(), 4, "{label}");
    for (joint, rmse, c) in &rows {
        eprintln!("{label} {joint}: {rmse:.2}° (C {c:.3})");
        assert!(rmse.is_finite(), "{label} {joint}");
    }
    rows.iter().map(|r| r.1).sum::<f64>() / 4.0
}

/// The drop-outs truth.json says each sensor had, true time.
fn drop_outs(session: &Path) -> Vec<(String, Vec<(f64, f64)>)> {
    let path = session.with_extension("truth").join("truth.json");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("truth.json")).expect("json");
    json["sensors"]
        .as_object()
        .expect("sensors")
        .iter()
        .map(|(name, s)| {
            let spans = s["errors"]["dropouts_true_s"]
                .as_array()
                .expect("dropouts_true_s")
                .iter()
                .map(|p| (p[0].as_f64().expect("start"), p[1].as_f64().expect("end")))
                .collect();
            (name.clone(), spans)
        })
        .collect()
}

struct Measured {
    without_dropouts: f64,
    unrecovered: f64,
    recovered: f64,
}

fn measure(name: &str, clip: &MotionClip, seed: u64) -> Measured {
    let tmp = tempfile::tempdir().expect("tmp");
    let settings = |preset| SimSettings {
        preset,
        seed,
        duration_s: Some(30.0),
        ..SimSettings::default()
    };
    let wireless = tmp.path().join("wireless");
    let realistic = tmp.path().join("realistic");
    write_session(clip, &settings(Preset::Wireless), &wireless, &|_| {}).expect("simulate");
    write_session(clip, &settings(Preset::Realistic), &realistic, &|_| {}).expect("simulate");
    // The premise: every sensor lost its link for longer than the filters
    // bridge (0.25 s), so each resumes from a stale orientation.
    for (sensor, spans) in drop_outs(&wireless) {
        assert!(!spans.is_empty(), "{name}: {sensor} never dropped out");
        assert!(
            spans.iter().all(|(a, b)| b - a >= 0.3),
            "{name}: {sensor} {spans:?}"
        );
    }
    assert!(drop_outs(&realistic).iter().all(|(_, s)| s.is_empty()));

    let out = |n: &str| tmp.path().join(n);
    fuse(&wireless, &out("recovered"), &[]);
    fuse(&wireless, &out("unrecovered"), &["--no-dropout-recovery"]);
    fuse(&realistic, &out("realistic"), &[]);
    fuse(
        &realistic,
        &out("realistic_off"),
        &["--no-dropout-recovery"],
    );
    // Without drop-outs the recovery has nothing to do: the same outputs.
    for file in ["angles.csv", "skeleton.csv", "orientations.csv"] {
        let read = |d: &str| std::fs::read(out(d).join(file)).expect("output");
        assert!(
            read("realistic") == read("realistic_off"),
            "{name}: {file} differs without drop-outs"
        );
    }
    let report = std::fs::read_to_string(out("recovered").join("report.md")).expect("report");
    assert!(
        report.contains("Recovery after radio drop-outs"),
        "{name}: the report says nothing of the recovery"
    );
    Measured {
        without_dropouts: mean_rmse(&format!("{name} realistic"), &out("realistic")),
        unrecovered: mean_rmse(
            &format!("{name} wireless, no recovery"),
            &out("unrecovered"),
        ),
        recovered: mean_rmse(&format!("{name} wireless, recovered"), &out("recovered")),
    }
}

fn check(name: &str, m: &Measured, max_gain: f64, max_excess_deg: f64) {
    eprintln!(
        "{name}: mean flexion RMSE without drop-outs {:.2}°, with them {:.2}° unrecovered, {:.2}° recovered",
        m.without_dropouts, m.unrecovered, m.recovered
    );
    assert!(
        m.recovered <= max_gain * m.unrecovered,
        "{name}: recovered {:.2}° vs unrecovered {:.2}°",
        m.recovered,
        m.unrecovered
    );
    assert!(
        m.recovered <= m.without_dropouts + max_excess_deg,
        "{name}: recovered {:.2}° vs {:.2}° without drop-outs",
        m.recovered,
        m.without_dropouts
    );
}

#[test]
fn a_synthetic_wireless_session_recovers_from_its_drop_outs() {
    let m = measure("synthetic", &synthetic_clip(4.0), 5);
    // Measured: 3.56° without drop-outs, 6.77° unrecovered, 3.69° recovered
    // (4.22°, 7.10°, 4.01° without the arms' calibrations).
    check("synthetic", &m, 0.7, 1.5);
}

#[test]
fn a_wireless_walk_turning_on_the_spot_recovers_from_its_drop_outs() {
    let Some(mocap) = shared_mocap() else {
        return;
    };
    let clip = read_bvh(mocap.join("131_01.bvh")).expect("131_01.bvh");
    let m = measure("131_01", &clip, 3);
    // Measured: 2.29° without drop-outs, 19.84° unrecovered, 5.19°
    // recovered (2.60°, 20.95°, 5.30° without the arms' calibrations); most of what is left is the drop-outs themselves, where
    // the segment follows the Kinect (13-20° on its own).
    check("131_01", &m, 0.4, 4.0);
}
