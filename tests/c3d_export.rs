//! `fuse --c3d`: fused.c3d read back with the crate's C3D reader (on
//! `c3dio`) equals skeleton.csv, angles.csv and events.csv of the same run;
//! a hand-made result checks the writer without ../shared; a folder that
//! cannot be written gives an error and no file.

use std::path::Path;
use std::process::Command;

use nalgebra::Vector3;
use skelfuse::eval::angles::AngleSeries;
use skelfuse::events::{Event, EventKind};
use skelfuse::export::c3d::{
    fused_c3d, imu_channels, C3dAnalogChannel, C3dContent, C3dEvent, C3dExportError, ANGLE_POINTS,
};
use skelfuse::mocap::c3d::{parse_c3d, read_c3d, C3dTrial};
use skelfuse::pipeline::EventRow;
use skelfuse::results::angles_csv::read_angles_csv;
use skelfuse::session::{read_session, shared_data_dir, shared_session_dir, skip_without_shared};
use skelfuse::skeleton::{Joint, Pose, Side};

/// Per joint, per row: the position in metres, `None` where empty.
type JointColumns = Vec<Vec<Option<Vector3<f64>>>>;

/// skeleton.csv as its times and joint columns.
fn read_skeleton_csv(path: &Path) -> (Vec<f64>, JointColumns) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut times = Vec::new();
    let mut joints = vec![Vec::new(); Joint::COUNT];
    for line in text.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 1 + 3 * Joint::COUNT, "{line}");
        times.push(fields[0].parse().unwrap());
        for (j, column) in joints.iter_mut().enumerate() {
            let xyz = &fields[1 + 3 * j..4 + 3 * j];
            column.push(match xyz.iter().all(|f| f.is_empty()) {
                true => None,
                false => {
                    let v: Vec<f64> = xyz.iter().map(|f| f.parse().unwrap()).collect();
                    Some(Vector3::new(v[0], v[1], v[2]))
                }
            });
        }
    }
    (times, joints)
}

/// The label and context events.csv's row should have in the C3D file.
fn expected_label(kind: &str, side: Option<Side>) -> (String, &'static str) {
    let context = match side {
        Some(Side::Right) => "Right",
        Some(Side::Left) => "Left",
        None => "General",
    };
    match kind {
        "initial_contact" => ("Foot Strike".into(), context),
        "toe_off" => ("Foot Off".into(), context),
        other => (other.to_string(), "General"),
    }
}

