//! A live session (`live::ingest`) fed a recorded session as a device
//! bridge would stream it: `live::protocol` lines in the order the devices
//! delivered them (every recording on the session clock, merged), with a
//! `mark,calibrate` 3 s after the last jump. It calibrates on that prefix
//! alone (plank, stand, jumps) and fuses everything; measured per joint
//! against the session's reference, next to the same engine calibrated on
//! the whole recording (what `view --live` does) and offline `fuse`. The
//! recording it keeps is the session, sample for sample. On the shared
//! sessions when ../shared is there, always on a simulated one; and the
//! two commands (`skelfuse live`, `skelfuse send`) over a real socket.

mod live_support;
mod sim_support;

use live_support::{frames_rmse, mean, offline_rmse, simulated, start_live, start_live_with};

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Command;

use skelfuse::live::engine::{recorded_arrivals, Engine, FusedFrame};
use skelfuse::live::ingest::{Event, LiveSession};
use skelfuse::live::protocol::{parse_line, push_line, recorded_messages, Mark, Message};
use skelfuse::pipeline::{fuse, FuseOptions, FuseOutput};
use skelfuse::results::output_set::{check_output_set, OutputSet, RunInfo};
use skelfuse::session::{read_session, shared_session_dir, Manifest, Session};

/// The session's messages in delivery order (each line written and read
/// back, so the wire format is on the path), a calibrate mark once the
/// session clock passes `mark_s`.
fn wire_messages(session: &Session, output: &FuseOutput, mark_s: f64) -> Vec<Message> {
    let mut line = String::new();
    recorded_messages(session, &output.calibration, Some(mark_s))
        .enumerate()
        .map(|(k, (_, message))| {
            line.clear();
            push_line(&mut line, &message);
            let read = parse_line(&line, k as u64 + 1).expect("a line it wrote");
            read.expect("not empty")
        })
        .collect()
}

struct Streamed {
    live: LiveSession,
    frames: Vec<FusedFrame>,
    calibrated_at_s: f64,
}

fn stream(manifest: Manifest, messages: Vec<Message>) -> Streamed {
    let mut live = LiveSession::new(manifest, Path::new("recorded"), FuseOptions::default());
    let mut frames = Vec::new();
    let mut calibrated_at_s = f64::NAN;
    for message in messages {
        match live.push(message).expect("every message taken") {
            Some(Event::Calibrated { at_s, .. }) => calibrated_at_s = at_s,
            Some(Event::CalibrationFailed(why)) => panic!("calibration failed: {why}"),
            None => {}
        }
        frames.extend(live.take_frames());
    }
    frames.extend(live.finish());
    Streamed {
        live,
        frames,
        calibrated_at_s,
    }
}

/// The engine calibrated on the whole recording, fed the same inputs.
fn whole_calibration_frames(session: &Session, output: &FuseOutput) -> Vec<FusedFrame> {
    let mut engine = Engine::new(output.calibration.clone()).expect("engine");
    let mut frames = Vec::new();
    for (_, arrival) in recorded_arrivals(session, &output.calibration) {
        engine.push_recorded(session, arrival).expect("in order");
        frames.extend(engine.take_frames());
    }
    frames.extend(engine.finish());
    frames
}

