//! The live fusion engine: samples in as the devices deliver them, fused
//! frames out. It owns each sensor's orientation filter and a short buffer
//! of its aligned orientations, the latest camera frame, and the clock of
//! the output instants; everything calibration decides (clock maps, gyro
//! biases, plank alignment, reference orientations and skeleton) comes in
//! as a [`Calibration`], e.g. from [`skelfuse_core::pipeline::calibrate`].
//!
//! Each instant goes through [`FusionStep`], the step offline fusion runs at
//! every output instant, on the same output grid (the clock sensor's first
//! sample, then every 1 / rate_hz). An instant is held until every sensor
//! has a sample at or after it (about one sample, ~4 ms at 256 Hz) or is
//! known to be in a gap, and then each orientation is interpolated as
//! [`skelfuse_core::fusion::track::RotationTrack::at`] does offline: with samples
//! fed in session-time order, every orientation, and so every angle, is the
//! offline one.
//!
//! What differs from `fuse`: the passes that use the future are not run
//! here. After a sensor's drop-out its heading is re-anchored on the camera
//! and on its joint partner's hinge axis as the samples come
//! ([`LiveReanchor`]; offline mends the whole stretch from its future,
//! `fusion::dropouts`). Bone fits, hinge fits, the stand prior and the alignment are inputs
//! (the [`Calibration`]); the camera-aided drift correction is not applied
//! (its orientations would need the whole session), the torso position is
//! the latest camera frame's joint rather than the Kalman + RTS path or the
//! smoothed camera track, and a segment without a working sensor follows
//! the latest camera frame instead of the zero-phase smoothed tracks. So
//! positions differ, and so does the flexion of a segment that follows the
//! camera; angles of sensor-carried segments do not depend on the torso
//! position. The clock sensor paces the output: instants past its latest
//! sample wait for it, up to [`MAX_HOLD_S`]; after it stops, instants go on
//! as long as other sensors stream, which offline (ending with the clock
//! sensor's recording) has not.

use nalgebra::UnitQuaternion;

use skelfuse_core::fusion::camera::motion_from;
use skelfuse_core::fusion::dropouts::live::LiveReanchor;
use skelfuse_core::fusion::dropouts::ReanchorSettings;
use skelfuse_core::fusion::step::{FusionStep, InstantAngles};
use skelfuse_core::fusion::track::RotationTrack;
use skelfuse_core::fusion::SegmentMotion;
use skelfuse_core::imu::ImuSample;
use skelfuse_core::orientation::bridge::HoleBridge;
use skelfuse_core::orientation::OrientationFilter;
use skelfuse_core::pipeline::Calibration;
use skelfuse_core::skeleton::{Joint, KinectFrame, Pose, Segment};
use skelfuse_io::session::Session;

/// Instants past the clock sensor's latest sample wait at most this long,
/// seconds of stream time, for it to resume: a display should not freeze
/// because the torso sensor dropped out.
pub const MAX_HOLD_S: f64 = 1.0;

/// Once an instant's samples are this many entries into a buffer, the older
/// ones go: pruning in batches keeps a sample's cost constant.
const PRUNE_AFTER: usize = 256;

/// A recovering sensor takes its joint partner's view of their hinge axis
/// every this many of its samples (32 a second at 256 Hz: plenty for one
/// angle, and the fit's cost stays small).
const PARTNER_STEP: usize = 8;

/// Why the engine refused an input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The calibration lists no sensors.
    #[error("the calibration has no sensors")]
    NoSensors,
    /// The calibration's `clock_sensor` index is past its sensors.
    #[error("the calibration's clock sensor {index} is not one of its {count} sensors")]
    NoClockSensor {
        /// The clock sensor's index in the calibration.
        index: usize,
        /// How many sensors the calibration has.
        count: usize,
    },
    /// A sample was pushed for a sensor index the calibration does not have.
    #[error("no sensor {index}: the calibration has {count}")]
    NoSensor {
        /// The sensor index given.
        index: usize,
        /// How many sensors the calibration has.
        count: usize,
    },
    /// A sample or frame is not later than the device's latest one (session clock); it was dropped.
    #[error("{device}: sample at {time_s} s (session clock) is not after its latest, {latest_s} s: dropped")]
    Late {
        /// Name of the sensor, or `Kinect`.
        device: String,
        /// Time of the refused sample, s, session clock.
        time_s: f64,
        /// Time of the device's latest accepted sample, s, session clock.
        latest_s: f64,
    },
    /// A sample's time is not finite on the session clock; it was dropped. `time_s` is the device's own clock.
    #[error("{device}: sample time {time_s} is not finite: dropped")]
    BadTime {
        /// The sensor or camera that sent it.
        device: String,
        /// The time as sent, s, on the device's own clock.
        time_s: f64,
    },
}

