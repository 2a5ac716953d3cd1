//! Orientation filters (paper section 2.2): each IMU's orientation from its
//! gyroscope and accelerometer (and optionally magnetometer) samples.
//!
//! Convention for every filter here: quaternions are `[w, x, y, z]` and rotate
//! sensor-frame vectors into the earth frame (`v_earth = q ⊗ v_sensor ⊗ q*`).
//! The earth frame has z up (a sensor at rest reads +9.81 m/s² along the
//! axis that points up). With a magnetometer, x points to magnetic north and
//! y west: North-West-Up (NWU). Without one, the heading is arbitrary.

pub mod bridge;
pub mod madgwick;
pub mod vqf;

use std::borrow::Borrow;

use nalgebra::{UnitQuaternion, Vector3};

use crate::imu::ImuSample;

/// A filter that turns IMU samples, one at a time, into an orientation.
pub trait OrientationFilter {
    /// Feed one sample without a magnetometer reading; returns what the
    /// filter noticed.
    fn update(&mut self, sample: &ImuSample) -> StepReport {
        self.update_with_mag(sample, None)
    }
    /// Feed one sample with the magnetometer reading taken with it, µT
    /// (`None`: none). A filter set up without magnetometer ignores it.
    fn update_with_mag(&mut self, sample: &ImuSample, mag: Option<&Vector3<f64>>) -> StepReport;
    /// The current orientation, sensor to earth.
    fn quaternion(&self) -> UnitQuaternion<f64>;
    /// From the next sample on, pull the tilt in fast for a while, as after
    /// a drop-out: for a filter started where its orientation is unknown.
    /// Filters without such a mode ignore it (Madgwick re-initialises its
    /// tilt from the accelerometer instead).
    fn settle(&mut self) {}
}

/// What one update of a filter noticed, so that callers can report it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepReport {
    /// The sample initialised the filter (first sample, or after a gap).
    pub initialised: bool,
    /// The step was longer than the filter's `max_gap_s`.
    pub gap_reset: bool,
    /// The sample was not used at all (non-finite gyro, time not advancing).
    pub skipped: bool,
    /// The accelerometer was zero or non-finite: gyro-only step.
    pub acc_ignored: bool,
    /// The magnetometer was wanted but zero, non-finite or absent.
    pub mag_ignored: bool,
}

/// Which filter, with its settings, for callers that choose at run time.
#[derive(Debug, Clone, Copy)]
pub enum FilterSettings {
    /// Madgwick's gradient-descent filter.
    Madgwick(madgwick::Settings),
    /// VQF (Laidig & Seel 2023).
    Vqf(vqf::Settings),
}

impl FilterSettings {
    /// The longest step the filter bridges with its gyroscope; after a
    /// longer one it re-starts (its drop-out, see `fusion::dropouts`).
    pub fn max_gap_s(&self) -> f64 {
        match self {
            Self::Madgwick(s) => s.max_gap_s,
            Self::Vqf(s) => s.max_gap_s,
        }
    }

    /// A fresh filter of this kind with these settings, before its first sample.
    pub fn build(&self) -> Box<dyn OrientationFilter + Send> {
        match self {
            Self::Madgwick(s) => Box::new(madgwick::Madgwick::new(*s)),
            Self::Vqf(s) => Box::new(vqf::Vqf::new(*s)),
        }
    }
}

/// Runs a filter over a whole recording (its samples in order, borrowed or
/// made as they are read): one orientation per sample.
pub fn orient_all<S: Borrow<ImuSample>>(
    filter: &mut dyn OrientationFilter,
    samples: impl IntoIterator<Item = S>,
) -> Vec<UnitQuaternion<f64>> {
    samples
        .into_iter()
        .map(|s| {
            filter.update(s.borrow());
            filter.quaternion()
        })
        .collect()
}

/// [`orient_all`] with each sample's magnetometer reading beside it (as
/// [`ImuSeries::with_mag`](crate::session::ImuSeries::with_mag) gives
/// them), for a filter's MARG path.
pub fn orient_all_with_mag<S: Borrow<ImuSample>>(
    filter: &mut dyn OrientationFilter,
    samples: impl IntoIterator<Item = (S, Option<Vector3<f64>>)>,
) -> Vec<UnitQuaternion<f64>> {
    samples
        .into_iter()
        .map(|(s, mag)| {
            filter.update_with_mag(s.borrow(), mag.as_ref());
            filter.quaternion()
        })
        .collect()
}
