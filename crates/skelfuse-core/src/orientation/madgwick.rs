//! Madgwick's gradient-descent orientation filter, in the form of the paper's
//! equations 1–4 (6-axis) and of Madgwick, Harrison & Vaidyanathan (ICORR
//! 2011) equations 29–32 for the magnetometer (MARG) form.
//!
//! The quaternion rotates sensor-frame vectors into the earth frame (z up; with
//! the magnetometer North-West-Up), as in the module [`crate::orientation`].
//! The step of every sample is its own timestamp minus the previous one, so
//! missing samples lengthen the step instead of being assumed away.
//!
//! What the filter does with imperfect input (each case is reported in
//! [`StepReport`]):
//! - the first sample only initialises: from [`Settings::initial`] when given,
//!   otherwise from the accelerometer (tilt, heading zero) and, with a usable
//!   magnetometer, from the magnetometer too (heading to magnetic north);
//! - a zero or non-finite accelerometer sample gives a gyro-only step; in the
//!   MARG form a zero or non-finite magnetometer sample gives a 6-axis step;
//! - a non-finite gyroscope sample, or one whose time does not advance, is
//!   skipped as if it were missing: the next good sample integrates across it;
//! - a step longer than [`Settings::max_gap_s`] cannot be bridged by the gyro
//!   (the motion during the gap is unknown), so the orientation is
//!   re-initialised from that sample's accelerometer, keeping the current
//!   heading (6-axis) or taking the magnetometer's (MARG).

use std::borrow::Borrow;
use std::iter::Fuse;

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};

use super::{OrientationFilter, StepReport};
use crate::imu::ImuSample;

/// Filter settings with their units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Gain β of equation 1, rad/s: how fast the accelerometer (and
    /// magnetometer) pull the gyro integration back. Madgwick's own value for
    /// his MEMS sensors is √(3/4)·gyro error, e.g. 0.033 for 2.2 °/s.
    pub beta: f64,
    /// Use the magnetometer when samples carry one (MARG form).
    pub use_magnetometer: bool,
    /// Longest step, in seconds, that the gyro integration bridges; a longer
    /// step re-initialises from the accelerometer.
    pub max_gap_s: f64,
    /// Orientation at the first sample; `None` initialises from the
    /// accelerometer (and magnetometer).
    pub initial: Option<UnitQuaternion<f64>>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            beta: 0.033,
            use_magnetometer: false,
            max_gap_s: 0.25,
            initial: None,
        }
    }
}

/// The filter state: one per sensor.
#[derive(Debug, Clone)]
pub struct Madgwick {
    settings: Settings,
    q: Quaternion<f64>,
    last_time_s: Option<f64>,
}

impl Madgwick {
    /// A filter with `settings`, before its first sample.
    pub fn new(settings: Settings) -> Self {
        Self {
            settings,
            q: Quaternion::identity(),
            last_time_s: None,
        }
    }

    /// The settings the filter runs with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// One step of equation 1 over an explicit `dt` (seconds), the sample's
    /// timestamp unused: for callers that keep time themselves, such as the
    /// cross-check against a peer implementation fed the same steps.
    /// `mag`: the magnetometer reading taken with the sample, µT, as for
    /// [`OrientationFilter::update_with_mag`].
    pub fn advance(
        &mut self,
        sample: &ImuSample,
        mag: Option<&Vector3<f64>>,
        dt: f64,
    ) -> StepReport {
        let mut report = StepReport::default();
        if !(is_finite(&sample.gyr) && dt.is_finite() && dt > 0.0) {
            report.skipped = true;
            return report;
        }
        let (acc, mag) = self.references(sample, mag, &mut report);
        report.acc_ignored = acc.is_none();
        self.q = step(
            self.q,
            &sample.gyr,
            acc.as_ref(),
            mag.as_ref(),
            self.settings.beta,
            dt,
        );
        report
    }