/// One fused instant, session clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusedFrame {
    /// The instant, s, session clock (on the clock sensor's output grid).
    pub time_s: f64,
    /// Placed at the latest camera frame's torso joint when it is recent
    /// (else at the reference place: then only its shape means anything).
    pub pose: Pose,
    /// The four flexions and equation 7, as offline's angle columns.
    pub angles: InstantAngles,
    /// Whether a recent camera frame placed the skeleton.
    pub torso_seen: bool,
}

struct SensorState {
    filter: Box<dyn OrientationFilter + Send>,
    /// Short holes bridged as offline fusion bridges them.
    bridge: HoleBridge,
    /// Aligned orientations (sensor → camera), session clock, from the one
    /// at or before the next instant on.
    track: RotationTrack,
    /// The heading's re-anchoring after a drop-out; `None` when off.
    reanchor: Option<LiveReanchor>,
}

/// The fusion engine of one session's devices.
pub struct Engine {
    calibration: Calibration,
    segments: Vec<Segment>,
    at_reference: Vec<UnitQuaternion<f64>>,
    sensors: Vec<SensorState>,
    /// The latest camera frame, session clock.
    kinect: Option<KinectFrame>,
    /// The first output instant: the clock sensor's first sample.
    first_s: Option<f64>,
    /// The index of the next instant to emit.
    next: u64,
    /// The latest sample time of any device, session clock.
    newest_s: f64,
    ready: Vec<FusedFrame>,
}

impl Engine {
    /// An engine starting from `calibration`, with heading re-anchoring after drop-outs on; fails when it has no sensors or its clock sensor is not one of them.
    pub fn new(calibration: Calibration) -> Result<Self, EngineError> {
        let count = calibration.sensors.len();
        if count == 0 {
            return Err(EngineError::NoSensors);
        }
        if calibration.clock_sensor >= count {
            return Err(EngineError::NoClockSensor {
                index: calibration.clock_sensor,
                count,
            });
        }
        let drop_out_s = calibration.filter.max_gap_s();
        let sensors = calibration
            .sensors
            .iter()
            .map(|sensor| SensorState {
                filter: calibration.filter.build(),
                bridge: HoleBridge::new(1.0 / calibration.rate_hz, drop_out_s),
                track: RotationTrack::default(),
                reanchor: Some(LiveReanchor::new(
                    sensor.segment,
                    (calibration.reference_time_s, &sensor.at_reference),
                    &calibration.reference_positions,
                    drop_out_s,
                    ReanchorSettings::default(),
                )),
            })
            .collect();
        Ok(Self {
            segments: calibration.sensors.iter().map(|s| s.segment).collect(),
            at_reference: calibration.sensors.iter().map(|s| s.at_reference).collect(),
            sensors,
            kinect: None,
            first_s: None,
            next: 0,
            newest_s: f64::NEG_INFINITY,
            ready: Vec::new(),
            calibration,
        })
    }

    /// Without re-anchoring headings after drop-outs: then every
    /// orientation is offline's with `recover_dropouts` off.
    pub fn without_heading_reanchor(mut self) -> Self {
        for sensor in &mut self.sensors {
            sensor.reanchor = None;
        }
        self
    }

    /// The heading turn sensor `index` now gets after its latest drop-out,
    /// degrees (`None`: no drop-out yet, or not enough camera frames since).
    pub fn heading_turn_deg(&self, index: usize) -> Option<f64> {
        self.sensors.get(index)?.reanchor.as_ref()?.turn_deg()
    }

    /// The calibration the engine was built from.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// The index of the sensor called `name`, for [`Engine::push_imu`].
    pub fn sensor_index(&self, name: &str) -> Option<usize> {
        self.calibration.sensors.iter().position(|s| s.name == name)
    }

