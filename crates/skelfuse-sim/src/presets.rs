//! The numbers of the simulation, per preset. Ranges `[lo, hi]` are drawn
//! uniformly once per seed (per sensor or per joint where it says so).
//!
//! # Sources
//!
//! Inertial sensors (Shimmer3-class MEMS units as in the paper, 256 Hz):
//! - Gyroscope InvenSense MPU-9150 (Shimmer3 IMU): rate noise spectral
//!   density 0.005 °/s/√Hz, full scale ±2000 °/s (FS_SEL = 3), 16-bit output,
//!   initial zero-rate offset ±20 °/s before calibration, sensitivity
//!   tolerance ±3 % (MPU-9150 product specification rev. 4.3, table 6.1).
//!   Over the ~100 Hz bandwidth of a 256 Hz stream that is ≈ 0.05–0.1 °/s;
//!   the BROAD trials' rest phases (../shared/data/broad, first 30 s, a
//!   comparable MEMS IMU) measure 0.085–0.108 °/s rms per axis and residual
//!   offsets of 0.1–0.25 °/s after the maker's calibration.
//! - Accelerometer: Shimmer3's wide-range STMicro LSM303DLHC, ±16 g full
//!   scale (the range the protocol's landings need), 16-bit output,
//!   zero-g offset ±60 mg uncalibrated (LSM303DLHC datasheet DocID018771,
//!   table 3). BROAD rest phases: 0.042 / 0.046 / 0.069 m/s² rms on x / y /
//!   z (z noisier, as in most MEMS accelerometers).
//! - Calibrated residuals (Ferraris et al., "Procedure for effortless
//!   in-field calibration of three-axis rate gyros and accelerometers",
//!   Sensors and Materials 7(5), 1995; Shimmer's own calibration tool):
//!   scale errors ~0.5 %, gyro offset ≲ 0.5 °/s, accelerometer offset ~0.05
//!   m/s². Bias instability / random walk of this class: ~0.002 °/s/√s and
//!   ~5e-4 m/s²/√s (Allan-variance figures of the MPU-9150 family, e.g.
//!   Woodman, "An introduction to inertial navigation", Cambridge
//!   UCAM-CL-TR-696, 2007, for the method).
//! - Clocks: crystal oscillators of ±20 ppm tolerance plus temperature
//!   drift give tens of ppm between independent units; loggers started by
//!   hand differ by tens of seconds.
//! - Drop-outs: the paper's sensors log on board; the stored streams still
//!   miss single samples now and then (0.1–0.5 %), never bursts.
//!
//! Depth camera (Kinect v1 with OpenNI2/NiTE2):
//! - Frame rate "low and varying (25–35 Hz)" (the paper, after Clark et
//!   al., Gait & Posture 36(3), 2012): 30 Hz nominal, timestamp jitter of a
//!   few ms, 2–5 % dropped frames, stretches of 15–20 Hz under load.
//! - Depth noise grows with the square of the distance (Khoshelham &
//!   Oude Elberink, "Accuracy and resolution of Kinect depth data", Sensors
//!   12(2), 2012) and is larger along the viewing ray than across it.
//! - Joint positions: errors of 1–5 cm, largest at hands and feet, joint
//!   centres biased by a few cm against optical markers, bone lengths that
//!   vary from frame to frame by several % (Obdržálek et al., EMBC 2012;
//!   Clark et al. 2012; Xu & McGorry, J. Biomech. 48(10), 2015), correlated
//!   over ~0.1–0.3 s because the tracker fits a body model per frame and
//!   smooths it. Occluded joints are "inferred" (NiTE confidence 0.5) with
//!   larger errors; a lost user has confidence 0. Near full extension the
//!   knee may bend the wrong way (the paper, section 3.2: the Kinect "allows
//!   the knee joint to bend in any direction").

use serde::Serialize;

use super::Preset;

