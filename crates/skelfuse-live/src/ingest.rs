//! A live session from a stream of messages ([`super::protocol`]): every
//! sample recorded as a session (so `fuse` can redo it offline, with the
//! passes that use the future), calibrated on the protocol's prefix —
//! plank, stand, jumps — when the operator marks it or at a set time, and
//! from then on fused sample by sample by the [`Engine`].
//!
//! Why calibrate on the prefix: the offline calibration's steps (plank
//! alignment, jump sync, stand skeleton, hinge and bone fits) need only
//! the protocol's first minute; measured on the shared sessions, the
//! engine calibrated on the samples up to 3 s after the jumps is within a
//! few tenths of a degree of the engine calibrated on the whole recording
//! (`tests/live_stream.rs`). The samples that came before the calibration
//! are fused at once when it is made (the engine catches up), so the
//! fused output covers the whole recording.

use std::path::Path;

use skelfuse_core::imu::NO_MAG_READING;
use skelfuse_core::pipeline::{calibrate, Calibration, FuseError, FuseOptions};
use skelfuse_io::session::{ImuSeries, KinectFrame, Manifest, SensorRecording, Session};

use super::engine::{Arrival, Engine, EngineError, FusedFrame};
use super::protocol::{Mark, Message};
use super::recorder::Recorder;

fn recording(e: skelfuse_io::atomic::WriteError) -> IngestError {
    IngestError::Recording(e.to_string())
}

/// Why a message was not taken; the session is unchanged by it (but for
/// [`IngestError::Engine`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IngestError {
    /// A sample names a sensor the manifest does not list (`known`: the manifest's sensor names).
    #[error("unknown sensor {name:?}: the manifest's sensors are {known}")]
    UnknownSensor {
        /// The name that arrived.
        name: String,
        /// The session's sensor names, listed.
        known: String,
    },
    /// A sample or frame is not later than the device's latest; it was dropped.
    #[error("{device}: time {time_s} s does not come after its latest, {latest_s} s: dropped")]
    NotIncreasing {
        /// Name of the sensor, or `Kinect`.
        device: String,
        /// Time of the refused sample, s, on the device's own clock.
        time_s: f64,
        /// Time of the device's latest sample, s, on the device's own clock.
        latest_s: f64,
    },
    /// A sample's time is not finite; it was dropped.
    #[error("{device}: time {time_s} is not finite: dropped")]
    BadTime {
        /// The sensor or camera that sent it.
        device: String,
        /// The time as sent, s, on the device's own clock.
        time_s: f64,
    },
    /// The engine refused a sample the recording took (it cannot, for
    /// samples in order: kept so that a refusal is said, not swallowed).
    #[error("engine: {0}")]
    Engine(#[from] EngineError),
    /// The recording could not be written (the sample is taken in memory).
    #[error("recording: {0}")]
    Recording(String),
}

/// What pushing a message did, beyond recording it.
#[derive(Debug)]
pub enum Event {
    /// The calibration is made: fusing from now on.
    Calibrated {
        /// The clock sensor's latest sample when it was made, its clock.
        at_s: f64,
        /// The reference instant it chose, session clock.
        reference_time_s: f64,
    },
    /// A calibration was asked for and could not be made (e.g. the jumps
    /// are not all there yet); the stream goes on being recorded, and a
    /// later `mark,calibrate` may try again.
    CalibrationFailed(CalibrationFailure),
}

