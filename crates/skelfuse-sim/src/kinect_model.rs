//! The depth camera's skeleton stream (Kinect v1 + NiTE2), frame by frame.
//!
//! Per frame, on the camera's own clock: capture times at the nominal rate
//! (slower in "slow stretches"), dropped frames (some two in a row), a
//! timestamp jitter. The pose shown is the true skeleton at the capture
//! instant, then, in this order:
//! 1. wrong-direction knee bending: with the true knee flexion below
//!    `knee_wrong_bend_below_deg`, the knee is moved off the hip-ankle line
//!    backward-and-outward (`knee_wrong_bend_dir_deg` from straight back) so
//!    that the skeleton shows a flexion of up to `knee_wrong_bend_deg` the
//!    wrong way, fading in as the leg straightens;
//! 2. bone lengths varying from frame to frame: each limb bone scaled by
//!    `1 + e`, e an Ornstein-Uhlenbeck process of sd `bone_length_cv`,
//!    down the chains hip → knee → ankle, shoulder → elbow → wrist;
//! 3. a constant joint-centre bias per joint, fixed in its segment's frame;
//! 4. correlated noise: per joint an Ornstein-Uhlenbeck process (time
//!    constant `noise_corr_s`) plus a white share, sd growing with the
//!    square of the depth, larger along the viewing ray;
//! 5. occlusion: a joint hidden behind another body part from the camera
//!    (capsules around the bones, a ray test) or a knee above its hip is
//!    "inferred": confidence 0.5, noise times `occluded_sigma_factor`, and a
//!    wandering offset of `occluded_drift_m`;
//! 6. outliers: some frames throw one joint (hands and feet most often) by
//!    up to `outlier_m` for 1-3 frames;
//! 7. NiTE-style exponential smoothing (`smoothing_alpha`), which lags;
//! 8. tracking loss: intervals with every joint at confidence 0 and empty
//!    fields, then `reacquire_s` of doubled noise; joints out of the field
//!    of view have confidence 0 too.

use nalgebra::Vector3;

use super::body::{joint_body, BodyState, PELVIS};
use super::scenario::Scenario;
use skelfuse_core::angles::flexion_deg;
use skelfuse_core::rng::Rng;
use skelfuse_core::skeleton::{Joint, KinectFrame, KinectJoint};

/// Drawn once per seed.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct KinectPlan {
    /// Per joint (by name): noise standard deviation across the viewing ray at
    /// 2.5 m, m.
    pub sigma0_m: Vec<(String, f64)>,
    /// Per joint (by name): its constant joint-centre bias, in its segment's
    /// frame, m.
    pub static_bias_m: Vec<(String, [f64; 3])>,
    /// Time constant of the correlated joint noise, s.
    pub noise_corr_s: f64,
    /// Standard deviation of the relative bone-length variation.
    pub bone_length_cv: f64,
    /// Probability per frame that an outlier starts.
    pub outlier_fraction: f64,
    /// Probability per frame that it is dropped.
    pub drop_fraction: f64,
    /// Largest wrong-way knee bend, degrees: right knee, left knee.
    pub knee_wrong_bend_deg: [f64; 2],
    /// (start, end, frame period), true time.
    pub slow_stretches: Vec<(f64, f64, f64)>,
    /// (start, end), true time.
    pub tracking_loss: Vec<(f64, f64)>,
}

/// What the stream did.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct KinectStats {
    /// Frames delivered.
    pub frames: usize,
    /// Frames dropped.
    pub drops: usize,
    /// Frames delivered during a tracking loss (every joint at confidence 0).
    pub lost_frames: usize,
    /// Outliers started.
    pub outlier_events: usize,
    /// Joint-frames shown as inferred because the joint was occluded.
    pub occluded_joint_frames: usize,
    /// Joint-frames outside the field of view (confidence 0).
    pub out_of_view_joint_frames: usize,
    /// Frames with a knee bent the wrong way.
    pub wrong_bend_frames: usize,
}