/// Seconds, metres and degrees as the names say.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Params {
    /// The preset's name: `realistic`, `clean`, `hard`, `wireless` or
    /// `varied`.
    pub name: &'static str,
    /// The protocol's timing and the subject's placement before the camera.
    pub timeline: TimelineParams,
    /// The neutral stand's joint angles.
    pub neutral_stand: NeutralParams,
    /// The synchronisation jumps.
    pub jumps: JumpParams,
    /// Where the sensors sit and how they are strapped on.
    pub mounting: MountingParams,
    /// The inertial sensors' errors and clocks.
    pub imu: ImuParams,
    /// A varied population of subjects (stand angles apart from the carrying
    /// angle, segment lengths), drawn from its own random stream; `None`:
    /// the clip's own subject and the `neutral_stand` draws.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subjects: Option<SubjectParams>,
    /// The camera's errors, frame timing and clock.
    pub kinect: KinectParams,
}

/// The protocol's timing and the placement of the subject and camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineParams {
    /// The sensors start logging this long after true time 0.
    pub record_lead_s: [f64; 2],
    /// ... and stop this long after the final stand.
    pub record_tail_s: [f64; 2],
    /// How long the sensors lie still on the plank before the first pick-up, s.
    pub plank_s: [f64; 2],
    /// Between two sensors' pick-ups.
    pub pickup_gap_s: [f64; 2],
    /// Duration of the neutral stand, s.
    pub stand_s: [f64; 2],
    /// Duration of the final stand after the motion, s.
    pub end_stand_s: [f64; 2],
    /// Motion length when none is asked for (whole loops of the clip).
    pub motion_default_s: f64,
    /// Cross-fade between two loops of the clip.
    pub loop_crossfade_s: f64,
    /// Blend from the stand into the motion and back.
    pub blend_s: [f64; 2],
    /// Pause between the jumps and the motion.
    pub after_jumps_s: f64,
    /// Amplitude of the quiet-stance sway, a tilt about the ankles
    /// (Prieto et al., IEEE TBME 43(9), 1996: ~5 mm rms of the centre of
    /// pressure).
    pub sway_deg: f64,
    /// Cut-off (-3 dB) of the zero-phase Gaussian low-pass applied to the
    /// motion clip, Hz.
    pub mocap_lowpass_hz: f64,
    /// The subject's heading at the stand is turned by up to ± this from facing
    /// the camera, degrees.
    pub heading_jitter_deg: f64,
    /// Subject distance from the camera, along its axis.
    pub distance_m: [f64; 2],
    /// Subject offset sideways from the camera axis (camera x), m.
    pub lateral_m: [f64; 2],
    /// Height of the camera above the floor, m.
    pub camera_height_m: [f64; 2],
    /// Gaussian sigma of the "treadmill" (removal of the slow horizontal
    /// travel of the looped motion) and of the "turntable" (its slow
    /// heading change), seconds.
    pub treadmill_sigma_s: f64,
    /// Gaussian sigma of the "turntable", s (see `treadmill_sigma_s`).
    pub turntable_sigma_s: f64,
}

/// The neutral stand, drawn once per seed (per side where a side applies);
/// degrees.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NeutralParams {
    /// Knee flexion, degrees (0: straight).
    pub knee_deg: [f64; 2],
    /// Elbow flexion, degrees (0: straight).
    pub elbow_deg: [f64; 2],
    /// Direction of the elbow's bend from straight forward toward lateral
    /// (the carrying angle).
    pub elbow_lateral_dir_deg: [f64; 2],
    /// Standard deviation of the hip flexion, degrees (normal, limited to ±2
    /// SD).
    pub hip_flexion_sd_deg: f64,
    /// Hip abduction, degrees.
    pub hip_abduction_deg: [f64; 2],
    /// Standard deviation of the shoulder flexion, degrees (normal, limited to
    /// ±2 SD).
    pub shoulder_flexion_sd_deg: f64,
    /// Shoulder abduction, degrees.
    pub shoulder_abduction_deg: [f64; 2],
    /// Standard deviation of the trunk's forward tilt, degrees (normal, limited
    /// to ±2 SD).
    pub trunk_pitch_sd_deg: f64,
    /// Standard deviation of the trunk's sideways tilt, degrees (normal,
    /// limited to ±2 SD).
    pub trunk_roll_sd_deg: f64,
}

