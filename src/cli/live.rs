//! `skelfuse live`: a session streamed in over TCP (`live::protocol`),
//! recorded, calibrated on the protocol's prefix and fused as it comes,
//! the skeleton shown in the browser; `skelfuse send` is a device bridge
//! that streams a recorded session into it.

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::formats::angles_csv::write_angles_csv;
use skelfuse::formats::session_writer::write_session;
use skelfuse::formats::skeleton_csv::write_skeleton_csv;
use skelfuse::fusion::step::InstantAngles;
use skelfuse::live::engine::FusedFrame;
use skelfuse::live::ingest::{Event, LiveSession};
use skelfuse::live::protocol::{parse_line, Mark, Message};
use skelfuse::live::server::LiveFeed;
use skelfuse::live::{RateLimit, ViewFrame, ViewLayout};
use skelfuse::pipeline::{angle_table, FuseOptions};
use skelfuse::session::{read_manifest, MANIFEST_FILE, REFERENCE_COLUMNS};
use skelfuse::skeleton::Pose;

/// Receive one session's stream, fuse it live and show it: send lines of
/// `imu,NAME,<IMU CSV row>`, `kinect,<kinect.csv row>` and, after the
/// jumps, `mark,calibrate` or press the viewer's Calibrate button (see the
/// README's "Live streaming"). Several bridges may connect (say, one for
/// the sensors and one for the camera); the session ends when every
/// connection that came has closed.
#[derive(ClapArgs)]
pub struct Args {
    /// The session's session.toml: its sensors, plank_to_kinect and stand
    /// pose. Windows are optional (found in the stream when absent).
    #[arg(long)]
    manifest: PathBuf,
    /// Address the stream is accepted on (port 0: any free one).
    #[arg(long, default_value = "127.0.0.1:9000")]
    listen: String,
    /// Viewer port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Write the stream as a session folder here when it ends (for `fuse`).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Also write what was fused live here when the stream ends:
    /// angles.csv and skeleton.csv in `fuse`'s layout (for `skelfuse eval`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Calibrate when the clock sensor reaches this time (its own clock,
    /// s), if no `mark,calibrate` came before.
    #[arg(long)]
    calibrate_at: Option<f64>,
    /// Frames sent to the viewer per second, at most.
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
}

/// Bad lines and refused samples are reported one by one up to this many;
/// past it, only counted (a broken bridge would flood the terminal).
const REPORTED: usize = 10;

