//! The inertial sample: one timestamped accelerometer + gyroscope reading in
//! the sensor frame. Shared by the readers that make samples and the filters
//! that consume them.
//!
//! The magnetometer is not part of the sample: the method is 6-axis, most
//! files have no magnetometer, and a session holds millions of samples, so
//! a sensor's readings are kept beside its samples only when its file has
//! them (`session::ImuSeries::mag`) and handed to the filters' MARG path
//! next to the sample they belong to.

use std::ops::Range;
use std::slice;

use nalgebra::Vector3;

/// One IMU reading in the sensor frame (the magnetometer, when there is
/// one, is kept beside it: see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Seconds on the sensor's own clock.
    pub time_s: f64,
    /// Specific force, m/s^2 (about +9.81 on the up axis at rest).
    pub acc: Vector3<f64>,
    /// Angular rate, rad/s.
    pub gyr: Vector3<f64>,
}

impl ImuSample {
    /// A sample from its time, accelerometer and gyroscope.
    pub fn new(time_s: f64, acc: Vector3<f64>, gyr: Vector3<f64>) -> Self {
        Self { time_s, acc, gyr }
    }

    /// The same sample with a constant gyroscope bias, rad/s, taken out of
    /// its rate.
    pub fn without_gyro_bias(self, bias: &Vector3<f64>) -> Self {
        Self {
            gyr: self.gyr - bias,
            ..self
        }
    }
}

/// How a magnetometer column kept beside the samples marks a row without a
/// reading: a vector with a NaN component carries no field direction, so it
/// cannot be taken for a reading.
pub const NO_MAG_READING: Vector3<f64> = Vector3::new(f64::NAN, f64::NAN, f64::NAN);

/// A magnetometer column's entry as a reading: `None` for a missing one
/// (any NaN component, as [`NO_MAG_READING`]).
pub fn mag_reading(stored: &Vector3<f64>) -> Option<Vector3<f64>> {
    (!stored.iter().any(|v| v.is_nan())).then_some(*stored)
}

/// A recording read with a gyroscope bias taken out of each sample as it
/// is read ([`ImuSample::without_gyro_bias`]): a long session's samples
/// are then held once, not once raw and once corrected.
#[derive(Debug, Clone, Copy)]
pub struct Unbiased<'a> {
    samples: &'a [ImuSample],
    gyro_bias: Vector3<f64>,
}

impl<'a> Unbiased<'a> {
    /// `samples` less `gyro_bias`, rad/s (zero: the samples as they are).
    pub fn new(samples: &'a [ImuSample], gyro_bias: Vector3<f64>) -> Self {
        Self { samples, gyro_bias }
    }

    /// How many samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// The samples in `range`, with the same bias; panics out of bounds,
    /// as slicing does.
    pub fn slice(&self, range: Range<usize>) -> Self {
        Self {
            samples: &self.samples[range],
            ..*self
        }
    }

    /// The corrected samples in order.
    pub fn iter(&self) -> UnbiasedIter<'a> {
        UnbiasedIter {
            samples: self.samples.iter(),
            gyro_bias: self.gyro_bias,
        }
    }
}

impl<'a> IntoIterator for Unbiased<'a> {
    type Item = ImuSample;
    type IntoIter = UnbiasedIter<'a>;

    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// The samples of an [`Unbiased`] recording, corrected one by one.
#[derive(Debug, Clone)]
pub struct UnbiasedIter<'a> {
    samples: slice::Iter<'a, ImuSample>,
    gyro_bias: Vector3<f64>,
}

impl Iterator for UnbiasedIter<'_> {
    type Item = ImuSample;

    fn next(&mut self) -> Option<ImuSample> {
        let s = self.samples.next()?;
        Some(s.without_gyro_bias(&self.gyro_bias))
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        self.samples.size_hint()
    }
}

impl DoubleEndedIterator for UnbiasedIter<'_> {
    fn next_back(&mut self) -> Option<ImuSample> {
        let s = self.samples.next_back()?;
        Some(s.without_gyro_bias(&self.gyro_bias))
    }
}

impl ExactSizeIterator for UnbiasedIter<'_> {}

impl std::iter::FusedIterator for UnbiasedIter<'_> {}

/// The sampling rate, Hz, from the median step between the samples' times:
/// robust to the missing samples that make the mean step wrong.
pub fn median_rate_hz(samples: &[ImuSample]) -> Option<f64> {
    let times: Vec<f64> = samples.iter().map(|s| s.time_s).collect();
    median_step(&times).map(|step| 1.0 / step)
}

/// The median of the positive, finite steps between `times`; `None` when
/// there is none.
pub fn median_step(times: &[f64]) -> Option<f64> {
    let mut steps: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|dt| dt.is_finite() && *dt > 0.0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    let mid = steps.len() / 2;
    let (_, median, _) = steps.select_nth_unstable_by(mid, f64::total_cmp);
    Some(*median)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sample_is_seven_numbers() {
        // A long session holds millions of samples: a magnetometer field
        // or padding here would grow every one of them.
        assert_eq!(std::mem::size_of::<ImuSample>(), 56);
    }

    #[test]
    fn a_missing_mag_reading_is_any_nan_component() {
        let field = Vector3::new(20.0, -3.5, 40.25);
        assert_eq!(mag_reading(&field), Some(field));
        assert_eq!(mag_reading(&NO_MAG_READING), None);
        assert_eq!(mag_reading(&Vector3::new(1.0, f64::NAN, 3.0)), None);
    }

    #[test]
    fn median_rate_ignores_missing_samples() {
        let times = [0.0, 0.01, 0.02, 0.05, 0.06, 0.07, 0.2];
        let samples: Vec<_> = times
            .iter()
            .map(|&t| ImuSample::new(t, Vector3::zeros(), Vector3::zeros()))
            .collect();
        let rate = median_rate_hz(&samples).unwrap();
        assert!((rate - 100.0).abs() < 1e-9, "{rate}");
        assert_eq!(median_rate_hz(&samples[..1]), None);
    }

    #[test]
    fn unbiased_samples_are_the_corrected_copy_both_ways() {
        let samples: Vec<_> = (0..5)
            .map(|k| {
                let k = k as f64;
                ImuSample::new(
                    0.01 * k,
                    Vector3::new(k, 0.0, 9.81),
                    Vector3::new(0.1 * k, -k, 0.3),
                )
            })
            .collect();
        let bias = Vector3::new(0.013, -0.002, 0.0071);
        let copy: Vec<ImuSample> = samples
            .iter()
            .map(|s| ImuSample {
                gyr: s.gyr - bias,
                ..*s
            })
            .collect();
        let view = Unbiased::new(&samples, bias);
        assert_eq!(view.len(), 5);
        assert_eq!(view.iter().collect::<Vec<_>>(), copy);
        let back: Vec<ImuSample> = view.slice(1..4).iter().rev().collect();
        assert_eq!(back, copy[1..4].iter().rev().copied().collect::<Vec<_>>());
        let raw: Vec<ImuSample> = Unbiased::new(&samples, Vector3::zeros()).iter().collect();
        assert_eq!(raw, samples);
    }
}