#[test]
fn fused_c3d_of_the_shared_walk_equals_the_csv_outputs() {
    let Some(session) = shared_session_dir("walk_cmu131_01") else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["fuse", "--events", "--c3d", "--frame", "camera", "--out"])
        .arg(out.path())
        .arg(&session)
        .status()
        .unwrap();
    assert!(status.success());
    let trial = read_c3d(out.path().join("fused.c3d")).unwrap();
    let (times, joints) = read_skeleton_csv(&out.path().join("skeleton.csv"));
    let rate = read_session(&session).unwrap().manifest.imu.rate_hz;
    assert!(
        (trial.point_rate_hz - rate).abs() < 1e-3,
        "{}",
        trial.point_rate_hz
    );
    assert_eq!(trial.first_frame, 1);
    assert_eq!(trial.frames(), times.len());

    // skeleton.csv rounds to 1 µm (half a unit: 0.5e-3 mm); the file holds
    // float32 millimetres (relative 6e-8).
    let mut worst_mm = 0.0f64;
    let mut gaps = 0;
    for (joint, rows) in Joint::ALL.iter().zip(&joints) {
        let points = trial.point(joint.as_str()).unwrap();
        for (k, (csv, c3d)) in rows.iter().zip(points).enumerate() {
            match csv {
                None => {
                    gaps += 1;
                    assert!(c3d.iter().all(|c| c.is_nan()), "{joint} frame {k}: {c3d:?}");
                }
                Some(p) => {
                    let d = (p * 1000.0 - c3d).amax();
                    assert!(d <= 0.5e-3 + 1e-7 * c3d.amax(), "{joint} frame {k}: {d} mm");
                    worst_mm = worst_mm.max(d);
                }
            }
        }
    }
    assert!(
        gaps > 0,
        "the walk has Kinect losses: some joints must be gaps"
    );

    let angles = read_angles_csv(&out.path().join("angles.csv")).unwrap();
    let mut labels: Vec<&str> = trial.angle_labels.iter().map(String::as_str).collect();
    labels.sort_unstable();
    assert_eq!(
        labels,
        ["LElbowAngles", "LKneeAngles", "RElbowAngles", "RKneeAngles"]
    );
    let mut worst_deg = 0.0f64;
    for (label, columns) in ANGLE_POINTS {
        let points = trial.point(label).unwrap();
        let columns: Vec<&[f64]> = columns.iter().map(|c| angles.column(c).unwrap()).collect();
        for (k, p) in points.iter().enumerate() {
            let csv = Vector3::new(columns[0][k], columns[1][k], columns[2][k]);
            if csv.iter().any(|v| v.is_nan()) {
                assert!(p.iter().all(|c| c.is_nan()), "{label} frame {k}");
                continue;
            }
            let d = (csv - p).amax();
            assert!(d <= 1e-7 * csv.amax() + 1e-9, "{label} frame {k}: {d}°");
            worst_deg = worst_deg.max(d);
        }
    }

    let sensors = read_session(&session).unwrap();
    let text = std::fs::read_to_string(out.path().join("events.csv")).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').take(3).collect())
        .collect();
    assert_eq!(trial.events.len(), rows.len());
    assert!(rows.iter().any(|r| r[1] == "initial_contact"));
    let mut worst_s = 0.0f64;
    for (row, event) in rows.iter().zip(&trial.events) {
        let side = sensors.sensor(row[2]).and_then(|s| s.segment.side());
        let (label, context) = expected_label(row[1], side);
        assert_eq!(
            (event.label.as_str(), event.context.as_str()),
            (label.as_str(), context)
        );
        let file_time = row[0].parse::<f64>().unwrap() - times[0];
        let d = (event.time_s - file_time).abs();
        assert!(d < 0.5 / rate, "{row:?}: {} s in the file", event.time_s);
        worst_s = worst_s.max(d);
    }
    eprintln!(
        "fused.c3d vs the CSVs: positions {worst_mm:.2e} mm, angles {worst_deg:.2e}°, \
         event times {worst_s:.2e} s; {gaps} joint gaps; {} events",
        rows.len()
    );
}

#[test]
fn the_reader_takes_nexus_events_from_the_event_group() {
    let path = shared_data_dir().map(|d| d.join("data/c3d/cgm21_walk.c3d"));
    let Some(path) = path.filter(|p| p.is_file()) else {
        skip_without_shared("cgm21_walk.c3d not found (set SKELFUSE_SHARED)");
        return;
    };
    let trial = read_c3d(path).unwrap();
    // As the file's EVENT group holds them (Nexus 2.12).
    assert_eq!(trial.events.len(), 8);
    let first = &trial.events[0];
    assert_eq!(
        (first.context.as_str(), first.label.as_str()),
        ("Left", "Foot Strike")
    );
    assert!((first.time_s - 2.2235).abs() < 1e-6);
    // Nexus's time axis: frame 1 at 0 s, so every event lies within the
    // trial's frames 153..373 at 100 Hz.
    let start = (trial.first_frame - 1) as f64 / trial.point_rate_hz;
    let end = start + (trial.frames() - 1) as f64 / trial.point_rate_hz;
    assert!(trial
        .events
        .iter()
        .all(|e| e.time_s >= start && e.time_s <= end));
}

// ---- without ../shared ----

