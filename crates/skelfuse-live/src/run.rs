//! One live session's run: the stream port's inputs ([`crate::intake`])
//! pushed into a [`LiveSession`] in the order they came, the fused frames
//! sent to the viewer, the status and refusals said (bad lines and refused
//! samples one by one up to ten, then counted), and when the stream ends
//! (every connection closed, or a stop) the recording and the fused
//! result written. What is said goes to a [`Console`]: the terminal for
//! `skelfuse live`.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::sync::Arc;
use std::time::Duration;

use skelfuse_core::fusion::step::InstantAngles;
use skelfuse_core::pipeline::angle_table;
use skelfuse_core::skeleton::Pose;
use skelfuse_io::results::angles_csv::write_angles_csv;
use skelfuse_io::results::output_set::{OutputSet, RunInfo};
use skelfuse_io::results::skeleton_csv::write_skeleton_csv;

use crate::engine::FusedFrame;
use crate::ingest::{Event, IngestError, LiveSession};
use crate::intake::{receive, stream_name, Closing, Input, Link, Owners, QUEUE};
use crate::link::Token;
use crate::protocol::{parse_line, Mark, Message};
use crate::recorder::FLUSH_EVERY;
use crate::server::LiveFeed;
use crate::{RateLimit, ViewFrame};

/// Bad lines and refused samples are reported one by one up to this many;
/// past it, only counted (a broken bridge would flood the terminal).
const REPORTED: usize = 10;

/// Where a run says what happens: for `skelfuse live`, stdout and stderr.
pub trait Console {
    /// What happened: connections, the calibration, the end.
    fn say(&self, text: &str);
    /// A bad line, a refused sample or connection, a lost connection.
    fn warn(&self, text: &str);
}

macro_rules! say {
    ($console:expr, $($arg:tt)*) => { $console.say(&format!($($arg)*)) };
}
macro_rules! warn {
    ($console:expr, $($arg:tt)*) => { $console.warn(&format!($($arg)*)) };
}

