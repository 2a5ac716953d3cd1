//! What the simulator knows and a real session does not: the content of
//! `DIR.truth/truth.json`, and the rows of the truth CSVs.

use std::collections::BTreeMap;

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use crate::angles::FlexionAngles;
use crate::eval::angles::AngleSeries;
use crate::skeleton::Pose;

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
    pub segment: String,
    /// Sensor frame in the segment frame, [w, x, y, z].
    pub misalignment_wxyz: [f64; 4],
    pub misalignment_deg: f64,
    pub position_in_segment_m: [f64; 3],
    /// First and last sample, true time.
    pub recording_true_s: [f64; 2],
    /// Picked up from the plank, on the segment, strapped and still.
    pub mounting_true_s: BTreeMap<String, f64>,
    pub errors: serde_json::Value,
    pub stream: serde_json::Value,
}

/// The content of truth.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TruthInfo {
    pub generator: String,
    pub name: String,
    pub preset: String,
    pub seed: u64,
    pub source: serde_json::Value,
    pub clock_model: String,
    /// Every IMU by name, and `kinect`.
    pub clocks: BTreeMap<String, ClockModel>,
    /// plank, mounting, stand, jumps, motion, end_stand.
    pub phases_true_s: BTreeMap<String, [f64; 2]>,
    pub phases_session_s: BTreeMap<String, [f64; 2]>,
    /// The manifest's intervals (session clock).
    pub manifest: BTreeMap<String, [f64; 2]>,
    pub stand_pose: serde_json::Value,
    pub landings_true_s: Vec<f64>,
    pub landings_session_s: Vec<f64>,
    pub takeoffs_session_s: Vec<f64>,
    pub jumps: serde_json::Value,
    pub motion: serde_json::Value,
    pub placement: serde_json::Value,
    /// Plank frame → camera, [w, x, y, z] (as in the manifest).
    pub plank_to_kinect_wxyz: [f64; 4],
    pub plank_positions_m: BTreeMap<String, [f64; 3]>,
    pub segment_frames: String,
    pub sensors: BTreeMap<String, SensorTruth>,
    pub kinect: serde_json::Value,
    pub files: BTreeMap<String, String>,
    pub preset_parameters: serde_json::Value,
}

/// One row of the truth at 250 Hz, session clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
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
    pub info: TruthInfo,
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
        columns: crate::angles::FLEXION_COLUMNS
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

pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}
