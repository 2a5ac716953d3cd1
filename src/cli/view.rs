//! `skelfuse view`: a fused session's skeleton and flexion angles in the
//! browser, in 3D, the whole session served at once so the page plays and
//! seeks it at will; with `--live`, a raw session's samples fed in real
//! time through the live engine, its frames streamed as they are fused.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::live::engine::{recorded_arrivals, Engine};
use skelfuse::live::recording::{FusedOutput, RecordingOptions};
use skelfuse::live::server::{LiveFeed, ViewServer};
use skelfuse::live::{Pace, RateLimit, Replay, ViewFrame, ViewLayout};
use skelfuse::pipeline::{calibrate, FuseOptions};
use skelfuse::results::output_set::check_output_set;
use skelfuse::session::{read_session, Session, REFERENCE_COLUMNS};

/// Replay `fuse`'s output in a browser, in 3D, seeking anywhere: open the
/// address it prints. Reads skeleton.csv and angles.csv, and when there
/// kinect_skeleton.csv (the camera's skeleton, shown beside), events.csv
/// (marked on the time line) and report.json (its `motion_s`: where the
/// page starts). Runs until stopped (Ctrl-C).
#[derive(ClapArgs)]
pub struct Args {
    /// A folder `skelfuse fuse` wrote (with `--live`: a session folder).
    fused: PathBuf,
    /// Feed the session's raw samples through the live fusion engine in
    /// real time (times `--speed`), calibrated by the offline pipeline
    /// from the session's plank and stand; over and over.
    #[arg(long)]
    live: bool,
    /// Port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Replay speed: 1 is the recorded pace, 0.25 a quarter of it.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Frames kept per second of the recording, at most.
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
    /// Replay from this session time, s (e.g. the motion after the jumps:
    /// before the mounting the sensors lie on the plank, not on the body).
    #[arg(long, conflicts_with = "live")]
    from: Option<f64>,
    /// Replay up to this session time, s.
    #[arg(long, conflicts_with = "live")]
    to: Option<f64>,
}

pub fn run(args: Args) -> Result<()> {
    for (name, value) in [("--speed", args.speed), ("--rate-hz", args.rate_hz)] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{name} must be > 0, got {value}");
        }
    }
    if args.live {
        return run_live(&args);
    }
    let options = RecordingOptions {
        from_s: args.from.unwrap_or(f64::NEG_INFINITY),
        to_s: args.to.unwrap_or(f64::INFINITY),
        rate_hz: args.rate_hz,
    };
    let output = FusedOutput::read(&args.fused, &options)?;
    // A run killed half-way leaves its new files beside an earlier run's
    // (and no manifest): shown together they would pass for one result.
    if let Err(incomplete) = check_output_set(&args.fused) {
        eprintln!(
            "warning: {incomplete}; what is shown may mix files of different runs (fuse it again)"
        );
    }
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let session = serde_json::to_vec(&output.recording(layout.clone(), args.speed, args.rate_hz))
        .context("shaping the session for the viewer")?;
    let replay = Arc::new(Replay::new(layout, output.frames(), args.rate_hz));
    // Served from here on as the JSON and the frames: the parsed copy
    // would only hold memory (an hour is 180 000 poses).
    drop(output);
    let server = bind(args.port)?;
    server.serve(replay, session.into(), args.speed)?;
    Ok(())
}

pub(super) fn bind(port: u16) -> Result<ViewServer> {
    let server = ViewServer::bind(&format!("127.0.0.1:{port}"))?;
    match server.local_addr() {
        Some(addr) => println!("viewer: http://{addr}/ (Ctrl-C to stop)"),
        None => println!("viewer: listening (Ctrl-C to stop)"),
    }
    Ok(server)
}

/// Serves `feed` on its own thread; a failure to serve is said there.
pub(super) fn serve_live_in_background(server: ViewServer, feed: Arc<LiveFeed>) {
    std::thread::spawn(move || {
        if let Err(e) = server.serve_live(feed) {
            eprintln!("viewer: {e}");
        }
    });
}

fn run_live(args: &Args) -> Result<()> {
    let session = read_session(&args.fused)?;
    let options = FuseOptions::default();
    let calibration = calibrate(&session, &options)
        .with_context(|| format!("calibrating {}", args.fused.display()))?;
    // The engine's flexions come in FLEXION_COLUMNS order, the spec's.
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let feed = Arc::new(LiveFeed::new(layout));
    let server = bind(args.port)?;
    serve_live_in_background(server, Arc::clone(&feed));
    loop {
        feed_in_real_time(&session, &calibration, &feed, args)?;
    }
}

/// One pass over the session: each sample pushed when its time comes,
/// each fused frame published (at most `rate_hz` a second).
fn feed_in_real_time(
    session: &Session,
    calibration: &skelfuse::pipeline::Calibration,
    feed: &LiveFeed,
    args: &Args,
) -> Result<()> {
    let mut engine = Engine::new(calibration.clone())?;
    let arrivals = recorded_arrivals(session, calibration);
    let Some(&(first_s, _)) = arrivals.first() else {
        bail!("{}: no samples", args.fused.display());
    };
    let pace = Pace::start(first_s, args.speed);
    let mut limit = RateLimit::new(args.rate_hz);
    let mut late = 0usize;
    for (time_s, arrival) in arrivals {
        pace.wait_for(time_s);
        // A recording's own odd sample (a repeated time) is the engine's
        // to refuse; the stream goes on.
        late += usize::from(engine.push_recorded(session, arrival).is_err());
        for frame in engine.take_frames() {
            if limit.admit(frame.time_s) {
                feed.publish(&ViewFrame::new(
                    frame.time_s,
                    &frame.pose,
                    &frame.angles.flexion_deg,
                ));
            }
        }
    }
    if late > 0 {
        eprintln!("{late} samples refused (not after their sensor's latest)");
    }
    Ok(())
}