/// Streams `session` with its own manifest (or `manifest`), checks the
/// recording and the clocks, and returns (live, whole-calibration engine,
/// offline) RMSE per joint.
fn check_stream(label: &str, session: &Session, manifest: Manifest) -> [[f64; 4]; 3] {
    let output = fuse(session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let jumps_end = session
        .manifest
        .sync
        .window()
        .expect("the session gives its jump window")
        .end_s;
    let mark_s = jumps_end + 3.0;
    let streamed = stream(manifest, wire_messages(session, &output, mark_s));

    // The recording is the session, sample for sample.
    let recording = streamed.live.recording();
    assert_eq!(recording.kinect, session.kinect, "{label}: camera frames");
    for (got, want) in recording.imus.iter().zip(&session.imus) {
        assert_eq!(got.name, want.name);
        assert_eq!(
            got.series.samples, want.series.samples,
            "{label}: {}",
            got.name
        );
        assert_eq!(got.series.has_mag(), want.series.has_mag());
        assert!(got
            .series
            .with_mag()
            .zip(want.series.with_mag())
            .all(|((_, a), (_, b))| a == b));
    }
    assert!(
        (streamed.calibrated_at_s - mark_s).abs() < 0.05,
        "{label}: calibrated at {} s, marked at {mark_s} s",
        streamed.calibrated_at_s
    );
    // The prefix holds all the jumps: the same clocks as the whole.
    let live_cal = streamed.live.calibration().expect("calibrated");
    for (a, b) in live_cal.sensors.iter().zip(&output.calibration.sensors) {
        let at = |c: &skelfuse::sync::ClockMap| c.to_session(b.clock.to_own(jumps_end));
        assert!(
            (at(&a.clock) - at(&b.clock)).abs() < 1e-3,
            "{label} {}: clock {:?} vs {:?}",
            a.name,
            a.clock,
            b.clock
        );
    }

    let live = frames_rmse(session, output.motion_s, &streamed.frames);
    let whole = frames_rmse(
        session,
        output.motion_s,
        &whole_calibration_frames(session, &output),
    );
    let offline = offline_rmse(session, &output);
    eprintln!("{label}: flexion RMSE deg (R knee, L knee, R elbow, L elbow)");
    eprintln!(
        "  live, prefix calibration {live:.2?} mean {:.2}",
        mean(&live)
    );
    eprintln!(
        "  live, whole calibration  {whole:.2?} mean {:.2}",
        mean(&whole)
    );
    eprintln!(
        "  offline fuse             {offline:.2?} mean {:.2}",
        mean(&offline)
    );
    [live, whole, offline]
}

fn without_windows(manifest: &Manifest) -> Manifest {
    let mut m = manifest.clone();
    m.calibration.plank = None;
    m.calibration.stand = None;
    m.sync.windows.clear();
    m
}

/// The live figures against the whole-recording calibration's: the prefix
/// may not cost more than `mean_margin` on average nor 1.5° on a joint.
fn assert_close(label: &str, [live, whole, _]: [[f64; 4]; 3], mean_margin: f64) {
    assert!(
        mean(&live) <= mean(&whole) + mean_margin,
        "{label}: live {live:.2?} vs whole {whole:.2?}"
    );
    for k in 0..4 {
        assert!(
            live[k] <= whole[k] + 1.5 && live[k] < 5.0,
            "{label} joint {k}: live {live:.2?} vs whole {whole:.2?}"
        );
    }
}

#[test]
fn calibrated_on_the_protocol_alone_the_shared_sessions_fuse_as_well() {
    // Measured: walk live 2.20, 1.17, 1.89, 2.23 (mean 1.87) vs whole
    // calibration 1.46, 1.19, 3.18, 2.28 (2.03); kick 1.42, 3.55, 1.70,
    // 1.85 (2.13) vs 1.99, 3.17, 1.28, 1.44 (1.97). Without the
    // manifest's windows (plank, stand and jumps detected in the prefix)
    // walk 1.87, kick 2.31.
    for name in ["walk_cmu131_01", "kick_cmu11_01"] {
        let Some(dir) = shared_session_dir(name) else {
            return;
        };
        let session = read_session(&dir).expect("read session");
        let figures = check_stream(name, &session, session.manifest.clone());
        assert_close(name, figures, 0.3);
        let label = format!("{name}, windows detected");
        let figures = check_stream(&label, &session, without_windows(&session.manifest));
        assert_close(&label, figures, 0.5);
    }
}

#[test]
fn calibrated_on_the_protocol_alone_a_simulated_session_fuses_as_well() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "walk", 7, 12.0, 4.0);
    let session = read_session(&dir).expect("read session");
    let figures = check_stream("simulated", &session, session.manifest.clone());
    assert_close("simulated", figures, 0.5);
}

