//! VQF (Laidig & Seel, "VQF: Highly accurate IMU orientation estimation with
//! bias estimation and magnetic disturbance rejection", Information Fusion
//! 91, 2023), for users who need more accuracy than Madgwick.
//!
//! The algorithm itself is the `vqf-rs` crate, a direct port of the official
//! C++ implementation; its agreement with the official `vqf` Python package
//! on the real BROAD trials is a test of this crate (`tests/peer_filters.rs`).
//! This module adapts it to the conventions of [`crate::orientation`]:
//! - VQF's 9D earth frame is East-North-Up; ours is North-West-Up, so the 9D
//!   output is turned by −90° about the vertical;
//! - VQF's low-pass filters are designed for one fixed sampling time (the
//!   nominal rate); the gyroscope step still uses each sample's own
//!   timestamp, so missing samples do not lose rotation;
//! - a step longer than [`Settings::max_gap_s`] is integrated with the
//!   nominal step only (the motion during the gap is unknown) and reported;
//!   VQF's accelerometer correction then pulls the tilt back;
//! - a non-finite gyroscope sample, or one whose time does not advance, is
//!   skipped like a missing sample; a zero or non-finite accelerometer or
//!   magnetometer sample is not used for correction (VQF ignores exact zeros,
//!   so that is what it is given).

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use vqf_rs::{Params, VQF};

use super::{OrientationFilter, StepReport};
use crate::imu::ImuSample;

/// VQF settings with their units; the tuning parameters are VQF's own.
#[derive(Clone, Copy)]
pub struct Settings {
    /// Nominal sampling rate, Hz: VQF's filter coefficients are designed for it.
    pub rate_hz: f64,
    /// Use the magnetometer when samples carry one (9D output).
    pub use_magnetometer: bool,
    /// Longest step, in seconds, that the gyro integration bridges.
    pub max_gap_s: f64,
    /// VQF's parameters (time constants in seconds, thresholds in its units);
    /// the defaults are the official package's.
    pub params: Params,
}

impl Settings {
    /// Settings for a nominal rate of `rate_hz` (Hz): 6-axis, 0.25 s longest gap, the official package's parameters.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            use_magnetometer: false,
            max_gap_s: 0.25,
            params: Params::default(),
        }
    }
}

impl std::fmt::Debug for Settings {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Settings")
            .field("rate_hz", &self.rate_hz)
            .field("use_magnetometer", &self.use_magnetometer)
            .field("max_gap_s", &self.max_gap_s)
            .field("tau_acc", &self.params.tau_acc)
            .field("tau_mag", &self.params.tau_mag)
            .finish_non_exhaustive()
    }
}

/// One VQF instance per sensor.
pub struct Vqf {
    settings: Settings,
    inner: VQF,
    last_time_s: Option<f64>,
    settling: Settling,
}

/// Where the filter is in the settling ramp after a re-start.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Settling {
    Off,
    /// From the next sample on.
    Pending,
    /// Since this sample time, s.
    Since(f64),
}

/// After a re-start (a drop-out longer than `max_gap_s`, or [`Vqf::settle`])
/// the accelerometer's time constant starts at this, s, and grows back to
/// the setting's over [`SETTLE_S`]: VQF's own 3 s takes about eight seconds
/// of limb motion to take out a 50° tilt error (measured on a simulated
/// wireless walk), most of the drop-out's damage.
const SETTLE_TAU_ACC_S: f64 = 0.4;
const SETTLE_S: f64 = 3.0;

impl Vqf {
    /// A filter with `settings`, before its first sample.
    pub fn new(settings: Settings) -> Self {
        let ts = 1.0 / settings.rate_hz;
        Self {
            inner: VQF::new(ts, None, None, Some(settings.params)),
            settings,
            last_time_s: None,
            settling: Settling::Off,
        }
    }

    /// The accelerometer time constant at `t` while settling (the setting's
    /// own once the ramp ends), `None` when not settling.
    fn settling_tau(&mut self, t: f64) -> Option<f64> {
        let since = match self.settling {
            Settling::Off => return None,
            Settling::Since(start) => t - start,
            Settling::Pending => {
                self.settling = Settling::Since(t);
                0.0
            }
        };
        let full = self.settings.params.tau_acc;
        if since >= SETTLE_S || full <= SETTLE_TAU_ACC_S {
            self.settling = Settling::Off;
            return Some(full);
        }
        Some(SETTLE_TAU_ACC_S + (full - SETTLE_TAU_ACC_S) * since / SETTLE_S)
    }

    /// The gyroscope bias VQF estimates, rad/s, sensor frame.
    pub fn bias_estimate(&self) -> Vector3<f64> {
        Vector3::from(self.inner.bias_estimate().0)
    }

    /// Whether VQF's rest detection currently finds the sensor at rest.
    pub fn rest_detected(&self) -> bool {
        self.inner.rest_detected()
    }

    /// Whether VQF currently finds the magnetic field disturbed (9D only).
    pub fn mag_disturbance_detected(&self) -> bool {
        self.inner.mag_dist_detected()
    }
}

