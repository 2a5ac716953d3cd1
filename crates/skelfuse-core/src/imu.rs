//! The inertial sample: one timestamped accelerometer + gyroscope (+ optional
//! magnetometer) reading in the sensor frame. Shared by the readers that make
//! samples and the filters that consume them.

use nalgebra::Vector3;

/// One IMU reading in the sensor frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuSample {
    /// Seconds on the sensor's own clock.
    pub time_s: f64,
    /// Specific force, m/s^2 (about +9.81 on the up axis at rest).
    pub acc: Vector3<f64>,
    /// Angular rate, rad/s.
    pub gyr: Vector3<f64>,
    /// Magnetic field, microtesla, when the sensor has one.
    pub mag: Option<Vector3<f64>>,
}

impl ImuSample {
    /// A 6-axis sample (no magnetometer).
    pub fn new(time_s: f64, acc: Vector3<f64>, gyr: Vector3<f64>) -> Self {
        Self {
            time_s,
            acc,
            gyr,
            mag: None,
        }
    }

    /// The same sample with a magnetometer reading.
    pub fn with_mag(mut self, mag: Vector3<f64>) -> Self {
        self.mag = Some(mag);
        self
    }
}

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
}
