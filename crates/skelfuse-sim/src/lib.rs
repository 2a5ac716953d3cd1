//! Simulation: sessions with a known truth made from real motion capture.
//!
//! A [`MotionClip`] (BVH or ASF/AMC, `formats`) drives a
//! rigid body model ([`body`], built from the clip by [`rig`]) through the
//! paper's protocol ([`scenario`]): nine sensors still on one plank, carried
//! to their segments, a still neutral stand facing the camera, five vertical
//! jumps with real landing impacts, the motion (looped with cross-fades to
//! any length, [`motion`]), a final stand. From the true motion come the
//! IMU streams ([`imu_model`]: exact physics, then sensor errors), the
//! Kinect stream ([`kinect_model`]) and the truth ([`truth`]), each device
//! on its own clock, with the numbers of a [`Preset`] ([`presets`], with
//! their sources).
//!
//! Everything is a function of true time and of per-stream random
//! generators seeded from [`SimSettings::seed`] ([`skelfuse_core::rng`]), so:
//! - a seed reproduces byte-identical output;
//! - every file is generated in one streaming pass with constant memory
//!   ([`write_session`]; an hour of session is fine), the files in parallel;
//! - [`simulate`] gives the same data in memory (for tests and short runs).
//!
//! The output folder follows ../shared/spec/session-format.md and is read
//! by [`skelfuse_io::session::read_session`]; the truth goes to `DIR.truth/`
//! beside it (see [`skelfuse_io::session::writer`]).
//!
//! ```no_run
//! use skelfuse_sim::{simulate, Preset, SimSettings};
//! let clip = skelfuse_io::mocap::bvh::read_bvh("131_01.bvh").unwrap();
//! let settings = SimSettings { preset: Preset::Realistic, seed: 7, ..SimSettings::default() };
//! let sim = simulate(&clip, &settings).unwrap();
//! assert_eq!(sim.session.imus.len(), 9);
//! ```

// Every public item says what it is (CI denies warnings).
#![warn(missing_docs)]

pub mod body;
pub mod imu_model;
pub mod kinect_model;
pub mod motion;
pub mod presets;
pub mod rig;
pub mod scenario;
pub mod signal;
pub mod truth;
pub mod truth_files;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::UnitQuaternion;
use rayon::prelude::*;
use serde_json::json;

use skelfuse_core::angles::FlexionAngles;
use skelfuse_core::skeleton::Segment;
use skelfuse_io::atomic::WriteError;
use skelfuse_io::session::writer;
use skelfuse_io::session::{
    CalibrationConfig, ImuConfig, ImuSeries, Interval, Manifest, ReferenceAngles, SensorConfig,
    SensorRecording, Session, StandPose, SyncConfig, SyncMethod, DEFAULT_ACC_RANGE_G,
    DEFAULT_GYR_RANGE_DPS,
};

use imu_model::{ImuErrors, ImuStats, ImuStream};
use kinect_model::{KinectPlan, KinectStats, KinectStream};
use scenario::Scenario;
use skelfuse_io::mocap::clip::MotionClip;
use truth::{wxyz, SensorTruth, Truth, TruthInfo, TruthRow, CLOCK_MODEL, SEGMENT_FRAMES};

/// The nine sensors: manifest name and segment, in [`Segment::ALL`] order.
/// `T` is the session clock.
pub const SENSORS: [(&str, Segment); 9] = [
    ("T", Segment::Torso),
    ("RA", Segment::RightUpperArm),
    ("LA", Segment::LeftUpperArm),
    ("RF", Segment::RightForearm),
    ("LF", Segment::LeftForearm),
    ("RT", Segment::RightThigh),
    ("LT", Segment::LeftThigh),
    ("RS", Segment::RightShank),
    ("LS", Segment::LeftShank),
];

/// Rate of the truth files and of reference.csv, Hz (session clock).
pub const TRUTH_RATE_HZ: f64 = 250.0;

/// The generator's name and version, written into truth.json.
pub const GENERATOR: &str = concat!("skelfuse sim ", env!("CARGO_PKG_VERSION"));

