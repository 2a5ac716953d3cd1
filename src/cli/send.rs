//! `skelfuse send`: a recorded session streamed to `skelfuse live` as its
//! devices would have delivered it: a device bridge for testing and demos.

use std::io::{BufWriter, Write};
use std::net::TcpStream;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::live::engine::recorded_arrivals;
use skelfuse::live::protocol::{push_line, recorded_message, Mark, Message};
use skelfuse::live::Pace;
use skelfuse::pipeline::{calibrate, FuseOptions};
use skelfuse::session::read_session;

/// Stream a session folder's samples to `skelfuse live` in the order they
/// were taken, with `mark,calibrate` after the jumps.
#[derive(ClapArgs)]
pub struct Args {
    /// The session folder.
    session: PathBuf,
    /// Where `skelfuse live` listens.
    #[arg(long)]
    to: String,
    /// Pace: 1 is the recorded pace, 0 as fast as the connection takes it.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Send `mark,calibrate` when the session clock passes this time, s
    /// (default: 3 s after the manifest's jump window; none without one).
    #[arg(long)]
    calibrate_at: Option<f64>,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        bail!("--speed must be ≥ 0, got {}", args.speed);
    }
    let session = read_session(&args.session)?;
    // The order the devices delivered in is the order on one clock, which
    // only the sync finds: the calibration here orders the lines, nothing
    // of it is sent.
    let calibration = calibrate(&session, &FuseOptions::default())
        .with_context(|| format!("finding {}'s clocks", args.session.display()))?;
    let mark_s = args
        .calibrate_at
        .or_else(|| session.manifest.sync.window.map(|w| w.end_s + 3.0));
    if mark_s.is_none() {
        eprintln!("no jump window in the manifest and no --calibrate-at: no calibrate mark sent");
    }
    let arrivals = recorded_arrivals(&session, &calibration);
    let stream =
        TcpStream::connect(&args.to).with_context(|| format!("connecting to {}", args.to))?;
    let mut out = BufWriter::new(stream);
    let pace = arrivals
        .first()
        .filter(|_| args.speed > 0.0)
        .map(|&(first_s, _)| Pace::start(first_s, args.speed));
    let mut line = String::with_capacity(1024);
    let mut marked = false;
    let mut sent = 0usize;
    for (time_s, arrival) in arrivals {
        if let Some(pace) = &pace {
            // Lines wait in the buffer no longer than one instant.
            out.flush().context("sending")?;
            pace.wait_for(time_s);
        }
        line.clear();
        if !marked && mark_s.is_some_and(|m| time_s > m) {
            push_line(&mut line, &Message::Mark(Mark::Calibrate));
            marked = true;
        }
        if let Some(message) = recorded_message(&session, arrival) {
            push_line(&mut line, &message);
            sent += 1;
        }
        out.write_all(line.as_bytes()).context("sending")?;
    }
    out.flush().context("sending")?;
    println!(
        "sent {sent} samples and frames{}",
        if marked {
            ", and the calibrate mark"
        } else {
            ""
        }
    );
    Ok(())
}