#[test]
fn skelfuse_send_streams_a_session_into_skelfuse_live_which_records_and_fuses_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 3, 6.0, 3.0);
    let recorded = tmp.path().join("recorded");
    let live_out = tmp.path().join("live");
    // An earlier run's complete set in --out, with files this run does not
    // write, and a temporary file a killed run left.
    let mut earlier = OutputSet::begin(&live_out).expect("an earlier set");
    for name in ["angles.csv", "report.json", "kinect_skeleton.csv"] {
        std::fs::write(earlier.file(name), "an earlier run's").expect("write");
    }
    earlier
        .finish(&RunInfo {
            input: dir.clone(),
            options: serde_json::Value::Null,
        })
        .expect("sealed");
    std::fs::write(live_out.join(".skelfuse-k1LLed.part"), "half").expect("write");
    let (mut live, addresses, out) = start_live_with(
        &dir.join("session.toml"),
        &recorded,
        &["--out".as_ref(), live_out.as_os_str()],
    );
    let address = addresses.stream;
    let send = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["send"])
        .arg(&dir)
        .args(["--to", &address, "--speed", "0", "--token-file"])
        .arg(&addresses.token_file)
        .output()
        .expect("run skelfuse send");
    assert!(
        send.status.success(),
        "send: {}",
        String::from_utf8_lossy(&send.stderr)
    );
    let status = live.0.wait().expect("live ends with the stream");
    let rest: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    let mut stderr = String::new();
    if let Some(mut e) = live.0.stderr.take() {
        std::io::Read::read_to_string(&mut e, &mut stderr).expect("stderr");
    }
    assert!(status.success(), "live: {stderr}\n{rest:?}");
    let text = rest.join("\n");
    assert!(text.contains("calibrated at"), "{text}");
    assert!(text.contains("fused"), "{text}");

    // The recording is the session: `fuse` gives the same angles from it.
    let original = read_session(&dir).expect("original");
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect, original.kinect);
    for (a, b) in copy.imus.iter().zip(&original.imus) {
        assert_eq!(a.series.samples, b.series.samples, "{}", a.name);
    }
    let options = FuseOptions::default();
    let fused_copy = fuse(&copy, &options, &mut |_| {}).expect("fuse the recording");
    let fused_original = fuse(&original, &options, &mut |_| {}).expect("fuse the original");
    // Bit for bit (NaN, an unknown angle, included).
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(
        bits(&fused_copy.angles.time_s),
        bits(&fused_original.angles.time_s)
    );
    assert_eq!(
        fused_copy.angles.columns.len(),
        fused_original.angles.columns.len()
    );
    for ((name, a), (_, b)) in fused_copy
        .angles
        .columns
        .iter()
        .zip(&fused_original.angles.columns)
    {
        assert!(bits(a) == bits(b), "{name} differs");
    }

    // What was fused live is what a live session fed the lines `send`
    // sends gives, value for value; and `eval` scores it.
    let mark_s = original.manifest.sync.window().expect("window").end_s + 3.0;
    let calibration = skelfuse::pipeline::calibrate(&original, &options).expect("calibrate");
    let messages = recorded_messages(&original, &calibration, Some(mark_s))
        .map(|(_, m)| m)
        .collect();
    let streamed = stream(original.manifest.clone(), messages);
    let want = skelfuse::pipeline::angle_table(
        streamed.frames.iter().map(|f| f.time_s).collect(),
        &streamed.frames.iter().map(|f| f.angles).collect::<Vec<_>>(),
    );
    let got = skelfuse::results::angles_csv::read_angles_csv(&live_out.join("angles.csv"))
        .expect("live angles.csv");
    assert_eq!(got.time_s, want.time_s);
    assert_eq!(got.columns.len(), want.columns.len());
    for ((name, a), (_, b)) in got.columns.iter().zip(&want.columns) {
        let same = a
            .iter()
            .zip(b)
            .all(|(x, y)| x == y || (x.is_nan() && y.is_nan()));
        assert!(same, "{name}");
    }
    assert!(live_out.join("skeleton.csv").is_file());
    // One set: this run's files, its manifest, nothing of the earlier run.
    let set = check_output_set(&live_out).expect("a complete set");
    let names: Vec<&str> = set.files.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["angles.csv", "skeleton.csv"]);
    let mut present: Vec<String> = std::fs::read_dir(&live_out)
        .expect("list")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .collect();
    present.sort();
    assert_eq!(present, ["angles.csv", "manifest.json", "skeleton.csv"]);
    let eval = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("eval")
        .arg(live_out.join("angles.csv"))
        .arg(dir.join("reference.csv"))
        .args(["--from", &fused_original.motion_s.0.to_string()])
        .output()
        .expect("run eval");
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let printed = String::from_utf8_lossy(&eval.stdout);
    assert!(printed.contains("right_knee_flexion_deg"), "{printed}");

    // A second recording into the same folder is refused before listening.
    let again = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["live", "--manifest"])
        .arg(dir.join("session.toml"))
        .args(["--listen", "127.0.0.1:0", "--port", "0", "--record"])
        .arg(&recorded)
        .output()
        .expect("run skelfuse live");
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("already holds a session"), "{err}");
}