/// Why a live run failed.
#[derive(Debug, thiserror::Error)]
pub enum LiveRunError {
    /// The recording could not be written as the stream came; what was
    /// written up to then stays for `fuse`.
    #[error(transparent)]
    Stream(#[from] IngestError),
    /// The recording could not be finished.
    #[error("recording to {}", dir.display())]
    Record {
        /// The recording's folder.
        dir: PathBuf,
        /// What failed.
        #[source]
        source: skelfuse_io::atomic::WriteError,
    },
    /// The recording lacks the clock sensor or the camera.
    #[error("recorded to {} what came, but nothing came from {missing}: without the clock sensor and the camera it is no session fuse can read", dir.display())]
    NoSession {
        /// The recording's folder.
        dir: PathBuf,
        /// The streams that sent nothing, listed.
        missing: String,
    },
    /// The fused result could not be written.
    #[error(transparent)]
    Output(#[from] skelfuse_io::results::output_set::OutputSetError),
    /// A fused file could not be written.
    #[error(transparent)]
    Write(#[from] skelfuse_io::atomic::WriteError),
}

/// How a run takes its stream and feeds its viewer.
#[derive(Debug, Clone, Copy)]
pub struct RunSettings {
    /// A stream connection silent this long is closed, s.
    pub idle_s: f64,
    /// A longer stream line is skipped unheld, bytes.
    pub max_line_bytes: usize,
    /// Stream connections at once, at most.
    pub max_connections: usize,
    /// Frames sent to the viewer per second, at most.
    pub rate_hz: f64,
    /// Keep every fused frame for [`write_fused`] (an hour at 256 Hz is
    /// about 0.5 GB).
    pub keep_fused: bool,
}

/// A run whose stream port is open: stop it with [`LiveRun::stopper`],
/// drive it with [`LiveRun::run`].
pub struct LiveRun {
    tx: SyncSender<Input>,
    inputs: Receiver<Input>,
    link: Arc<Link>,
    settings: RunSettings,
}

/// Ends a run as a closed stream would (for a Ctrl-C handler).
#[derive(Clone)]
pub struct Stopper(SyncSender<Input>);

impl Stopper {
    /// Asks the run to end: what came is still recorded and written.
    pub fn stop(&self) {
        let _ = self.0.send(Input::Stop);
    }
}

impl LiveRun {
    /// Starts taking connections on `listener` (and the viewer's `marks`).
    pub fn start(
        listener: TcpListener,
        marks: Receiver<Mark>,
        token: Option<Token>,
        settings: &RunSettings,
    ) -> Self {
        let (tx, inputs) = sync_channel(QUEUE);
        let link = Arc::new(Link::new(
            token,
            Duration::from_secs_f64(settings.idle_s),
            settings.max_line_bytes,
            settings.max_connections,
        ));
        receive(listener, marks, tx.clone(), Arc::clone(&link));
        Self {
            tx,
            inputs,
            link,
            settings: *settings,
        }
    }

    /// What ends the run from outside.
    pub fn stopper(&self) -> Stopper {
        Stopper(self.tx.clone())
    }

    /// Runs the session until the stream ends: every connection that came
    /// has closed, or a stop. A failure to record stops it early. Returns
    /// the frames fused (with [`RunSettings::keep_fused`]; else none).
    pub fn run(
        self,
        live: &mut LiveSession,
        feed: &LiveFeed,
        console: &dyn Console,
    ) -> Result<Vec<FusedFrame>, LiveRunError> {
        let LiveRun {
            tx,
            inputs,
            link,
            settings,
        } = self;
        // The run's own sender would keep the queue open for good.
        drop(tx);
        let mut counts = Counts::default();
        let mut said_at = f64::NEG_INFINITY;
        let mut limit = RateLimit::new(settings.rate_hz);
        // Kept only when they are to be written (an hour at 256 Hz is ~0.5 GB).
        let mut kept: Vec<FusedFrame> = Vec::new();
        let keep = settings.keep_fused;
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
        let mut failed: Option<IngestError> = None;
        loop {
            let input = match inputs.recv_timeout(FLUSH_EVERY) {
                Ok(input) => input,
                Err(RecvTimeoutError::Timeout) => {
                    if let Err(e) = live.flush_if_due() {
                        failed = Some(e);
                        break;
                    }
                    continue;
                }
                Err(RecvTimeoutError::Disconnected) => break,
            };
            let (conn, k, bytes) = match input {
                Input::Connected(conn) => {
                    (open, seen) = (open + 1, seen + 1);
                    say!(console, "stream: {} connected", conn.peer);
                    if seen == 1 {
                        feed.status(
                            "recording: calibrate once the plank, the stand and the jumps are done",
                        );
                    }
                    continue;
                }
                Input::Refused(peer, why) => {
                    counts.report_refused_connection(
                        console,
                        &format!("stream: {peer}: refused: {why}"),
                    );
                    continue;
                }
                Input::Closed(conn, why) => {
                    match why {
                        // What came is kept: the recording is written below.
                        Closing::Lost(e) => {
                            warn!(console, "stream: {}: connection lost: {e}", conn.peer)
                        }
                        Closing::Idle => say!(
                            console,
                            "stream: {}: nothing for {} s: closed",
                            conn.peer,
                            settings.idle_s
                        ),
                        Closing::Closed => say!(console, "stream: {} closed", conn.peer),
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
                        report(&event, feed, console);
                    }
                    publish(live.take_frames(), &mut counts);
                    continue;
                }
                Input::Stop => {
                    say!(console, "stream: stopped (Ctrl-C); writing what came");
                    break;
                }
                Input::TooLong { conn, line, bytes } => {
                    counts.lines += 1;
                    counts.report_bad(console, &format!(
                        "{}: stream line {line}: {bytes} bytes, longer than --max-line-bytes {}: skipped",
                        conn.peer, settings.max_line_bytes
                    ));
                    continue;
                }
                Input::Line { conn, line, bytes } => (conn, line, bytes),
            };
            counts.lines += 1;
            let Ok(line) = std::str::from_utf8(&bytes) else {
                counts.report_bad(
                    console,
                    &format!("{}: stream line {k}: not UTF-8 text", conn.peer),
                );
                continue;
            };
            let message = match parse_line(line, k) {
                Ok(Some(message)) => message,
                Ok(None) => continue,
                Err(e) => {
                    counts.report_bad(console, &format!("{}: {e}", conn.peer));
                    continue;
                }
            };
            if let Some(owner) = owners.other_owner(&message, conn.id) {
                counts.report_foreign(
                    console,
                    &format!(
                        "{}: stream line {k}: {} comes from {owner}'s connection: refused",
                        conn.peer,
                        stream_name(&message)
                    ),
                );
                continue;
            }
            match live.push(message.clone()) {
                Ok(event) => {
                    owners.claim(&message, conn);
                    if let Some(event) = event {
                        report(&event, feed, console);
                    }
                }
                Err(e @ IngestError::Recording(_)) => {
                    failed = Some(e);
                    break;
                }
                Err(e) => {
                    counts.report_refused(console, &format!("{}: stream line {k}: {e}", conn.peer))
                }
            }
            if live.calibration().is_none() {
                say_recording(live, feed, &mut said_at);
            }
            publish(live.take_frames(), &mut counts);
        }
        publish(live.finish(), &mut counts);
        feed.status("the stream has ended");
        feed.close();
        say!(console, "stream: ended after {} lines from {seen} connection(s); fused {} instants; {} bad lines, {} samples refused; {} lines for a stream another connection owns refused; {} connections refused",
            counts.lines, counts.fused, counts.bad, counts.refused, counts.foreign, counts.refused_connections
        );

        if let Some(e) = failed {
            return Err(e.into());
        }
        Ok(kept)
    }
}

/// Prints what the session did and tells the viewers.
fn report(event: &Event, feed: &LiveFeed, console: &dyn Console) {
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
    console.say(&text);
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
    fn report_bad(&mut self, console: &dyn Console, what: &str) {
        self.bad += 1;
        say_up_to(console, self.bad, what);
    }

    fn report_refused(&mut self, console: &dyn Console, what: &str) {
        self.refused += 1;
        say_up_to(console, self.refused, what);
    }

    fn report_foreign(&mut self, console: &dyn Console, what: &str) {
        self.foreign += 1;
        say_up_to(console, self.foreign, what);
    }

    fn report_refused_connection(&mut self, console: &dyn Console, what: &str) {
        self.refused_connections += 1;
        say_up_to(console, self.refused_connections, what);
    }
}

fn say_up_to(console: &dyn Console, count: usize, what: &str) {
    if count <= REPORTED {
        console.warn(what);
    }
    if count == REPORTED {
        console.warn("(further ones of this kind are only counted)");
    }
}

/// What was fused live, as `fuse` writes its angles and skeleton, as one
/// output set (manifest.json last: a folder that held an earlier run's
/// outputs is not left a mix of the two).
pub fn write_fused(
    frames: &[FusedFrame],
    out: &Path,
    run: &RunInfo,
    console: &dyn Console,
) -> Result<(), LiveRunError> {
    if frames.is_empty() {
        console.say(&format!("nothing fused: {} not written", out.display()));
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
    console.say(&format!(
        "live results: {} (angles.csv, skeleton.csv, manifest.json)",
        out.display()
    ));
    Ok(())
}

/// Ends the recording, on the disk whatever came. A sensor that sent
/// nothing is left out of its session.toml (its segment then follows the
/// camera); without the clock sensor or the camera the folder keeps what
/// came, but is no session `fuse` reads, which is an error.
pub fn record(live: &mut LiveSession, console: &dyn Console) -> Result<(), LiveRunError> {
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
        recorder.finish().map_err(|source| LiveRunError::Record {
            dir: dir.clone(),
            source,
        })?;
        return Err(LiveRunError::NoSession {
            dir,
            missing: essential.join(", "),
        });
    }
    recorder
        .finish_without(&left_out)
        .map_err(|source| LiveRunError::Record {
            dir: dir.clone(),
            source,
        })?;
    let note = match left_out.is_empty() {
        true => String::new(),
        false => format!(
            "; nothing came from {}: left out of its session.toml",
            left_out.join(", ")
        ),
    };
    console.say(&format!(
        "recorded: {} (skelfuse fuse it for the offline passes){note}",
        dir.display()
    ));
    Ok(())
}
