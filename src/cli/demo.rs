//! `skelfuse demo`: the whole method in one command on a real clip that
//! ships inside the binary (CMU subject 11 kicking a ball): simulate a
//! session with realistic sensor and camera errors, fuse it, score it
//! against the truth, and say what the files are.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};

use skelfuse::atomic::write_atomically;
use skelfuse::mocap::asf_amc::{asf_amc_clip, parse_amc, parse_asf, Units, CMU_FRAME_TIME_S};
use skelfuse::pipeline::FuseOptions;
use skelfuse::report::session::render_markdown;
use skelfuse::results::output_set::{OutputSet, RunInfo};
use skelfuse::sim::{write_simulator, Preset, SimSettings, Simulator};

use skelfuse::fused::{fuse_folder, EventRequest, Exports};

use super::fuse::{progress_bar, show_on};

/// The bundled clip (assets/mocap: obtained from mocap.cs.cmu.edu, created
/// with funding from NSF EIA-0196217). In the binary, so the demo runs from
/// any folder.
const ASF: &str = include_str!("../../assets/mocap/11.asf");
const AMC: &str = include_str!("../../assets/mocap/11_01.amc");

/// Run the whole method on a bundled real motion: simulate a session (nine
/// IMUs and a Kinect with realistic errors) from CMU motion capture of a
/// kick, fuse it, and print the paper's Table 1 against the truth.
#[derive(ClapArgs)]
pub struct Args {
    /// Where the session and the results go.
    #[arg(long, default_value = "skelfuse-demo")]
    out: PathBuf,
    /// Seed of the simulated errors.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Sensor and camera model: clean, realistic, hard or wireless (realistic
    /// sensors streaming over a radio that drops out for seconds).
    #[arg(long, default_value = "realistic", value_parser = parse_preset)]
    preset: Preset,
    /// Length of the kicking phase, seconds.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
}

pub fn run(args: Args) -> Result<()> {
    let skeleton = parse_asf(ASF, "assets/mocap/11.asf")?;
    let motion = parse_amc(AMC, "assets/mocap/11_01.amc", &skeleton)?;
    let clip = asf_amc_clip(&skeleton, &motion, Units::Detect, CMU_FRAME_TIME_S)?;
    let settings = SimSettings {
        preset: args.preset,
        seed: args.seed,
        duration_s: Some(args.duration),
        ..SimSettings::default()
    };
    let session_dir = args.out.join(SESSION);
    let results = args.out.join("fused");
    let sim = Simulator::new(&clip, &settings).context("simulating the demo session")?;
    let bar = ProgressBar::new(sim.work_units());
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {percent}% {msg}") {
        bar.set_style(style);
    }
    bar.set_message(format!("simulating {}", session_dir.display()));
    write_simulator(sim, &session_dir, &|n| bar.inc(n))?;
    bar.finish_and_clear();
    let fuse_bar = progress_bar();
    let report = fuse_folder(
        &session_dir,
        &results,
        &FuseOptions::default(),
        Some(&EventRequest::new(true)),
        &Exports {
            c3d: true,
            bvh: true,
            opensim: true,
            ..Exports::default()
        },
        &mut show_on(&fuse_bar),
    )?
    .context("the simulated session has no reference.csv")?;
    fuse_bar.finish_and_clear();
    let guide = guide(&args);
    let mut set = OutputSet::begin(&args.out)?;
    write_atomically(&set.file("README.txt"), |w| w.write_all(guide.as_bytes()))?;
    set.finish(&RunInfo {
        input: "assets/mocap/11.asf + 11_01.amc (bundled)".into(),
        options: serde_json::json!({
            "preset": args.preset.to_string(),
            "seed": args.seed,
            "duration_s": args.duration,
        }),
    })?;
    let table = render_markdown(&report);
    // The tables, not the long notes: those are in report.md.
    let tables = table.split("\n## Scored interval").next().unwrap_or(&table);
    println!("{tables}");
    println!("{guide}");
    Ok(())
}

/// The simulated session's folder name in `--out`.
const SESSION: &str = "kick_cmu11_01";

fn guide(args: &Args) -> String {
    let out = args.out.display();
    format!(
        "What you are looking at
=======================
A subject (real motion capture of a kick, CMU subject 11) wore nine IMUs and
stood in front of a Kinect; the recording was simulated with realistic
errors (preset {preset}, seed {seed}): own clocks, drift, noise, gyro bias,
dropped samples, mounting misalignment; Kinect jitter, noise, outliers,
occlusion, a tracking loss, wrong-direction knees. Following the paper: the
sensors lie on a plank, are strapped on, the subject stands still, jumps five
times (to synchronise the clocks), then kicks.

The tables compare each joint's flexion with the truth over the kicks: RMSE
in degrees and correlation C, for the fused skeleton (IMUs + Kinect) and for
the Kinect alone, then the angular velocities in deg/s.

{out}/{SESSION}/
    the session as a real recording would be: session.toml, imu/*.csv,
    kinect.csv, reference.csv (the truth's angles, the gold standard)
{out}/{SESSION}.truth/
    what really happened, for checking (fuse never reads it)
{out}/fused/
    skelfuse fuse's results: angles.csv, kinect_angles.csv, skeleton.csv,
    kinect_skeleton.csv (the camera's own joints), orientations.csv,
    report.html (the report with its figures, for the browser and print),
    skeletons.png (the paper's Figure 3: fused and Kinect skeletons at the
    Kinect's worst instants), events.csv (jump landings, impacts, foot contacts,
    toe-offs and the kicks' ball contacts, each with the angles, angular
    velocities and joint positions at its instant), report.md, report.json,
    angles.png (the paper's Figure 2, events marked), bland_altman.png
    (each joint's error against its size, with the bias and the 95 %
    limits of agreement), and for other tools, in the lab frame (floor
    at the feet at the stand): fused.c3d (joints, knee and elbow angles,
    events: Nexus, Mokka, Visual3D, OpenSim), fused.bvh (the skeleton
    animated: Blender, BVH viewers; centimetres), and for OpenSim
    fused.trc (joints as markers), fused_angles.mot (knee_angle_r/l,
    elbow_flex_r/l) and fused_orientations.sto (OpenSense's IMU layout);
    manifest.json, written last, lists each file with its SHA-256 (a
    folder without it holds a run that did not finish)

Next: open {out}/fused/report.html in a browser (the tables and figures), watch it with
  skelfuse view {out}/fused
(then open the address it prints), or run
  skelfuse fuse {out}/{SESSION} --out {out}/paper --method paper
to see the paper's method as published on the same data. To see it live,
as devices would stream it, in two terminals:
  skelfuse live --manifest {out}/{SESSION}/session.toml --record {out}/live --token-file {out}/live.token
  skelfuse send {out}/{SESSION} --to 127.0.0.1:9000 --token-file {out}/live.token
(open the viewer address the first prints; it calibrates after the jumps).
",
        preset = args.preset,
        seed = args.seed,
    )
}