/// The trunk's joints: the ones the torso carries.
const TRUNK: [Joint; 7] = skelfuse_core::fusion::TORSO_JOINTS;
const MID: [Joint; 4] = [
    Joint::RightElbow,
    Joint::LeftElbow,
    Joint::RightKnee,
    Joint::LeftKnee,
];

/// Draws the camera's per-seed numbers from the scenario's preset (its own
/// random stream, so it does not depend on the IMUs').
pub fn draw_plan(sc: &Scenario) -> KinectPlan {
    let p = &sc.params.kinect;
    let mut rng = Rng::stream(sc.settings.seed, "kinect/plan");
    let sigma0_m = Joint::ALL
        .iter()
        .map(|j| {
            let range = if TRUNK.contains(j) {
                p.sigma_trunk_m
            } else if MID.contains(j) {
                p.sigma_mid_m
            } else {
                p.sigma_distal_m
            };
            (j.as_str().to_string(), rng.within(range))
        })
        .collect();
    let static_bias_m = Joint::ALL
        .iter()
        .map(|j| {
            let v = rng.unit3() * rng.within(p.static_bias_m);
            (j.as_str().to_string(), [v.x, v.y, v.z])
        })
        .collect();
    let tl = &sc.timeline;
    let (k0, k1) = sc.kinect_recording;
    // Slow stretches: anywhere but the stand and the jumps.
    let mut slow_stretches = Vec::new();
    let count = if p.slow_stretches[1] > 0 {
        rng.int(p.slow_stretches[0], p.slow_stretches[1])
    } else {
        0
    };
    for _ in 0..count {
        let len = rng.within(p.slow_stretch_s);
        for _attempt in 0..20 {
            let start = rng.range(k0, (k1 - len).max(k0));
            let end = start + len;
            if end < tl.stand.0 - 0.5 || start > tl.jumps.1 + 0.5 {
                slow_stretches.push((start, end, rng.within(p.slow_frame_s)));
                break;
            }
        }
    }
    // Tracking losses: inside the motion, away from its blends.
    let tracking_loss = sc.motion_intervals(&mut rng, p.tracking_losses, p.tracking_loss_s, 2.0);
    KinectPlan {
        sigma0_m,
        static_bias_m,
        noise_corr_s: rng.within(p.noise_corr_s),
        bone_length_cv: rng.within(p.bone_length_cv),
        outlier_fraction: rng.within(p.outlier_fraction),
        drop_fraction: rng.within(p.drop_fraction),
        knee_wrong_bend_deg: [
            rng.within(p.knee_wrong_bend_deg),
            rng.within(p.knee_wrong_bend_deg),
        ],
        slow_stretches,
        tracking_loss,
    }
}

/// A capsule around a body part, for the occlusion ray test.
#[derive(Clone, Copy)]
struct Capsule {
    a: Vector3<f64>,
    b: Vector3<f64>,
    r: f64,
}

const CAPSULES: usize = 11;

fn capsules(s: &BodyState) -> [Capsule; CAPSULES] {
    use Joint as J;
    let c = |a: J, b: J, r: f64| Capsule {
        a: s.joint(a),
        b: s.joint(b),
        r,
    };
    let mid_hip = 0.5 * (s.joint(J::RightHip) + s.joint(J::LeftHip));
    [
        Capsule {
            a: mid_hip,
            b: s.joint(J::Neck),
            r: 0.13,
        },
        c(J::Head, J::Head, 0.1),
        c(J::RightHip, J::LeftHip, 0.09),
        c(J::RightShoulder, J::RightElbow, 0.05),
        c(J::LeftShoulder, J::LeftElbow, 0.05),
        c(J::RightElbow, J::RightHand, 0.04),
        c(J::LeftElbow, J::LeftHand, 0.04),
        c(J::RightHip, J::RightKnee, 0.075),
        c(J::LeftHip, J::LeftKnee, 0.075),
        c(J::RightKnee, J::RightFoot, 0.055),
        c(J::LeftKnee, J::LeftFoot, 0.055),
    ]
}

