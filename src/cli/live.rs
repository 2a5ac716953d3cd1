//! `skelfuse live`: a session streamed in over TCP (`live::protocol`),
//! recorded, calibrated on the protocol's prefix and fused as it comes,
//! the skeleton shown in the browser; `skelfuse send` is a device bridge
//! that streams a recorded session into it.

use std::collections::HashMap;
use std::io::{BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::fusion::step::InstantAngles;
use skelfuse::live::engine::FusedFrame;
use skelfuse::live::ingest::{Event, IngestError, LiveSession};
use skelfuse::live::link::{
    check_first_line, http_refusal, say_hello, Line, LineReader, Refusal, TimedStream, Token,
    ACCEPTED, REFUSED,
};
use skelfuse::live::protocol::{parse_line, Mark, Message};
use skelfuse::live::recorder::{Recorder, FLUSH_EVERY};
use skelfuse::live::server::LiveFeed;
use skelfuse::live::{RateLimit, ViewFrame, ViewLayout};
use skelfuse::pipeline::{angle_table, FuseOptions};
use skelfuse::results::angles_csv::write_angles_csv;
use skelfuse::results::output_set::{OutputSet, RunInfo};
use skelfuse::results::skeleton_csv::write_skeleton_csv;
use skelfuse::session::{read_manifest, MANIFEST_FILE, REFERENCE_COLUMNS};
use skelfuse::skeleton::Pose;

/// Receive one session's stream, fuse it live and show it: send lines of
/// `imu,NAME,<IMU CSV row>`, `kinect,<kinect.csv row>` and, after the
/// jumps, `mark,calibrate` or press the viewer's Calibrate button (see the
/// README's "Live streaming"). Every connection opens with `hello,TOKEN`,
/// the token printed at the start (and written to --token-file). Several
/// bridges may connect (say, one for the sensors and one for the camera);
/// a sensor's (or the camera's) lines are taken from the connection that
/// sent it first while it is open. The session ends when every connection
/// that came has closed (an idle one is closed after --idle-s).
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
    /// Record the stream as a session folder here, written as it comes
    /// (for `fuse`; what came up to a second before is kept even if live
    /// is killed).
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
    /// Write this run's token here, readable by you alone (0600), for
    /// `send` and `bridge` (their --token-file).
    #[arg(long, conflicts_with = "no_auth")]
    token_file: Option<PathBuf>,
    /// Take connections without a token: only where every local program
    /// and user is trusted.
    #[arg(long)]
    no_auth: bool,
    /// Close a stream connection that sends nothing for this long, s; its
    /// first line (the hello) must have come whole by then.
    #[arg(long, default_value_t = 30.0)]
    idle_s: f64,
    /// Stream connections at once, at most (one more is refused).
    #[arg(long, default_value_t = 16)]
    max_connections: usize,
    /// A stream line's length, at most, bytes: a longer one is a bad line,
    /// skipped without being held.
    #[arg(long, default_value_t = 64 * 1024)]
    max_line_bytes: usize,
}

/// Bad lines and refused samples are reported one by one up to this many;
/// past it, only counted (a broken bridge would flood the terminal).
const REPORTED: usize = 10;

/// Lines read but not yet taken by the session: past them, the readers
/// wait (and TCP makes the bridges wait). Bounds the memory a fast or
/// hostile sender can fill: 256 × the line cap at worst.
const QUEUE: usize = 256;

/// How long a connection's hello answer may take to be written.
const ANSWER_WAIT: Duration = Duration::from_secs(5);

