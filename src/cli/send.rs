//! `skelfuse send`: a recorded session streamed to `skelfuse live` as its
//! devices would have delivered it: a device bridge for testing and demos.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::live::protocol::{push_line, recorded_messages, Message};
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
    #[command(flatten)]
    auth: super::live::ClientAuth,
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
        .or_else(|| session.manifest.sync.window().map(|w| w.end_s + 3.0));
    if mark_s.is_none() {
        eprintln!("no jump window in the manifest and no --calibrate-at: no calibrate mark sent");
    }
    let messages = recorded_messages(&session, &calibration, mark_s);
    let stream = args.auth.connect(&args.to)?;
    let mut out = BufWriter::new(stream);
    let mut pace: Option<Pace> = None;
    let mut line = String::with_capacity(1024);
    let (mut marked, mut sent) = (false, 0usize);
    for (time_s, message) in messages {
        if args.speed > 0.0 {
            // Lines wait in the buffer no longer than one instant.
            out.flush().context("sending")?;
            pace.get_or_insert_with(|| Pace::start(time_s, args.speed))
                .wait_for(time_s);
        }
        match message {
            Message::Mark(_) => marked = true,
            _ => sent += 1,
        }
        line.clear();
        push_line(&mut line, &message);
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
