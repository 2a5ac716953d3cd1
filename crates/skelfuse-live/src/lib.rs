//! Live: the fusion engine fed sample by sample ([`engine`], computing each
//! instant with the offline pipeline's own step), the stream a device
//! bridge sends ([`protocol`]: rows of the session files, one a line; the
//! x-IMU3 bridge, [`bridge`]), the stream port that takes connections with
//! their token and bounds them ([`intake`], [`link`]), a live session that
//! records that stream ([`recorder`]), calibrates on the protocol's prefix
//! and fuses the rest ([`ingest`]), the run that ties them together for
//! `skelfuse live` ([`run`]), and the browser view ([`server`],
//! [`recording`]): the fused skeleton and its joint angles streamed as
//! Server-Sent Events to a page that draws them, from a fused session
//! replayed (`skelfuse view OUT`), from the engine fed a raw session in real
//! time (`skelfuse view SESSION --live`) or from a stream (`skelfuse live`).

// Every public item says what it is (CI denies warnings).
#![warn(missing_docs)]

pub mod bridge;
pub mod engine;
pub mod ingest;
pub mod intake;
pub mod link;
pub mod protocol;
pub mod recorder;
pub mod recording;
pub mod run;
pub mod server;

use serde::Serialize;

use skelfuse_core::skeleton::{Joint, Pose, JOINT_TREE};

/// The viewer page: the skeleton in 3D (three.js), the four flexions and
/// their angular velocities over time, play, pause and a time slider; a
/// replay seeks in the whole session (`/session.json`), a live page
/// follows `/frames`. Self-contained with [`THREE_JS`] and
/// [`ORBIT_CONTROLS_JS`] (no script from the network), so it works on a
/// lab machine without internet.
pub const VIEWER_HTML: &str = include_str!("viewer.html");

/// three.js 0.170.0's ES module build (assets/three, MIT).
pub const THREE_JS: &str = include_str!("../../../assets/three/three.module.min.js");

/// three.js 0.170.0's orbit, pan and zoom controls (assets/three, MIT); it
/// imports `three`, which the page's import map resolves to [`THREE_JS`].
pub const ORBIT_CONTROLS_JS: &str = include_str!("../../../assets/three/OrbitControls.js");

/// One instant as the viewer gets it: joints in [`Joint::ALL`] order
/// (metres, camera frame, y up; `null` when unknown) and the named angles
/// (degrees; `null` when unknown).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewFrame {
    /// The instant, s, session clock.
    pub time_s: f64,
    /// Joint positions in [`Joint::ALL`] order, metres, camera frame (y up); `None` (`null`) when unknown or not finite.
    pub joints: Vec<Option<[f64; 3]>>,
    /// The angles in the layout's `angles` order, degrees; `None` (`null`) when unknown or not finite.
    pub angles: Vec<Option<f64>>,
}

impl ViewFrame {
    /// The viewer's frame of `pose` at `time_s` (s, session clock); `angles` in degrees, non-finite ones becoming `None`.
    pub fn new(time_s: f64, pose: &Pose, angles: &[f64]) -> Self {
        Self {
            time_s,
            joints: pose
                .joints
                .iter()
                .map(|p| {
                    p.filter(|p| p.iter().all(|c| c.is_finite()))
                        .map(|p| [p.x, p.y, p.z])
                })
                .collect(),
            angles: angles.iter().map(|a| a.is_finite().then_some(*a)).collect(),
        }
    }
}

/// What the viewer needs to know before the frames: the joint names, the
/// lines between them, the angle names and the operator's marks it may
/// send (`POST /mark/NAME`; none for a replay).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViewLayout {
    /// Joint names in [`Joint::ALL`] order.
    pub joints: Vec<&'static str>,
    /// Bones to draw, as pairs of joint indices (parent, child) into `joints`.
    pub links: Vec<[usize; 2]>,
    /// Names of the angles each frame's `angles` holds, in that order.
    pub angles: Vec<String>,
    /// Marks the operator may send (`POST /mark/NAME`); empty for a replay.
    pub marks: Vec<&'static str>,
}

