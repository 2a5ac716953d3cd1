//! The skeleton and the orientations written as the fusion makes them, and
//! the samples let go before the fusion over time (what `fuse` does when no
//! events or exports are asked for), give the very bytes of the fusion kept
//! whole in memory and written after it: the library's `fuse` and the
//! whole-series writers on its output, and `fuse_folder` asked for events
//! (which keeps everything and the samples).

mod sim_support;

use std::fs;
use std::path::Path;

use sim_support::synthetic_clip;
use skelfuse::fused::{fuse_folder, EventRequest, Exports};
use skelfuse::pipeline::{fuse, fuse_into, FuseOptions, SessionInput};
use skelfuse::results::angles_csv::write_angles_csv;
use skelfuse::results::skeleton_csv::write_skeleton_csv;
use skelfuse::results::streamed::{Keep, Kept, StreamedCsvs};
use skelfuse::session::read_session;
use skelfuse::sim::{write_session, Preset, SimSettings};

fn simulated_session(dir: &Path) {
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed: 12,
        duration_s: Some(20.0),
        ..SimSettings::default()
    };
    write_session(&synthetic_clip(4.0), &settings, dir, &|_| {}).unwrap();
}

fn bytes(dir: &Path, name: &str) -> Vec<u8> {
    fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn streamed_outputs_are_the_bytes_of_the_fusion_kept_whole() {
    let tmp = tempfile::tempdir().unwrap();
    let session_dir = tmp.path().join("session");
    simulated_session(&session_dir);
    let options = FuseOptions::default();

    // Streamed, samples let go (the default run).
    let streamed = tmp.path().join("streamed");
    fuse_folder(
        &session_dir,
        &streamed,
        &options,
        None,
        &Exports::default(),
        &mut |_| {},
    )
    .unwrap();
    // Kept whole, samples kept: events read both.
    let kept = tmp.path().join("kept");
    let events = EventRequest::new(false);
    fuse_folder(
        &session_dir,
        &kept,
        &options,
        Some(&events),
        &Exports::default(),
        &mut |_| {},
    )
    .unwrap();
    // The library's fusion in memory, written by the whole-series writers.
    let session = read_session(&session_dir).unwrap();
    let whole = fuse(&session, &options, &mut |_| {}).unwrap();
    let library = tmp.path().join("library");
    write_skeleton_csv(
        &library.join("skeleton.csv"),
        &whole.angles.time_s,
        &whole.skeleton,
    )
    .unwrap();
    write_angles_csv(&library.join("orientations.csv"), &whole.orientations).unwrap();
    write_angles_csv(&library.join("angles.csv"), &whole.angles).unwrap();

    assert!(whole.skeleton.len() > 4000, "{}", whole.skeleton.len());
    for name in ["skeleton.csv", "orientations.csv", "angles.csv"] {
        let streamed = bytes(&streamed, name);
        assert!(streamed == bytes(&kept, name), "{name}: streamed vs kept");
        assert!(
            streamed == bytes(&library, name),
            "{name}: streamed vs library"
        );
    }
    // The skeleton figure, drawn from the poses kept at the camera's frames
    // or from the whole skeleton (the report and Figure 2 gain the events).
    for name in ["skeletons.png", "kinect_skeleton.csv", "kinect_angles.csv"] {
        assert!(
            bytes(&streamed, name) == bytes(&kept, name),
            "{name}: streamed vs kept"
        );
    }
}

#[test]
fn letting_the_samples_go_changes_nothing_but_the_samples() {
    let tmp = tempfile::tempdir().unwrap();
    let session_dir = tmp.path().join("session");
    simulated_session(&session_dir);
    let options = FuseOptions::default();
    let mut session = read_session(&session_dir).unwrap();
    let whole = fuse(&session, &options, &mut |_| {}).unwrap();
    assert!(session.imus.iter().all(|r| !r.series.samples.is_empty()));

    let staged = tmp.path().join("out");
    let folder = skelfuse::results::output_set::OutputSet::prepare(&staged).unwrap();
    let mut sink = StreamedCsvs::new(
        folder.stage("skeleton.csv").unwrap(),
        folder.stage("orientations.csv").unwrap(),
        Keep::Everything,
    );
    let released = fuse_into(
        SessionInput::ReleasingSamples(&mut session),
        &options,
        &mut sink,
        &mut |_| {},
    )
    .unwrap();
    assert!(session.imus.iter().all(|r| r.series.samples.is_empty()));
    assert!(released.sensor_times_s.is_empty());
    assert!(released.skeleton.is_empty());
    let (_, _, kept) = sink.finish().unwrap();
    let Kept::Everything(all) = kept else {
        panic!("everything was asked to be kept")
    };
    let (skeleton, orientations) = all.into_parts(&released.angles.time_s);
    assert_eq!(skeleton, whole.skeleton);
    let same_bits = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    };
    for (series, other) in [
        (&released.angles, &whole.angles),
        (&released.kinect_angles, &whole.kinect_angles),
        (&orientations, &whole.orientations),
    ] {
        assert!(same_bits(&series.time_s, &other.time_s));
        assert_eq!(series.columns.len(), other.columns.len());
        for ((name, a), (other_name, b)) in series.columns.iter().zip(&other.columns) {
            assert_eq!(name, other_name);
            assert!(same_bits(a, b), "{name}");
        }
    }
    assert_eq!(released.motion_s, whole.motion_s);
    assert_eq!(released.findings.len(), whole.findings.len());
}
