//! The clip as a continuous motion of any length: low-passed, resampled by
//! C2 splines, looped with cross-fades, kept in place ("treadmill" and
//! "turntable") and placed in front of the camera.
//!
//! - Low-pass: zero-phase Gaussian at `mocap_lowpass_hz` (-3 dB) on the root
//!   position and on every body's local rotation (quaternion components made
//!   sign-continuous, renormalised after), removing marker jitter whose
//!   second derivative would otherwise dominate the simulated accelerometer.
//! - Resampling: natural cubic splines per channel, so positions have a
//!   continuous second derivative everywhere.
//! - Loops: loop k+1 overlaps the last `loop_crossfade_s` of loop k; within
//!   the overlap every body's rotation is slerped and the root lerped with a
//!   quintic weight, after moving loop k+1 rigidly (a rotation about the
//!   vertical and a horizontal shift) so that its root and heading at the
//!   middle of the overlap coincide with loop k's: no jump, no spin.
//! - Treadmill / turntable: the horizontal root path and the heading, sampled
//!   at 20 Hz over the whole motion, are Gaussian low-passed (sigma 0.8 s and
//!   2 s) and the slow part is removed, so a walk stays on the spot and a
//!   clip that turns keeps facing the camera on average. This is a
//!   time-varying rigid motion of the whole subject: its accelerations are in
//!   the truth and in the simulated IMUs (the truth file reports their size).
//! - Placement: the clip's mean heading faces the camera (plus a jitter),
//!   the root at the start of the motion sits at the subject's spot, and the
//!   clip's floor lies on the camera's floor.
//!
//! Memory: the clip's splines plus 20 Hz paths, O(clip + motion length / 50
//! ms); evaluation at any time is O(1).

use nalgebra::{UnitQuaternion, Vector3};

use super::body::{LocalPose, BODIES, PELVIS};
use super::rig::ClipRig;
use super::signal::{
    continuous, gaussian_sigma_for_cutoff, gaussian_smooth, heading_of, quat_from, smoothstep5,
    yaw, Spline, SplineSet,
};

/// Sample step of the treadmill / turntable paths, seconds.
const PATH_STEP_S: f64 = 0.05;

/// A rigid motion about the vertical: `x -> q x + t`.
#[derive(Debug, Clone, Copy)]
struct Rigid {
    q: UnitQuaternion<f64>,
    t: Vector3<f64>,
}

impl Rigid {
    fn apply(&self, p: &LocalPose) -> LocalPose {
        p.transformed(&self.q, &self.t)
    }
}

/// The pelvis heading of a pose: the forward direction (-z of the pelvis
/// frame) projected on the floor, as an angle about +y.
pub fn pose_heading(p: &LocalPose) -> f64 {
    let fwd = p.rot[PELVIS] * -Vector3::z();
    heading_of(Vector3::new(fwd.x, 0.0, fwd.z))
}

/// Horizontal part.
fn flat(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, 0.0, v.z)
}

/// The clip as a continuous, looped, placed motion of a given length (see the
/// module doc); evaluated at motion time, s from its start.
#[derive(Debug, Clone)]
pub struct Motion {
    channels: SplineSet,
    crossfade_s: f64,
    /// Loop period: clip length minus the cross-fade.
    period_s: f64,
    duration_s: f64,
    /// Per loop: clip coordinates → raw world.
    loops: Vec<Rigid>,
    /// Slow root path (x, z) and heading, raw world.
    slow: SplineSet,
    slow_start: (Vector3<f64>, f64),
    /// Raw corrected world → camera.
    placement: Rigid,
    /// What the corrections did, for the truth file.
    pub report: MotionReport,
}

/// What was done to the clip, for the truth file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MotionReport {
    /// Number of loops of the clip played.
    pub loops: usize,
    /// Length of the motion, s.
    pub motion_s: f64,
    /// Length of one pass of the clip, s.
    pub clip_s: f64,
    /// Cross-fade between two loops, s.
    pub crossfade_s: f64,
    /// Cut-off of the clip's low-pass, Hz.
    pub lowpass_hz: f64,
    /// Largest horizontal shift the treadmill applied, m.
    pub treadmill_max_correction_m: f64,
    /// Largest acceleration of the treadmill's shift, m/s² (felt by the
    /// simulated IMUs too).
    pub treadmill_peak_acc_m_s2: f64,
    /// Largest heading change the turntable applied, degrees.
    pub turntable_max_correction_deg: f64,
    /// The camera-frame heading the clip's mean heading was turned to.
    pub placement_heading_deg: f64,
}

