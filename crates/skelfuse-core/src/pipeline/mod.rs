//! The paper's method end to end, on a session in memory: synchronise the
//! clocks by the jumps (3.1), orient every sensor (2.2), tie the filters to
//! one plank frame and the camera (2.3), take the reference skeleton from the
//! stand and rotate its bones hierarchically (2.4, eq. 5-6), and compute the
//! joint angles (3.2, eq. 7). [`fuse`] reads as that list; each step lives in
//! the module that owns it, and each reports what it found as typed [`findings`].

pub mod findings;
pub mod gait;
pub mod instants;
mod limbs;

use instants::{FusedInstants, FusionPlan, InstantSink, KeptInstants};

use limbs::{
    correct_drift, fit_hinges, fit_limb_bones, flexion_axes, hinge_findings, place_fitted_bones,
    share_hinge_headings, CameraAid, JointHinge,
};

use nalgebra::{UnitQuaternion, Vector3};

use crate::angles::velocity::{derivative, VelocitySettings};
use crate::angles::{FlexionAngles, FLEXION_COLUMNS};
use crate::calibration::camera_tie::{tie_to_camera, TieError, TieInput, TieSettings};
use crate::calibration::hinge::{hinge_axes, HingeSettings};
use crate::calibration::mounting_prior::MountingPrior;
use crate::calibration::plank::{
    all_still, detect_plank, earth_to_camera, gyro_bias_at_rest, mean_rotation, PlankDetection,
};
use crate::calibration::reference::{
    most_stable_window, reference_pose, ReferenceError, ReferencePose,
};
use crate::calibration::stand_prior::{apply_stand_prior, StandPrior};
use crate::eval::angles::{resample_linear, AngleSeries};
use crate::events::{detect_events, Event, EventSettings, SensorSeries};
use crate::fusion::camera::CameraJoints;
use crate::fusion::camera_aid::{CameraAidPass, CameraAidSettings};
use crate::fusion::dropouts::{
    reanchor_headings, reanchor_on_hinge, retilt_after_gaps, Breaks, Reanchor, ReanchorSettings,
};
use crate::fusion::step::{angle_column_names, FusionStep, InstantAngles};
use crate::fusion::torso::{fuse_torso, TorsoAcceleration, TorsoSettings, TorsoSighting};
use crate::fusion::track::{PositionTrack, RotationTrack};
use crate::imu::{ImuSample, Unbiased};
use crate::orientation::bridge::{bridge_holes, Bridged, Hole};
use crate::orientation::madgwick::{self, orient_session};
use crate::orientation::{orient_all, vqf, FilterSettings};
use crate::parallel;
use crate::seek::Seeker;
use crate::session::{SensorRecording, Session, StandPose, SyncMethod};
use crate::skeleton::{Joint, KinectFrame, Pose, Segment, HINGE_JOINTS};
use crate::sync::motion::{
    hinge_alignments, motion_drifts, synchronise_by_motion, CoarseSettings, HingeAxisPair,
    MotionDevice, MotionRequest, MotionSettings,
};
use crate::sync::{
    synchronise, ClockFit, ClockMap, SensorData, SyncError, SyncRequest, SyncResult, SyncSettings,
};
use findings::{
    BridgedHole, CameraOnly, CameraTie, Finding, GyroBias, HeadingBreak, MotionStart, PlankSource,
    PlankTie, ReanchorBasis, Reanchored, SensorHoles, SensorTie, TorsoPath,
};

/// Choices of the run, with their units (serialised into an output
/// folder's manifest).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FuseOptions {
    /// Which orientation filter runs on each sensor.
    pub filter: FilterChoice,
    /// Madgwick gain β, rad/s (used when `filter` is Madgwick).
    pub beta: f64,
    /// Longest gap in a sensor's samples, seconds, that orientation
    /// interpolation bridges; outputs are NaN across longer ones.
    pub sensor_max_gap_s: f64,
    /// Longest Kinect torso drop-out, seconds, that the torso position is
    /// interpolated across; skeleton positions are empty across longer ones
    /// (angles do not need the torso position).
    pub torso_max_gap_s: f64,
    /// Length of the automatically chosen reference stand, seconds, when the
    /// manifest gives none.
    pub stand_window_s: f64,
    /// Start of the scored motion after the last jump landing, seconds.
    pub motion_after_landing_s: f64,
    /// Fit each limb bone's direction in its sensor frame over the whole
    /// session instead of taking it from the stand alone.
    pub fit_bones: bool,
    /// Remove each gyroscope's bias, measured on the plank.
    pub plank_gyro_bias: bool,
    /// Correct each limb sensor's drift from the camera's view of its bone
    /// (needs `fit_bones`): `None` off, else causal or forward–backward.
    pub camera_aid: Option<CameraAidPass>,
    /// A sensor's correction is applied only when its RMS over the session
    /// exceeds this, degrees (0: always). The camera's own view of a bone
    /// strays by a few degrees (joint centres 2-4 cm off on 20-45 cm
    /// bones); a correction within that cannot be told from the camera's
    /// errors, and beyond it the sensor has drifted further than the
    /// camera errs. So the data decide, whatever the session's length.
    pub camera_aid_min_deg: f64,
    /// Fit the knees' and elbows' hinge axes from their sensors' rates and
    /// keep each fitted bone perpendicular to its hinge (needs `fit_bones`).
    pub hinge_axes: bool,
    /// Put each knee's and elbow's two sensors on one heading through
    /// their hinge axis (`fusion::hinge_heading`; needs `hinge_axes`).
    pub hinge_heading: bool,
    /// The torso joint from the torso sensor's acceleration and the camera
    /// (smoothed, without lag, bridging short losses) instead of the
    /// camera's joint alone.
    pub torso_fusion: bool,
    /// With `stand_pose = "neutral"` or `"n-pose"`, pull the reference
    /// knees and elbows toward how people hold that stand.
    pub stand_prior: bool,
    /// Weigh each arm bone's camera fit against the protocol's mounting
    /// (sensor x along the bone; `calibration::mounting_prior`; needs
    /// `fit_bones`).
    pub mounting_prior: bool,
    /// An automatically chosen stand ends at least this long before the
    /// first jump landing, seconds (the crouch and take-off come first).
    pub stand_before_landing_s: f64,
    /// After a sensor's radio drop-out, re-run its tilt backward and turn
    /// its heading onto the camera's view (`fusion::dropouts`).
    pub recover_dropouts: bool,
    /// Give a limb bone and its other side's one length, the mean of the
    /// two fits (needs `fit_bones`): the camera's joint centres put a
    /// bone's length centimetres off, differently on each side (Wang et
    /// al. 2015, Kinect 1 and 2 against motion capture), while healthy
    /// people's legs differ by about 5 mm (Knutson 2005, mean anatomic
    /// leg-length inequality 5.2 mm): one side's camera length is mostly
    /// the camera's error. Off for a subject whose sides truly differ.
    pub symmetric_bones: bool,
}

impl Default for FuseOptions {
    fn default() -> Self {
        Self {
            // VQF's tilt correction suits fast limbs better: over the two
            // shared and eight simulated sessions, mean flexion RMSE 1.95°
            // against Madgwick's 1.97°, median 1.48° against 1.67°
            // (docs/accuracy.md). Madgwick stays the paper's method.
            filter: FilterChoice::Vqf,
            beta: 0.033,
            sensor_max_gap_s: 0.1,
            torso_max_gap_s: 1.0,
            stand_window_s: 2.0,
            motion_after_landing_s: 1.0,
            stand_before_landing_s: 2.0,
            fit_bones: true,
            plank_gyro_bias: true,
            stand_prior: true,
            mounting_prior: true,
            // Computed for every sensor, applied where the drift it finds is
            // beyond the camera's own spread of a bone's direction (its
            // per-frame spread in the correction's model): on the shared
            // one-minute sessions no correction reaches it (RMS 0.1-3.5°),
            // on a 20-minute one every limb's does (10-72°) (docs/recordings.md).
            camera_aid: Some(CameraAidPass::Smoothed),
            camera_aid_min_deg: CameraAidSettings::default().sighting_sd_deg,
            hinge_axes: true,
            hinge_heading: true,
            torso_fusion: true,
            recover_dropouts: true,
            symmetric_bones: true,
        }
    }
}

impl FuseOptions {
    /// The same options without the bone fit, and so without what rests on
    /// it: the camera aid, the hinge axes, the mounting prior and the
    /// symmetric bones all work on the bones as fitted over the session.
    pub fn without_bone_fit(self) -> Self {
        Self {
            fit_bones: false,
            camera_aid: None,
            hinge_axes: false,
            hinge_heading: false,
            mounting_prior: false,
            symmetric_bones: false,
            ..self
        }
    }