/// How subjects differ, drawn once per seed from the `subject` random
/// stream (so a preset without it keeps its draws); degrees and ratios.
///
/// # Sources
///
/// - Carrying angle (the forearm's valgus from the upper arm in the frontal
///   plane, elbow extended): 5–15° between adults (MedlinePlus / A.D.A.M.
///   Medical Encyclopedia, "Carrying angle", article 002316; Zampagni et al.,
///   J. Shoulder Elbow Surg. 17(1), 2008; the session format's n-pose note).
///   It is out of the hinge plane, so it is not flexion.
/// - Knee at a relaxed stand: near straight, from slight flexion to a few
///   degrees of hyperextension; a standing hyperextension beyond 5° is what
///   studies of genu recurvatum call the condition (e.g. J. Sport Rehabil.
///   9(1):15, 2000, groups by standing knee-extension angle).
/// - Elbow flexion about its hinge at a relaxed stand, arms hanging: a few
///   degrees up to about 15° (the flexors' resting tone). No population
///   measurement was found; the range brackets the other presets' stand
///   and the straight elbow.
/// - Held straight on purpose (`stand_pose = "n-pose"`): the joint at its
///   extension end range, 0 to a few degrees beyond straight in lax joints.
/// - Segment lengths: in proportion to stature (Drillis, Contini &
///   Bluestein, Artificial Limbs 8(1), 1964; Winter, "Biomechanics and Motor
///   Control of Human Movement", table 4.1), scaled as a whole (stature)
///   and per segment (proportions differ between people by a few percent),
///   both sides alike.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SubjectParams {
    /// Knee flexion at a relaxed stand, degrees (negative: hyperextended).
    pub knee_flexion_deg: [f64; 2],
    /// Elbow flexion about its hinge at a relaxed stand, degrees.
    pub elbow_flexion_deg: [f64; 2],
    /// Knee flexion held straight on purpose (n-pose), degrees.
    pub npose_knee_flexion_deg: [f64; 2],
    /// Elbow flexion held straight on purpose (n-pose), degrees.
    pub npose_elbow_flexion_deg: [f64; 2],
    /// Carrying angle, degrees, per side.
    pub carrying_angle_deg: [f64; 2],
    /// Every length times this (the subject's stature against the clip's).
    pub stature_scale: [f64; 2],
    /// Each limb segment's length further times this (both sides alike).
    pub segment_scale: [f64; 2],
}

/// The varied subjects of the `varied` preset, and the n-pose of any preset.
pub fn varied_subjects() -> SubjectParams {
    SubjectParams {
        knee_flexion_deg: [-5.0, 6.0],
        elbow_flexion_deg: [0.0, 15.0],
        npose_knee_flexion_deg: [-5.0, 1.0],
        npose_elbow_flexion_deg: [-5.0, 2.0],
        carrying_angle_deg: [5.0, 15.0],
        stature_scale: [0.94, 1.06],
        segment_scale: [0.96, 1.04],
    }
}

/// The jumps after the stand that synchronise the sensors with the camera.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JumpParams {
    /// Number of jumps.
    pub count: usize,
    /// First crouch after the stand.
    pub lead_s: f64,
    /// Leg compression (hip to ankle shortening) at the deepest crouch, m.
    pub crouch_depth_m: [f64; 2],
    /// Duration of the crouch, s.
    pub crouch_s: [f64; 2],
    /// Duration of the push-off, deepest crouch to take-off, s.
    pub pushoff_s: [f64; 2],
    /// Time in the air, take-off to touch-down, s.
    pub flight_s: [f64; 2],
    /// Heel raise at take-off and touch-down (the ankle's height then).
    pub heel_raise_m: [f64; 2],
    /// Knee flexion held through the (rigid) flight: people land on bent
    /// knees (~10-20°, e.g. Yeow et al., J. Biomech. 42(12), 2009).
    pub flight_knee_deg: [f64; 2],
    /// Natural frequency of the (critically damped) landing, rad/s.
    pub landing_stiffness_rad_s: [f64; 2],
    /// Time constant tau of the contact force's rise at touch-down (the
    /// deceleration is reached after 0.6 tau, its peak near 1.6 tau): the
    /// heel pad and the shoe make the impact rise in 5-10 ms (Whittle,
    /// "Generation and attenuation of transient impulsive forces beneath the
    /// foot", Gait & Posture 10(3), 1999).
    pub impact_rise_s: [f64; 2],
    /// From touch-down to the next crouch.
    pub recovery_s: [f64; 2],
    /// Forward trunk lean at the deepest crouch.
    pub trunk_lean_deg: [f64; 2],
}

