//! The whole of a fused session as the viewer page fetches it once
//! (`GET /session.json`), so that it can seek anywhere: the fused joints,
//! the four flexions and their angular velocities, the Kinect's own
//! skeleton when the fuse output has one, the events, and the instant to
//! start at.
//!
//! Why this shape: a 60-minute session at 50 Hz is 180 000 frames of 45
//! coordinates, so each quantity is one flat array (no object, no key per
//! frame), positions are whole millimetres, angles tenths of a degree and
//! times milliseconds: what a viewer can show, in about a fifth of the
//! bytes of full precision.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{RateLimit, ViewFrame, ViewLayout};
use skelfuse_core::pipeline::FuseOptions;
use skelfuse_core::skeleton::{Joint, Pose};
use skelfuse_io::results::angles_csv::read_angles_csv;
use skelfuse_io::results::events_csv::{read_event_marks, EventMark};
use skelfuse_io::results::skeleton_csv::read_skeleton_csv;
use skelfuse_io::session::{SessionError, REFERENCE_COLUMNS};

/// Why a fuse output folder cannot be viewed.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// A file that cannot be read as its format says.
    #[error(transparent)]
    File(#[from] SessionError),
    /// A file that reads but does not fit the others, or a report.json
    /// whose `motion_s` is not `[from, to]`.
    #[error("{}: {message}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        message: String,
    },
    /// Nothing between `--from` and `--to`.
    #[error(
        "no frame between --from {from} and --to {to} s (the recording spans {first:.2}..{last:.2} s)"
    )]
    Empty {
        /// The `--from` time asked for, s, session clock.
        from: f64,
        /// The `--to` time asked for, s, session clock.
        to: f64,
        /// The recording's first frame, s, session clock (NaN when it has none).
        first: f64,
        /// The recording's last frame, s, session clock (NaN when it has none).
        last: f64,
    },
}

/// What to take from a fuse output folder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordingOptions {
    /// The first session time kept, s.
    pub from_s: f64,
    /// The last session time kept, s.
    pub to_s: f64,
    /// Frames per second of the recording kept, at most.
    pub rate_hz: f64,
}

impl Default for RecordingOptions {
    fn default() -> Self {
        Self {
            from_s: f64::NEG_INFINITY,
            to_s: f64::INFINITY,
            rate_hz: 50.0,
        }
    }
}

/// Joint positions over time: `time_s[k]` and, for frame `k`, the
/// [`Joint::ALL`]-ordered coordinates `joints_mm[45k .. 45k + 45]` (camera
/// frame, millimetres; `null` for an unknown joint's three).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JointTrack {
    /// Session clock, s, to the millisecond.
    pub time_s: Vec<f64>,
    /// 45 per frame.
    pub joints_mm: Vec<Option<i32>>,
}

impl JointTrack {
    fn new(times: &[f64], poses: &[Pose]) -> Self {
        let mut joints_mm = Vec::with_capacity(poses.len() * 3 * Joint::COUNT);
        for pose in poses {
            for joint in &pose.joints {
                let known = joint.filter(|p| p.iter().all(|c| c.is_finite()));
                match known {
                    // Far beyond any room: clamped rather than wrapped.
                    Some(p) => joints_mm.extend(
                        p.iter()
                            .map(|c| Some((c * 1000.0).round().clamp(-1e9, 1e9) as i32)),
                    ),
                    None => joints_mm.extend([None; 3]),
                }
            }
        }
        Self {
            time_s: times.iter().map(|t| round_to(*t, 1000.0)).collect(),
            joints_mm,
        }
    }

    /// Frames held.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Whether it holds no frame.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// The four flexions and their angular velocities per fused frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AngleTracks {
    /// angles.csv's column names, in [`REFERENCE_COLUMNS`] order.
    pub names: Vec<String>,
    /// Per angle, one value per fused frame (degrees, `null` when unknown).
    pub deg: Vec<Vec<Option<f64>>>,
    /// Per angle, its angular velocity (°/s); `null` for a whole angle
    /// when angles.csv has no such column.
    pub velocity_dps: Vec<Option<Vec<Option<f64>>>>,
}

