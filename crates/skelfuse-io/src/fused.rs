//! A fused session written out: `fuse`'s whole result set from a session
//! folder (the CSVs, Figures 2 and 3, Bland–Altman, report.md/json/html,
//! events.csv and the exports asked for), made in memory first so that a
//! session that cannot be fused or exported leaves the earlier set as it
//! was, then written as one set sealed by its manifest.json. The `fuse`,
//! `demo` and `study` commands all write through it.

use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};

use crate::atomic::{StagedFile, WriteError};
use crate::export::bvh::{
    fused_skeleton_bvh, held_runs, write_bvh, BvhAnimation, FUSED_BVH_METRES_PER_UNIT,
};
use crate::export::c3d::{
    fused_c3d, imu_channels, C3dAnalogChannel, C3dContent, C3dEvent, MAX_EVENTS,
};
use crate::export::lab_frame::{stand_gravity, ExportFrame, LabAxes, LabFrame, SensorAtStand};
use crate::export::opensim::{
    mot_coordinates, opensense_imu_name, write_mot, write_orientations_sto, write_trc,
    MotCoordinates, SensorOrientations,
};
use crate::report::bland_altman::{plot_bland_altman_png, Agreement, AgreementPanel};
use crate::report::findings::{finding_notes, motion_start_words};
use crate::report::html::{write_report_html, Figure};
use crate::report::plot::panel_title;
use crate::report::plot::{flexion_panels, plot_angles_png, Marker, PlotOptions};
use crate::report::session::gait_report;
use crate::report::session::{write_report_json, write_report_markdown, Report};
use crate::report::skeleton_figure::{plot_skeletons_png, InstantAngle, SkeletonPanel};
use crate::results::angles_csv::write_angles_csv;
use crate::results::events_csv::write_events_csv;
use crate::results::filled_csv::{write_filled_csv, FilledRun};
use crate::results::output_set::{OutputSet, RunInfo};
use crate::results::skeleton_csv::write_skeleton_csv;
use crate::results::streamed::{Keep, Kept, StreamedCsvs};
use crate::session::{read_session, Session, REFERENCE_COLUMNS};
use skelfuse_core::angles::velocity::VelocitySettings;
use skelfuse_core::eval::angles::{
    agreement_pairs, resample_linear, score, AngleSeries, ScoreOptions,
};
use skelfuse_core::eval::instants::{figure_instants, nearest, InstantReason};
use skelfuse_core::events::contacts::ContactSettings;
use skelfuse_core::events::kicks::KickSettings;
use skelfuse_core::events::EventSettings;
use skelfuse_core::pipeline::gait::{ball_contact_rows, gait_event_rows, session_gait};
use skelfuse_core::pipeline::{
    fuse_into, session_events, with_velocities, EventRow, FuseError, FuseIntoError, FuseOptions,
    FuseOutput, Progress as Step, SessionInput,
};
use skelfuse_core::skeleton::{Pose, Segment};

