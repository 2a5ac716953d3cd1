//! A soak of `skelfuse live`: ten bridges (nine sensors and the camera,
//! one connection each) stream a simulated session at ten times its pace,
//! the motion looped on (each loop's times shifted past the last) for as
//! long as the soak lasts. Live's memory must stay bounded (peak RSS,
//! /proc's VmHWM, ≤ 150 MB) and its recording must be what was sent, row
//! for row. `a_short_soak` runs 10 s in the suite; `the_ten_minute_soak`
//! (`cargo test --release --test live_soak -- --ignored`) 10 min.

mod live_support;
mod sim_support;

use std::hash::{DefaultHasher, Hasher};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use live_support::{peak_rss_kb, simulated, start_live, wait_for_end};
use skelfuse::live::protocol::{push_line, recorded_messages, Message};
use skelfuse::pipeline::{calibrate, FuseOptions};
use skelfuse::session::{read_session, Session, KINECT_FILE};

const SPEED: f64 = 10.0;

/// What a bridge sent: rows (as the recording's file holds them) and a
/// hash of them in order.
#[derive(Debug, Default, PartialEq)]
struct Sent {
    rows: u64,
    hash: u64,
}

/// A stream's messages, with their session times.
type Lines = Vec<(f64, Message)>;

/// The messages split by stream (the sensors in session order, then the
/// camera, which also carries the calibrate mark).
fn streams(session: &Session) -> Vec<(String, Lines)> {
    let calibration = calibrate(session, &FuseOptions::default()).expect("calibrate");
    let mark_s = session.manifest.sync.window().expect("window").end_s + 3.0;
    let mut by: Vec<(String, Lines)> = session
        .imus
        .iter()
        .map(|r| (r.name.clone(), Vec::new()))
        .chain([("kinect".to_string(), Vec::new())])
        .collect();
    for (t, message) in recorded_messages(session, &calibration, Some(mark_s)) {
        let k = match &message {
            Message::Imu { sensor, .. } => by.iter().position(|(n, _)| n == sensor),
            _ => Some(by.len() - 1),
        };
        by[k.expect("a stream")].1.push((t, message));
    }
    by
}

/// `message` `loops` periods later (its own time and the session's).
fn shifted(message: &Message, by_s: f64) -> Message {
    let mut m = message.clone();
    match &mut m {
        Message::Imu { sample, .. } => sample.time_s += by_s,
        Message::Kinect(frame) => frame.time_s += by_s,
        Message::Mark(_) => {}
    }
    m
}

/// The row part of a line: what the recording's file holds.
fn row(line: &str) -> &str {
    let line = line.trim_end_matches('\n');
    match line.strip_prefix("kinect,") {
        Some(rest) => rest,
        None => line
            .strip_prefix("imu,")
            .and_then(|r| r.split_once(','))
            .map_or(line, |(_, row)| row),
    }
}