/// The capsules a joint belongs to (never occluding it), as a bit mask over
/// [`capsules`]' order.
const fn own_capsules(j: Joint) -> u16 {
    const TORSO: u16 = 1;
    const HEAD: u16 = 2;
    const PELV: u16 = 4;
    const RUA: u16 = 8;
    const LUA: u16 = 16;
    const RFA: u16 = 32;
    const LFA: u16 = 64;
    const RTH: u16 = 128;
    const LTH: u16 = 256;
    const RSH: u16 = 512;
    const LSH: u16 = 1024;
    match j {
        Joint::Head => HEAD | TORSO,
        Joint::Neck => TORSO | HEAD | RUA | LUA,
        Joint::Torso => TORSO | PELV,
        Joint::RightShoulder => TORSO | RUA,
        Joint::LeftShoulder => TORSO | LUA,
        Joint::RightElbow => RUA | RFA,
        Joint::LeftElbow => LUA | LFA,
        Joint::RightHand => RFA,
        Joint::LeftHand => LFA,
        Joint::RightHip => TORSO | PELV | RTH,
        Joint::LeftHip => TORSO | PELV | LTH,
        Joint::RightKnee => RTH | RSH,
        Joint::LeftKnee => LTH | LSH,
        Joint::RightFoot => RSH,
        Joint::LeftFoot => LSH,
    }
}

/// Closest points of segments [p0, p1] and [q0, q1]: (distance, s, t).
fn segment_distance(
    p0: Vector3<f64>,
    p1: Vector3<f64>,
    q0: Vector3<f64>,
    q1: Vector3<f64>,
) -> (f64, f64, f64) {
    let d1 = p1 - p0;
    let d2 = q1 - q0;
    let r = p0 - q0;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    let (s, t);
    if e <= 1e-12 {
        s = if a > 1e-12 {
            (-d1.dot(&r) / a).clamp(0.0, 1.0)
        } else {
            0.0
        };
        t = 0.0;
    } else {
        let c = d1.dot(&r);
        let b = d1.dot(&d2);
        let denom = a * e - b * b;
        let mut s0 = if denom > 1e-12 {
            ((b * f - c * e) / denom).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut t0 = (b * s0 + f) / e;
        if t0 < 0.0 {
            t0 = 0.0;
            s0 = (-c / a).clamp(0.0, 1.0);
        } else if t0 > 1.0 {
            t0 = 1.0;
            s0 = ((b - c) / a).clamp(0.0, 1.0);
        }
        s = s0;
        t = t0;
    }
    let d = (p0 + d1 * s) - (q0 + d2 * t);
    (d.norm(), s, t)
}

/// Whether joint `j` is hidden from the camera (at the origin).
fn occluded(caps: &[Capsule; CAPSULES], j: Joint, p: Vector3<f64>) -> bool {
    let own = own_capsules(j);
    let dist = p.norm();
    caps.iter().enumerate().any(|(k, c)| {
        if own & (1 << k) != 0 {
            return false;
        }
        let (d, s, _) = segment_distance(Vector3::zeros(), p, c.a, c.b);
        d < c.r && s * dist < dist - 0.5 * c.r
    })
}

/// The frames, in order.
pub struct KinectStream<'a> {
    sc: &'a Scenario,
    plan: KinectPlan,
    rng: Rng,
    own: f64,
    own_end: f64,
    period: f64,
    drop_next: bool,
    last_t: Option<f64>,
    noise: [Vector3<f64>; Joint::COUNT],
    drift: [Vector3<f64>; Joint::COUNT],
    bones: [f64; 8],
    smoothed: [Option<Vector3<f64>>; Joint::COUNT],
    outlier: Option<(usize, usize, Vector3<f64>)>,
    sigma0: [f64; Joint::COUNT],
    bias: [Vector3<f64>; Joint::COUNT],
    /// What the stream did so far; complete once it has ended.
    pub stats: KinectStats,
}

