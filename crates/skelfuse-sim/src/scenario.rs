//! The protocol in true time, drawn once per seed: the timeline (plank,
//! mounting, stand, jumps, motion, final stand), the neutral stand, the
//! jumps, where each sensor sits and how it gets there, and the clocks.
//! [`Scenario::body_at`] and [`Scenario::sensor_pose`] are pure functions
//! of true time, so every output stream can be generated independently,
//! in parallel, in one pass, with constant memory.
//!
//! # Jumps
//!
//! Each jump is a crouch, a push-off, a ballistic flight of the rigid body
//! and a landing, written as three smooth signals: the pelvis' vertical
//! displacement `u`, the ankles' lift `a` (heel raise) and the leg
//! compression `c = a - u >= 0`, which two-bone inverse kinematics turns
//! into hip and knee flexion with the feet kept on their spots.
//! - crouch: `c` 0 → depth (quintic), feet flat;
//! - push-off: `c` depth → 0 (quintic) while the heels rise at the end, a
//!   quintic that leaves the ground at the take-off velocity `v0 = g T/2`
//!   with acceleration -g, so the support force declines to zero at
//!   take-off, as the sync detector expects;
//! - flight: `a = e + v0 t - g t²/2`, `u = a - c`, the body rigid: every
//!   sensor reads zero specific force;
//! - flight: rigid, knees bent for the landing (`c` = the compression of
//!   `flight_knee_deg`);
//! - landing: at touch-down the ankle is stopped as fast as a heel drop of
//!   `e` allows without going below the floor (`a = e exp(-v0 t / e)`, a
//!   deceleration `v0²/e` of several g on the shanks) and the pelvis by a
//!   critically damped response (`u = (u0 + (w u0 - v0) t) exp(-w t)`,
//!   ~2-3 g), which never overshoots the standing height. The contact force
//!   rises over 5-7 ms (heel pad and shoe; time constant `impact_rise_s`),
//!   so every segment's specific force starts rising from 0 at the same
//!   instant, the touch-down, and crosses 0.4 g about 1 ms after it.
//!
//! The trunk leans forward in proportion to the compression.

use nalgebra::{UnitQuaternion, Vector3};

use super::body::{
    forward, BodyState, Dims, LocalPose, BODIES, CHEST, HEAD, L_FOREARM, L_SHANK, L_THIGH,
    L_UPPER_ARM, PELVIS, R_FOREARM, R_SHANK, R_THIGH, R_UPPER_ARM,
};
use super::motion::{Motion, Placement};
use super::presets::Params;
use super::rig::{ClipRig, ANKLE_HEIGHT_M};
use super::signal::{axis_angle, bump, frame_from_xz, quintic_hermite, slerp, smoothstep5};
use super::{SimError, SimSettings, SENSORS};
use skelfuse_core::rng::Rng;
use skelfuse_core::session::StandPose;
use skelfuse_core::skeleton::{Joint, Segment};

/// Standard gravity, m/s².
pub const G: f64 = skelfuse_core::sync::STANDARD_GRAVITY;

/// A device clock: `own = offset_s + (1 + drift_ppm 1e-6) true`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClockModel {
    /// The device clock's reading at true time 0, s.
    pub offset_s: f64,
    /// Rate error of the device clock, parts per million (positive: it runs
    /// fast).
    pub drift_ppm: f64,
}

impl ClockModel {
    /// Device-clock seconds per true second.
    pub fn rate(&self) -> f64 {
        1.0 + self.drift_ppm * 1e-6
    }

    /// The device clock's reading at true time `true_s`, s.
    pub fn own(&self, true_s: f64) -> f64 {
        self.offset_s + self.rate() * true_s
    }

    /// The true time at which the device clock reads `own_s`, s (inverse of
    /// [`ClockModel::own`]).
    pub fn true_of(&self, own_s: f64) -> f64 {
        (own_s - self.offset_s) / self.rate()
    }
}

/// Phase boundaries, true time, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    /// The sensors lie still on the plank.
    pub plank: (f64, f64),
    /// The sensors are picked up and strapped on, one after another.
    pub mounting: (f64, f64),
    /// The neutral stand (calibration pose).
    pub stand: (f64, f64),
    /// The jumps, from the end of the stand to 1.2 s after the last landing.
    pub jumps: (f64, f64),
    /// The motion clip, with its blends in and out of the stand.
    pub motion: (f64, f64),
    /// The final neutral stand, where the motion ended.
    pub end_stand: (f64, f64),
}

/// One jump, true time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jump {
    /// Start of the crouch, true time, s.
    pub crouch_start: f64,
    /// Duration of the crouch, s.
    pub crouch_s: f64,
    /// Duration of the push-off, from the deepest crouch to take-off, s.
    pub pushoff_s: f64,
    /// Time in the air, take-off to touch-down, s.
    pub flight_s: f64,
    /// Leg compression (hip to ankle shortening) at the deepest crouch, m.
    pub depth_m: f64,
    /// Leg compression held through the flight (knees bent for landing).
    pub flight_compression_m: f64,
    /// Knee flexion held through the flight, degrees.
    pub flight_knee_deg: f64,
    /// Heel raise (ankle lift) at take-off and touch-down, m.
    pub heel_m: f64,
    /// Natural frequency of the pelvis' critically damped landing, rad/s.
    pub stiffness: f64,
    /// Time constant of the contact force's rise at touch-down, s.
    pub impact_rise_s: f64,
    /// Forward trunk lean at the deepest crouch, rad.
    pub lean_rad: f64,
}

impl Jump {
    /// Take-off (the feet leave the ground), true time, s.
    pub fn takeoff(&self) -> f64 {
        self.crouch_start + self.crouch_s + self.pushoff_s
    }

    /// Touch-down, true time, s.
    pub fn landing(&self) -> f64 {
        self.takeoff() + self.flight_s
    }

    fn v0(&self) -> f64 {
        G * self.flight_s / 2.0
    }

