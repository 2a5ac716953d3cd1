//! The live engine fed a recorded session sample by sample, in the order
//! the devices would deliver it (every recording mapped to the session
//! clock and merged), gives the angles of offline `fuse` on that session at
//! every output instant of the motion: the two share the per-instant step
//! and the calibration. On the shared sessions when ../shared is there, and
//! always on a simulated one; and late, duplicated or missing samples
//! neither panic nor change what the engine fuses from the rest. After
//! radio drop-outs (the simulator's `wireless` preset) the engine's live
//! heading re-anchoring brings the angles back.

mod live_support;
mod sim_support;

use live_support::{frames_rmse, mean};

use skelfuse::fusion::step::angle_column_names;
use skelfuse::live::engine::{recorded_arrivals, Arrival, Engine, EngineError, FusedFrame};
use skelfuse::pipeline::{fuse, Calibration, FuseOptions, FuseOutput};
use skelfuse::session::{read_session, shared_session_dir, Session};
use skelfuse::sim::{write_session, Preset, SimSettings};
use skelfuse::skeleton::HINGE_JOINTS;

type Input = Arrival;

fn arrival_order(session: &Session, calibration: &Calibration) -> Vec<Input> {
    recorded_arrivals(session, calibration)
        .into_iter()
        .map(|(_, a)| a)
        .collect()
}

fn push(engine: &mut Engine, session: &Session, input: Input) -> Result<(), EngineError> {
    engine.push_recorded(session, input)
}

/// The engine's frames for `inputs`, taken as they come out.
fn stream(session: &Session, calibration: &Calibration, inputs: &[Input]) -> Vec<FusedFrame> {
    let mut engine = Engine::new(calibration.clone()).expect("engine");
    let mut frames = Vec::new();
    for &input in inputs {
        push(&mut engine, session, input).expect("samples in order");
        frames.extend(engine.take_frames());
    }
    frames.extend(engine.finish());
    frames
}

/// What the comparison found.
#[derive(Debug, Default)]
struct Agreement {
    compared: usize,
    max_diff_deg: f64,
    /// Of the equation-7 angles alone (no positions enter them).
    max_eq7_diff_deg: f64,
    /// Values known on one side only.
    known_on_one_side: usize,
    /// Instants where offline has a joint's equation-7 angles unknown.
    unknown_instants: usize,
}

/// The engine's angles against offline's, row by row over the motion: each
/// flexion and each equation-7 angle where offline knows that joint's
/// equation-7 angles (both its segments carried by sensors: a segment that
/// follows the camera follows its smoothed tracks offline, its latest frame
/// live).
fn compare(output: &FuseOutput, frames: &[FusedFrame]) -> Agreement {
    let names = angle_column_names();
    let columns: Vec<&[f64]> = names
        .iter()
        .map(|n| output.angles.column(n).expect("angle column"))
        .collect();
    let times = &output.angles.time_s;
    assert!(
        frames.len() >= times.len(),
        "engine {} frames, offline {}",
        frames.len(),
        times.len()
    );
    let mut found = Agreement::default();
    for (k, frame) in frames.iter().enumerate().take(times.len()) {
        assert_eq!(frame.time_s, times[k], "instant {k}");
        if frame.time_s < output.motion_s.0 {
            continue;
        }
        let live: Vec<f64> = frame.angles.values().collect();
        for (j, _) in HINGE_JOINTS.iter().enumerate() {
            let eq7 = 4 + 3 * j;
            if !columns[eq7][k].is_finite() {
                found.unknown_instants += 1;
                found.known_on_one_side += usize::from(live[eq7].is_finite());
                continue;
            }
            for c in [j, eq7, eq7 + 1, eq7 + 2] {
                let (offline, engine) = (columns[c][k], live[c]);
                match (offline.is_finite(), engine.is_finite()) {
                    (true, true) => {
                        found.compared += 1;
                        let diff = (offline - engine).abs();
                        found.max_diff_deg = found.max_diff_deg.max(diff);
                        if c >= 4 {
                            found.max_eq7_diff_deg = found.max_eq7_diff_deg.max(diff);
                        }
                    }
                    (false, false) => {}
                    _ => found.known_on_one_side += 1,
                }
            }
        }
    }
    found
}