pub fn run(args: Args) -> Result<()> {
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        bail!("--rate-hz must be > 0, got {}", args.rate_hz);
    }
    let manifest = read_manifest(&args.manifest)?;
    if let Some(dir) = &args.record {
        if dir.join(MANIFEST_FILE).exists() {
            bail!(
                "{} already holds a session: record into a new folder",
                dir.display()
            );
        }
    }
    let listener =
        TcpListener::bind(&args.listen).with_context(|| format!("listening on {}", args.listen))?;
    println!("stream: listening on {}", listener.local_addr()?);
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let (feed, marks) = LiveFeed::new(layout).with_marks(&Mark::ALL);
    let feed = Arc::new(feed);
    let server = super::view::bind(args.port)?;
    let served = Arc::clone(&feed);
    std::thread::spawn(move || server.serve_live(served));

    let (tx, inputs) = channel();
    // Ctrl-C ends the session as a closed stream would: the recording and
    // the outputs are still written (the viewer says to stop that way).
    let stop = tx.clone();
    ctrlc::set_handler(move || {
        let _ = stop.send(Input::Stop);
    })
    .context("setting the Ctrl-C handler")?;
    receive(listener, marks, tx);
    let dir = args.record.clone().unwrap_or_else(|| PathBuf::from("live"));
    let mut live = LiveSession::new(manifest, &dir, FuseOptions::default());
    if let Some(at) = args.calibrate_at {
        live = live.calibrate_at(at);
    }
    let mut counts = Counts::default();
    let mut said_at = f64::NEG_INFINITY;
    let mut limit = RateLimit::new(args.rate_hz);
    // Kept only when they are to be written (an hour at 256 Hz is ~0.5 GB).
    let mut kept: Vec<FusedFrame> = Vec::new();
    let keep = args.out.is_some();
    let mut publish = |frames: Vec<FusedFrame>, counts: &mut Counts| {
        counts.fused += frames.len();
        if keep {
            kept.extend_from_slice(&frames);
        }
        for frame in frames {
            if limit.admit(frame.time_s) {
                feed.publish(&ViewFrame::new(
                    frame.time_s,
                    &frame.pose,
                    &frame.angles.flexion_deg,
                ));
            }
        }
    };
    let (mut open, mut seen) = (0usize, 0usize);
    for input in inputs {
        let (peer, k, bytes) = match input {
            Input::Connected(peer) => {
                (open, seen) = (open + 1, seen + 1);
                println!("stream: {peer} connected");
                if seen == 1 {
                    feed.status(
                        "recording: calibrate once the plank, the stand and the jumps are done",
                    );
                }
                continue;
            }
            Input::Closed(peer, why) => {
                match why {
                    // What came is kept: the recording is written below.
                    Some(e) => eprintln!("stream: {peer}: connection lost: {e}"),
                    None => println!("stream: {peer} closed"),
                }
                open -= 1;
                if open == 0 {
                    break;
                }
                continue;
            }
            Input::Mark(mark) => {
                if let Ok(Some(event)) = live.push(Message::Mark(mark)) {
                    report(&event, &feed);
                }
                publish(live.take_frames(), &mut counts);
                continue;
            }
            Input::Stop => {
                println!("stream: stopped (Ctrl-C); writing what came");
                break;
            }
            Input::Line { peer, line, bytes } => (peer, line, bytes),
        };
        counts.lines += 1;
        let Ok(line) = std::str::from_utf8(&bytes) else {
            counts.report_bad(&format!("{peer}: stream line {k}: not UTF-8 text"));
            continue;
        };
        let message = match parse_line(line, k) {
            Ok(Some(message)) => message,
            Ok(None) => continue,
            Err(e) => {
                counts.report_bad(&format!("{peer}: {e}"));
                continue;
            }
        };
        match live.push(message) {
            Ok(Some(event)) => report(&event, &feed),
            Ok(None) => {}
            Err(e) => counts.report_refused(&format!("{peer}: stream line {k}: {e}")),
        }
        if live.calibration().is_none() {
            say_recording(&live, &feed, &mut said_at);
        }
        publish(live.take_frames(), &mut counts);
    }
    publish(live.finish(), &mut counts);
    feed.status("the stream has ended");
    feed.close();
    println!(
        "stream: ended after {} lines from {seen} connection(s); fused {} instants; {} bad lines, {} samples refused",
        counts.lines, counts.fused, counts.bad, counts.refused
    );
    // The recording first: a failing --out must not cost it.
    let recorded = match &args.record {
        Some(dir) => record(&live, dir),
        None => Ok(()),
    };
    if let Some(out) = &args.out {
        if let Err(e) = write_fused(&kept, out) {
            if let Err(r) = &recorded {
                eprintln!("error: {r:#}");
            }
            return Err(e);
        }
    }
    if live.calibration().is_none() {
        // Both failures are the user's to know.
        if let Err(e) = &recorded {
            eprintln!("error: {e:#}");
        }
        bail!("the stream ended before a calibration: send mark,calibrate after the jumps, or give --calibrate-at");
    }
    recorded
}

/// What the session's loop is handed, in the order it happened.
enum Input {
    Connected(SocketAddr),
    Line {
        peer: SocketAddr,
        line: u64,
        bytes: Vec<u8>,
    },
    /// `Some`: the connection broke rather than closed.
    Closed(SocketAddr, Option<std::io::Error>),
    Mark(Mark),
    /// Ctrl-C.
    Stop,
}