    /// Checks that the options make one method: each number in its range,
    /// and no option set that needs one that is off. [`fuse`] refuses
    /// options that fail it, so that nothing is silently ignored.
    pub fn validate(&self) -> Result<(), OptionsError> {
        let positive = [
            ("sensor_max_gap_s", self.sensor_max_gap_s),
            ("torso_max_gap_s", self.torso_max_gap_s),
            ("stand_window_s", self.stand_window_s),
        ];
        let non_negative = [
            ("beta", self.beta),
            ("motion_after_landing_s", self.motion_after_landing_s),
            ("stand_before_landing_s", self.stand_before_landing_s),
            ("camera_aid_min_deg", self.camera_aid_min_deg),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(OptionsError::OutOfRange {
                    name,
                    value,
                    range: "a finite number > 0",
                });
            }
        }
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(OptionsError::OutOfRange {
                    name,
                    value,
                    range: "a finite number >= 0",
                });
            }
        }
        if !self.fit_bones {
            let needing = [
                ("camera_aid", self.camera_aid.is_some()),
                ("hinge_axes", self.hinge_axes),
                ("hinge_heading", self.hinge_heading),
                ("mounting_prior", self.mounting_prior),
                ("symmetric_bones", self.symmetric_bones),
            ];
            if let Some((name, _)) = needing.into_iter().find(|(_, on)| *on) {
                return Err(OptionsError::NeedsBoneFit { name });
            }
        }
        if self.hinge_heading && !self.hinge_axes {
            return Err(OptionsError::NeedsHingeAxes {
                name: "hinge_heading",
            });
        }
        Ok(())
    }

    /// The paper's method as written: the stand's bones, the raw gyros.
    pub fn paper() -> Self {
        Self {
            fit_bones: false,
            plank_gyro_bias: false,
            stand_prior: false,
            mounting_prior: false,
            camera_aid: None,
            hinge_axes: false,
            hinge_heading: false,
            torso_fusion: false,
            recover_dropouts: false,
            symmetric_bones: false,
            filter: FilterChoice::Madgwick,
            ..Self::default()
        }
    }
}

/// The orientation filter of each sensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum FilterChoice {
    /// Madgwick's gradient descent, 6-axis (the paper's filter).
    Madgwick,
    /// VQF (Laidig & Seel 2023), 6-axis: its tilt correction low-passes the
    /// accelerometer in an almost-inertial frame, so a limb's centripetal
    /// acceleration pulls it less than Madgwick's instantaneous gradient.
    Vqf,
}

/// Options that do not make one method ([`FuseOptions::validate`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptionsError {
    /// A number outside its range.
    #[error("option {name} = {value}: must be {range}")]
    OutOfRange {
        /// The option's field name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be, in words.
        range: &'static str,
    },
    /// An option that works on the fitted bones, set with the bone fit off.
    #[error("option {name} works on the bones as fitted over the session: it needs fit_bones")]
    NeedsBoneFit {
        /// The option's field name.
        name: &'static str,
    },
    /// An option that works through the fitted hinge axes, set with the
    /// hinge fit off.
    #[error(
        "option {name} works through the knees' and elbows' fitted hinge axes: it needs hinge_axes"
    )]
    NeedsHingeAxes {
        /// The option's field name.
        name: &'static str,
    },
}

