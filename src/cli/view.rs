//! `skelfuse view`: a fused session's skeleton and flexion angles replayed
//! in the browser at the recorded pace.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Result};
use clap::Args as ClapArgs;

use skelfuse::formats::angles_csv::read_angles_csv;
use skelfuse::formats::skeleton_csv::read_skeleton_csv;
use skelfuse::live::server::ViewServer;
use skelfuse::live::{Replay, ViewFrame, ViewLayout};
use skelfuse::session::REFERENCE_COLUMNS;

/// Replay `fuse`'s output (skeleton.csv, angles.csv) in a browser: open the
/// address it prints. Runs until stopped (Ctrl-C).
#[derive(ClapArgs)]
pub struct Args {
    /// A folder `skelfuse fuse` wrote.
    fused: PathBuf,
    /// Port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Replay speed: 1 is the recorded pace, 0.25 a quarter of it.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Frames sent per second of the recording, at most.
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
    /// Replay from this session time, s (e.g. the motion after the jumps:
    /// before the mounting the sensors lie on the plank, not on the body).
    #[arg(long)]
    from: Option<f64>,
    /// Replay up to this session time, s.
    #[arg(long)]
    to: Option<f64>,
}

pub fn run(args: Args) -> Result<()> {
    for (name, value) in [("--speed", args.speed), ("--rate-hz", args.rate_hz)] {
        if !(value.is_finite() && value > 0.0) {
            bail!("{name} must be > 0, got {value}");
        }
    }
    let (times, poses) = read_skeleton_csv(&args.fused.join("skeleton.csv"))?;
    let angles = read_angles_csv(&args.fused.join("angles.csv"))?;
    let columns: Vec<&[f64]> = REFERENCE_COLUMNS
        .iter()
        .filter_map(|c| angles.column(c))
        .collect();
    if angles.time_s.len() != times.len() {
        bail!(
            "{}: {} rows, but skeleton.csv has {}: not one fuse run's output",
            args.fused.join("angles.csv").display(),
            angles.time_s.len(),
            times.len()
        );
    }
    let (from, to) = (
        args.from.unwrap_or(f64::NEG_INFINITY),
        args.to.unwrap_or(f64::INFINITY),
    );
    let frames: Vec<ViewFrame> = times
        .iter()
        .zip(&poses)
        .enumerate()
        .filter(|(_, (t, _))| (from..=to).contains(*t))
        .map(|(k, (t, pose))| {
            let at: Vec<f64> = columns.iter().map(|c| c[k]).collect();
            ViewFrame::new(*t, pose, &at)
        })
        .collect();
    if frames.is_empty() {
        bail!(
            "no frame between --from {from} and --to {to} s (the recording spans {:.2}..{:.2} s)",
            times.first().copied().unwrap_or(f64::NAN),
            times.last().copied().unwrap_or(f64::NAN)
        );
    }
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let replay = Arc::new(Replay::new(layout, frames, args.rate_hz));
    let server = ViewServer::bind(&format!("127.0.0.1:{}", args.port))?;
    match server.local_addr() {
        Some(addr) => println!("viewer: http://{addr}/ (Ctrl-C to stop)"),
        None => println!("viewer: listening (Ctrl-C to stop)"),
    }
    server.serve(replay, args.speed);
    Ok(())
}