/// How the motion is placed.
#[derive(Debug, Clone, Copy)]
pub struct Placement {
    /// Where the pelvis is at the start of the motion (x, z used), camera
    /// frame.
    pub spot: Vector3<f64>,
    /// The heading (about +y) the clip's mean heading is turned to.
    pub heading: f64,
    /// The floor's height in the camera frame.
    pub floor_y: f64,
}

impl Motion {
    /// The motion of `duration_s` seconds from `rig`'s clip: low-passed at
    /// `lowpass_hz`, looped with `crossfade_s` cross-fades, kept in place by
    /// the treadmill and turntable Gaussians (sigmas in s) and set down at
    /// `placement`.
    pub fn new(
        rig: &ClipRig,
        duration_s: f64,
        crossfade_s: f64,
        lowpass_hz: f64,
        treadmill_sigma_s: f64,
        turntable_sigma_s: f64,
        placement: Placement,
    ) -> Motion {
        let dt = rig.frame_time_s;
        let n = rig.frames.len();
        // Channels: root xyz, then 4 per body; sign-continuous quaternions.
        let mut rows: Vec<Vec<f64>> = Vec::with_capacity(n);
        let mut prev: Vec<Option<[f64; 4]>> = vec![None; BODIES];
        for pose in &rig.frames {
            let mut row = vec![pose.root.x, pose.root.y, pose.root.z];
            for (b, q) in pose.rot.iter().enumerate() {
                let c = continuous(q, prev[b]);
                prev[b] = Some(c);
                row.extend_from_slice(&c);
            }
            rows.push(row);
        }
        let sigma = gaussian_sigma_for_cutoff(lowpass_hz);
        let width = rows[0].len();
        let smoothed: Vec<Vec<f64>> = (0..width)
            .map(|c| {
                let col: Vec<f64> = rows.iter().map(|r| r[c]).collect();
                gaussian_smooth(&col, dt, sigma)
            })
            .collect();
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| smoothed.iter().map(|col| col[i]).collect())
            .collect();
        let channels = SplineSet::from_rows(0.0, dt, &rows);
        let clip_s = (n - 1) as f64 * dt;
        let crossfade_s = crossfade_s.min(0.4 * clip_s);
        let period_s = clip_s - crossfade_s;
        let mut motion = Motion {
            channels,
            crossfade_s,
            period_s,
            duration_s,
            loops: Vec::new(),
            slow: SplineSet { channels: vec![] },
            slow_start: (Vector3::zeros(), 0.0),
            placement: Rigid {
                q: UnitQuaternion::identity(),
                t: Vector3::zeros(),
            },
            report: MotionReport {
                loops: 0,
                motion_s: duration_s,
                clip_s,
                crossfade_s,
                lowpass_hz,
                treadmill_max_correction_m: 0.0,
                treadmill_peak_acc_m_s2: 0.0,
                turntable_max_correction_deg: 0.0,
                placement_heading_deg: 0.0,
            },
        };
        // Loop alignment: loop k at clip time w/2 onto loop k-1 at T - w/2.
        let loops = motion.loop_count();
        let a = motion.clip_pose(crossfade_s / 2.0);
        let b = motion.clip_pose(clip_s - crossfade_s / 2.0);
        let turn = yaw(pose_heading(&b) - pose_heading(&a));
        let shift = flat(b.root) - turn * flat(a.root);
        let mut align = Rigid {
            q: UnitQuaternion::identity(),
            t: Vector3::zeros(),
        };
        motion.loops.push(align);
        for _ in 1..loops {
            align = Rigid {
                q: align.q * turn,
                t: align.q * shift + align.t,
            };
            motion.loops.push(align);
        }
        motion.report.loops = loops;