/// One bridge: `lines` paced at SPEED from `start` (session time `t0`), then the motion from
/// `loop_from_s` over and over every `period_s`, until `wall` has passed;
/// the connection stays open (returned) so that live is measured still
/// running.
fn bridge(
    mut link: TcpStream,
    lines: Lines,
    loop_from_s: f64,
    period_s: f64,
    (start, t0): (Instant, f64),
    wall: Duration,
) -> (TcpStream, Sent) {
    let first_loop = lines
        .iter()
        .position(|(t, _)| *t >= loop_from_s)
        .expect("motion");
    let mut hasher = DefaultHasher::new();
    let mut sent = Sent::default();
    let mut text = String::with_capacity(1 << 16);
    let mut line = String::new();
    let end_s = t0 + wall.as_secs_f64() * SPEED;
    let mut next = (0usize, 0u32);
    loop {
        let now_s = t0 + start.elapsed().as_secs_f64() * SPEED;
        text.clear();
        loop {
            let (k, round) = next;
            let shift = f64::from(round) * period_s;
            let (t, message) = &lines[k];
            if t + shift > now_s.min(end_s) {
                break;
            }
            line.clear();
            if round == 0 {
                push_line(&mut line, message);
            } else {
                push_line(&mut line, &shifted(message, shift));
            }
            if !matches!(message, Message::Mark(_)) {
                hasher.write(row(&line).as_bytes());
                hasher.write_u8(b'\n');
                sent.rows += 1;
            }
            text.push_str(&line);
            next = if k + 1 < lines.len() {
                (k + 1, round)
            } else {
                (first_loop, round + 1)
            };
        }
        link.write_all(text.as_bytes())
            .expect("live takes the stream");
        if now_s >= end_s {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    sent.hash = hasher.finish();
    (link, sent)
}

/// The rows of a recorded file, counted and hashed as [`bridge`] does.
fn recorded(path: &std::path::Path) -> Sent {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut hasher = DefaultHasher::new();
    let mut rows = 0;
    for line in BufReader::new(file).lines().skip(1) {
        let line = line.expect("a row");
        hasher.write(line.as_bytes());
        hasher.write_u8(b'\n');
        rows += 1;
    }
    Sent {
        rows,
        hash: hasher.finish(),
    }
}

fn soak(wall: Duration) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = simulated(tmp.path(), "session", 11, 30.0, 4.0);
    let session = read_session(&dir).expect("read session");
    let streams = streams(&session);
    let last_s = streams
        .iter()
        .filter_map(|(_, l)| l.last().map(|(t, _)| *t))
        .fold(f64::NEG_INFINITY, f64::max);
    let t0 = streams
        .iter()
        .filter_map(|(_, l)| l.first().map(|(t, _)| *t))
        .fold(f64::INFINITY, f64::min);
    let loop_from_s = session.manifest.sync.window().expect("window").end_s + 5.0;
    // A loop starts a camera frame's step after the last one ended.
    let period_s = last_s - loop_from_s + 0.034;
    let record = tmp.path().join("recorded");
    let (live, addresses, out) = start_live(&dir.join("session.toml"), &record);
    let pid = live.0.id();
    let links: Vec<TcpStream> = streams.iter().map(|_| addresses.connect()).collect();
    let start = Instant::now();
    let bridges: Vec<_> = streams
        .into_iter()
        .zip(links)
        .map(|((name, lines), link)| {
            std::thread::spawn(move || {
                let (link, sent) = bridge(link, lines, loop_from_s, period_s, (start, t0), wall);
                (name, link, sent)
            })
        })
        .collect();
    // Sampled along the way, too: the peak so far.
    let mut peaks = Vec::new();
    while !bridges.iter().all(|b| b.is_finished()) {
        std::thread::sleep(Duration::from_millis(500));
        peaks.push(peak_rss_kb(pid).expect("VmHWM"));
    }
    let finished: Vec<_> = bridges
        .into_iter()
        .map(|b| b.join().expect("a bridge"))
        .collect();
    let took = start.elapsed();
    std::thread::sleep(Duration::from_millis(500));
    let peak_kb = peak_rss_kb(pid).expect("VmHWM");
    let total: u64 = finished.iter().map(|(_, _, s)| s.rows).sum();
    let ended = {
        let mut rest = Vec::new();
        for (name, link, sent) in finished {
            drop(link);
            rest.push((name, sent));
        }
        (wait_for_end(live, out, Duration::from_secs(120)), rest)
    };
    let (ended, sent) = ended;
    eprintln!(
        "soak: {total} rows in {:.1} s ({:.0} rows/s, {:.0} s of session); live's peak RSS {} MB (at 25%/50%/75%: {:?} MB)",
        took.as_secs_f64(),
        total as f64 / took.as_secs_f64(),
        took.as_secs_f64() * SPEED,
        peak_kb / 1024,
        [peaks.len() / 4, peaks.len() / 2, 3 * peaks.len() / 4]
            .map(|k| peaks.get(k).copied().unwrap_or(0) / 1024)
    );
    assert!(ended.success, "{}\n{}", ended.stdout, ended.stderr);
    assert!(ended.stdout.contains("calibrated at"), "{}", ended.stdout);
    assert!(
        ended
            .stdout
            .contains("0 bad lines, 0 samples refused; 0 lines"),
        "{}",
        ended.stdout
    );
    assert!(peak_kb <= 150 * 1024, "peak RSS {peak_kb} kB");
    for (name, sent) in sent {
        let file = match session.manifest.imu.sensors.get(&name) {
            Some(config) => record.join(&config.file),
            None => record.join(KINECT_FILE),
        };
        assert_eq!(
            recorded(&file),
            sent,
            "{name}: the recording is what was sent"
        );
    }
}

#[test]
fn a_short_soak() {
    soak(Duration::from_secs(10));
}

#[test]
#[ignore = "ten minutes: run with --ignored"]
fn the_ten_minute_soak() {
    soak(Duration::from_secs(600));
}