/// A 100 Hz result of 50 frames: joint j moves along x, the right knee is
/// lost on frames 10..15, the left elbow's angles on frame 20.
fn small_result(time_s: &[f64]) -> (Vec<Pose>, AngleSeries) {
    let poses = time_s
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            let mut pose = Pose::from_positions(std::array::from_fn(|j| {
                Vector3::new(t + j as f64, 1.0 + 0.01 * j as f64, 2.5)
            }));
            if (10..15).contains(&k) {
                pose.set(Joint::RightKnee, None);
            }
            pose
        })
        .collect();
    let columns = ANGLE_POINTS
        .iter()
        .enumerate()
        .flat_map(|(a, (_, names))| {
            names.iter().enumerate().map(move |(c, name)| {
                let values = (0..time_s.len())
                    .map(|k| match (a, k) {
                        (3, 20) => f64::NAN,
                        _ => 10.0 * a as f64 + c as f64 + 0.5 * k as f64,
                    })
                    .collect();
                (name.to_string(), values)
            })
        })
        .collect();
    let angles = AngleSeries {
        time_s: time_s.to_vec(),
        columns,
    };
    (poses, angles)
}

fn row(time_s: f64, kind: EventKind, sensor: &str) -> EventRow {
    EventRow {
        event: Event {
            time_s,
            kind,
            sensor: sensor.into(),
            peak_acc_m_s2: 20.0,
        },
        angles_deg: vec![0.0; 4],
        velocities_dps: vec![0.0; 4],
        pose: Pose::default(),
    }
}

fn with_events(events: &[C3dEvent]) -> C3dContent<'_> {
    C3dContent {
        events: Some(events),
        ..C3dContent::default()
    }
}

/// A parameter's type, dimensions and data bytes, found by walking the
/// parameter section as the C3D manual lays it out (the test's own reading,
/// independent of the writer's and of `c3dio`).
fn parameter(bytes: &[u8], group: &str, name: &str) -> Option<(i8, Vec<usize>, Vec<u8>)> {
    let start = 512 * (usize::from(bytes[0]) - 1);
    let mut at = start + 4;
    let mut groups = std::collections::HashMap::new();
    let mut found = Vec::new();
    loop {
        let len = usize::from((bytes[at] as i8).unsigned_abs());
        let id = bytes[at + 1] as i8;
        let label = std::str::from_utf8(&bytes[at + 2..at + 2 + len])
            .ok()?
            .to_string();
        let next_at = at + 2 + len;
        let next = i16::from_le_bytes([bytes[next_at], bytes[next_at + 1]]);
        if id < 0 {
            groups.insert(-id, label);
        } else {
            let kind = bytes[next_at + 2] as i8;
            let ndims = usize::from(bytes[next_at + 3]);
            let dims: Vec<usize> = bytes[next_at + 4..next_at + 4 + ndims]
                .iter()
                .map(|&d| usize::from(d))
                .collect();
            let size = usize::from(kind.unsigned_abs()) * dims.iter().product::<usize>();
            let data = bytes[next_at + 4 + ndims..next_at + 4 + ndims + size].to_vec();
            found.push((id, label, kind, dims, data));
        }
        if next == 0 {
            break;
        }
        at = next_at + next as usize;
    }
    found
        .into_iter()
        .find(|(id, l, ..)| l == name && groups.get(id).map(String::as_str) == Some(group))
        .map(|(_, _, kind, dims, data)| (kind, dims, data))
}