/// The default options but for the one heading per knee and elbow
/// (`fusion::hinge_heading`): it is fitted window by window over the whole
/// recording, which a live engine does not have.
fn live_options() -> FuseOptions {
    FuseOptions {
        hinge_heading: false,
        ..FuseOptions::default()
    }
}

fn check(name: &str, session: &Session, options: &FuseOptions) -> Agreement {
    let output = fuse(session, options, &mut |_| {}).expect("fuse");
    let inputs = arrival_order(session, &output.calibration);
    let frames = stream(session, &output.calibration, &inputs);
    let found = compare(&output, &frames);
    eprintln!("{name}: {found:?}");
    assert!(found.compared > 1000, "{name}: {found:?}");
    assert_eq!(found.known_on_one_side, 0, "{name}: {found:?}");
    assert!(found.max_diff_deg <= 1e-9, "{name}: {found:?}");
    // The same filters on the same samples, the same slerp: the same bits.
    // Only the flexions see the torso position, through rounding.
    assert_eq!(found.max_eq7_diff_deg, 0.0, "{name}: {found:?}");
    found
}

fn simulated(seed: u64) -> (tempfile::TempDir, Session) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("walk");
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed,
        duration_s: Some(8.0),
        ..SimSettings::default()
    };
    write_session(&sim_support::synthetic_clip(4.0), &settings, &dir, &|_| {}).expect("simulate");
    let session = read_session(&dir).expect("read session");
    (tmp, session)
}

#[test]
fn the_engine_gives_offline_angles_on_the_shared_sessions() {
    for name in ["kick_cmu11_01", "walk_cmu131_01"] {
        let Some(dir) = shared_session_dir(name) else {
            return;
        };
        let session = read_session(&dir).expect("read session");
        // The default options fuse the torso path over the session, which
        // moves only positions; the paper's method runs Madgwick.
        check(name, &session, &live_options());
        check(&format!("{name} paper"), &session, &FuseOptions::paper());
    }
}

#[test]
fn the_engine_gives_offline_angles_on_a_simulated_session() {
    let (_tmp, session) = simulated(5);
    check("simulated", &session, &live_options());
    check("simulated paper", &session, &FuseOptions::paper());
}

