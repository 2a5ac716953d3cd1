//! `skelfuse fuse`: a session folder in, the fused skeleton and its joint
//! angles out, with the paper's Table 1 and Figure 2 when the session has a
//! gold standard.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args as ClapArgs;
use indicatif::{ProgressBar, ProgressStyle};

use nalgebra::{Quaternion, UnitQuaternion};
use skelfuse::angles::velocity::VelocitySettings;
use skelfuse::eval::angles::{agreement_pairs, score, AngleSeries, ScoreOptions};
use skelfuse::events::contacts::ContactSettings;
use skelfuse::events::kicks::KickSettings;
use skelfuse::events::EventSettings;
use skelfuse::formats::angles_csv::write_angles_csv;
use skelfuse::formats::bland_altman::{plot_bland_altman_png, Agreement, AgreementPanel};
use skelfuse::formats::bvh_export::{fused_skeleton_bvh, write_bvh, FUSED_BVH_METRES_PER_UNIT};
use skelfuse::formats::c3d_export::{fused_c3d, C3dEvent};
use skelfuse::formats::events_csv::write_events_csv;
use skelfuse::formats::opensim::{
    opensense_imu_name, write_mot, write_orientations_sto, write_trc, SensorOrientations,
};
use skelfuse::formats::plot::panel_title;
use skelfuse::formats::plot::{flexion_panels, plot_angles_png, Marker, PlotOptions};
use skelfuse::formats::report::gait_report;
use skelfuse::formats::report::{write_report, Report};
use skelfuse::formats::skeleton_csv::write_skeleton_csv;
use skelfuse::fusion::camera_aid::CameraAidPass;
use skelfuse::pipeline::gait::{ball_contact_rows, gait_event_rows, session_gait};
use skelfuse::pipeline::{
    fuse, session_events, with_velocities, EventRow, FilterChoice, FuseOptions, FuseOutput,
};
use skelfuse::session::{read_session, Session, REFERENCE_COLUMNS};
use skelfuse::skeleton::Segment;

/// Fuse a session (the paper's method): writes angles.csv, kinect_angles.csv,
/// skeleton.csv, orientations.csv and, with a reference.csv, report.md, report.json,
/// angles.png and bland_altman.png; with --events also events.csv; with --c3d, --bvh and
/// --opensim also fused.c3d, fused.bvh and the OpenSim files.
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
    /// bone: `smoothed` (forward–backward, offline), `causal` (what a live
    /// view can do), or `off` (default: on a minute-long recording the
    /// camera's errors outweigh the drift it would remove).
    #[arg(long, value_enum, default_value_t = CameraAid::Off)]
    camera_aid: CameraAid,
    /// Do not fit the knees' and elbows' hinge axes (the fitted bones are
    /// then not held perpendicular to them, and the knees' stand prior
    /// works in the plane of the bones).
    #[arg(long)]
    no_hinge: bool,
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
    #[command(flatten)]
    exports: Exports,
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
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            anyhow::bail!("--beta must be a finite number ≥ 0, got {}", self.beta);
        }
        let base = match self.method {
            Method::Paper => FuseOptions::paper(),
            Method::Full => FuseOptions::default(),
        };
        let fit_bones = base.fit_bones && !self.no_bone_fit;
        if self.camera_aid != CameraAid::Off && !fit_bones {
            anyhow::bail!(
                "--camera-aid turns each sensor toward its bone as fitted over the session: it needs the bone fit (drop --no-bone-fit / --method paper)"
            );
        }
        Ok(FuseOptions {
            beta: self.beta,
            filter: match self.filter {
                None => base.filter,
                Some(Filter::Madgwick) => FilterChoice::Madgwick,
                Some(Filter::Vqf) => FilterChoice::Vqf,
            },
            fit_bones,
            plank_gyro_bias: base.plank_gyro_bias && !self.no_gyro_bias,
            stand_prior: base.stand_prior && !self.no_stand_prior,
            mounting_prior: base.mounting_prior && !self.no_mounting_prior,
            hinge_axes: base.hinge_axes && !self.no_hinge,
            torso_fusion: base.torso_fusion && !self.no_torso_fusion,
            recover_dropouts: base.recover_dropouts && !self.no_dropout_recovery,
            camera_aid: match self.camera_aid {
                CameraAid::Off => None,
                CameraAid::Causal => Some(CameraAidPass::Causal),
                CameraAid::Smoothed => Some(CameraAidPass::Smoothed),
            },
            ..base
        })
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
    fuse_folder(
        &args.session,
        &args.out,
        &options,
        events.as_ref(),
        &args.exports,
        &progress_bar(),
    )?;
    eprintln!("{} -> {}", args.session.display(), args.out.display());
    Ok(())
}