    /// (compression c, ankle lift a); the pelvis moves by u = a - c.
    pub fn profile(&self, t: f64) -> (f64, f64) {
        let t0 = self.crouch_start;
        if t <= t0 {
            return (0.0, 0.0);
        }
        let t1 = t0 + self.crouch_s;
        if t < t1 {
            return (self.depth_m * smoothstep5((t - t0) / self.crouch_s), 0.0);
        }
        let (v0, e, cf) = (self.v0(), self.heel_m, self.flight_compression_m);
        let t2 = self.takeoff();
        if t < t2 {
            let c = self.depth_m + (cf - self.depth_m) * smoothstep5((t - t1) / self.pushoff_s);
            let raise = (2.0 * e / v0).min(self.pushoff_s);
            let a = if t > t2 - raise {
                quintic_hermite((0.0, 0.0, 0.0), (e, v0, -G), raise, t - (t2 - raise))
            } else {
                0.0
            };
            return (c, a);
        }
        let t3 = self.landing();
        if t < t3 {
            let s = t - t2;
            return (cf, e + v0 * s - 0.5 * G * s * s);
        }
        // Touch-down: the ankle stopped by the heel drop, the pelvis by a
        // critically damped return to the stand.
        // The contact force does not jump: both start from free fall
        // (acceleration -g) and reach their deceleration after 0.6 tau
        // (`impact_rise_s`), through `phi = s²/2 exp(-s/tau)` (phi'' = 1 at
        // 0, changes sign at 0.59 tau, gone after ~10 tau).
        let s = t - t3;
        let w = self.stiffness;
        let tau = self.impact_rise_s;
        let phi = 0.5 * s * s * (-s / tau).exp();
        let a_base = e * (-v0 * s / e).exp();
        let a_acc0 = v0 * v0 / e;
        let u0 = e - cf;
        let b = w * u0 - v0;
        let u_base = (u0 + b * s) * (-w * s).exp();
        let u_acc0 = w * w * u0 - 2.0 * w * b;
        let a = a_base - (G + a_acc0) * phi;
        let u = u_base - (G + u_acc0) * phi;
        (a - u, a)
    }
}

/// A sensor: where it sits, how it gets there, its clock.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorPlan {
    /// The sensor's name (`T`, `RA`, `RF`, ...), as in `session.toml`.
    pub name: &'static str,
    /// The segment the sensor is strapped to.
    pub segment: Segment,
    /// Sensor centre in the segment frame (origin: the bone's proximal
    /// joint; the torso joint for the torso).
    pub position: Vector3<f64>,
    /// Sensor frame in the segment frame: `q_sensor = q_segment ⊗ this`.
    pub misalignment: UnitQuaternion<f64>,
    /// Sensor centre while it lies on the plank, camera frame, m.
    pub plank_position: Vector3<f64>,
    /// Picked up from the plank, true time, s.
    pub pickup: f64,
    /// Reaches its place on the segment, true time, s.
    pub arrive: f64,
    /// Strap tightened: rigid on the segment from here on, true time, s.
    pub fixed: f64,
    /// Peak height of the carrying arc above the straight path from plank to
    /// segment, m.
    pub lift_m: f64,
    /// Unit axis of the twist while it is carried, sensor frame.
    pub twist_axis: Vector3<f64>,
    /// Peak twist while it is carried, rad.
    pub twist_rad: f64,
    /// Unit axis of the wobble while the strap is tightened, sensor frame.
    pub wobble_axis: Vector3<f64>,
    /// Peak wobble while the strap is tightened, rad.
    pub wobble_rad: f64,
    /// The sensor's own clock.
    pub clock: ClockModel,
    /// First and last sample, true time.
    pub recording: (f64, f64),
}

/// The neutral stand as drawn, degrees, for the truth file.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NeutralDraw {
    /// Right knee flexion, degrees (0: straight).
    pub right_knee_deg: f64,
    /// Left knee flexion, degrees (0: straight).
    pub left_knee_deg: f64,
    /// Right elbow flexion, degrees (0: straight).
    pub right_elbow_deg: f64,
    /// Left elbow flexion, degrees (0: straight).
    pub left_elbow_deg: f64,
    /// Direction of the right elbow's bend from straight forward toward lateral
    /// (carrying angle), degrees; unused when `right_elbow_carrying_deg` is
    /// drawn (then `right_elbow_deg` is flexion about the hinge alone).
    pub right_elbow_lateral_dir_deg: f64,
    /// Direction of the left elbow's bend from straight forward toward lateral
    /// (carrying angle), degrees.
    pub left_elbow_lateral_dir_deg: f64,
    /// Right hip flexion, degrees (positive: thigh forward).
    pub right_hip_flexion_deg: f64,
    /// Left hip flexion, degrees (positive: thigh forward).
    pub left_hip_flexion_deg: f64,
    /// Right hip abduction, degrees (positive: thigh outward).
    pub right_hip_abduction_deg: f64,
    /// Left hip abduction, degrees (positive: thigh outward).
    pub left_hip_abduction_deg: f64,
    /// Right shoulder flexion, degrees (positive: upper arm forward).
    pub right_shoulder_flexion_deg: f64,
    /// Left shoulder flexion, degrees (positive: upper arm forward).
    pub left_shoulder_flexion_deg: f64,
    /// Right shoulder abduction, degrees (positive: upper arm outward).
    pub right_shoulder_abduction_deg: f64,
    /// Left shoulder abduction, degrees (positive: upper arm outward).
    pub left_shoulder_abduction_deg: f64,
    /// Trunk tilt about the body's left axis, degrees (positive: forward lean).
    pub trunk_pitch_deg: f64,
    /// Trunk tilt about the body's forward axis, degrees (positive: toward the
    /// subject's right).
    pub trunk_roll_deg: f64,
    /// Right carrying angle: the forearm turned outward (valgus) from the
    /// upper arm's hinge plane after its flexion, degrees; `None`: the bend
    /// of `right_elbow_deg` toward `right_elbow_lateral_dir_deg` instead.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub right_elbow_carrying_deg: Option<f64>,
    /// Left carrying angle, degrees (see `right_elbow_carrying_deg`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub left_elbow_carrying_deg: Option<f64>,
}

