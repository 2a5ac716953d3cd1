//! `skelfuse live` and `skelfuse view` against what a local program, a
//! broken bridge or a page in the browser may send them, over real
//! loopback sockets: a terabyte declared as a request body, a gigabyte
//! line and a million bad lines, a connection that says nothing, clients
//! without the run's token or with another bridge's sensor, an HTTP
//! request on the stream port, and a kill -9 in the middle of a recording.

mod live_support;
mod sim_support;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use live_support::{
    peak_rss_kb, simulated, start_live, start_live_with, two_sensor_manifest, wait_for_end, Child,
};
use skelfuse::live::protocol::{parse_line, push_line, recorded_messages, Message};
use skelfuse::pipeline::{calibrate, FuseOptions};
use skelfuse::session::read_session;

/// One request head; the whole answer (empty when the server closed).
fn http(addr: &str, head: &str) -> String {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(20)))
        .expect("timeout");
    s.write_all(head.as_bytes()).expect("request");
    let mut text = Vec::new();
    let _ = s.read_to_end(&mut text);
    String::from_utf8_lossy(&text).into_owned()
}

const TERABYTE_GET: &str =
    "GET / HTTP/1.1\r\nHost: localhost\r\nContent-Length: 1000000000000\r\n\r\n";
const TERABYTE_MARK: &str =
    "POST /mark/calibrate HTTP/1.1\r\nHost: localhost\r\nContent-Length: 1000000000000\r\n\r\n";

/// Lines both sensors and the camera of the two-sensor manifest take:
/// `n` instants from `t0` s on.
fn good_lines(t0: f64, n: usize) -> String {
    let mut text = String::new();
    for k in 0..n {
        let t = t0 + k as f64 * 0.01;
        text.push_str(&format!(
            "imu,T,{t},0,0,9.8,0,0,0\nimu,RS,{t},0,0,9.8,0,0,0\n"
        ));
        text.push_str(&format!("kinect,{t}{}\n", ",,,,0".repeat(15)));
    }
    text
}

#[test]
fn a_terabyte_declared_body_aborts_neither_view_nor_live() {
    let tmp = tempfile::tempdir().expect("temp dir");
    // `view`: a fused folder of 20 frames.
    let fused = tmp.path().join("fused");
    let times: Vec<f64> = (0..20).map(|k| k as f64 * 0.1).collect();
    let pose = skelfuse::skeleton::Pose::from_positions(
        [nalgebra::Vector3::new(0.0, 1.0, 2.0); skelfuse::skeleton::Joint::COUNT],
    );
    skelfuse::results::skeleton_csv::write_skeleton_csv(
        &fused.join("skeleton.csv"),
        &times,
        &vec![pose; times.len()],
    )
    .expect("skeleton.csv");
    let angles = skelfuse::eval::angles::AngleSeries {
        time_s: times.clone(),
        columns: skelfuse::session::REFERENCE_COLUMNS
            .iter()
            .map(|c| (c.to_string(), vec![10.0; times.len()]))
            .collect(),
    };
    skelfuse::results::angles_csv::write_angles_csv(&fused.join("angles.csv"), &angles)
        .expect("angles.csv");
    let mut view = Child(
        Command::new(env!("CARGO_BIN_EXE_skelfuse"))
            .arg("view")
            .arg(&fused)
            .args(["--port", "0"])
            .stdout(Stdio::piped())
            .spawn()
            .expect("start view"),
    );
    let mut first = String::new();
    BufReader::new(view.0.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("view says where");
    let viewer = first
        .trim()
        .strip_prefix("viewer: http://")
        .and_then(|r| r.split('/').next())
        .unwrap_or_else(|| panic!("{first:?}"))
        .to_string();
    for head in [TERABYTE_GET, TERABYTE_MARK] {
        let reply = http(&viewer, head);
        assert!(reply.starts_with("HTTP/1.1 413"), "{reply}");
    }
    assert!(http(&viewer, "GET / HTTP/1.1\r\nHost: localhost\r\n\r\n").starts_with("HTTP/1.1 200"));
    assert!(
        view.0.try_wait().expect("wait").is_none(),
        "view still runs"
    );

    // `live`: still records the stream that follows.
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) = start_live(&manifest, &recorded);
    for head in [TERABYTE_GET, TERABYTE_MARK] {
        let reply = http(&addresses.viewer, head);
        assert!(reply.starts_with("HTTP/1.1 413"), "{reply}");
    }
    let evil = format!(
        "POST /mark/calibrate HTTP/1.1\r\nHost: {}\r\nOrigin: http://evil.example\r\nContent-Length: 0\r\n\r\n",
        addresses.viewer
    );
    assert!(http(&addresses.viewer, &evil).starts_with("HTTP/1.1 403"));
    // DNS rebinding: a page of the attacker's name, resolved to the
    // loopback, reaches the port with its own name as the Host.
    let port = addresses.viewer.rsplit(':').next().expect("a port");
    for head in [
        format!("GET /session.json HTTP/1.1\r\nHost: evil.example:{port}\r\n\r\n"),
        format!("POST /mark/calibrate HTTP/1.1\r\nHost: evil.example:{port}\r\nContent-Length: 0\r\n\r\n"),
    ] {
        let reply = http(&addresses.viewer, &head);
        assert!(reply.starts_with("HTTP/1.1 403"), "{head}: {reply}");
    }
    let mut link = addresses.connect();
    link.write_all(good_lines(1.0, 5).as_bytes()).expect("send");
    drop(link);
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    assert!(
        !ended.stdout.contains("calibration failed"),
        "the refused mark did not reach the session: {}",
        ended.stdout
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect.len(), 5);
    assert!(copy.imus.iter().all(|r| r.series.samples.len() == 5));
}