/// Where each sensor sits on its segment and how it is carried there from the
/// plank and strapped on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MountingParams {
    /// Angle between the sensor frame and its segment frame, about a random
    /// axis, degrees.
    pub misalignment_deg: [f64; 2],
    /// Sensor centre from the bone axis.
    pub offset_from_bone_m: [f64; 2],
    /// Position along the bone, fraction of its length from the proximal
    /// joint: upper arm, forearm, thigh, shank.
    pub along_upper_arm: [f64; 2],
    /// Forearm sensor position along the bone, fraction of its length from the
    /// elbow.
    pub along_forearm: [f64; 2],
    /// Thigh sensor position along the bone, fraction of its length from the
    /// hip.
    pub along_thigh: [f64; 2],
    /// Shank sensor position along the bone, fraction of its length from the
    /// knee.
    pub along_shank: [f64; 2],
    /// Torso sensor: in front of the spine by this, on the chest, and this
    /// far above the torso joint.
    pub torso_depth_m: [f64; 2],
    /// Torso sensor height above the torso joint, m (see `torso_depth_m`).
    pub torso_above_m: [f64; 2],
    /// Time to carry a sensor from the plank to its segment, s.
    pub transport_s: [f64; 2],
    /// Time to tighten the strap once the sensor is in place, s (it wobbles
    /// meanwhile).
    pub strap_s: [f64; 2],
    /// Peak wobble of the sensor while the strap is tightened, degrees.
    pub strap_wobble_deg: f64,
    /// Peak height of the carrying arc above the straight path, m.
    pub lift_m: [f64; 2],
    /// Peak twist of the sensor while it is carried, degrees.
    pub path_twist_deg: [f64; 2],
    /// The plank's table is tilted from level by up to this, about a random
    /// horizontal axis, degrees.
    pub table_tilt_deg: f64,
}

/// The inertial sensors: errors, clocks and lost samples; drawn per sensor.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImuParams {
    /// The sensor clock's reading at true time 0, s.
    pub start_offset_s: [f64; 2],
    /// Magnitude of the sensor clock's rate error, ppm (the sign is drawn too).
    pub drift_ppm: [f64; 2],
    /// White noise, rad/s and m/s² per axis (x, y, z).
    pub gyro_noise_rad_s: [f64; 3],
    /// Accelerometer white noise per axis (x, y, z), m/s² (see
    /// `gyro_noise_rad_s`).
    pub acc_noise_m_s2: [f64; 3],
    /// Initial biases: each axis uniform in ±this.
    pub gyro_bias_rad_s: f64,
    /// Accelerometer initial bias: each axis uniform in ±this, m/s².
    pub acc_bias_m_s2: f64,
    /// Bias random walk, per √s.
    pub gyro_bias_rw_rad_s_sqrt_s: f64,
    /// Accelerometer bias random walk, m/s² per √s.
    pub acc_bias_rw_m_s2_sqrt_s: f64,
    /// Scale error per axis: uniform in ±this.
    pub scale_error: f64,
    /// 16-bit output: the step of one count, or 0 for none.
    pub gyro_lsb_rad_s: f64,
    /// Accelerometer output step of one count, m/s², or 0 for none.
    pub acc_lsb_m_s2: f64,
    /// Full scale, or infinity for none.
    pub gyro_range_rad_s: f64,
    /// Accelerometer full scale, m/s², or infinity for none; beyond it the
    /// output saturates.
    pub acc_range_m_s2: f64,
    /// Share of single samples lost (never two in a row, never the first or
    /// last).
    pub drop_fraction: [f64; 2],
    /// Radio drop-outs of a streaming sensor: per sensor this many (drawn
    /// in the range) stretches of `dropout_s` without a sample, inside the
    /// motion.
    pub dropouts: [usize; 2],
    /// Length of each radio drop-out, s.
    pub dropout_s: [f64; 2],
    /// Model the sensors' anti-aliasing: each output is the mean of the
    /// true signal over one sample period around its time (gyro: the mean
    /// rate; accelerometer: a triangular kernel of ±1/2 period), as the
    /// digital low-pass filters of MEMS sensors do (MPU-9150 DLPF 98 Hz at
    /// this rate). Off: the instantaneous values (exact physics).
    pub anti_aliasing: bool,
}