/// The subject's proportions as drawn ([`super::presets::SubjectParams`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SubjectDraw {
    /// Every length of the clip's subject times this.
    pub stature_scale: f64,
    /// Upper arm, forearm, thigh and shank lengths further times these.
    pub segment_scale: [f64; 4],
}

/// The stand angles and proportions of a varied subject, from the `subject`
/// stream; `None` for a preset without [`super::presets::SubjectParams`] in a
/// neutral stand (its draws stay as they were).
fn draw_subject(
    params: &Params,
    settings: &SimSettings,
    neutral: &mut NeutralDraw,
) -> Option<SubjectDraw> {
    let npose = settings.stand_pose == StandPose::NPose;
    let sp = match &params.subjects {
        Some(sp) => sp.clone(),
        None if npose => super::presets::varied_subjects(),
        None => return None,
    };
    let mut rng = Rng::stream(settings.seed, "subject");
    let (knee, elbow) = if npose {
        (sp.npose_knee_flexion_deg, sp.npose_elbow_flexion_deg)
    } else {
        (sp.knee_flexion_deg, sp.elbow_flexion_deg)
    };
    neutral.right_knee_deg = rng.within(knee);
    neutral.left_knee_deg = rng.within(knee);
    neutral.right_elbow_deg = rng.within(elbow);
    neutral.left_elbow_deg = rng.within(elbow);
    neutral.right_elbow_lateral_dir_deg = 0.0;
    neutral.left_elbow_lateral_dir_deg = 0.0;
    neutral.right_elbow_carrying_deg = Some(rng.within(sp.carrying_angle_deg));
    neutral.left_elbow_carrying_deg = Some(rng.within(sp.carrying_angle_deg));
    let stature_scale = rng.within(sp.stature_scale);
    let segment_scale = std::array::from_fn(|_| rng.within(sp.segment_scale));
    // The n-pose of a preset without varied subjects keeps the clip's
    // proportions: only what the stand asks for changes.
    params.subjects.as_ref().map(|_| SubjectDraw {
        stature_scale,
        segment_scale,
    })
}

/// The clip's subject scaled to `draw`; the motion's root scaled by the
/// legs' change (about the clip's floor), so that the feet stay on it.
fn scaled_rig(rig: &ClipRig, draw: &SubjectDraw) -> ClipRig {
    let mut out = rig.clone();
    let s = draw.stature_scale;
    let d = &mut out.dims;
    for h in &mut d.hips {
        *h *= s;
    }
    d.torso *= s;
    d.neck_length *= s;
    for sh in &mut d.shoulders {
        *sh *= s;
    }
    d.head *= s;
    let segments = [
        [R_UPPER_ARM, L_UPPER_ARM],
        [R_FOREARM, L_FOREARM],
        [R_THIGH, L_THIGH],
        [R_SHANK, L_SHANK],
    ];
    for (pair, k) in segments.iter().zip(draw.segment_scale) {
        for &b in pair {
            d.lengths[b] *= s * k;
        }
    }
    let leg =
        |d: &Dims| d.length(R_THIGH) + d.length(R_SHANK) + d.length(L_THIGH) + d.length(L_SHANK);
    let k = leg(&out.dims) / leg(&rig.dims);
    for f in &mut out.frames {
        f.root = Vector3::new(
            f.root.x * k,
            rig.floor_y + (f.root.y - rig.floor_y) * k,
            f.root.z * k,
        );
    }
    out
}

/// Quiet-stance sway: a small tilt of the whole body about the ankles.
#[derive(Debug, Clone, PartialEq)]
struct Sway {
    pivot_start: Vector3<f64>,
    pivot_end: Vector3<f64>,
    /// (amplitude rad, frequency Hz, phase) for the forward and the
    /// sideways tilt.
    forward: [(f64, f64, f64); 3],
    sideways: [(f64, f64, f64); 3],
}

/// Everything drawn for one seed.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The preset's numbers the scenario was drawn from.
    pub params: Params,
    /// The settings it was made with.
    pub settings: SimSettings,
    /// The subject's dimensions (those of the clip's rig).
    pub dims: Dims,
    /// The motion clip, looped and placed on the subject's spot; its time is
    /// seconds since the start of the motion phase.
    pub motion: Motion,
    /// The protocol's phases, true time.
    pub timeline: Timeline,
    /// The jumps, in time order.
    pub jumps: Vec<Jump>,
    /// Blend from the stand into the motion, s.
    pub blend_in_s: f64,
    /// Blend from the motion into the final stand, s.
    pub blend_out_s: f64,
    /// The neutral stand's joint angles as drawn.
    pub neutral: NeutralDraw,
    /// The subject's proportions, when the preset varies them.
    pub subject: Option<SubjectDraw>,
    neutral_start: LocalPose,
    neutral_end: LocalPose,
    sway: Sway,
    /// The subject's forward and left (horizontal, camera frame) at the
    /// stand.
    pub forward: Vector3<f64>,
    /// The subject's left at the stand, horizontal, camera frame (unit vector).
    pub left: Vector3<f64>,
    /// Height of the camera above the floor, m.
    pub camera_height_m: f64,
    /// The floor's height in the camera frame (y up), m: `-camera_height_m`.
    pub floor_y: f64,
    /// Where the subject stands: x lateral, z distance along the camera axis, y
    /// 0; camera frame, m.
    pub spot: Vector3<f64>,
    /// How far the subject's heading at the stand is turned away from facing
    /// the camera, degrees.
    pub heading_jitter_deg: f64,
    /// Orientation of the plank frame (z up) in the camera frame: plank →
    /// camera.
    pub plank_to_kinect: UnitQuaternion<f64>,
    /// The sensors, in the order of [`super::SENSORS`]; the first (`T`) keeps
    /// the session clock.
    pub sensors: Vec<SensorPlan>,
    /// The camera's own clock.
    pub kinect_clock: ClockModel,
    /// First and last camera frame, true time, s.
    pub kinect_recording: (f64, f64),
    /// The whole recording, true time.
    pub recording: (f64, f64),
}

