//! The simulated session on disk: the layout of the session format, read
//! back by `read_session`, the truth folder beside it, byte-identical for a
//! seed, and each preset's error model visible in the data.

mod sim_support;

use std::path::Path;

use sim_support::{files, synthetic_clip};
use skelfuse::session::{read_session, Segment, StandPose};
use skelfuse::sim::truth::TruthInfo;
use skelfuse::sim::truth_files::{truth_dir, write_simulated};
use skelfuse::sim::{simulate, write_session, Preset, SimSettings, Simulator, SENSORS};

fn settings(preset: Preset, seed: u64) -> SimSettings {
    SimSettings {
        preset,
        seed,
        duration_s: Some(8.0),
        ..SimSettings::default()
    }
}

#[test]
fn sim_the_written_session_reads_back_with_its_manifest() {
    let clip = synthetic_clip(4.0);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("walk");
    let s = settings(Preset::Realistic, 21);
    let info = write_session(&clip, &s, &dir, &|_| {}).unwrap();
    let session = read_session(&dir).unwrap_or_else(|e| panic!("{e}"));
    let expected = Simulator::new(&clip, &s).unwrap().manifest();
    assert_eq!(session.manifest.imu, expected.imu);
    assert_eq!(session.manifest.sync, expected.sync);
    let (c, e) = (&session.manifest.calibration, &expected.calibration);
    assert_eq!(
        (c.plank, c.stand, c.stand_pose),
        (e.plank, e.stand, e.stand_pose)
    );
    assert_eq!(c.stand_pose, Some(StandPose::Neutral));
    let (read, written) = (c.plank_to_kinect.unwrap(), e.plank_to_kinect.unwrap());
    assert!((read.inverse() * written).angle() < 1e-8);
    assert_eq!(session.imus.len(), 9);
    for ((name, segment), rec) in SENSORS.iter().zip(&session.imus) {
        assert_eq!((rec.name.as_str(), rec.segment), (*name, *segment));
        let (t0, t1) = rec.series.time_span().unwrap();
        let rate = (rec.series.samples.len() - 1) as f64 / (t1 - t0);
        assert!((rate - 256.0).abs() < 2.0, "{name}: {rate} Hz");
        assert!(!rec.series.has_mag());
    }
    assert_eq!(session.sensor_for(Segment::Torso).unwrap().name, "T");
    assert!(session.kinect.len() > 500);
    let reference = session.reference.as_ref().unwrap();
    assert!(reference.len() > 5000);

    // The truth folder beside it, with truth.json's keys.
    let truth = truth_dir(&dir);
    assert_eq!(truth, tmp.path().join("walk.truth"));
    for f in [
        "truth.json",
        "reference.csv",
        "truth_skeleton.csv",
        "truth_orientations.csv",
    ] {
        assert!(truth.join(f).is_file(), "{f}");
    }
    let text = std::fs::read_to_string(truth.join("truth.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in [
        "clocks",
        "phases_session_s",
        "landings_session_s",
        "sensors",
        "plank_to_kinect_wxyz",
        "stand_pose",
        "preset_parameters",
    ] {
        assert!(json.get(key).is_some(), "truth.json has no {key}");
    }
    let back: TruthInfo = serde_json::from_str(&text).unwrap();
    assert_eq!(back.name, "walk");
    assert_eq!(back.name, info.name);
    assert_eq!(
        back.clocks.keys().collect::<Vec<_>>(),
        info.clocks.keys().collect::<Vec<_>>()
    );
    for (k, c) in &back.clocks {
        assert!((c.offset_s - info.clocks[k].offset_s).abs() < 1e-9);
        assert!((c.drift_ppm - info.clocks[k].drift_ppm).abs() < 1e-9);
    }
    for (a, b) in back.landings_session_s.iter().zip(&info.landings_session_s) {
        assert!((a - b).abs() < 1e-9);
    }
    assert_eq!(back.clocks.len(), 10);
    for name in SENSORS.map(|s| s.0) {
        let s = &back.sensors[name];
        assert!(
            s.misalignment_deg >= 3.0 && s.misalignment_deg <= 10.0,
            "{name}"
        );
        let q = s.misalignment_wxyz;
        let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-9);
    }
    // The manifest's intervals are the truth's phases on the session clock.
    let m = &session.manifest;
    let plank = back.phases_session_s["plank"];
    let p = m.calibration.plank.unwrap();
    assert!(p.start_s > plank[0] && p.end_s < plank[1]);
    let stand = back.phases_session_s["stand"];
    let st = m.calibration.stand.unwrap();
    assert!(st.start_s > stand[0] && st.end_s < stand[1]);
    let w = m.sync.window().unwrap();
    assert!(back.landings_session_s.iter().all(|&l| w.contains(l)));
    // The session's reference is the truth's.
    assert_eq!(
        std::fs::read(dir.join("reference.csv")).unwrap(),
        std::fs::read(truth.join("reference.csv")).unwrap()
    );
}