/// How far from ideal the sensors and the camera are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Preset {
    /// Ideal devices (no noise, bias, drop, misalignment, drift), own clock
    /// offsets.
    Clean,
    /// Shimmer-class IMUs and a Kinect v1, as in the paper.
    #[default]
    Realistic,
    /// Worse sensors, mounting and camera.
    Hard,
    /// Realistic devices streaming over a radio: every sensor loses its
    /// link for a while, once or more, during the motion.
    Wireless,
    /// Realistic devices on a varied population of subjects: stand angles,
    /// carrying angle and segment lengths drawn per seed.
    Varied,
}

impl Preset {
    /// All presets, in the order clean, realistic, hard, wireless, varied.
    pub const ALL: [Preset; 5] = [
        Preset::Clean,
        Preset::Realistic,
        Preset::Hard,
        Preset::Wireless,
        Preset::Varied,
    ];

    /// The preset's name on the command line: `clean`, `realistic`, `hard`,
    /// `wireless` or `varied`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Preset::Clean => "clean",
            Preset::Realistic => "realistic",
            Preset::Hard => "hard",
            Preset::Wireless => "wireless",
            Preset::Varied => "varied",
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Preset {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| {
                format!("'{s}' is not a preset (clean, realistic, hard, wireless, varied)")
            })
    }
}

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSettings {
    /// How far from ideal the devices are.
    pub preset: Preset,
    /// Seed of every random draw: the same seed, clip and settings give the
    /// same session.
    pub seed: u64,
    /// Length of the motion phase, s; `None`: the clip once if it lasts 20 s
    /// or more, else whole loops up to 20 s.
    pub duration_s: Option<f64>,
    /// Nominal IMU sample rate, Hz (each sensor's own clock).
    pub imu_rate_hz: f64,
    /// Nominal camera rate (the real frames vary about it).
    pub kinect_rate_hz: f64,
    /// The pose held in the stand: `Neutral` (relaxed), or `NPose` (knees
    /// and elbows held straight on purpose, drawn from the n-pose ranges of
    /// [`presets::SubjectParams`]).
    pub stand_pose: StandPose,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            preset: Preset::Realistic,
            seed: 0,
            duration_s: None,
            imu_rate_hz: 256.0,
            kinect_rate_hz: 30.0,
            stand_pose: StandPose::Neutral,
        }
    }
}

impl SimSettings {
    fn check(&self) -> Result<(), SimError> {
        if let Some(d) = self.duration_s {
            if !(d.is_finite() && (3.0..=86_400.0).contains(&d)) {
                return Err(SimError::BadSettings(format!(
                    "motion duration must be between 3 s and 24 h, got {d} s"
                )));
            }
        }
        if !(self.imu_rate_hz.is_finite() && (10.0..=2000.0).contains(&self.imu_rate_hz)) {
            return Err(SimError::BadSettings(format!(
                "IMU rate must be between 10 and 2000 Hz, got {}",
                self.imu_rate_hz
            )));
        }
        if !(self.kinect_rate_hz.is_finite() && (5.0..=120.0).contains(&self.kinect_rate_hz)) {
            return Err(SimError::BadSettings(format!(
                "Kinect rate must be between 5 and 120 Hz, got {}",
                self.kinect_rate_hz
            )));
        }
        Ok(())
    }
}

/// Why a simulation could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The clip has no joint the body model needs for `role` (say, the left
    /// knee).
    #[error(
        "{clip}: no joint for the {role} (tried: {tried}); the clip's joints are: {available}"
    )]
    MissingJoint {
        /// The clip's source file.
        clip: String,
        /// What the joint is needed for.
        role: String,
        /// The joint names looked for, comma-separated.
        tried: String,
        /// The clip's joint names, comma-separated.
        available: String,
    },
    /// The clip cannot drive the body model (too few frames, a zero-length
    /// bone, a degenerate frame, ...); `why` says which.
    #[error("{clip}: {why}")]
    BadClip {
        /// The motion clip's name.
        clip: String,
        /// What makes it unusable.
        why: String,
    },
    /// The clip's length unit looks wrong: the subject would be shorter than 1
    /// m or taller than 2.5 m.
    #[error("{clip}: the subject would be {stature_m:.2} m tall ({metres_per_unit} m per file unit): wrong length unit?")]
    Units {
        /// The clip's source file.
        clip: String,
        /// The stature the unit gives, m.
        stature_m: f64,
        /// Metres per file unit that was applied to the clip.
        metres_per_unit: f64,
    },
    /// The clip is shorter than [`MIN_CLIP_S`].
    #[error("{clip}: the clip lasts {clip_s:.2} s; at least {min_s} s are needed")]
    ClipTooShort {
        /// The clip's source file.
        clip: String,
        /// The clip's length, s.
        clip_s: f64,
        /// The shortest clip accepted, s.
        min_s: f64,
    },
    /// A setting is out of range (motion duration, IMU or camera rate).
    #[error("settings: {0}")]
    BadSettings(String),
    /// Writing the session or truth files failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// A simulated session and its truth, in memory.