#[test]
fn bad_lines_are_named_and_skipped_and_an_uncalibrated_stream_is_an_error() {
    use std::io::Write;
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = live_support::two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (mut live, addresses, out) = start_live(&manifest, &recorded);
    let mut stream = addresses.connect();
    stream
        .write_all(
            b"imu,RS,1,0,0,9.8,0,abc,0\n\
              imu,XX,1,0,0,9.8,0,0,0\n\
              imu,RS,1,0,0,9.8,0,0,0\n\
              imu,RS,1,0,0,9.8,0,0,0\n\
              \xff\xfe\n\
              # a comment\n\
              mark,calibrate\n",
        )
        .expect("send");
    drop(stream);
    let status = live.0.wait().expect("live ends with the stream");
    let text: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    let mut stderr = String::new();
    if let Some(mut e) = live.0.stderr.take() {
        std::io::Read::read_to_string(&mut e, &mut stderr).expect("stderr");
    }
    assert!(!status.success(), "{text:?}");
    for expected in [
        "stream line 2: field RS gyr_y: \"abc\" is not a number",
        "stream line 3: unknown sensor \"XX\"",
        "stream line 5: RS: time 1 s does not come after its latest, 1 s: dropped",
        "stream line 6: not UTF-8 text",
        "what came, but nothing came from T, kinect",
        "the stream ended before a calibration",
    ] {
        assert!(stderr.contains(expected), "{expected:?} not in {stderr}");
    }
    let text = text.join("\n");
    assert!(
        text.contains("calibration failed: no samples yet from T; still recording"),
        "{text}"
    );
    assert!(
        text.contains(
            "ended after 7 lines from 1 connection(s); fused 0 instants; 2 bad lines, 2 samples refused"
        ),
        "{text}"
    );
    // What came is kept: RS's one sample (the second came at the same time).
    let rows = std::fs::read_to_string(recorded.join("imu/RS.csv")).expect("RS kept");
    assert_eq!(rows.lines().count(), 2, "{rows}");
}

/// The viewer's status events, as they come, from a thread reading
/// `/frames`.
fn status_events(viewer: &str) -> std::sync::mpsc::Receiver<String> {
    use std::io::Write;
    let (tx, rx) = std::sync::mpsc::channel();
    let mut http = std::net::TcpStream::connect(viewer).expect("connect to the viewer");
    write!(http, "GET /frames HTTP/1.1\r\nHost: localhost\r\n\r\n").expect("request");
    std::thread::spawn(move || {
        let mut status = false;
        for line in BufReader::new(http).lines() {
            let Ok(line) = line else { return };
            if line == "event: status" {
                status = true;
            } else if let Some(data) = line.strip_prefix("data: ") {
                if status {
                    let text: String = serde_json::from_str(data).expect("a JSON string");
                    if tx.send(text).is_err() {
                        return;
                    }
                }
                status = false;
            }
        }
    });
    rx
}

#[test]
fn the_viewer_s_calibrate_button_calibrates_the_live_session() {
    use std::io::Write;
    use std::time::Duration;
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 2, 5.0, 3.0);
    let session = read_session(&dir).expect("read session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let mark_s = session.manifest.sync.window().expect("jump window").end_s + 3.0;
    let lines: Vec<(f64, String)> = recorded_messages(&session, &output.calibration, None)
        .map(|(t, message)| {
            let mut line = String::new();
            push_line(&mut line, &message);
            (t, line)
        })
        .collect();

    let recorded = tmp.path().join("recorded");
    let (mut live, addresses, out) = start_live(&dir.join("session.toml"), &recorded);
    let statuses = status_events(&addresses.viewer);
    let mut stream = addresses.connect();
    let (before, after): (Vec<_>, Vec<_>) = lines.iter().partition(|(t, _)| *t <= mark_s);
    for (_, line) in &before {
        stream.write_all(line.as_bytes()).expect("send");
    }
    stream.flush().expect("flush");
    // Wait until live has taken the prefix: its status says how far.
    let clock_at_mark = output.calibration.sensors[output.calibration.clock_sensor]
        .clock
        .to_own(mark_s);
    let mut seen = Vec::new();
    loop {
        let text = statuses
            .recv_timeout(Duration::from_secs(30))
            .unwrap_or_else(|_| panic!("no status reached {mark_s} s: {seen:?}"));
        let at: Option<f64> = text
            .strip_prefix("recording, ")
            .and_then(|r| r.split(' ').next())
            .and_then(|v| v.parse().ok());
        seen.push(text);
        if at.is_some_and(|t| t >= clock_at_mark - 1.0) {
            break;
        }
    }
    let mut http = std::net::TcpStream::connect(&addresses.viewer).expect("viewer");
    write!(
        http,
        "POST /mark/calibrate HTTP/1.1\r\nHost: localhost\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
    )
    .expect("post");
    let mut reply = String::new();
    std::io::Read::read_to_string(&mut http, &mut reply).expect("reply");
    assert!(reply.starts_with("HTTP/1.1 204"), "{reply}");
    for (_, line) in &after {
        stream.write_all(line.as_bytes()).expect("send");
    }
    drop(stream);
    let calibrated = loop {
        let text = statuses
            .recv_timeout(Duration::from_secs(30))
            .expect("a status after the mark");
        if text.starts_with("calibrated at") || text.starts_with("calibration failed") {
            break text;
        }
    };
    assert!(calibrated.starts_with("calibrated at"), "{calibrated}");
    let status = live.0.wait().expect("live ends with the stream");
    let text: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    assert!(status.success(), "{text:?}");
    assert!(
        text.iter().any(|l| l.starts_with("calibrated at")),
        "{text:?}"
    );
    assert!(read_session(&recorded).is_ok(), "recorded");
}

