//! What each step of the pipeline found, as numbers and enums, in the order
//! the steps ran ([`crate::pipeline::FuseOutput::findings`]). Nothing here
//! is prose: the report (`skelfuse-io`'s `report::findings`) puts them into
//! words, and a program (or the Python package) reads the numbers. Where a
//! step's result is already part of the output (the clock maps, the
//! reference skeleton) or of the session (the readings set aside), the
//! finding only marks its place in the order.

use nalgebra::Vector3;

pub use crate::calibration::stand_prior::StandAngle;
use crate::fusion::hinge_heading::HingeHeading;
use crate::session::StandPose;
use crate::skeleton::{HingeJoint, Segment};

/// One step's findings.
#[derive(Debug, Clone, PartialEq)]
pub enum Finding {
    /// The clocks from the jumps: [`crate::pipeline::FuseOutput::sync`].
    Synchronisation,
    /// The clocks over the whole recording: the `motion` of
    /// [`crate::pipeline::FuseOutput::sync`].
    MotionClocks,
    /// Readings past a device's full scale, made gaps by the reader: each
    /// sensor's `set_aside` in the session.
    SetAside,
    /// Short holes in a sensor's samples bridged by the rate interpolated
    /// through them, per sensor that had any.
    HolesBridged(Vec<SensorHoles>),
    /// The sensors tied to the camera through the plank (paper 2.3).
    Plank(PlankTie),
    /// Without a plank, each sensor tied to the camera by its segment.
    CameraTie(CameraTie),
    /// The reference skeleton: [`crate::pipeline::FuseOutput::reference`].
    Reference,
    /// Segments that follow the camera alone, wholly or in stretches.
    CameraOnly(Vec<CameraOnly>),
    /// Stretches after a radio drop-out turned back onto the camera or the
    /// joint partner.
    DropoutRecovery(Vec<Reanchored>),
    /// Each limb sensor's drift correction from the camera.
    DriftCorrection(Vec<DriftCorrection>),
    /// Each knee's and elbow's hinge fit and its sensors' mounting.
    Hinges(Vec<HingeFinding>),
    /// Each knee's and elbow's two sensors put on one heading through
    /// their hinge axis.
    HingeHeadings(Vec<HingeHeadingFinding>),
    /// Each limb bone as fitted over the session.
    BoneCalibration(Vec<BoneFinding>),
    /// The stand's knee and elbow angles pulled toward how people hold
    /// the manifest's stand pose.
    StandPrior {
        /// The stand pose whose prior was applied.
        pose: StandPose,
        /// Each joint's angle before and after.
        angles: Vec<StandAngle>,
    },
    /// The torso joint fused from the torso sensor and the camera.
    TorsoPath(TorsoPath),
}

/// One sensor's bridged holes.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorHoles {
    /// The sensor's manifest name.
    pub sensor: String,
    /// Every hole, in time order.
    pub holes: Vec<BridgedHole>,
}

/// A hole in a sensor's samples, bridged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BridgedHole {
    /// Its start, session clock, s.
    pub start_s: f64,
    /// Its length on the sensor's clock, s.
    pub duration_s: f64,
    /// How far the orientation may be off at its end, rad.
    pub uncertainty_rad: f64,
}

/// The plank step.
#[derive(Debug, Clone, PartialEq)]
pub struct PlankTie {
    /// The plank interval, session clock, s.
    pub interval_s: (f64, f64),
    /// Where the interval came from.
    pub source: PlankSource,
    /// Sensors tied to the camera by `plank_to_kinect`.
    pub sensors: usize,
    /// The gyro biases removed, when they were.
    pub gyro_bias: Option<GyroBias>,
}

/// Where the plank interval came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlankSource {
    /// The manifest's `calibration.plank`.
    Manifest,
    /// Found in the recording: every sensor still with one orientation.
    Detected,
}