#[derive(Debug, Clone)]
pub struct Simulated {
    /// As `read_session` would give it (unrounded values; `dir` empty).
    pub session: Session,
    /// What really happened, for judging the fusion.
    pub truth: Truth,
}

/// The clip turned into a scenario, ready to stream.
#[derive(Debug, Clone)]
pub struct Simulator {
    /// Everything drawn for the seed: timeline, body, sensor placements,
    /// clocks.
    pub scenario: Scenario,
    source: serde_json::Value,
    name: String,
}

/// Shortest clip, s.
pub const MIN_CLIP_S: f64 = 1.5;

impl Simulator {
    /// Turns `clip` into a scenario by `settings`; fails if the settings are
    /// out of range or the clip unusable.
    pub fn new(clip: &MotionClip, settings: &SimSettings) -> Result<Simulator, SimError> {
        settings.check()?;
        let rig = rig::rig_from_clip(clip)?;
        let clip_s = clip.duration_s();
        if clip_s < MIN_CLIP_S {
            return Err(SimError::ClipTooShort {
                clip: clip.source.clone(),
                clip_s,
                min_s: MIN_CLIP_S,
            });
        }
        let scenario = Scenario::new(&rig, settings)?;
        let mid_stand = 0.5 * (scenario.timeline.stand.0 + scenario.timeline.stand.1);
        let stand_body = scenario.body_at(mid_stand);
        let stature =
            stand_body.joint(skelfuse_core::skeleton::Joint::Head).y - scenario.floor_y + 0.1;
        let mapping: Vec<[String; 2]> = rig
            .mapping
            .iter()
            .map(|(a, b)| [a.clone(), b.clone()])
            .collect();
        let source = json!({
            "file": clip.source,
            "unit_note": clip.unit_note,
            "metres_per_unit": clip.metres_per_unit,
            "frame_time_s": clip.frame_time_s,
            "frames": clip.frames(),
            "clip_s": clip_s,
            "lowpass_hz": scenario.params.timeline.mocap_lowpass_hz,
            "joint_convention": match rig.convention {
                rig::Convention::BoneStart => "joints at the start of their bone (BVH)",
                rig::Convention::BoneEnd => "joints at the end of their bone (ASF)",
            },
            "joint_mapping": mapping,
            "stature_estimate_m": stature,
            "start_frame": 0,
        });
        let name = Path::new(&clip.source)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "simulated".into());
        Ok(Simulator {
            scenario,
            source,
            name,
        })
    }

    /// The name written into truth.json (the session folder's name).
    pub fn set_name(&mut self, name: &str) {
        self.name = name.to_string();
    }

    fn session_s(&self, true_s: f64) -> f64 {
        self.scenario.session_clock().own(true_s)
    }

    fn session_interval(&self, (a, b): (f64, f64)) -> Interval {
        let round = |x: f64| (x * 1e6).round() / 1e6;
        Interval {
            start_s: round(self.session_s(a)),
            end_s: round(self.session_s(b)),
        }
    }

    /// The manifest's intervals, true time: plank, stand, jump window.
    fn manifest_intervals(&self) -> [(f64, f64); 3] {
        let tl = &self.scenario.timeline;
        [
            (tl.plank.0 + 0.1, tl.plank.1 - 0.1),
            (tl.stand.0 + 0.2, tl.stand.1 - 0.1),
            tl.jumps,
        ]
    }

    /// The session's manifest (`session.toml`): sensors, calibration intervals
    /// and the sync window, session clock.
    pub fn manifest(&self) -> Manifest {
        let sensors: BTreeMap<String, SensorConfig> = SENSORS
            .iter()
            .map(|(name, segment)| {
                (
                    name.to_string(),
                    SensorConfig {
                        file: PathBuf::from(format!("imu/{name}.csv")),
                        segment: *segment,
                        acc_range_g: DEFAULT_ACC_RANGE_G,
                        gyr_range_dps: DEFAULT_GYR_RANGE_DPS,
                    },
                )
            })
            .collect();
        let [plank, stand, window] = self.manifest_intervals();
        Manifest {
            imu: ImuConfig {
                rate_hz: self.scenario.settings.imu_rate_hz,
                clock: SENSORS[0].0.to_string(),
                sensors,
            },
            calibration: CalibrationConfig {
                plank: Some(self.session_interval(plank)),
                plank_to_kinect: Some(self.scenario.plank_to_kinect),
                stand: Some(self.session_interval(stand)),
                stand_pose: Some(self.scenario.settings.stand_pose),
            },
            sync: SyncConfig {
                method: SyncMethod::Jumps,
                jumps: self.scenario.jumps.len(),
                windows: vec![self.session_interval(window)],
            },
        }
    }

    /// Comment lines for the top of session.toml.
    pub fn manifest_comments(&self) -> Vec<String> {
        vec![
            format!(
                "Simulated session ({GENERATOR}, preset {}, seed {}) from motion capture {}.",
                self.scenario.settings.preset, self.scenario.settings.seed, self.source["file"]
            ),
            "The truth is in the folder NAME.truth beside this one (never read by fuse).".into(),
        ]
    }

    /// Sensor `i`'s samples (in [`SENSORS`] order), on its own clock.
    pub fn imu_stream(&self, i: usize) -> ImuStream<'_> {
        ImuStream::new(&self.scenario, i)
    }

    /// The camera's frames, on its own clock.
    pub fn kinect_stream(&self) -> KinectStream<'_> {
        KinectStream::new(&self.scenario)
    }

    /// The truth grid: first index and count; row n is at `(k0 + n) / 250`
    /// s on the session clock, over the clock sensor's recording.
    fn truth_grid(&self) -> (i64, usize) {
        let s = &self.scenario.sensors[0];
        let a = (self.session_s(s.recording.0) * TRUTH_RATE_HZ).ceil() as i64;
        let b = (self.session_s(s.recording.1) * TRUTH_RATE_HZ).floor() as i64;
        (a, (b - a + 1).max(0) as usize)
    }

    /// Number of truth rows (at [`TRUTH_RATE_HZ`], over the clock sensor's
    /// recording).
    pub fn truth_len(&self) -> usize {
        self.truth_grid().1
    }

    /// Session time of truth row `n`, s.
    pub fn truth_time(&self, n: usize) -> f64 {
        (self.truth_grid().0 + n as i64) as f64 / TRUTH_RATE_HZ
    }

    /// The truth at session time `time_s`.
    pub fn truth_row(&self, time_s: f64) -> TruthRow {
        let t = self.scenario.session_clock().true_of(time_s);
        let body = self.scenario.body_at(t);
        let pose = body.pose();
        let orientations: [UnitQuaternion<f64>; 9] =
            std::array::from_fn(|i| self.scenario.sensor_pose(i, t, Some(&body)).1);
        TruthRow {
            time_s,
            pose,
            angles: FlexionAngles::from_pose(&pose),
            orientations,
        }
    }

    /// All truth rows, in order.
    pub fn truth_rows(&self) -> impl Iterator<Item = TruthRow> + '_ {
        (0..self.truth_len()).map(|n| self.truth_row(self.truth_time(n)))
    }

    /// Rows to generate in all, for a progress bar.
    pub fn work_units(&self) -> u64 {
        let imu: usize = (0..SENSORS.len())
            .map(|i| imu_model::sample_count(&self.scenario, i))
            .sum();
        let k = &self.scenario;
        let kinect =
            ((k.kinect_recording.1 - k.kinect_recording.0) * k.settings.kinect_rate_hz) as usize;
        // reference.csv, truth_skeleton.csv, truth_orientations.csv; the
        // truth's copy of reference.csv is a file copy.
        (imu + kinect + 3 * self.truth_len()) as u64
    }

    /// truth.json, from what the streams reported.
    pub fn truth_info(
        &self,
        imu: &[(ImuErrors, ImuStats)],
        kinect: (&KinectPlan, &KinectStats),
    ) -> TruthInfo {
        let sc = &self.scenario;
        let tl = &sc.timeline;
        let pair = |(a, b): (f64, f64)| [a, b];
        let phases: [(&str, (f64, f64)); 6] = [
            ("plank", tl.plank),
            ("mounting", tl.mounting),
            ("stand", tl.stand),
            ("jumps", tl.jumps),
            ("motion", tl.motion),
            ("end_stand", tl.end_stand),
        ];
        let phases_true_s = phases
            .iter()
            .map(|(n, p)| (n.to_string(), pair(*p)))
            .collect();
        let phases_session_s = phases
            .iter()
            .map(|(n, (a, b))| (n.to_string(), [self.session_s(*a), self.session_s(*b)]))
            .collect();
        let m = self.manifest();
        let iv = |i: Option<Interval>| i.map_or([f64::NAN; 2], |i| [i.start_s, i.end_s]);
        let manifest = [
            ("plank", iv(m.calibration.plank)),
            ("stand", iv(m.calibration.stand)),
            ("window", iv(m.sync.window())),
        ]
        .into_iter()
        .map(|(n, v)| (n.to_string(), v))
        .collect();
        let mut clocks: BTreeMap<String, truth::ClockModel> = sc
            .sensors
            .iter()
            .map(|s| (s.name.to_string(), s.clock))
            .collect();
        clocks.insert("kinect".into(), sc.kinect_clock);
        let angles = |t: f64| {
            let a = FlexionAngles::from_pose(&sc.body_at(t).pose());
            json!({
                "right_knee_flexion_deg": a.right_knee,
                "left_knee_flexion_deg": a.left_knee,
                "right_elbow_flexion_deg": a.right_elbow,
                "left_elbow_flexion_deg": a.left_elbow,
            })
        };
        // Flexion about each elbow's hinge (the forearm's z, the axis it
        // turns about in the motion), signed, apart from the carrying angle
        // that the included angle of reference.csv holds too.
        let hinge_flexion = |t: f64| {
            let b = sc.body_at(t);
            let signed = |ua: usize, fa: usize| {
                let axis = b.rot[fa] * nalgebra::Vector3::z();
                let across = |v: nalgebra::Vector3<f64>| v - axis * axis.dot(&v);
                let (u, l) = (
                    across(b.rot[ua] * nalgebra::Vector3::x()),
                    across(b.rot[fa] * nalgebra::Vector3::x()),
                );
                // Flexion brings the forearm ahead of the upper arm.
                let sign = u.cross(&sc.forward).dot(&axis).signum();
                (u.cross(&l).dot(&axis) * sign)
                    .atan2(u.dot(&l))
                    .to_degrees()
            };
            json!({
                "right_elbow_deg": signed(body::R_UPPER_ARM, body::R_FOREARM),
                "left_elbow_deg": signed(body::L_UPPER_ARM, body::L_FOREARM),
            })
        };
        let npose = sc.settings.stand_pose == StandPose::NPose;
        let mut stand_pose = json!({
            "mode": if npose { "n-pose" } else { "neutral" },
            "drawn_deg": sc.neutral,
            "blend_in_s": sc.blend_in_s,
            "blend_out_s": sc.blend_out_s,
            "reference_at_stand_deg": angles(0.5 * (tl.stand.0 + tl.stand.1)),
            "reference_at_end_stand_deg": angles(0.5 * (tl.end_stand.0 + tl.end_stand.1)),
            "manifest_key": if npose { "calibration.stand_pose = \"n-pose\"" } else { "calibration.stand_pose = \"neutral\"" },
        });
        // Only the drawn subjects have these, so the other presets' truth
        // files stay as they were.
        if sc.neutral.right_elbow_carrying_deg.is_some() {
            stand_pose["hinge_flexion_at_stand_deg"] =
                hinge_flexion(0.5 * (tl.stand.0 + tl.stand.1));
            stand_pose["subject"] = json!(sc.subject);
        }
        let jumps: Vec<serde_json::Value> = sc
            .jumps
            .iter()
            .map(|j| {
                let v0 = scenario::G * j.flight_s / 2.0;
                json!({
                    "crouch_start_true_s": j.crouch_start,
                    "takeoff_true_s": j.takeoff(),
                    "landing_true_s": j.landing(),
                    "flight_s": j.flight_s,
                    "takeoff_velocity_m_s": v0,
                    "rise_above_stand_m": j.heel_m + v0 * v0 / (2.0 * scenario::G),
                    "crouch_depth_m": j.depth_m,
                    "heel_raise_m": j.heel_m,
                    "landing_stiffness_rad_s": j.stiffness,
                    "trunk_lean_deg": j.lean_rad.to_degrees(),
                    "ankle_impact_m_s2": v0 * v0 / j.heel_m,
                })
            })
            .collect();
        let start_root = sc.body_at(tl.stand.0).root;
        let placement = json!({
            "subject_heading_deg": signal::heading_of(sc.forward).to_degrees(),
            "heading_jitter_deg": sc.heading_jitter_deg,
            "faces_camera_with": "the clip's mean heading (after the turntable)",
            "camera_height_m": sc.camera_height_m,
            "floor_y_m": sc.floor_y,
            "subject_position_m": [start_root.x, start_root.y, start_root.z],
        });
        let plank_positions_m = sc
            .sensors
            .iter()
            .map(|s| {
                let p = s.plank_position;
                (s.name.to_string(), [p.x, p.y, p.z])
            })
            .collect();
        let sensors = sc
            .sensors
            .iter()
            .zip(imu)
            .map(|(s, (errors, stats))| {
                let mounting = [
                    ("pickup", s.pickup),
                    ("arrive", s.arrive),
                    ("fixed", s.fixed),
                ]
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect();
                (
                    s.name.to_string(),
                    SensorTruth {
                        segment: s.segment.as_str().to_string(),
                        misalignment_wxyz: wxyz(&s.misalignment),
                        misalignment_deg: s.misalignment.angle().to_degrees(),
                        position_in_segment_m: [s.position.x, s.position.y, s.position.z],
                        recording_true_s: pair(s.recording),
                        mounting_true_s: mounting,
                        errors: serde_json::to_value(errors).unwrap_or_default(),
                        stream: serde_json::to_value(stats).unwrap_or_default(),
                    },
                )
            })
            .collect();
        let alpha = sc.params.kinect.smoothing_alpha;
        let kinect_json = json!({
            "recording_true_s": pair(sc.kinect_recording),
            "plan": kinect.0,
            "stats": kinect.1,
            "smoothing_lag_frames": alpha / (1.0 - alpha),
            "note": "positions are the true joints at the frame's capture instant, then the \
                     tracker model; timestamps carry the jitter; smoothing makes them lag",
        });
        let files = [
            ("reference", "reference.csv: the four flexion angles of the true skeleton, 250 Hz, session clock (a copy of the session's)"),
            ("truth_skeleton", "truth_skeleton.csv: the true 15 NiTE joints, m, camera frame, 250 Hz, session clock"),
            ("truth_orientations", "truth_orientations.csv: sensor -> camera quaternions (w, x, y, z) per sensor, 250 Hz, session clock"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        let to_session = |v: Vec<f64>| v.into_iter().map(|t| self.session_s(t)).collect();
        TruthInfo {
            generator: GENERATOR.to_string(),
            name: self.name.clone(),
            preset: sc.settings.preset.to_string(),
            seed: sc.settings.seed,
            source: self.source.clone(),
            clock_model: CLOCK_MODEL.to_string(),
            clocks,
            phases_true_s,
            phases_session_s,
            manifest,
            stand_pose,
            landings_true_s: sc.landings(),
            landings_session_s: to_session(sc.landings()),
            takeoffs_session_s: to_session(sc.takeoffs()),
            jumps: serde_json::Value::Array(jumps),
            motion: serde_json::to_value(sc.motion.report).unwrap_or_default(),
            placement,
            plank_to_kinect_wxyz: wxyz(&sc.plank_to_kinect),
            plank_positions_m,
            segment_frames: SEGMENT_FRAMES.to_string(),
            sensors,
            kinect: kinect_json,
            files,
            preset_parameters: serde_json::to_value(&sc.params).unwrap_or_default(),
        }
    }
}

/// Simulates a session in memory.
pub fn simulate(clip: &MotionClip, settings: &SimSettings) -> Result<Simulated, SimError> {
    let sim = Simulator::new(clip, settings)?;
    let ((imus, kinect), rows) = rayon::join(
        || {
            rayon::join(
                || {
                    (0..SENSORS.len())
                        .into_par_iter()
                        .map(|i| {
                            let mut stream = sim.imu_stream(i);
                            let samples: Vec<_> = stream.by_ref().collect();
                            (samples, stream.errors().clone(), stream.stats.clone())
                        })
                        .collect::<Vec<_>>()
                },
                || {
                    let mut stream = sim.kinect_stream();
                    let frames: Vec<_> = stream.by_ref().collect();
                    (frames, stream.plan().clone(), stream.stats.clone())
                },
            )
        },
        || {
            (0..sim.truth_len())
                .into_par_iter()
                .map(|n| sim.truth_row(sim.truth_time(n)))
                .collect::<Vec<_>>()
        },
    );
    let stats: Vec<(ImuErrors, ImuStats)> = imus
        .iter()
        .map(|(_, e, s)| (e.clone(), s.clone()))
        .collect();
    let info = sim.truth_info(&stats, (&kinect.1, &kinect.2));
    let manifest = sim.manifest();
    let recordings = imus
        .into_iter()
        .zip(SENSORS)
        .map(|((samples, _, _), (name, segment))| SensorRecording {
            name: name.to_string(),
            segment,
            series: ImuSeries {
                path: PathBuf::from(format!("imu/{name}.csv")),
                samples,
                mag: None,
            },
            // The device model saturates at its full scale: nothing lies past it.
            set_aside: Vec::new(),
        })
        .collect();
    let reference = truth::reference_series(&rows);
    let session = Session {
        dir: PathBuf::new(),
        manifest,
        imus: recordings,
        kinect: kinect.0,
        reference: Some(ReferenceAngles {
            path: PathBuf::from(skelfuse_io::session::REFERENCE_FILE),
            time_s: reference.time_s,
            columns: reference.columns,
        }),
    };
    Ok(Simulated {
        session,
        truth: Truth { info, rows },
    })
}

/// Counts rows for a progress callback, in batches.
struct Counted<'p, I> {
    inner: I,
    pending: u64,
    progress: &'p (dyn Fn(u64) + Sync),
}