        // Slow path: pad with the still ends, smooth, spline.
        let pad = (4.0 * treadmill_sigma_s.max(turntable_sigma_s) / PATH_STEP_S).ceil() as usize;
        let steps = (duration_s / PATH_STEP_S).ceil() as usize;
        let mut xs = Vec::with_capacity(steps + 2 * pad + 1);
        let mut zs = Vec::with_capacity(xs.capacity());
        let mut hs = Vec::with_capacity(xs.capacity());
        let mut last_h: Option<f64> = None;
        for i in 0..=steps {
            let tau = (i as f64 * PATH_STEP_S).min(duration_s);
            let p = motion.raw(tau);
            let mut h = pose_heading(&p);
            if let Some(prev) = last_h {
                h = prev + wrap(h - prev);
            }
            last_h = Some(h);
            xs.push(p.root.x);
            zs.push(p.root.z);
            hs.push(h);
        }
        let padded = |v: &[f64]| -> Vec<f64> {
            let mut out = vec![v[0]; pad];
            out.extend_from_slice(v);
            out.extend(std::iter::repeat_n(v[v.len() - 1], pad));
            out
        };
        let t0 = -(pad as f64) * PATH_STEP_S;
        let sx = gaussian_smooth(&padded(&xs), PATH_STEP_S, treadmill_sigma_s);
        let sz = gaussian_smooth(&padded(&zs), PATH_STEP_S, treadmill_sigma_s);
        let sh = gaussian_smooth(&padded(&hs), PATH_STEP_S, turntable_sigma_s);
        motion.slow = SplineSet {
            channels: vec![
                Spline::new(t0, PATH_STEP_S, sx),
                Spline::new(t0, PATH_STEP_S, sz),
                Spline::new(t0, PATH_STEP_S, sh),
            ],
        };
        let (r0, h0) = motion.slow_at(0.0);
        motion.slow_start = (r0, h0);
        // Corrections' size, and the corrected mean heading.
        let (mut max_shift, mut max_turn, mut max_acc) = (0.0f64, 0.0f64, 0.0f64);
        let (mut sum_sin, mut sum_cos) = (0.0, 0.0);
        for (i, &h_raw) in hs.iter().enumerate() {
            let tau = i as f64 * PATH_STEP_S;
            let (r, h) = motion.slow_at(tau);
            max_shift = max_shift.max((r - r0).norm());
            max_turn = max_turn.max((h - h0).abs());
            let e = 1e-3;
            let acc = (motion.slow_at(tau + e).0 - 2.0 * r + motion.slow_at(tau - e).0) / (e * e);
            max_acc = max_acc.max(acc.norm());
            let corrected = h_raw - (h - h0);
            sum_sin += corrected.sin();
            sum_cos += corrected.cos();
        }
        motion.report.treadmill_max_correction_m = max_shift;
        motion.report.turntable_max_correction_deg = max_turn.to_degrees();
        motion.report.treadmill_peak_acc_m_s2 = max_acc;
        let mean_heading = sum_sin.atan2(sum_cos);
        let turn = yaw(wrap(placement.heading - mean_heading));
        let start = flat(motion.corrected(0.0).root);
        motion.placement = Rigid {
            q: turn,
            t: Vector3::new(
                placement.spot.x,
                placement.floor_y - rig.floor_y,
                placement.spot.z,
            ) - turn * start,
        };
        motion.report.placement_heading_deg = placement.heading.to_degrees();
        motion
    }

    /// Length of the motion, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn loop_count(&self) -> usize {
        ((self.duration_s - self.crossfade_s).max(0.0) / self.period_s)
            .ceil()
            .max(1.0) as usize
    }

    /// The filtered clip at clip time `s` (clamped to the clip).
    pub fn clip_pose(&self, s: f64) -> LocalPose {
        let mut v = [0.0; 3 + 4 * BODIES];
        self.channels.eval_into(s, &mut v);
        let mut rot = [UnitQuaternion::identity(); BODIES];
        for (b, r) in rot.iter_mut().enumerate() {
            *r = quat_from(&v[3 + 4 * b..7 + 4 * b]);
        }
        LocalPose {
            root: Vector3::new(v[0], v[1], v[2]),
            rot,
        }
    }

    /// Looped and cross-faded, in the raw world (clip world, loops aligned).
    fn raw(&self, tau: f64) -> LocalPose {
        let tau = tau.clamp(0.0, self.duration_s);
        let k = ((tau / self.period_s).floor() as usize).min(self.loops.len() - 1);
        let s = tau - k as f64 * self.period_s;
        let current = self.loops[k].apply(&self.clip_pose(s));
        if k > 0 && s < self.crossfade_s {
            let previous = self.loops[k - 1].apply(&self.clip_pose(s + self.period_s));
            previous.blend(&current, smoothstep5(s / self.crossfade_s))
        } else {
            current
        }
    }

    fn slow_at(&self, tau: f64) -> (Vector3<f64>, f64) {
        let c = &self.slow.channels;
        (
            Vector3::new(c[0].eval(tau), 0.0, c[1].eval(tau)),
            c[2].eval(tau),
        )
    }

    /// Kept in place: `x -> r0 + Yaw(-(h - h0)) (x - r)` horizontally.
    fn corrected(&self, tau: f64) -> LocalPose {
        let raw = self.raw(tau);
        let (r, h) = self.slow_at(tau);
        let (r0, h0) = self.slow_start;
        let q = yaw(-(h - h0));
        raw.transformed(&q, &(r0 - q * r))
    }

    /// The motion at motion time `tau` (0 at its start), camera frame.
    pub fn at(&self, tau: f64) -> LocalPose {
        self.placement.apply(&self.corrected(tau))
    }
}

/// An angle wrapped into (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}