/// The gyro biases measured at rest and removed.
#[derive(Debug, Clone, PartialEq)]
pub struct GyroBias {
    /// Measured over the stand (no plank), session clock, s; `None`: over
    /// the plank.
    pub over_stand_s: Option<(f64, f64)>,
    /// Each sensor's bias, rad/s, in the sensor's axes.
    pub sensors: Vec<(String, Vector3<f64>)>,
}

/// The sensors tied to the camera without a plank.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraTie {
    /// The camera's view is taken from here on, session clock, s.
    pub from_s: f64,
    /// Each sensor's tie.
    pub sensors: Vec<SensorTie>,
    /// The gyro biases removed, when they were.
    pub gyro_bias: Option<GyroBias>,
}

/// One sensor tied to the camera by its segment.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorTie {
    /// The sensor's manifest name.
    pub sensor: String,
    /// Its segment.
    pub segment: Segment,
    /// Camera frames the tie rests on.
    pub sightings: usize,
    /// RMS of the directions' residuals, degrees (strap misalignment and
    /// camera noise).
    pub residual_deg: f64,
}

/// A segment, or a stretch of one, that follows the camera alone.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraOnly {
    /// Segments no sensor is strapped to.
    NoSensor(Vec<Segment>),
    /// A sensor whose recording stops well before the last one's.
    StopsEarly {
        /// The sensor's manifest name.
        sensor: String,
        /// Its segment.
        segment: Segment,
        /// Its last sample, session clock, s.
        end_s: f64,
        /// How long before the last sensor's last sample, s.
        before_last_s: f64,
    },
    /// A sensor's gaps longer than orientations are interpolated across.
    Gaps {
        /// The sensor's manifest name.
        sensor: String,
        /// Its segment.
        segment: Segment,
        /// How many.
        count: usize,
        /// The longest gap bridged, s (`FuseOptions::sensor_max_gap_s`).
        longer_than_s: f64,
        /// Their total length, s.
        total_s: f64,
        /// The longest, s.
        longest_s: f64,
    },
}

/// A stretch after a drop-out (or an uncertain bridged hole) whose heading
/// was turned back.
#[derive(Debug, Clone, PartialEq)]
pub struct Reanchored {
    /// The sensor's manifest name.
    pub sensor: String,
    /// Its segment.
    pub segment: Segment,
    /// The stretch, session clock, s.
    pub interval_s: (f64, f64),
    /// What broke the heading before it.
    pub after: HeadingBreak,
    /// What the heading was turned onto.
    pub onto: ReanchorBasis,
    /// The observations the turn rests on.
    pub sightings: usize,
    /// The turn, degrees; `None`: too few or too vertical to tell.
    pub turn_deg: Option<f64>,
}

/// What broke a sensor's heading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeadingBreak {
    /// A radio drop-out (tilt re-run both ways before the heading).
    DropOut,
    /// A bridged hole whose end is uncertain.
    BridgedHole,
}

/// What a heading was turned onto.
#[derive(Debug, Clone, PartialEq)]
pub enum ReanchorBasis {
    /// The camera's view of the segment (the tilt re-run first).
    Camera,
    /// The joint partner's hinge axis (after the camera pass).
    Hinge {
        /// The partner sensor's manifest name.
        partner: String,
    },
}

/// One limb sensor's drift correction from the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftCorrection {
    /// The sensor's manifest name.
    pub sensor: String,
    /// Its segment.
    pub segment: Segment,
    /// Camera frames used.
    pub used: usize,
    /// Camera frames left out by the gates.
    pub rejected: usize,
    /// RMS of the correction over the session, degrees.
    pub rms_deg: f64,
    /// Its largest, degrees.
    pub max_deg: f64,
    /// Whether it was applied (its RMS beyond `min_deg`).
    pub applied: bool,
    /// The camera's own spread a correction must exceed, degrees.
    pub min_deg: f64,
}