/// The depth camera: clock, frame timing, joint errors and tracking failures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KinectParams {
    /// The camera clock's reading at true time 0, s.
    pub start_offset_s: [f64; 2],
    /// Magnitude of the camera clock's rate error, ppm (the sign is drawn too).
    pub drift_ppm: [f64; 2],
    /// The camera starts this long before the stand.
    pub lead_before_stand_s: [f64; 2],
    /// Standard deviation of the frame timestamps' jitter, s (limited to ±0.3
    /// frame periods).
    pub timestamp_jitter_s: f64,
    /// Share of frames dropped (never the first).
    pub drop_fraction: [f64; 2],
    /// Share of drops followed by a second dropped frame.
    pub double_drop_share: f64,
    /// Number of stretches at a lower frame rate, outside the stand and the
    /// jumps.
    pub slow_stretches: [usize; 2],
    /// Length of each slow stretch, s.
    pub slow_stretch_s: [f64; 2],
    /// Frame period within a slow stretch, s.
    pub slow_frame_s: [f64; 2],
    /// Joint noise at 2.5 m across the viewing ray: trunk joints (head,
    /// neck, torso, shoulders, hips), elbows and knees, hands and feet.
    pub sigma_trunk_m: [f64; 2],
    /// Joint noise of elbows and knees at 2.5 m, m (see `sigma_trunk_m`).
    pub sigma_mid_m: [f64; 2],
    /// Joint noise of hands and feet at 2.5 m, m (see `sigma_trunk_m`).
    pub sigma_distal_m: [f64; 2],
    /// Along the viewing ray the noise is this much larger.
    pub depth_noise_factor: f64,
    /// Correlation time of the joint noise, s.
    pub noise_corr_s: [f64; 2],
    /// Share of the noise variance that is white (frame to frame).
    pub white_share: f64,
    /// Per joint, a bias of this size in its segment's frame.
    pub static_bias_m: [f64; 2],
    /// Frame-to-frame variation of the limb bone lengths, relative standard
    /// deviation.
    pub bone_length_cv: [f64; 2],
    /// Correlation time of the bone-length variation, s.
    pub bone_corr_s: f64,
    /// Probability per frame that an outlier starts on one joint (hands and
    /// feet most often).
    pub outlier_fraction: [f64; 2],
    /// Size of an outlier's displacement, m.
    pub outlier_m: [f64; 2],
    /// How many frames an outlier lasts.
    pub outlier_frames: [usize; 2],
    /// Size of the knee's wrong-way bend near full extension, degrees, drawn
    /// per knee (0: none).
    pub knee_wrong_bend_deg: [f64; 2],
    /// The wrong-way bend appears below this knee flexion, degrees, growing
    /// toward full extension.
    pub knee_wrong_bend_below_deg: f64,
    /// Direction of the wrong-way bend, from backward toward lateral, degrees.
    pub knee_wrong_bend_dir_deg: f64,
    /// Model occlusion: occluded joints get confidence 0.5, noise times
    /// `occluded_sigma_factor` and a wandering offset of `occluded_drift_m`.
    pub occlusion: bool,
    /// Occluded joints' noise is multiplied by this.
    pub occluded_sigma_factor: f64,
    /// Size of an occluded joint's wandering offset, m.
    pub occluded_drift_m: f64,
    /// How many times the camera loses the subject during the motion (all
    /// joints confidence 0).
    pub tracking_losses: usize,
    /// Length of each tracking loss, s.
    pub tracking_loss_s: [f64; 2],
    /// After a tracking loss, for this long the joints have confidence 0.5 and
    /// doubled noise, s.
    pub reacquire_s: f64,
    /// NiTE-style exponential smoothing of positions (0: none).
    pub smoothing_alpha: f64,
    /// Horizontal and vertical field of view.
    pub fov_deg: [f64; 2],
}

