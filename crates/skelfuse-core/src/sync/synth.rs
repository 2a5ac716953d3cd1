//! Test signals with a known answer for the sync tests: a series of jumps in
//! true time, an IMU's accelerometer norm and a Kinect torso track of it,
//! each on its own clock, with noise, missing samples, distractors.
//!
//! The flight model is the physics the detectors rely on: free fall (zero
//! specific force, a parabola of curvature g for the torso) between a
//! push-off that declines to zero force and a landing whose force rises to
//! about g within `rise_s`, then peaks.

use nalgebra::Vector3;

use crate::imu::ImuSample;
use crate::skeleton::{Joint, KinectFrame, KinectJoint};
use crate::sync::STANDARD_GRAVITY as G;

/// Take-off and landing times of a jump series, true time, s.
#[derive(Debug, Clone)]
pub struct JumpPlan {
    pub takeoffs: Vec<f64>,
    pub landings: Vec<f64>,
}

impl JumpPlan {
    /// `count` jumps from `start`, irregular spacing (2.4-3.0 s) and flights
    /// (0.31-0.39 s), as the protocol's jumps are.
    pub fn regular(count: usize, start: f64) -> Self {
        let (mut takeoffs, mut landings) = (Vec::new(), Vec::new());
        let mut t = start;
        for i in 0..count {
            let flight = 0.31 + 0.08 * ((i * 7 % 5) as f64 / 4.0);
            takeoffs.push(t);
            landings.push(t + flight);
            t += 2.4 + 0.6 * ((i * 3 % 4) as f64 / 3.0) + 0.0123 * i as f64;
        }
        Self { takeoffs, landings }
    }

    pub fn mid_flights(&self) -> Vec<f64> {
        self.takeoffs
            .iter()
            .zip(&self.landings)
            .map(|(a, b)| 0.5 * (a + b))
            .collect()
    }
}

/// `own = offset_s + rate * true`.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    pub offset_s: f64,
    pub rate: f64,
}

impl Clock {
    pub const TRUE: Clock = Clock {
        offset_s: 0.0,
        rate: 1.0,
    };

    pub fn own(&self, true_s: f64) -> f64 {
        self.offset_s + self.rate * true_s
    }

    pub fn true_time(&self, own_s: f64) -> f64 {
        (own_s - self.offset_s) / self.rate
    }
}

/// SplitMix64 with Box-Muller: deterministic noise without a dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(1))
    }

    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// An IMU on a body that stands, jumps, and does other things.
#[derive(Debug, Clone)]
pub struct ImuModel {
    pub rate_hz: f64,
    pub clock: Clock,
    /// Time from touch-down to a force of g, s.
    pub rise_s: f64,
    pub peak_g: f64,
    pub noise: f64,
    pub drop_fraction: f64,
    /// Impact-like spikes without a free fall before them, true time.
    pub spikes: Vec<f64>,
    /// Extra free falls (start, duration), true time: a dropped sensor.
    pub free_falls: Vec<(f64, f64)>,
}

impl ImuModel {
    pub fn smooth_onset() -> Self {
        Self {
            rate_hz: 256.0,
            clock: Clock::TRUE,
            rise_s: 0.008,
            peak_g: 4.5,
            noise: 0.0,
            drop_fraction: 0.0,
            spikes: Vec::new(),
            free_falls: Vec::new(),
        }
    }

    pub fn sharp_step() -> Self {
        Self {
            rise_s: 0.0005,
            ..Self::smooth_onset()
        }
    }

    pub fn noisy(mut self, sigma: f64) -> Self {
        self.noise = sigma;
        self
    }

    pub fn dropping(mut self, fraction: f64) -> Self {
        self.drop_fraction = fraction;
        self
    }

    pub fn with_spikes(mut self, at: Vec<f64>) -> Self {
        self.spikes = at;
        self
    }

    pub fn with_free_falls(mut self, falls: Vec<(f64, f64)>) -> Self {
        self.free_falls = falls;
        self
    }

    pub fn on_clock(mut self, clock: Clock) -> Self {
        self.clock = clock;
        self
    }

    pub fn with_peak_g(mut self, peak: f64) -> Self {
        self.peak_g = peak;
        self
    }

    /// When the detector's 0.4 g onset level is crossed after touch-down.
    pub fn onset_delay_s(&self) -> f64 {
        0.4 * self.rise_s
    }

    /// Samples on the sensor's own clock, ticking at `rate_hz` of it, over
    /// true times `[t0, t1]`.
    pub fn samples(&self, plan: &JumpPlan, t0: f64, t1: f64, seed: u64) -> Vec<ImuSample> {
        let mut rng = Rng::new(seed);
        let step = 1.0 / self.rate_hz;
        let first = (self.clock.own(t0) / step).ceil() as i64;
        let last = (self.clock.own(t1) / step).floor() as i64;
        let dir = Vector3::new(0.1, -0.2, 1.0).normalize();
        (first..=last)
            .filter_map(|k| {
                let own = k as f64 * step;
                let magnitude = self.norm_at(plan, self.clock.true_time(own));
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * self.noise;
                let dropped = rng.uniform() < self.drop_fraction;
                (!dropped).then(|| ImuSample::new(own, dir * magnitude + noise, Vector3::zeros()))
            })
            .collect()
    }

    fn norm_at(&self, plan: &JumpPlan, t: f64) -> f64 {
        let falls = plan
            .takeoffs
            .iter()
            .zip(&plan.landings)
            .map(|(&a, &b)| (a, b))
            .chain(self.free_falls.iter().map(|&(a, d)| (a, a + d)));
        let mut f = G;
        for (takeoff, landing) in falls {
            if let Some(v) = self.jump_force(t, takeoff, landing) {
                f = v;
            }
        }
        f + self
            .spikes
            .iter()
            .map(|&s| 3.0 * G * (-((t - s) / 0.01).powi(2)).exp())
            .sum::<f64>()
    }