/// One knee's or elbow's two sensors put on one heading
/// (`fusion::hinge_heading`).
#[derive(Debug, Clone, PartialEq)]
pub struct HingeHeadingFinding {
    /// The joint.
    pub joint: HingeJoint,
    /// The relative heading found window by window, and taken out.
    pub heading: HingeHeading,
}

/// One knee's or elbow's hinge fit.
#[derive(Debug, Clone, PartialEq)]
pub struct HingeFinding {
    /// The joint.
    pub joint: HingeJoint,
    /// Samples the fit used.
    pub used: usize,
    /// RMS residual, rad/s.
    pub residual_rms_rad_s: f64,
    /// The weakest excitation of the directions the fit needs, rad/s.
    pub weakest_rad_s: f64,
    /// Whether the fit is trusted (and so used).
    pub trusted: bool,
    /// The proximal sensor, then the distal one.
    pub sensors: [HingeSensor; 2],
}

/// One sensor on a hinge.
#[derive(Debug, Clone, PartialEq)]
pub struct HingeSensor {
    /// The sensor's manifest name.
    pub sensor: String,
    /// The hinge axis in the sensor frame.
    pub axis: Vector3<f64>,
    /// Its mounting from the fitted bone and the axis, when the bone was
    /// fitted.
    pub mounting: Option<HingeMounting>,
}

/// A sensor's mounting on its segment, from its bone and hinge axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HingeMounting {
    /// Off the nominal mounting (x along the bone, z medial), degrees.
    pub misalignment_deg: f64,
    /// The fitted bone's angle from the axis before projection, degrees.
    pub bone_from_axis_deg: f64,
}

/// One limb bone as calibrated.
#[derive(Debug, Clone, PartialEq)]
pub enum BoneFinding {
    /// Fitted over the session.
    Fitted(FittedBone),
    /// Too few confident frames: the stand's bone kept.
    StandKept {
        /// The bone's segment.
        segment: Segment,
    },
}

/// A limb bone fitted over the session.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedBone {
    /// The bone's segment.
    pub segment: Segment,
    /// Its sensor's manifest name.
    pub sensor: String,
    /// The bone off the sensor's x axis, degrees.
    pub off_x_deg: f64,
    /// Its fitted length, m.
    pub length_m: f64,
    /// The camera's joint offset fitted with it, m.
    pub camera_offset_m: f64,
    /// Camera frames used, of those offered.
    pub used: usize,
    /// Camera frames offered.
    pub offered: usize,
    /// Spread of the camera's bone about the fit, degrees.
    pub spread_deg: f64,
    /// The fitted bone's angle from the stand's, degrees.
    pub from_stand_deg: f64,
    /// What the mounting prior did (arm bones with the prior on).
    pub mounting_prior: Option<MountingPriorFinding>,
    /// The length given, the mean with the other side's, when it differs.
    pub symmetric_length_m: Option<f64>,
}

/// What the mounting prior did to one arm bone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountingPriorFinding {
    /// Whether it was used (else the camera's bone was too far off).
    pub used: bool,
    /// The camera's bone from the sensor's x axis, degrees.
    pub camera_from_nominal_deg: f64,
    /// The camera's spread for this length, degrees.
    pub camera_sd_deg: f64,
    /// The prior's weight.
    pub prior_weight: f64,
    /// Whether the angle is about the hinge axis.
    pub on_hinge: bool,
}

/// The torso joint's fusion.
#[derive(Debug, Clone, PartialEq)]
pub struct TorsoPath {
    /// The torso sensor's manifest name.
    pub sensor: String,
    /// Camera frames used.
    pub used: usize,
    /// Camera frames left out by the gate.
    pub rejected: usize,
    /// Gravity felt on the plank, m/s².
    pub gravity_m_s2: f64,
}

/// Where the scored motion starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MotionStart {
    /// A while after the first jump window's last landing.
    AfterLastLanding,
    /// No jumps: a while after the manifest's stand.
    AfterStand,
    /// No jumps and no stand given: the whole recording.
    WholeRecording,
}