/// One event as the page marks it on the time slider.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventTick {
    /// Session clock, s, to the millisecond.
    pub time_s: f64,
    /// events.csv's `kind` (`landing`, `impact`, ...).
    pub kind: String,
    /// The sensor that felt it.
    pub sensor: String,
}

impl From<EventMark> for EventTick {
    fn from(e: EventMark) -> Self {
        Self {
            time_s: round_to(e.time_s, 1000.0),
            kind: e.kind,
            sensor: e.sensor,
        }
    }
}

/// A fused session as `GET /session.json` serves it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recording {
    /// `"replay"`: the page has the whole session and seeks in it.
    pub mode: &'static str,
    /// The fuse output folder's name.
    pub name: String,
    /// The joints, bones and angle names.
    pub layout: ViewLayout,
    /// The play speed the page starts with.
    pub speed: f64,
    /// Frames per second of the recording, at most.
    pub rate_hz: f64,
    /// The instant the page shows first.
    pub start_s: f64,
    /// Why there, as the page says it.
    pub start_reason: String,
    /// The scored motion from report.json, when it says.
    pub motion_s: Option<[f64; 2]>,
    /// The fused joints.
    pub fused: JointTrack,
    /// Per fused frame.
    pub angles: AngleTracks,
    /// The camera's own skeleton (session clock), when the fuse output
    /// has one.
    pub kinect: Option<JointTrack>,
    /// Why there is no Kinect skeleton, when there is none.
    pub kinect_note: Option<String>,
    /// events.csv's rows within the times kept; none without the file.
    pub events: Vec<EventTick>,
}

/// What a live page is told at `GET /session.json`: follow `/frames`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LiveDescription<'a> {
    /// `"live"`.
    pub mode: &'static str,
    /// The stream's layout, as its `layout` event says it.
    pub layout: &'a ViewLayout,
}

impl<'a> LiveDescription<'a> {
    /// What a page following `layout`'s stream is told.
    pub fn new(layout: &'a ViewLayout) -> Self {
        Self {
            mode: "live",
            layout,
        }
    }
}

/// The fuse output read and thinned, before it is shaped for the page.
pub struct FusedOutput {
    /// The folder's name.
    pub name: String,
    /// The fused frames kept: their session times, s.
    pub times: Vec<f64>,
    /// One pose per time.
    pub poses: Vec<Pose>,
    /// Per [`REFERENCE_COLUMNS`] angle, per frame (degrees).
    pub angles: Vec<Vec<f64>>,
    /// Per angle, its angular velocity per frame (°/s), when angles.csv
    /// has the column.
    pub velocities: Vec<Option<Vec<f64>>>,
    /// kinect_skeleton.csv's frames kept, when there is one.
    pub kinect: Option<(Vec<f64>, Vec<Pose>)>,
    /// events.csv's rows within the times kept.
    pub events: Vec<EventMark>,
    /// report.json's scored motion, when it names one.
    pub motion_s: Option<[f64; 2]>,
}