/// The files beyond fuse's own that other tools open (flags of `fuse` and
/// `study`).
#[derive(Debug, Clone, Copy, Default, ClapArgs)]
pub struct Exports {
    /// Also write fused.c3d (joint positions in mm, knee and elbow angles
    /// as RKneeAngles... pseudo-points, with --events the events) for
    /// Nexus, Mokka, Visual3D and OpenSim.
    #[arg(long)]
    pub c3d: bool,
    /// Also write fused.bvh: the fused skeleton as a BVH animation
    /// (centimetres, ZXY Euler angles, rest pose at the stand) for Blender,
    /// MotionBuilder and BVH viewers.
    #[arg(long)]
    pub bvh: bool,
    /// Also write OpenSim's files: fused.trc (joints as markers, mm),
    /// fused_angles.mot (knee and elbow angles) and fused_orientations.sto
    /// (each sensor's orientation as OpenSense reads IMU data).
    #[arg(long)]
    pub opensim: bool,
}

/// What `--events` asks for.
pub struct EventRequest {
    /// Acceleration norm above which a spike is an impact, m/s².
    pub impact_threshold_m_s2: f64,
    /// The sensors whose impacts are reported; `None`: the shank sensors.
    pub impact_sensors: Option<Vec<String>>,
    /// The trial is a kick: ball contacts too.
    pub kick: bool,
}

impl EventRequest {
    /// The default events, with or without ball contacts.
    pub fn new(kick: bool) -> Self {
        Self {
            impact_threshold_m_s2: EventSettings::default().impact_threshold_m_s2,
            impact_sensors: None,
            kick,
        }
    }

    /// The impact sensors by name: the chosen ones, each of which must be
    /// in the session, or the shank sensors.
    fn impact_sensors(&self, session: &Session) -> Result<Vec<String>> {
        let Some(chosen) = &self.impact_sensors else {
            return Ok(session
                .imus
                .iter()
                .filter(|r| matches!(r.segment, Segment::RightShank | Segment::LeftShank))
                .map(|r| r.name.clone())
                .collect());
        };
        for name in chosen {
            if session.sensor(name).is_none() {
                let known: Vec<&str> = session.imus.iter().map(|r| r.name.as_str()).collect();
                anyhow::bail!(
                    "--impact-sensor {name}: the session has no sensor of that name (it has {})",
                    known.join(", ")
                );
            }
        }
        Ok(chosen.clone())
    }
}