/// Up in the camera frame.
pub fn up() -> Vector3<f64> {
    Vector3::y()
}

impl Scenario {
    /// Draws the scenario for `settings.seed` on the clip `rig`; fails if the
    /// settings give a degenerate neutral pose.
    pub fn new(rig: &ClipRig, settings: &SimSettings) -> Result<Scenario, SimError> {
        let params = Params::for_preset(settings.preset);
        let mut rng = Rng::stream(settings.seed, "scenario");
        let tl = &params.timeline;
        let deg = f64::to_radians;

        // Placement: the subject faces the camera (-z), with a jitter.
        let jitter = rng.range(-1.0, 1.0) * tl.heading_jitter_deg;
        let forward = super::signal::yaw(deg(jitter)) * -Vector3::z();
        let left = up().cross(&forward);
        let camera_height_m = rng.within(tl.camera_height_m);
        let floor_y = -camera_height_m;
        let mut spot = Vector3::new(rng.within(tl.lateral_m), 0.0, rng.within(tl.distance_m));

        // The neutral stand.
        let ns = &params.neutral_stand;
        let mut limited = |sd: f64| rng.normal_limited(sd, 2.0);
        let draw_hip_flex = [
            limited(ns.hip_flexion_sd_deg),
            limited(ns.hip_flexion_sd_deg),
        ];
        let draw_sh_flex = [
            limited(ns.shoulder_flexion_sd_deg),
            limited(ns.shoulder_flexion_sd_deg),
        ];
        let trunk_pitch = limited(ns.trunk_pitch_sd_deg);
        let trunk_roll = limited(ns.trunk_roll_sd_deg);
        let mut neutral = NeutralDraw {
            right_knee_deg: rng.within(ns.knee_deg),
            left_knee_deg: rng.within(ns.knee_deg),
            right_elbow_deg: rng.within(ns.elbow_deg),
            left_elbow_deg: rng.within(ns.elbow_deg),
            right_elbow_lateral_dir_deg: rng.within(ns.elbow_lateral_dir_deg),
            left_elbow_lateral_dir_deg: rng.within(ns.elbow_lateral_dir_deg),
            right_hip_flexion_deg: draw_hip_flex[0],
            left_hip_flexion_deg: draw_hip_flex[1],
            right_hip_abduction_deg: rng.within(ns.hip_abduction_deg),
            left_hip_abduction_deg: rng.within(ns.hip_abduction_deg),
            right_shoulder_flexion_deg: draw_sh_flex[0],
            left_shoulder_flexion_deg: draw_sh_flex[1],
            right_shoulder_abduction_deg: rng.within(ns.shoulder_abduction_deg),
            left_shoulder_abduction_deg: rng.within(ns.shoulder_abduction_deg),
            trunk_pitch_deg: trunk_pitch,
            trunk_roll_deg: trunk_roll,
            right_elbow_carrying_deg: None,
            left_elbow_carrying_deg: None,
        };
        let subject = draw_subject(&params, settings, &mut neutral);
        let scaled = subject.as_ref().map(|d| scaled_rig(rig, d));
        let rig = scaled.as_ref().unwrap_or(rig);
        let mut neutral_start = neutral_pose(&rig.dims, &neutral, forward, spot, floor_y)?;
        // Far enough for the camera to see the head and the feet in the stand.
        let stand = forward_state(&rig.dims, &neutral_start);
        let tan_v = (params.kinect.fov_deg[1].to_radians() / 2.0).tan();
        let highest = stand.joint(Joint::Head).y + 0.12;
        let lowest = stand
            .joint(Joint::RightFoot)
            .y
            .min(stand.joint(Joint::LeftFoot).y)
            - 0.08;
        let needed = highest.max(-lowest) / tan_v;
        if spot.z < needed {
            spot.z = needed;
            neutral_start = neutral_pose(&rig.dims, &neutral, forward, spot, floor_y)?;
        }

        // Timeline.
        let lead = rng.within(tl.record_lead_s);
        let plank0 = lead + 0.35;
        let plank1 = plank0 + rng.within(tl.plank_s);
        let mp = &params.mounting;
        let order = ["T", "RA", "RF", "LA", "LF", "RT", "RS", "LT", "LS"];
        let mut pickups = Vec::new();
        let mut t = plank1 + 0.2;
        for name in order {
            let transport = rng.within(mp.transport_s);
            let strap = rng.within(mp.strap_s);
            pickups.push((name, t, t + transport, t + transport + strap));
            t += rng.within(tl.pickup_gap_s);
        }
        let mount_end = pickups.iter().map(|p| p.3).fold(0.0, f64::max) + 0.3;
        let stand = (mount_end, mount_end + rng.within(tl.stand_s));
        let jp = &params.jumps;
        let mut jumps = Vec::new();
        let mut t = stand.1 + jp.lead_s;
        for _ in 0..jp.count {
            let j = Jump {
                crouch_start: t,
                crouch_s: rng.within(jp.crouch_s),
                pushoff_s: rng.within(jp.pushoff_s),
                flight_s: rng.within(jp.flight_s),
                depth_m: rng.within(jp.crouch_depth_m),
                flight_compression_m: 0.0,
                flight_knee_deg: rng.within(jp.flight_knee_deg),
                heel_m: rng.within(jp.heel_raise_m),
                stiffness: rng.within(jp.landing_stiffness_rad_s),
                impact_rise_s: rng.within(jp.impact_rise_s),
                lean_rad: deg(rng.within(jp.trunk_lean_deg)),
            };
            let j = Jump {
                flight_compression_m: leg_compression(&rig.dims, &neutral, j.flight_knee_deg),
                ..j
            };
            t = j.landing() + rng.within(jp.recovery_s);
            jumps.push(j);
        }
        let jumps_phase = (stand.1, jumps.last().map_or(stand.1, |j| j.landing() + 1.2));
        let motion_start = jumps_phase.1 + tl.after_jumps_s;
        let clip_s = (rig.frames.len() - 1) as f64 * rig.frame_time_s;
        let crossfade = tl.loop_crossfade_s.min(0.4 * clip_s);
        let duration = match settings.duration_s {
            Some(d) => d,
            None if clip_s >= tl.motion_default_s => clip_s,
            None => {
                let loops = ((tl.motion_default_s - crossfade) / (clip_s - crossfade)).ceil();
                loops * (clip_s - crossfade) + crossfade
            }
        };
        let blend_in_s = rng.within(tl.blend_s).min(duration / 3.0);
        let blend_out_s = rng.within(tl.blend_s).min(duration / 3.0);
        let motion_phase = (motion_start, motion_start + duration);
        let end_stand = (motion_phase.1, motion_phase.1 + rng.within(tl.end_stand_s));
        let motion = Motion::new(
            rig,
            duration,
            crossfade,
            tl.mocap_lowpass_hz,
            tl.treadmill_sigma_s,
            tl.turntable_sigma_s,
            Placement {
                spot,
                heading: super::signal::heading_of(forward),
                floor_y,
            },
        );
        // The final stand: neutral, facing the camera, where the motion ends.
        let end_root = motion.at(duration).root;
        let end_spot = Vector3::new(end_root.x, 0.0, end_root.z);
        let neutral_end = neutral_pose(&rig.dims, &neutral, forward, end_spot, floor_y)?;

        let sway_amp = deg(tl.sway_deg);
        let comps = |rng: &mut Rng| -> [(f64, f64, f64); 3] {
            let w = [0.6, 0.3, 0.1];
            std::array::from_fn(|i| {
                (
                    sway_amp * w[i],
                    rng.range(0.08, 0.45),
                    rng.range(0.0, std::f64::consts::TAU),
                )
            })
        };
        let pivot = |p: &LocalPose| {
            let s = forward_state(&rig.dims, p);
            0.5 * (s.joint(Joint::RightFoot) + s.joint(Joint::LeftFoot))
        };
        let sway = Sway {
            pivot_start: pivot(&neutral_start),
            pivot_end: pivot(&neutral_end),
            forward: comps(&mut rng),
            sideways: comps(&mut rng),
        };

        let record_end = end_stand.1;
        let timeline = Timeline {
            plank: (plank0, plank1),
            mounting: (plank1, mount_end),
            stand,
            jumps: jumps_phase,
            motion: motion_phase,
            end_stand,
        };

        // The plank: on a table to the subject's right, z up, random yaw.
        let plank_yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        let tilt = rng.unit3();
        let tilt = axis_angle(
            Vector3::new(tilt.x, 0.0, tilt.z)
                .try_normalize(1e-9)
                .unwrap_or(Vector3::x()),
            deg(mp.table_tilt_deg) * rng.uniform(),
        );
        // Plank x -> camera x, plank y -> -camera z, plank z -> camera y (up).
        let base = frame_from_xz(Vector3::x(), Vector3::y()).expect("axes");
        let plank_to_kinect = tilt * super::signal::yaw(plank_yaw) * base;
        let plank_centre = spot - 0.9 * left + Vector3::new(0.0, floor_y + 0.75, 0.0);
        let plank_axis = plank_to_kinect * Vector3::x();

        let ip = &params.imu;
        let mut sensors = Vec::new();
        for (k, (name, segment)) in SENSORS.iter().enumerate() {
            let misalignment = axis_angle(rng.unit3(), deg(rng.within(mp.misalignment_deg)));
            let r = rng.within(mp.offset_from_bone_m);
            let around = deg(rng.range(-20.0, 20.0));
            let position = match segment {
                Segment::Torso => Vector3::new(
                    -rng.within(mp.torso_above_m),
                    rng.range(-0.02, 0.02),
                    -rng.within(mp.torso_depth_m),
                ),
                _ => {
                    let along = match segment {
                        Segment::RightUpperArm | Segment::LeftUpperArm => mp.along_upper_arm,
                        Segment::RightForearm | Segment::LeftForearm => mp.along_forearm,
                        Segment::RightThigh | Segment::LeftThigh => mp.along_thigh,
                        _ => mp.along_shank,
                    };
                    let len = rig.dims.length(super::body::segment_body(*segment));
                    Vector3::new(rng.within(along) * len, r * around.sin(), -r * around.cos())
                }
            };
            let &(_, pickup, arrive, fixed) = pickups
                .iter()
                .find(|p| p.0 == *name)
                .expect("every sensor is picked up");
            let slot = order.iter().position(|n| n == name).unwrap_or(k) as f64;
            let plank_position = plank_centre + plank_axis * (0.045 * (slot - 4.0));
            let drift = rng.within(ip.drift_ppm) * rng.sign();
            let clock = ClockModel {
                offset_s: rng.within(ip.start_offset_s),
                drift_ppm: (drift * 1000.0).round() / 1000.0,
            };
            let start = rng.range(0.0, lead);
            let end = record_end + rng.within(tl.record_tail_s);
            sensors.push(SensorPlan {
                name,
                segment: *segment,
                position,
                misalignment,
                plank_position,
                pickup,
                arrive,
                fixed,
                lift_m: rng.within(mp.lift_m),
                twist_axis: rng.unit3(),
                twist_rad: deg(rng.within(mp.path_twist_deg)),
                wobble_axis: rng.unit3(),
                wobble_rad: deg(mp.strap_wobble_deg),
                clock: ClockModel {
                    offset_s: (clock.offset_s * 1e6).round() / 1e6,
                    ..clock
                },
                recording: (start, end),
            });
        }
        let kp = &params.kinect;
        let kinect_drift = rng.within(kp.drift_ppm) * rng.sign();
        let kinect_clock = ClockModel {
            offset_s: (rng.within(kp.start_offset_s) * 1e6).round() / 1e6,
            drift_ppm: (kinect_drift * 1000.0).round() / 1000.0,
        };
        let kinect_start = (stand.0 - rng.within(kp.lead_before_stand_s)).max(plank1);
        let kinect_recording = (kinect_start, record_end);
        let recording = (
            sensors
                .iter()
                .map(|s| s.recording.0)
                .fold(f64::INFINITY, f64::min),
            sensors.iter().map(|s| s.recording.1).fold(0.0, f64::max),
        );
        Ok(Scenario {
            dims: rig.dims.clone(),
            subject,
            params,
            settings: settings.clone(),
            motion,
            timeline,
            jumps,
            blend_in_s,
            blend_out_s,
            neutral,
            neutral_start,
            neutral_end,
            sway,
            forward,
            left,
            camera_height_m,
            floor_y,
            spot,
            heading_jitter_deg: jitter,
            plank_to_kinect,
            sensors,
            kinect_clock,
            kinect_recording,
            recording,
        })
    }