    /// The normalised accelerometer and (when wanted) magnetometer, each
    /// `None` when it carries no direction.
    fn references(
        &self,
        sample: &ImuSample,
        mag: Option<&Vector3<f64>>,
        report: &mut StepReport,
    ) -> (Option<Vector3<f64>>, Option<Vector3<f64>>) {
        let acc = usable(&sample.acc);
        let mag = if self.settings.use_magnetometer {
            let mag = mag.and_then(usable);
            report.mag_ignored = mag.is_none();
            mag
        } else {
            None
        };
        (acc, mag)
    }

    fn initialise(&mut self, sample: &ImuSample, mag: Option<&Vector3<f64>>) -> StepReport {
        let mut report = StepReport {
            initialised: true,
            ..StepReport::default()
        };
        let (acc, mag) = self.references(sample, mag, &mut report);
        self.q = match self.settings.initial {
            Some(q) => q.into_inner(),
            None => {
                report.acc_ignored = acc.is_none();
                initial_orientation(acc, mag).into_inner()
            }
        };
        report
    }

    fn reset_after_gap(&mut self, sample: &ImuSample, mag: Option<&Vector3<f64>>) -> StepReport {
        let mut report = StepReport {
            gap_reset: true,
            ..StepReport::default()
        };
        match self.references(sample, mag, &mut report) {
            (Some(acc), mag) => {
                self.q = reinitialise_after_gap(UnitQuaternion::new_unchecked(self.q), acc, mag)
                    .into_inner();
                report.initialised = true;
            }
            // Nothing tells the new orientation: keep the old one.
            (None, _) => report.acc_ignored = true,
        }
        report
    }

    /// Whether `sample` takes the plain 6-axis step of equation 1: the
    /// filter running without magnetometer, a finite gyro, a usable
    /// accelerometer and a step within `max_gap_s`. Returns the step.
    fn plain_step(&self, sample: &ImuSample) -> Option<f64> {
        let dt = sample.time_s - self.last_time_s?;
        let plain = !self.settings.use_magnetometer
            && dt > 0.0
            && dt <= self.settings.max_gap_s
            && is_finite(&sample.gyr)
            && is_finite(&sample.acc)
            && sample.acc != Vector3::zeros();
        plain.then_some(dt)
    }
}

/// Equation 1: q_t = q_{t−1} + (q̇_ω − β ∇f/‖∇f‖) Δt, then normalised.
#[inline(always)]
fn step(
    q: Quaternion<f64>,
    gyr: &Vector3<f64>,
    acc: Option<&Vector3<f64>>,
    mag: Option<&Vector3<f64>>,
    beta: f64,
    dt: f64,
) -> Quaternion<f64> {
    let mut q_dot = q * Quaternion::from_imag(*gyr) * 0.5;
    let gradient = match (acc, mag) {
        (Some(a), Some(m)) => Some(marg_gradient(&q, a, m)),
        (Some(a), None) => Some(imu_gradient(&q, a)),
        (None, _) => None,
    };
    if let Some(g) = gradient {
        let norm = g.norm();
        // A zero gradient means the estimate already explains the
        // measurement exactly: there is no direction to correct along.
        if norm > 0.0 {
            q_dot -= g * (beta / norm);
        }
    }
    let q = q + q_dot * dt;
    // One division and four products instead of four divisions: the
    // result differs from q / |q| only in rounding.
    q * (1.0 / q.norm())
}

/// Steps a whole session's sensors through their filters, `LANES` sensors
/// at a time in one loop, each on its own core's share of the work.
///
/// One filter's step is a chain of dependent square roots and divisions, so
/// a single filter leaves most of the processor idle; `LANES` independent
/// chains stepped in one inlined loop overlap. Samples that need more than
/// the plain 6-axis step (first sample, gaps, bad data, magnetometer) go
/// through [`Madgwick::update`] lane by lane, so the result is the same as
/// filtering each sensor alone. Each recording is its samples in order,
/// borrowed or made as they are read. Returns each sensor's orientations,
/// one per sample.
pub fn orient_session<R>(
    settings: Settings,
    recordings: impl IntoIterator<Item = R>,
) -> Vec<Vec<UnitQuaternion<f64>>>
where
    R: IntoIterator,
    R::Item: Borrow<ImuSample>,
    R::IntoIter: Send,
{
    use rayon::prelude::*;
    let mut streams: Vec<Fuse<R::IntoIter>> = recordings
        .into_iter()
        .map(|r| r.into_iter().fuse())
        .collect();
    streams
        .par_chunks_mut(LANES)
        .flat_map_iter(|group| orient_lanes(settings, group))
        .collect()
}

