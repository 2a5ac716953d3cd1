//! `skelfuse simulate`: a motion-capture clip in, a simulated session out
//! (with its truth in `OUT.truth/` beside it).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};

use skelfuse::mocap::asf_amc::read_asf_amc;
use skelfuse::mocap::bvh::read_bvh;
use skelfuse::session::StandPose;
use skelfuse::sim::truth_files::truth_dir;
use skelfuse::sim::{write_simulator, Preset, SimSettings, Simulator};

/// Simulate a session (IMUs, Kinect, reference angles, truth) from real
/// motion capture, following the paper's protocol: plank, sensor mounting,
/// neutral stand, five jumps, the motion (looped to --duration), a final
/// stand.
#[derive(ClapArgs)]
pub struct Args {
    /// The motion: a BVH file, or an AMC file together with --asf.
    #[arg(long)]
    motion: PathBuf,
    /// The ASF skeleton of an AMC motion.
    #[arg(long)]
    asf: Option<PathBuf>,
    /// Output session folder (created if missing); the truth goes to
    /// OUT.truth beside it.
    #[arg(long)]
    out: PathBuf,
    /// Seed of every random draw: the same seed gives the same files.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Sensor and camera model: clean, realistic, hard, wireless or varied (realistic devices on subjects with their own stand angles, carrying angle and proportions); wireless: realistic
    /// sensors streaming over a radio that drops out for seconds).
    #[arg(long, default_value = "realistic", value_parser = parse_preset)]
    preset: Preset,
    /// Length of the motion phase, seconds (the clip is looped with
    /// cross-fades); default: the clip once, or whole loops up to 20 s.
    #[arg(long)]
    duration: Option<f64>,
    /// The pose held in the stand: neutral (relaxed), or n-pose (knees and
    /// elbows held straight on purpose; written as `stand_pose = "n-pose"`)
    #[arg(long, default_value = "neutral", value_parser = parse_stand_pose)]
    stand_pose: StandPose,
}

fn parse_stand_pose(s: &str) -> Result<StandPose, String> {
    match s {
        "neutral" => Ok(StandPose::Neutral),
        "n-pose" => Ok(StandPose::NPose),
        _ => Err(format!("'{s}' is not a stand pose (neutral, n-pose)")),
    }
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
}

pub fn run(args: Args) -> Result<()> {
    let clip = match &args.asf {
        Some(asf) => read_asf_amc(asf, &args.motion)?,
        None if has_extension(&args.motion, "amc") => bail!(
            "{}: an AMC file needs its ASF skeleton (--asf FILE)",
            args.motion.display()
        ),
        None => read_bvh(&args.motion)?,
    };
    let settings = SimSettings {
        preset: args.preset,
        seed: args.seed,
        duration_s: args.duration,
        stand_pose: args.stand_pose,
        ..SimSettings::default()
    };
    let sim = Simulator::new(&clip, &settings)
        .with_context(|| format!("simulating from {}", args.motion.display()))?;
    let bar = ProgressBar::new(sim.work_units());
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {percent}% {msg} ({eta} left)") {
        bar.set_style(style);
    }
    bar.set_message(format!("writing {}", args.out.display()));
    let info = write_simulator(sim, &args.out, &|n| bar.inc(n))?;
    bar.finish_and_clear();
    let session = |k: &str| info.phases_session_s.get(k).copied().unwrap_or([0.0; 2]);
    eprintln!(
        "{} -> {} (preset {}, seed {}): motion {:.1} s, session {:.1}..{:.1} s; truth in {}",
        args.motion.display(),
        args.out.display(),
        info.preset,
        info.seed,
        session("motion")[1] - session("motion")[0],
        session("plank")[0],
        session("end_stand")[1],
        truth_dir(&args.out).display()
    );
    Ok(())
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension()
        .is_some_and(|e| e.to_string_lossy().eq_ignore_ascii_case(ext))
}