/// Why a session could not be fused.
#[derive(Debug, thiserror::Error)]
pub enum FuseError {
    /// The options do not make one method.
    #[error("{0}")]
    Options(#[from] OptionsError),
    /// The session's clocks could not be synchronised from the jumps.
    #[error("synchronisation: {0}")]
    Sync(#[from] SyncError),
    /// No reference skeleton could be taken from the stand.
    #[error("reference skeleton: {0}")]
    Reference(#[from] ReferenceError),
    /// A sensor has no samples within the plank interval.
    #[error("sensor {sensor}: no samples in the plank interval {start_s:.3}..{end_s:.3} s (session clock)")]
    NoPlankSamples {
        /// Name of the sensor.
        sensor: String,
        /// Start of the plank interval, s, session clock.
        start_s: f64,
        /// End of the plank interval, s, session clock.
        end_s: f64,
    },
    /// The manifest gives no plank interval and none could be found in the recording.
    #[error("the manifest gives no plank interval, and no stretch was found in which all sensors lie still with one orientation")]
    NoPlankInterval,
    /// Without a plank, the sensors could not be tied to the camera.
    #[error("tying the sensors to the camera without a plank: {0}")]
    Tie(#[from] TieError),
    /// A sensor's orientation is undefined (e.g. in a gap) at the reference instant.
    #[error("sensor {sensor}: no orientation at the reference time {time_s:.3} s (session clock)")]
    NoReferenceOrientation {
        /// The sensor's manifest name.
        sensor: String,
        /// The reference instant, s, session clock.
        time_s: f64,
    },
}

/// Everything `fuse` computes.
#[derive(Debug, Clone)]
pub struct FuseOutput {
    /// Fused angles at the IMU rate, session clock: the four flexion
    /// columns, then the three-angle joint rotations of equation 7.
    pub angles: AngleSeries,
    /// The four flexion angles of the raw Kinect skeleton, one row per
    /// camera frame, session clock.
    pub kinect_angles: AngleSeries,
    /// Fused joint positions at the times of `angles`.
    pub skeleton: Vec<Pose>,
    /// The camera's own skeleton, its frames' times mapped onto the
    /// session clock: what the fused one is drawn and scored against.
    pub kinect: Vec<KinectFrame>,
    /// Every sensor's orientation, sensor → camera, at the times of
    /// `angles`: columns `<NAME>_qw, _qx, _qy, _qz`, NaN in gaps.
    pub orientations: AngleSeries,
    /// The clock maps of every device and what the jump synchronisation found.
    pub sync: SyncResult,
    /// Every sensor's sample times on the session clock, parallel to its
    /// samples (what the event detectors need).
    pub sensor_times_s: Vec<Vec<f64>>,
    /// The reference skeleton from the stand, and the stand's interval.
    pub reference: ReferencePose,
    /// The motion after the jumps, session clock: what the report scores.
    pub motion_s: (f64, f64),
    /// What the scored motion follows.
    pub motion_start: MotionStart,
    /// What each step found, in the order the steps ran.
    pub findings: Vec<Finding>,
    /// What the fusion over time started from: the live engine, built
    /// from it, fuses the same instants sample by sample.
    pub calibration: Calibration,
}

/// One sensor's orientation over the session: sensor → camera.
struct SensorTrack {
    name: String,
    segment: Segment,
    track: RotationTrack,
}

/// What fusion needs at every instant, from a session's calibration
/// phases (plank, stand) and its passes over the whole recording (clock
/// maps from the jumps, bone and hinge fits): what the live engine
/// (`skelfuse_live::engine`) starts from.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// In the session's sensor order.
    pub sensors: Vec<SensorCalibration>,
    /// The camera's clock → session clock.
    pub kinect_clock: ClockMap,
    /// The sensor whose recording spans the output instants (the
    /// manifest's clock sensor, else the first).
    pub clock_sensor: usize,
    /// Output instants are this far apart: the nominal IMU rate, Hz.
    pub rate_hz: f64,
    /// Every sensor's orientation filter, as offline.
    pub filter: FilterSettings,
    /// The reference instant, session clock.
    pub reference_time_s: f64,
    /// The reference skeleton (bones fitted when the options say so).
    pub reference_positions: [Vector3<f64>; Joint::COUNT],
    /// As [`FuseOptions::sensor_max_gap_s`].
    pub sensor_max_gap_s: f64,
    /// As [`FuseOptions::torso_max_gap_s`].
    pub torso_max_gap_s: f64,
    /// The knees' and elbows' trusted hinge fits.
    pub hinge_axes: Vec<HingeAxes>,
}

/// A knee's or elbow's hinge axis as each of its two sensors carries it
/// (sensor frames, `calibration::hinge`'s sign convention), by sensor index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeAxes {
    /// Index of the proximal segment's sensor, in the session's sensor order.
    pub proximal: usize,
    /// Hinge axis in the proximal sensor's frame, unit, pointing to the sensor's +z side.
    pub proximal_axis: Vector3<f64>,
    /// Index of the distal segment's sensor, in the session's sensor order.
    pub distal: usize,
    /// Hinge axis in the distal sensor's frame, unit, pointing to the sensor's +z side.
    pub distal_axis: Vector3<f64>,
}

/// One sensor's part of a [`Calibration`].
#[derive(Debug, Clone)]
pub struct SensorCalibration {
    /// Name of the sensor, as in the manifest.
    pub name: String,
    /// The body segment the sensor is strapped to.
    pub segment: Segment,
    /// Its own clock → session clock.
    pub clock: ClockMap,
    /// Subtracted from every gyroscope sample before the filter, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// The filter's earth frame → camera frame (the plank alignment).
    pub earth_to_camera: UnitQuaternion<f64>,
    /// Its orientation, sensor → camera, at the reference instant.
    pub at_reference: UnitQuaternion<f64>,
}

/// The filter settings `fuse` runs every sensor with.
pub fn filter_settings(options: &FuseOptions, rate_hz: f64) -> FilterSettings {
    match options.filter {
        FilterChoice::Madgwick => FilterSettings::Madgwick(madgwick::Settings {
            beta: options.beta,
            ..madgwick::Settings::default()
        }),
        FilterChoice::Vqf => FilterSettings::Vqf(vqf::Settings::new(rate_hz)),
    }
}

/// The calibration of `fuse` on this session, with the same options: every
/// step of it up to the reference skeleton, none of the per-instant work.
/// With `camera_aid` on, or `hinge_heading`, the reference orientations
/// are those of the corrected tracks, corrections the live engine does not
/// make (both rest on the whole recording): its orientations then differ
/// from `fuse`'s.
pub fn calibrate(session: &Session, options: &FuseOptions) -> Result<Calibration, FuseError> {
    options.validate()?;
    Ok(calibrate_session(session, options, &mut |_| {})?.calibration(session, options))
}

/// What the calibration steps leave for the fusion over time.
struct Calibrated {
    sync: SyncResult,
    gyro_bias: Vec<Vector3<f64>>,
    tracks: Vec<SensorTrack>,
    to_camera: Vec<UnitQuaternion<f64>>,
    /// The plank, or without one the stand: where the sensors were still.
    rest: (f64, f64),
    kinect: Vec<KinectFrame>,
    reference: ReferencePose,
    at_reference: Vec<UnitQuaternion<f64>>,
    reference_positions: [Vector3<f64>; Joint::COUNT],
    hinge_axes: Vec<HingeAxes>,
    findings: Vec<Finding>,
}

impl Calibrated {
    fn calibration(&self, session: &Session, options: &FuseOptions) -> Calibration {
        let sensors = self
            .tracks
            .iter()
            .enumerate()
            .map(|(k, track)| SensorCalibration {
                name: track.name.clone(),
                segment: track.segment,
                clock: sensor_clock(&self.sync, &track.name),
                gyro_bias: self.gyro_bias[k],
                earth_to_camera: self.to_camera[k],
                at_reference: self.at_reference[k],
            })
            .collect();
        Calibration {
            sensors,
            kinect_clock: kinect_clock(&self.sync),
            clock_sensor: clock_track(session, &self.tracks).unwrap_or(0),
            rate_hz: session.manifest.imu.rate_hz,
            filter: filter_settings(options, session.manifest.imu.rate_hz),
            reference_time_s: self.reference.time_s(),
            reference_positions: self.reference_positions,
            sensor_max_gap_s: options.sensor_max_gap_s,
            torso_max_gap_s: options.torso_max_gap_s,
            hinge_axes: self.hinge_axes.clone(),
        }
    }
}

/// How far [`fuse`] has got, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress<'a> {
    /// A step of the method starts ([`STAGES`] in all, not every one on
    /// every session), named for the user.
    Stage(&'a str),
    /// The share of the current step done, 0 to 1: said by the steps that
    /// take long on a long session.
    Within(f64),
}

/// The most steps [`fuse`] announces with [`Progress::Stage`].
pub const STAGES: usize = 7;

/// The paper's method on one session.
pub fn fuse(
    session: &Session,
    options: &FuseOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<FuseOutput, FuseError> {
    let mut kept = KeptInstants::default();
    let input = SessionInput::Borrowed(session);
    let mut output = fuse_into(input, options, &mut kept, progress).map_err(|e| match e {
        FuseIntoError::Fuse(e) => e,
        FuseIntoError::Sink(never) => match never {},
    })?;
    (output.skeleton, output.orientations) = kept.into_parts(&output.angles.time_s);
    Ok(output)
}

/// Why [`fuse_into`] stopped: the method, or the sink.
#[derive(Debug, thiserror::Error)]
pub enum FuseIntoError<E: std::error::Error + 'static> {
    /// A step of the method failed.
    #[error(transparent)]
    Fuse(#[from] FuseError),
    /// The sink could not take a block of instants.
    #[error(transparent)]
    Sink(E),
}

/// The session [`fuse_into`] reads: borrowed as it is, or lent with leave
/// to let its IMU samples go once the method has done with them (before
/// the fusion over time), for a caller that does not read them afterwards:
/// a long session's samples are the largest thing it holds.
#[derive(Debug)]
pub enum SessionInput<'a> {
    /// Read only.
    Borrowed(&'a Session),
    /// Each sensor's samples and magnetometer column emptied once the
    /// method has read them (its name, segment, file and set-aside
    /// readings kept); the output's `sensor_times_s` are then empty too.
    ReleasingSamples(&'a mut Session),
}

impl SessionInput<'_> {
    fn session(&self) -> &Session {
        match self {
            SessionInput::Borrowed(session) => session,
            SessionInput::ReleasingSamples(session) => session,
        }
    }

    /// Lets the samples go if lent so; whether they went.
    fn release_samples(&mut self) -> bool {
        let SessionInput::ReleasingSamples(session) = self else {
            return false;
        };
        for imu in &mut session.imus {
            imu.series.samples = Vec::new();
            imu.series.mag = None;
        }
        true
    }
}

/// As [`fuse`], but the fused poses and sensor orientations go to `sink`
/// as they are made, block by block in order, instead of into the output:
/// its `skeleton` is empty, its `orientations` have no columns.
pub fn fuse_into<S: InstantSink>(
    mut input: SessionInput<'_>,
    options: &FuseOptions,
    sink: &mut S,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<FuseOutput, FuseIntoError<S::Error>> {
    options
        .validate()
        .map_err(|e| FuseIntoError::Fuse(e.into()))?;
    let session = input.session();
    let calibrated = calibrate_session(session, options, progress).map_err(FuseIntoError::Fuse)?;
    let calibration = calibrated.calibration(session, options);
    let Calibrated {
        sync,
        tracks,
        rest,
        kinect,
        reference,
        at_reference,
        reference_positions,
        mut findings,
        ..
    } = calibrated;
    let torso_path = match options.torso_fusion {
        true => fused_torso_path(session, &tracks, &kinect, rest),
        false => None,
    };
    if let Some((_, path)) = &torso_path {
        findings.push(Finding::TorsoPath(path.clone()));
    }
    progress(Progress::Stage("fusing the skeleton"));
    let times = output_times(session, &tracks);
    let (motion_s, motion_start) = motion_interval_s(session, &sync, &times, options);
    let released = input.release_samples();
    let angles = fuse_over_time(
        &OverTimeInput {
            times: &times,
            tracks: &tracks,
            at_reference: &at_reference,
            reference_positions: &reference_positions,
            kinect: &kinect,
            torso_path: torso_path.as_ref().map(|(path, _)| path),
        },
        options,
        sink,
        progress,
    )
    .map_err(FuseIntoError::Sink)?;
    // The tracks (an orientation per sample) are done with: let go before
    // the velocity columns are added, so the two are never held together.
    // Their times are each sensor's sample times on the session clock.
    drop(torso_path);
    let sensor_times_s = match released {
        true => Vec::new(),
        false => tracks.into_iter().map(|t| t.track.time_s).collect(),
    };
    let angles = with_velocities(angles, &VelocitySettings::default());
    let kinect_angles = with_velocities(kinect_flexion(&kinect), &KINECT_VELOCITY);
    Ok(FuseOutput {
        angles,
        kinect_angles,
        skeleton: Vec::new(),
        kinect,
        orientations: AngleSeries {
            time_s: times,
            columns: Vec::new(),
        },
        sync,
        sensor_times_s,
        reference,
        motion_s,
        motion_start,
        findings,
        calibration,
    })
}

/// Sections 3.1, 2.2, 2.3 and the reference skeleton of 2.4: everything
/// before the fusion over time.
fn calibrate_session(
    session: &Session,
    options: &FuseOptions,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Calibrated, FuseError> {
    let mut findings = vec![Finding::Synchronisation];
    progress(Progress::Stage(match session.manifest.sync.method {
        SyncMethod::Jumps => "synchronising clocks by the jumps and the motion",
        SyncMethod::Motion => "synchronising clocks by the motion",
    }));
    let sync = synchronise_session(session)?;
    if sync.motion.is_some() {
        findings.push(Finding::MotionClocks);
    }
    if session.imus.iter().any(|s| !s.set_aside.is_empty()) {
        findings.push(Finding::SetAside);
    }
    let sensor_times_s = session_times(session, &sync);
    let times = &sensor_times_s;
    let plank_to_kinect = session.manifest.calibration.plank_to_kinect;
    let plank = plank_to_kinect
        .map(|_| plank_interval(session, times))
        .transpose()?;
    let hinges = match options.hinge_axes {
        true => fit_hinges(session, times, &sync, options),
        false => Vec::new(),
    };
    progress(Progress::Stage("taking the reference skeleton"));
    let kinect = kinect_on_session_clock(session, &sync);
    let first_landing = sync
        .landings_session_s
        .first()
        .copied()
        .unwrap_or(f64::INFINITY);
    let after_plank = plank.map_or(f64::NEG_INFINITY, |((_, end), _)| end);
    let before_jumps = (after_plank, first_landing - options.stand_before_landing_s);
    let reference = choose_reference(session, &kinect, times, before_jumps, options)?;
    // The still interval the calibration measures rest on: the plank, or
    // without one the stand (the subject's sway averages out of a gyro bias).
    let rest = plank.map_or(reference.interval_s, |(p, _)| p);
    let gyro_bias = match options.plank_gyro_bias {
        true => plank_gyro_bias(session, times, rest),
        false => vec![Vector3::zeros(); session.imus.len()],
    };
    progress(Progress::Stage("orienting the sensors"));
    // The tracks keep the sensor times from here on: one copy of them.
    let (earth_tracks, holes) = orient_sensors(session, sensor_times_s, &gyro_bias, options);
    if holes.iter().any(|h| !h.is_empty()) {
        findings.push(Finding::HolesBridged(bridged_holes(session, &sync, &holes)));
    }
    progress(Progress::Stage("aligning to the plank and the camera"));
    let Aligned {
        tracks,
        to_camera,
        mut finding,
    } = match (plank_to_kinect, plank) {
        (Some(q), Some(plank)) => align_to_camera(earth_tracks, q, plank)?,
        _ => tie_without_plank(earth_tracks, &kinect, reference.interval_s.0)?,
    };
    if options.plank_gyro_bias {
        let bias = GyroBias {
            over_stand_s: plank.is_none().then_some(rest),
            sensors: tracks
                .iter()
                .zip(&gyro_bias)
                .map(|(t, b)| (t.name.clone(), *b))
                .collect(),
        };
        match &mut finding {
            Finding::Plank(p) => p.gyro_bias = Some(bias),
            Finding::CameraTie(t) => t.gyro_bias = Some(bias),
            _ => {}
        }
    }
    findings.push(finding);
    findings.push(Finding::Reference);
    if let Some(f) = camera_only(&tracks, options.sensor_max_gap_s) {
        findings.push(f);
    }
    let mut tracks = tracks;
    if options.recover_dropouts {
        let drop_out_s = filter_settings(options, session.manifest.imu.rate_hz).max_gap_s();
        let hole_ends = uncertain_hole_ends(&tracks, &holes);
        let recovered = recover_headings(
            &mut tracks,
            &kinect,
            &hinges,
            reference.time_s(),
            drop_out_s,
            &hole_ends,
        );
        if !recovered.is_empty() {
            findings.push(Finding::DropoutRecovery(recovered));
        }
    }
    let mut reference_positions = Joint::ALL.map(|j| reference.position(j));
    let mut fitted_bones = Vec::new();
    if options.fit_bones {
        progress(Progress::Stage("fitting the bones over the session"));
        fitted_bones = fit_limb_bones(&tracks, &kinect);
        let mut turned = false;
        if let Some(pass) = options.camera_aid {
            progress(Progress::Stage("correcting drift from the camera"));
            let aid = CameraAid {
                pass,
                min_deg: options.camera_aid_min_deg,
            };
            let (corrections, applied) =
                correct_drift(session, rest, &mut tracks, &fitted_bones, &kinect, aid);
            findings.push(Finding::DriftCorrection(corrections));
            turned |= applied;
        }
        if options.hinge_heading && !hinges.is_empty() {
            let window = (motion_start_s(session, &sync, options).0, f64::INFINITY);
            let shared = share_hinge_headings(&hinges, &mut tracks, window);
            turned |= shared.iter().any(|h| h.heading.mean_deg().is_some());
            findings.push(Finding::HingeHeadings(shared));
        }
        if turned {
            // The bones again, now seen through the corrected orientations.
            fitted_bones = fit_limb_bones(&tracks, &kinect);
        }
    }
    if !hinges.is_empty() {
        findings.push(Finding::Hinges(hinge_findings(
            &hinges,
            &fitted_bones,
            &tracks,
        )));
    }
    let at_reference = orientations_at(&tracks, reference.time_s(), options)?;
    if options.fit_bones {
        let (fitted, bones) = place_fitted_bones(
            &fitted_bones,
            &hinges,
            &tracks,
            &at_reference,
            &reference_positions,
            options.mounting_prior.then(MountingPrior::default).as_ref(),
            options.symmetric_bones,
        );
        reference_positions = fitted;
        findings.push(Finding::BoneCalibration(bones));
    }
    let prior = match session.manifest.calibration.stand_pose {
        Some(pose @ StandPose::Neutral) => Some((StandPrior::neutral(), pose)),
        Some(pose @ StandPose::NPose) => Some((StandPrior::n_pose(), pose)),
        None => None,
    };
    if let (true, Some((prior, pose))) = (options.stand_prior, prior) {
        let axes = flexion_axes(&hinges, &at_reference);
        let angles = apply_stand_prior(&mut reference_positions, &prior, &axes);
        findings.push(Finding::StandPrior { pose, angles });
    }
    Ok(Calibrated {
        sync,
        gyro_bias,
        tracks,
        to_camera,
        rest,
        kinect,
        reference,
        at_reference,
        reference_positions,
        hinge_axes: hinges.iter().filter_map(JointHinge::trusted_axes).collect(),
        findings,
    })
}

/// Where the motion starts, session clock: a while after the first jump
/// window's last landing; without jumps (`method = "motion"`) a while
/// after the manifest's stand; minus infinity without either. With what
/// it follows.
fn motion_start_s(
    session: &Session,
    sync: &SyncResult,
    options: &FuseOptions,
) -> (f64, MotionStart) {
    let landing = match sync.windows.first() {
        Some(w) if !w.is_empty() => sync.landings_session_s.get(w.end - 1).copied(),
        _ => sync.landings_session_s.last().copied(),
    };
    let stand = session.manifest.calibration.stand.map(|s| s.end_s);
    match (landing, stand) {
        (Some(l), _) => (
            l + options.motion_after_landing_s,
            MotionStart::AfterLastLanding,
        ),
        (None, Some(end)) => (
            end + options.motion_after_landing_s,
            MotionStart::AfterStand,
        ),
        (None, None) => (f64::NEG_INFINITY, MotionStart::WholeRecording),
    }
}

/// The scored motion, session clock: from a while after the first jump
/// window's last landing (minus infinity without landings) to the end, or
/// to a while before the next window's jumps.
fn motion_interval_s(
    session: &Session,
    sync: &SyncResult,
    times: &[f64],
    options: &FuseOptions,
) -> ((f64, f64), MotionStart) {
    let landing = |i: usize| sync.landings_session_s.get(i).copied();
    let (start, after) = motion_start_s(session, sync, options);
    let last = times.last().copied().unwrap_or(0.0);
    let end = sync
        .windows
        .get(1)
        .and_then(|w| landing(w.start))
        .map_or(last, |l| last.min(l - options.stand_before_landing_s));
    ((start, end), after)
}

/// The key events of the session (landings on every sensor, impacts on the
/// shank sensors), each with the fused angles, angular velocities and joint
/// positions at its instant.
pub fn session_events(
    session: &Session,
    output: &FuseOutput,
    settings: &EventSettings,
) -> Vec<EventRow> {
    let sensors: Vec<SensorSeries<'_>> = session
        .imus
        .iter()
        .zip(&output.sensor_times_s)
        .map(|(r, t)| SensorSeries {
            name: &r.name,
            samples: &r.series.samples,
            session_time_s: t,
        })
        .collect();
    detect_events(&sensors, settings)
        .into_iter()
        .map(|event| event_row(output, event))
        .collect()
}

/// The fused state at an event's instant: the four flexions and their
/// velocities interpolated there, the skeleton of the nearest output row.
pub fn event_row(output: &FuseOutput, event: Event) -> EventRow {
    let at = [event.time_s];
    let value = |name: &str| {
        output.angles.column(name).map_or(f64::NAN, |v| {
            resample_linear(&output.angles.time_s, v, &at)[0]
        })
    };
    let nearest = output
        .angles
        .time_s
        .partition_point(|&t| t < event.time_s)
        .min(output.skeleton.len().saturating_sub(1));
    EventRow {
        angles_deg: FLEXION_COLUMNS.iter().map(|(c, _)| value(c)).collect(),
        velocities_dps: FLEXION_COLUMNS
            .iter()
            .map(|(c, _)| value(&c.replace("_deg", "_velocity_dps")))
            .collect(),
        pose: output.skeleton.get(nearest).copied().unwrap_or_default(),
        event,
    }
}

/// An event with the skeleton's state at its instant.
#[derive(Debug, Clone, PartialEq)]
pub struct EventRow {
    /// The event: its kind, sensor and instant (s, session clock).
    pub event: Event,
    /// The four flexion angles, in [`FLEXION_COLUMNS`] order.
    pub angles_deg: Vec<f64>,
    /// The four flexion angular velocities, deg/s, in [`FLEXION_COLUMNS`] order.
    pub velocities_dps: Vec<f64>,
    /// The fused skeleton at the output instant nearest the event.
    pub pose: Pose,
}

/// The Kinect's ~30 Hz frames need a wider window than the IMU rate for a
/// quadratic to see two frames on each side.
pub const KINECT_VELOCITY: VelocitySettings = VelocitySettings {
    half_window_s: 0.07,
    min_each_side: 2,
};

/// Appends `<name>_velocity_dps` for every `<name>_deg` column: its time
/// derivative by the zero-lag differentiator of [`crate::angles::velocity`].
pub fn with_velocities(mut series: AngleSeries, settings: &VelocitySettings) -> AngleSeries {
    use rayon::prelude::*;
    // Each column's derivative is its own pass over the session: the
    // columns side by side.
    let velocities: Vec<(String, Vec<f64>)> = series
        .columns
        .par_iter()
        .filter_map(|(name, values)| {
            let stem = name.strip_suffix("_deg")?;
            Some((
                format!("{stem}_velocity_dps"),
                derivative(&series.time_s, values, settings),
            ))
        })
        .collect();
    series.columns.extend(velocities);
    series
}

/// What the synchronisation needs from a session: every sensor, the clock
/// sensor, the camera, the jumps announced and where.
pub fn sync_request(session: &Session) -> SyncRequest<'_> {
    let sync = &session.manifest.sync;
    SyncRequest {
        sensors: session
            .imus
            .iter()
            .map(|r| SensorData {
                name: &r.name,
                samples: &r.series.samples,
            })
            .collect(),
        clock: &session.manifest.imu.clock,
        kinect: Some(&session.kinect),
        jumps: sync.jumps,
        windows: sync.windows.iter().map(|w| (w.start_s, w.end_s)).collect(),
    }
}

/// A sensor whose recording ends this much before the last one's is named
/// in the report, seconds: devices stopped by hand end a fraction of a
/// second apart, a sensor that died mid-session much earlier.
const EARLY_STOP_NOTE_S: f64 = 1.0;

/// The segments that follow the camera alone: those without a sensor,
/// and those whose sensor stopped early or has gaps too long to bridge.
fn camera_only(tracks: &[SensorTrack], max_gap_s: f64) -> Option<Finding> {
    let without: Vec<Segment> = Segment::ALL
        .iter()
        .filter(|s| !tracks.iter().any(|t| t.segment == **s))
        .copied()
        .collect();
    let mut entries = Vec::new();
    if !without.is_empty() {
        entries.push(CameraOnly::NoSensor(without));
    }
    let session_end = tracks
        .iter()
        .filter_map(|t| t.track.time_s.last().copied())
        .fold(f64::NEG_INFINITY, f64::max);
    for track in tracks {
        if let Some(&end) = track.track.time_s.last() {
            if session_end - end > EARLY_STOP_NOTE_S {
                entries.push(CameraOnly::StopsEarly {
                    sensor: track.name.clone(),
                    segment: track.segment,
                    end_s: end,
                    before_last_s: session_end - end,
                });
            }
        }
        let gaps: Vec<f64> = track
            .track
            .time_s
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|&d| d > max_gap_s)
            .collect();
        if !gaps.is_empty() {
            entries.push(CameraOnly::Gaps {
                sensor: track.name.clone(),
                segment: track.segment,
                count: gaps.len(),
                longer_than_s: max_gap_s,
                total_s: gaps.iter().sum::<f64>(),
                longest_s: gaps.iter().copied().fold(0.0, f64::max),
            });
        }
    }
    (!entries.is_empty()).then_some(Finding::CameraOnly(entries))
}

/// The session's clocks synchronised by its jumps, with the default
/// settings: what `fuse` does first.
pub fn synchronise_session(session: &Session) -> Result<SyncResult, SyncError> {
    if session.manifest.sync.method == SyncMethod::Motion {
        let mut request = motion_request(
            session,
            |_| (ClockMap::IDENTITY, f64::INFINITY),
            (ClockMap::IDENTITY, f64::INFINITY),
            recording_middle_s(session),
        );
        // The gyros through each hinge, first about the protocol's z; they
        // compare best about the hinge's own axis, which a strap puts 3-10°
        // off it: fitted on the first clocks, the pairs are compared again
        // about that.
        for (device, r) in request.sensors.iter_mut().zip(&session.imus) {
            if HINGE_JOINTS.iter().any(|j| j.distal == r.segment) {
                device.hinge_with_parent = Some(HingeAxisPair::PROTOCOL);
            }
        }
        return synchronise_by_motion(
            &request,
            &MotionSettings::default(),
            &CoarseSettings::default(),
            &|first| hinge_axes_on_clocks(session, first),
        );
    }
    let mut sync = synchronise(&sync_request(session), &SyncSettings::default())?;
    refine_clocks_by_motion(session, &mut sync);
    align_hinge_pairs(session, &mut sync);
    Ok(sync)
}

/// Each shank's and forearm's clock moved onto its parent segment's
/// through their hinge ([`hinge_alignments`]), about the hinge axes fitted
/// on the clocks found so far, over the whole recording.
fn align_hinge_pairs(session: &Session, sync: &mut SyncResult) {
    let axes = hinge_axes_on_clocks(session, sync);
    if axes.is_empty() {
        return;
    }
    let map_of = |name: &str| (sensor_clock(sync, name), f64::INFINITY);
    let kinect = sync.kinect.as_ref().map_or(ClockMap::IDENTITY, |k| k.map);
    let mut request = motion_request(
        session,
        map_of,
        (kinect, f64::INFINITY),
        recording_middle_s(session),
    );
    for (distal, pair) in axes {
        request.sensors[distal].hinge_with_parent = Some(pair);
    }
    let found = hinge_alignments(&request, &MotionSettings::default());
    for alignment in &found {
        if let Some(device) = sync.sensors.iter_mut().find(|d| d.name == alignment.sensor) {
            device.map = alignment.map;
        }
    }
    sync.hinge_alignments = found;
}

/// The middle of the clock sensor's recording, its own clock: where lines
/// over the whole recording are best known.
fn recording_middle_s(session: &Session) -> f64 {
    session
        .imus
        .iter()
        .find(|r| r.name == session.manifest.imu.clock)
        .and_then(|r| {
            Some(0.5 * (r.series.samples.first()?.time_s + r.series.samples.last()?.time_s))
        })
        .unwrap_or(0.0)
}

/// Each knee's and elbow's hinge axis (`calibration::hinge`) fitted on the
/// session times of `sync`, over at most `HINGE_AXES_SPAN_S` about the
/// middle of the recording: by the distal sensor's index, the axis in its
/// frame and in its parent's.
fn hinge_axes_on_clocks(session: &Session, sync: &SyncResult) -> Vec<(usize, HingeAxisPair)> {
    let middle = recording_middle_s(session);
    let span = (
        middle - HINGE_AXES_SPAN_S / 2.0,
        middle + HINGE_AXES_SPAN_S / 2.0,
    );
    let within = |r| samples_within(r, sensor_clock(sync, &r.name), span);
    let sensor_of = |segment| session.imus.iter().position(|r| r.segment == segment);
    use rayon::prelude::*;
    HINGE_JOINTS
        .par_iter()
        .filter_map(|joint| {
            let (proximal, distal) = (sensor_of(joint.proximal)?, sensor_of(joint.distal)?);
            let (p_samples, p_times) = within(&session.imus[proximal]);
            let (d_samples, d_times) = within(&session.imus[distal]);
            let fit = hinge_axes(
                p_samples,
                &p_times,
                d_samples,
                &d_times,
                &HingeSettings::default(),
            )
            .ok()?;
            let axes = HingeAxisPair {
                own: fit.distal_axis,
                parent: fit.proximal_axis,
            };
            Some((distal, axes))
        })
        .collect()
}

/// A sensor's samples whose session times (through `clock`) lie within
/// `span`, with those times.
fn samples_within(
    r: &SensorRecording,
    clock: ClockMap,
    span: (f64, f64),
) -> (&[ImuSample], Vec<f64>) {
    let samples = &r.series.samples;
    let first = samples.partition_point(|s| clock.to_session(s.time_s) < span.0);
    let last = samples.partition_point(|s| clock.to_session(s.time_s) <= span.1);
    let samples = &samples[first..last.max(first)];
    let times = samples.iter().map(|s| clock.to_session(s.time_s)).collect();
    (samples, times)
}

/// The hinge axes for the clocks are fitted over this much of the
/// recording about its middle, s: ten minutes of motion pin an axis (the
/// fit thins to a few thousand samples), and an hour's whole would cost
/// its every sample.
const HINGE_AXES_SPAN_S: f64 = 600.0;

/// What the motion's clocks need from a session, each device with its
/// current map and that map's rate standard error.
fn motion_request<'a>(
    session: &'a Session,
    map_of: impl Fn(&str) -> (ClockMap, f64),
    (kinect_map, kinect_rate_std_error): (ClockMap, f64),
    anchor_s: f64,
) -> MotionRequest<'a> {
    let sensors = session
        .imus
        .iter()
        .map(|r| {
            let bone = r.segment.bone();
            let parent = bone
                .parent
                .and_then(|p| session.sensor_for(p))
                .map(|p| p.name.as_str());
            let (map, rate_std_error) = map_of(&r.name);
            MotionDevice {
                name: &r.name,
                samples: &r.series.samples,
                map,
                rate_std_error,
                bone: (bone.proximal, bone.distal),
                parent,
                hinge_with_parent: None,
            }
        })
        .collect();
    MotionRequest {
        sensors,
        clock: &session.manifest.imu.clock,
        kinect: &session.kinect,
        kinect_map,
        kinect_rate_std_error,
        anchor_s,
        fit_offsets: false,
    }
}

/// Each clock's drift over the whole recording from the bones' motion
/// (`sync::motion`), anchored at the first jumps; the maps take it where
/// it is more precise than the jumps'.
fn refine_clocks_by_motion(session: &Session, sync: &mut SyncResult) {
    let (Some(kinect), Some(window)) = (&sync.kinect, sync.windows.first()) else {
        return;
    };
    let landings = &sync.landings_session_s[window.clone()];
    if landings.is_empty() {
        return;
    }
    let anchor_s = landings.iter().sum::<f64>() / landings.len() as f64;
    let rate_std_error = |fit: &ClockFit| match fit.rate_fitted {
        true => fit.rate_std_error,
        false => f64::INFINITY,
    };
    let map_of = |name: &str| {
        sync.sensor(name).map_or((ClockMap::IDENTITY, 0.0), |d| {
            (d.map, rate_std_error(&d.fit))
        })
    };
    let request = motion_request(
        session,
        map_of,
        (kinect.map, rate_std_error(&kinect.fit)),
        anchor_s,
    );
    // No gyros through the hinges here: a joint's two sensors are put on
    // one clock afterwards, about their fitted axes ([`align_hinge_pairs`]);
    // the protocol's z would only add a biased line.
    let motion = motion_drifts(&request, &MotionSettings::default());
    for drift in &motion.sensors {
        if let Some(device) = sync.sensors.iter_mut().find(|d| d.name == drift.name) {
            device.map = drift.map;
        }
    }
    if let Some(k) = sync.kinect.as_mut() {
        k.map = motion.kinect.map;
    }
    sync.motion = Some(motion);
}

fn sensor_clock(sync: &SyncResult, name: &str) -> ClockMap {
    // Every sensor of the session was in the request, so each has a map;
    // the identity is only what the clock sensor itself gets.
    sync.sensor(name)
        .map(|s| s.map)
        .unwrap_or(ClockMap::IDENTITY)
}

/// Each sensor's sample times on the session clock.
pub fn session_times(session: &Session, sync: &SyncResult) -> Vec<Vec<f64>> {
    session
        .imus
        .iter()
        .map(|r| {
            let clock = sensor_clock(sync, &r.name);
            r.series
                .samples
                .iter()
                .map(|s| clock.to_session(s.time_s))
                .collect()
        })
        .collect()
}

/// Paper 2.3: the interval in which all sensors lay on the plank, from the
/// manifest or found in the data.
fn plank_interval(
    session: &Session,
    times: &[Vec<f64>],
) -> Result<((f64, f64), PlankSource), FuseError> {
    if let Some(p) = session.manifest.calibration.plank {
        return Ok(((p.start_s, p.end_s), PlankSource::Manifest));
    }
    let sensors: Vec<(&[f64], &[ImuSample])> = times
        .iter()
        .zip(&session.imus)
        .map(|(t, r)| (&t[..], &r.series.samples[..]))
        .collect();
    let found =
        detect_plank(&sensors, &PlankDetection::default()).ok_or(FuseError::NoPlankInterval)?;
    Ok((found, PlankSource::Detected))
}

/// Each sensor's gyroscope bias, rad/s: its mean rate while it lay still on
/// the plank (MEMS gyros read a constant offset of up to ~1 °/s at rest,
/// which a 6-axis filter integrates into heading drift).
fn plank_gyro_bias(session: &Session, times: &[Vec<f64>], plank: (f64, f64)) -> Vec<Vector3<f64>> {
    times
        .iter()
        .zip(&session.imus)
        .map(|(t, r)| gyro_bias_at_rest(t, &r.series.samples, plank).unwrap_or_else(Vector3::zeros))
        .collect()
}

/// Every sensor through Madgwick on its own clock (the filter needs only
/// time differences), its gyro bias removed first and its short holes
/// bridged; the orientations then carry the session-clock times. Also the
/// holes bridged, per sensor, on its own clock.
fn orient_sensors(
    session: &Session,
    times: Vec<Vec<f64>>,
    gyro_bias: &[Vector3<f64>],
    options: &FuseOptions,
) -> (Vec<SensorTrack>, Vec<Vec<Hole>>) {
    use rayon::prelude::*;
    // Corrected as they are read: a copy would hold the session twice.
    let unbiased: Vec<Unbiased> = session
        .imus
        .iter()
        .zip(gyro_bias)
        .map(|(r, bias)| Unbiased::new(&r.series.samples, *bias))
        .collect();
    let filter = filter_settings(options, session.manifest.imu.rate_hz);
    let step_s = 1.0 / session.manifest.imu.rate_hz;
    let bridged: Vec<Bridged> = unbiased
        .iter()
        .map(|samples| bridge_holes(samples.iter(), step_s, filter.max_gap_s()).unwrap_or_default())
        .collect();
    let filled = bridged
        .iter()
        .zip(&unbiased)
        .map(|(b, samples)| b.fill(samples.iter()));
    let mut orientations = match filter {
        FilterSettings::Madgwick(settings) => orient_session(settings, filled),
        FilterSettings::Vqf(settings) => filled
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|samples| orient_all(&mut vqf::Vqf::new(settings), samples))
            .collect(),
    };
    let mut holes = Vec::new();
    for (rotation, b) in orientations.iter_mut().zip(bridged) {
        b.keep_real(rotation);
        holes.push(b.holes);
    }
    if options.recover_dropouts {
        orientations
            .par_iter_mut()
            .zip(unbiased.par_iter())
            .zip(holes.par_iter())
            .for_each(|((rotation, samples), holes)| {
                let ends: Vec<f64> = uncertain(holes).map(|h| h.end_s).collect();
                let breaks = Breaks {
                    drop_out_s: filter.max_gap_s(),
                    uncertain_hole_ends_s: &ends,
                };
                retilt_after_gaps(*samples, rotation, &filter, &breaks);
            });
    }
    let tracks = session
        .imus
        .iter()
        .zip(orientations)
        .zip(times)
        .map(|((recording, rotation), time_s)| SensorTrack {
            name: recording.name.clone(),
            segment: recording.segment,
            track: RotationTrack { time_s, rotation },
        })
        .collect();
    (tracks, holes)
}