    /// `count` intervals of a length drawn from `length_s`, inside the
    /// motion phase and a second away from its blends, at least
    /// `spacing_s` apart, in time order (true time). A draw that finds no
    /// room in 20 attempts is left out, so a short motion gets fewer. The
    /// camera's tracking losses and the radio's drop-outs both come from
    /// here: both interrupt the motion, not the calibration.
    pub fn motion_intervals(
        &self,
        rng: &mut Rng,
        count: usize,
        length_s: [f64; 2],
        spacing_s: f64,
    ) -> Vec<(f64, f64)> {
        let (m0, m1) = self.timeline.motion;
        let lo = m0 + self.blend_in_s + 1.0;
        let hi = m1 - self.blend_out_s - 1.0;
        let mut intervals: Vec<(f64, f64)> = Vec::new();
        for _ in 0..count {
            let len = rng.within(length_s);
            if hi - lo > len + 1.0 {
                for _attempt in 0..20 {
                    let start = rng.range(lo, hi - len);
                    let clash = intervals
                        .iter()
                        .any(|&(a, b)| start < b + spacing_s && start + len > a - spacing_s);
                    if !clash {
                        intervals.push((start, start + len));
                        break;
                    }
                }
            }
        }
        intervals.sort_by(|a, b| a.0.total_cmp(&b.0));
        intervals
    }