fn floats(data: &[u8]) -> Vec<f32> {
    data.chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn words(data: &[u8]) -> Vec<u16> {
    data.chunks(2)
        .map(|c| u16::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn read_back(bytes: &[u8]) -> C3dTrial {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fused.c3d");
    std::fs::write(&path, bytes).unwrap();
    read_c3d(&path).unwrap()
}

#[test]
fn a_hand_made_result_reads_back_with_gaps_angles_and_events() {
    let t0 = 12.0;
    let time_s: Vec<f64> = (0..50).map(|k| t0 + k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    let events = [
        C3dEvent::from_row(
            &row(12.105, EventKind::InitialContact, "RS"),
            Some(Side::Right),
        ),
        C3dEvent::from_row(&row(12.2, EventKind::ToeOff, "LS"), Some(Side::Left)),
        C3dEvent::from_row(&row(12.3, EventKind::Landing, "T"), None),
    ];
    let file = fused_c3d(&time_s, &poses, &angles, &with_events(&events)).unwrap();
    assert!(!file.resampled);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fused.c3d");
    file.write(&path).unwrap();
    let trial = read_c3d(&path).unwrap();
    assert_eq!(trial.point_rate_hz, 100.0);
    assert_eq!((trial.first_frame, trial.frames()), (1, 50));
    for (k, pose) in poses.iter().enumerate() {
        for joint in Joint::ALL {
            let got = trial.point(joint.as_str()).unwrap()[k];
            match pose.position(joint) {
                Some(p) => assert!((p * 1000.0 - got).amax() < 1e-3, "{joint} {k}"),
                None => assert!(got.iter().all(|c| c.is_nan()), "{joint} {k}: {got:?}"),
            }
        }
    }
    let left_elbow = trial.point("LElbowAngles").unwrap();
    assert!(left_elbow[20].iter().all(|c| c.is_nan()));
    assert_eq!(
        left_elbow[21],
        Vector3::new(30.0 + 10.5, 31.0 + 10.5, 32.0 + 10.5)
    );
    let got: Vec<(f64, &str, &str)> = trial
        .events
        .iter()
        .map(|e| (e.time_s, e.context.as_str(), e.label.as_str()))
        .collect();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    assert!(close(got[0].0, 0.105) && got[0].1 == "Right" && got[0].2 == "Foot Strike");
    assert!(close(got[1].0, 0.2) && got[1].1 == "Left" && got[1].2 == "Foot Off");
    assert!(close(got[2].0, 0.3) && got[2].1 == "General" && got[2].2 == "landing");
}

#[test]
fn an_invalid_point_is_written_as_nexus_writes_a_gap() {
    let time_s: Vec<f64> = (0..50).map(|k| k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    let bytes = fused_c3d(&time_s, &poses, &angles, &C3dContent::default()).unwrap();
    let bytes = bytes.bytes();
    // Frame 11 (index 10), right_knee (point 10): zeros, residual -1.0, the
    // negative residual word other readers (Nexus, Mokka) take as invalid.
    let data = 512 * (usize::from(u16::from_le_bytes([bytes[16], bytes[17]])) - 1);
    let at = data + (10 * 19 + 10) * 16;
    let word = |i: usize| f32::from_le_bytes(bytes[at + 4 * i..at + 4 * i + 4].try_into().unwrap());
    assert_eq!([word(0), word(1), word(2), word(3)], [0.0, 0.0, 0.0, -1.0]);
    assert!(read_back(bytes).events.is_empty());
}

#[test]
fn a_grid_that_is_not_uniform_is_resampled_to_its_median_step() {
    let mut time_s: Vec<f64> = (0..50).map(|k| k as f64 / 100.0).collect();
    time_s[30] += 0.004;
    let (poses, angles) = small_result(&time_s);
    let file = fused_c3d(&time_s, &poses, &angles, &C3dContent::default()).unwrap();
    assert!(file.resampled);
    let trial = read_back(file.bytes());
    assert!((trial.point_rate_hz - 100.0).abs() < 1e-3);
    assert_eq!(trial.frames(), 50);
    // x = t + j in metres: linear, so resampling at k/100 s gives it exactly.
    let head = trial.point("head").unwrap();
    assert!((head[30].x - 300.0).abs() < 1e-3, "{}", head[30].x);
    // The right knee's gap (10..15) stays a gap, without growing.
    let knee = trial.point("right_knee").unwrap();
    assert!(knee[9].x.is_finite() && knee[10].x.is_nan() && knee[14].x.is_nan());
    assert!(knee[15].x.is_finite());
}

#[test]
fn an_unwritable_folder_is_an_error_naming_the_file_and_leaves_nothing() {
    let time_s: Vec<f64> = (0..50).map(|k| k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    let file = fused_c3d(&time_s, &poses, &angles, &C3dContent::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    // A regular file where the output folder should be: not writable even
    // for root (tests may run as root, where permissions do not stop it).
    let blocker = dir.path().join("out");
    std::fs::write(&blocker, b"not a folder").unwrap();
    let target = blocker.join("fused.c3d");
    let err = file.write(&target).unwrap_err();
    assert!(err.to_string().contains("fused.c3d"), "{err}");
    assert_eq!(std::fs::read(&blocker).unwrap(), b"not a folder");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);

    // The CLI says the same before leaving.
    let Some(session) = skelfuse::session::shared_session_dir("walk_cmu131_01") else {
        return;
    };
    let output = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["fuse", "--c3d", "--out"])
        .arg(&blocker)
        .arg(&session)
        .output()
        .unwrap();
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("cannot write"), "{stderr}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn what_the_format_cannot_hold_is_refused_before_writing() {
    let time_s: Vec<f64> = (0..50).map(|k| k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    let many: Vec<C3dEvent> = (0..256)
        .map(|k| C3dEvent::from_row(&row(k as f64 * 1e-3, EventKind::Impact, "RS"), None))
        .collect();
    let err = fused_c3d(&time_s, &poses, &angles, &with_events(&many)).unwrap_err();
    assert!(matches!(err, C3dExportError::Data(_)), "{err}");
    assert!(err.to_string().contains("256 events"), "{err}");
    let err = fused_c3d(&time_s[..1], &poses[..1], &angles, &C3dContent::default()).unwrap_err();
    assert!(err.to_string().contains("do not match"), "{err}");
    let mut missing = angles.clone();
    missing
        .columns
        .retain(|(n, _)| n != "left_knee_gs_rotation_deg");
    let err = fused_c3d(&time_s, &poses, &missing, &C3dContent::default()).unwrap_err();
    assert!(
        err.to_string().contains("left_knee_gs_rotation_deg"),
        "{err}"
    );
    assert!(parse_c3d(b"", "x.c3d").is_err());
}

#[test]
fn without_analog_channels_the_analog_rate_is_zero() {
    let time_s: Vec<f64> = (0..50).map(|k| k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    let file = fused_c3d(&time_s, &poses, &angles, &C3dContent::default()).unwrap();
    let (kind, _, rate) = parameter(file.bytes(), "ANALOG", "RATE").unwrap();
    assert_eq!((kind, floats(&rate)), (4, vec![0.0]));
    let (_, _, used) = parameter(file.bytes(), "ANALOG", "USED").unwrap();
    assert_eq!(words(&used), [0]);
    // The header's analog words agree: none per frame.
    assert_eq!(words(&file.bytes()[4..6]), [0]);
    assert_eq!(words(&file.bytes()[18..20]), [0]);
}

/// A trial longer than a C3D header counts (5 min at 256 Hz): the count in
/// LONG_FRAMES and TRIAL, the header and POINT:FRAMES saturated, and every
/// frame read back through `c3dio`.
#[test]
fn a_long_trial_keeps_every_frame() {
    let frames = 5 * 60 * 256;
    let time_s: Vec<f64> = (0..frames).map(|k| k as f64 / 256.0).collect();
    let (poses, angles) = small_result(&time_s);
    let file = fused_c3d(&time_s, &poses, &angles, &C3dContent::default()).unwrap();
    assert_eq!(file.frames, frames);
    let bytes = file.bytes();
    assert_eq!(
        words(&bytes[6..10]),
        [1, 65535],
        "header first and last frame"
    );
    let (kind, _, count) = parameter(bytes, "POINT", "FRAMES").unwrap();
    assert_eq!((kind, words(&count)), (2, vec![65535]));
    let (kind, _, long) = parameter(bytes, "POINT", "LONG_FRAMES").unwrap();
    assert_eq!((kind, floats(&long)), (4, vec![frames as f32]));
    let (_, _, start) = parameter(bytes, "TRIAL", "ACTUAL_START_FIELD").unwrap();
    let (_, _, end) = parameter(bytes, "TRIAL", "ACTUAL_END_FIELD").unwrap();
    assert_eq!(words(&start), [1, 0]);
    let end = words(&end);
    assert_eq!(usize::from(end[0]) + (usize::from(end[1]) << 16), frames);
    let trial = read_back(bytes);
    assert_eq!(trial.frames(), frames);
    let last = trial.point("head").unwrap()[frames - 1];
    let want = poses[frames - 1].position(Joint::Head).unwrap() * 1000.0;
    assert!((last - want).amax() < 1e-2, "{last} vs {want}");
}

#[test]
fn imu_channels_are_analog_data_labelled_with_units() {
    let time_s: Vec<f64> = (0..50).map(|k| 3.0 + k as f64 / 100.0).collect();
    let (poses, angles) = small_result(&time_s);
    // Samples at 100 Hz shifted by half a step, with a drop-out over
    // frames 20..=30: linear in between, NaN across the gap.
    let sample_t: Vec<f64> = (0..60)
        .map(|k| 2.995 + k as f64 / 100.0)
        .filter(|t| !(3.19..3.31).contains(t))
        .collect();
    let samples: Vec<skelfuse::imu::ImuSample> = sample_t
        .iter()
        .map(|&t| {
            skelfuse::imu::ImuSample::new(
                t,
                Vector3::new(t, 0.0, 9.81),
                Vector3::new(0.0, 2.0 * t, 0.0),
            )
        })
        .collect();
    let series = skelfuse::session::ImuSeries {
        path: "imu/RS.csv".into(),
        samples,
        mag: None,
    };
    let channels: Vec<C3dAnalogChannel<'_>> = imu_channels("RS", &sample_t, &series);
    let content = C3dContent {
        analog: &channels,
        ..C3dContent::default()
    };
    let file = fused_c3d(&time_s, &poses, &angles, &content).unwrap();
    let bytes = file.bytes();
    let text = |name| String::from_utf8(parameter(bytes, "ANALOG", name).unwrap().2).unwrap();
    let labels = text("LABELS");
    assert!(
        labels.starts_with("RS_ACC_XRS_ACC_YRS_ACC_ZRS_GYR_X"),
        "{labels}"
    );
    assert!(
        text("UNITS").starts_with("m/s^2m/s^2m/s^2rad/s"),
        "{}",
        text("UNITS")
    );
    let (_, _, rate) = parameter(bytes, "ANALOG", "RATE").unwrap();
    assert_eq!(floats(&rate), [100.0]);
    assert_eq!(words(&bytes[4..6]), [6], "six channels, one sample a frame");
    assert_eq!(words(&bytes[18..20]), [1]);
    let data = 512 * (usize::from(words(&bytes[16..18])[0]) - 1);
    let frame = 19 * 16 + 6 * 4;
    let sample = |k: usize, c: usize| {
        let at = data + k * frame + 19 * 16 + 4 * c;
        f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
    };
    assert!((sample(5, 0) - 3.05).abs() < 1e-5, "{}", sample(5, 0));
    assert!((sample(5, 4) - 6.1).abs() < 1e-5, "{}", sample(5, 4));
    assert!(sample(25, 0).is_nan(), "the drop-out is no value");
    assert!(sample(40, 2) == 9.81);
    // c3dio reads the file with its analog block.
    assert_eq!(read_back(bytes).frames(), 50);
}

/// The shared walk in the lab frame: the map in SKELFUSE undoes to
/// skeleton.csv, the floor (z = 0) is at the feet's midpoint at the stand,
/// z is up (the head over the feet).
#[test]
fn the_lab_frame_puts_the_feet_at_the_stand_on_the_floor() {
    let Some(session) = shared_session_dir("walk_cmu131_01") else {
        return;
    };
    let out = tempfile::tempdir().unwrap();
    let status = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["fuse", "--c3d", "--out"])
        .arg(out.path())
        .arg(&session)
        .status()
        .unwrap();
    assert!(status.success());
    let bytes = std::fs::read(out.path().join("fused.c3d")).unwrap();
    let text = |g, n| String::from_utf8(parameter(&bytes, g, n).unwrap().2).unwrap();
    assert_eq!(text("SKELFUSE", "FRAME"), "lab");
    assert_eq!(text("POINT", "Y_SCREEN"), "+Z");
    let r = floats(&parameter(&bytes, "SKELFUSE", "ROTATION").unwrap().2);
    let o = floats(&parameter(&bytes, "SKELFUSE", "ORIGIN").unwrap().2);
    let rotation = nalgebra::Matrix3::from_fn(|i, j| f64::from(r[3 * i + j]));
    let origin = Vector3::new(f64::from(o[0]), f64::from(o[1]), f64::from(o[2])) / 1000.0;
    let trial = read_c3d(out.path().join("fused.c3d")).unwrap();
    let (times, joints) = read_skeleton_csv(&out.path().join("skeleton.csv"));
    let mut worst = 0.0f64;
    for (joint, rows) in Joint::ALL.iter().zip(&joints) {
        for (csv, c3d) in rows.iter().zip(trial.point(joint.as_str()).unwrap()) {
            if let Some(p) = csv {
                worst = worst.max((rotation * (p - origin) * 1000.0 - c3d).amax());
            }
        }
    }
    // float32 rotation and origin over ~3 m: a few µm.
    assert!(worst < 0.02, "{worst} mm");
    // The stand as the pipeline took it (the report's note gives it too).
    let read = read_session(&session).unwrap();
    let stand = read
        .manifest
        .calibration
        .stand
        .expect("the walk's manifest has its stand");
    let at_stand = |joint: Joint| {
        let values: Vec<f64> = times
            .iter()
            .zip(trial.point(joint.as_str()).unwrap())
            .filter(|(t, p)| **t >= stand.start_s && **t <= stand.end_s && p.z.is_finite())
            .map(|(_, p)| p.z)
            .collect();
        values.iter().sum::<f64>() / values.len() as f64
    };
    let (right, left) = (at_stand(Joint::RightFoot), at_stand(Joint::LeftFoot));
    assert!(
        (right + left).abs() / 2.0 < 0.5,
        "feet midpoint {right} {left} mm"
    );
    assert!(right.abs() < 25.0 && left.abs() < 25.0, "{right} {left} mm");
    assert!(
        at_stand(Joint::Head) > 1000.0,
        "z is up: head {} mm",
        at_stand(Joint::Head)
    );
    eprintln!("lab frame: points vs skeleton.csv {worst:.2e} mm, feet at the stand {right:+.1} / {left:+.1} mm");
}

/// A walk long enough for more gait events than a C3D EVENT group holds:
/// fused.c3d takes the first ones, the report says so, events.csv has all.
#[test]
fn a_long_walk_keeps_the_events_a_c3d_can_hold_and_says_so() {
    let Some(data) = skelfuse::session::shared_data_dir() else {
        skelfuse::session::skip_without_shared("a_long_walk: no ../shared");
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let session = tmp.path().join("walk");
    let run = |args: &[&std::ffi::OsStr]| {
        let out = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
            .args(args)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let motion = data.join("data/mocap/cmu/131_01.bvh");
    run(&[
        "simulate".as_ref(),
        "--motion".as_ref(),
        motion.as_os_str(),
        "--duration".as_ref(),
        "100".as_ref(),
        "--out".as_ref(),
        session.as_os_str(),
    ]);
    let out = tmp.path().join("out");
    run(&[
        "fuse".as_ref(),
        session.as_os_str(),
        "--events".as_ref(),
        "--c3d".as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
    ]);
    let rows = std::fs::read_to_string(out.join("events.csv"))
        .unwrap()
        .lines()
        .count()
        - 1;
    assert!(
        rows > 255,
        "only {rows} events: the walk is too short to test the cap"
    );
    let trial = read_c3d(out.join("fused.c3d")).unwrap();
    assert_eq!(trial.events.len(), 255);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains(&format!(
            "fused.c3d holds the first 255 of the {rows} events"
        )),
        "{report}"
    );
}