/// A bridged hole whose turn may be wrong by more than this (its
/// [`Hole::uncertainty_rad`]) breaks the heading like a drop-out: the
/// recovery re-anchors the stretch after it. Degrees.
const UNCERTAIN_HOLE_DEG: f64 = 2.0;

/// The holes whose bridge may be off by more than [`UNCERTAIN_HOLE_DEG`].
fn uncertain(holes: &[Hole]) -> impl Iterator<Item = &Hole> {
    holes
        .iter()
        .filter(|h| h.uncertainty_rad.to_degrees() > UNCERTAIN_HOLE_DEG)
}

/// Per sensor, the session times of the samples after its uncertain holes.
fn uncertain_hole_ends(tracks: &[SensorTrack], holes: &[Vec<Hole>]) -> Vec<Vec<f64>> {
    tracks
        .iter()
        .zip(holes)
        .map(|(t, list)| uncertain(list).map(|h| t.track.time_s[h.after]).collect())
        .collect()
}

/// The report's lines on the holes bridged, with their session times.
/// Each sensor's bridged holes, their starts on the session clock.
fn bridged_holes(session: &Session, sync: &SyncResult, holes: &[Vec<Hole>]) -> Vec<SensorHoles> {
    session
        .imus
        .iter()
        .zip(holes)
        .filter(|(_, list)| !list.is_empty())
        .map(|(recording, list)| {
            let clock = sensor_clock(sync, &recording.name);
            SensorHoles {
                sensor: recording.name.clone(),
                holes: list
                    .iter()
                    .map(|h| BridgedHole {
                        start_s: clock.to_session(h.start_s),
                        duration_s: h.end_s - h.start_s,
                        uncertainty_rad: h.uncertainty_rad,
                    })
                    .collect(),
            }
        })
        .collect()
}

