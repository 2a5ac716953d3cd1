//! The session folder of ../shared/spec/session-format.md (version 1):
//! manifest, IMU CSVs, Kinect CSV, reference CSV, read strictly into typed
//! structures.
//!
//! Strict means: anything that does not match the format is an error naming
//! the file, the line and the column (see [`SessionError`]); nothing is
//! guessed or silently repaired. The few things the readers do accept
//! beyond the letter of the spec are field conditions, not format faults:
//! empty or `nan` sensor values and reference angles (drop-outs, marker
//! loss) read as NaN, and confidence-0 Kinect joints may have empty or stale
//! coordinates, as the spec says. CRLF line ends and a UTF-8 BOM are
//! accepted since they are invisible in most editors.
//!
//! Paths in the manifest are relative to the session folder and may not
//! leave it (no absolute paths, no `..`).

/// Shared CSV plumbing; crate-visible so that `formats` readers report
/// faults exactly as the session readers do.
pub(crate) mod csv_table;
pub mod error;
pub mod imu_csv;
pub mod kinect_csv;
pub mod manifest;
pub mod reference_csv;
pub mod writer;

use std::path::{Path, PathBuf};

pub use error::{open_file, SessionError};
pub use imu_csv::{
    read_imu_csv, read_imu_csv_from_reader, read_imu_csv_within, series_from_samples, IMU_COLUMNS,
    MAG_COLUMNS,
};
pub use kinect_csv::{kinect_columns, read_kinect_csv, read_kinect_csv_from_reader};
pub use manifest::{parse_manifest, read_manifest};
pub use reference_csv::{read_reference_csv, read_reference_csv_from_reader};
pub use skelfuse_core::session::*;

/// The manifest's file name inside a session folder.
pub const MANIFEST_FILE: &str = "session.toml";
/// The Kinect stream's file name inside a session folder.
pub const KINECT_FILE: &str = "kinect.csv";
/// The optional gold standard's file name inside a session folder.
pub const REFERENCE_FILE: &str = "reference.csv";

/// Reads the session folder `dir`: the manifest, every sensor it declares,
/// kinect.csv, and reference.csv when present.
pub fn read_session(dir: &Path) -> Result<Session, SessionError> {
    let manifest_path = dir.join(MANIFEST_FILE);
    // Tell "wrong folder" apart from "unreadable manifest": the first is
    // the common mistake (pointing at the parent or at imu/).
    if !manifest_path.exists() {
        return Err(SessionError::NotASession {
            dir: dir.to_path_buf(),
        });
    }
    let manifest = read_manifest(&manifest_path)?;

    // Files are independent: read them in parallel (a session is ~10 files
    // of 10^4-10^5 rows, and parsing dominates).
    let sensors: Vec<(&String, &SensorConfig)> = manifest.imu.sensors.iter().collect();
    let (imu_results, kinect, reference) = std::thread::scope(|scope| {
        let imu_handles: Vec<_> = sensors
            .iter()
            .map(|(_, cfg)| {
                let path = dir.join(&cfg.file);
                let scale = FullScale::from_manifest(cfg.acc_range_g, cfg.gyr_range_dps);
                scope.spawn(move || read_imu_csv_within(&path, &scale))
            })
            .collect();
        let kinect = scope.spawn(|| read_kinect_csv(&dir.join(KINECT_FILE)));
        let reference = read_optional_reference(dir);
        let imus: Vec<_> = imu_handles.into_iter().map(join).collect();
        (imus, join(kinect), reference)
    });

    let mut imus = Vec::with_capacity(sensors.len());
    for ((name, cfg), read) in sensors.iter().zip(imu_results) {
        let (series, set_aside) = read?;
        imus.push(SensorRecording {
            name: (*name).clone(),
            segment: cfg.segment,
            series,
            set_aside,
        });
    }
    imus.sort_by_key(|s| s.segment);

    Ok(Session {
        dir: dir.to_path_buf(),
        manifest,
        imus,
        kinect: kinect?,
        reference: reference?,
    })
}

fn read_optional_reference(dir: &Path) -> Result<Option<ReferenceAngles>, SessionError> {
    let path = dir.join(REFERENCE_FILE);
    match std::fs::metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        _ => read_reference_csv(&path).map(Some),
    }
}