#[test]
fn a_gap_gives_unknown_angles_as_offline_and_late_samples_change_nothing() {
    let (_tmp, mut session) = simulated(6);
    // The offline recovery after a drop-out (`fusion::dropouts`) uses the
    // stretch's future, which a live engine does not have: without it,
    // offline and live are the same computation.
    let options = FuseOptions {
        recover_dropouts: false,
        ..live_options()
    };
    let first = fuse(&session, &options, &mut |_| {}).expect("fuse");
    let motion = first.motion_s;
    // Half a second of the right shank sensor lost in the motion, longer
    // than the 0.1 s that interpolation bridges.
    let shank = session
        .imus
        .iter()
        .position(|r| r.name == "RS")
        .expect("right shank sensor");
    let lost = (motion.0 + 1.0, motion.0 + 1.5);
    let clock = first.calibration.sensors[shank].clock;
    session.imus[shank]
        .series
        .samples
        .retain(|s| !(lost.0..lost.1).contains(&clock.to_session(s.time_s)));
    let output = fuse(&session, &options, &mut |_| {}).expect("fuse with a gap");
    let calibration = &output.calibration;
    let inputs = arrival_order(&session, calibration);

    // Every 7th input comes again a little later: the engine refuses it.
    // The heading's live re-anchoring after the gap is off, as offline's
    // recovery is.
    let mut engine = Engine::new(calibration.clone())
        .expect("engine")
        .without_heading_reanchor();
    let mut frames = Vec::new();
    let mut refused = 0;
    for (n, &input) in inputs.iter().enumerate() {
        push(&mut engine, &session, input).expect("in order");
        if n >= 10 && n % 7 == 0 {
            match push(&mut engine, &session, inputs[n - 10]) {
                Err(EngineError::Late { .. }) => refused += 1,
                other => panic!("a repeated sample: {other:?}"),
            }
        }
        frames.extend(engine.take_frames());
    }
    frames.extend(engine.finish());
    assert!(refused > 1000);
    assert!(matches!(
        engine.push_imu(99, &session.imus[0].series.samples[0]),
        Err(EngineError::NoSensor { index: 99, .. })
    ));

    let found = compare(&output, &frames);
    eprintln!("with a gap: {found:?}");
    assert_eq!(found.known_on_one_side, 0, "{found:?}");
    assert!(found.max_diff_deg <= 1e-9, "{found:?}");
    // The right knee in the gap: 0.5 s at 256 Hz, less the bridged edges.
    assert!(found.unknown_instants > 100, "{found:?}");
    let in_gap: Vec<&FusedFrame> = frames
        .iter()
        .filter(|f| (lost.0 + 0.1..lost.1 - 0.1).contains(&f.time_s))
        .collect();
    assert!(in_gap.len() > 70);
    for frame in in_gap {
        // HINGE_JOINTS[0] is the right knee.
        assert!(frame.angles.joint[0].flexion_deg.is_nan(), "{frame:?}");
        assert!(frame.angles.joint[1].flexion_deg.is_finite(), "{frame:?}");
    }
}

#[test]
fn samples_in_any_order_do_not_panic() {
    let (_tmp, session) = simulated(7);
    let output = fuse(&session, &FuseOptions::paper(), &mut |_| {}).expect("fuse");
    let mut inputs = arrival_order(&session, &output.calibration);
    // Reverse runs of 5 inputs, and swap samples 300 inputs apart: whole
    // bursts arrive late.
    for chunk in inputs.chunks_mut(5) {
        chunk.reverse();
    }
    let n = inputs.len();
    for k in (0..n.saturating_sub(300)).step_by(97) {
        inputs.swap(k, k + 300);
    }
    let mut engine = Engine::new(output.calibration.clone()).expect("engine");
    let mut frames = Vec::new();
    let mut refused = 0;
    for &input in &inputs {
        refused += usize::from(push(&mut engine, &session, input).is_err());
        frames.extend(engine.take_frames());
    }
    frames.extend(engine.finish());
    assert!(refused > 0);
    assert!(!frames.is_empty());
    assert!(frames.windows(2).all(|w| w[0].time_s < w[1].time_s));
}