/// Sensors stepped together in one loop: enough independent chains to fill
/// the processor's pipelines, few enough that one odd sample in a lane
/// seldom sends the whole group down the slow path.
const LANES: usize = 4;

fn orient_lanes<I>(settings: Settings, group: &mut [I]) -> Vec<Vec<UnitQuaternion<f64>>>
where
    I: Iterator,
    I::Item: Borrow<ImuSample>,
{
    let mut filters: Vec<Madgwick> = group.iter().map(|_| Madgwick::new(settings)).collect();
    let mut out: Vec<Vec<UnitQuaternion<f64>>> = group
        .iter()
        .map(|r| Vec::with_capacity(r.size_hint().0))
        .collect();
    let lanes = group.len().min(LANES);
    if lanes == 0 {
        return out;
    }
    loop {
        let mut round = [None; LANES];
        for (slot, recording) in round.iter_mut().zip(group.iter_mut()) {
            *slot = recording.next().map(|s| *s.borrow());
        }
        if round[..lanes].iter().any(Option::is_none) {
            // A recording ended: the others' samples of this round go
            // through their filters alone, as their rest does below.
            for ((filter, s), orientations) in filters.iter_mut().zip(round).zip(&mut out) {
                if let Some(s) = s {
                    filter.update(&s);
                    orientations.push(filter.quaternion());
                }
            }
            break;
        }
        // Every lane's sample, in the lanes' order.
        let samples = round.iter().flatten();
        let mut steps = [0.0; LANES];
        let all_plain = filters
            .iter()
            .zip(samples.clone())
            .zip(&mut steps)
            .all(|((f, s), dt)| f.plain_step(s).map(|d| *dt = d).is_some());
        match all_plain {
            true => {
                for ((filter, s), dt) in filters.iter_mut().zip(samples).zip(steps) {
                    filter.q = step(
                        filter.q,
                        &s.gyr,
                        Some(&(s.acc * (1.0 / s.acc.norm()))),
                        None,
                        settings.beta,
                        dt,
                    );
                    filter.last_time_s = Some(s.time_s);
                }
            }
            false => {
                for (filter, s) in filters.iter_mut().zip(samples) {
                    filter.update(s);
                }
            }
        }
        for (filter, orientations) in filters.iter().zip(&mut out) {
            orientations.push(filter.quaternion());
        }
    }
    // Recordings of unequal length: the rest of each, one filter at a time.
    for ((filter, recording), orientations) in filters.iter_mut().zip(group).zip(&mut out) {
        for s in recording {
            filter.update(s.borrow());
            orientations.push(filter.quaternion());
        }
    }
    out
}

impl OrientationFilter for Madgwick {
    fn quaternion(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::new_unchecked(self.q)
    }

    fn update_with_mag(&mut self, sample: &ImuSample, mag: Option<&Vector3<f64>>) -> StepReport {
        if !is_finite(&sample.gyr) || !sample.time_s.is_finite() {
            return StepReport {
                skipped: true,
                ..StepReport::default()
            };
        }
        let Some(last) = self.last_time_s else {
            self.last_time_s = Some(sample.time_s);
            return self.initialise(sample, mag);
        };
        let dt = sample.time_s - last;
        if dt <= 0.0 {
            return StepReport {
                skipped: true,
                ..StepReport::default()
            };
        }
        self.last_time_s = Some(sample.time_s);
        if dt > self.settings.max_gap_s {
            return self.reset_after_gap(sample, mag);
        }
        self.advance(sample, mag, dt)
    }
}

