//! The mounting prior on the arms' bones (`calibration::mounting_prior`):
//! simulated sessions over several seeds (each its own mounting
//! misalignments and camera joint-centre biases) fused with and without
//! it, elbow flexion RMSE against the reference. On the synthetic clip
//! always; on CMU 131_01 (walk) and 11_01 (kick) as a study run with
//! `--ignored` (it needs the shared data).

mod report_support;
mod sim_support;

use std::path::Path;

use report_support::{fuse_cli as fuse, read_report, scores};
use sim_support::{shared_mocap, synthetic_clip};
use skelfuse::mocap::asf_amc::read_asf_amc;
use skelfuse::mocap::bvh::read_bvh;
use skelfuse::mocap::clip::MotionClip;
use skelfuse::sim::{write_session, Preset, SimSettings};

/// The two elbows' fused RMSE, degrees.
fn elbows(out: &Path) -> Vec<f64> {
    scores(&read_report(out), "fused")
        .into_iter()
        .filter(|(column, _, _)| column.contains("elbow"))
        .map(|(_, rmse, _)| rmse)
        .collect()
}

/// A column of angles.csv, as text (to compare exactly).
fn column(out: &Path, name: &str) -> Vec<String> {
    let text = std::fs::read_to_string(out.join("angles.csv")).expect("angles.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let k = header.iter().position(|h| *h == name).expect("column");
    lines
        .map(|l| l.split(',').nth(k).unwrap_or_default().to_string())
        .collect()
}

/// (mean elbow RMSE with the prior, without it, worst with, worst without)
/// over the seeds.
fn measure(name: &str, clip: &MotionClip, seeds: &[u64]) -> (f64, f64, f64, f64) {
    let tmp = tempfile::tempdir().expect("tmp");
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for &seed in seeds {
        let session = tmp.path().join(format!("s{seed}"));
        let settings = SimSettings {
            preset: Preset::Realistic,
            seed,
            duration_s: Some(20.0),
            ..SimSettings::default()
        };
        write_session(clip, &settings, &session, &|_| {}).expect("simulate");
        let (on, off) = (
            tmp.path().join(format!("on{seed}")),
            tmp.path().join(format!("off{seed}")),
        );
        fuse(&session, &on, &[]);
        fuse(&session, &off, &["--no-mounting-prior"]);
        let report = std::fs::read_to_string(on.join("report.md")).expect("report");
        assert!(
            report.contains("mounting prior"),
            "{name} seed {seed}: not in the report"
        );
        // The prior is for the arms: the knees are the same to the digit.
        for knee in ["right_knee_flexion_deg", "left_knee_flexion_deg"] {
            assert!(
                column(&on, knee) == column(&off, knee),
                "{name} seed {seed}: {knee} changed"
            );
        }
        let (a, b) = (elbows(&on), elbows(&off));
        eprintln!("{name} seed {seed}: elbows with the prior {a:.2?}, without {b:.2?}");
        with.extend(a);
        without.extend(b);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let worst = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let m = (mean(&with), mean(&without), worst(&with), worst(&without));
    eprintln!(
        "{name}: mean elbow RMSE {:.2}° with the prior, {:.2}° without; worst {:.2}° / {:.2}°",
        m.0, m.1, m.2, m.3
    );
    m
}

#[test]
fn the_prior_brings_the_synthetic_elbows_closer() {
    let (with, without, worst_with, worst_without) =
        measure("synthetic", &synthetic_clip(4.0), &[1, 2, 3, 4, 5, 6]);
    // Measured: 2.96° with, 3.65° without; worst 7.60° / 7.33°. The prior
    // costs where a sensor sat far off its bone (seed 4's right upper arm,
    // 8.7° within the hinge plane: 5.9° → 7.6°) and gains more elsewhere.
    assert!(with <= 0.85 * without, "{with:.2}° vs {without:.2}°");
    assert!(
        worst_with <= 1.1 * worst_without,
        "{worst_with:.2}° vs {worst_without:.2}°"
    );
}

/// A study of 24 fusions (docs/accuracy.md quotes it), run on demand:
/// `cargo test --release --test mounting_prior -- --ignored`.
#[test]
#[ignore = "a study: 24 fusions of the shared motion, figures in docs/accuracy.md"]
fn the_prior_brings_the_walking_and_kicking_elbows_closer() {
    let Some(mocap) = shared_mocap() else {
        return;
    };
    let walk = read_bvh(mocap.join("131_01.bvh")).expect("131_01.bvh");
    let kick = read_asf_amc(mocap.join("11.asf"), mocap.join("11_01.amc")).expect("11_01");
    let seeds = [1, 2, 3, 4, 5, 6];
    for (name, clip) in [("131_01", &walk), ("11_01", &kick)] {
        let (with, without, worst_with, worst_without) = measure(name, clip, &seeds);
        // Measured: 131_01 1.45° with, 2.55° without, worst 3.51° /
        // 5.57°; 11_01 1.47° / 2.56°, worst 3.87° / 6.74°.
        assert!(
            with <= 0.65 * without,
            "{name}: {with:.2}° vs {without:.2}°"
        );
        assert!(
            worst_with <= 0.75 * worst_without,
            "{name}: {worst_with:.2}° vs {worst_without:.2}°"
        );
    }
}