/// Kills the viewer when the test ends, passed or not.
struct Running(std::process::Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn view_live_streams_the_engines_frames_to_the_browser() {
    use std::io::{BufRead, BufReader, Write};
    let (tmp, _session) = simulated(8);
    let dir = tmp.path().join("walk");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["view", dir.to_str().expect("path"), "--live", "--port", "0"])
        .args(["--speed", "8"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("run skelfuse view");
    let mut viewer = Running(child);
    let mut stdout = BufReader::new(viewer.0.stdout.take().expect("stdout"));
    let mut line = String::new();
    stdout.read_line(&mut line).expect("address line");
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|rest| rest.split('/').next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    let mut socket = std::net::TcpStream::connect(&addr).expect("connect");
    write!(socket, "GET /frames HTTP/1.1\r\nHost: localhost\r\n\r\n").expect("request");
    let mut frames: Vec<serde_json::Value> = Vec::new();
    let mut layout = None;
    for line in BufReader::new(socket).lines() {
        let line = line.expect("stream");
        let Some(data) = line.strip_prefix("data: ") else {
            continue;
        };
        let value: serde_json::Value = serde_json::from_str(data).expect("json");
        match layout {
            None => layout = Some(value),
            Some(_) => frames.push(value),
        }
        if frames.len() == 30 {
            break;
        }
    }
    let layout = layout.expect("layout");
    assert_eq!(layout["angles"].as_array().map(Vec::len), Some(4));
    let times: Vec<f64> = frames
        .iter()
        .map(|f| f["time_s"].as_f64().expect("time"))
        .collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    assert!(frames
        .iter()
        .all(|f| f["angles"].as_array().map(Vec::len) == Some(4)));
}

/// Fused flexion RMSE of the engine's frames against the session's
/// reference over the motion, per joint, with and without the live
/// heading re-anchoring.
fn live_rmse_after_drop_outs(
    clip: &skelfuse::mocap::clip::MotionClip,
    seed: u64,
) -> ([f64; 4], [f64; 4]) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("wireless");
    let settings = SimSettings {
        preset: Preset::Wireless,
        seed,
        duration_s: Some(30.0),
        ..SimSettings::default()
    };
    write_session(clip, &settings, &dir, &|_| {}).expect("simulate");
    let session = read_session(&dir).expect("read session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let inputs = arrival_order(&session, &output.calibration);
    let run = |reanchor: bool| {
        let mut engine = Engine::new(output.calibration.clone()).expect("engine");
        if !reanchor {
            engine = engine.without_heading_reanchor();
        }
        let mut frames = Vec::new();
        for &input in &inputs {
            push(&mut engine, &session, input).expect("in order");
            frames.extend(engine.take_frames());
        }
        frames.extend(engine.finish());
        let turned = (0..output.calibration.sensors.len())
            .filter(|&k| engine.heading_turn_deg(k).is_some())
            .count();
        (frames, turned)
    };
    let rmse = |frames: &[FusedFrame]| frames_rmse(&session, output.motion_s, frames);
    let (on, turned) = run(true);
    let (off, untouched) = run(false);
    assert_eq!(untouched, 0, "re-anchoring off turns nothing");
    assert!(
        turned >= 5,
        "only {turned} sensors re-anchored after their drop-outs"
    );
    (rmse(&on), rmse(&off))
}

#[test]
fn live_headings_come_back_after_drop_outs_on_a_synthetic_session() {
    let (on, off) = live_rmse_after_drop_outs(&sim_support::synthetic_clip(4.0), 5);
    eprintln!("synthetic wireless, live: re-anchored {on:.2?}, not {off:.2?}");
    // Measured: 6.92° either way (5.38, 9.51, 5.89, 6.88 / 5.39, 9.53,
    // 5.65, 7.11): this clip hardly turns, what its drop-outs leave is tilt,
    // which the filter's settling mends live. The re-anchoring must not
    // make it worse.
    assert!(mean(&on) <= 1.01 * mean(&off), "{on:.2?} vs {off:.2?}");
}

#[test]
fn live_headings_come_back_after_drop_outs_on_a_walk_turning_on_the_spot() {
    let Some(mocap) = sim_support::shared_mocap() else {
        return;
    };
    let clip = skelfuse::mocap::bvh::read_bvh(mocap.join("131_01.bvh")).expect("131_01.bvh");
    let (on, off) = live_rmse_after_drop_outs(&clip, 3);
    eprintln!("131_01 wireless, live: re-anchored {on:.2?}, not {off:.2?}");
    // Measured: 7.57, 7.23, 15.41, 10.90° against 14.43, 12.09, 32.62,
    // 19.04° (mean 10.28° / 19.55°; the camera alone, without the joint
    // partners' hinge axes: 11.85°); offline, with the stretches' future,
    // reaches 5.19° (tests/dropout_recovery.rs).
    assert!(mean(&on) <= 0.7 * mean(&off), "{on:.2?} vs {off:.2?}");
}