    /// The session clock: the clock of sensor `T` (the first sensor).
    pub fn session_clock(&self) -> ClockModel {
        self.sensors[0].clock
    }

    fn sway_rotation(&self, t: f64) -> UnitQuaternion<f64> {
        let sum = |c: &[(f64, f64, f64); 3]| {
            c.iter()
                .map(|(a, f, p)| a * (std::f64::consts::TAU * f * t + p).sin())
                .sum::<f64>()
        };
        let (fw, sw) = (sum(&self.sway.forward), sum(&self.sway.sideways));
        if fw == 0.0 && sw == 0.0 {
            return UnitQuaternion::identity();
        }
        axis_angle(self.left, fw) * axis_angle(self.forward, sw)
    }

    fn swayed(&self, pose: &LocalPose, pivot: Vector3<f64>, t: f64) -> LocalPose {
        let q = self.sway_rotation(t);
        pose.transformed(&q, &(pivot - q * pivot))
    }

    /// The stand before the motion, with sway and the jumps.
    fn before_motion(&self, t: f64) -> LocalPose {
        let neutral = self.swayed(&self.neutral_start, self.sway.pivot_start, t);
        match self.jumps.first() {
            Some(j) if t > j.crouch_start => self.with_jumps(&neutral, t),
            _ => neutral,
        }
    }

    fn with_jumps(&self, neutral: &LocalPose, t: f64) -> LocalPose {
        let (mut c, mut a, mut lean) = (0.0, 0.0, 0.0);
        for j in &self.jumps {
            let (cj, aj) = j.profile(t);
            c += cj;
            a += aj;
            lean += j.lean_rad * cj / j.depth_m;
        }
        let u = a - c;
        let base = forward(&self.dims, neutral);
        let mut g = base.rot;
        let pelvis_tilt = axis_angle(self.left, 0.4 * lean);
        let trunk_tilt = axis_angle(self.left, lean);
        g[PELVIS] = pelvis_tilt * base.rot[PELVIS];
        for b in [CHEST, HEAD, R_UPPER_ARM, L_UPPER_ARM, R_FOREARM, L_FOREARM] {
            g[b] = trunk_tilt * base.rot[b];
        }
        let root = neutral.root + up() * u;
        let hips = [
            root + g[PELVIS] * self.dims.hips[0],
            root + g[PELVIS] * self.dims.hips[1],
        ];
        for (side, (thigh, shank, hip0, knee0, foot0)) in [
            (
                R_THIGH,
                R_SHANK,
                Joint::RightHip,
                Joint::RightKnee,
                Joint::RightFoot,
            ),
            (
                L_THIGH,
                L_SHANK,
                Joint::LeftHip,
                Joint::LeftKnee,
                Joint::LeftFoot,
            ),
        ]
        .into_iter()
        .enumerate()
        {
            let (h0, k0, f0) = (base.joint(hip0), base.joint(knee0), base.joint(foot0));
            let axis = (f0 - h0).normalize();
            let hint = (k0 - h0) - axis * axis.dot(&(k0 - h0));
            let hint = hint.try_normalize(1e-9).unwrap_or(self.forward);
            let ankle = f0 + up() * a;
            let knee = two_bone(
                hips[side],
                ankle,
                self.dims.length(thigh),
                self.dims.length(shank),
                hint,
            );
            let swing = |from: Vector3<f64>, to: Vector3<f64>| {
                UnitQuaternion::rotation_between(&from, &to)
                    .unwrap_or_else(UnitQuaternion::identity)
            };
            g[thigh] = swing(k0 - h0, knee - hips[side]) * base.rot[thigh];
            g[shank] = swing(f0 - k0, ankle - knee) * base.rot[shank];
        }
        LocalPose::from_globals(root, &g)
    }

    fn end_neutral(&self, t: f64) -> LocalPose {
        self.swayed(&self.neutral_end, self.sway.pivot_end, t)
    }