impl<'a> KinectStream<'a> {
    /// The camera's frames over its recording, on its own clock.
    pub fn new(sc: &'a Scenario) -> Self {
        let plan = draw_plan(sc);
        let clock = sc.kinect_clock;
        let own = (clock.own(sc.kinect_recording.0) * 1e6).round() / 1e6;
        let sigma0 = std::array::from_fn(|k| plan.sigma0_m[k].1);
        let bias = std::array::from_fn(|k| Vector3::from(plan.static_bias_m[k].1));
        KinectStream {
            sc,
            rng: Rng::stream(sc.settings.seed, "kinect/frames"),
            own,
            own_end: clock.own(sc.kinect_recording.1),
            period: 1.0 / sc.settings.kinect_rate_hz,
            drop_next: false,
            last_t: None,
            noise: [Vector3::zeros(); Joint::COUNT],
            drift: [Vector3::zeros(); Joint::COUNT],
            bones: [0.0; 8],
            smoothed: [None; Joint::COUNT],
            outlier: None,
            sigma0,
            bias,
            plan,
            stats: KinectStats::default(),
        }
    }

    /// The numbers drawn for this seed.
    pub fn plan(&self) -> &KinectPlan {
        &self.plan
    }

    /// Frames still to come at the nominal rate, for progress bars.
    pub fn remaining_estimate(&self) -> usize {
        ((self.own_end - self.own).max(0.0) / self.period) as usize + 1
    }

