//! What a device adapter gives (one sensor's recording from a vendor's own
//! export): the inertial samples in skelfuse's units and frame conventions,
//! and the device's own orientation estimate where the export has one, so
//! our filters can be checked against the vendor's on real recordings.
//!
//! Adapters: Xsens MT Manager exports ([`xsens`]), x-IMU3 files ([`ximu3`])
//! and its UDP messages ([`ximu3_stream`]), Azure Kinect body tracking
//! ([`azure_kinect`]).

pub mod azure_kinect;
pub mod ximu3;
pub mod ximu3_stream;
pub mod xsens;

use std::path::Path;

use crate::atomic::WriteError;
use crate::results::quaternion_csv::{write_quaternion_csv, QuaternionSeries};
use crate::session::writer::write_imu_csv;
use crate::session::ImuSeries;

/// Largest rate of turn, °/s, a device's row may hold: fifty times the
/// ±2000 °/s of the fastest wearable gyros, so that only a corrupt value
/// (a bit flip, a misparsed export) is refused, never a real motion.
pub const MAX_GYRO_DPS: f64 = 1e5;

/// Largest acceleration, g, a device's row may hold: far beyond the ±400 g
/// of high-g impact sensors, for the same reason.
pub const MAX_ACC_G: f64 = 1e4;

/// The earth frame of a device's own orientation (sensor → earth).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceEarth {
    /// North-West-Up (x-io's x-IMU3 default).
    Nwu,
    /// East-North-Up (Xsens' default).
    Enu,
}

impl DeviceEarth {
    /// The name `skelfuse eval-orientation --estimate-earth` takes.
    pub fn as_str(self) -> &'static str {
        match self {
            DeviceEarth::Nwu => "nwu",
            DeviceEarth::Enu => "enu",
        }
    }
}

/// One sensor's recording as a device exported it.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceRecording {
    /// The device's name (its label in the export), usable as a file stem.
    pub name: String,
    /// Seconds on the device's clock, m/s², rad/s. No magnetometer: both
    /// vendors export it in arbitrary units (normalised to the local field),
    /// not the microtesla the session format has.
    pub series: ImuSeries,
    /// The device's own orientation estimate, sensor → `earth`; empty when
    /// the export has none.
    pub orientation: QuaternionSeries,
    /// The earth frame of `orientation` (the vendor's convention).
    pub earth: DeviceEarth,
}

impl DeviceRecording {
    /// Writes `<dir>/<name>.csv` in the session's IMU format and, when the
    /// device had an orientation, `<dir>/<name>.orientation.csv` in the
    /// format `skelfuse orient` writes. Returns the files written.
    pub fn write_to(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>, WriteError> {
        let imu = dir.join(format!("{}.csv", self.name));
        write_imu_csv(&imu, self.series.samples.iter().copied())?;
        let mut written = vec![imu];
        let known: Vec<(f64, nalgebra::UnitQuaternion<f64>)> = self
            .orientation
            .time_s
            .iter()
            .zip(&self.orientation.rotation)
            .filter_map(|(t, q)| q.map(|q| (*t, q)))
            .collect();
        if !known.is_empty() {
            let path = dir.join(format!("{}.orientation.csv", self.name));
            let (times, rotations): (Vec<f64>, Vec<_>) = known.into_iter().unzip();
            write_quaternion_csv(&path, &times, &rotations)?;
            written.push(path);
        }
        Ok(written)
    }
}

/// A device label as a file stem: letters, digits, `-` and `_` kept,
/// anything else (spaces, slashes) becomes `_`.
pub fn file_stem(label: &str) -> String {
    let stem: String = label
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        "device".into()
    } else {
        stem
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_become_safe_file_stems() {
        assert_eq!(file_stem("Right Lower Leg"), "Right_Lower_Leg");
        assert_eq!(file_stem("../etc/x"), "___etc_x");
        assert_eq!(file_stem("  "), "device");
    }
}