/// Fuses the session in `session_dir` and writes every output into `out`;
/// with `events` also events.csv, and the `exports` asked for. Returns the
/// report when the session has a reference. Used by `fuse`, `demo` and
/// `study`; `bar` shows the stages (hidden when sessions run side by side).
pub fn fuse_folder(
    session_dir: &Path,
    out: &Path,
    options: &FuseOptions,
    events: Option<&EventRequest>,
    exports: &Exports,
    bar: &ProgressBar,
) -> Result<Option<Report>> {
    bar.set_message(format!("reading {}", session_dir.display()));
    let session = read_session(session_dir)?;
    // A misspelt sensor is refused before the fusion's work.
    let impact_sensors = events.map(|e| e.impact_sensors(&session)).transpose()?;
    let output = fuse(&session, options, &mut |stage| {
        bar.inc(1);
        bar.set_message(stage.to_string());
    })
    .with_context(|| format!("fusing {}", session_dir.display()))?;
    // Everything that can fail on the data is done before anything is
    // written, so a failed run leaves no partial result set.
    let report = match &session.reference {
        Some(reference) => {
            let reference = with_velocities(
                AngleSeries::from(reference.clone()),
                &VelocitySettings::default(),
            );
            let report = evaluate(&output, &reference, session_dir)?;
            Some((reference, report))
        }
        None => None,
    };
    let events = events.zip(impact_sensors).map(|(request, impact_sensors)| {
        let settings = EventSettings {
            impact_threshold_m_s2: request.impact_threshold_m_s2,
            impact_sensors,
            ..EventSettings::default()
        };
        // Gait (issue 6): foot contacts on the shanks beside the impacts.
        let legs = session_gait(&session, &output, &ContactSettings::default());
        let mut rows = session_events(&session, &output, &settings);
        rows.extend(gait_event_rows(&session, &output, &legs));
        if request.kick {
            rows.extend(ball_contact_rows(
                &session,
                &output,
                &KickSettings::default(),
            ));
        }
        rows.sort_by(|a, b| a.event.time_s.total_cmp(&b.event.time_s));
        (rows, gait_report(&legs))
    });
    // --c3d: built in memory first, so a trial the format cannot hold
    // fails before any output is written.
    let c3d = exports
        .c3d
        .then(|| {
            let c3d_events: Option<Vec<C3dEvent>> = events.as_ref().map(|(rows, _)| {
                let side = |name: &str| session.sensor(name).and_then(|r| r.segment.side());
                rows.iter()
                    .map(|r| C3dEvent::from_row(r, side(&r.event.sensor)))
                    .collect()
            });
            fused_c3d(
                &output.angles.time_s,
                &output.skeleton,
                &output.angles,
                c3d_events.as_deref(),
            )
        })
        .transpose()?;
    // --bvh: made before anything is written, like every step that can fail.
    let bvh = exports
        .bvh
        .then(|| {
            fused_skeleton_bvh(
                &output.angles.time_s,
                &output.skeleton,
                output.reference.time_s(),
            )
        })
        .transpose()?;
    bar.set_message("writing results");
    write_outputs(out, &output)?;
    if let Some((rows, _)) = &events {
        write_events_csv(&out.join("events.csv"), rows)?;
    }
    if let Some(file) = &c3d {
        file.write(&out.join("fused.c3d"))?;
    }
    if let Some(bvh) = &bvh {
        write_bvh(&out.join("fused.bvh"), bvh, FUSED_BVH_METRES_PER_UNIT)?;
    }
    if exports.opensim {
        write_opensim(out, &session, &output)?;
    }
    let Some((reference, mut report)) = report else {
        bar.finish_and_clear();
        return Ok(None);
    };
    if let Some((_, gait)) = &events {
        report.gait = gait.clone();
    }
    write_report(out, &report)?;
    // Figure 2 shows the scored motion, where the comparison means something.
    let (from, to) = output.motion_s;
    let (fused, kinect, reference) = (
        output.angles.between(from, to),
        output.kinect_angles.between(from, to),
        reference.between(from, to),
    );
    let sources = [
        ("fused", &fused),
        ("Kinect", &kinect),
        ("reference", &reference),
    ];
    let plot = PlotOptions {
        title: Some(format!(
            "{}: fused vs Kinect vs reference",
            session_name(session_dir)
        )),
        markers: events
            .as_ref()
            .map(|(rows, _)| event_markers(rows, (from, to), &session))
            .unwrap_or_default(),
        ..PlotOptions::default()
    };
    plot_angles_png(&out.join("angles.png"), &flexion_panels(&sources), &plot)?;
    plot_bland_altman_png(
        &out.join("bland_altman.png"),
        &agreement_panels(&output, &reference, &report),
        &format!(
            "{}: agreement with the reference (Bland–Altman)",
            session_name(session_dir)
        ),
        (1600, 1000),
    )?;
    bar.finish_and_clear();
    Ok(Some(report))
}

/// The Bland–Altman panels: per flexion angle, fused and Kinect against the
/// reference over the scored motion, with the report's bias and limits.
fn agreement_panels(
    output: &FuseOutput,
    reference: &AngleSeries,
    report: &Report,
) -> Vec<AgreementPanel> {
    let series = [("fused", &output.angles), ("Kinect", &output.kinect_angles)];
    REFERENCE_COLUMNS
        .iter()
        .filter_map(|&column| {
            let truth = reference.column(column)?;
            let methods = series
                .iter()
                .filter_map(|&(name, angles)| {
                    let score = report
                        .methods
                        .iter()
                        .find(|m| m.name == name)?
                        .scores
                        .iter()
                        .find(|s| s.column == column)?;
                    Some(Agreement {
                        method: name.to_string(),
                        pairs: agreement_pairs(
                            (&angles.time_s, angles.column(column)?),
                            (&reference.time_s, truth),
                            Some(output.motion_s),
                        ),
                        bias_deg: score.mean_offset_deg,
                        limits_deg: score.limits_of_agreement_deg,
                    })
                })
                .collect();
            Some(AgreementPanel {
                title: panel_title(column),
                methods,
            })
        })
        .collect()
}