pub fn run(args: Args) -> Result<()> {
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        bail!("--rate-hz must be > 0, got {}", args.rate_hz);
    }
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s must be > 0, got {}", args.idle_s);
    }
    if args.max_connections == 0 || args.max_line_bytes < 1024 {
        bail!("--max-connections must be ≥ 1 and --max-line-bytes ≥ 1024");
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
    let token = if args.no_auth {
        None
    } else {
        Some(Token::random().context("drawing the run's token")?)
    };
    let listener =
        TcpListener::bind(&args.listen).with_context(|| format!("listening on {}", args.listen))?;
    println!("stream: listening on {}", listener.local_addr()?);
    match (&token, &args.token_file) {
        (Some(token), Some(path)) => {
            token
                .write_to(path)
                .with_context(|| format!("writing the token to {}", path.display()))?;
            println!("stream: token {} (in {})", token.as_str(), path.display());
        }
        (Some(token), None) => println!("stream: token {}", token.as_str()),
        (None, _) => println!("stream: no authentication (--no-auth)"),
    }
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let (feed, marks) = LiveFeed::new(layout).with_marks(&Mark::ALL);
    let feed = Arc::new(feed);
    let server = super::view::bind(args.port)?;
    super::view::serve_live_in_background(server, Arc::clone(&feed));

    let dir = args.record.clone().unwrap_or_else(|| PathBuf::from("live"));
    let mut live = LiveSession::new(manifest, &dir, FuseOptions::default()).forgetting_fused();
    if let Some(dir) = &args.record {
        let comments = ["Recorded live by skelfuse live".to_string()];
        let recorder = Recorder::create(dir, live.recording(), &comments)
            .with_context(|| format!("recording to {}", dir.display()))?;
        live = live.record_to(recorder);
    }
    if let Some(at) = args.calibrate_at {
        live = live.calibrate_at(at);
    }

    let (tx, inputs) = sync_channel(QUEUE);
    // Ctrl-C ends the session as a closed stream would: the recording and
    // the outputs are still written (the viewer says to stop that way).
    let stop = tx.clone();
    ctrlc::set_handler(move || {
        let _ = stop.send(Input::Stop);
    })
    .context("setting the Ctrl-C handler")?;
    let link = Link {
        token,
        idle: Duration::from_secs_f64(args.idle_s),
        max_line_bytes: args.max_line_bytes,
        max_connections: args.max_connections,
        taken: AtomicUsize::new(0),
    };
    let link = Arc::new(link);
    receive(listener, marks, tx, Arc::clone(&link));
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
    let mut owners = Owners::default();
    let mut failed: Option<anyhow::Error> = None;
    loop {
        let input = match inputs.recv_timeout(FLUSH_EVERY) {
            Ok(input) => input,
            Err(RecvTimeoutError::Timeout) => {
                if let Err(e) = live.flush_if_due() {
                    failed = Some(e.into());
                    break;
                }
                continue;
            }
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let (conn, k, bytes) = match input {
            Input::Connected(conn) => {
                (open, seen) = (open + 1, seen + 1);
                println!("stream: {} connected", conn.peer);
                if seen == 1 {
                    feed.status(
                        "recording: calibrate once the plank, the stand and the jumps are done",
                    );
                }
                continue;
            }
            Input::Refused(peer, why) => {
                counts.report_refused_connection(&format!("stream: {peer}: refused: {why}"));
                continue;
            }
            Input::Closed(conn, why) => {
                match why {
                    // What came is kept: the recording is written below.
                    Closing::Lost(e) => eprintln!("stream: {}: connection lost: {e}", conn.peer),
                    Closing::Idle => println!(
                        "stream: {}: nothing for {} s: closed",
                        conn.peer, args.idle_s
                    ),
                    Closing::Closed => println!("stream: {} closed", conn.peer),
                }
                owners.release(conn.id);
                open -= 1;
                if open == 0 && link.all_seen(seen) {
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
            Input::TooLong { conn, line, bytes } => {
                counts.lines += 1;
                counts.report_bad(&format!(
                    "{}: stream line {line}: {bytes} bytes, longer than --max-line-bytes {}: skipped",
                    conn.peer, args.max_line_bytes
                ));
                continue;
            }
            Input::Line { conn, line, bytes } => (conn, line, bytes),
        };
        counts.lines += 1;
        let Ok(line) = std::str::from_utf8(&bytes) else {
            counts.report_bad(&format!("{}: stream line {k}: not UTF-8 text", conn.peer));
            continue;
        };
        let message = match parse_line(line, k) {
            Ok(Some(message)) => message,
            Ok(None) => continue,
            Err(e) => {
                counts.report_bad(&format!("{}: {e}", conn.peer));
                continue;
            }
        };
        if let Some(owner) = owners.other_owner(&message, conn.id) {
            counts.report_foreign(&format!(
                "{}: stream line {k}: {} comes from {owner}'s connection: refused",
                conn.peer,
                stream_name(&message)
            ));
            continue;
        }
        match live.push(message.clone()) {
            Ok(event) => {
                owners.claim(&message, conn);
                if let Some(event) = event {
                    report(&event, &feed);
                }
            }
            Err(IngestError::Recording(e)) => {
                failed = Some(anyhow::anyhow!("recording: {e}"));
                break;
            }
            Err(e) => counts.report_refused(&format!("{}: stream line {k}: {e}", conn.peer)),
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
        "stream: ended after {} lines from {seen} connection(s); fused {} instants; {} bad lines, {} samples refused; {} lines for a stream another connection owns refused; {} connections refused",
        counts.lines, counts.fused, counts.bad, counts.refused, counts.foreign, counts.refused_connections
    );
    if let Some(e) = failed {
        // What was written up to the failure stays for `fuse`.
        return Err(e);
    }
    // The recording first: a failing --out must not cost it.
    let recorded = record(&mut live);
    if let Some(out) = &args.out {
        let run = RunInfo {
            input: args.manifest.clone(),
            options: serde_json::json!({
                "listen": args.listen,
                "record": args.record,
                "calibrate_at": args.calibrate_at,
                "no_auth": args.no_auth,
            }),
        };
        if let Err(e) = write_fused(&kept, out, &run) {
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

/// A stream connection: a number for this run (an address may come back)
/// and its peer.
#[derive(Debug, Clone, Copy)]
struct Conn {
    id: u64,
    peer: SocketAddr,
}

enum Closing {
    Closed,
    Lost(std::io::Error),
    Idle,
}

/// What the session's loop is handed, in the order it happened.
enum Input {
    /// After its hello (or its first line, without authentication).
    Connected(Conn),
    /// A connection that was not taken (no hello, a wrong token, too
    /// many), and why; it was never open.
    Refused(SocketAddr, String),
    Line {
        conn: Conn,
        line: u64,
        bytes: Vec<u8>,
    },
    /// A line longer than the cap, skipped: its length.
    TooLong {
        conn: Conn,
        line: u64,
        bytes: u64,
    },
    Closed(Conn, Closing),
    Mark(Mark),
    /// Ctrl-C.
    Stop,
}

/// How stream connections are taken.
struct Link {
    token: Option<Token>,
    idle: Duration,
    max_line_bytes: usize,
    max_connections: usize,
    /// Connections taken so far, counted by their readers before they are
    /// handed to the session (and before a good hello is answered `ok`):
    /// the session does not end while one of them is still on its way.
    taken: AtomicUsize,
}

impl Link {
    /// Counts a connection as taken; then it is handed to the session.
    fn take(&self, conn: Conn, tx: &SyncSender<Input>) -> bool {
        self.taken.fetch_add(1, Ordering::SeqCst);
        tx.send(Input::Connected(conn)).is_ok()
    }

    /// Whether every connection taken has reached the session (`seen`):
    /// else one, answered `ok`, is still on its way and may be sending.
    fn all_seen(&self, seen: usize) -> bool {
        self.taken.load(Ordering::SeqCst) == seen
    }
}

/// Which connection a sensor's samples (or the camera's frames) come
/// from: the first that sent one the session took, while it is open. The
/// viewer's marks and `mark` lines belong to no one.
#[derive(Default)]
struct Owners {
    sensors: HashMap<String, Conn>,
    camera: Option<Conn>,
}

impl Owners {
    fn owner(&self, message: &Message) -> Option<&Conn> {
        match message {
            Message::Imu { sensor, .. } => self.sensors.get(sensor),
            Message::Kinect(_) => self.camera.as_ref(),
            Message::Mark(_) => None,
        }
    }

    /// The peer of the connection that owns `message`'s stream, when that
    /// is not connection `id`.
    fn other_owner(&self, message: &Message, id: u64) -> Option<SocketAddr> {
        self.owner(message).filter(|o| o.id != id).map(|o| o.peer)
    }

    fn claim(&mut self, message: &Message, conn: Conn) {
        match message {
            Message::Imu { sensor, .. } => {
                if !self.sensors.contains_key(sensor) {
                    self.sensors.insert(sensor.clone(), conn);
                }
            }
            Message::Kinect(_) => {
                self.camera.get_or_insert(conn);
            }
            Message::Mark(_) => {}
        }
    }

    fn release(&mut self, id: u64) {
        self.sensors.retain(|_, c| c.id != id);
        if self.camera.is_some_and(|c| c.id == id) {
            self.camera = None;
        }
    }
}

fn stream_name(message: &Message) -> String {
    match message {
        Message::Imu { sensor, .. } => format!("sensor {sensor}"),
        Message::Kinect(_) => "the camera".into(),
        Message::Mark(_) => "the mark".into(),
    }
}

/// Every connection's lines (one reader thread each, at most
/// `max_connections`: a device bridge a connection, say) and the page's
/// marks, merged into `tx`; a connection's `Connected` comes before its
/// lines.
fn receive(listener: TcpListener, marks: Receiver<Mark>, tx: SyncSender<Input>, link: Arc<Link>) {
    let to_marks = tx.clone();
    std::thread::spawn(move || {
        for mark in marks {
            if to_marks.send(Input::Mark(mark)).is_err() {
                return;
            }
        }
    });
    std::thread::spawn(move || {
        let active = Arc::new(AtomicUsize::new(0));
        for id in 0u64.. {
            let Some(stream) = listener.incoming().next() else {
                return;
            };
            let Ok(mut stream) = stream else { continue };
            let Ok(peer) = stream.peer_addr() else {
                continue;
            };
            if active.load(Ordering::SeqCst) >= link.max_connections {
                let why = format!("more than {} connections at once", link.max_connections);
                answer(&mut stream, &format!("{REFUSED}{why}\n"));
                if tx.send(Input::Refused(peer, why)).is_err() {
                    return;
                }
                continue;
            }
            active.fetch_add(1, Ordering::SeqCst);
            let (tx, link, active) = (tx.clone(), Arc::clone(&link), Arc::clone(&active));
            std::thread::spawn(move || {
                read_connection(stream, Conn { id, peer }, &link, &tx);
                active.fetch_sub(1, Ordering::SeqCst);
            });
        }
    });
}

/// Writes `text` to a client, not waiting long: a refusal or an answer it
/// may not read.
fn answer(stream: &mut TcpStream, text: &str) {
    let _ = stream.set_write_timeout(Some(ANSWER_WAIT));
    let _ = stream.write_all(text.as_bytes());
}

/// One connection: the hello, then its lines, until it closes, breaks or
/// stays silent `link.idle`. The first line must have come whole within
/// `link.idle` of the connection (see [`TimedStream`]).
fn read_connection(stream: TcpStream, conn: Conn, link: &Link, tx: &SyncSender<Input>) {
    let Ok(mut writer) = stream.try_clone() else {
        return;
    };
    let timed = TimedStream::new(stream, link.idle, Instant::now() + link.idle);
    let mut lines = LineReader::new(BufReader::new(timed), link.max_line_bytes);
    let refuse = |why: String| {
        let _ = tx.send(Input::Refused(conn.peer, why));
    };
    let first = lines.next_line();
    if let Err(e) = lines.get_mut().get_mut().clear_deadline() {
        return refuse(format!("cannot time its reads: {e}"));
    }
    let first = match first {
        Ok(Some(Line::Text(bytes))) => bytes,
        Ok(Some(Line::TooLong { .. })) | Ok(None) if link.token.is_some() => {
            return refuse(Refusal::NoHello.to_string());
        }
        Ok(Some(Line::TooLong { bytes })) => {
            if link.take(conn, tx) {
                let _ = tx.send(Input::TooLong {
                    conn,
                    line: 1,
                    bytes,
                });
                read_lines(lines, conn, 2, tx);
            }
            return;
        }
        Ok(None) => {
            if link.take(conn, tx) {
                let _ = tx.send(Input::Closed(conn, Closing::Closed));
            }
            return;
        }
        Err(e) if is_timeout(&e) => {
            let why = format!(
                "no hello in time (its first line must come whole within {} s)",
                link.idle.as_secs_f64()
            );
            answer(&mut writer, &format!("{REFUSED}{why}\n"));
            return refuse(why);
        }
        Err(e) => return refuse(format!("broken before its hello: {e}")),
    };
    match check_first_line(&first, link.token.as_ref()) {
        Err(refusal) => {
            let text = match refusal {
                Refusal::Http(_) => http_refusal(&refusal),
                _ => format!("{REFUSED}{refusal}\n"),
            };
            answer(&mut writer, &text);
            refuse(refusal.to_string());
        }
        Ok(true) => {
            // Counted before the client hears `ok`: else another bridge
            // closing in between could end the session while this one,
            // taken, is about to send (and the queue may be full: the
            // answer does not wait for it).
            link.taken.fetch_add(1, Ordering::SeqCst);
            answer(&mut writer, &format!("{ACCEPTED}\n"));
            if tx.send(Input::Connected(conn)).is_ok() {
                read_lines(lines, conn, 2, tx);
            }
        }
        Ok(false) => {
            let first = Input::Line {
                conn,
                line: 1,
                bytes: first,
            };
            if link.take(conn, tx) && tx.send(first).is_ok() {
                read_lines(lines, conn, 2, tx);
            }
        }
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

/// The connection's lines from number `from` on, then how it ended.
fn read_lines(
    mut lines: LineReader<BufReader<TimedStream>>,
    conn: Conn,
    from: u64,
    tx: &SyncSender<Input>,
) {
    for line in from.. {
        let input = match lines.next_line() {
            Ok(Some(Line::Text(bytes))) => Input::Line { conn, line, bytes },
            Ok(Some(Line::TooLong { bytes })) => Input::TooLong { conn, line, bytes },
            Ok(None) => break,
            Err(e) => {
                let why = if is_timeout(&e) {
                    Closing::Idle
                } else {
                    Closing::Lost(e)
                };
                let socket = lines.get_mut().get_ref().get_ref();
                let _ = socket.shutdown(std::net::Shutdown::Both);
                let _ = tx.send(Input::Closed(conn, why));
                return;
            }
        };
        if tx.send(input).is_err() {
            return;
        }
    }
    let _ = tx.send(Input::Closed(conn, Closing::Closed));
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
    foreign: usize,
    refused_connections: usize,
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

    fn report_foreign(&mut self, what: &str) {
        self.foreign += 1;
        say_up_to(self.foreign, what);
    }

    fn report_refused_connection(&mut self, what: &str) {
        self.refused_connections += 1;
        say_up_to(self.refused_connections, what);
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

/// What was fused live, as `fuse` writes its angles and skeleton, as one
/// output set (manifest.json last: a folder that held an earlier run's
/// outputs is not left a mix of the two).
fn write_fused(frames: &[FusedFrame], out: &Path, run: &RunInfo) -> Result<()> {
    if frames.is_empty() {
        println!("nothing fused: {} not written", out.display());
        return Ok(());
    }
    let mut set = OutputSet::begin(out)?;
    let times: Vec<f64> = frames.iter().map(|f| f.time_s).collect();
    let angles: Vec<InstantAngles> = frames.iter().map(|f| f.angles).collect();
    write_angles_csv(
        &set.file("angles.csv"),
        &angle_table(times.clone(), &angles),
    )?;
    let poses: Vec<Pose> = frames.iter().map(|f| f.pose).collect();
    write_skeleton_csv(&set.file("skeleton.csv"), &times, &poses)?;
    set.finish(run)?;
    println!(
        "live results: {} (angles.csv, skeleton.csv, manifest.json)",
        out.display()
    );
    Ok(())
}

/// Ends the recording, on the disk whatever came. A sensor that sent
/// nothing is left out of its session.toml (its segment then follows the
/// camera); without the clock sensor or the camera the folder keeps what
/// came, but is no session `fuse` reads, which is an error.
fn record(live: &mut LiveSession) -> Result<()> {
    let Some(recorder) = live.take_recorder() else {
        return Ok(());
    };
    let dir = recorder.dir().to_path_buf();
    let clock = live.recording().manifest.imu.clock.clone();
    let (essential, left_out): (Vec<String>, Vec<String>) = live
        .silent_streams()
        .into_iter()
        .partition(|s| *s == clock || s == "kinect");
    if !essential.is_empty() {
        recorder
            .finish()
            .with_context(|| format!("recording to {}", dir.display()))?;
        bail!(
            "recorded to {} what came, but nothing came from {}: without the clock sensor and the camera it is no session fuse can read",
            dir.display(),
            essential.join(", ")
        );
    }
    recorder
        .finish_without(&left_out)
        .with_context(|| format!("recording to {}", dir.display()))?;
    let note = match left_out.is_empty() {
        true => String::new(),
        false => format!(
            "; nothing came from {}: left out of its session.toml",
            left_out.join(", ")
        ),
    };
    println!(
        "recorded: {} (skelfuse fuse it for the offline passes){note}",
        dir.display()
    );
    Ok(())
}

/// How a bridge (`send`, `bridge`) opens its connection to `skelfuse live`.
#[derive(ClapArgs)]
pub(super) struct ClientAuth {
    /// A file holding the token of the `skelfuse live` run (its
    /// --token-file); without it, the SKELFUSE_TOKEN environment variable;
    /// with neither, no hello is sent (for `live --no-auth`).
    #[arg(long)]
    token_file: Option<PathBuf>,
}

impl ClientAuth {
    fn token(&self) -> Result<Option<String>> {
        let token = match &self.token_file {
            Some(path) => Some(
                std::fs::read_to_string(path)
                    .with_context(|| format!("reading the token from {}", path.display()))?,
            ),
            None => std::env::var("SKELFUSE_TOKEN").ok(),
        };
        Ok(token
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty()))
    }

    /// Connects to `to` and, with a token, says hello and waits for live
    /// to take it.
    pub(super) fn connect(&self, to: &str) -> Result<TcpStream> {
        let token = self.token()?;
        let mut stream = TcpStream::connect(to).with_context(|| format!("connecting to {to}"))?;
        if let Some(token) = token {
            say_hello(&mut stream, &token, ANSWER_WAIT)
                .with_context(|| format!("opening the stream to {to}"))?;
        }
        Ok(stream)
    }
}