#[test]
fn sim_a_seed_reproduces_byte_identical_output() {
    let clip = synthetic_clip(4.0);
    let tmp = tempfile::tempdir().unwrap();
    let s = settings(Preset::Realistic, 22);
    let (a, b, c) = (
        tmp.path().join("a/s"),
        tmp.path().join("b/s"),
        tmp.path().join("c/s"),
    );
    // The progress a bar is sized by is what the writing reports.
    let written = std::sync::atomic::AtomicU64::new(0);
    write_session(&clip, &s, &a, &|n| {
        written.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    })
    .unwrap();
    // Exact but for the camera frames the Kinect model drops (measured:
    // 99.6 % of the units here).
    let (written, units) = (
        written.into_inner(),
        Simulator::new(&clip, &s).unwrap().work_units(),
    );
    assert!(
        written <= units && written * 100 >= units * 99,
        "{written} of {units}"
    );
    write_session(&clip, &s, &b, &|_| {}).unwrap();
    // In memory, then written: the same bytes as streaming.
    let sim = simulate(&clip, &s).unwrap();
    write_simulated(
        &c,
        &sim,
        &Simulator::new(&clip, &s).unwrap().manifest_comments(),
    )
    .unwrap();
    for dir in [Path::new("s"), Path::new("s.truth")] {
        let fa = files(&tmp.path().join("a").join(dir));
        let fb = files(&tmp.path().join("b").join(dir));
        let fc = files(&tmp.path().join("c").join(dir));
        assert!(fa.len() >= 4);
        assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
        for (name, bytes) in &fa {
            assert!(
                fb[name] == *bytes,
                "{} differs between runs",
                name.display()
            );
            assert!(fc[name] == *bytes, "{} differs in memory", name.display());
        }
    }
    // Another seed, another session.
    let d = tmp.path().join("d/s");
    write_session(&clip, &settings(Preset::Realistic, 23), &d, &|_| {}).unwrap();
    assert_ne!(
        std::fs::read(a.join("imu/T.csv")).unwrap(),
        std::fs::read(d.join("imu/T.csv")).unwrap()
    );
}