const G: f64 = skelfuse_core::sync::STANDARD_GRAVITY;

impl Params {
    /// The numbers of `preset`.
    pub fn for_preset(preset: Preset) -> Params {
        match preset {
            Preset::Realistic => realistic(),
            Preset::Clean => clean(),
            Preset::Hard => hard(),
            Preset::Wireless => wireless(),
            Preset::Varied => varied(),
        }
    }
}

fn realistic() -> Params {
    let deg = f64::to_radians;
    Params {
        name: "realistic",
        timeline: TimelineParams {
            record_lead_s: [0.05, 0.35],
            record_tail_s: [0.0, 0.3],
            plank_s: [3.8, 4.4],
            pickup_gap_s: [0.9, 1.3],
            stand_s: [2.8, 3.4],
            end_stand_s: [1.8, 2.4],
            motion_default_s: 20.0,
            loop_crossfade_s: 0.5,
            blend_s: [1.0, 1.5],
            after_jumps_s: 0.5,
            sway_deg: 0.08,
            mocap_lowpass_hz: 8.0,
            heading_jitter_deg: 10.0,
            distance_m: [2.35, 2.65],
            lateral_m: [-0.15, 0.15],
            camera_height_m: [0.8, 0.95],
            treadmill_sigma_s: 0.8,
            turntable_sigma_s: 2.0,
        },
        neutral_stand: NeutralParams {
            knee_deg: [1.5, 5.0],
            elbow_deg: [5.0, 15.0],
            elbow_lateral_dir_deg: [10.0, 45.0],
            hip_flexion_sd_deg: 2.0,
            hip_abduction_deg: [0.0, 3.0],
            shoulder_flexion_sd_deg: 3.0,
            shoulder_abduction_deg: [3.0, 8.0],
            trunk_pitch_sd_deg: 1.5,
            trunk_roll_sd_deg: 1.0,
        },
        jumps: JumpParams {
            count: 5,
            lead_s: 0.4,
            crouch_depth_m: [0.12, 0.18],
            crouch_s: [0.4, 0.55],
            pushoff_s: [0.25, 0.32],
            flight_s: [0.33, 0.42],
            heel_raise_m: [0.07, 0.10],
            flight_knee_deg: [10.0, 18.0],
            landing_stiffness_rad_s: [6.0, 8.0],
            impact_rise_s: [0.008, 0.012],
            recovery_s: [1.5, 1.9],
            trunk_lean_deg: [10.0, 20.0],
        },
        mounting: MountingParams {
            misalignment_deg: [3.0, 10.0],
            offset_from_bone_m: [0.04, 0.06],
            along_upper_arm: [0.45, 0.6],
            along_forearm: [0.6, 0.75],
            along_thigh: [0.45, 0.6],
            along_shank: [0.4, 0.55],
            torso_depth_m: [0.09, 0.12],
            torso_above_m: [0.0, 0.06],
            transport_s: [1.4, 2.4],
            strap_s: [0.6, 1.4],
            strap_wobble_deg: 8.0,
            lift_m: [0.1, 0.3],
            path_twist_deg: [20.0, 70.0],
            table_tilt_deg: 0.8,
        },
        imu: ImuParams {
            start_offset_s: [2.0, 45.0],
            drift_ppm: [10.0, 60.0],
            gyro_noise_rad_s: [deg(0.1); 3],
            acc_noise_m_s2: [0.045, 0.045, 0.065],
            gyro_bias_rad_s: deg(0.5),
            acc_bias_m_s2: 0.05,
            gyro_bias_rw_rad_s_sqrt_s: deg(0.002),
            acc_bias_rw_m_s2_sqrt_s: 5e-4,
            scale_error: 0.005,
            gyro_lsb_rad_s: deg(4000.0 / 65536.0),
            acc_lsb_m_s2: 32.0 * G / 65536.0,
            gyro_range_rad_s: deg(2000.0),
            acc_range_m_s2: 16.0 * G,
            drop_fraction: [0.001, 0.005],
            dropouts: [0, 0],
            dropout_s: [0.0, 0.0],
            anti_aliasing: true,
        },
        kinect: KinectParams {
            start_offset_s: [5.0, 80.0],
            drift_ppm: [5.0, 40.0],
            lead_before_stand_s: [3.0, 6.0],
            timestamp_jitter_s: 0.0025,
            drop_fraction: [0.02, 0.05],
            double_drop_share: 0.3,
            slow_stretches: [1, 3],
            slow_stretch_s: [1.0, 3.0],
            slow_frame_s: [0.05, 0.067],
            sigma_trunk_m: [0.005, 0.01],
            sigma_mid_m: [0.015, 0.025],
            sigma_distal_m: [0.025, 0.045],
            depth_noise_factor: 1.4,
            noise_corr_s: [0.1, 0.3],
            white_share: 0.35,
            static_bias_m: [0.01, 0.04],
            bone_length_cv: [0.02, 0.05],
            bone_corr_s: 0.5,
            outlier_fraction: [0.02, 0.05],
            outlier_m: [0.05, 0.2],
            outlier_frames: [1, 3],
            knee_wrong_bend_deg: [5.0, 15.0],
            knee_wrong_bend_below_deg: 25.0,
            knee_wrong_bend_dir_deg: 50.0,
            occlusion: true,
            occluded_sigma_factor: 2.5,
            occluded_drift_m: 0.04,
            tracking_losses: 1,
            tracking_loss_s: [1.0, 2.0],
            reacquire_s: 0.6,
            smoothing_alpha: 0.5,
            fov_deg: [57.0, 43.0],
        },
        subjects: None,
    }
}