/// Every sensor's stretches after a drop-out turned onto the camera's view
/// ([`reanchor_headings`]; their tilt was re-run in [`orient_sensors`]),
/// with a line per stretch for the report.
fn recover_headings(
    tracks: &mut [SensorTrack],
    kinect: &[KinectFrame],
    hinges: &[JointHinge],
    trusted_from_s: f64,
    drop_out_s: f64,
    uncertain_hole_ends_s: &[Vec<f64>],
) -> Vec<Reanchored> {
    let settings = ReanchorSettings::default();
    let breaks = |k: usize| Breaks {
        drop_out_s,
        uncertain_hole_ends_s: &uncertain_hole_ends_s[k],
    };
    let mut found = Vec::new();
    for (k, sensor) in tracks.iter_mut().enumerate() {
        let done = reanchor_headings(
            &mut sensor.track,
            sensor.segment,
            kinect,
            trusted_from_s,
            &breaks(k),
            &settings,
        );
        for r in done {
            let after = break_cause(&uncertain_hole_ends_s[k], &r);
            found.push(reanchored(sensor, &r, after, ReanchorBasis::Camera));
        }
    }
    // Then each sensor of a knee or an elbow onto its partner's heading
    // (now the camera's, where the partner dropped out too).
    for HingeAxes {
        proximal,
        proximal_axis,
        distal,
        distal_axis,
    } in hinges.iter().filter_map(JointHinge::trusted_axes)
    {
        for (this, axis, other, other_axis) in [
            (distal, distal_axis, proximal, proximal_axis),
            (proximal, proximal_axis, distal, distal_axis),
        ] {
            let (track, partner) = track_and_partner(tracks, this, other);
            let done = reanchor_on_hinge(
                &mut track.track,
                axis,
                &partner.track,
                other_axis,
                &breaks(this),
                &settings,
            );
            for r in done {
                let after = break_cause(&uncertain_hole_ends_s[this], &r);
                let onto = ReanchorBasis::Hinge {
                    partner: tracks[other].name.clone(),
                };
                found.push(reanchored(&tracks[this], &r, after, onto));
            }
        }
    }
    found
}

