//! The typed manifest (`session.toml`): the sensors and their segments, the
//! calibration steps' windows and the sync protocol, as validated values.
//! Reading and checking the TOML is `skelfuse-io`'s.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::UnitQuaternion;

pub use crate::skeleton::Segment;

/// The only `format` this reader accepts.
pub const FORMAT: &str = "session/1";

/// How far from 1 the norm of `plank_to_kinect` may be. Decimal printing of
/// a unit quaternion loses ~1e-9; a norm off by more than 1e-3 is not
/// rounding but a wrong value, and normalising it would hide the mistake.
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// Highest `imu.rate_hz` taken: ten times the fastest wearable IMUs' few
/// kHz, so that only a slip of the pen (1e300) is refused.
pub const MAX_RATE_HZ: f64 = 100_000.0;

/// A time interval in seconds on the session clock, `start_s < end_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Start, session clock, s.
    pub start_s: f64,
    /// End, session clock, s.
    pub end_s: f64,
}

impl Interval {
    /// Length of the interval, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s - self.start_s
    }

    /// Whether `t` lies in `[start_s, end_s]`.
    pub fn contains(&self, t: f64) -> bool {
        self.start_s <= t && t <= self.end_s
    }
}

/// `calibration.stand_pose`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StandPose {
    /// Upright, facing the camera, arms hanging at the sides, elbows and
    /// knees nearly straight.
    Neutral,
    /// As neutral, but elbows and knees held fully straight on purpose (the
    /// N-pose of commercial inertial suits).
    NPose,
}

impl StandPose {
    /// Whether the subject stood upright, arms down, limbs (nearly) straight:
    /// what the stand priors assume.
    pub fn is_upright_extended(self) -> bool {
        matches!(self, Self::Neutral | Self::NPose)
    }
}

/// `sync.method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncMethod {
    /// Landings of vertical jumps are the sync events.
    Jumps,
    /// No jumps: the clocks are found from the motion itself.
    Motion,
}

/// Full scale assumed for a sensor whose manifest entry gives none: the
/// common range of today's wearable IMUs (e.g. the MPU-9250's and BMI160's
/// largest settings, the Xsens DOT's 16 g / 2000 °/s).
pub const DEFAULT_ACC_RANGE_G: f64 = 16.0;
/// See [`DEFAULT_ACC_RANGE_G`].
pub const DEFAULT_GYR_RANGE_DPS: f64 = 2000.0;

/// One `[imu.sensors.NAME]` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Relative to the session folder; never absolute, never with `..`.
    pub file: PathBuf,
    /// The segment the sensor is strapped to (`segment`).
    pub segment: Segment,
    /// The accelerometer's full scale, g (`acc_range_g`, default 16).
    pub acc_range_g: f64,
    /// The gyroscope's full scale, °/s (`gyr_range_dps`, default 2000).
    pub gyr_range_dps: f64,
}

/// `[imu]`.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuConfig {
    /// Nominal rate; the real sample times are in the files.
    pub rate_hz: f64,
    /// The sensor whose clock is the session clock; a key of `sensors`.
    pub clock: String,
    /// Sensor name to its entry; each segment appears at most once.
    pub sensors: BTreeMap<String, SensorConfig>,
}

/// `[calibration]`.
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationConfig {
    /// All sensors still on one plank; `None`: detect it (when
    /// `plank_to_kinect` is given) or there is no plank step.
    pub plank: Option<Interval>,
    /// Rotates plank-frame vectors into the Kinect frame (read as
    /// `[w, x, y, z]`, normalised); `None`: the session has no plank step,
    /// each sensor is tied to the camera from the recording itself.
    pub plank_to_kinect: Option<UnitQuaternion<f64>>,
    /// The subject stands still facing the camera; `None`: detect it.
    pub stand: Option<Interval>,
    /// `None`: an unspecified still pose, nothing may be assumed about it.
    pub stand_pose: Option<StandPose>,
}

/// `[sync]`.
#[derive(Debug, Clone, PartialEq)]
pub struct SyncConfig {
    /// How the clocks are tied together (`method`).
    pub method: SyncMethod,
    /// Number of vertical jumps performed in each window (at least 1); 0
    /// with [`SyncMethod::Motion`].
    pub jumps: usize,
    /// Intervals containing the jumps, in time order, not overlapping
    /// (`window`, or `windows`); empty: search the whole recording.
    pub windows: Vec<Interval>,
}

impl SyncConfig {
    /// The first jump window, where the session's clocks are first tied.
    pub fn window(&self) -> Option<Interval> {
        self.windows.first().copied()
    }
}

/// A validated `session.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct Manifest {
    /// The `[imu]` table: rate, clock sensor and sensors.
    pub imu: ImuConfig,
    /// The `[calibration]` table: plank and stand.
    pub calibration: CalibrationConfig,
    /// The `[sync]` table: method, jumps and their windows.
    pub sync: SyncConfig,
}

impl Manifest {
    /// The sensor strapped to `segment`, with its name.
    pub fn sensor_for(&self, segment: Segment) -> Option<(&str, &SensorConfig)> {
        self.imu
            .sensors
            .iter()
            .find(|(_, s)| s.segment == segment)
            .map(|(n, s)| (n.as_str(), s))
    }
}
