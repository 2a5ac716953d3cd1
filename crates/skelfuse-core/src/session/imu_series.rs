//! One sensor's recording as read: its samples on its own clock, the
//! device's full scale and the readings set aside as beyond it.

use std::path::PathBuf;

use nalgebra::Vector3;

use crate::imu::{mag_reading, ImuSample};

/// A device's full scale, in the file's units; a reading whose magnitude
/// exceeds it by more than [`FULL_SCALE_HEADROOM`] is set aside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullScale {
    /// Accelerometer full scale, m/s² (infinite: no limit).
    pub acc_m_s2: f64,
    /// Gyroscope full scale, rad/s (infinite: no limit).
    pub gyr_rad_s: f64,
}

impl FullScale {
    /// No limit: files whose device is unknown.
    pub const NONE: FullScale = FullScale {
        acc_m_s2: f64::INFINITY,
        gyr_rad_s: f64::INFINITY,
    };

    /// From the manifest's units (g, °/s).
    pub fn from_manifest(acc_range_g: f64, gyr_range_dps: f64) -> Self {
        Self {
            acc_m_s2: acc_range_g * crate::sync::STANDARD_GRAVITY,
            gyr_rad_s: gyr_range_dps.to_radians(),
        }
    }
}

/// How far past its nominal full scale a reading may lie and still be one:
/// a saturated 16-bit reading is within half a count of the scale, and
/// vendors' true scales differ from the nominal by a fraction of a percent.
pub const FULL_SCALE_HEADROOM: f64 = 0.01;

/// A sample's reading set aside as impossible: where it was and what it read.
#[derive(Debug, Clone, PartialEq)]
pub struct SetAside {
    /// 1-based line of the file.
    pub line: u64,
    /// The first column past the full scale (`acc_x`, ..., `gyr_z`).
    pub column: &'static str,
    /// The reading in that column as read (m/s² for `acc_*`, rad/s for
    /// `gyr_*`).
    pub value: f64,
    /// The sample's time on the sensor's clock, s.
    pub time_s: f64,
}

/// One sensor's recording.
#[derive(Debug, Clone, PartialEq)]
pub struct ImuSeries {
    /// The file it was read from (or the name given to the reader).
    pub path: PathBuf,
    /// Samples in file order; times strictly increase, on the sensor's clock.
    pub samples: Vec<ImuSample>,
    /// The magnetometer, µT, when the file has `mag_*` columns: one entry
    /// per sample, [`crate::imu::NO_MAG_READING`] where a row's reading is
    /// missing. `None` for a file without the columns, so that the common
    /// 6-axis recording costs nothing for it.
    pub mag: Option<Vec<Vector3<f64>>>,
}

impl ImuSeries {
    /// Whether the file has `mag_*` columns.
    pub fn has_mag(&self) -> bool {
        self.mag.is_some()
    }

    /// Sample `index`'s magnetometer reading: `None` without the columns,
    /// where the reading is missing, or out of bounds.
    pub fn mag_at(&self, index: usize) -> Option<Vector3<f64>> {
        self.mag.as_ref()?.get(index).and_then(mag_reading)
    }

    /// The samples in order, each with its magnetometer reading (`None`
    /// as [`Self::mag_at`]): what the filters' MARG path takes.
    pub fn with_mag(&self) -> impl ExactSizeIterator<Item = (&ImuSample, Option<Vector3<f64>>)> {
        self.samples
            .iter()
            .enumerate()
            .map(|(i, s)| (s, self.mag_at(i)))
    }

    /// Time of the first and last sample (files never have zero rows).
    pub fn time_span(&self) -> Option<(f64, f64)> {
        Some((self.samples.first()?.time_s, self.samples.last()?.time_s))
    }

    /// Samples with any NaN accelerometer or gyroscope component.
    pub fn gap_count(&self) -> usize {
        self.samples
            .iter()
            .filter(|s| s.acc.iter().chain(s.gyr.iter()).any(|v| v.is_nan()))
            .count()
    }
}
