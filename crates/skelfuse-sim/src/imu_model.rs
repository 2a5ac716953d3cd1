//! One inertial sensor's stream: physics, then sensor errors.
//!
//! Physics, at each sample's true time t (from its own clock):
//! - orientation q(t) (sensor → camera) and position p(t) from
//!   [`Scenario::sensor_pose`], which is C2 in time (splines, quintic
//!   blends, analytic jumps);
//! - angular rate in the sensor frame `w = log(q(t-h)^-1 q(t+h)) / 2h`;
//! - specific force `f = q(t)^-1 (p''(t) - g)` with `g = (0, -9.80665, 0)`
//!   (camera y is up, so a sensor at rest reads +9.81 on its up axis) and
//!   `p'' = (p(t+h) - 2 p(t) + p(t-h)) / h²`,
//!
//! with h = 0.5 ms: the truncation error is below 1e-3 m/s² and 1e-4 rad/s
//! for motion low-passed at 8 Hz, the round-off ~1e-8 m/s²; at touch-down
//! the force rises within ±h, as on a real impact.
//!
//! With the preset's `anti_aliasing` (all but clean) the window is
//! ±1/2 sample period instead: the sensors' own low-pass, which turns the
//! touch-down step into a ramp over one sample, as in real recordings.
//!
//! Errors, in this order (see [`super::presets`] for values and sources):
//! scale `(1 + s)` per axis, bias (initial + random walk), white noise,
//! saturation at full scale, 16-bit quantisation; single samples dropped
//! (never two in a row, never the first or the last); with the preset's
//! `dropouts`, whole stretches lost (a streaming sensor's radio).

use nalgebra::Vector3;

use super::scenario::{Scenario, G};
use skelfuse_core::imu::ImuSample;
use skelfuse_core::rng::Rng;

/// Differentiation step, s.
pub const H: f64 = 5e-4;

/// The errors drawn for one sensor.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ImuErrors {
    /// Accelerometer scale error per axis (x, y, z): each reads `(1 + this)`
    /// times the truth.
    pub acc_scale: [f64; 3],
    /// Gyroscope scale error per axis (x, y, z): each reads `(1 + this)` times
    /// the truth.
    pub gyr_scale: [f64; 3],
    /// Accelerometer bias at the first sample per axis, sensor frame, m/s² (it
    /// then walks).
    pub acc_bias_m_s2: [f64; 3],
    /// Gyroscope bias at the first sample per axis, sensor frame, rad/s (it
    /// then walks).
    pub gyr_bias_rad_s: [f64; 3],
    /// Probability that a single sample is lost.
    pub drop_fraction: f64,
    /// Radio drop-outs: no sample from `start` to `end`, true time, s.
    pub dropouts_true_s: Vec<(f64, f64)>,
}

/// What a stream did, known once it has run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ImuStats {
    /// Samples delivered.
    pub samples: usize,
    /// Samples lost, single drops and radio drop-outs together.
    pub dropped: usize,
    /// Samples with at least one accelerometer axis clipped at full scale.
    pub acc_saturated_samples: usize,
    /// Samples with at least one gyroscope axis clipped at full scale.
    pub gyr_saturated_samples: usize,
    /// Largest true specific force (norm) at a delivered sample, m/s².
    pub peak_acc_m_s2: f64,
    /// Largest true angular rate (norm) at a delivered sample, rad/s.
    pub peak_gyr_rad_s: f64,
    /// Accelerometer bias at the last sample, m/s².
    pub acc_bias_end_m_s2: [f64; 3],
    /// Gyroscope bias at the last sample, rad/s.
    pub gyr_bias_end_rad_s: [f64; 3],
}

/// Draws sensor `i`'s errors (its own stream, so the order of sensors does
/// not matter).
pub fn draw_errors(sc: &Scenario, i: usize) -> ImuErrors {
    let p = &sc.params.imu;
    let mut rng = Rng::stream(
        sc.settings.seed,
        &format!("imu-errors/{}", sc.sensors[i].name),
    );
    let mut sym = |a: f64| -> [f64; 3] { std::array::from_fn(|_| rng.range(-a, a)) };
    let acc_scale = sym(p.scale_error);
    let gyr_scale = sym(p.scale_error);
    let acc_bias_m_s2 = sym(p.acc_bias_m_s2);
    let gyr_bias_rad_s = sym(p.gyro_bias_rad_s);
    let drop_fraction = rng.within(p.drop_fraction);
    let dropouts = if p.dropouts[1] > 0 {
        rng.int(p.dropouts[0], p.dropouts[1])
    } else {
        0
    };
    // Each sensor loses the radio on its own; two drop-outs of one sensor
    // are a few seconds apart so each is a separate recovery.
    let dropouts_true_s = sc.motion_intervals(&mut rng, dropouts, p.dropout_s, 3.0);
    ImuErrors {
        acc_scale,
        gyr_scale,
        acc_bias_m_s2,
        gyr_bias_rad_s,
        drop_fraction,
        dropouts_true_s,
    }
}

/// True angular rate (sensor frame, rad/s) and specific force (sensor
/// frame, m/s²) of sensor `i` at true time `t`.
pub fn kinematics(sc: &Scenario, i: usize, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    kinematics_with(sc, i, t, H)
}

/// [`kinematics`] averaged over ±`h`: the gyro gives the mean rate over the
/// window, the accelerometer a triangular-kernel mean of p''.
pub fn kinematics_with(sc: &Scenario, i: usize, t: f64, h: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (pm, qm) = sc.sensor_pose(i, t - h, None);
    let (p0, q0) = sc.sensor_pose(i, t, None);
    let (pp, qp) = sc.sensor_pose(i, t + h, None);
    let acc = (pp - 2.0 * p0 + pm) / (h * h);
    let f = q0.inverse() * (acc + Vector3::new(0.0, G, 0.0));
    let w = (qm.inverse() * qp).scaled_axis() / (2.0 * h);
    (w, f)
}