#[test]
fn a_gigabyte_line_and_a_million_bad_lines_leave_live_small() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) = start_live(&manifest, &recorded);
    let pid = live.0.id();
    let mut link = addresses.connect();
    let chunk = vec![b'7'; 1 << 20];
    for _ in 0..1024 {
        link.write_all(&chunk).expect("send the long line");
    }
    link.write_all(b"\n").expect("its end");
    let bad = "imu,RS,1,0,0,9.8,0,abc,0\n".repeat(1_000_000);
    link.write_all(bad.as_bytes()).expect("send bad lines");
    link.write_all(good_lines(2.0, 3).as_bytes())
        .expect("send good lines");
    link.flush().expect("flush");
    // Taken once the camera's last frame is recorded: then read the peak.
    let kinect = recorded.join("kinect.csv");
    let start = Instant::now();
    while std::fs::read_to_string(&kinect).map_or(0, |t| t.lines().count()) < 4 {
        assert!(start.elapsed() < Duration::from_secs(120), "not taken");
        std::thread::sleep(Duration::from_millis(100));
    }
    let peak_kb = peak_rss_kb(pid).expect("VmHWM");
    drop(link);
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    eprintln!("live's peak RSS: {} MB", peak_kb / 1024);
    assert!(peak_kb < 100 * 1024, "peak RSS {peak_kb} kB");
    assert!(
        ended.stderr.contains(
            "stream line 2: 1073741825 bytes, longer than --max-line-bytes 65536: skipped"
        ),
        "{}",
        ended.stderr
    );
    assert!(ended
        .stderr
        .contains("further ones of this kind are only counted"));
    assert!(ended.stderr.lines().count() < 30, "{}", ended.stderr);
    assert!(
        ended.stdout.contains(
            "ended after 1000010 lines from 1 connection(s); fused 0 instants; 1000001 bad lines"
        ),
        "{}",
        ended.stdout
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    assert!(copy.imus.iter().all(|r| r.series.samples.len() == 3));
}

#[test]
fn an_idle_connection_is_closed_and_the_session_ends() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) =
        start_live_with(&manifest, &recorded, &["--idle-s".as_ref(), "1".as_ref()]);
    // One that never says hello (refused first: it came first) and one
    // that goes silent: neither keeps the session open.
    let silent = TcpStream::connect(&addresses.stream).expect("connect");
    std::thread::sleep(Duration::from_millis(300));
    let mut link = addresses.connect();
    link.write_all(good_lines(1.0, 4).as_bytes()).expect("send");
    let ended = wait_for_end(live, out, Duration::from_secs(15));
    assert!(
        ended.stdout.contains("nothing for 1 s: closed"),
        "{}",
        ended.stdout
    );
    assert!(
        ended.stderr.contains("refused: no hello in time"),
        "{}",
        ended.stderr
    );
    drop((link, silent));
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect.len(), 4);
}

/// The answer to a connection's first line, to the end.
fn answer_to(stream: &str, first: &str) -> String {
    let mut s = TcpStream::connect(stream).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(20)))
        .expect("timeout");
    s.write_all(first.as_bytes()).expect("send");
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    text
}