    /// The subject's pose at true time `t`.
    pub fn local_pose_at(&self, t: f64) -> LocalPose {
        let (m0, m1) = self.timeline.motion;
        if t <= m0 {
            return self.before_motion(t);
        }
        if t >= m1 {
            return self.end_neutral(t);
        }
        let m = self.motion.at(t - m0);
        if t < m0 + self.blend_in_s {
            let w = smoothstep5((t - m0) / self.blend_in_s);
            return self.before_motion(t).blend(&m, w);
        }
        if t > m1 - self.blend_out_s {
            let w = smoothstep5((t - (m1 - self.blend_out_s)) / self.blend_out_s);
            return m.blend(&self.end_neutral(t), w);
        }
        m
    }

    /// The subject's joints and segment frames at true time `t`, camera frame.
    pub fn body_at(&self, t: f64) -> BodyState {
        forward(&self.dims, &self.local_pose_at(t))
    }

    /// Sensor `i`'s position and orientation (sensor → camera) at true time
    /// `t`; `body` must be `body_at(t)` when given (saves recomputing it).
    pub fn sensor_pose(
        &self,
        i: usize,
        t: f64,
        body: Option<&BodyState>,
    ) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let s = &self.sensors[i];
        let plank = (s.plank_position, self.plank_to_kinect);
        if t <= s.pickup {
            return plank;
        }
        let own;
        let body = match body {
            Some(b) => b,
            None => {
                own = self.body_at(t);
                &own
            }
        };
        let (origin, q_seg) = body.segment(s.segment);
        let mounted = (origin + q_seg * s.position, q_seg * s.misalignment);
        if t < s.arrive {
            let w = smoothstep5((t - s.pickup) / (s.arrive - s.pickup));
            let arc = (std::f64::consts::PI * w).sin();
            let p = plank.0 + (mounted.0 - plank.0) * w + up() * (s.lift_m * arc);
            let q = slerp(&plank.1, &mounted.1, w) * axis_angle(s.twist_axis, s.twist_rad * arc);
            return (p, q);
        }
        if t < s.fixed {
            let u = (t - s.arrive) / (s.fixed - s.arrive);
            let wobble = s.wobble_rad * bump(u) * (std::f64::consts::TAU * 1.5 * u).sin();
            return (mounted.0, mounted.1 * axis_angle(s.wobble_axis, wobble));
        }
        mounted
    }

    /// The landing (touch-down) times of the jumps, true time, s.
    pub fn landings(&self) -> Vec<f64> {
        self.jumps.iter().map(Jump::landing).collect()
    }

    /// The take-off times of the jumps, true time, s.
    pub fn takeoffs(&self) -> Vec<f64> {
        self.jumps.iter().map(Jump::takeoff).collect()
    }
}

/// How much shorter (hip to ankle) the legs are with the knees at
/// `knee_deg` than in the neutral stand, m (mean of both legs).
fn leg_compression(dims: &Dims, neutral: &NeutralDraw, knee_deg: f64) -> f64 {
    let reach = |l1: f64, l2: f64, k: f64| {
        (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * k.to_radians().cos()).sqrt()
    };
    let (r1, r2) = (dims.length(R_THIGH), dims.length(R_SHANK));
    let (l1, l2) = (dims.length(L_THIGH), dims.length(L_SHANK));
    let right =
        reach(r1, r2, neutral.right_knee_deg) - reach(r1, r2, knee_deg.max(neutral.right_knee_deg));
    let left =
        reach(l1, l2, neutral.left_knee_deg) - reach(l1, l2, knee_deg.max(neutral.left_knee_deg));
    0.5 * (right + left)
}

fn forward_state(dims: &Dims, p: &LocalPose) -> BodyState {
    forward(dims, p)
}

/// The knee (elbow) of a two-bone chain from `hip` to `ankle`, bent toward
/// `hint` (perpendicular to the chain).
pub fn two_bone(
    hip: Vector3<f64>,
    ankle: Vector3<f64>,
    l1: f64,
    l2: f64,
    hint: Vector3<f64>,
) -> Vector3<f64> {
    let d = ankle - hip;
    let dist = d.norm().clamp(1e-9, (l1 + l2) * (1.0 - 1e-12));
    let e = d / d.norm().max(1e-12);
    let x = (l1 * l1 - l2 * l2 + dist * dist) / (2.0 * dist);
    let y = (l1 * l1 - x * x).max(0.0).sqrt();
    let n = (hint - e * e.dot(&hint))
        .try_normalize(1e-12)
        .unwrap_or_else(|| e.cross(&Vector3::x()).normalize());
    hip + e * x + n * y
}