impl ViewLayout {
    /// The layout with every joint, every bone of the joint tree, the given angle names and no marks.
    pub fn new(angles: Vec<String>) -> Self {
        Self {
            joints: Joint::ALL.iter().map(|j| j.as_str()).collect(),
            // The lines drawn: every bone of the joint tree.
            links: JOINT_TREE
                .iter()
                .filter_map(|(joint, parent)| parent.map(|p| [p.index(), joint.index()]))
                .collect(),
            angles,
            marks: Vec::new(),
        }
    }
}

/// A recorded sequence to replay: frames in time order, thinned to at most
/// `rate_hz` (a browser draws at 60 Hz; 256 Hz frames would only queue).
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// What the viewer is told before the frames.
    pub layout: ViewLayout,
    /// The frames, in time order, thinned to the replay's rate.
    pub frames: Vec<ViewFrame>,
}

impl Replay {
    /// A replay of `frames` (in time order), keeping at most `rate_hz` frames per second of recording.
    pub fn new(layout: ViewLayout, frames: Vec<ViewFrame>, rate_hz: f64) -> Self {
        let mut limit = RateLimit::new(rate_hz);
        Self {
            layout,
            frames: frames
                .into_iter()
                .filter(|f| limit.admit(f.time_s))
                .collect(),
        }
    }
}

/// At most `rate_hz` frames per second of the recording: a frame is let
/// through when it is a step (less rounding) after the last one let
/// through.
#[derive(Debug, Clone, Copy)]
pub struct RateLimit {
    step: f64,
    last: f64,
}

impl RateLimit {
    /// A limit of `rate_hz` frames per second of recording; the first frame always goes out.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            step: 1.0 / rate_hz,
            last: f64::NEG_INFINITY,
        }
    }

    /// Whether the frame at `time_s` goes out (and if so it is the last).
    pub fn admit(&mut self, time_s: f64) -> bool {
        let due = time_s - self.last >= self.step - 1e-9;
        if due {
            self.last = time_s;
        }
        due
    }
}

/// A recording played at its own pace times `speed`: the instant `time_s`
/// is due `(time_s − first) / speed` after the play began.
#[derive(Debug, Clone, Copy)]
pub struct Pace {
    start: std::time::Instant,
    first_s: f64,
    speed: f64,
}

impl Pace {
    /// Starts now, with `first_s` the recording's first instant.
    pub fn start(first_s: f64, speed: f64) -> Self {
        Self {
            start: std::time::Instant::now(),
            first_s,
            speed,
        }
    }

    /// When `time_s` is due.
    pub fn due(&self, time_s: f64) -> std::time::Instant {
        let after = ((time_s - self.first_s) / self.speed).max(0.0);
        // Beyond any recording's length: a far-off instant rather than a
        // panic on an overflowing duration.
        self.start + std::time::Duration::from_secs_f64(after.min(1e9))
    }

    /// Sleeps until `time_s` is due (not at all when it already is).
    pub fn wait_for(&self, time_s: f64) {
        if let Some(wait) = self
            .due(time_s)
            .checked_duration_since(std::time::Instant::now())
        {
            std::thread::sleep(wait);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn frames_say_unknown_as_null_and_replays_are_thinned() {
        let mut pose = Pose::from_positions([Vector3::new(1.0, 2.0, 3.0); Joint::COUNT]);
        pose.set(Joint::Head, None);
        let f = ViewFrame::new(0.5, &pose, &[10.0, f64::NAN]);
        let json = serde_json::to_string(&f).unwrap();
        assert!(
            json.starts_with(r#"{"time_s":0.5,"joints":[null,[1.0,2.0,3.0],"#),
            "{json}"
        );
        assert!(json.ends_with(r#""angles":[10.0,null]}"#), "{json}");
        let frames: Vec<ViewFrame> = (0..256)
            .map(|k| ViewFrame::new(k as f64 / 256.0, &pose, &[]))
            .collect();
        let replay = Replay::new(ViewLayout::new(vec![]), frames, 50.0);
        assert_eq!(replay.frames.len(), 43, "every 6th of 256 Hz");
        assert_eq!(
            replay.layout.links.len(),
            Joint::COUNT - 1,
            "a tree's bones"
        );
    }
}