    fn frame(&mut self, t: f64, stamp: f64) -> KinectFrame {
        let p = &self.sc.params.kinect;
        let lost = |t: f64| {
            self.plan
                .tracking_loss
                .iter()
                .any(|&(a, b)| t >= a && t <= b)
        };
        let reacquiring = self
            .plan
            .tracking_loss
            .iter()
            .any(|&(_, b)| t > b && t < b + p.reacquire_s);
        let dt = self.last_t.map_or(1.0, |l| t - l).max(1e-6);
        self.last_t = Some(t);
        let empty = KinectJoint {
            position: None,
            confidence: 0.0,
        };
        // Draws happen whatever the branch, so that the streams stay aligned.
        let normals: Vec<Vector3<f64>> = (0..3 * Joint::COUNT + 3)
            .map(|_| self.rng.normal3())
            .collect();
        let outlier_u = self.rng.uniform();
        let outlier_joint = self.rng.uniform();
        let outlier_len = self.rng.uniform();
        let outlier_frames = self.rng.int(p.outlier_frames[0], p.outlier_frames[1]);
        let outlier_dir = self.rng.unit3();

        // Ornstein-Uhlenbeck states advance with the true time step.
        let rho = (-dt / self.plan.noise_corr_s.max(1e-6)).exp();
        let innov = (1.0 - rho * rho).sqrt();
        let rho_b = (-dt / p.bone_corr_s).exp();
        let innov_b = (1.0 - rho_b * rho_b).sqrt();
        let rho_d = (-dt / 0.5f64).exp();
        let innov_d = (1.0 - rho_d * rho_d).sqrt();
        for k in 0..Joint::COUNT {
            self.noise[k] = self.noise[k] * rho + normals[k] * innov;
            self.drift[k] = self.drift[k] * rho_d + normals[Joint::COUNT + k] * innov_d;
        }
        let bone_normals = normals[3 * Joint::COUNT];
        let bone_normals2 = normals[3 * Joint::COUNT + 1];
        let bone_normals3 = normals[3 * Joint::COUNT + 2];
        let bn = [
            bone_normals.x,
            bone_normals.y,
            bone_normals.z,
            bone_normals2.x,
            bone_normals2.y,
            bone_normals2.z,
            bone_normals3.x,
            bone_normals3.y,
        ];
        for (b, n) in self.bones.iter_mut().zip(bn) {
            *b = *b * rho_b + n * innov_b;
        }

        if lost(t) {
            self.stats.lost_frames += 1;
            self.smoothed = [None; Joint::COUNT];
            self.outlier = None;
            return KinectFrame {
                time_s: stamp,
                joints: [empty; Joint::COUNT],
            };
        }

        let body = self.sc.body_at(t);
        let mut j = body.joints;
        let truth = body.joints;
        // 1. Wrong-direction knee bending near full extension.
        let fwd = body.rot[PELVIS] * -Vector3::z();
        let right = body.rot[PELVIS] * Vector3::y();
        let mut wrong = false;
        for (side, (hip, knee, foot)) in [
            (Joint::RightHip, Joint::RightKnee, Joint::RightFoot),
            (Joint::LeftHip, Joint::LeftKnee, Joint::LeftFoot),
        ]
        .into_iter()
        .enumerate()
        {
            let (h, k, f) = (truth[hip.index()], truth[knee.index()], truth[foot.index()]);
            let flex = flexion_deg(k - h, f - k);
            let below = p.knee_wrong_bend_below_deg;
            let amount = self.plan.knee_wrong_bend_deg[side];
            if amount <= 0.0 || flex.is_nan() || flex >= below {
                continue;
            }
            let w = super::signal::smoothstep5(1.0 - flex / below);
            let axis = (f - h).normalize();
            let len = (f - h).norm();
            let x = (k - h).dot(&axis).clamp(0.05 * len, 0.95 * len);
            let perp = |v: Vector3<f64>| (v - axis * axis.dot(&v)).try_normalize(1e-9);
            let lateral = if side == 0 { right } else { -right };
            let (Some(back), Some(out)) = (perp(-fwd), perp(lateral)) else {
                continue;
            };
            let dir_rad = p.knee_wrong_bend_dir_deg.to_radians();
            let m = (back * dir_rad.cos() + out * dir_rad.sin()).normalize();
            let theta = amount.to_radians();
            let y = theta / (1.0 / x + 1.0 / (len - x));
            let target = h + axis * x + m * y;
            j[knee.index()] = k + (target - k) * w;
            wrong = true;
        }
        self.stats.wrong_bend_frames += usize::from(wrong);
        // 2. Bone lengths.
        let chains = [
            (Joint::RightHip, Joint::RightKnee, Joint::RightFoot, 0),
            (Joint::LeftHip, Joint::LeftKnee, Joint::LeftFoot, 2),
            (Joint::RightShoulder, Joint::RightElbow, Joint::RightHand, 4),
            (Joint::LeftShoulder, Joint::LeftElbow, Joint::LeftHand, 6),
        ];
        let cv = self.plan.bone_length_cv;
        for (a, b, c, k) in chains {
            let (pa, pb, pc) = (j[a.index()], j[b.index()], j[c.index()]);
            let nb = pa + (pb - pa) * (1.0 + cv * self.bones[k]);
            let nc = nb + (pc - pb) * (1.0 + cv * self.bones[k + 1]);
            j[b.index()] = nb;
            j[c.index()] = nc;
        }
        // 3.-6.
        let caps = capsules(&body);
        let mut frame = KinectFrame {
            time_s: stamp,
            joints: [empty; Joint::COUNT],
        };
        if let Some((_, left, _)) = &mut self.outlier {
            if *left == 0 {
                self.outlier = None;
            }
        }
        if self.outlier.is_none() && outlier_u < self.plan.outlier_fraction {
            // Hands and feet most often.
            let weights: [f64; Joint::COUNT] = std::array::from_fn(|k| {
                let jj = Joint::ALL[k];
                if TRUNK.contains(&jj) {
                    0.3
                } else if MID.contains(&jj) {
                    1.0
                } else {
                    2.0
                }
            });
            let total: f64 = weights.iter().sum();
            let mut pick = outlier_joint * total;
            let mut chosen = Joint::COUNT - 1;
            for (k, w) in weights.iter().enumerate() {
                if pick < *w {
                    chosen = k;
                    break;
                }
                pick -= w;
            }
            let size = p.outlier_m[0] + (p.outlier_m[1] - p.outlier_m[0]) * outlier_len;
            self.outlier = Some((chosen, outlier_frames, outlier_dir * size));
            self.stats.outlier_events += 1;
        }
        let (tan_h, tan_v) = (
            (p.fov_deg[0].to_radians() / 2.0).tan(),
            (p.fov_deg[1].to_radians() / 2.0).tan(),
        );
        for (k, joint) in Joint::ALL.into_iter().enumerate() {
            let true_pos = truth[k];
            let mut pos = j[k] + body.rot[joint_body(joint)] * self.bias[k];
            let hidden = p.occlusion
                && (occluded(&caps, joint, true_pos)
                    || (matches!(joint, Joint::RightKnee)
                        && true_pos.y > truth[Joint::RightHip.index()].y)
                    || (matches!(joint, Joint::LeftKnee)
                        && true_pos.y > truth[Joint::LeftHip.index()].y));
            let depth = true_pos.norm().max(0.5);
            let mut sigma = self.sigma0[k] * (depth / 2.5).powi(2);
            if hidden {
                sigma *= p.occluded_sigma_factor;
            }
            if reacquiring {
                sigma *= 2.0;
            }
            let ws = p.white_share;
            let mut n = (self.noise[k] * (1.0 - ws).sqrt()
                + normals[2 * Joint::COUNT + k] * ws.sqrt())
                * sigma;
            let ray = true_pos / depth;
            n += ray * (n.dot(&ray) * (p.depth_noise_factor - 1.0));
            pos += n;
            if hidden {
                pos += self.drift[k] * p.occluded_drift_m;
                self.stats.occluded_joint_frames += 1;
            }
            if let Some((oj, _, disp)) = self.outlier {
                if oj == k {
                    pos += disp;
                }
            }
            // 7. Smoothing.
            let alpha = p.smoothing_alpha;
            let shown = match self.smoothed[k] {
                Some(prev) if alpha > 0.0 => prev * alpha + pos * (1.0 - alpha),
                _ => pos,
            };
            // 8. Field of view.
            let in_view = shown.z > 0.5
                && (shown.x / shown.z).abs() <= tan_h
                && (shown.y / shown.z).abs() <= tan_v;
            if !in_view {
                self.smoothed[k] = None;
                self.stats.out_of_view_joint_frames += 1;
                continue;
            }
            self.smoothed[k] = Some(shown);
            frame.joints[k] = KinectJoint {
                position: Some(shown),
                confidence: if hidden || reacquiring { 0.5 } else { 1.0 },
            };
        }
        if let Some((_, left, _)) = &mut self.outlier {
            *left = left.saturating_sub(1);
        }
        frame
    }
}

impl Iterator for KinectStream<'_> {
    type Item = KinectFrame;

    fn next(&mut self) -> Option<KinectFrame> {
        let p = &self.sc.params.kinect;
        let clock = self.sc.kinect_clock;
        loop {
            if self.own > self.own_end {
                return None;
            }
            let capture = self.own;
            let t = clock.true_of(capture);
            let period = self
                .plan
                .slow_stretches
                .iter()
                .find(|s| t >= s.0 && t <= s.1)
                .map_or(self.period, |s| s.2);
            self.own += period;
            let drop_u = self.rng.uniform();
            let double_u = self.rng.uniform();
            let jitter = self.rng.normal();
            if self.drop_next {
                self.drop_next = false;
                self.stats.drops += 1;
                continue;
            }
            // Never drop the first frame.
            if self.stats.frames > 0 && drop_u < self.plan.drop_fraction {
                self.stats.drops += 1;
                self.drop_next = double_u < p.double_drop_share;
                continue;
            }
            let limit = 0.3 * self.period;
            let stamp = capture + (jitter * p.timestamp_jitter_s).clamp(-limit, limit);
            self.stats.frames += 1;
            return Some(self.frame(t, stamp));
        }
    }
}