/// Sensor `this` to change and sensor `other` to read, two different ones.
fn track_and_partner(
    tracks: &mut [SensorTrack],
    this: usize,
    other: usize,
) -> (&mut SensorTrack, &SensorTrack) {
    debug_assert_ne!(this, other);
    if this < other {
        let (low, high) = tracks.split_at_mut(other);
        (&mut low[this], &high[0])
    } else {
        let (low, high) = tracks.split_at_mut(this);
        (&mut high[0], &low[other])
    }
}

/// What broke the heading before a re-anchored stretch.
fn break_cause(uncertain_hole_ends_s: &[f64], r: &Reanchor) -> HeadingBreak {
    match uncertain_hole_ends_s.contains(&r.start_s) {
        true => HeadingBreak::BridgedHole,
        false => HeadingBreak::DropOut,
    }
}

/// One re-anchored stretch, for the findings.
fn reanchored(
    sensor: &SensorTrack,
    r: &Reanchor,
    after: HeadingBreak,
    onto: ReanchorBasis,
) -> Reanchored {
    Reanchored {
        sensor: sensor.name.clone(),
        segment: sensor.segment,
        interval_s: (r.start_s, r.end_s),
        after,
        onto,
        sightings: r.sightings,
        turn_deg: r.turn_deg,
    }
}