/// Equations 2–4: ∇f = Jᵀ f for the gravity reference E_g = [0, 0, 0, 1] and
/// the normalised accelerometer `a`.
fn imu_gradient(q: &Quaternion<f64>, a: &Vector3<f64>) -> Quaternion<f64> {
    let (q1, q2, q3, q4) = (q.w, q.i, q.j, q.k);
    // Equation 3.
    let f1 = 2.0 * (q2 * q4 - q1 * q3) - a.x;
    let f2 = 2.0 * (q1 * q2 + q3 * q4) - a.y;
    let f3 = 2.0 * (0.5 - q2 * q2 - q3 * q3) - a.z;
    // Jᵀ f with J of equation 4.
    Quaternion::new(
        -2.0 * q3 * f1 + 2.0 * q2 * f2,
        2.0 * q4 * f1 + 2.0 * q1 * f2 - 4.0 * q2 * f3,
        -2.0 * q1 * f1 + 2.0 * q4 * f2 - 4.0 * q3 * f3,
        2.0 * q2 * f1 + 2.0 * q3 * f2,
    )
}

/// Madgwick 2011 equations 29–32: the gravity term of [`imu_gradient`] plus the
/// magnetic term, for the earth field b = [0, b_x, 0, b_z] taken from the
/// measurement rotated into the earth frame (equations 45–46).
fn marg_gradient(q: &Quaternion<f64>, a: &Vector3<f64>, m: &Vector3<f64>) -> Quaternion<f64> {
    let h = q * Quaternion::from_imag(*m) * q.conjugate();
    let bx = h.i.hypot(h.j);
    let bz = h.k;
    let (q1, q2, q3, q4) = (q.w, q.i, q.j, q.k);
    let f4 = 2.0 * bx * (0.5 - q3 * q3 - q4 * q4) + 2.0 * bz * (q2 * q4 - q1 * q3) - m.x;
    let f5 = 2.0 * bx * (q2 * q3 - q1 * q4) + 2.0 * bz * (q1 * q2 + q3 * q4) - m.y;
    let f6 = 2.0 * bx * (q1 * q3 + q2 * q4) + 2.0 * bz * (0.5 - q2 * q2 - q3 * q3) - m.z;
    let magnetic = Quaternion::new(
        -2.0 * bz * q3 * f4 + (-2.0 * bx * q4 + 2.0 * bz * q2) * f5 + 2.0 * bx * q3 * f6,
        2.0 * bz * q4 * f4
            + (2.0 * bx * q3 + 2.0 * bz * q1) * f5
            + (2.0 * bx * q4 - 4.0 * bz * q2) * f6,
        (-4.0 * bx * q3 - 2.0 * bz * q1) * f4
            + (2.0 * bx * q2 + 2.0 * bz * q4) * f5
            + (2.0 * bx * q1 - 4.0 * bz * q3) * f6,
        (-4.0 * bx * q4 + 2.0 * bz * q2) * f4
            + (-2.0 * bx * q1 + 2.0 * bz * q3) * f5
            + 2.0 * bx * q2 * f6,
    );
    imu_gradient(q, a) + magnetic
}

fn is_finite(v: &Vector3<f64>) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// The normalised vector, or `None` when it carries no direction.
fn usable(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let norm = v.norm();
    (is_finite(v) && norm > 0.0).then(|| v * (1.0 / norm))
}

/// The orientation that explains a still accelerometer reading (and the
/// magnetometer's heading), sensor to earth.
///
/// Without a magnetometer the heading is zero: the quaternion is
/// Ry(pitch)·Rx(roll), whose yaw in the z-y-x convention is zero.
pub fn initial_orientation(
    acc: Option<Vector3<f64>>,
    mag: Option<Vector3<f64>>,
) -> UnitQuaternion<f64> {
    let Some(up) = acc.and_then(|a| usable(&a)) else {
        return UnitQuaternion::identity();
    };
    if let Some(west) = mag.and_then(|m| usable(&up.cross(&m))) {
        let north = west.cross(&up);
        // The rows of the sensor-to-earth rotation are the earth axes written
        // in the sensor frame.
        let rows =
            nalgebra::Matrix3::from_rows(&[north.transpose(), west.transpose(), up.transpose()]);
        return UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rows));
    }
    let roll = up.y.atan2(up.z);
    let pitch = (-up.x).atan2(up.y.hypot(up.z));
    UnitQuaternion::from_euler_angles(roll, pitch, 0.0)
}