impl FusedOutput {
    /// Reads `dir` (skeleton.csv and angles.csv; kinect_skeleton.csv,
    /// events.csv and report.json when there), keeping what lies within
    /// the options' times, at most `rate_hz` frames a second.
    pub fn read(dir: &Path, options: &RecordingOptions) -> Result<Self, RecordingError> {
        let (times, poses) = read_skeleton_csv(&dir.join("skeleton.csv"))?;
        let angles_path = dir.join("angles.csv");
        let table = read_angles_csv(&angles_path)?;
        if table.time_s.len() != times.len() {
            return Err(RecordingError::Invalid {
                path: angles_path,
                message: format!(
                    "{} rows, but skeleton.csv has {}: not one fuse run's output",
                    table.time_s.len(),
                    times.len()
                ),
            });
        }
        let window = options.from_s..=options.to_s;
        let keep = thin(&times, &window, options.rate_hz);
        if keep.is_empty() {
            return Err(RecordingError::Empty {
                from: options.from_s,
                to: options.to_s,
                first: times.first().copied().unwrap_or(f64::NAN),
                last: times.last().copied().unwrap_or(f64::NAN),
            });
        }
        let pick = |column: &[f64]| keep.iter().map(|&k| column[k]).collect::<Vec<f64>>();
        let angles = REFERENCE_COLUMNS
            .iter()
            // The reader requires the four: none is missing here.
            .map(|c| table.column(c).map(pick).unwrap_or_default())
            .collect();
        let velocities = REFERENCE_COLUMNS
            .iter()
            .map(|c| table.column(&velocity_column(c)).map(pick))
            .collect();
        let kinect_path = dir.join("kinect_skeleton.csv");
        let kinect = if kinect_path.exists() {
            let (t, p) = read_skeleton_csv(&kinect_path)?;
            let keep = thin(&t, &window, options.rate_hz);
            Some((
                keep.iter().map(|&k| t[k]).collect(),
                keep.iter().map(|&k| p[k]).collect(),
            ))
        } else {
            None
        };
        let events_path = dir.join("events.csv");
        let events = if events_path.exists() {
            read_event_marks(&events_path)?
                .into_iter()
                .filter(|e| window.contains(&e.time_s))
                .collect()
        } else {
            Vec::new()
        };
        let motion_s = read_motion_s(&dir.join("report.json"))?;
        Ok(Self {
            name: dir
                .canonicalize()
                .ok()
                .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
                .unwrap_or_default(),
            times: keep.iter().map(|&k| times[k]).collect(),
            poses: keep.iter().map(|&k| poses[k]).collect(),
            angles,
            velocities,
            kinect,
            events,
            motion_s,
        })
    }

    /// The frames as the paced stream (`/frames`) sends them.
    pub fn frames(&self) -> Vec<ViewFrame> {
        self.times
            .iter()
            .zip(&self.poses)
            .enumerate()
            .map(|(k, (t, pose))| {
                let at: Vec<f64> = self.angles.iter().map(|a| a[k]).collect();
                ViewFrame::new(*t, pose, &at)
            })
            .collect()
    }

    /// Where a viewer starts, and why: the scored motion report.json
    /// names; without it, the motion a while after the jumps' last
    /// landing in events.csv, as fuse finds it; else the first frame.
    pub fn start_s(&self) -> (f64, String) {
        let (first, last) = match (self.times.first(), self.times.last()) {
            (Some(f), Some(l)) => (*f, *l),
            _ => return (0.0, "no frames".into()),
        };
        let within = |t: f64| t.is_finite() && (first..=last).contains(&t);
        if let Some([from, _]) = self.motion_s.filter(|m| within(m[0])) {
            return (from, "the scored motion (report.json motion_s)".into());
        }
        if let Some(landing) = first_jumps_end(&self.events) {
            let t = landing + FuseOptions::default().motion_after_landing_s;
            if within(t) {
                return (t, "the motion after the jumps (events.csv landings)".into());
            }
        }
        (first, "the first frame".into())
    }

    /// Shaped for the page, to start at `speed`.
    pub fn recording(&self, layout: ViewLayout, speed: f64, rate_hz: f64) -> Recording {
        let (start_s, start_reason) = self.start_s();
        let tenths = |v: &[f64]| -> Vec<Option<f64>> {
            v.iter()
                .map(|a| a.is_finite().then(|| round_to(*a, 10.0)))
                .collect()
        };
        Recording {
            mode: "replay",
            name: self.name.clone(),
            layout,
            speed,
            rate_hz,
            start_s: round_to(start_s, 1000.0),
            start_reason,
            motion_s: self.motion_s,
            fused: JointTrack::new(&self.times, &self.poses),
            angles: AngleTracks {
                names: REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect(),
                deg: self.angles.iter().map(|a| tenths(a)).collect(),
                velocity_dps: self
                    .velocities
                    .iter()
                    .map(|v| v.as_deref().map(tenths))
                    .collect(),
            },
            kinect: self.kinect.as_ref().map(|(t, p)| JointTrack::new(t, p)),
            kinect_note: self
                .kinect
                .is_none()
                .then(|| "the fuse output has no kinect_skeleton.csv".to_string()),
            events: self.events.iter().cloned().map(EventTick::from).collect(),
        }
    }
}