/// Events as plot markers on the flexion panel of the joint their sensor's
/// segment moves; events of the torso sensor on every panel.
fn event_markers(rows: &[EventRow], (from, to): (f64, f64), session: &Session) -> Vec<Marker> {
    let panel = |sensor: &str| {
        let segment = session.imus.iter().find(|r| r.name == sensor)?.segment;
        let joint = match segment {
            Segment::RightShank | Segment::RightThigh => "right knee",
            Segment::LeftShank | Segment::LeftThigh => "left knee",
            Segment::RightUpperArm | Segment::RightForearm => "right elbow",
            Segment::LeftUpperArm | Segment::LeftForearm => "left elbow",
            _ => return None,
        };
        Some(format!("{joint} flexion"))
    };
    rows.iter()
        .filter(|r| r.event.time_s >= from && r.event.time_s <= to)
        .map(|r| Marker {
            time_s: r.event.time_s,
            label: r.event.kind.as_str().to_string(),
            panel: panel(&r.event.sensor),
        })
        .collect()
}

/// The stages of one session's fusion, for a user watching one session.
pub fn progress_bar() -> ProgressBar {
    let bar = ProgressBar::new(7);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} {msg}") {
        bar.set_style(style);
    }
    bar
}

fn write_outputs(out: &Path, output: &FuseOutput) -> Result<()> {
    write_angles_csv(&out.join("angles.csv"), &output.angles)?;
    write_angles_csv(&out.join("kinect_angles.csv"), &output.kinect_angles)?;
    write_angles_csv(&out.join("orientations.csv"), &output.orientations)?;
    write_skeleton_csv(
        &out.join("skeleton.csv"),
        &output.angles.time_s,
        &output.skeleton,
    )?;
    Ok(())
}

/// OpenSim's files (`formats::opensim`): the joints as markers, the angles
/// without their velocities (a .mot holds coordinates), the orientations
/// under OpenSense's IMU names.
fn write_opensim(out: &Path, session: &Session, output: &FuseOutput) -> Result<()> {
    let time_s = &output.angles.time_s;
    write_trc(&out.join("fused.trc"), time_s, &output.skeleton)?;
    let angles = AngleSeries {
        time_s: time_s.clone(),
        columns: output
            .angles
            .columns
            .iter()
            .filter(|(name, _)| !name.ends_with("_velocity_dps"))
            .cloned()
            .collect(),
    };
    write_mot(&out.join("fused_angles.mot"), &angles)?;
    let sensors: Vec<SensorOrientations<'_>> = session
        .imus
        .iter()
        .filter_map(|r| {
            let part = |p: &str| output.orientations.column(&format!("{}_{p}", r.name));
            let (w, x, y, z) = (part("qw")?, part("qx")?, part("qy")?, part("qz")?);
            let rotation = (0..time_s.len())
                .map(|k| {
                    let q = Quaternion::new(w[k], x[k], y[k], z[k]);
                    q.coords
                        .iter()
                        .all(|c| c.is_finite())
                        .then(|| UnitQuaternion::from_quaternion(q))
                })
                .collect();
            Some(SensorOrientations {
                name: opensense_imu_name(r.segment),
                rotation,
            })
        })
        .collect();
    write_orientations_sto(&out.join("fused_orientations.sto"), time_s, &sensors)?;
    Ok(())
}

/// The paper's Table 1 for this session: fused and Kinect against the
/// reference over the motion after the jumps.
fn evaluate(output: &FuseOutput, reference: &AngleSeries, session: &Path) -> Result<Report> {
    let options = ScoreOptions {
        interval: Some(output.motion_s),
        ..ScoreOptions::default()
    };
    let mut report = Report::new(format!(
        "{}: joint angles against the reference",
        session_name(session)
    ));
    report.add_method(
        "fused",
        score(&output.angles, reference, &REFERENCE_COLUMNS, &options)?,
    );
    report.add_method(
        "Kinect",
        score(
            &output.kinect_angles,
            reference,
            &REFERENCE_COLUMNS,
            &options,
        )?,
    );
    let velocities: Vec<String> = REFERENCE_COLUMNS
        .iter()
        .map(|c| c.replace("_deg", "_velocity_dps"))
        .collect();
    report.add_velocity_method(
        "fused",
        score(&output.angles, reference, &velocities, &options)?,
    );
    report.add_velocity_method(
        "Kinect",
        score(&output.kinect_angles, reference, &velocities, &options)?,
    );
    report.add_note(
        "Scored interval",
        vec![format!(
            "{:.3}..{:.3} s (session clock): the motion after the last jump landing",
            output.motion_s.0, output.motion_s.1
        )],
    );
    for (heading, lines) in &output.notes {
        report.add_note(heading.clone(), lines.clone());
    }
    Ok(report)
}

fn session_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