/// Number of samples of sensor `i` (before drops).
pub fn sample_count(sc: &Scenario, i: usize) -> usize {
    let s = &sc.sensors[i];
    let own = s.clock.own(s.recording.1) - s.clock.own(s.recording.0);
    (own * sc.settings.imu_rate_hz).floor() as usize + 1
}

/// The samples of sensor `i`, in order.
pub struct ImuStream<'a> {
    sc: &'a Scenario,
    i: usize,
    n: usize,
    count: usize,
    own0: f64,
    rng: Rng,
    errors: ImuErrors,
    acc_bias: Vector3<f64>,
    gyr_bias: Vector3<f64>,
    previous_dropped: bool,
    /// What the stream did so far; complete once it has ended.
    pub stats: ImuStats,
}

impl<'a> ImuStream<'a> {
    /// Sensor `i`'s samples (in [`super::SENSORS`] order) over its recording,
    /// on its own clock.
    pub fn new(sc: &'a Scenario, i: usize) -> Self {
        let errors = draw_errors(sc, i);
        let s = &sc.sensors[i];
        // The first sample is at a whole microsecond of the sensor's clock.
        let own0 = (s.clock.own(s.recording.0) * 1e6).round() / 1e6;
        ImuStream {
            sc,
            i,
            n: 0,
            count: sample_count(sc, i),
            own0,
            rng: Rng::stream(sc.settings.seed, &format!("imu/{}", s.name)),
            acc_bias: Vector3::from(errors.acc_bias_m_s2),
            gyr_bias: Vector3::from(errors.gyr_bias_rad_s),
            errors,
            previous_dropped: false,
            stats: ImuStats::default(),
        }
    }

    /// The errors drawn for this sensor.
    pub fn errors(&self) -> &ImuErrors {
        &self.errors
    }

    /// Samples still to come (before drops), for progress bars.
    pub fn remaining(&self) -> usize {
        self.count - self.n
    }

    fn in_dropout(&self, true_s: f64) -> bool {
        self.errors
            .dropouts_true_s
            .iter()
            .any(|&(a, b)| true_s >= a && true_s < b)
    }

    fn finish_stats(&mut self) {
        self.stats.acc_bias_end_m_s2 = self.acc_bias.into();
        self.stats.gyr_bias_end_rad_s = self.gyr_bias.into();
    }
}

impl Iterator for ImuStream<'_> {
    type Item = ImuSample;

    fn next(&mut self) -> Option<ImuSample> {
        let p = &self.sc.params.imu;
        let dt = 1.0 / self.sc.settings.imu_rate_hz;
        loop {
            if self.n >= self.count {
                self.finish_stats();
                return None;
            }
            let n = self.n;
            self.n += 1;
            let own = self.own0 + n as f64 * dt;
            let clock = self.sc.sensors[self.i].clock;
            let t = clock.true_of(own);
            // Always the same draws per sample, whatever the preset.
            let drop_u = self.rng.uniform();
            let noise_g = self.rng.normal3();
            let noise_a = self.rng.normal3();
            let walk_g = self.rng.normal3();
            let walk_a = self.rng.normal3();
            let step = dt.sqrt();
            self.gyr_bias += walk_g * (p.gyro_bias_rw_rad_s_sqrt_s * step);
            self.acc_bias += walk_a * (p.acc_bias_rw_m_s2_sqrt_s * step);
            if self.in_dropout(t) {
                self.stats.dropped += 1;
                continue;
            }
            let droppable = n > 0 && n + 1 < self.count && !self.previous_dropped;
            if droppable && drop_u < self.errors.drop_fraction {
                self.previous_dropped = true;
                self.stats.dropped += 1;
                continue;
            }
            self.previous_dropped = false;
            let h = if p.anti_aliasing { 0.5 * dt } else { H };
            let (w, f) = kinematics_with(self.sc, self.i, t, h);
            self.stats.peak_acc_m_s2 = self.stats.peak_acc_m_s2.max(f.norm());
            self.stats.peak_gyr_rad_s = self.stats.peak_gyr_rad_s.max(w.norm());
            let mut gyr = Vector3::zeros();
            let mut acc = Vector3::zeros();
            let (mut sat_g, mut sat_a) = (false, false);
            for k in 0..3 {
                let g = w[k] * (1.0 + self.errors.gyr_scale[k])
                    + self.gyr_bias[k]
                    + noise_g[k] * p.gyro_noise_rad_s[k];
                let a = f[k] * (1.0 + self.errors.acc_scale[k])
                    + self.acc_bias[k]
                    + noise_a[k] * p.acc_noise_m_s2[k];
                sat_g |= g.abs() > p.gyro_range_rad_s;
                sat_a |= a.abs() > p.acc_range_m_s2;
                gyr[k] = quantise(
                    g.clamp(-p.gyro_range_rad_s, p.gyro_range_rad_s),
                    p.gyro_lsb_rad_s,
                );
                acc[k] = quantise(a.clamp(-p.acc_range_m_s2, p.acc_range_m_s2), p.acc_lsb_m_s2);
            }
            self.stats.gyr_saturated_samples += usize::from(sat_g);
            self.stats.acc_saturated_samples += usize::from(sat_a);
            self.stats.samples += 1;
            return Some(ImuSample::new(own, acc, gyr));
        }
    }
}

fn quantise(x: f64, lsb: f64) -> f64 {
    if lsb > 0.0 {
        (x / lsb).round() * lsb
    } else {
        x
    }
}