    /// One sample of sensor `index`, time on that sensor's own clock. A
    /// sample not after the sensor's latest one is refused (the filter and
    /// the interpolation need increasing times); the engine is unchanged.
    pub fn push_imu(&mut self, index: usize, sample: &ImuSample) -> Result<(), EngineError> {
        let count = self.sensors.len();
        let calibration = self
            .calibration
            .sensors
            .get(index)
            .ok_or(EngineError::NoSensor { index, count })?;
        let time_s = calibration.clock.to_session(sample.time_s);
        if !time_s.is_finite() {
            return Err(EngineError::BadTime {
                device: calibration.name.clone(),
                time_s: sample.time_s,
            });
        }
        let state = &mut self.sensors[index];
        if let Some(&latest_s) = state.track.time_s.last() {
            if time_s <= latest_s {
                return Err(EngineError::Late {
                    device: calibration.name.clone(),
                    time_s,
                    latest_s,
                });
            }
        }
        // The filter runs on the sensor's own clock, as offline: it needs
        // only time differences, and its rate is the sensor's own.
        let corrected = sample.without_gyro_bias(&calibration.gyro_bias);
        if let Some((_, synthetic)) = state.bridge.before(&corrected) {
            for s in &synthetic {
                state.filter.update(s);
            }
        }
        state.filter.update(&corrected);
        let mut rotation = calibration.earth_to_camera * state.filter.quaternion();
        if let Some(reanchor) = &mut state.reanchor {
            rotation = reanchor.sample(time_s, rotation);
        }
        state.track.time_s.push(time_s);
        state.track.rotation.push(rotation);
        self.offer_partners(index, time_s);
        self.newest_s = self.newest_s.max(time_s);
        if index == self.calibration.clock_sensor && self.first_s.is_none() {
            self.first_s = Some(time_s);
        }
        self.emit_ready();
        Ok(())
    }

    /// One camera frame, time on the camera's own clock: the latest one
    /// places the skeleton and stands in for segments without a sensor.
    pub fn push_kinect(&mut self, frame: &KinectFrame) -> Result<(), EngineError> {
        let time_s = self.calibration.kinect_clock.to_session(frame.time_s);
        if !time_s.is_finite() {
            return Err(EngineError::BadTime {
                device: "Kinect".into(),
                time_s: frame.time_s,
            });
        }
        if let Some(latest) = &self.kinect {
            if time_s <= latest.time_s {
                return Err(EngineError::Late {
                    device: "Kinect".into(),
                    time_s,
                    latest_s: latest.time_s,
                });
            }
        }
        let frame = KinectFrame {
            time_s,
            ..frame.clone()
        };
        for sensor in &mut self.sensors {
            if let Some(reanchor) = &mut sensor.reanchor {
                reanchor.camera(&frame);
            }
        }
        self.kinect = Some(frame);
        Ok(())
    }

    /// The frames fused since the last call, in time order.
    pub fn take_frames(&mut self) -> Vec<FusedFrame> {
        std::mem::take(&mut self.ready)
    }

    /// The end of the stream: the instants still held, up to the clock
    /// sensor's last sample (where offline's instants end), and every frame
    /// not yet taken.
    pub fn finish(&mut self) -> Vec<FusedFrame> {
        let clock = &self.sensors[self.calibration.clock_sensor].track;
        if let (Some(first), Some(&last)) = (self.first_s, clock.time_s.last()) {
            let step = self.step_s();
            let count = ((last - first) / step).floor() as u64 + 1;
            while self.next < count {
                self.emit_next(first);
            }
        }
        self.take_frames()
    }

    /// After sensor `index`'s drop-out, every [`PARTNER_STEP`]th sample: the
    /// hinge axis as it carries it now and as each settled joint partner
    /// does (its latest orientation, within the interpolation's reach).
    fn offer_partners(&mut self, index: usize, time_s: f64) {
        let wants = self.sensors[index]
            .reanchor
            .as_ref()
            .is_some_and(|r| r.wants_sightings());
        let count = self.sensors[index].track.time_s.len();
        if !wants || count % PARTNER_STEP != 0 {
            return;
        }
        let reach = self.calibration.sensor_max_gap_s;
        for hinge in &self.calibration.hinge_axes {
            let (axis, other, other_axis) = if hinge.proximal == index {
                (hinge.proximal_axis, hinge.distal, hinge.distal_axis)
            } else if hinge.distal == index {
                (hinge.distal_axis, hinge.proximal, hinge.proximal_axis)
            } else {
                continue;
            };
            let partner = &self.sensors[other];
            let settled = partner.reanchor.as_ref().is_none_or(|r| r.is_settled());
            let latest = partner
                .track
                .time_s
                .last()
                .zip(partner.track.rotation.last());
            let Some((_, &observed)) =
                latest.filter(|(&at, _)| settled && (time_s - at).abs() <= reach)
            else {
                continue;
            };
            if let Some(reanchor) = &mut self.sensors[index].reanchor {
                if let Some(raw) = reanchor.latest_raw() {
                    reanchor.partner(raw * axis, observed * other_axis);
                }
            }
        }
    }

    fn step_s(&self) -> f64 {
        1.0 / self.calibration.rate_hz
    }

    fn instant(&self, first: f64) -> f64 {
        first + self.next as f64 * self.step_s()
    }

    fn emit_ready(&mut self) {
        let Some(first) = self.first_s else {
            return;
        };
        while self.is_ready(self.instant(first)) {
            self.emit_next(first);
        }
    }