    /// Push-off (1.6 g declining linearly to 0 over 60 ms), free fall,
    /// rise to g in `rise_s`, a ramp to the peak at +40 ms, decay to g.
    fn jump_force(&self, t: f64, takeoff: f64, landing: f64) -> Option<f64> {
        let push = 0.06;
        if t < takeoff - 0.3 || t > landing + 0.5 {
            return None;
        }
        Some(if t < takeoff - push {
            1.6 * G
        } else if t < takeoff {
            1.6 * G * (takeoff - t) / push
        } else if t < landing {
            0.0
        } else if t < landing + self.rise_s {
            G * (t - landing) / self.rise_s
        } else if t < landing + 0.04 {
            let u = (t - landing - self.rise_s) / (0.04 - self.rise_s);
            G + (self.peak_g - 1.0) * G * u
        } else {
            G + (self.peak_g - 1.0) * G * (-(t - landing - 0.04) / 0.06).exp()
        })
    }
}

/// A Kinect torso track of the jumps.
#[derive(Debug, Clone)]
pub struct KinectModel {
    pub clock: Clock,
    pub frame_s: f64,
    pub jitter_s: f64,
    pub drop_fraction: f64,
    pub noise_m: f64,
    pub outlier_fraction: f64,
    /// True-time interval of confidence 0 (no position).
    pub tracking_loss: Option<(f64, f64)>,
    pub stand_height_m: f64,
}

impl KinectModel {
    pub fn clean() -> Self {
        Self {
            clock: Clock::TRUE,
            frame_s: 1.0 / 30.0,
            jitter_s: 0.0,
            drop_fraction: 0.0,
            noise_m: 0.0,
            outlier_fraction: 0.0,
            tracking_loss: None,
            stand_height_m: 0.35,
        }
    }

    /// Jitter, drops, 6 mm noise, 3 % outliers of 15 cm.
    pub fn realistic() -> Self {
        Self {
            jitter_s: 0.0025,
            drop_fraction: 0.04,
            noise_m: 0.006,
            outlier_fraction: 0.03,
            ..Self::clean()
        }
    }

    pub fn on_clock(mut self, clock: Clock) -> Self {
        self.clock = clock;
        self
    }

    pub fn losing_track(mut self, from: f64, to: f64) -> Self {
        self.tracking_loss = Some((from, to));
        self
    }

    pub fn frames(&self, plan: &JumpPlan, t0: f64, t1: f64, seed: u64) -> Vec<KinectFrame> {
        let mut rng = Rng::new(seed);
        let first = (self.clock.own(t0) / self.frame_s).ceil() as i64;
        let last = (self.clock.own(t1) / self.frame_s).floor() as i64;
        let mut frames = Vec::new();
        for k in first..=last {
            let own = k as f64 * self.frame_s + self.jitter_s * (2.0 * rng.uniform() - 1.0);
            let t = self.clock.true_time(own);
            let mut y = self.torso_height(plan, t) + self.noise_m * rng.normal();
            if rng.uniform() < self.outlier_fraction {
                y += 0.15;
            }
            if rng.uniform() < self.drop_fraction {
                continue;
            }
            let lost = self.tracking_loss.is_some_and(|(a, b)| t >= a && t <= b);
            frames.push(frame(own, y, lost));
        }
        frames
    }

    /// Stand, crouch, push off, ballistic flight, land, recover: position
    /// and velocity continuous, the flight an exact parabola.
    pub fn torso_height(&self, plan: &JumpPlan, t: f64) -> f64 {
        let h0 = self.stand_height_m;
        for (&to, &la) in plan.takeoffs.iter().zip(&plan.landings) {
            let v0 = 0.5 * G * (la - to);
            let h_to = h0 + 0.04;
            let pieces = [
                (to - 0.8, h0, 0.0, to - 0.3, h0 - 0.15, 0.0),
                (to - 0.3, h0 - 0.15, 0.0, to, h_to, v0),
                (la, h_to, -v0, la + 0.12, h0 - 0.12, 0.0),
                (la + 0.12, h0 - 0.12, 0.0, la + 0.8, h0, 0.0),
            ];
            if (to..la).contains(&t) {
                let u = t - to;
                return h_to + v0 * u - 0.5 * G * u * u;
            }
            for (a, ya, va, b, yb, vb) in pieces {
                if (a..b).contains(&t) {
                    return hermite(t, a, ya, va, b, yb, vb);
                }
            }
        }
        h0
    }
}

fn hermite(t: f64, a: f64, ya: f64, va: f64, b: f64, yb: f64, vb: f64) -> f64 {
    let h = b - a;
    let s = (t - a) / h;
    let (s2, s3) = (s * s, s * s * s);
    (2.0 * s3 - 3.0 * s2 + 1.0) * ya
        + (s3 - 2.0 * s2 + s) * h * va
        + (-2.0 * s3 + 3.0 * s2) * yb
        + (s3 - s2) * h * vb
}

/// A frame with the torso at height `torso_y` (every joint tracked, or none).
pub fn frame(time_s: f64, torso_y: f64, lost: bool) -> KinectFrame {
    let joints = std::array::from_fn(|i| {
        let y = if i == Joint::Torso.index() {
            torso_y
        } else {
            torso_y + 0.3
        };
        if lost {
            KinectJoint {
                position: None,
                confidence: 0.0,
            }
        } else {
            KinectJoint {
                position: Some(Vector3::new(0.0, y, 2.5)),
                confidence: 1.0,
            }
        }
    });
    KinectFrame { time_s, joints }
}
