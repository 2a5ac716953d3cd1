//! Throughput of the whole method on one session: the bundled demo clip
//! (CMU 11_01 kick) simulated with the realistic preset, 20 s of motion.
//!
//! `orient_nine_sensors` (Madgwick on the nine recordings, what the paper's
//! method needs at the least) is the baseline the others are ratios to:
//! `fuse` with `--method paper`, `fuse` with every calibration (VQF, bone
//! and hinge fits, torso fusion), reading the session folder, writing the
//! CSV outputs `fuse` writes (angles, orientations, skeleton), the live
//! engine fed the whole recording sample by sample, the same as a live
//! stream (lines parsed, recorded, calibrated on the prefix), four sessions fused
//! one after the other or side by side (`skelfuse study`), and the same
//! clip with the `wireless` preset (every sensor drops out one to three
//! times) fused with and without the recovery after drop-outs.

use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};

use skelfuse::imu::ImuSample;
use skelfuse::live::engine::{recorded_arrivals, Engine};
use skelfuse::live::ingest::LiveSession;
use skelfuse::live::protocol::{parse_line, push_line, recorded_messages};
use skelfuse::orientation::madgwick::{self, orient_session};
use skelfuse::pipeline::{calibrate, fuse, FuseOptions};
use skelfuse::results::angles_csv::write_angles_csv;
use skelfuse::results::skeleton_csv::write_skeleton_csv;
use skelfuse::session::read_session;
use skelfuse::sim::Preset;
use support::simulate_kick;

mod support;

fn demo_session(dir: &Path) {
    simulate_kick(dir, Preset::Realistic, 1, 20.0);
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let session_dir = dir.path().join("kick");
    demo_session(&session_dir);
    let session = read_session(&session_dir).expect("session");
    let recordings: Vec<&[ImuSample]> =
        session.imus.iter().map(|r| &r.series.samples[..]).collect();
    let samples: usize = recordings.iter().map(|r| r.len()).sum();
    eprintln!("session: {} sensors, {samples} samples", recordings.len());
    let mut group = c.benchmark_group("session");
    group.sample_size(10);
    group.bench_function("orient_nine_sensors", |b| {
        b.iter(|| orient_session(madgwick::Settings::default(), recordings.iter().copied()))
    });
    group.bench_function("fuse_paper", |b| {
        b.iter(|| fuse(&session, &FuseOptions::paper(), &mut |_| {}).expect("fuse"))
    });
    group.bench_function("fuse_full", |b| {
        b.iter(|| fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse"))
    });
    let wireless_dir = dir.path().join("kick_wireless");
    simulate_kick(&wireless_dir, Preset::Wireless, 1, 20.0);
    let wireless = read_session(&wireless_dir).expect("wireless session");
    group.bench_function("fuse_full_wireless", |b| {
        b.iter(|| fuse(&wireless, &FuseOptions::default(), &mut |_| {}).expect("fuse"))
    });
    let unrecovered = FuseOptions {
        recover_dropouts: false,
        ..FuseOptions::default()
    };
    group.bench_function("fuse_full_wireless_unrecovered", |b| {
        b.iter(|| fuse(&wireless, &unrecovered, &mut |_| {}).expect("fuse"))
    });
    group.bench_function("read_session", |b| {
        b.iter(|| read_session(&session_dir).expect("session"))
    });
    // The live engine over the whole recording, sample by sample (what
    // `view --live` does in real time): its margin over real time.
    let calibration = calibrate(&session, &FuseOptions::default()).expect("calibration");
    let arrivals = recorded_arrivals(&session, &calibration);
    let stream = |reanchor: bool| {
        let mut engine = Engine::new(calibration.clone()).expect("engine");
        if !reanchor {
            engine = engine.without_heading_reanchor();
        }
        let mut frames = 0;
        for (_, arrival) in &arrivals {
            // Every recorded sample arrives in order: none is refused.
            engine.push_recorded(&session, *arrival).expect("sample");
            frames += engine.take_frames().len();
        }
        frames + engine.finish().len()
    };
    group.bench_function("live_engine_whole_session", |b| b.iter(|| stream(true)));
    // What watching for drop-outs costs where there are none.
    group.bench_function("live_engine_whole_session_no_reanchor", |b| {
        b.iter(|| stream(false))
    });
    // `skelfuse live` without the socket: every line of the recording
    // parsed, recorded, the calibration made on the prefix at the mark,
    // and the engine fed (what a live session costs beyond the engine).
    let mark_s = session
        .manifest
        .sync
        .window()
        .map_or(f64::INFINITY, |w| w.end_s + 3.0);
    let mut wire = String::new();
    for (_, message) in recorded_messages(&session, &calibration, Some(mark_s)) {
        push_line(&mut wire, &message);
    }
    group.bench_function("live_stream_whole_session", |b| {
        b.iter(|| {
            let mut live = LiveSession::new(
                session.manifest.clone(),
                Path::new("live"),
                FuseOptions::default(),
            );
            let mut frames = 0;
            for (k, line) in wire.lines().enumerate() {
                let message = parse_line(line, k as u64 + 1).expect("a line it wrote");
                live.push(message.expect("not empty")).expect("taken");
                frames += live.take_frames().len();
            }
            frames + live.finish().len()
        })
    });
    // What `skelfuse fuse` adds to the fusion: writing its CSV outputs.
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).expect("out dir");
    group.bench_function("write_csv_outputs", |b| {
        b.iter(|| {
            write_angles_csv(&out.join("angles.csv"), &output.angles).expect("angles");
            write_angles_csv(&out.join("orientations.csv"), &output.orientations)
                .expect("orientations");
            write_skeleton_csv(
                &out.join("skeleton.csv"),
                &output.angles.time_s,
                &output.skeleton,
            )
            .expect("skeleton");
        })
    });
    // What `skelfuse study` gains from fusing sessions side by side: four
    // sessions one after the other, then four at once (rayon, as study).
    let four = [&session; 4];
    group.bench_function("study_four_serial", |b| {
        b.iter(|| {
            four.iter()
                .map(|s| fuse(s, &FuseOptions::default(), &mut |_| {}).expect("fuse"))
                .collect::<Vec<_>>()
        })
    });
    group.bench_function("study_four_parallel", |b| {
        use rayon::prelude::*;
        b.iter(|| {
            four.par_iter()
                .map(|s| fuse(s, &FuseOptions::default(), &mut |_| {}).expect("fuse"))
                .collect::<Vec<_>>()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