/// The neutral stand facing `forward`, pelvis above `spot`, ankles on the
/// floor.
fn neutral_pose(
    dims: &Dims,
    draw: &NeutralDraw,
    forward_dir: Vector3<f64>,
    spot: Vector3<f64>,
    floor_y: f64,
) -> Result<LocalPose, SimError> {
    let deg = f64::to_radians;
    let (f, u) = (forward_dir, up());
    let l = u.cross(&f);
    let frame = |x: Vector3<f64>, z: Vector3<f64>| {
        frame_from_xz(x, z).ok_or_else(|| SimError::BadSettings("degenerate neutral pose".into()))
    };
    let mut g = [UnitQuaternion::identity(); BODIES];
    g[PELVIS] = frame(-u, -f)?;
    let tilt = axis_angle(f, deg(draw.trunk_roll_deg)) * axis_angle(l, deg(draw.trunk_pitch_deg));
    g[CHEST] = tilt * g[PELVIS];
    g[HEAD] = g[CHEST];
    for (side, lateral) in [(0usize, -l), (1, l)] {
        let medial = -lateral;
        let (hip_flex, hip_abd, knee, sh_flex, sh_abd, elbow, elbow_dir, carrying) = if side == 0 {
            (
                draw.right_hip_flexion_deg,
                draw.right_hip_abduction_deg,
                draw.right_knee_deg,
                draw.right_shoulder_flexion_deg,
                draw.right_shoulder_abduction_deg,
                draw.right_elbow_deg,
                draw.right_elbow_lateral_dir_deg,
                draw.right_elbow_carrying_deg,
            )
        } else {
            (
                draw.left_hip_flexion_deg,
                draw.left_hip_abduction_deg,
                draw.left_knee_deg,
                draw.left_shoulder_flexion_deg,
                draw.left_shoulder_abduction_deg,
                draw.left_elbow_deg,
                draw.left_elbow_lateral_dir_deg,
                draw.left_elbow_carrying_deg,
            )
        };
        let (thigh, shank, ua, fa) = if side == 0 {
            (R_THIGH, R_SHANK, R_UPPER_ARM, R_FOREARM)
        } else {
            (L_THIGH, L_SHANK, L_UPPER_ARM, L_FOREARM)
        };
        let d_th = (-u + f * deg(hip_flex).tan() + lateral * deg(hip_abd).tan()).normalize();
        g[thigh] = frame(d_th, medial)?;
        // Knee flexion: the shank turns backward about the body's left axis.
        let d_sh = axis_angle(l, deg(knee)) * d_th;
        g[shank] = frame(d_sh, medial)?;
        let d_ua = (-u + f * deg(sh_flex).tan() + lateral * deg(sh_abd).tan()).normalize();
        g[ua] = tilt * frame(d_ua, medial)?;
        let d_fa = match carrying {
            // Flexion about the upper arm's hinge (its medial axis: the
            // forearm turns forward), then the carrying angle out of that
            // plane, toward lateral: the two are separate quantities.
            Some(c) => {
                let hinge = (medial - d_ua * d_ua.dot(&medial)).normalize();
                let across = hinge.cross(&d_ua);
                let ahead = if across.dot(&f) < 0.0 {
                    -across
                } else {
                    across
                };
                let flexed = d_ua * deg(elbow).cos() + ahead * deg(elbow).sin();
                let outward = (lateral - flexed * flexed.dot(&lateral)).normalize();
                flexed * deg(c).cos() + outward * deg(c).sin()
            }
            None => {
                let bend = f * deg(elbow_dir).cos() + lateral * deg(elbow_dir).sin();
                let bend = (bend - d_ua * d_ua.dot(&bend)).normalize();
                d_ua * deg(elbow).cos() + bend * deg(elbow).sin()
            }
        };
        g[fa] = tilt * frame(d_fa, medial)?;
    }
    let at_origin = forward(dims, &LocalPose::from_globals(Vector3::zeros(), &g));
    let lowest = at_origin
        .joint(Joint::RightFoot)
        .y
        .min(at_origin.joint(Joint::LeftFoot).y);
    let root = Vector3::new(spot.x, floor_y + ANKLE_HEIGHT_M - lowest, spot.z);
    Ok(LocalPose::from_globals(root, &g))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jumps() -> Vec<Jump> {
        let mut out = Vec::new();
        for depth in [0.12, 0.18] {
            for flight in [0.33, 0.42] {
                for heel in [0.07, 0.1] {
                    for stiffness in [6.0, 8.0] {
                        for (cf, tau) in [(0.004, 0.008), (0.012, 0.012)] {
                            out.push(Jump {
                                crouch_start: 1.0,
                                crouch_s: 0.45,
                                pushoff_s: 0.28,
                                flight_s: flight,
                                depth_m: depth,
                                flight_compression_m: cf,
                                flight_knee_deg: 15.0,
                                heel_m: heel,
                                stiffness,
                                impact_rise_s: tau,
                                lean_rad: 0.3,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    #[test]
    fn jumps_keep_the_feet_above_the_floor_and_the_legs_compressed() {
        for j in jumps() {
            let mut t = 0.5;
            while t < j.landing() + 3.0 {
                let (c, a) = j.profile(t);
                assert!(c >= -1e-12, "{j:?} at {t}: c = {c}");
                assert!(a >= -1e-12, "{j:?} at {t}: a = {a}");
                t += 1e-4;
            }
        }
    }

    #[test]
    fn jumps_are_smooth_except_at_touch_down_and_free_fall_is_ballistic() {
        let acc =
            |f: &dyn Fn(f64) -> f64, t: f64, h: f64| (f(t + h) - 2.0 * f(t) + f(t - h)) / (h * h);
        for j in jumps() {
            let u = |t: f64| {
                let (c, a) = j.profile(t);
                a - c
            };
            let h = 1e-5;
            // Free fall between take-off and landing: the pelvis at -g.
            let mid = 0.5 * (j.takeoff() + j.landing());
            assert!((acc(&u, mid, 1e-3) + G).abs() < 1e-6);
            // At take-off and at touch-down the acceleration is continuous
            // (-g on both sides), then rises.
            for edge in [j.takeoff(), j.landing()] {
                let before = acc(&u, edge - 3.0 * h, h);
                let after = acc(&u, edge + 3.0 * h, h);
                assert!((before + G).abs() < 0.5, "{before}");
                assert!((after + G).abs() < 0.5, "{after}");
            }
            // The landing decelerates by several g within 20 ms.
            let peak = (1..200)
                .map(|k| acc(&u, j.landing() + k as f64 * 1e-4, 1e-4))
                .fold(f64::MIN, f64::max);
            assert!(peak > 1.0 * G && peak < 6.0 * G, "{peak}");
            // Back at the stand, still, after the recovery.
            let (c, a) = j.profile(j.landing() + 3.0);
            assert!(c.abs() < 1e-5 && a.abs() < 1e-9);
        }
    }

    #[test]
    fn clocks_invert() {
        let c = ClockModel {
            offset_s: 12.5,
            drift_ppm: -37.0,
        };
        for t in [0.0, 1.0, 3600.0] {
            assert!((c.true_of(c.own(t)) - t).abs() < 1e-9);
        }
        assert!((c.own(100.0) - 12.5 - 100.0 * (1.0 - 37e-6)).abs() < 1e-12);
    }
}