/// Ideal sensors and camera on the same protocol: no noise, bias, scale
/// error, quantisation, saturation or drop; exact mounting; no sway. The
/// clocks keep their offsets (so synchronisation is exercised) but do not
/// drift. The Kinect reports the true joints at a steady 30 Hz.
fn clean() -> Params {
    let mut p = realistic();
    p.name = "clean";
    p.timeline.sway_deg = 0.0;
    p.mounting.misalignment_deg = [0.0, 0.0];
    p.mounting.strap_wobble_deg = 0.0;
    p.mounting.table_tilt_deg = 0.0;
    p.imu = ImuParams {
        drift_ppm: [0.0, 0.0],
        gyro_noise_rad_s: [0.0; 3],
        acc_noise_m_s2: [0.0; 3],
        gyro_bias_rad_s: 0.0,
        acc_bias_m_s2: 0.0,
        gyro_bias_rw_rad_s_sqrt_s: 0.0,
        acc_bias_rw_m_s2_sqrt_s: 0.0,
        scale_error: 0.0,
        gyro_lsb_rad_s: 0.0,
        acc_lsb_m_s2: 0.0,
        gyro_range_rad_s: f64::INFINITY,
        acc_range_m_s2: f64::INFINITY,
        drop_fraction: [0.0, 0.0],
        anti_aliasing: false,
        ..p.imu
    };
    p.kinect = KinectParams {
        drift_ppm: [0.0, 0.0],
        timestamp_jitter_s: 0.0,
        drop_fraction: [0.0, 0.0],
        slow_stretches: [0, 0],
        sigma_trunk_m: [0.0, 0.0],
        sigma_mid_m: [0.0, 0.0],
        sigma_distal_m: [0.0, 0.0],
        static_bias_m: [0.0, 0.0],
        bone_length_cv: [0.0, 0.0],
        outlier_fraction: [0.0, 0.0],
        knee_wrong_bend_deg: [0.0, 0.0],
        occlusion: false,
        tracking_losses: 0,
        smoothing_alpha: 0.0,
        ..p.kinect
    };
    p
}