#[test]
fn only_the_token_s_holders_stream_and_a_sensor_is_its_first_connection_s() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) = start_live(&manifest, &recorded);
    let stream = &addresses.stream;
    let no_hello = answer_to(stream, "imu,RS,1000,0,0,9.8,0,0,0\n");
    assert!(
        no_hello.starts_with("error,the first line must be hello,TOKEN"),
        "{no_hello}"
    );
    let wrong = answer_to(stream, "hello,0123456789abcdef0123456789abcdef\n");
    assert_eq!(wrong, "error,hello with a wrong token\n");
    // A browser (or a page's fetch) on the stream port.
    let browser = answer_to(
        stream,
        "POST /mark/calibrate HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: 0\r\n\r\n",
    );
    assert!(browser.starts_with("HTTP/1.1 400 Bad Request"), "{browser}");
    assert!(browser.contains("not a browser"), "{browser}");

    // The real bridge owns T, RS and the camera once it sent them; a
    // second client's RS far in the future is refused, so the real
    // bridge's next samples are still taken.
    let mut bridge = addresses.connect();
    bridge
        .write_all(good_lines(1.0, 2).as_bytes())
        .expect("send");
    bridge.flush().expect("flush");
    std::thread::sleep(Duration::from_millis(300));
    let mut intruder = addresses.connect();
    intruder
        .write_all(b"imu,RS,1000,0,0,9.8,0,0,0\nkinect,1000,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0,,,,0\n")
        .expect("send");
    intruder.flush().expect("flush");
    std::thread::sleep(Duration::from_millis(300));
    bridge
        .write_all(good_lines(1.5, 2).as_bytes())
        .expect("send");
    drop((bridge, intruder));
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    assert!(
        ended
            .stderr
            .contains("stream line 2: sensor RS comes from 127.0.0.1:"),
        "{}",
        ended.stderr
    );
    assert!(
        ended
            .stderr
            .contains("stream line 3: the camera comes from"),
        "{}",
        ended.stderr
    );
    assert!(
        ended.stderr.contains("refused: an HTTP request"),
        "{}",
        ended.stderr
    );
    assert!(
        ended.stdout.contains(
            "0 samples refused; 2 lines for a stream another connection owns refused; 3 connections refused"
        ),
        "{}",
        ended.stdout
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    for recording in &copy.imus {
        let times: Vec<f64> = recording.series.samples.iter().map(|s| s.time_s).collect();
        assert_eq!(times, [1.0, 1.01, 1.5, 1.51], "{}", recording.name);
    }
    assert_eq!(copy.kinect.len(), 4);
}

/// What one stream (a sensor's name, or `kinect`) was sent: its rows, as
/// the recording's file holds them, each with when it was written.
fn stream_key(message: &Message) -> Option<String> {
    match message {
        Message::Imu { sensor, .. } => Some(sensor.clone()),
        Message::Kinect(_) => Some("kinect".into()),
        Message::Mark(_) => None,
    }
}