impl OrientationFilter for Vqf {
    fn update_with_mag(&mut self, sample: &ImuSample, mag: Option<&Vector3<f64>>) -> StepReport {
        let mut report = StepReport::default();
        let gyr = sample.gyr;
        if !gyr.iter().all(|c| c.is_finite()) || !sample.time_s.is_finite() {
            report.skipped = true;
            return report;
        }
        let nominal = 1.0 / self.settings.rate_hz;
        let step = match self.last_time_s {
            None => {
                report.initialised = true;
                nominal
            }
            Some(last) => {
                let dt = sample.time_s - last;
                if dt <= 0.0 {
                    report.skipped = true;
                    return report;
                }
                if dt > self.settings.max_gap_s {
                    report.gap_reset = true;
                    self.settling = Settling::Pending;
                    nominal
                } else {
                    dt
                }
            }
        };
        self.last_time_s = Some(sample.time_s);
        if let Some(tau) = self.settling_tau(sample.time_s) {
            self.inner.set_tau_acc(tau);
        }
        self.inner.update_gyr_with_ts(gyr.into(), step);
        match usable(&sample.acc) {
            Some(acc) => self.inner.update_acc(acc),
            None => report.acc_ignored = true,
        }
        if self.settings.use_magnetometer {
            match mag.and_then(usable) {
                Some(mag) => self.inner.update_mag(mag),
                None => report.mag_ignored = true,
            }
        }
        report
    }

    fn settle(&mut self) {
        self.settling = Settling::Pending;
    }

    fn quaternion(&self) -> UnitQuaternion<f64> {
        if self.settings.use_magnetometer {
            let q = self.inner.quat_9d();
            enu_to_nwu() * to_unit(q)
        } else {
            to_unit(self.inner.quat_6d())
        }
    }
}

fn usable(v: &Vector3<f64>) -> Option<[f64; 3]> {
    (v.iter().all(|c| c.is_finite()) && v.norm() > 0.0).then(|| (*v).into())
}

fn to_unit(q: vqf_rs::Quaternion) -> UnitQuaternion<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q.0, q.1, q.2, q.3))
}

/// Rotates East-North-Up earth coordinates into North-West-Up ones: −90°
/// about the vertical (east becomes −west, north stays north).
pub fn enu_to_nwu() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn enu_to_nwu_maps_the_axes() {
        let r = enu_to_nwu();
        // ENU east (x) is NWU −y; ENU north (y) is NWU x; up stays up.
        assert_relative_eq!(r * Vector3::x(), -Vector3::y(), epsilon = 1e-15);
        assert_relative_eq!(r * Vector3::y(), Vector3::x(), epsilon = 1e-15);
        assert_relative_eq!(r * Vector3::z(), Vector3::z(), epsilon = 1e-15);
    }

    #[test]
    fn still_sensor_converges_to_gravity_up() {
        let tilt = UnitQuaternion::from_euler_angles(0.4, -0.2, 0.0);
        let acc = tilt.inverse() * Vector3::new(0.0, 0.0, 9.81);
        let mut filter = Vqf::new(Settings::new(100.0));
        for k in 0..3000 {
            filter.update(&ImuSample::new(k as f64 / 100.0, acc, Vector3::zeros()));
        }
        let up = filter.quaternion() * acc.normalize();
        assert_relative_eq!(up, Vector3::z(), epsilon = 1e-6);
        assert!(filter.rest_detected());
    }

    #[test]
    fn magnetometer_output_is_north_west_up() {
        let truth = UnitQuaternion::from_euler_angles(0.1, 0.2, 1.3);
        let acc = truth.inverse() * Vector3::new(0.0, 0.0, 9.81);
        let mag = truth.inverse() * Vector3::new(20.0, 0.0, -40.0);
        let mut settings = Settings::new(100.0);
        settings.use_magnetometer = true;
        let mut filter = Vqf::new(settings);
        for k in 0..6000 {
            filter.update_with_mag(
                &ImuSample::new(k as f64 / 100.0, acc, Vector3::zeros()),
                Some(&mag),
            );
        }
        assert!(filter.quaternion().angle_to(&truth) < 1e-3);
    }

    #[test]
    fn gyro_step_uses_the_real_timestamps() {
        // Accelerometer absent (zero): pure integration of 1 rad/s about z
        // over irregular steps must give the elapsed angle.
        let mut filter = Vqf::new(Settings::new(100.0));
        let mut t = 0.0;
        filter.update(&ImuSample::new(
            t,
            Vector3::zeros(),
            Vector3::new(0.0, 0.0, 1.0),
        ));
        let mut angle = 0.01; // the first sample integrates one nominal step
        for k in 1..100 {
            let dt = if k % 5 == 0 { 0.03 } else { 0.01 };
            t += dt;
            angle += dt;
            let report = filter.update(&ImuSample::new(
                t,
                Vector3::zeros(),
                Vector3::new(0.0, 0.0, 1.0),
            ));
            assert!(report.acc_ignored);
        }
        assert_relative_eq!(filter.quaternion().angle(), angle, epsilon = 1e-9);
    }

    #[test]
    fn non_finite_input_never_gives_nan() {
        let mut filter = Vqf::new(Settings::new(100.0));
        let bad = [f64::NAN, f64::INFINITY, 0.0];
        for k in 0..50 {
            let s = ImuSample::new(
                k as f64 * 0.01,
                Vector3::from(bad),
                Vector3::new(0.1, f64::NAN, 0.0),
            );
            filter.update(&s);
            let s = ImuSample::new(
                k as f64 * 0.01 + 0.005,
                Vector3::from(bad),
                Vector3::new(0.1, 0.0, 0.0),
            );
            filter.update(&s);
        }
        assert!(filter.quaternion().coords.iter().all(|c| c.is_finite()));
    }
}