impl<I: Iterator> Iterator for Counted<'_, I> {
    type Item = I::Item;

    fn next(&mut self) -> Option<I::Item> {
        let item = self.inner.next();
        self.pending += 1;
        if self.pending >= 2048 || item.is_none() {
            (self.progress)(self.pending);
            self.pending = 0;
        }
        item
    }
}

fn counted<I: Iterator>(inner: I, progress: &(dyn Fn(u64) + Sync)) -> Counted<'_, I> {
    Counted {
        inner,
        pending: 0,
        progress,
    }
}

enum Job {
    Manifest,
    Imu(usize),
    Kinect,
    Reference,
    Skeleton,
    Orientations,
}

enum JobOut {
    Nothing,
    Imu(usize, ImuErrors, ImuStats),
    Kinect(KinectPlan, KinectStats),
}

/// Simulates a session straight into `dir` (and `DIR.truth/`), streaming:
/// every file in one pass, the files in parallel, memory independent of
/// the length. `progress` receives row counts as they are written (their
/// sum reaches [`Simulator::work_units`] but for the camera frames the
/// Kinect model drops). Returns truth.json's content.
pub fn write_session(
    clip: &MotionClip,
    settings: &SimSettings,
    dir: &Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<TruthInfo, SimError> {
    write_simulator(Simulator::new(clip, settings)?, dir, progress)
}

/// [`write_session`] with a prepared simulator (e.g. to size a progress bar
/// with [`Simulator::work_units`] first).
pub fn write_simulator(
    mut sim: Simulator,
    dir: &Path,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<TruthInfo, SimError> {
    if let Some(name) = dir.file_name() {
        sim.set_name(&name.to_string_lossy());
    }
    let truth_dir = truth_files::truth_dir(dir);
    let manifest = sim.manifest();
    let mut jobs = vec![Job::Manifest, Job::Kinect];
    jobs.extend((0..SENSORS.len()).map(Job::Imu));
    jobs.extend([Job::Reference, Job::Skeleton, Job::Orientations]);
    let sim = &sim;
    let results: Vec<Result<JobOut, WriteError>> = jobs
        .into_par_iter()
        .map(|job| -> Result<JobOut, WriteError> {
            match job {
                Job::Manifest => {
                    writer::write_manifest(
                        &dir.join(skelfuse_io::session::MANIFEST_FILE),
                        &manifest,
                        &sim.manifest_comments(),
                    )?;
                    Ok(JobOut::Nothing)
                }
                Job::Imu(i) => {
                    let mut stream = sim.imu_stream(i);
                    let path = dir.join(&manifest.imu.sensors[SENSORS[i].0].file);
                    writer::write_imu_csv(&path, counted(stream.by_ref(), progress))?;
                    Ok(JobOut::Imu(
                        i,
                        stream.errors().clone(),
                        stream.stats.clone(),
                    ))
                }
                Job::Kinect => {
                    let mut stream = sim.kinect_stream();
                    writer::write_kinect_csv(
                        &dir.join(skelfuse_io::session::KINECT_FILE),
                        counted(stream.by_ref(), progress),
                    )?;
                    Ok(JobOut::Kinect(stream.plan().clone(), stream.stats.clone()))
                }
                Job::Reference => {
                    let path = dir.join(skelfuse_io::session::REFERENCE_FILE);
                    let rows = (0..sim.truth_len()).map(|n| {
                        let t = sim.truth_time(n);
                        let body = sim
                            .scenario
                            .body_at(sim.scenario.session_clock().true_of(t));
                        (t, FlexionAngles::from_pose(&body.pose()).values())
                    });
                    writer::write_reference_rows(&path, counted(rows, progress))?;
                    Ok(JobOut::Nothing)
                }
                Job::Skeleton => {
                    let rows = (0..sim.truth_len()).map(|n| {
                        let t = sim.truth_time(n);
                        let body = sim
                            .scenario
                            .body_at(sim.scenario.session_clock().true_of(t));
                        (t, body.pose())
                    });
                    truth_files::write_truth_skeleton(
                        &truth_dir.join(truth_files::TRUTH_SKELETON_FILE),
                        counted(rows, progress),
                    )?;
                    Ok(JobOut::Nothing)
                }
                Job::Orientations => {
                    let rows = sim.truth_rows().map(|r| (r.time_s, r.orientations));
                    truth_files::write_truth_orientations(
                        &truth_dir.join(truth_files::TRUTH_ORIENTATIONS_FILE),
                        &SENSORS.map(|s| s.0),
                        counted(rows, progress),
                    )?;
                    Ok(JobOut::Nothing)
                }
            }
        })
        .collect();
    let mut imu: Vec<Option<(ImuErrors, ImuStats)>> = vec![None; SENSORS.len()];
    let mut kinect = None;
    for r in results {
        match r? {
            JobOut::Nothing => {}
            JobOut::Imu(i, e, s) => imu[i] = Some((e, s)),
            JobOut::Kinect(p, s) => kinect = Some((p, s)),
        }
    }
    // The truth folder's reference.csv is the session's, byte for byte:
    // copied rather than computed from the body a second time.
    let reference = dir.join(skelfuse_io::session::REFERENCE_FILE);
    let copy = truth_dir.join(skelfuse_io::session::REFERENCE_FILE);
    skelfuse_io::atomic::write_atomically(&copy, |out| {
        std::io::copy(&mut std::fs::File::open(&reference)?, out).map(|_| ())
    })?;
    let imu: Vec<(ImuErrors, ImuStats)> = imu.into_iter().flatten().collect();
    let (plan, kstats) = kinect.expect("the Kinect job ran");
    let info = sim.truth_info(&imu, (&plan, &kstats));
    truth_files::write_truth_json(&truth_dir.join(truth_files::TRUTH_JSON_FILE), &info)?;
    Ok(info)
}