#[test]
fn killed_outright_live_leaves_the_recording_up_to_a_second_before() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 6, 8.0, 4.0);
    let session = read_session(&dir).expect("read session");
    let recorded = tmp.path().join("recorded");
    let (mut live, addresses, _out) = start_live(&dir.join("session.toml"), &recorded);

    // `send` with a wrong token is told so.
    let wrong = tmp.path().join("wrong.token");
    std::fs::write(&wrong, "0123456789abcdef0123456789abcdef\n").expect("write");
    let refused = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("send")
        .arg(&dir)
        .args(["--to", &addresses.stream, "--token-file"])
        .arg(&wrong)
        .output()
        .expect("run send");
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("refused the connection: hello with a wrong token"),
        "{err}"
    );
    // Without --token-file, SKELFUSE_TOKEN is the token sent.
    let refused = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("send")
        .arg(&dir)
        .args(["--to", &addresses.stream])
        .env("SKELFUSE_TOKEN", "0123456789abcdef0123456789abcdef")
        .output()
        .expect("run send");
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains("refused the connection: hello with a wrong token"),
        "{err}"
    );

    // The lines `send` sends, at 8 times the recorded pace (44 s of
    // session, the camera from its 13th s on); killed after 3.5 s.
    let calibration = calibrate(&session, &FuseOptions::default()).expect("calibrate");
    let mark_s = session.manifest.sync.window().expect("window").end_s + 3.0;
    let messages: Vec<(f64, Message)> =
        recorded_messages(&session, &calibration, Some(mark_s)).collect();
    let first_frame_s = messages
        .iter()
        .find(|(_, m)| matches!(m, Message::Kinect(_)))
        .map(|(t, _)| *t)
        .expect("frames");
    assert!(
        first_frame_s - messages[0].0 < 16.0,
        "frames before the kill"
    );
    let mut link = addresses.connect();
    let sender = std::thread::spawn(move || {
        let pace = skelfuse::live::Pace::start(messages[0].0, 8.0);
        let mut sent: Vec<(Instant, Message)> = Vec::new();
        let mut line = String::new();
        for (time_s, message) in messages {
            pace.wait_for(time_s);
            line.clear();
            push_line(&mut line, &message);
            if link.write_all(line.as_bytes()).is_err() {
                break;
            }
            sent.push((Instant::now(), message));
        }
        sent
    });
    std::thread::sleep(Duration::from_millis(3500));
    live.0.kill().expect("kill -9");
    let killed_at = Instant::now();
    live.0.wait().expect("reaped");
    let sent = sender.join().expect("the sender");

    let copy = read_session(&recorded).expect("the folder reads as a session");
    let mut checked = 0;
    for key in copy
        .imus
        .iter()
        .map(|r| r.name.clone())
        .chain(["kinect".to_string()])
    {
        let of_stream: Vec<&(Instant, Message)> = sent
            .iter()
            .filter(|(_, m)| stream_key(m).as_deref() == Some(key.as_str()))
            .collect();
        // What is recorded is what was sent, in order, each value as
        // written (the line read back is the message).
        let recorded: Vec<Message> = match copy.imus.iter().find(|r| r.name == key) {
            Some(r) => r
                .series
                .with_mag()
                .map(|(s, mag)| Message::Imu {
                    sensor: key.clone(),
                    sample: *s,
                    has_mag: r.series.has_mag(),
                    mag,
                })
                .collect(),
            None => copy
                .kinect
                .iter()
                .map(|f| Message::Kinect(Box::new(f.clone())))
                .collect(),
        };
        assert!(recorded.len() <= of_stream.len(), "{key}");
        for (k, (got, (_, message))) in recorded.iter().zip(&of_stream).enumerate() {
            let mut line = String::new();
            push_line(&mut line, message);
            let read = parse_line(&line, 1).expect("a line it wrote");
            assert_eq!(Some(got), read.as_ref(), "{key} row {k}");
        }
        let times = recorded;
        let second_before = of_stream
            .iter()
            .filter(|(at, _)| killed_at.duration_since(*at) > Duration::from_millis(1500))
            .count();
        let unrecorded = of_stream[times.len()..]
            .first()
            .map_or(0.0, |(at, _)| killed_at.duration_since(*at).as_secs_f64());
        eprintln!(
            "{key}: {} of {} sent recorded; the first one missing was sent {unrecorded:.2} s before the kill",
            times.len(),
            of_stream.len()
        );
        assert!(
            times.len() >= second_before && second_before > 0,
            "{key}: {} recorded, {second_before} sent 1.5 s before the kill",
            times.len()
        );
        checked += 1;
    }
    assert_eq!(checked, session.imus.len() + 1);
}

#[test]
fn without_authentication_a_bridge_streams_without_a_hello() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) = start_live_with(&manifest, &recorded, &["--no-auth".as_ref()]);
    assert!(answer_to(&addresses.stream, "GET / HTTP/1.1\r\n").starts_with("HTTP/1.1 400"));
    let mut link = addresses.connect();
    link.write_all(good_lines(1.0, 3).as_bytes()).expect("send");
    drop(link);
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    assert!(
        ended.stdout.contains("from 1 connection(s)"),
        "{}",
        ended.stdout
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect.len(), 3);
}

/// Whether the server closed `s` (its refusal, if any, then the end of
/// the stream, or a reset), waiting up to `wait` for each read.
fn closed_by_server(s: &mut TcpStream, wait: Duration) -> bool {
    s.set_read_timeout(Some(wait)).expect("timeout");
    let mut buffer = [0u8; 256];
    loop {
        match s.read(&mut buffer) {
            Ok(0) => return true,
            Ok(_) => continue,
            Err(e) => {
                return !matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                )
            }
        }
    }
}