/// angles.csv's velocity column for a flexion column.
fn velocity_column(flexion: &str) -> String {
    flexion.replace("_deg", "_velocity_dps")
}

/// The rows within `window`, at most `rate_hz` a second.
fn thin(times: &[f64], window: &std::ops::RangeInclusive<f64>, rate_hz: f64) -> Vec<usize> {
    let mut limit = RateLimit::new(rate_hz);
    (0..times.len())
        .filter(|&k| window.contains(&times[k]) && limit.admit(times[k]))
        .collect()
}

/// The last landing of the first run of landings (a protocol may jump
/// again at its end: those landings are not where the motion starts).
fn first_jumps_end(events: &[EventMark]) -> Option<f64> {
    // Jumps a few seconds apart are one run; the motion is longer.
    const GAP_S: f64 = 5.0;
    let mut landings: Vec<f64> = events
        .iter()
        .filter(|e| e.kind == "landing" && e.time_s.is_finite())
        .map(|e| e.time_s)
        .collect();
    landings.sort_by(f64::total_cmp);
    let mut end = *landings.first()?;
    for t in &landings[1..] {
        if t - end > GAP_S {
            break;
        }
        end = *t;
    }
    Some(end)
}

/// report.json's `motion_s`, when the file and the key are there.
fn read_motion_s(path: &Path) -> Result<Option<[f64; 2]>, RecordingError> {
    let text = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(SessionError::Io {
                path: path.to_path_buf(),
                source,
            }
            .into())
        }
    };
    let invalid = |message: String| RecordingError::Invalid {
        path: path.to_path_buf(),
        message,
    };
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| invalid(format!("not JSON: {e}")))?;
    let Some(motion) = json.get("motion_s") else {
        return Ok(None);
    };
    match motion.as_array().map(|a| a.as_slice()) {
        Some([a, b]) => match (a.as_f64(), b.as_f64()) {
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a <= b => Ok(Some([a, b])),
            _ => Err(invalid(format!(
                "motion_s is {motion}, expected [from, to] in seconds, from <= to"
            ))),
        },
        // `null`: the report has no scored motion.
        None if motion.is_null() => Ok(None),
        _ => Err(invalid(format!(
            "motion_s is {motion}, expected [from, to] in seconds"
        ))),
    }
}