#[test]
fn sim_presets_show_their_error_models() {
    let clip = synthetic_clip(4.0);
    let clean = simulate(&clip, &settings(Preset::Clean, 24)).unwrap();
    let real = simulate(&clip, &settings(Preset::Realistic, 24)).unwrap();
    let hard = simulate(&clip, &settings(Preset::Hard, 24)).unwrap();
    let step = 1.0 / 256.0;
    let drops = |s: &skelfuse::session::Session| -> Vec<f64> {
        s.imus
            .iter()
            .map(|r| {
                let v = &r.series.samples;
                let gaps = v
                    .windows(2)
                    .filter(|w| w[1].time_s - w[0].time_s > 1.5 * step)
                    .count();
                // Single samples only.
                assert!(v.windows(2).all(|w| w[1].time_s - w[0].time_s < 2.5 * step));
                gaps as f64 / v.len() as f64
            })
            .collect()
    };
    assert!(drops(&clean.session).iter().all(|&d| d == 0.0));
    for d in drops(&real.session) {
        assert!((0.0003..0.008).contains(&d), "{d}");
    }
    // Clean: no drift, exact Kinect (confidence 1 wherever in view).
    for c in clean.truth.info.clocks.values() {
        assert_eq!(c.drift_ppm, 0.0);
        assert!(c.offset_s > 1.0);
    }
    let conf = |s: &skelfuse::session::Session, c: f64| {
        s.kinect
            .iter()
            .flat_map(|f| f.joints.iter())
            .filter(|j| j.confidence == c)
            .count()
    };
    assert_eq!(conf(&clean.session, 0.5), 0);
    for sim in [&real, &hard] {
        // Occluded joints (0.5) and a tracking loss with empty fields (0).
        assert!(conf(&sim.session, 0.5) > 0);
        assert!(sim.session.kinect.iter().any(|f| f
            .joints
            .iter()
            .all(|j| j.confidence == 0.0 && j.position.is_none())));
        let drifts: Vec<f64> = sim
            .truth
            .info
            .clocks
            .values()
            .map(|c| c.drift_ppm.abs())
            .collect();
        assert!(
            drifts.iter().all(|d| *d >= 5.0 && *d <= 100.0),
            "{drifts:?}"
        );
    }
    // The camera: 25-35 Hz on average, irregular.
    let k = &real.session.kinect;
    let span = k.last().unwrap().time_s - k[0].time_s;
    let rate = (k.len() - 1) as f64 / span;
    assert!((24.0..31.0).contains(&rate), "{rate}");
    // Noise grows with the preset: the gyro at rest on the plank.
    let plank_sd = |sim: &skelfuse::sim::Simulated| {
        let info = &sim.truth.info;
        let rec = &sim.session.imus[0];
        let c = info.clocks["T"];
        let [a, b] = info.phases_true_s["plank"];
        let g: Vec<f64> = rec
            .series
            .samples
            .iter()
            .filter(|s| {
                let t = c.true_of(s.time_s);
                t > a && t < b
            })
            .map(|s| s.gyr.x)
            .collect();
        let mean = g.iter().sum::<f64>() / g.len() as f64;
        (g.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / g.len() as f64).sqrt()
    };
    let (sc, sr, sh) = (plank_sd(&clean), plank_sd(&real), plank_sd(&hard));
    assert_eq!(sc, 0.0);
    assert!(sr > 0.001 && sr < 0.003, "{sr}");
    assert!(sh > sr, "{sh} {sr}");
}

#[test]
fn sim_the_files_follow_the_spec_layout() {
    let clip = synthetic_clip(4.0);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    write_session(&clip, &settings(Preset::Realistic, 25), &dir, &|_| {}).unwrap();
    let head = |p: &str| {
        let text = std::fs::read_to_string(dir.join(p)).unwrap();
        text.lines().take(2).map(String::from).collect::<Vec<_>>()
    };
    assert_eq!(
        head("imu/RS.csv")[0],
        "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z"
    );
    assert_eq!(head("imu/RS.csv")[1].split(',').count(), 7);
    let k = head("kinect.csv");
    assert!(k[0].starts_with("time_s,head_x,head_y,head_z,head_c,neck_x"));
    assert!(k[0].ends_with("left_foot_x,left_foot_y,left_foot_z,left_foot_c"));
    assert_eq!(k[1].split(',').count(), 61);
    assert_eq!(
        head("reference.csv")[0],
        "time_s,right_knee_flexion_deg,left_knee_flexion_deg,right_elbow_flexion_deg,left_elbow_flexion_deg"
    );
    let toml = std::fs::read_to_string(dir.join("session.toml")).unwrap();
    for line in [
        "format = \"session/1\"",
        "[imu.sensors.T]",
        "segment = \"right_upper_arm\"",
        "stand_pose = \"neutral\"",
        "method = \"jumps\"",
        "jumps = 5",
    ] {
        assert!(toml.contains(line), "{line}\n{toml}");
    }
    let o = std::fs::read_to_string(tmp.path().join("s.truth/truth_orientations.csv")).unwrap();
    assert!(o.starts_with("time_s,T_qw,T_qx,T_qy,T_qz,RA_qw"));
    // A confidence-0 joint has empty coordinates.
    let text = std::fs::read_to_string(dir.join("kinect.csv")).unwrap();
    assert!(text.lines().any(|l| l.contains(",,,0,")));
}