    /// Whether every sensor's orientation at `t` is what it will stay: it
    /// has a sample at or after `t`, or its gap there is already too long,
    /// or the stream has moved on past any sample that could still bridge
    /// it (with samples in time order, a later one cannot). And the clock
    /// sensor has reached `t`, or has been silent for [`MAX_HOLD_S`].
    fn is_ready(&self, t: f64) -> bool {
        let max_gap = self.calibration.sensor_max_gap_s;
        let moved_on = self.newest_s - t > max_gap;
        let settled = self.sensors.iter().all(|s| match s.track.time_s.last() {
            Some(&latest) => latest >= t || t - latest > max_gap || moved_on,
            None => moved_on,
        });
        let clock = &self.sensors[self.calibration.clock_sensor].track;
        let paced = clock.time_s.last().is_some_and(|&l| l >= t) || self.newest_s - t > MAX_HOLD_S;
        settled && paced
    }

    fn emit_next(&mut self, first: f64) {
        let t = self.instant(first);
        let max_gap = self.calibration.sensor_max_gap_s;
        let now: Vec<Option<UnitQuaternion<f64>>> = self
            .sensors
            .iter()
            .map(|s| s.track.at(t, max_gap))
            .collect();
        let camera = self
            .kinect
            .as_ref()
            .filter(|f| t - f.time_s <= self.calibration.torso_max_gap_s);
        let reference = &self.calibration.reference_positions;
        let step = FusionStep {
            segments: &self.segments,
            at_reference: &self.at_reference,
            reference_positions: reference,
        };
        let torso = camera.and_then(|f| f.position(Joint::Torso));
        let fused = step.fuse(
            &now,
            |segment| match camera {
                Some(frame) => motion_from(|j| frame.position(j), segment, reference),
                None => SegmentMotion::Unknown,
            },
            torso,
        );
        self.ready.push(FusedFrame {
            time_s: t,
            pose: fused.pose,
            angles: fused.angles,
            torso_seen: torso.is_some(),
        });
        self.next += 1;
        let next_t = self.instant(first);
        for sensor in &mut self.sensors {
            let track = &mut sensor.track;
            // Keep the sample at or before the next instant: it brackets it.
            let keep_from = track
                .time_s
                .partition_point(|&x| x <= next_t)
                .saturating_sub(1);
            if keep_from >= PRUNE_AFTER {
                track.time_s.drain(..keep_from);
                track.rotation.drain(..keep_from);
            }
        }
    }
}

/// One input of a recorded session, as a device delivered it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// Sample `sample` of sensor `sensor` (session order).
    Imu {
        /// The sensor, in session order.
        sensor: usize,
        /// The sample, from 0, in that sensor's recording.
        sample: usize,
    },
    /// Camera frame `frame`.
    Kinect {
        /// The camera frame, from 0.
        frame: usize,
    },
}

/// A recorded session's samples and frames in the order the devices would
/// have delivered them live: by time on the session clock (the
/// calibration's clock maps), each with that time.
pub fn recorded_arrivals(session: &Session, calibration: &Calibration) -> Vec<(f64, Arrival)> {
    let mut arrivals: Vec<(f64, Arrival)> = Vec::new();
    for ((sensor, recording), cal) in session.imus.iter().enumerate().zip(&calibration.sensors) {
        arrivals.extend(
            recording
                .series
                .samples
                .iter()
                .enumerate()
                .map(|(sample, s)| {
                    (
                        cal.clock.to_session(s.time_s),
                        Arrival::Imu { sensor, sample },
                    )
                }),
        );
    }
    arrivals.extend(session.kinect.iter().enumerate().map(|(frame, f)| {
        (
            calibration.kinect_clock.to_session(f.time_s),
            Arrival::Kinect { frame },
        )
    }));
    // Stable: a tie keeps sensor order, then the camera, as a merge would.
    arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
    arrivals
}

impl Engine {
    /// One input of a recorded session (see [`recorded_arrivals`]); an
    /// index outside the session is [`EngineError::NoSensor`] or ignored
    /// for a missing camera frame.
    pub fn push_recorded(
        &mut self,
        session: &Session,
        arrival: Arrival,
    ) -> Result<(), EngineError> {
        match arrival {
            Arrival::Imu { sensor, sample } => {
                let count = self.sensors.len();
                let recorded = session
                    .imus
                    .get(sensor)
                    .and_then(|r| r.series.samples.get(sample))
                    .ok_or(EngineError::NoSensor {
                        index: sensor,
                        count,
                    })?;
                self.push_imu(sensor, recorded)
            }
            Arrival::Kinect { frame } => match session.kinect.get(frame) {
                Some(f) => self.push_kinect(f),
                None => Ok(()),
            },
        }
    }
}