/// The sensors in the camera frame.
struct Aligned {
    tracks: Vec<SensorTrack>,
    /// Each sensor's filter earth frame → camera.
    to_camera: Vec<UnitQuaternion<f64>>,
    /// How they were tied ([`Finding::Plank`] or [`Finding::CameraTie`]).
    finding: Finding,
}

/// Paper 2.3: each filter's earth frame tied to the camera through the
/// plank, where every sensor had the plank's orientation.
fn align_to_camera(
    tracks: Vec<SensorTrack>,
    plank_to_kinect: UnitQuaternion<f64>,
    (plank, source): ((f64, f64), PlankSource),
) -> Result<Aligned, FuseError> {
    // The filter's tilt settles during the first part of the plank; its
    // second half is the steadiest estimate of the plank orientation.
    let (start_s, end_s) = (0.5 * (plank.0 + plank.1), plank.1);
    let aligned = tracks
        .into_iter()
        .map(|mut sensor| {
            let on_plank: Vec<UnitQuaternion<f64>> = sensor
                .track
                .time_s
                .iter()
                .zip(&sensor.track.rotation)
                .filter(|(t, _)| (start_s..=end_s).contains(*t))
                .map(|(_, q)| *q)
                .collect();
            let at_plank = mean_rotation(&on_plank).ok_or_else(|| FuseError::NoPlankSamples {
                sensor: sensor.name.clone(),
                start_s,
                end_s,
            })?;
            let to_camera = earth_to_camera(plank_to_kinect, at_plank);
            turn_track(&mut sensor, to_camera);
            Ok((sensor, to_camera))
        })
        .collect::<Result<Vec<_>, FuseError>>()?;
    let (aligned, to_camera): (Vec<SensorTrack>, Vec<UnitQuaternion<f64>>) =
        aligned.into_iter().unzip();
    let finding = Finding::Plank(PlankTie {
        interval_s: plank,
        source,
        sensors: aligned.len(),
        gyro_bias: None,
    });
    Ok(Aligned {
        tracks: aligned,
        to_camera,
        finding,
    })
}

/// A sensor's track carried from its filter's earth frame by `to_camera`.
fn turn_track(sensor: &mut SensorTrack, to_camera: UnitQuaternion<f64>) {
    for q in &mut sensor.track.rotation {
        *q = to_camera * *q;
    }
}

/// A session without a plank step: each filter's earth frame tied to the
/// camera by what the camera shows of its segment from `from_s` (the stand)
/// on ([`tie_to_camera`]).
fn tie_without_plank(
    mut tracks: Vec<SensorTrack>,
    kinect: &[KinectFrame],
    from_s: f64,
) -> Result<Aligned, FuseError> {
    let inputs: Vec<TieInput<'_>> = tracks
        .iter()
        .map(|t| TieInput {
            segment: t.segment,
            track: &t.track,
        })
        .collect();
    let settings = TieSettings {
        from_s,
        heading: ReanchorSettings::default(),
    };
    let ties = tie_to_camera(&inputs, kinect, &settings)?;
    let mut sensors = Vec::with_capacity(tracks.len());
    let mut to_camera = Vec::with_capacity(tracks.len());
    for (sensor, tie) in tracks.iter_mut().zip(&ties) {
        sensors.push(SensorTie {
            sensor: sensor.name.clone(),
            segment: sensor.segment,
            sightings: tie.sightings,
            residual_deg: tie.residual_deg,
        });
        turn_track(sensor, tie.earth_to_camera);
        to_camera.push(tie.earth_to_camera);
    }
    let finding = Finding::CameraTie(CameraTie {
        from_s,
        sensors,
        gyro_bias: None,
    });
    Ok(Aligned {
        tracks,
        to_camera,
        finding,
    })
}

/// The camera's clock map (the identity when it was not synchronised).
fn kinect_clock(sync: &SyncResult) -> ClockMap {
    sync.kinect
        .as_ref()
        .map(|k| k.map)
        .unwrap_or(ClockMap::IDENTITY)
}

fn kinect_on_session_clock(session: &Session, sync: &SyncResult) -> Vec<KinectFrame> {
    let clock = kinect_clock(sync);
    session
        .kinect
        .iter()
        .map(|f| KinectFrame {
            time_s: clock.to_session(f.time_s),
            ..f.clone()
        })
        .collect()
}

/// The stand of the manifest, or else the stillest camera window in which
/// every sensor is still too (so not while sensors are being strapped on),
/// after the plank and before the jumps.
fn choose_reference(
    session: &Session,
    kinect: &[KinectFrame],
    times: &[Vec<f64>],
    between: (f64, f64),
    options: &FuseOptions,
) -> Result<ReferencePose, FuseError> {
    let interval = match session.manifest.calibration.stand {
        Some(stand) => (stand.start_s, stand.end_s),
        None => {
            let sensors: Vec<(&[f64], &[ImuSample])> = times
                .iter()
                .zip(&session.imus)
                .map(|(t, r)| (&t[..], &r.series.samples[..]))
                .collect();
            let detection = PlankDetection::default();
            most_stable_window(kinect, options.stand_window_s, |w| {
                w.0 >= between.0 && w.1 <= between.1 && all_still(&sensors, w, &detection)
            })?
        }
    };
    Ok(reference_pose(kinect, interval)?)
}

/// Every sensor's orientation at `t` (the reference instant).
fn orientations_at(
    tracks: &[SensorTrack],
    t: f64,
    options: &FuseOptions,
) -> Result<Vec<UnitQuaternion<f64>>, FuseError> {
    tracks
        .iter()
        .map(|s| {
            s.track.at(t, options.sensor_max_gap_s).ok_or_else(|| {
                FuseError::NoReferenceOrientation {
                    sensor: s.name.clone(),
                    time_s: t,
                }
            })
        })
        .collect()
}

/// The output instants: the nominal IMU rate over the span of the clock
/// sensor's recording.
fn output_times(session: &Session, tracks: &[SensorTrack]) -> Vec<f64> {
    let clock = clock_track(session, tracks).map(|k| &tracks[k]);
    let Some((&first, &clock_last)) =
        clock.and_then(|c| c.track.time_s.first().zip(c.track.time_s.last()))
    else {
        return Vec::new();
    };
    // The output does not stop because the clock's sensor did: when it
    // stopped early (it died), the instants go on as long as most sensors
    // record, on the same grid.
    let mut ends: Vec<f64> = tracks
        .iter()
        .filter_map(|t| t.track.time_s.last().copied())
        .collect();
    ends.sort_by(f64::total_cmp);
    let most_end = ends.get(ends.len() / 2).copied().unwrap_or(clock_last);
    let last = match most_end - clock_last > EARLY_STOP_NOTE_S {
        true => most_end,
        false => clock_last,
    };
    let step = 1.0 / session.manifest.imu.rate_hz;
    let count = ((last - first) / step).floor() as usize + 1;
    (0..count).map(|k| first + k as f64 * step).collect()
}

/// The index of the sensor whose recording spans the output instants: the
/// manifest's clock sensor, else the first.
fn clock_track(session: &Session, tracks: &[SensorTrack]) -> Option<usize> {
    tracks
        .iter()
        .position(|t| t.name == session.manifest.imu.clock)
        .or((!tracks.is_empty()).then_some(0))
}

/// The camera's torso rotation is bridged across losses this long, s, for a
/// torso whose sensor is absent or dead ([`CameraJoints::with_torso_max_gap`]).
const TORSO_ROTATION_MAX_GAP_S: f64 = 2.0;

/// One block of instants, fused on a thread, with the sink's own state.
#[derive(Default)]
struct FusedBlock<B> {
    fused: FusedRows,
    sink: B,
}

/// What a block's instants came to.
#[derive(Default)]
struct FusedRows {
    poses: Vec<Pose>,
    angles: Vec<InstantAngles>,
    /// Every sensor's orientation per instant, instant-major.
    orientations: Vec<Option<UnitQuaternion<f64>>>,
}

impl FusedRows {
    /// The rows as the sink sees them: instants `range` of `times`.
    fn instants<'a>(
        &'a self,
        range: std::ops::Range<usize>,
        times: &'a [f64],
        sensors: &'a [String],
    ) -> FusedInstants<'a> {
        FusedInstants {
            first: range.start,
            time_s: &times[range],
            poses: &self.poses,
            orientations: &self.orientations,
            sensors,
        }
    }
}

/// Instants fused per block: a few thousand, so a wave of blocks on every
/// core is a few megabytes.
const INSTANTS_PER_BLOCK: usize = 4096;