/// Waits for a reader thread. A reader never panics on any input, so a
/// panic here is a bug in the reader: let it surface as one.
fn join<T>(handle: std::thread::ScopedJoinHandle<'_, T>) -> T {
    match handle.join() {
        Ok(v) => v,
        Err(panic) => std::panic::resume_unwind(panic),
    }
}

/// The shared data folder (`../shared` beside the crate, or
/// `$SKELFUSE_SHARED`), when it exists. For tests that use the real
/// sessions and skip themselves without them.
#[doc(hidden)]
pub fn shared_data_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("SKELFUSE_SHARED") {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    dir.is_dir().then_some(dir)
}

/// The shared session `name` (../shared/data/sessions/NAME), for tests and
/// benchmarks; `None`, after [`skip_without_shared`], when it is not there.
pub fn shared_session_dir(name: &str) -> Option<PathBuf> {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared(&format!(
            "{name}: ../shared not found (set SKELFUSE_SHARED)"
        ));
        return None;
    };
    let dir = shared.join("data/sessions").join(name);
    if !dir.is_dir() {
        skip_without_shared(&format!("{} not found", dir.display()));
        return None;
    }
    Some(dir)
}

/// Says that shared data a test or benchmark needs (`what`) is missing, so
/// the caller skips; with `SKELFUSE_REQUIRE_SHARED` set (CI sets it when
/// ../shared is there) it panics instead, so a moved or renamed file fails
/// the run rather than silently turning the tests that read it into
/// passes. Test support only: nothing a user runs calls it.
pub fn skip_without_shared(what: &str) {
    let required =
        std::env::var_os("SKELFUSE_REQUIRE_SHARED").is_some_and(|v| !v.is_empty() && v != "0");
    assert!(!required, "SKELFUSE_REQUIRE_SHARED is set, but {what}");
    eprintln!("skipped: {what}");
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn fixture() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/session_small")
    }

    /// Copies the small fixture into a temp dir so a test can break it.
    fn fixture_copy() -> tempfile::TempDir {
        let tmp = tempfile::tempdir().unwrap();
        copy_dir(&fixture(), tmp.path());
        tmp
    }

    fn copy_dir(from: &Path, to: &Path) {
        fs::create_dir_all(to).unwrap();
        for entry in fs::read_dir(from).unwrap() {
            let entry = entry.unwrap();
            let target = to.join(entry.file_name());
            if entry.file_type().unwrap().is_dir() {
                copy_dir(&entry.path(), &target);
            } else {
                fs::copy(entry.path(), &target).unwrap();
            }
        }
    }

    #[test]
    fn reads_the_small_fixture() {
        let s = read_session(&fixture()).unwrap();
        assert_eq!(s.imus.len(), 3);
        // Segment order, not name order.
        let segs: Vec<Segment> = s.imus.iter().map(|r| r.segment).collect();
        assert_eq!(
            segs,
            [Segment::Torso, Segment::RightThigh, Segment::RightShank]
        );
        assert_eq!(s.clock_sensor().map(|r| r.name.as_str()), Some("T"));
        assert!(s.sensor("T").unwrap().series.has_mag());
        assert!(!s.sensor_for(Segment::RightShank).unwrap().series.has_mag());
        assert_eq!(s.sensor_for(Segment::LeftShank), None);
        // The thigh file has one drop-out row with empty fields.
        assert_eq!(s.sensor("RT").unwrap().series.gap_count(), 1);
        assert_eq!(s.kinect.len(), 20);
        // The fixture's frame 10 is a tracking loss with empty fields.
        assert!(s.kinect[10].joints.iter().all(|j| j.position.is_none()));
        assert_eq!(s.kinect[11].joint(Joint::LeftHand).confidence, 0.5);
        let r = s.reference.as_ref().unwrap();
        assert_eq!(r.len(), 25);
        assert!(r.column("hip_flexion_deg").is_some());
        assert!(r.column("right_knee_flexion_deg").unwrap()[3].is_nan());
    }

    #[test]
    fn reference_is_optional() {
        let tmp = fixture_copy();
        fs::remove_file(tmp.path().join(REFERENCE_FILE)).unwrap();
        let s = read_session(tmp.path()).unwrap();
        assert!(s.reference.is_none());
    }

    #[test]
    fn a_folder_without_manifest_is_not_a_session() {
        let tmp = tempfile::tempdir().unwrap();
        let msg = read_session(tmp.path()).unwrap_err().to_string();
        assert_eq!(
            msg,
            format!(
                "{}: no session.toml here, so this is not a session folder",
                tmp.path().display()
            )
        );
    }

    #[test]
    fn a_missing_sensor_file_is_named() {
        let tmp = fixture_copy();
        fs::remove_file(tmp.path().join("imu/RS.csv")).unwrap();
        let msg = read_session(tmp.path()).unwrap_err().to_string();
        let expected = tmp.path().join("imu/RS.csv");
        assert!(
            msg.starts_with(&format!("{}: cannot read", expected.display())),
            "{msg}"
        );
    }

    #[test]
    fn a_missing_kinect_file_is_named() {
        let tmp = fixture_copy();
        fs::remove_file(tmp.path().join(KINECT_FILE)).unwrap();
        let msg = read_session(tmp.path()).unwrap_err().to_string();
        assert!(msg.contains("kinect.csv: cannot read"), "{msg}");
    }

    #[test]
    fn errors_inside_session_files_carry_the_full_path() {
        let tmp = fixture_copy();
        let path = tmp.path().join("imu/T.csv");
        let text = fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        // Garbage in the acc_x field of line 6.
        let mut fields: Vec<&str> = lines[5].split(',').collect();
        fields[1] = "abc";
        lines[5] = fields.join(",");
        fs::write(&path, lines.join("\n") + "\n").unwrap();
        let msg = read_session(tmp.path()).unwrap_err().to_string();
        assert_eq!(
            msg,
            format!(
                "{} line 6, column acc_x: 'abc' is not a number",
                path.display()
            )
        );
    }

    #[test]
    fn manifest_errors_carry_the_manifest_path() {
        let tmp = fixture_copy();
        let path = tmp.path().join(MANIFEST_FILE);
        let text = fs::read_to_string(&path).unwrap();
        fs::write(&path, text.replace("rate_hz", "rate")).unwrap();
        let msg = read_session(tmp.path()).unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("{} line ", path.display())) && msg.contains("'rate'"),
            "{msg}"
        );
    }

    #[test]
    fn reads_the_real_shared_sessions() {
        for name in ["kick_cmu11_01", "walk_cmu131_01"] {
            let Some(dir) = shared_session_dir(name) else {
                continue;
            };
            let s = read_session(&dir).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.imus.len(), 9, "{name}");
            for seg in Segment::ALL {
                let rec = s.sensor_for(seg).unwrap();
                assert!(rec.series.samples.len() > 10_000, "{name} {}", rec.name);
                assert!(!rec.series.has_mag());
                // ~256 Hz with a few missing samples.
                let (t0, t1) = rec.series.time_span().unwrap();
                let rate = (rec.series.samples.len() - 1) as f64 / (t1 - t0);
                assert!((rate - 256.0).abs() < 3.0, "{name} {}: {rate}", rec.name);
            }
            assert!(s.kinect.len() > 1000, "{name}: {}", s.kinect.len());
            // The simulated tracker loses the subject once (confidence 0) and
            // sees some joints occluded (0.5).
            let all: Vec<&KinectJoint> = s.kinect.iter().flat_map(|f| f.joints.iter()).collect();
            assert!(all
                .iter()
                .any(|j| j.confidence == 0.0 && j.position.is_none()));
            assert!(all
                .iter()
                .any(|j| j.confidence == 0.5 && j.position.is_some()));
            let r = s.reference.as_ref().expect("reference.csv");
            assert!(r.len() > 10_000);
            for c in REFERENCE_COLUMNS {
                assert_eq!(r.column(c).map(<[f64]>::len), Some(r.len()));
            }
            assert_eq!(s.manifest.sync.jumps, 5);
            assert_eq!(s.manifest.calibration.stand_pose, Some(StandPose::Neutral));
            assert!(s.manifest.calibration.plank.is_some());
        }
    }
}