/// What [`fuse_folder`] is doing, for a progress display.
#[derive(Debug, Clone, Copy)]
pub enum Progress<'a> {
    /// Reading the session folder.
    Reading(&'a Path),
    /// A step of the method starts ([`skelfuse_core::pipeline::STAGES`]
    /// at most).
    Stage(&'a str),
    /// The share of the current step (or of the writing) done, 0 to 1.
    Within(f64),
    /// Writing the result set.
    Writing,
}

/// Why a session's result set could not be made; nothing was written.
#[derive(Debug, thiserror::Error)]
pub enum FusedError {
    /// The session folder could not be read.
    #[error(transparent)]
    Read(#[from] crate::session::SessionError),
    /// An impact sensor asked for is not in the session.
    #[error("--impact-sensor {name}: the session has no sensor of that name (it has {known})")]
    UnknownImpactSensor {
        /// The name asked for.
        name: String,
        /// The session's sensors, comma-separated.
        known: String,
    },
    /// The method failed on the session.
    #[error("fusing {}", dir.display())]
    Fuse {
        /// The session folder.
        dir: PathBuf,
        /// What failed.
        #[source]
        source: FuseError,
    },
    /// Scoring against the reference failed.
    #[error(transparent)]
    Score(#[from] skelfuse_core::eval::angles::ScoreError),
    /// The lab frame of the exports could not be set up.
    #[error(transparent)]
    LabFrame(#[from] crate::export::lab_frame::LabFrameError),
    /// The trial cannot be held as C3D.
    #[error(transparent)]
    C3d(#[from] crate::export::c3d::C3dExportError),
    /// The trial cannot be held as BVH.
    #[error(transparent)]
    Bvh(#[from] crate::export::bvh::BvhExportError),
    /// The angles cannot be held as OpenSim's MOT.
    #[error(transparent)]
    Mot(#[from] crate::export::opensim::MotError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::report::plot::PlotError),
    /// The output folder could not be opened or sealed as one set.
    #[error(transparent)]
    OutputSet(#[from] crate::results::output_set::OutputSetError),
    /// A file could not be made or written.
    #[error(transparent)]
    Write(#[from] crate::atomic::WriteError),
}

/// The files beyond fuse's own that other tools open.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Exports {
    /// Also write fused.c3d (joint positions in mm, z up in the lab frame,
    /// knee and elbow angles as RKneeAngles... pseudo-points, with --events
    /// the events) for Nexus, Mokka, Visual3D and OpenSim.
    pub c3d: bool,
    /// With --c3d: also every sensor's raw signals as analog channels
    /// (RF_ACC_X ... m/s^2, RF_GYR_X ... rad/s, in the sensor's axes), one
    /// sample a frame on the session clock, NaN where the sensor had none.
    pub c3d_imu: bool,
    /// Also write fused.bvh: the fused skeleton as a BVH animation
    /// (centimetres, y up, ZXY Euler angles, rest pose at the stand) for
    /// Blender, MotionBuilder and BVH viewers, and fused_bvh_filled.csv (the
    /// frames a joint was carried over: BVH has no gaps).
    pub bvh: bool,
    /// Also write OpenSim's files: fused.trc (joints as markers, mm, NaN
    /// where unknown), fused_angles.mot (knee_angle_r/l, elbow_flex_r/l as
    /// in the Rajagopal 2015 model: trimmed to known rows, gaps filled
    /// linearly and listed in fused_angles_filled.csv) and
    /// fused_orientations.sto (each sensor's orientation as OpenSense reads
    /// IMU data).
    pub opensim: bool,
    /// The exports' frame: `lab` (floor at the feet at the stand, vertical
    /// from the sensors' gravity, x forward the subject's facing; z up in
    /// C3D, y up in the OpenSim files and BVH) or `camera` (the camera's,
    /// y up, as skeleton.csv). skeleton.csv and the CSVs stay in the camera
    /// frame either way.
    pub frame: FrameChoice,
}

/// The exports' frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FrameChoice {
    /// Floor at the feet at the stand, vertical from the sensors' gravity,
    /// x forward the subject's facing.
    #[default]
    Lab,
    /// The camera's, y up, as skeleton.csv.
    Camera,
}

/// What `--events` asks for.
#[derive(serde::Serialize)]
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
    fn impact_sensors(&self, session: &Session) -> Result<Vec<String>, FusedError> {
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
                return Err(FusedError::UnknownImpactSensor {
                    name: name.clone(),
                    known: known.join(", "),
                });
            }
        }
        Ok(chosen.clone())
    }
}

/// Fuses the session in `session_dir` and writes every output into `out`
/// as one set, sealed by its manifest.json ([`crate::results::output_set`]);
/// with `events` also events.csv, and the `exports` asked for. Returns the
/// report when the session has a reference. `progress` hears of each
/// stage as it starts.
pub fn fuse_folder(
    session_dir: &Path,
    out: &Path,
    options: &FuseOptions,
    events: Option<&EventRequest>,
    exports: &Exports,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Option<Report>, FusedError> {
    let run = RunInfo {
        input: session_dir.to_path_buf(),
        options: serde_json::json!({
            "fuse": options,
            "events": events,
            "exports": exports,
        }),
    };
    progress(Progress::Reading(session_dir));
    let mut session = read_session(session_dir)?;
    // A misspelt sensor is refused before the fusion's work.
    let impact_sensors = events.map(|e| e.impact_sensors(&session)).transpose()?;
    let any_export = exports.c3d || exports.bvh || exports.opensim;
    let needs_whole = events.is_some() || any_export;
    // The skeleton and the orientations go to their files as the fusion
    // makes them (staged: the earlier set stays whole until this run's
    // is sealed); events and exports read them afterwards, whole.
    let folder = OutputSet::prepare(out)?;
    let mut streamed = StreamedCsvs::new(
        folder.stage("skeleton.csv")?,
        folder.stage("orientations.csv")?,
        match needs_whole {
            true => Keep::Everything,
            false => Keep::AtCameraFrames,
        },
    );
    // Events and exports read the samples after the fusion; without them
    // the samples go before it.
    let input = match needs_whole {
        true => SessionInput::Borrowed(&session),
        false => SessionInput::ReleasingSamples(&mut session),
    };
    let mut output = fuse_into(input, options, &mut streamed, &mut |step| match step {
        Step::Stage(stage) => progress(Progress::Stage(stage)),
        Step::Within(done) => progress(Progress::Within(done)),
    })
    .map_err(|e| match e {
        FuseIntoError::Fuse(source) => FusedError::Fuse {
            dir: session_dir.to_path_buf(),
            source,
        },
        FuseIntoError::Sink(e) => FusedError::Write(e),
    })?;
    let (skeleton_file, orientations_file, kept) = streamed.finish()?;
    let panel_poses = match kept {
        Kept::Everything(all) => {
            (output.skeleton, output.orientations) = all.into_parts(&output.angles.time_s);
            None
        }
        Kept::Poses(poses) => Some(poses),
    };
    let fused_pose = |row: usize| match &panel_poses {
        Some(poses) => poses.get(&row).copied(),
        None => output.skeleton.get(row).copied(),
    };
    // Everything that can fail on the data is done before anything is
    // written, so a failed run leaves the earlier result set as it was.
    let report = match &session.reference {
        Some(reference) => {
            let reference = with_velocities(
                AngleSeries::from(reference.clone()),
                &VelocitySettings::default(),
            );
            let report = evaluate(&session, &output, &reference, session_dir)?;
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
        // Gait: foot contacts on the shanks beside the impacts.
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
    // Every export is made in memory first, so a trial a format cannot
    // hold fails before any output is written.
    let lab = match exports.frame {
        FrameChoice::Lab if any_export => Some(lab_frame(&session, &output)?),
        _ => None,
    };
    let frame_in = |axes| lab.map_or_else(ExportFrame::camera, |l| l.export_frame(axes));
    let c3d = exports
        .c3d
        .then(|| {
            // A C3D EVENT group holds at most MAX_EVENTS: the first of a
            // long session's, said in the report (events.csv has them all).
            let c3d_events: Option<Vec<C3dEvent>> = events.as_ref().map(|(rows, _)| {
                let side = |name: &str| session.sensor(name).and_then(|r| r.segment.side());
                rows.iter()
                    .take(MAX_EVENTS)
                    .map(|r| C3dEvent::from_row(r, side(&r.event.sensor)))
                    .collect()
            });
            let analog: Vec<C3dAnalogChannel<'_>> = match exports.c3d_imu {
                true => session
                    .imus
                    .iter()
                    .zip(&output.sensor_times_s)
                    .flat_map(|(r, t)| imu_channels(&r.name, t, &r.series))
                    .collect(),
                false => Vec::new(),
            };
            fused_c3d(
                &output.angles.time_s,
                &output.skeleton,
                &output.angles,
                &C3dContent {
                    events: c3d_events.as_deref(),
                    frame: frame_in(LabAxes::ZUp),
                    analog: &analog,
                },
            )
        })
        .transpose()?;
    let bvh = exports
        .bvh
        .then(|| {
            let frame = frame_in(LabAxes::YUp);
            let poses: Vec<_> = output.skeleton.iter().map(|p| frame.pose(p)).collect();
            fused_skeleton_bvh(&output.angles.time_s, &poses, output.reference.time_s())
        })
        .transpose()?;
    let mot = exports
        .opensim
        .then(|| mot_coordinates(&output.angles))
        .transpose()?;
    // The samples are most of a long session's memory, and nothing from
    // here on reads them: only each sensor's name and segment are kept.
    let sensors: Vec<(String, Segment)> = session
        .imus
        .iter()
        .map(|r| (r.name.clone(), r.segment))
        .collect();
    drop(session);
    progress(Progress::Writing);
    let mut set = folder.begin()?;
    write_outputs(
        &mut set,
        &output,
        [orientations_file, skeleton_file],
        progress,
    )?;
    if let Some((rows, _)) = &events {
        write_events_csv(&set.file("events.csv"), rows)?;
    }
    if let Some(file) = &c3d {
        file.write(&set.file("fused.c3d"))?;
    }
    if let Some(bvh) = &bvh {
        write_bvh(&set.file("fused.bvh"), bvh, FUSED_BVH_METRES_PER_UNIT)?;
        write_filled_csv(&set.file("fused_bvh_filled.csv"), &held_runs(bvh), |k| {
            bvh.start_s + k as f64 * bvh.frame_time_s
        })?;
    }
    if let Some(mot) = &mot {
        write_opensim(&mut set, &sensors, &output, mot, &frame_in(LabAxes::YUp))?;
    }
    let name = session_name(session_dir);
    let comparison = report.as_ref().map(|(reference, _)| reference);
    let panels = skeleton_panels(&output, comparison, &fused_pose);
    let skeletons_path = set.file("skeletons.png");
    let skeletons = || {
        plot_skeletons_png(
            &skeletons_path,
            &panels,
            &format!("{name}: fused and Kinect skeletons at chosen instants"),
            (1800, 1250),
        )
    };
    let Some((reference, mut report)) = report else {
        skeletons()?;
        set.finish(&run)?;
        return Ok(None);
    };
    if let Some((_, gait)) = &events {
        report.gait = gait.clone();
    }
    report.input = session_dir.display().to_string();
    if any_export {
        report.add_note(
            "Exports",
            export_notes(
                lab.as_ref(),
                &frame_in,
                c3d.is_some(),
                bvh.as_ref(),
                mot.as_ref(),
            )
            .into_iter()
            .chain(c3d_events_note(
                c3d.is_some(),
                events.as_ref().map(|(rows, _)| rows.len()),
            ))
            .collect(),
        );
    }
    write_report_markdown(&set.file("report.md"), &report)?;
    write_report_json(&set.file("report.json"), &report)?;
    // Figure 2 shows the scored motion, where the comparison means something.
    let (from, to) = output.motion_s;
    // Only the flexions it draws: the other columns would be a second copy
    // of most of a long session's angles.
    let (fused, kinect, reference) = (
        output.angles.between_only(from, to, &REFERENCE_COLUMNS),
        output
            .kinect_angles
            .between_only(from, to, &REFERENCE_COLUMNS),
        reference.between_only(from, to, &REFERENCE_COLUMNS),
    );
    let sources = [
        ("fused", &fused),
        ("Kinect", &kinect),
        ("reference", &reference),
    ];
    let plot = PlotOptions {
        title: Some(format!("{name}: fused vs Kinect vs reference")),
        markers: events
            .as_ref()
            .map(|(rows, _)| event_markers(rows, (from, to), &sensors))
            .unwrap_or_default(),
        ..PlotOptions::default()
    };
    let (angles_path, bland_altman_path) = (set.file("angles.png"), set.file("bland_altman.png"));
    // Each figure is a long session's every point drawn on its own canvas:
    // drawn side by side.
    let (skeletons_png, (angles_png, bland_altman_png)) = rayon::join(skeletons, || {
        rayon::join(
            || plot_angles_png(&angles_path, &flexion_panels(&sources), &plot),
            || {
                plot_bland_altman_png(
                    &bland_altman_path,
                    &agreement_panels(&output, &reference, &report),
                    &format!("{name}: agreement with the reference (Bland–Altman)"),
                    (1600, 1000),
                )
            },
        )
    });
    let (skeletons_png, angles_png, bland_altman_png) =
        (skeletons_png?, angles_png?, bland_altman_png?);
    let figures = [
        Figure {
            caption: "Figure 2: fused, Kinect and reference joint angles over the scored motion",
            png: &angles_png,
        },
        Figure {
            caption: "Agreement with the reference (Bland–Altman): difference against mean, bias and 95 % limits",
            png: &bland_altman_png,
        },
        Figure {
            caption: "Figure 3: fused and Kinect skeletons at each angle's worst Kinect instant and over the motion",
            png: &skeletons_png,
        },
    ];
    write_report_html(&set.file("report.html"), &report, &figures)?;
    set.finish(&run)?;
    Ok(Some(report))
}

/// The paper's Figure 3: for each flexion angle, the camera frame where
/// the Kinect departs most from the reference (from the fused angles
/// without one), then instants over the motion's phases: six in all.
/// `fused_pose` gives the fused pose at an output row (the panels are drawn
/// at camera frames, and only the rows nearest them may be kept).
fn skeleton_panels(
    output: &FuseOutput,
    reference: Option<&AngleSeries>,
    fused_pose: &dyn Fn(usize) -> Option<Pose>,
) -> Vec<SkeletonPanel> {
    let comparison = reference.unwrap_or(&output.angles);
    let against = match reference {
        Some(_) => "the reference",
        None => "the fused angles",
    };
    let instants = figure_instants(
        &output.kinect_angles,
        comparison,
        &REFERENCE_COLUMNS,
        output.motion_s,
        6,
        0.5,
    );
    let at = |series: &AngleSeries, column: &str, t: f64| {
        series
            .column(column)
            .map_or(f64::NAN, |v| resample_linear(&series.time_s, v, &[t])[0])
    };
    instants
        .iter()
        .filter_map(|instant| {
            let t = instant.time_s;
            let fused_row = nearest(&output.angles.time_s, t)?;
            let why: Vec<String> = instant
                .reasons
                .iter()
                .map(|reason| match reason {
                    InstantReason::KinectWorst { column, error_deg } => format!(
                        "Kinect's worst {} ({error_deg:+.1}° from {against})",
                        panel_title(column)
                    ),
                    InstantReason::Phase { index, count } => {
                        format!("motion, phase {} of {count}", index + 1)
                    }
                })
                .collect();
            let why = why.join("; ");
            Some(SkeletonPanel {
                title: format!("t = {t:.2} s: {why}"),
                fused: fused_pose(fused_row)?,
                kinect: Pose::from(&output.kinect[instant.kinect_row]),
                angles: REFERENCE_COLUMNS
                    .iter()
                    .map(|&column| InstantAngle {
                        label: panel_title(column),
                        reference_deg: reference.map(|r| at(r, column, t)),
                        fused_deg: at(&output.angles, column, t),
                        kinect_deg: output
                            .kinect_angles
                            .column(column)
                            .map_or(f64::NAN, |v| v[instant.kinect_row]),
                    })
                    .collect(),
            })
        })
        .collect()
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
fn event_markers(
    rows: &[EventRow],
    (from, to): (f64, f64),
    sensors: &[(String, Segment)],
) -> Vec<Marker> {
    let panel = |sensor: &str| {
        let segment = sensors.iter().find(|(name, _)| name == sensor)?.1;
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

/// The CSVs of the set: those streamed during the fusion (`streamed`:
/// orientations.csv and skeleton.csv) put in place, the others written.
fn write_outputs(
    set: &mut OutputSet,
    output: &FuseOutput,
    streamed: [StagedFile; 2],
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<(), FusedError> {
    let (kinect_times, kinect_poses): (Vec<f64>, Vec<_>) = output
        .kinect
        .iter()
        .map(|f| (f.time_s, Pose::from(f)))
        .unzip();
    // Named in the set's order; the streamed two are put in place, the
    // others written.
    let [angles, kinect_angles, _, _, kinect_skeleton] = [
        "angles.csv",
        "kinect_angles.csv",
        "orientations.csv",
        "skeleton.csv",
        "kinect_skeleton.csv",
    ]
    .map(|name| set.file(name));
    for file in streamed {
        set.commit(file)?;
    }
    // The CSVs are most of a long session's writing, and independent of
    // one another: written side by side (each one's rows on every core),
    // each said done as it is.
    type Job<'a> = Box<dyn FnOnce() -> Result<(), WriteError> + Send + 'a>;
    let jobs: Vec<Job<'_>> = vec![
        Box::new(|| write_angles_csv(&angles, &output.angles)),
        Box::new(|| write_angles_csv(&kinect_angles, &output.kinect_angles)),
        Box::new(|| write_skeleton_csv(&kinect_skeleton, &kinect_times, &kinect_poses)),
    ];
    let total = jobs.len();
    let mut results = std::thread::scope(|scope| {
        let (done, finished) = std::sync::mpsc::channel();
        for (k, job) in jobs.into_iter().enumerate() {
            let done = done.clone();
            scope.spawn(move || done.send((k, job())));
        }
        drop(done);
        finished
            .iter()
            .enumerate()
            .map(|(count, result)| {
                progress(Progress::Within((count + 1) as f64 / total as f64));
                result
            })
            .collect::<Vec<_>>()
    });
    // The first file's error, as one after the other would say it.
    results.sort_by_key(|(k, _)| *k);
    for (_, result) in results {
        result?;
    }
    Ok(())
}

/// The lab frame of the exports: gravity over the stand from every sensor
/// (its specific force turned by its fused orientation), the floor and
/// facing from the fused skeleton over the stand.
fn lab_frame(session: &Session, output: &FuseOutput) -> Result<LabFrame, FusedError> {
    let stand = output.reference.interval_s;
    let grid = &output.angles.time_s;
    let sensors = session
        .imus
        .iter()
        .zip(&output.sensor_times_s)
        .filter_map(|(r, times)| {
            let part = |p: &str| output.orientations.column(&format!("{}_{p}", r.name));
            let (w, x, y, z) = (part("qw")?, part("qx")?, part("qy")?, part("qz")?);
            let orientation_at = move |t: f64| {
                let k = grid
                    .partition_point(|&g| g < t)
                    .min(grid.len().checked_sub(1)?);
                let q = Quaternion::new(w[k], x[k], y[k], z[k]);
                q.coords
                    .iter()
                    .all(|c| c.is_finite())
                    .then(|| UnitQuaternion::from_quaternion(q))
            };
            Some(SensorAtStand {
                time_s: times,
                acc: r.series.samples.iter().map(|s| s.acc).collect(),
                orientation_at: Box::new(orientation_at),
            })
        });
    let gravity = stand_gravity(sensors, stand);
    Ok(LabFrame::from_stand(
        gravity,
        grid,
        &output.skeleton,
        stand,
    )?)
}

/// What the report says of the exports: their frame, and what each format
/// could not hold as it is.
/// The report's line when fused.c3d could not hold every event.
fn c3d_events_note(c3d: bool, events: Option<usize>) -> Option<String> {
    let total = events.filter(|&n| c3d && n > MAX_EVENTS)?;
    Some(format!(
        "fused.c3d holds the first {MAX_EVENTS} of the {total} events (a C3D EVENT group holds no more); events.csv lists them all"
    ))
}

fn export_notes(
    lab: Option<&LabFrame>,
    frame_in: &dyn Fn(LabAxes) -> ExportFrame,
    c3d: bool,
    bvh: Option<&BvhAnimation>,
    mot: Option<&MotCoordinates>,
) -> Vec<String> {
    let mut lines = Vec::new();
    match lab {
        Some(l) => lines.push(format!(
            "Lab frame from the stand {:.3}..{:.3} s: floor at the feet, up from the sensors' gravity ({:.2} deg from the camera's y), x forward the subject's facing; skeleton.csv and the CSVs stay in the camera frame",
            l.stand_s.0,
            l.stand_s.1,
            l.camera_tilt_deg()
        )),
        None => lines.push("Exports in the camera frame (--frame camera)".to_string()),
    }
    if c3d {
        lines.push(format!(
            "fused.c3d (z up): {}",
            frame_in(LabAxes::ZUp).describe()
        ));
    }
    if bvh.is_some() || mot.is_some() {
        lines.push(format!(
            "fused.bvh and the OpenSim files (y up): {}",
            frame_in(LabAxes::YUp).describe()
        ));
    }
    if let Some(b) = bvh {
        let runs = held_runs(b);
        let frames = b.held.iter().filter(|h| h.iter().any(|&x| x)).count();
        lines.push(format!(
            "fused.bvh cannot mark missing data: in {frames} of {} frames a joint's rotation (or the root's position) is carried over from the frame before, the rest pose before any ({} runs, listed in fused_bvh_filled.csv)",
            b.frames(),
            runs.len()
        ));
    }
    if let Some(m) = mot {
        let filled: Vec<String> = m
            .filled
            .iter()
            .map(|(name, runs)| {
                let rows: usize = runs.iter().map(|(a, b)| b - a + 1).sum();
                format!("{name} {rows} rows in {} gaps", runs.len())
            })
            .collect();
        lines.push(format!(
            "fused_angles.mot (OpenSim's Storage stops at a NaN): {} rows kept, {} rows before and {} after left out (a coordinate unknown there); filled linearly between known values: {} (listed in fused_angles_filled.csv)",
            m.time_s.len(),
            m.trimmed.0,
            m.trimmed.1,
            filled.join(", ")
        ));
    }
    lines
}

/// OpenSim's files (`export::opensim`): the joints as markers, the knee
/// and elbow coordinates, the orientations under OpenSense's IMU names.
fn write_opensim(
    set: &mut OutputSet,
    sensors: &[(String, Segment)],
    output: &FuseOutput,
    mot: &MotCoordinates,
    frame: &ExportFrame,
) -> Result<(), FusedError> {
    let time_s = &output.angles.time_s;
    write_trc(&set.file("fused.trc"), time_s, &output.skeleton, frame)?;
    write_mot(&set.file("fused_angles.mot"), mot, &frame.describe())?;
    let runs: Vec<FilledRun> = mot
        .filled
        .iter()
        .flat_map(|(name, runs)| {
            runs.iter().map(move |&(first, last)| FilledRun {
                name: name.clone(),
                first,
                last,
            })
        })
        .collect();
    write_filled_csv(&set.file("fused_angles_filled.csv"), &runs, |k| {
        mot.time_s[k]
    })?;
    let sensors: Vec<SensorOrientations<'_>> = sensors
        .iter()
        .filter_map(|(name, segment)| {
            let part = |p: &str| output.orientations.column(&format!("{name}_{p}"));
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
                name: opensense_imu_name(*segment),
                rotation,
            })
        })
        .collect();
    write_orientations_sto(&set.file("fused_orientations.sto"), time_s, &sensors, frame)?;
    Ok(())
}

/// The paper's Table 1 for this session: fused and Kinect against the
/// reference over the motion after the jumps.
fn evaluate(
    session: &Session,
    output: &FuseOutput,
    reference: &AngleSeries,
    session_dir: &Path,
) -> Result<Report, FusedError> {
    let options = ScoreOptions {
        interval: Some(output.motion_s),
        ..ScoreOptions::default()
    };
    let mut report = Report::new(format!(
        "{}: joint angles against the reference",
        session_name(session_dir)
    ));
    report.motion_s = Some(output.motion_s);
    report.stand_s = Some(output.reference.interval_s);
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
            "{:.3}..{:.3} s (session clock): {}",
            output.motion_s.0,
            output.motion_s.1,
            motion_start_words(output.motion_start)
        )],
    );
    for (heading, lines) in finding_notes(&output.findings, session, output) {
        report.add_note(heading, lines);
    }
    Ok(report)
}

/// A session's name in titles and tables: its folder's name.
pub fn session_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}