#[test]
fn a_hello_trickled_a_byte_at_a_time_does_not_hold_a_place() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    // One place: a client that never finishes its hello would keep the
    // bridge out for good, each byte well within the idle time.
    let (live, addresses, out) = start_live_with(
        &manifest,
        &recorded,
        &[
            "--idle-s".as_ref(),
            "1".as_ref(),
            "--max-connections".as_ref(),
            "1".as_ref(),
        ],
    );
    let mut trickle = TcpStream::connect(&addresses.stream).expect("connect");
    let start = Instant::now();
    let mut closed_after = None;
    for byte in b"hello,".iter().cycle().take(30) {
        if trickle.write_all(&[*byte]).is_err()
            || closed_by_server(&mut trickle, Duration::from_millis(200))
        {
            closed_after = Some(start.elapsed());
            break;
        }
    }
    let closed_after = closed_after.expect("the trickling client was never closed (6 s)");
    assert!(
        closed_after < Duration::from_millis(2500),
        "closed after {closed_after:?}"
    );
    // Its place is free again: the bridge is taken (connect asserts `ok`).
    std::thread::sleep(Duration::from_millis(200));
    let mut link = addresses.connect();
    link.write_all(good_lines(1.0, 2).as_bytes()).expect("send");
    drop(link);
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    assert!(
        ended
            .stderr
            .contains("refused: no hello in time (its first line must come whole within 1 s)"),
        "{}",
        ended.stderr
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect.len(), 2);
}

#[test]
fn a_connection_past_the_cap_is_refused_and_the_others_stream_on() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let manifest = two_sensor_manifest(tmp.path());
    let recorded = tmp.path().join("recorded");
    let (live, addresses, out) = start_live_with(
        &manifest,
        &recorded,
        &["--max-connections".as_ref(), "2".as_ref()],
    );
    let mut sensors = addresses.connect();
    let mut camera = addresses.connect();
    let third = answer_to(&addresses.stream, &format!("hello,{}\n", addresses.token));
    assert_eq!(third, "error,more than 2 connections at once\n");
    let mut imu = String::new();
    let mut kinect = String::new();
    for line in good_lines(1.0, 3).lines() {
        let to = if line.starts_with("kinect") {
            &mut kinect
        } else {
            &mut imu
        };
        to.push_str(line);
        to.push('\n');
    }
    sensors.write_all(imu.as_bytes()).expect("send");
    camera.write_all(kinect.as_bytes()).expect("send");
    drop((sensors, camera));
    let ended = wait_for_end(live, out, Duration::from_secs(30));
    assert!(
        ended
            .stderr
            .contains("refused: more than 2 connections at once"),
        "{}",
        ended.stderr
    );
    assert!(
        ended.stdout.contains("from 2 connection(s)")
            && ended.stdout.contains("1 connections refused"),
        "{}",
        ended.stdout
    );
    let copy = read_session(&recorded).expect("the recording is a session");
    assert_eq!(copy.kinect.len(), 3);
    assert!(copy.imus.iter().all(|r| r.series.samples.len() == 3));
}

#[test]
fn a_request_head_trickled_a_byte_at_a_time_is_cut_off_at_its_deadline() {
    use skelfuse::live::server::{Limits, LiveFeed, ViewServer};
    use skelfuse::live::ViewLayout;
    let feed = std::sync::Arc::new(LiveFeed::new(ViewLayout::new(vec![])));
    let server = ViewServer::bind("127.0.0.1:0")
        .expect("bind")
        .with_limits(Limits {
            header_timeout: Duration::from_millis(800),
            ..Limits::default()
        });
    let addr = server.local_addr().expect("address");
    std::thread::spawn(move || server.serve_live(feed));
    // A byte every 100 ms: each read is quick, the head never ends.
    let mut s = TcpStream::connect(addr).expect("connect");
    let start = Instant::now();
    let head = b"GET / HTTP/1.1\r\nHost: localhost\r\nX-Slow: ";
    let mut closed_after = None;
    for byte in head.iter().chain(std::iter::repeat(&b'a')).take(60) {
        if s.write_all(&[*byte]).is_err() || closed_by_server(&mut s, Duration::from_millis(100)) {
            closed_after = Some(start.elapsed());
            break;
        }
    }
    let closed_after = closed_after.expect("the trickled head was never cut off (6 s)");
    assert!(
        closed_after < Duration::from_millis(2500),
        "cut off after {closed_after:?}"
    );
}
