//! What the simulator knows and a real session does not: the content of
//! `DIR.truth/truth.json`, and the rows of the truth CSVs.

use std::collections::BTreeMap;

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use skelfuse_core::angles::FlexionAngles;
use skelfuse_core::eval::angles::AngleSeries;
use skelfuse_core::skeleton::Pose;

pub use super::scenario::ClockModel;

/// The clock model every `clocks` entry follows.
pub const CLOCK_MODEL: &str =
    "clock_time = offset_s + (1 + drift_ppm * 1e-6) * true_time; session clock = clock of T";

/// What the segment frames and the misalignments mean.
pub const SEGMENT_FRAMES: &str = "segment frame: origin at the bone's proximal joint (torso: the \
torso joint); limbs: x along the bone toward the distal joint, z medial (the distal joint's \
flexion axis), y = z x x; torso: x from the neck toward the torso joint (down), z toward the \
back. sensor -> camera = segment -> camera * misalignment_wxyz; position_in_segment_m is the \
sensor centre in the segment frame";

/// One sensor's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SensorTruth {
    /// The segment's name, e.g. `right_thigh`.
    pub segment: String,
    /// Sensor frame in the segment frame, [w, x, y, z].
    pub misalignment_wxyz: [f64; 4],
    /// Angle of the misalignment rotation, degrees.
    pub misalignment_deg: f64,
    /// Sensor centre in the segment frame (see [`SEGMENT_FRAMES`]), m.
    pub position_in_segment_m: [f64; 3],
    /// First and last sample, true time.
    pub recording_true_s: [f64; 2],
    /// Picked up from the plank, on the segment, strapped and still.
    pub mounting_true_s: BTreeMap<String, f64>,
    /// The errors drawn for it ([`super::imu_model::ImuErrors`]: scale, bias,
    /// drop rate, radio drop-outs).
    pub errors: serde_json::Value,
    /// What its stream did ([`super::imu_model::ImuStats`]: samples, drops,
    /// saturation, peaks, final bias).
    pub stream: serde_json::Value,
}

/// The content of truth.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthInfo {
    /// The generator's name and version ([`super::GENERATOR`]).
    pub generator: String,
    /// The session's name (its folder's name).
    pub name: String,
    /// The preset's name, e.g. `realistic`.
    pub preset: String,
    /// The seed the session was drawn from.
    pub seed: u64,
    /// The motion clip: file, length unit, frame time, joint mapping, estimated
    /// stature.
    pub source: serde_json::Value,
    /// How the `clocks` entries map true time to each device clock
    /// ([`CLOCK_MODEL`]).
    pub clock_model: String,
    /// Every IMU by name, and `kinect`.
    pub clocks: BTreeMap<String, ClockModel>,
    /// plank, mounting, stand, jumps, motion, end_stand.
    pub phases_true_s: BTreeMap<String, [f64; 2]>,
    /// The same phases, session clock, s.
    pub phases_session_s: BTreeMap<String, [f64; 2]>,
    /// The manifest's intervals (session clock).
    pub manifest: BTreeMap<String, [f64; 2]>,
    /// The neutral stand as drawn (degrees) and its reference angles.
    pub stand_pose: serde_json::Value,
    /// Jump touch-downs, true time, s.
    pub landings_true_s: Vec<f64>,
    /// Jump touch-downs, session clock, s.
    pub landings_session_s: Vec<f64>,
    /// Jump take-offs, session clock, s.
    pub takeoffs_session_s: Vec<f64>,
    /// Per jump: times (true time), flight, crouch depth, heel raise, lean,
    /// impact.
    pub jumps: serde_json::Value,
    /// What the looping and the treadmill / turntable did to the clip.
    pub motion: serde_json::Value,
    /// Where the subject stands and faces, and the camera's height (camera
    /// frame, m, degrees).
    pub placement: serde_json::Value,
    /// Plank frame → camera, [w, x, y, z] (as in the manifest).
    pub plank_to_kinect_wxyz: [f64; 4],
    /// Each sensor's centre on the plank, camera frame, m.
    pub plank_positions_m: BTreeMap<String, [f64; 3]>,
    /// What the segment frames and misalignments mean ([`SEGMENT_FRAMES`]).
    pub segment_frames: String,
    /// Each sensor's truth, by name.
    pub sensors: BTreeMap<String, SensorTruth>,
    /// The camera model's draws and what its stream did.
    pub kinect: serde_json::Value,
    /// The truth files, by key, with a description of each.
    pub files: BTreeMap<String, String>,
    /// All the preset's numbers ([`super::presets::Params`]).
    pub preset_parameters: serde_json::Value,
}

/// One row of the truth at 250 Hz, session clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Session clock, s.
    pub time_s: f64,
    /// The true 15 joints, camera frame.
    pub pose: Pose,
    /// Flexion angles of `pose` (the reference).
    pub angles: FlexionAngles,
    /// Sensor → camera, in [`super::SENSORS`] order.
    pub orientations: [UnitQuaternion<f64>; 9],
}

/// The truth in memory.
#[derive(Debug, Clone)]
pub struct Truth {
    /// The content of truth.json.
    pub info: TruthInfo,
    /// The truth rows, in time order, on the session clock.
    pub rows: Vec<TruthRow>,
}

impl Truth {
    /// The reference angles (what reference.csv holds).
    pub fn reference(&self) -> AngleSeries {
        reference_series(&self.rows)
    }
}

/// The four flexion columns of the rows.
pub fn reference_series(rows: &[TruthRow]) -> AngleSeries {
    AngleSeries {
        time_s: rows.iter().map(|r| r.time_s).collect(),
        columns: skelfuse_core::angles::FLEXION_COLUMNS
            .iter()
            .map(|(name, get)| {
                (
                    name.to_string(),
                    rows.iter().map(|r| get(&r.angles)).collect(),
                )
            })
            .collect(),
    }
}

/// A quaternion's components as `[w, x, y, z]`.
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