/// Why a calibration on the stream so far could not be made.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFailure {
    /// These sensors have sent nothing yet.
    #[error("no samples yet from {}", .0.join(", "))]
    Silent(Vec<String>),
    /// The camera has sent nothing yet.
    #[error("no camera frame yet")]
    NoCameraFrame,
    /// The offline calibration failed on the recording so far (say, the
    /// jumps are not all there yet).
    #[error(transparent)]
    Calibration(#[from] FuseError),
    /// The engine could not start from the calibration or take the
    /// recorded samples.
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// One live session.
pub struct LiveSession {
    recording: Session,
    /// The inputs in the order they came, until the calibration.
    arrivals: Vec<Arrival>,
    options: FuseOptions,
    engine: Option<Engine>,
    calibrate_at_s: Option<f64>,
    clock_sensor: usize,
    frames: Vec<FusedFrame>,
    recorder: Option<Recorder>,
    /// Once calibrated, hold only each stream's latest input.
    forget_fused: bool,
}

impl LiveSession {
    /// A session of the devices `manifest` declares, recorded as if read
    /// from `dir` (where it will be written, if anywhere).
    pub fn new(manifest: Manifest, dir: &Path, options: FuseOptions) -> Self {
        let mut imus: Vec<SensorRecording> = manifest
            .imu
            .sensors
            .iter()
            .map(|(name, config)| SensorRecording {
                name: name.clone(),
                segment: config.segment,
                series: ImuSeries {
                    path: dir.join(&config.file),
                    samples: Vec::new(),
                    mag: None,
                },
                set_aside: Vec::new(),
            })
            .collect();
        // The session order (read_session's), which the calibration and
        // the engine index sensors by.
        imus.sort_by_key(|s| s.segment);
        let clock_sensor = imus
            .iter()
            .position(|s| s.name == manifest.imu.clock)
            .unwrap_or(0);
        Self {
            recording: Session {
                dir: dir.to_path_buf(),
                manifest,
                imus,
                kinect: Vec::new(),
                reference: None,
            },
            arrivals: Vec::new(),
            options,
            engine: None,
            calibrate_at_s: None,
            clock_sensor,
            frames: Vec::new(),
            recorder: None,
            forget_fused: false,
        }
    }

    /// Writes every sample and frame it takes to `recorder` as it comes.
    pub fn record_to(mut self, recorder: Recorder) -> Self {
        self.recorder = Some(recorder);
        self
    }

    /// Once calibrated, holds only each stream's latest input in memory
    /// (what the engine and the order checks need), so that a long session
    /// takes no more memory than its prefix: [`Self::recording`] is then
    /// the prefix up to the calibration and the latest since (the whole is
    /// the [`Recorder`]'s).
    pub fn forgetting_fused(mut self) -> Self {
        self.forget_fused = true;
        self
    }

    /// Hands the recording's waiting rows to the system if a second has
    /// passed (for when nothing comes).
    pub fn flush_if_due(&mut self) -> Result<(), IngestError> {
        match &mut self.recorder {
            Some(r) => r.flush_if_due().map_err(recording),
            None => Ok(()),
        }
    }

    /// Takes the recorder back (to finish it or remove it).
    pub fn take_recorder(&mut self) -> Option<Recorder> {
        self.recorder.take()
    }

    /// Calibrate when the clock sensor's time reaches `at_s` (its own
    /// clock, which is the session clock), without waiting for a mark.
    pub fn calibrate_at(mut self, at_s: f64) -> Self {
        self.calibrate_at_s = Some(at_s);
        self
    }

    /// The samples and frames so far, as a session.
    pub fn recording(&self) -> &Session {
        &self.recording
    }

    /// The clock sensor's latest sample time (its clock: the session's).
    pub fn clock_time_s(&self) -> Option<f64> {
        self.recording.imus[self.clock_sensor]
            .series
            .samples
            .last()
            .map(|s| s.time_s)
    }

    /// The calibration, once made.
    pub fn calibration(&self) -> Option<&Calibration> {
        self.engine.as_ref().map(Engine::calibration)
    }

    /// Records `message` and, once calibrated, fuses it.
    pub fn push(&mut self, message: Message) -> Result<Option<Event>, IngestError> {
        match message {
            Message::Imu {
                sensor,
                sample,
                has_mag,
                mag,
            } => {
                let index = self.sensor_index(&sensor)?;
                let series = &mut self.recording.imus[index].series;
                check_after(
                    &sensor,
                    sample.time_s,
                    series.samples.last().map(|s| s.time_s),
                )?;
                series.samples.push(sample);
                // The column starts with the first sample that has mag
                // fields, the earlier ones missing their reading.
                if has_mag && series.mag.is_none() {
                    series.mag = Some(vec![NO_MAG_READING; series.samples.len() - 1]);
                }
                if let Some(column) = &mut series.mag {
                    column.push(mag.unwrap_or(NO_MAG_READING));
                }
                let position = series.samples.len() - 1;
                if let Some(recorder) = &mut self.recorder {
                    recorder
                        .imu(index, &sample, has_mag, mag.as_ref())
                        .map_err(recording)?;
                }
                self.fuse_or_keep(Arrival::Imu {
                    sensor: index,
                    sample: position,
                })?;
                let due = self.engine.is_none()
                    && index == self.clock_sensor
                    && self.calibrate_at_s.is_some_and(|at| sample.time_s >= at);
                if due {
                    // Once: a failure waits for the operator's mark.
                    self.calibrate_at_s = None;
                    return Ok(Some(self.calibrate()));
                }
                Ok(None)
            }
            Message::Kinect(frame) => {
                check_after(
                    "Kinect",
                    frame.time_s,
                    self.recording.kinect.last().map(|f: &KinectFrame| f.time_s),
                )?;
                if let Some(recorder) = &mut self.recorder {
                    recorder.kinect(&frame).map_err(recording)?;
                }
                self.recording.kinect.push(*frame);
                self.fuse_or_keep(Arrival::Kinect {
                    frame: self.recording.kinect.len() - 1,
                })?;
                Ok(None)
            }
            Message::Mark(Mark::Calibrate) if self.engine.is_none() => Ok(Some(self.calibrate())),
            // Already fusing: a second mark changes nothing.
            Message::Mark(Mark::Calibrate) => Ok(None),
        }
    }

    fn sensor_index(&self, name: &str) -> Result<usize, IngestError> {
        self.recording
            .imus
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| IngestError::UnknownSensor {
                name: name.to_string(),
                known: self
                    .recording
                    .imus
                    .iter()
                    .map(|s| s.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    fn fuse_or_keep(&mut self, arrival: Arrival) -> Result<(), IngestError> {
        match &mut self.engine {
            Some(engine) => {
                let pushed = engine.push_recorded(&self.recording, arrival);
                self.frames.extend(engine.take_frames());
                self.forget();
                pushed?;
            }
            None => self.arrivals.push(arrival),
        }
        Ok(())
    }

    /// In [`Self::forgetting_fused`], once fusing: drops all but each
    /// stream's latest input.
    fn forget(&mut self) {
        if !(self.forget_fused && self.engine.is_some()) {
            return;
        }
        fn keep_last<T>(v: &mut Vec<T>) {
            if v.len() > 1 {
                v.drain(..v.len() - 1);
            }
        }
        for imu in &mut self.recording.imus {
            keep_last(&mut imu.series.samples);
            if let Some(column) = &mut imu.series.mag {
                keep_last(column);
            }
        }
        keep_last(&mut self.recording.kinect);
    }

    /// Calibrates on the recording so far and fuses it; the event says
    /// whether it worked.
    pub fn calibrate(&mut self) -> Event {
        match self.try_calibrate() {
            Ok(event) => event,
            Err(why) => Event::CalibrationFailed(why),
        }
    }

    fn try_calibrate(&mut self) -> Result<Event, CalibrationFailure> {
        let silent = self.silent_sensors();
        if !silent.is_empty() {
            return Err(CalibrationFailure::Silent(
                silent.into_iter().map(str::to_string).collect(),
            ));
        }
        if self.recording.kinect.is_empty() {
            return Err(CalibrationFailure::NoCameraFrame);
        }
        let calibration = calibrate(&self.recording, &self.options)?;
        let reference_time_s = calibration.reference_time_s;
        let mut engine = Engine::new(calibration)?;
        for &arrival in &self.arrivals {
            // Each sample was checked to come after its stream's latest
            // when it was recorded, so the engine takes them all.
            engine.push_recorded(&self.recording, arrival)?;
        }
        // Kept until here: a calibration that fails leaves them for the next.
        self.arrivals = Vec::new();
        self.frames.extend(engine.take_frames());
        self.engine = Some(engine);
        self.forget();
        let at_s = self.clock_time_s().unwrap_or(f64::NAN);
        Ok(Event::Calibrated {
            at_s,
            reference_time_s,
        })
    }

    /// The frames fused since the last call, in time order.
    pub fn take_frames(&mut self) -> Vec<FusedFrame> {
        std::mem::take(&mut self.frames)
    }

    /// The end of the stream: the frames still held (none before a
    /// calibration).
    pub fn finish(&mut self) -> Vec<FusedFrame> {
        let mut frames = self.take_frames();
        if let Some(engine) = &mut self.engine {
            frames.extend(engine.finish());
        }
        frames
    }

    /// The streams that sent nothing: a recording without them is not a
    /// session (`session.toml` declares them).
    pub fn silent_streams(&self) -> Vec<String> {
        let mut silent: Vec<String> = self
            .silent_sensors()
            .into_iter()
            .map(str::to_string)
            .collect();
        if self.recording.kinect.is_empty() {
            silent.push("kinect".into());
        }
        silent
    }

    /// The sensors that sent nothing yet.
    fn silent_sensors(&self) -> Vec<&str> {
        self.recording
            .imus
            .iter()
            .filter(|s| s.series.samples.is_empty())
            .map(|s| s.name.as_str())
            .collect()
    }
}

/// Refuses a time that does not come after the stream's latest (the
/// session format's times strictly increase, and the filters divide by
/// the step).
fn check_after(device: &str, time_s: f64, latest_s: Option<f64>) -> Result<(), IngestError> {
    if !time_s.is_finite() {
        return Err(IngestError::BadTime {
            device: device.to_string(),
            time_s,
        });
    }
    match latest_s {
        Some(latest_s) if time_s <= latest_s => Err(IngestError::NotIncreasing {
            device: device.to_string(),
            time_s,
            latest_s,
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use skelfuse_core::imu::ImuSample;
    use skelfuse_io::session::parse_manifest;
    use std::path::PathBuf;

    const MANIFEST: &str = r#"
format = "session/1"
[imu]
rate_hz = 100.0
clock = "T"
[imu.sensors.T]
file = "imu/T.csv"
segment = "torso"
[imu.sensors.RS]
file = "imu/RS.csv"
segment = "right_shank"
[calibration]
plank_to_kinect = [1.0, 0.0, 0.0, 0.0]
[sync]
method = "jumps"
jumps = 5
"#;

    fn live() -> LiveSession {
        let manifest = parse_manifest(MANIFEST, Path::new("session.toml")).expect("manifest");
        LiveSession::new(manifest, Path::new("rec"), FuseOptions::default())
    }

    fn imu(sensor: &str, t: f64) -> Message {
        Message::Imu {
            sensor: sensor.into(),
            sample: ImuSample::new(t, Vector3::new(0.0, 0.0, 9.81), Vector3::zeros()),
            has_mag: false,
            mag: None,
        }
    }

    #[test]
    fn a_mag_column_starts_with_the_first_sample_that_has_one() {
        let mut s = live();
        let field = Vector3::new(20.0, -3.5, 40.25);
        let with = |t: f64, mag: Option<Vector3<f64>>| match imu("T", t) {
            Message::Imu { sensor, sample, .. } => Message::Imu {
                sensor,
                sample,
                has_mag: true,
                mag,
            },
            other => other,
        };
        for message in [
            imu("T", 1.0),
            with(1.01, Some(field)),
            with(1.02, None),
            imu("T", 1.03),
        ] {
            s.push(message).expect("taken");
        }
        let series = &s.recording().imus[0].series;
        assert_eq!(series.mag.as_ref().map(Vec::len), Some(4));
        let mags: Vec<_> = (0..4).map(|i| series.mag_at(i)).collect();
        assert_eq!(mags, [None, Some(field), None, None]);
        assert!(!s.recording().imus[1].series.has_mag());
    }

    #[test]
    fn samples_are_recorded_in_session_order_and_bad_ones_refused() {
        let mut s = live();
        assert!(s.push(imu("RS", 1.0)).expect("taken").is_none());
        assert!(s.push(imu("T", 5.0)).expect("taken").is_none());
        let late = s.push(imu("RS", 1.0)).expect_err("not after");
        assert!(
            late.to_string()
                .contains("RS: time 1 s does not come after"),
            "{late}"
        );
        let nan = s.push(imu("RS", f64::NAN)).expect_err("not finite");
        assert!(
            nan.to_string().contains("RS: time NaN is not finite"),
            "{nan}"
        );
        let unknown = s.push(imu("LS", 2.0)).expect_err("unknown");
        assert_eq!(
            unknown.to_string(),
            "unknown sensor \"LS\": the manifest's sensors are T, RS"
        );
        let names: Vec<&str> = s.recording().imus.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["T", "RS"]);
        assert_eq!(s.recording().imus[1].series.samples.len(), 1);
        assert_eq!(s.silent_streams(), ["kinect"]);
        assert_eq!(s.recording().dir, PathBuf::from("rec"));
    }

    #[test]
    fn a_calibration_without_every_stream_says_which_is_missing() {
        let mut s = live();
        s.push(imu("T", 0.0)).expect("taken");
        let Some(Event::CalibrationFailed(why)) =
            s.push(Message::Mark(Mark::Calibrate)).expect("taken")
        else {
            panic!("calibrated without a shank sample");
        };
        assert!(matches!(&why, CalibrationFailure::Silent(s) if s == &["RS"]));
        assert_eq!(why.to_string(), "no samples yet from RS");
        assert!(s.calibration().is_none());
        assert!(s.finish().is_empty(), "nothing fused before a calibration");
    }
}