/// What the fusion over time starts from: the output instants, the
/// calibrated tracks and reference skeleton, the camera, the torso path.
struct OverTimeInput<'a> {
    times: &'a [f64],
    tracks: &'a [SensorTrack],
    at_reference: &'a [UnitQuaternion<f64>],
    reference_positions: &'a [Vector3<f64>; Joint::COUNT],
    kinect: &'a [KinectFrame],
    torso_path: Option<&'a PositionTrack>,
}

/// Equations 5-6 at every output instant: the angles of the result, the
/// poses and each sensor's orientation there to `sink`.
fn fuse_over_time<S: InstantSink>(
    input: &OverTimeInput<'_>,
    options: &FuseOptions,
    sink: &mut S,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<AngleSeries, S::Error> {
    let &OverTimeInput {
        times,
        tracks,
        at_reference,
        reference_positions,
        kinect,
        torso_path,
    } = input;
    let camera = CameraJoints::new(kinect, options.torso_max_gap_s)
        .with_torso_max_gap(TORSO_ROTATION_MAX_GAP_S);
    // The fused path has a sample at every torso-sensor sample; a gap
    // there means no position.
    let torso_at = |t: f64| match torso_path {
        Some(path) => path.at(t, TORSO_PATH_MAX_STEP_S),
        None => camera.position(Joint::Torso, t),
    };
    let segments: Vec<Segment> = tracks.iter().map(|s| s.segment).collect();
    let sensors: Vec<String> = tracks.iter().map(|s| s.name.clone()).collect();
    let step = FusionStep {
        segments: &segments,
        at_reference,
        reference_positions,
    };
    let mut angle_columns = empty_angle_columns(times.len());
    sink.begin(&FusionPlan {
        time_s: times,
        sensors: &sensors,
        kinect,
    })?;
    // Every instant is fused from the tracks alone, independent of the
    // others: blocks of instants on every core, taken in order. Each
    // sensor's orientation is looked up once per instant, for the fusion
    // and for the sink alike.
    parallel::in_waves(
        times.len(),
        INSTANTS_PER_BLOCK,
        FusedBlock::<S::Block>::default,
        |range, block| {
            let rows = &mut block.fused;
            rows.poses.clear();
            rows.angles.clear();
            rows.orientations.clear();
            // The block's instants increase: each track read onward.
            let mut seekers = vec![Seeker::default(); tracks.len()];
            for &t in &times[range.clone()] {
                let first = rows.orientations.len();
                rows.orientations.extend(
                    tracks
                        .iter()
                        .zip(&mut seekers)
                        .map(|(s, seeker)| s.track.at_from(seeker, t, options.sensor_max_gap_s)),
                );
                let fused = step.fuse(
                    &rows.orientations[first..],
                    |segment| camera.motion(segment, t, reference_positions),
                    torso_at(t),
                );
                rows.poses.push(fused.pose);
                rows.angles.push(fused.angles);
            }
            S::prepare(
                &block.fused.instants(range, times, &sensors),
                &mut block.sink,
            )
        },
        |range, block| {
            progress(Progress::Within(range.end as f64 / times.len() as f64));
            for row in &block.fused.angles {
                push_angle_row(&mut angle_columns, row);
            }
            sink.take(
                &block.fused.instants(range, times, &sensors),
                &mut block.sink,
            )
        },
    )?;
    Ok(AngleSeries {
        time_s: times.to_vec(),
        columns: angle_columns,
    })
}

/// The specific force sensor `index` felt on the plank, mean, in the camera
/// frame: gravity as that sensor and its alignment see it (its own
/// accelerometer bias and the plank alignment's tilt included).
fn felt_on_plank(
    session: &Session,
    track: &SensorTrack,
    index: usize,
    plank: (f64, f64),
) -> Option<Vector3<f64>> {
    let samples = &session.imus[index].series.samples;
    let felt: Vec<Vector3<f64>> = track
        .track
        .time_s
        .iter()
        .zip(&track.track.rotation)
        .zip(samples)
        .filter(|((t, _), _)| (plank.0..=plank.1).contains(*t))
        .map(|((_, r), s)| r * s.acc)
        .filter(|a| a.iter().all(|c| c.is_finite()))
        .collect();
    (!felt.is_empty()).then(|| felt.iter().sum::<Vector3<f64>>() / felt.len() as f64)
}

/// Longest step of the fused torso path that is interpolated across,
/// seconds: a few missing samples at 256 Hz.
const TORSO_PATH_MAX_STEP_S: f64 = 0.05;

/// The torso joint's path from the torso sensor's acceleration and the
/// camera ([`fuse_torso`]), and the report's lines; `None` without a torso
/// sensor.
fn fused_torso_path(
    session: &Session,
    tracks: &[SensorTrack],
    kinect: &[KinectFrame],
    plank: (f64, f64),
) -> Option<(PositionTrack, TorsoPath)> {
    let index = tracks.iter().position(|t| t.segment == Segment::Torso)?;
    let track = &tracks[index].track;
    let samples = &session.imus[index].series.samples;
    let in_camera = |i: usize| track.rotation[i] * samples[i].acc;
    let gravity = felt_on_plank(session, &tracks[index], index, plank)?;
    let accelerations: Vec<TorsoAcceleration> = (0..samples.len())
        .map(|i| TorsoAcceleration {
            time_s: track.time_s[i],
            acc: in_camera(i) - gravity,
        })
        .filter(|a| a.acc.iter().all(|c| c.is_finite()))
        .collect();
    let sightings: Vec<TorsoSighting> = kinect
        .iter()
        .filter(|f| f.joint(Joint::Torso).confidence >= 1.0)
        .filter_map(|f| {
            Some(TorsoSighting {
                time_s: f.time_s,
                position: f.position(Joint::Torso)?,
            })
        })
        .collect();
    let path = fuse_torso(&accelerations, &sightings, &TorsoSettings::default());
    let finding = TorsoPath {
        sensor: tracks[index].name.clone(),
        used: path.used,
        rejected: path.rejected,
        gravity_m_s2: gravity.norm(),
    };
    let track = PositionTrack::from_samples(path.time_s.into_iter().zip(path.position));
    Some((track, finding))
}

/// The rows of angles as the table of a fused run (angles.csv's columns:
/// the four flexions, then the equation-7 angles); the live engine's
/// frames go through it too.
pub fn angle_table(time_s: Vec<f64>, rows: &[InstantAngles]) -> AngleSeries {
    let mut columns = empty_angle_columns(rows.len());
    for row in rows {
        push_angle_row(&mut columns, row);
    }
    AngleSeries { time_s, columns }
}

/// angles.csv's columns, empty, with room for `rows`.
fn empty_angle_columns(rows: usize) -> Vec<(String, Vec<f64>)> {
    angle_column_names()
        .into_iter()
        .map(|name| (name, Vec::with_capacity(rows)))
        .collect()
}

/// One instant's angles appended to [`empty_angle_columns`]' columns.
fn push_angle_row(columns: &mut [(String, Vec<f64>)], row: &InstantAngles) {
    for ((_, column), value) in columns.iter_mut().zip(row.values()) {
        column.push(value);
    }
}

/// The four flexion angles straight from the camera, per frame.
fn kinect_flexion(kinect: &[KinectFrame]) -> AngleSeries {
    let rows: Vec<[f64; 4]> = kinect
        .iter()
        .map(|f| FlexionAngles::from_kinect(f).values())
        .collect();
    AngleSeries {
        time_s: kinect.iter().map(|f| f.time_s).collect(),
        columns: FLEXION_COLUMNS
            .iter()
            .enumerate()
            .map(|(k, (name, _))| (name.to_string(), rows.iter().map(|r| r[k]).collect()))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_methods_and_the_bone_fit_off_are_valid_options() {
        for options in [
            FuseOptions::default(),
            FuseOptions::paper(),
            FuseOptions::default().without_bone_fit(),
        ] {
            assert_eq!(options.validate(), Ok(()));
        }
    }

    #[test]
    fn an_option_needing_the_bone_fit_is_refused_without_it() {
        let paper = FuseOptions::paper();
        let cases = [
            (
                FuseOptions {
                    hinge_axes: true,
                    ..paper
                },
                "hinge_axes",
            ),
            (
                FuseOptions {
                    camera_aid: Some(CameraAidPass::Causal),
                    ..paper
                },
                "camera_aid",
            ),
            (
                FuseOptions {
                    fit_bones: false,
                    ..FuseOptions::default()
                },
                "camera_aid",
            ),
        ];
        for (options, name) in cases {
            assert_eq!(options.validate(), Err(OptionsError::NeedsBoneFit { name }));
        }
        let without_hinges = FuseOptions {
            hinge_axes: false,
            ..FuseOptions::default()
        };
        assert_eq!(
            without_hinges.validate(),
            Err(OptionsError::NeedsHingeAxes {
                name: "hinge_heading"
            })
        );
    }

    #[test]
    fn numbers_out_of_range_are_refused_by_name() {
        for (options, name) in [
            (
                FuseOptions {
                    beta: -0.1,
                    ..FuseOptions::default()
                },
                "beta",
            ),
            (
                FuseOptions {
                    sensor_max_gap_s: 0.0,
                    ..FuseOptions::default()
                },
                "sensor_max_gap_s",
            ),
            (
                FuseOptions {
                    camera_aid_min_deg: f64::NAN,
                    ..FuseOptions::default()
                },
                "camera_aid_min_deg",
            ),
        ] {
            match options.validate() {
                Err(OptionsError::OutOfRange { name: found, .. }) => assert_eq!(found, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }
}