/// After a gap: tilt from the accelerometer; heading from the magnetometer
/// when there is one, else the heading held before the gap (a 6-axis filter
/// has no other source of heading, and the gyro drifts far less than a jump).
fn reinitialise_after_gap(
    before: UnitQuaternion<f64>,
    acc: Vector3<f64>,
    mag: Option<Vector3<f64>>,
) -> UnitQuaternion<f64> {
    let fresh = initial_orientation(Some(acc), mag);
    if mag.is_some() {
        return fresh;
    }
    let (_, _, yaw) = before.euler_angles();
    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw) * fresh
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const G: f64 = 9.81;

    fn sample(t: f64, acc: [f64; 3], gyr: [f64; 3]) -> ImuSample {
        ImuSample::new(t, Vector3::from(acc), Vector3::from(gyr))
    }

    fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
        a.angle_to(b)
    }

    #[test]
    fn initial_orientation_maps_measured_up_to_earth_up() {
        for acc in [
            [0.0, 0.0, G],
            [G, 0.0, 0.0],
            [0.3, -4.0, 7.0],
            [0.0, -G, 0.0],
            [1.0, 2.0, -9.0],
        ] {
            let a = Vector3::from(acc);
            let q = initial_orientation(Some(a), None);
            assert_relative_eq!(q * a.normalize(), Vector3::z(), epsilon = 1e-12);
            let (_, _, yaw) = q.euler_angles();
            assert!(yaw.abs() < 1e-12, "yaw {yaw} for {acc:?}");
        }
    }

    #[test]
    fn initial_orientation_with_magnetometer_is_north_west_up() {
        // A sensor rotated 30° about the vertical and tipped 20° about its x:
        // the measured fields are the earth fields seen from its frame.
        let truth = UnitQuaternion::from_euler_angles(0.35, 0.0, 0.52);
        let earth_mag = Vector3::new(20.0, 0.0, -40.0); // north and down
        let acc = truth.inverse() * Vector3::new(0.0, 0.0, G);
        let mag = truth.inverse() * earth_mag;
        let q = initial_orientation(Some(acc), Some(mag));
        assert!(angle_between(&q, &truth) < 1e-12);
    }

    #[test]
    fn constant_rotation_rate_is_integrated_from_each_timestamp() {
        // β = 0: pure gyro integration over irregular steps (missing samples).
        // One first-order step of a constant rate about a fixed axis followed
        // by normalisation turns by exactly 2·atan(ω·dt/2): the sum of those
        // is the closed form to compare with.
        let settings = Settings {
            beta: 0.0,
            initial: Some(UnitQuaternion::identity()),
            ..Settings::default()
        };
        let mut filter = Madgwick::new(settings);
        let omega = 0.7; // rad/s about z
        let (mut t, mut expected_angle) = (0.0, 0.0);
        filter.update(&sample(t, [0.0, 0.0, G], [0.0, 0.0, omega]));
        for k in 1..500 {
            let dt = if k % 7 == 0 { 0.012 } else { 0.004 };
            t += dt;
            expected_angle += 2.0 * (omega * dt / 2.0).atan();
            filter.update(&sample(t, [0.0, 0.0, G], [0.0, 0.0, omega]));
        }
        let expected = UnitQuaternion::from_euler_angles(0.0, 0.0, expected_angle);
        assert!(angle_between(&filter.quaternion(), &expected) < 1e-12);
    }

    #[test]
    fn accelerometer_pulls_a_wrong_tilt_back_to_gravity() {
        let wrong = UnitQuaternion::from_euler_angles(0.5, -0.3, 0.0);
        let mut filter = Madgwick::new(Settings {
            beta: 0.5,
            initial: Some(wrong),
            ..Settings::default()
        });
        for k in 0..5000 {
            filter.update(&sample(k as f64 / 256.0, [0.0, 0.0, G], [0.0; 3]));
        }
        // The normalised gradient step has a fixed length β·dt in quaternion
        // space (a rotation of 2·β·dt), so the
        // estimate settles into a limit cycle of that size around the truth.
        let tilt_error = (filter.quaternion() * Vector3::z()).angle(&Vector3::z());
        assert!(tilt_error < 2.0 * 0.5 / 256.0, "tilt error {tilt_error}");
    }

    #[test]
    fn bad_accelerometer_gives_a_gyro_only_step_never_nan() {
        let mut filter = Madgwick::new(Settings {
            beta: 0.1,
            initial: Some(UnitQuaternion::identity()),
            ..Settings::default()
        });
        filter.update(&sample(0.0, [0.0, 0.0, G], [0.0; 3]));
        for (k, acc) in [[0.0; 3], [f64::NAN, 0.0, 1.0], [f64::INFINITY, 0.0, 0.0]]
            .iter()
            .enumerate()
        {
            let report = filter.update(&sample(0.01 * (k + 1) as f64, *acc, [0.0, 0.0, 1.0]));
            assert!(report.acc_ignored);
        }
        let q = filter.quaternion();
        assert!(q.coords.iter().all(|c| c.is_finite()));
        // Three gyro-only steps of 0.01 s at 1 rad/s.
        assert_relative_eq!(q.angle(), 0.03, epsilon = 1e-6);
    }

    #[test]
    fn non_finite_gyro_is_skipped_like_a_missing_sample() {
        let mut with_bad = Madgwick::new(Settings::default());
        let mut without = Madgwick::new(Settings::default());
        let good = |t: f64| sample(t, [0.1, 0.2, G], [0.3, -0.2, 0.5]);
        for f in [&mut with_bad, &mut without] {
            f.update(&good(0.0));
            f.update(&good(0.004));
        }
        let report = with_bad.update(&sample(0.008, [0.1, 0.2, G], [f64::NAN, 0.0, 0.0]));
        assert!(report.skipped);
        with_bad.update(&good(0.012));
        without.update(&good(0.012));
        assert_eq!(with_bad.quaternion(), without.quaternion());
    }

    #[test]
    fn time_that_does_not_advance_is_skipped() {
        let mut filter = Madgwick::new(Settings::default());
        filter.update(&sample(1.0, [0.0, 0.0, G], [0.0; 3]));
        let before = filter.quaternion();
        let report = filter.update(&sample(1.0, [0.0, 0.0, G], [5.0, 0.0, 0.0]));
        assert!(report.skipped);
        assert_eq!(filter.quaternion(), before);
    }

    #[test]
    fn long_gap_reinitialises_tilt_and_keeps_heading() {
        let start = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.1);
        let mut filter = Madgwick::new(Settings {
            initial: Some(start),
            max_gap_s: 0.25,
            ..Settings::default()
        });
        filter.update(&sample(0.0, [0.0, 0.0, G], [0.0; 3]));
        // After a 2 s drop-out the sensor lies tipped by 40° about its x axis.
        let tipped = UnitQuaternion::from_euler_angles(0.7, 0.0, 0.0);
        let acc = tipped.inverse() * Vector3::new(0.0, 0.0, G);
        let report = filter.update(&ImuSample::new(2.0, acc, Vector3::new(9.0, 0.0, 0.0)));
        assert!(report.gap_reset && report.initialised);
        let q = filter.quaternion();
        assert_relative_eq!(q * acc.normalize(), Vector3::z(), epsilon = 1e-12);
        let (_, _, yaw) = q.euler_angles();
        assert_relative_eq!(yaw, 1.1, epsilon = 1e-12);
    }

    #[test]
    fn marg_converges_to_magnetic_north_west_up() {
        let truth = UnitQuaternion::from_euler_angles(0.2, -0.1, 2.0);
        let acc = truth.inverse() * Vector3::new(0.0, 0.0, G);
        let mag = truth.inverse() * Vector3::new(18.0, 0.0, -45.0);
        let mut filter = Madgwick::new(Settings {
            beta: 0.5,
            use_magnetometer: true,
            initial: Some(UnitQuaternion::identity()),
            ..Settings::default()
        });
        for k in 0..20000 {
            let s = ImuSample::new(k as f64 / 256.0, acc, Vector3::zeros());
            filter.update_with_mag(&s, Some(&mag));
        }
        // Within the 2·β·dt limit cycle of the normalised gradient step.
        let error = angle_between(&filter.quaternion(), &truth);
        assert!(error < 2.0 * 0.5 / 256.0, "error {error}");
    }

    #[test]
    fn marg_without_magnetometer_sample_falls_back_to_imu_step() {
        let mut marg = Madgwick::new(Settings {
            use_magnetometer: true,
            ..Settings::default()
        });
        let mut imu = Madgwick::new(Settings::default());
        for k in 0..100 {
            let s = sample(k as f64 * 0.004, [0.5, 0.1, G], [0.1, 0.2, -0.3]);
            let report = marg.update(&s);
            assert!(report.mag_ignored);
            imu.update(&s);
        }
        assert_eq!(marg.quaternion(), imu.quaternion());
    }

    #[test]
    fn a_session_stepped_together_equals_each_sensor_alone() {
        // Irregular data in some lanes: gaps, NaN gyro, zero acc, unequal
        // lengths; the lanes must not influence each other at all.
        let recording = |seed: u64, len: usize| -> Vec<ImuSample> {
            let mut t = seed as f64 * 0.37;
            (0..len)
                .map(|k| {
                    t += if (k as u64 + seed) % 97 == 0 {
                        0.4
                    } else {
                        1.0 / 256.0
                    };
                    let phase = k as f64 * 0.01 + seed as f64;
                    let mut s = sample(
                        t,
                        [phase.sin(), 0.3 * phase.cos(), 9.7],
                        [0.5 * phase.cos(), 0.2, -0.4 * phase.sin()],
                    );
                    if (k as u64 * seed) % 311 == 5 {
                        s.gyr.x = f64::NAN;
                    }
                    if (k as u64 + 3 * seed) % 173 == 0 {
                        s.acc = Vector3::zeros();
                    }
                    s
                })
                .collect()
        };
        let recordings: Vec<Vec<ImuSample>> = (1..=9)
            .map(|seed| recording(seed, 1500 + 40 * seed as usize))
            .collect();
        let views: Vec<&[ImuSample]> = recordings.iter().map(|r| &r[..]).collect();
        let together = orient_session(Settings::default(), views);
        for (recording, got) in recordings.iter().zip(&together) {
            let mut alone = Madgwick::new(Settings::default());
            let expected = crate::orientation::orient_all(&mut alone, recording);
            assert_eq!(got, &expected);
        }
    }

    proptest::proptest! {
        #[test]
        fn any_finite_or_not_input_keeps_a_unit_quaternion(
            steps in proptest::collection::vec(
                (0.0..0.5f64, proptest::array::uniform3(-1e3..1e3f64), proptest::array::uniform3(-50.0..50.0f64), proptest::bool::ANY),
                1..200,
            )
        ) {
            let mut filter = Madgwick::new(Settings { use_magnetometer: true, ..Settings::default() });
            let mut t = 0.0;
            for (dt, acc, gyr, poison) in steps {
                t += dt;
                let mut s = ImuSample::new(t, Vector3::from(acc), Vector3::from(gyr));
                let mag = Vector3::from(acc).yxz();
                if poison { s.acc.x = f64::NAN; }
                filter.update_with_mag(&s, Some(&mag));
                let q = filter.quaternion();
                proptest::prop_assert!(q.coords.iter().all(|c| c.is_finite()));
                proptest::prop_assert!((q.norm() - 1.0).abs() < 1e-9);
            }
        }
    }
}