#[test]
fn two_bridges_one_for_the_sensors_one_for_the_camera_make_one_session() {
    use std::io::Write;
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 4, 5.0, 3.0);
    let session = read_session(&dir).expect("read session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let mark_s = session.manifest.sync.window().expect("jump window").end_s + 3.0;
    let (mut imu, mut camera) = (String::new(), String::new());
    for (_, message) in recorded_messages(&session, &output.calibration, Some(mark_s)) {
        // The mark goes with the sensors' lines.
        let link = match message {
            Message::Kinect(_) => &mut camera,
            _ => &mut imu,
        };
        push_line(link, &message);
    }
    let recorded = tmp.path().join("recorded");
    let (mut live, addresses, out) = start_live(&dir.join("session.toml"), &recorded);
    // The camera's bridge sends all it has, then the sensors' (with the
    // mark long after the last frame): both open until the end.
    let mut camera_link = addresses.connect();
    let mut imu_link = addresses.connect();
    camera_link
        .write_all(camera.as_bytes())
        .expect("send frames");
    imu_link.write_all(imu.as_bytes()).expect("send samples");
    drop(imu_link);
    drop(camera_link);
    let status = live.0.wait().expect("live ends when both have closed");
    let text: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    assert!(status.success(), "{text:?}");
    let text = text.join("\n");
    assert!(text.contains("calibrated at"), "{text}");
    assert!(text.contains("from 2 connection(s)"), "{text}");
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect, session.kinect);
    for (a, b) in copy.imus.iter().zip(&session.imus) {
        assert_eq!(a.series.samples, b.series.samples, "{}", a.name);
    }
}

/// Unix: the interrupt is sent with kill(1).
#[cfg(unix)]
#[test]
fn ctrl_c_ends_the_session_and_keeps_the_recording() {
    use std::io::Write;
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 5, 4.0, 3.0);
    let session = read_session(&dir).expect("read session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    // Up to 2 s after the jumps, then the mark, last: once live says it
    // has calibrated, it has taken every line.
    let mark_s = session.manifest.sync.window().expect("jump window").end_s + 2.0;
    let mut text = String::new();
    let mut sent = 0usize;
    for (_, message) in
        recorded_messages(&session, &output.calibration, None).take_while(|(t, _)| *t <= mark_s)
    {
        push_line(&mut text, &message);
        sent += 1;
    }
    push_line(&mut text, &Message::Mark(Mark::Calibrate));
    let recorded = tmp.path().join("recorded");
    let (mut live, addresses, mut out) = start_live(&dir.join("session.toml"), &recorded);
    let mut link = addresses.connect();
    link.write_all(text.as_bytes()).expect("send");
    link.flush().expect("flush");
    // The stream stays open: wait until it is fused, then Ctrl-C.
    loop {
        let mut line = String::new();
        assert!(out.read_line(&mut line).expect("stdout") > 0, "live ended");
        if line.starts_with("calibrated at") {
            break;
        }
    }
    let interrupted = Command::new("kill")
        .args(["-INT", &live.0.id().to_string()])
        .status()
        .expect("run kill");
    assert!(interrupted.success());
    let status = live.0.wait().expect("live ends on Ctrl-C");
    let rest: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    assert!(status.success(), "{rest:?}");
    assert!(
        rest.iter().any(|l| l.contains("stopped (Ctrl-C)")),
        "{rest:?}"
    );
    drop(link);
    let copy = read_session(&recorded).expect("the recording is a session");
    let samples: usize = copy.imus.iter().map(|r| r.series.samples.len()).sum();
    assert_eq!(
        samples + copy.kinect.len(),
        sent,
        "every line sent is recorded"
    );
}