/// `v` to the nearest `1 / per`.
fn round_to(v: f64, per: f64) -> f64 {
    (v * per).round() / per
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use skelfuse_core::eval::angles::AngleSeries;
    use skelfuse_io::results::angles_csv::write_angles_csv;
    use skelfuse_io::results::skeleton_csv::write_skeleton_csv;

    /// A fuse output of `seconds` at 100 Hz from t = 10 s; the right knee
    /// bends at 1°/s.
    fn output(dir: &Path, seconds: usize) {
        let times: Vec<f64> = (0..seconds * 100)
            .map(|k| 10.0 + k as f64 / 100.0)
            .collect();
        let mut pose = Pose::from_positions(std::array::from_fn(|k| {
            Vector3::new(0.001 * k as f64, 1.0, 2.5)
        }));
        pose.set(Joint::Head, None);
        write_skeleton_csv(&dir.join("skeleton.csv"), &times, &vec![pose; times.len()]).unwrap();
        let mut columns: Vec<(String, Vec<f64>)> = REFERENCE_COLUMNS
            .iter()
            .map(|c| (c.to_string(), times.iter().map(|t| t - 10.0).collect()))
            .collect();
        columns.push((
            velocity_column(REFERENCE_COLUMNS[0]),
            vec![1.0; times.len()],
        ));
        let series = AngleSeries {
            time_s: times,
            columns,
        };
        write_angles_csv(&dir.join("angles.csv"), &series).unwrap();
    }

    #[test]
    fn thinned_rounded_and_flat_starting_at_the_motion() {
        let dir = tempfile::tempdir().unwrap();
        output(dir.path(), 10);
        let options = RecordingOptions {
            from_s: 12.0,
            to_s: 18.0,
            rate_hz: 50.0,
        };
        let read = FusedOutput::read(dir.path(), &options).unwrap();
        assert_eq!(read.times.len(), 301, "12..=18 s at 50 Hz");
        assert_eq!(read.start_s().0, 12.0, "no report, no events: the first");
        let r = read.recording(ViewLayout::new(vec![]), 1.0, 50.0);
        assert_eq!(r.fused.joints_mm.len(), 301 * 45);
        assert_eq!(r.fused.joints_mm[..4], [None, None, None, Some(1)]);
        assert_eq!(r.fused.joints_mm[4..6], [Some(1000), Some(2500)]);
        assert_eq!(r.angles.deg[1][1], Some(2.0));
        assert!(r.angles.velocity_dps[0].is_some());
        assert!(r.angles.velocity_dps[1].is_none(), "no such column");
        assert!(r.kinect.is_none());
        assert!(r
            .kinect_note
            .as_deref()
            .unwrap()
            .contains("kinect_skeleton.csv"));
        let json = serde_json::to_string(&r).unwrap();
        assert!(
            json.contains(r#""time_s":[12.0,12.02,"#),
            "{}",
            &json[..300]
        );

        // The motion: report.json says where; else events.csv's landings.
        std::fs::write(
            dir.path().join("events.csv"),
            "time_s,kind,sensor\n13.0,landing,RS\n13.5,landing,LS\n19.5,landing,RS\n15.0,impact,RS\n",
        )
        .unwrap();
        let options = RecordingOptions {
            to_s: 20.0,
            ..options
        };
        let read = FusedOutput::read(dir.path(), &options).unwrap();
        assert_eq!(read.events.len(), 4);
        assert_eq!(read.start_s().0, 14.5, "after the first run of landings");
        std::fs::write(
            dir.path().join("report.json"),
            r#"{"motion_s": [16.0, 18.0]}"#,
        )
        .unwrap();
        let read = FusedOutput::read(dir.path(), &options).unwrap();
        assert_eq!(read.start_s().0, 16.0);
    }

    #[test]
    fn a_kinect_skeleton_is_read_and_bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        output(dir.path(), 2);
        let pose = Pose::from_positions([Vector3::new(0.0, 1.0, 2.0); Joint::COUNT]);
        let times: Vec<f64> = (0..60).map(|k| 10.0 + k as f64 / 30.0).collect();
        write_skeleton_csv(
            &dir.path().join("kinect_skeleton.csv"),
            &times,
            &vec![pose; 60],
        )
        .unwrap();
        let read = FusedOutput::read(dir.path(), &RecordingOptions::default()).unwrap();
        assert_eq!(read.kinect.as_ref().map(|k| k.0.len()), Some(60));
        let r = read.recording(ViewLayout::new(vec![]), 1.0, 50.0);
        assert_eq!(r.kinect.map(|k| k.joints_mm.len()), Some(60 * 45));
        assert!(r.kinect_note.is_none());

        for (file, text, expected) in [
            ("report.json", "{", "report.json: not JSON"),
            (
                "report.json",
                r#"{"motion_s": [2]}"#,
                "report.json: motion_s is [2]",
            ),
            ("kinect_skeleton.csv", "time_s\n", "kinect_skeleton.csv"),
            ("events.csv", "time_s,kind,sensor\n1,x\n", "events.csv"),
        ] {
            let dir = tempfile::tempdir().unwrap();
            output(dir.path(), 1);
            std::fs::write(dir.path().join(file), text).unwrap();
            let error = FusedOutput::read(dir.path(), &RecordingOptions::default())
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(error.contains(expected), "{file}: {error}");
        }
        let none = RecordingOptions {
            from_s: 100.0,
            ..RecordingOptions::default()
        };
        let error = FusedOutput::read(dir.path(), &none)
            .err()
            .unwrap()
            .to_string();
        assert!(error.contains("no frame between --from 100"), "{error}");
    }
}