/// Worse everything: larger misalignment, noisier and more biased sensors
/// (consumer-grade IMUs, uncalibrated scale), faster-drifting clocks, a
/// camera further from ideal (more noise, bias, outliers, two tracking
/// losses, stronger smoothing lag).
fn hard() -> Params {
    let deg = f64::to_radians;
    let mut p = realistic();
    p.name = "hard";
    p.timeline.sway_deg = 0.15;
    p.timeline.heading_jitter_deg = 20.0;
    p.mounting.misalignment_deg = [8.0, 15.0];
    p.mounting.offset_from_bone_m = [0.05, 0.08];
    p.mounting.strap_wobble_deg = 15.0;
    p.imu.drift_ppm = [30.0, 100.0];
    p.imu.gyro_noise_rad_s = [deg(0.2); 3];
    p.imu.acc_noise_m_s2 = [0.09, 0.09, 0.13];
    p.imu.gyro_bias_rad_s = deg(1.5);
    p.imu.acc_bias_m_s2 = 0.15;
    p.imu.gyro_bias_rw_rad_s_sqrt_s = deg(0.005);
    p.imu.acc_bias_rw_m_s2_sqrt_s = 2e-3;
    p.imu.scale_error = 0.02;
    p.imu.drop_fraction = [0.003, 0.005];
    p.kinect.drift_ppm = [20.0, 60.0];
    p.kinect.timestamp_jitter_s = 0.005;
    p.kinect.drop_fraction = [0.05, 0.1];
    p.kinect.slow_stretches = [2, 4];
    p.kinect.sigma_trunk_m = [0.01, 0.015];
    p.kinect.sigma_mid_m = [0.025, 0.035];
    p.kinect.sigma_distal_m = [0.04, 0.06];
    p.kinect.static_bias_m = [0.02, 0.05];
    p.kinect.bone_length_cv = [0.04, 0.08];
    p.kinect.outlier_fraction = [0.05, 0.08];
    p.kinect.outlier_m = [0.1, 0.3];
    p.kinect.knee_wrong_bend_deg = [10.0, 20.0];
    p.kinect.occluded_sigma_factor = 3.5;
    p.kinect.occluded_drift_m = 0.08;
    p.kinect.tracking_losses = 2;
    p.kinect.tracking_loss_s = [1.5, 3.0];
    p.kinect.smoothing_alpha = 0.7;
    p
}

/// Realistic devices, but streaming (Bluetooth or proprietary radio, as
/// live capture needs) instead of logging on board: besides the single
/// lost samples, each sensor loses its link one to three times during the
/// motion, for 0.3 to 2.5 s (a limb between the sensor and the receiver, a
/// crowded 2.4 GHz band, a reconnect). The numbers are chosen to exercise
/// recovery (each drop-out is longer than the filters' `max_gap_s`, so the
/// orientation is re-initialised after it), not measured on one device.
fn wireless() -> Params {
    let mut p = realistic();
    p.name = "wireless";
    p.imu.dropouts = [1, 3];
    p.imu.dropout_s = [0.3, 2.5];
    p
}

/// Realistic devices on a varied population: each seed draws its own stand
/// angles (knee and elbow flexion, and a carrying angle apart from them),
/// stature and segment proportions ([`SubjectParams`]).
fn varied() -> Params {
    let mut p = realistic();
    p.name = "varied";
    p.subjects = Some(varied_subjects());
    p
}
