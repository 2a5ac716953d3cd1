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
