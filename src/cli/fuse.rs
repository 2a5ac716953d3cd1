//! `skelfuse fuse`: a session folder in, the fused skeleton and its joint
//! angles out, with the paper's Table 1 and Figure 2 when the session has a
//! gold standard.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};

use skelfuse::events::EventSettings;
use skelfuse::fused::{fuse_folder, EventRequest, Exports, FrameChoice, Progress};
use skelfuse::fusion::camera_aid::CameraAidPass;
use skelfuse::pipeline::{FilterChoice, FuseOptions, OptionsError, STAGES};

/// Fuse a session (the paper's method): writes angles.csv, kinect_angles.csv,
/// skeleton.csv, kinect_skeleton.csv, orientations.csv (camera frame), skeletons.png
/// (Figure 3) and, with a reference.csv, report.md, report.json, report.html,
/// angles.png and bland_altman.png; with --events also events.csv; with
/// --c3d, --bvh and --opensim also fused.c3d, fused.bvh and the OpenSim files, in the
/// lab frame unless --frame camera; manifest.json last (each file's SHA-256:
/// its absence means the run did not finish).
#[derive(ClapArgs)]
pub struct Args {
    /// The session folder (session.toml, imu/, kinect.csv[, reference.csv]).
    session: PathBuf,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Orientation filter of every sensor [default: vqf; madgwick with
    /// --method paper].
    #[arg(long, value_enum)]
    filter: Option<Filter>,
    /// Madgwick gain beta, rad/s.
    #[arg(long, default_value_t = FuseOptions::default().beta)]
    beta: f64,
    /// `paper`: the method as published (stand bones, raw gyros); `full`:
    /// with skelfuse's calibrations.
    #[arg(long, value_enum, default_value_t = Method::Full)]
    method: Method,
    /// Drift correction of each limb sensor from the camera's view of its
    /// bone: `auto` (forward–backward, applied to each sensor whose
    /// correction exceeds the camera's own spread of a bone's direction, so
    /// long recordings get it and a clean minute does not), `smoothed`
    /// (forward–backward, always), `causal` (what a live view can do,
    /// always), or `off`.
    #[arg(long, value_enum, default_value_t = CameraAid::Auto)]
    camera_aid: CameraAid,
    /// Do not fit the knees' and elbows' hinge axes (the fitted bones are
    /// then not held perpendicular to them, and the knees' stand prior
    /// works in the plane of the bones, and each segment keeps the
    /// heading the camera gave it).
    #[arg(long)]
    no_hinge: bool,
    /// Keep each knee's and elbow's two sensors on the headings the camera
    /// gave each, instead of one heading for both through their hinge
    /// axis.
    #[arg(long)]
    no_hinge_heading: bool,
    /// Take the torso joint from the camera alone (default: fused with the
    /// torso sensor's acceleration).
    #[arg(long)]
    no_torso_fusion: bool,
    /// Keep the stand's bones instead of fitting them over the session.
    #[arg(long)]
    no_bone_fit: bool,
    /// Keep the gyro bias instead of removing the plank's.
    #[arg(long)]
    no_gyro_bias: bool,
    /// Also detect key events (landings on every sensor, impacts on the
    /// shank sensors) and write events.csv.
    #[arg(long)]
    events: bool,
    /// With --events: the trial is a kick, also detect ball contacts (the
    /// kicking shank's angular-rate peak).
    #[arg(long, requires = "events")]
    kick: bool,
    /// Impact threshold for --events, m/s².
    #[arg(long, default_value_t = EventSettings::default().impact_threshold_m_s2)]
    impact_threshold: f64,
    /// With --events: a sensor (by its manifest name) whose acceleration
    /// spikes above --impact-threshold are reported as impacts; repeat for
    /// several. Default: the shank sensors (foot strikes).
    #[arg(long = "impact-sensor", value_name = "NAME", requires = "events")]
    impact_sensors: Vec<String>,
    /// Take the stand's knee and elbow angles as the skeleton shows them,
    /// even when the manifest declares a neutral stand.
    #[arg(long)]
    no_stand_prior: bool,
    /// Take each arm bone's direction in its sensor's frame from the camera
    /// alone, without weighing it against the protocol's mounting (sensor
    /// x along the bone).
    #[arg(long)]
    no_mounting_prior: bool,
    /// After a sensor's radio drop-out (longer than its filter bridges),
    /// leave its orientation as the filter resumes it instead of re-running
    /// its tilt forward and backward and turning its heading onto the camera and its
    /// joint partner.
    #[arg(long)]
    no_dropout_recovery: bool,
    /// Keep each side's own fitted bone lengths instead of giving a bone
    /// and its other side's one the mean of the two (for a subject whose
    /// sides truly differ, e.g. a leg-length inequality).
    #[arg(long)]
    asymmetric_bones: bool,
    /// Print each step's wall time to stderr as it ends (where a long
    /// session's time goes).
    #[arg(long)]
    timings: bool,
    #[command(flatten)]
    exports: ExportArgs,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Filter {
    /// Madgwick 6-axis (the paper's).
    Madgwick,
    /// VQF 6-axis.
    Vqf,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CameraAid {
    Auto,
    Off,
    Causal,
    Smoothed,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Method {
    Paper,
    Full,
}

impl Args {
    fn options(&self) -> Result<FuseOptions> {
        let base = match self.method {
            Method::Paper => FuseOptions::paper(),
            Method::Full => FuseOptions::default(),
        };
        let base = match self.no_bone_fit {
            true => base.without_bone_fit(),
            false => base,
        };
        let options = FuseOptions {
            beta: self.beta,
            filter: match self.filter {
                None => base.filter,
                Some(Filter::Madgwick) => FilterChoice::Madgwick,
                Some(Filter::Vqf) => FilterChoice::Vqf,
            },
            plank_gyro_bias: base.plank_gyro_bias && !self.no_gyro_bias,
            stand_prior: base.stand_prior && !self.no_stand_prior,
            mounting_prior: base.mounting_prior && !self.no_mounting_prior,
            hinge_axes: base.hinge_axes && !self.no_hinge,
            hinge_heading: base.hinge_heading && !self.no_hinge && !self.no_hinge_heading,
            torso_fusion: base.torso_fusion && !self.no_torso_fusion,
            recover_dropouts: base.recover_dropouts && !self.no_dropout_recovery,
            symmetric_bones: base.symmetric_bones && !self.asymmetric_bones,
            camera_aid: match self.camera_aid {
                CameraAid::Auto => base.camera_aid,
                CameraAid::Off => None,
                CameraAid::Causal => Some(CameraAidPass::Causal),
                CameraAid::Smoothed => Some(CameraAidPass::Smoothed),
            },
            camera_aid_min_deg: match self.camera_aid {
                CameraAid::Auto => base.camera_aid_min_deg,
                _ => 0.0,
            },
            ..base
        };
        options.validate().map_err(|e| match e {
            OptionsError::NeedsBoneFit { .. } => anyhow::anyhow!(
                "--camera-aid turns each sensor toward its bone as fitted over the session: it needs the bone fit (--method full, without --no-bone-fit)"
            ),
            OptionsError::OutOfRange { name: "beta", value, .. } => {
                anyhow::anyhow!("--beta must be a finite number ≥ 0, got {value}")
            }
            other => anyhow::Error::new(other),
        })?;
        Ok(options)
    }
}

pub fn run(args: Args) -> Result<()> {
    let options = args.options()?;
    if !(args.impact_threshold.is_finite() && args.impact_threshold > 0.0) {
        anyhow::bail!(
            "--impact-threshold must be > 0 m/s², got {}",
            args.impact_threshold
        );
    }
    let events = args.events.then(|| EventRequest {
        impact_threshold_m_s2: args.impact_threshold,
        impact_sensors: (!args.impact_sensors.is_empty()).then(|| args.impact_sensors.clone()),
        kick: args.kick,
    });
    let bar = progress_bar();
    let mut show = show_on(&bar);
    let mut timings = StepTimings::new(args.timings);
    fuse_folder(
        &args.session,
        &args.out,
        &options,
        events.as_ref(),
        &Exports::from(&args.exports),
        &mut |p| {
            timings.see(&p, &bar);
            show(p)
        },
    )?;
    timings.end(&bar);
    bar.finish_and_clear();
    eprintln!("{} -> {}", args.session.display(), args.out.display());
    Ok(())
}

/// The files beyond fuse's own that other tools open (flags of `fuse` and
/// `study`).
#[derive(Debug, Clone, Copy, Default, ClapArgs)]
pub struct ExportArgs {
    /// Also write fused.c3d (joint positions in mm, z up in the lab frame,
    /// knee and elbow angles as RKneeAngles... pseudo-points, with --events
    /// the events) for Nexus, Mokka, Visual3D and OpenSim.
    #[arg(long)]
    pub c3d: bool,
    /// With --c3d: also every sensor's raw signals as analog channels
    /// (RF_ACC_X ... m/s^2, RF_GYR_X ... rad/s, in the sensor's axes), one
    /// sample a frame on the session clock, NaN where the sensor had none.
    #[arg(long, requires = "c3d")]
    pub c3d_imu: bool,
    /// Also write fused.bvh: the fused skeleton as a BVH animation
    /// (centimetres, y up, ZXY Euler angles, rest pose at the stand) for
    /// Blender, MotionBuilder and BVH viewers, and fused_bvh_filled.csv (the
    /// frames a joint was carried over: BVH has no gaps).
    #[arg(long)]
    pub bvh: bool,
    /// Also write OpenSim's files: fused.trc (joints as markers, mm, NaN
    /// where unknown), fused_angles.mot (knee_angle_r/l, elbow_flex_r/l as
    /// in the Rajagopal 2015 model: trimmed to known rows, gaps filled
    /// linearly and listed in fused_angles_filled.csv) and
    /// fused_orientations.sto (each sensor's orientation as OpenSense reads
    /// IMU data).
    #[arg(long)]
    pub opensim: bool,
    /// The exports' frame: `lab` (floor at the feet at the stand, vertical
    /// from the sensors' gravity, x forward the subject's facing; z up in
    /// C3D, y up in the OpenSim files and BVH) or `camera` (the camera's,
    /// y up, as skeleton.csv). skeleton.csv and the CSVs stay in the camera
    /// frame either way.
    #[arg(long, value_enum, default_value_t = FrameArg::Lab)]
    pub frame: FrameArg,
}

/// `--frame`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameArg {
    #[default]
    Lab,
    Camera,
}

impl From<&ExportArgs> for Exports {
    fn from(a: &ExportArgs) -> Self {
        Exports {
            c3d: a.c3d,
            c3d_imu: a.c3d_imu,
            bvh: a.bvh,
            opensim: a.opensim,
            frame: match a.frame {
                FrameArg::Lab => FrameChoice::Lab,
                FrameArg::Camera => FrameChoice::Camera,
            },
        }
    }
}

/// `--timings`: each step's wall time, said when the next one starts.
struct StepTimings {
    on: bool,
    step: Option<(String, Instant)>,
}

impl StepTimings {
    fn new(on: bool) -> Self {
        Self { on, step: None }
    }

    fn see(&mut self, progress: &Progress<'_>, bar: &ProgressBar) {
        let name = match progress {
            Progress::Reading(_) => "reading the session",
            Progress::Stage(stage) => stage,
            Progress::Writing => "writing results",
            Progress::Within(_) => return,
        };
        self.say(bar);
        self.step = Some((name.to_string(), Instant::now()));
    }

    fn end(&mut self, bar: &ProgressBar) {
        self.say(bar);
        self.step = None;
    }

    fn say(&self, bar: &ProgressBar) {
        if let (true, Some((name, start))) = (self.on, &self.step) {
            bar.suspend(|| eprintln!("{:8.3} s  {name}", start.elapsed().as_secs_f64()));
        }
    }
}

/// Units of the bar per step: a step's own progress moves it within them.
const BAR_UNITS_PER_STEP: u64 = 100;

/// The stages of one session's fusion and the writing, for a user
/// watching one session.
pub fn progress_bar() -> ProgressBar {
    let bar = ProgressBar::new((STAGES as u64 + 1) * BAR_UNITS_PER_STEP);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {percent:>3}% {msg}") {
        bar.set_style(style);
    }
    bar
}

/// `progress` for [`fuse_folder`] on `bar`, cleared when the set is written.
pub fn show_on(bar: &ProgressBar) -> impl FnMut(Progress<'_>) + '_ {
    // Where the current step starts on the bar.
    let mut step_start = 0;
    let mut steps = 0;
    move |p| match p {
        Progress::Reading(dir) => bar.set_message(format!("reading {}", dir.display())),
        Progress::Stage(stage) => {
            step_start = steps.min(STAGES as u64) * BAR_UNITS_PER_STEP;
            steps += 1;
            bar.set_message(stage.to_string());
            bar.set_position(step_start);
        }
        Progress::Within(done) => {
            bar.set_position(step_start + (done.clamp(0.0, 1.0) * BAR_UNITS_PER_STEP as f64) as u64)
        }
        Progress::Writing => {
            step_start = STAGES as u64 * BAR_UNITS_PER_STEP;
            bar.set_message("writing results");
            bar.set_position(step_start);
        }
    }
}