/// Every connection's lines (one reader thread each: a device bridge a
/// connection, say) and the page's marks, merged into `tx`; a connection's
/// `Connected` comes before its lines.
fn receive(listener: TcpListener, marks: Receiver<Mark>, tx: Sender<Input>) {
    let to_marks = tx.clone();
    std::thread::spawn(move || {
        for mark in marks {
            if to_marks.send(Input::Mark(mark)).is_err() {
                return;
            }
        }
    });
    std::thread::spawn(move || {
        for stream in listener.incoming() {
            let Ok(stream) = stream else { continue };
            let Ok(peer) = stream.peer_addr() else {
                continue;
            };
            if tx.send(Input::Connected(peer)).is_err() {
                return;
            }
            let tx = tx.clone();
            std::thread::spawn(move || read_lines(stream, peer, &tx));
        }
    });
}

fn read_lines(stream: TcpStream, peer: SocketAddr, tx: &Sender<Input>) {
    let mut reader = BufReader::new(stream);
    for line in 1u64.. {
        let mut bytes = Vec::with_capacity(128);
        match reader.read_until(b'\n', &mut bytes) {
            Ok(0) => break,
            Ok(_) => {
                if tx.send(Input::Line { peer, line, bytes }).is_err() {
                    return;
                }
            }
            Err(e) => {
                let _ = tx.send(Input::Closed(peer, Some(e)));
                return;
            }
        }
    }
    let _ = tx.send(Input::Closed(peer, None));
}

/// Prints what the session did and tells the viewers.
fn report(event: &Event, feed: &LiveFeed) {
    let text = match event {
        Event::Calibrated {
            at_s,
            reference_time_s,
        } => format!(
            "calibrated at {at_s:.2} s on the stream so far (reference stand at {reference_time_s:.2} s): fusing"
        ),
        Event::CalibrationFailed(why) => {
            format!("calibration failed: {why}; still recording (send mark,calibrate to try again)")
        }
    };
    println!("{text}");
    feed.status(&text);
}

/// Before the calibration, once a second of the stream: how far it is.
fn say_recording(live: &LiveSession, feed: &LiveFeed, said_at: &mut f64) {
    let Some(now) = live.clock_time_s() else {
        return;
    };
    if now - *said_at >= 1.0 {
        *said_at = now;
        feed.status(&format!(
            "recording, {now:.1} s on the clock sensor; not calibrated yet: calibrate once the plank, the stand and the jumps are done"
        ));
    }
}

#[derive(Default)]
struct Counts {
    lines: usize,
    fused: usize,
    bad: usize,
    refused: usize,
}

impl Counts {
    fn report_bad(&mut self, what: &str) {
        self.bad += 1;
        say_up_to(self.bad, what);
    }

    fn report_refused(&mut self, what: &str) {
        self.refused += 1;
        say_up_to(self.refused, what);
    }
}

fn say_up_to(count: usize, what: &str) {
    if count <= REPORTED {
        eprintln!("{what}");
    }
    if count == REPORTED {
        eprintln!("(further ones of this kind are only counted)");
    }
}

/// What was fused live, as `fuse` writes its angles and skeleton.
fn write_fused(frames: &[FusedFrame], out: &Path) -> Result<()> {
    if frames.is_empty() {
        println!("nothing fused: {} not written", out.display());
        return Ok(());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let times: Vec<f64> = frames.iter().map(|f| f.time_s).collect();
    let angles: Vec<InstantAngles> = frames.iter().map(|f| f.angles).collect();
    write_angles_csv(
        &out.join("angles.csv"),
        &angle_table(times.clone(), &angles),
    )?;
    let poses: Vec<Pose> = frames.iter().map(|f| f.pose).collect();
    write_skeleton_csv(&out.join("skeleton.csv"), &times, &poses)?;
    println!("live results: {} (angles.csv, skeleton.csv)", out.display());
    Ok(())
}

fn record(live: &LiveSession, dir: &Path) -> Result<()> {
    let silent = live.silent_streams();
    if !silent.is_empty() {
        bail!(
            "not recorded to {}: nothing came from {} (a session needs every stream its manifest declares)",
            dir.display(),
            silent.join(", ")
        );
    }
    let comments = ["Recorded live by skelfuse live".to_string()];
    write_session(dir, live.recording(), &comments)
        .with_context(|| format!("recording to {}", dir.display()))?;
    println!(
        "recorded: {} (skelfuse fuse it for the offline passes)",
        dir.display()
    );
    Ok(())
}
