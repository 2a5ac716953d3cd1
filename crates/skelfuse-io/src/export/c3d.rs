//! C3D export: the fused result as `fused.c3d`, for the gait tools that
//! open C3D (Vicon Nexus, Mokka, Visual3D, OpenSim's C3D import). This
//! module owns the file's layout and what goes into it:
//!
//! - POINT rate: the fused output's rate (the IMU grid), first frame 1.
//! - The 15 fused joints as points labelled by their joint names
//!   (`right_knee`, ...), in millimetres, in the [`ExportFrame`] asked for:
//!   the lab frame (**z up**, x forward, floor at z = 0 under the feet at
//!   the stand; [`crate::export::lab_frame`]), POINT:X_SCREEN `+X` / Y_SCREEN `+Z`,
//!   or the camera frame (y up, `+X` / `+Y`). The map from the camera frame
//!   is in the SKELFUSE group (FRAME, ROTATION row by row, ORIGIN in mm). A
//!   joint unknown in a frame is written invalid (0, 0, 0 with residual -1,
//!   as Nexus writes a gap), never as a position.
//! - Long trials (65 535 frames or more, 4.3 min at 256 Hz) as C3D.org's
//!   reading rules and the readers take them: POINT:FRAMES the integer
//!   65 535 (ezc3d refuses a float there), POINT:LONG_FRAMES the count as a
//!   float, TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD the first and last
//!   frame as two 16-bit words, low word first (a 32-bit number, as Mokka's
//!   BTK and the `c3d` package read it; `c3dio` 0.8 weighs the high word
//!   65 535 and so comes one short, then takes LONG_FRAMES as the larger),
//!   and the header's last frame saturated at 65 535.
//! - No analog data unless asked ([`C3dAnalogChannel`]): ANALOG:USED 0 and
//!   ANALOG:RATE 0, as ezc3d and `c3d` write them (`c3d` refuses a rate
//!   without channels). With channels (`fuse --c3d-imu`), one sample per
//!   channel per frame (the analog rate equals the point rate, the raw
//!   IMUs' own), labels, units and descriptions in the ANALOG group.
//! - The knee and elbow angles as Plug-in-Gait-style pseudo-points
//!   `RKneeAngles`, `LKneeAngles`, `RElbowAngles`, `LElbowAngles`, declared
//!   in POINT:ANGLES, degrees: x is the flexion the report scores
//!   (`<joint>_flexion_deg`, the angle between the bones), y and z the
//!   abduction and rotation of equation 7's decomposition (Grood & Suntay
//!   `_gs_` for knees, ISB `_isb_` for elbows; signs as in
//!   [`skelfuse_core::angles::jcs`]: abduction/valgus and internal rotation or
//!   pronation positive on both sides). The decomposition's own flexion is
//!   not in the file: the bone-vector flexion is the one scored against the
//!   reference.
//! - Optionally events, laid out as Nexus writes them (EVENT and
//!   EVENT_CONTEXT groups; see [`C3dEvent`]).
//! - MANUFACTURER naming skelfuse and its version.
//!
//! The file is written here rather than through `c3dio`'s writer, which
//! (0.8) cannot mark a float point invalid (its residual word always comes
//! out positive, so readers would show the gap as a point at the origin),
//! writes EVENT:TIMES as one row instead of Nexus's (minutes, seconds)
//! pairs, overruns the header's 18 event slots and leaves out POINT:RATE
//! and POINT:SCALE. The layout follows the C3D manual and the Nexus files in
//! ../shared/data/c3d; `c3dio`, through [`crate::mocap::c3d::read_c3d`], reads the
//! result back in the tests.
//!
//! Time axis: frame `k` (first frame 1) is at `(k - 1) / rate` seconds,
//! Nexus's convention (its event times count from frame 1 at 0 s), so an
//! event at session time `t` is written at `t - t0`, `t0` being the first
//! output instant. `c3dio` itself keeps event times as stored, without a
//! convention of its own.

use std::path::Path;

use crate::atomic::{write_atomically, WriteError};
use crate::export::lab_frame::ExportFrame;
use crate::results::grid::{bracket, uniform_grid, GridError, UniformGrid};
use nalgebra::Vector3;

use skelfuse_core::eval::angles::AngleSeries;
use skelfuse_core::events::EventKind;
use skelfuse_core::imu::mag_reading;
use skelfuse_core::pipeline::EventRow;
use skelfuse_core::session::ImuSeries;
use skelfuse_core::skeleton::{Joint, Pose, Side};

/// The angle pseudo-points: label, then the angles.csv columns of x, y, z.
pub const ANGLE_POINTS: [(&str, [&str; 3]); 4] = [
    (
        "RKneeAngles",
        [
            "right_knee_flexion_deg",
            "right_knee_gs_abduction_deg",
            "right_knee_gs_rotation_deg",
        ],
    ),
    (
        "LKneeAngles",
        [
            "left_knee_flexion_deg",
            "left_knee_gs_abduction_deg",
            "left_knee_gs_rotation_deg",
        ],
    ),
    (
        "RElbowAngles",
        [
            "right_elbow_flexion_deg",
            "right_elbow_isb_abduction_deg",
            "right_elbow_isb_rotation_deg",
        ],
    ),
    (
        "LElbowAngles",
        [
            "left_elbow_flexion_deg",
            "left_elbow_isb_abduction_deg",
            "left_elbow_isb_rotation_deg",
        ],
    ),
];

/// The C3D header holds frame numbers as 16-bit words: a count above it
/// is a long trial.
const MAX_HEADER_FRAMES: usize = u16::MAX as usize;
/// POINT:FRAMES and LONG_FRAMES are float32s: whole frame counts are exact
/// up to 2^24 (18 h at 256 Hz).
const MAX_FRAMES: usize = 1 << 24;
/// A parameter's dimensions are bytes: at most 255 labels or events.
const MAX_DIMENSION: usize = u8::MAX as usize;
/// The most events a file's EVENT group holds (its parameters' dimensions
/// are bytes); a longer session's are in events.csv.
pub const MAX_EVENTS: usize = MAX_DIMENSION;

/// Why the fused result cannot become a C3D file.
#[derive(Debug, thiserror::Error)]
pub enum C3dExportError {
    /// The data cannot be written as C3D (too few or non-uniform frames, a missing angle column, too many events or labels for a parameter); the message says which.
    #[error("C3D export: {0}")]
    Data(String),
    /// The file could not be written atomically.
    #[error(transparent)]
    Write(#[from] WriteError),
}

fn data_error(reason: impl Into<String>) -> C3dExportError {
    C3dExportError::Data(reason.into())
}

/// The event context, as Nexus names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventContext {
    /// An event of no particular side (landing, impact, ball contact, or a gait event of an unknown side).
    General,
    /// An event of the left leg.
    Left,
    /// An event of the right leg.
    Right,
}

impl EventContext {
    /// The context as Nexus writes it: `General`, `Left` or `Right`.
    pub const fn as_str(self) -> &'static str {
        match self {
            EventContext::General => "General",
            EventContext::Left => "Left",
            EventContext::Right => "Right",
        }
    }
}

/// One event for the file: gait events as Nexus labels them (`Foot
/// Strike`, `Foot Off`, context the leg), others (landing, impact,
/// ball_contact) context `General` with their events.csv kind as label.
#[derive(Debug, Clone, PartialEq)]
pub struct C3dEvent {
    /// Session clock, seconds (as in events.csv).
    pub time_s: f64,
    /// The side the event belongs to (EVENT:CONTEXTS).
    pub context: EventContext,
    /// EVENT:LABELS entry, e.g. `Foot Strike`, `Foot Off`, or the events.csv kind.
    pub label: String,
    /// EVENT:DESCRIPTIONS entry, a sentence on what the event is.
    pub description: String,
    /// Nexus's icon: 1 foot strike, 2 foot off, 0 a general event.
    pub icon_id: i16,
}

impl C3dEvent {
    /// The event of an events.csv row; `side` is the side of the row's
    /// sensor (`None` for the torso or an unknown sensor), which gives a
    /// gait event its context.
    pub fn from_row(row: &EventRow, side: Option<Side>) -> Self {
        let e = &row.event;
        let gait = |label: &str, description: &str, icon_id| {
            let context = match side {
                Some(Side::Right) => EventContext::Right,
                Some(Side::Left) => EventContext::Left,
                None => EventContext::General,
            };
            C3dEvent {
                time_s: e.time_s,
                context,
                label: label.to_string(),
                description: description.to_string(),
                icon_id,
            }
        };
        match e.kind {
            EventKind::InitialContact => gait(
                "Foot Strike",
                "The instant the foot strikes the ground (skelfuse, shank sensor)",
                1,
            ),
            EventKind::ToeOff => gait(
                "Foot Off",
                "The instant the foot leaves the ground (skelfuse, shank sensor)",
                2,
            ),
            kind => C3dEvent {
                time_s: e.time_s,
                context: EventContext::General,
                label: kind.as_str().to_string(),
                description: format!("skelfuse {} on sensor {}", kind.as_str(), e.sensor),
                icon_id: 0,
            },
        }
    }
}

/// One analog channel: raw samples on their own times (session clock),
/// resampled linearly onto the point frames; NaN where the recording has
/// no sample within two frames (a radio drop-out).
#[derive(Debug, Clone)]
pub struct C3dAnalogChannel<'a> {
    /// E.g. `RF_ACC_X`.
    pub label: String,
    /// E.g. `m/s^2`.
    pub unit: String,
    /// What the channel measures, for ANALOG:DESCRIPTIONS.
    pub description: String,
    /// The channel's sample times, s, session clock.
    pub time_s: &'a [f64],
    /// The channel's samples at `time_s`, in `unit`.
    pub values: Vec<f64>,
}

/// A sensor's raw signals as analog channels `<NAME>_ACC_X` ... (specific
/// force, m/s^2), `<NAME>_GYR_X` ... (angular rate, rad/s) and, when every
/// sample has one, `<NAME>_MAG_X` ... (uT), in the sensor's own axes;
/// `time_s` is each sample's time on the session clock.
pub fn imu_channels<'a>(
    name: &str,
    time_s: &'a [f64],
    series: &ImuSeries,
) -> Vec<C3dAnalogChannel<'a>> {
    let samples = &series.samples;
    let mut signals: Vec<(&str, &str, &str, Vec<Vector3<f64>>)> = vec![
        (
            "ACC",
            "m/s^2",
            "specific force",
            samples.iter().map(|s| s.acc).collect(),
        ),
        (
            "GYR",
            "rad/s",
            "angular rate",
            samples.iter().map(|s| s.gyr).collect(),
        ),
    ];
    let readings = series.mag.as_ref();
    if let Some(mag) = readings.and_then(|m| m.iter().map(mag_reading).collect::<Option<Vec<_>>>())
    {
        signals.push(("MAG", "uT", "magnetic field", mag));
    }
    let mut channels = Vec::new();
    for (kind, unit, what, values) in signals {
        for (axis, label) in ["X", "Y", "Z"].iter().enumerate() {
            channels.push(C3dAnalogChannel {
                label: format!("{name}_{kind}_{label}"),
                unit: unit.to_string(),
                description: format!("sensor {name} {what}, sensor {label} axis"),
                time_s,
                values: values.iter().map(|v| v[axis]).collect(),
            });
        }
    }
    channels
}

/// What goes into the file beside the joints and angles.
#[derive(Debug, Clone)]
pub struct C3dContent<'a> {
    /// Events for the EVENT group; `None` writes no EVENT group.
    pub events: Option<&'a [C3dEvent]>,
    /// The frame the points are written in.
    pub frame: ExportFrame,
    /// Analog channels (none: no analog data).
    pub analog: &'a [C3dAnalogChannel<'a>],
}

impl Default for C3dContent<'_> {
    fn default() -> Self {
        C3dContent {
            events: None,
            frame: ExportFrame::camera(),
            analog: &[],
        }
    }
}

/// A C3D file built in memory: everything that can fail on the data has
/// failed before a byte reaches the disk.
#[derive(Debug, Clone)]
pub struct C3dFile {
    bytes: Vec<u8>,
    /// The POINT rate written, Hz.
    pub rate_hz: f64,
    /// Number of POINT frames written.
    pub frames: usize,
    /// Whether the output grid was not uniform and was resampled.
    pub resampled: bool,
}

impl C3dFile {
    /// The file's bytes, as [`C3dFile::write`] writes them.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// Writes the file atomically (a failed write leaves nothing behind).
    pub fn write(&self, path: &Path) -> Result<(), WriteError> {
        write_atomically(path, |out| out.write_all(&self.bytes))
    }
}

/// The fused result as a C3D file: joint positions at `time_s` (session
/// clock, metres, camera frame) in `content.frame`, the angle columns of
/// `angles` on the same grid, and, with events, the EVENT group.
///
/// The grid is expected uniform (the fusion's is). If it is not, every
/// series is resampled linearly to the median step from the first instant
/// (a joint unknown at either neighbour stays unknown) and
/// [`C3dFile::resampled`] says so: C3D has one rate and no time column.
pub fn fused_c3d(
    time_s: &[f64],
    skeleton: &[Pose],
    angles: &AngleSeries,
    content: &C3dContent<'_>,
) -> Result<C3dFile, C3dExportError> {
    let frame = &content.frame;
    if skeleton.len() != time_s.len() || angles.time_s.len() != time_s.len() {
        return Err(data_error(format!(
            "{} times, {} poses and {} angle rows do not match",
            time_s.len(),
            skeleton.len(),
            angles.time_s.len()
        )));
    }
    let UniformGrid { step, resample_to } = uniform_grid(time_s).map_err(|e| match e {
        GridError::TooFew(n) => data_error(format!(
            "{n} output frames: a C3D file needs at least two to have a rate"
        )),
        GridError::BadTime(_) => data_error("the output times are not finite and increasing"),
    })?;
    let uniform = resample_to.is_none();
    let t0 = time_s[0];
    let grid: Vec<f64> = resample_to.unwrap_or_else(|| time_s.to_vec());
    let frames = grid.len();
    if frames > MAX_FRAMES {
        return Err(data_error(format!(
            "{frames} frames: a C3D file's frame count (a float32) is exact up to {MAX_FRAMES}"
        )));
    }
    // The rate from the whole span, not one step, so the last frame's time
    // is right to the rounding of the grid.
    let rate_hz = (frames - 1) as f64 / (grid[frames - 1] - t0);

    let mut columns: Vec<Vec<Option<[f64; 3]>>> = Vec::with_capacity(Joint::COUNT + 4);
    for joint in Joint::ALL {
        let known: Vec<Option<[f64; 3]>> = skeleton
            .iter()
            .map(|pose| {
                pose.position(joint)
                    .filter(|p| p.iter().all(|c| c.is_finite()))
                    .map(|p| {
                        let p = frame.point(&p) * 1000.0;
                        [p.x, p.y, p.z]
                    })
            })
            .collect();
        columns.push(if uniform {
            known
        } else {
            resample_points(time_s, &known, &grid, step)
        });
    }
    for (label, names) in ANGLE_POINTS {
        let axes = names
            .map(|name| {
                angles
                    .column(name)
                    .ok_or_else(|| data_error(format!("{label}: the angles have no column {name}")))
            })
            .into_iter()
            .collect::<Result<Vec<_>, _>>()?;
        let axes: Vec<Vec<f64>> = axes
            .into_iter()
            .map(|v| match uniform {
                true => v.to_vec(),
                false => resample_values(time_s, v, &grid, step),
            })
            .collect();
        // A pseudo-point has one residual for its three angles, so a frame
        // with any of them unknown is a gap as a whole.
        columns.push(
            (0..frames)
                .map(|k| {
                    let v = [axes[0][k], axes[1][k], axes[2][k]];
                    v.iter().all(|c| c.is_finite()).then_some(v)
                })
                .collect(),
        );
    }
    let mut labels: Vec<String> = Joint::ALL.iter().map(|j| j.as_str().to_string()).collect();
    labels.extend(ANGLE_POINTS.iter().map(|(l, _)| l.to_string()));
    let events: Option<Vec<C3dEvent>> = content.events.map(|e| {
        e.iter()
            .map(|e| C3dEvent {
                time_s: e.time_s - t0,
                ..e.clone()
            })
            .collect()
    });
    let analog: Vec<AnalogColumn> = content
        .analog
        .iter()
        .map(|c| AnalogColumn {
            label: c.label.clone(),
            unit: c.unit.clone(),
            description: c.description.clone(),
            values: resample_analog(c.time_s, &c.values, &grid, step),
        })
        .collect();
    let bytes = layout(
        rate_hz,
        &labels,
        &columns,
        &Extras {
            events: events.as_deref(),
            frame,
            analog: &analog,
        },
    )?;
    Ok(C3dFile {
        bytes,
        rate_hz,
        frames,
        resampled: !uniform,
    })
}

/// Linear interpolation of angles; NaN where a neighbour is NaN.
fn resample_values(time_s: &[f64], values: &[f64], at: &[f64], step: f64) -> Vec<f64> {
    at.iter()
        .map(|&x| match bracket(time_s, x, step) {
            Some((a, b, f)) => values[a] + (values[b] - values[a]) * f,
            None => f64::NAN,
        })
        .collect()
}

/// Linear interpolation of a raw signal onto the frames; NaN where the
/// neighbours are more than two frames apart or outside the recording.
fn resample_analog(time_s: &[f64], values: &[f64], at: &[f64], step: f64) -> Vec<f64> {
    at.iter()
        .map(|&x| match bracket(time_s, x, step) {
            Some((a, b, f)) if time_s[b] - time_s[a] <= 2.0 * step => {
                values[a] + (values[b] - values[a]) * f
            }
            _ => f64::NAN,
        })
        .collect()
}

/// Linear interpolation of positions; unknown where a neighbour is.
fn resample_points(
    time_s: &[f64],
    values: &[Option<[f64; 3]>],
    at: &[f64],
    step: f64,
) -> Vec<Option<[f64; 3]>> {
    at.iter()
        .map(|&x| {
            let (a, b, f) = bracket(time_s, x, step)?;
            let (a, b) = (values[a]?, values[b]?);
            Some(std::array::from_fn(|c| a[c] + (b[c] - a[c]) * f))
        })
        .collect()
}

// ---- the bytes ----

/// Float data; the magnitude scales residuals only, and every residual
/// written is 0 (valid) or -1 (invalid).
const POINT_SCALE: f32 = -1.0;
const PROCESSOR_INTEL: u8 = 84;
const BLOCK: usize = 512;

/// One parameter's type and data, little-endian (Intel).
enum Data {
    Chars(Vec<u8>),
    Bytes(Vec<u8>),
    Ints(Vec<i16>),
    Floats(Vec<f32>),
}

struct Param {
    group: i8,
    name: &'static str,
    dims: Vec<usize>,
    data: Data,
}

fn int(group: i8, name: &'static str, v: i16) -> Param {
    Param {
        group,
        name,
        dims: vec![],
        data: Data::Ints(vec![v]),
    }
}

fn float(group: i8, name: &'static str, v: f32) -> Param {
    Param {
        group,
        name,
        dims: vec![],
        data: Data::Floats(vec![v]),
    }
}

/// One string (dimensions: its length).
fn text(group: i8, name: &'static str, s: &str) -> Param {
    let s = if s.is_empty() { " " } else { s };
    Param {
        group,
        name,
        dims: vec![s.len()],
        data: Data::Chars(s.as_bytes().to_vec()),
    }
}

/// Strings padded with spaces to a common width (dimensions: width, count).
fn texts<S: AsRef<str>>(group: i8, name: &'static str, list: &[S], min_width: usize) -> Param {
    let width = list
        .iter()
        .map(|s| s.as_ref().len())
        .max()
        .unwrap_or(0)
        .max(min_width)
        .max(1);
    let mut bytes = Vec::with_capacity(width * list.len());
    for s in list {
        bytes.extend(s.as_ref().as_bytes());
        bytes.resize(bytes.len() + width - s.as_ref().len(), b' ');
    }
    Param {
        group,
        name,
        dims: vec![width, list.len()],
        data: Data::Chars(bytes),
    }
}

const POINT: i8 = 1;
const ANALOG: i8 = 2;
const TRIAL: i8 = 3;
const MANUFACTURER: i8 = 4;
const EVENT_CONTEXT: i8 = 5;
const EVENT: i8 = 6;

const SKELFUSE: i8 = 7;

/// An analog channel on the point frames.
struct AnalogColumn {
    label: String,
    unit: String,
    description: String,
    values: Vec<f64>,
}

/// What [`layout`] writes beside the points.
struct Extras<'a> {
    events: Option<&'a [C3dEvent]>,
    frame: &'a ExportFrame,
    analog: &'a [AnalogColumn],
}

/// A frame number or count as TRIAL's two 16-bit words, low word first.
fn field_words(n: usize) -> Vec<i16> {
    vec![
        (n & 0xFFFF) as u16 as i16,
        ((n >> 16) & 0xFFFF) as u16 as i16,
    ]
}

/// The whole file: header, parameter blocks, frames.
fn layout(
    rate_hz: f64,
    labels: &[String],
    columns: &[Vec<Option<[f64; 3]>>],
    extras: &Extras<'_>,
) -> Result<Vec<u8>, C3dExportError> {
    let frames = columns.first().map_or(0, Vec::len);
    let long = frames >= MAX_HEADER_FRAMES;
    let rate = rate_hz as f32;
    let analog = extras.analog;
    let frame = extras.frame;
    let angle_labels: Vec<&str> = ANGLE_POINTS.iter().map(|(l, _)| *l).collect();
    let mut groups: Vec<(i8, &str, &str)> = vec![
        (POINT, "POINT", "3-D point parameters"),
        (ANALOG, "ANALOG", "Analog data parameters"),
        (TRIAL, "TRIAL", "Trial information"),
        (MANUFACTURER, "MANUFACTURER", "Software that wrote the file"),
        (
            SKELFUSE,
            "SKELFUSE",
            "p = ROTATION*(p_camera - ORIGIN): the points' frame from skelfuse's camera frame",
        ),
    ];
    // A long trial's POINT:FRAMES is 65 535 (0xFFFF), the integer ezc3d
    // writes and requires (it refuses a float), which C3D.org's reading
    // rules take as "see LONG_FRAMES and TRIAL" for the count.
    let point_frames = int(POINT, "FRAMES", frames.min(MAX_HEADER_FRAMES) as u16 as i16);
    let (x_screen, y_screen) = match frame.up_axis {
        2 => ("+X", "+Z"),
        _ => ("+X", "+Y"),
    };
    let space = match frame.up_axis {
        2 => "z up",
        _ => "y up",
    };
    let mut params = vec![
        int(POINT, "USED", labels.len() as i16),
        point_frames,
        // DATA_START is filled in once the parameter blocks are counted.
        int(POINT, "DATA_START", 0),
        float(POINT, "SCALE", POINT_SCALE),
        float(POINT, "RATE", rate),
        text(POINT, "UNITS", "mm"),
        text(POINT, "ANGLE_UNITS", "deg"),
        text(POINT, "X_SCREEN", x_screen),
        text(POINT, "Y_SCREEN", y_screen),
        texts(POINT, "LABELS", labels, 0),
        texts(
            POINT,
            "DESCRIPTIONS",
            &descriptions(labels, frame.name, space),
            0,
        ),
        texts(POINT, "ANGLES", &angle_labels, 0),
    ];
    if long {
        params.push(float(POINT, "LONG_FRAMES", frames as f32));
    }
    params.extend(analog_params(analog, rate));
    params.extend([
        Param {
            group: TRIAL,
            name: "ACTUAL_START_FIELD",
            dims: vec![2],
            data: Data::Ints(field_words(1)),
        },
        Param {
            group: TRIAL,
            name: "ACTUAL_END_FIELD",
            dims: vec![2],
            data: Data::Ints(field_words(frames)),
        },
        float(TRIAL, "CAMERA_RATE", rate),
        text(MANUFACTURER, "COMPANY", "skelfuse"),
        text(MANUFACTURER, "SOFTWARE", "skelfuse"),
        text(MANUFACTURER, "VERSION_LABEL", env!("CARGO_PKG_VERSION")),
        text(SKELFUSE, "FRAME", frame.name),
        Param {
            group: SKELFUSE,
            name: "ROTATION",
            // Row by row: ROTATION[j][i] in C3D's first-index-fastest order
            // is the matrix's row i, column j.
            dims: vec![3, 3],
            data: Data::Floats(
                frame
                    .rotation
                    .matrix()
                    .transpose()
                    .iter()
                    .map(|&v| v as f32)
                    .collect(),
            ),
        },
        Param {
            group: SKELFUSE,
            name: "ORIGIN",
            dims: vec![3],
            data: Data::Floats(
                frame
                    .origin_m
                    .iter()
                    .map(|&v| (v * 1000.0) as f32)
                    .collect(),
            ),
        },
        text(SKELFUSE, "ORIGIN_UNITS", "mm"),
    ]);
    if let Some(events) = extras.events {
        groups.push((EVENT_CONTEXT, "EVENT_CONTEXT", "Event context parameters"));
        groups.push((EVENT, "EVENT", "Event parameters"));
        params.extend(event_params(events)?);
    }
    for p in &params {
        if let Some(d) = p.dims.iter().find(|&&d| d > MAX_DIMENSION) {
            return Err(data_error(format!(
                "{}: {d} entries, a C3D parameter holds at most {MAX_DIMENSION}",
                p.name
            )));
        }
    }
    let mut section = parameter_section(&groups, &params, 0);
    let blocks = section.len().div_ceil(BLOCK);
    if blocks > usize::from(u8::MAX) {
        return Err(data_error("the parameters need more than 255 blocks"));
    }
    let data_start = 2 + blocks;
    section = parameter_section(&groups, &params, data_start as i16);
    section[2] = blocks as u8;
    section.resize(blocks * BLOCK, 0);

    let mut bytes = header(labels.len(), analog.len(), frames, rate, data_start);
    bytes.extend(section);
    bytes.reserve(frames * (columns.len() * 16 + analog.len() * 4));
    for k in 0..frames {
        for column in columns {
            let (p, residual) = match column[k] {
                Some(p) => (p.map(|c| c as f32), 0.0f32),
                None => ([0.0; 3], -1.0),
            };
            for v in p.into_iter().chain([residual]) {
                bytes.extend(v.to_le_bytes());
            }
        }
        for channel in analog {
            bytes.extend((channel.values[k] as f32).to_le_bytes());
        }
    }
    let padded = bytes.len().div_ceil(BLOCK) * BLOCK;
    bytes.resize(padded, 0);
    Ok(bytes)
}

/// The ANALOG group: empty with rate 0 when there are no channels (a rate
/// without channels is "inconsistent" to the `c3d` package); otherwise one
/// sample per frame, unscaled floats.
fn analog_params(analog: &[AnalogColumn], point_rate: f32) -> Vec<Param> {
    let mut params = vec![
        int(ANALOG, "USED", analog.len() as i16),
        float(
            ANALOG,
            "RATE",
            if analog.is_empty() { 0.0 } else { point_rate },
        ),
        float(ANALOG, "GEN_SCALE", 1.0),
    ];
    if analog.is_empty() {
        return params;
    }
    let n = analog.len();
    let strings = |f: fn(&AnalogColumn) -> &str| analog.iter().map(f).collect::<Vec<_>>();
    params.extend([
        texts(ANALOG, "LABELS", &strings(|c| &c.label), 0),
        texts(ANALOG, "DESCRIPTIONS", &strings(|c| &c.description), 0),
        texts(ANALOG, "UNITS", &strings(|c| &c.unit), 0),
        Param {
            group: ANALOG,
            name: "SCALE",
            dims: vec![n],
            data: Data::Floats(vec![1.0; n]),
        },
        Param {
            group: ANALOG,
            name: "OFFSET",
            dims: vec![n],
            data: Data::Ints(vec![0; n]),
        },
        text(ANALOG, "FORMAT", "SIGNED"),
    ]);
    params
}

fn descriptions(labels: &[String], frame: &str, space: &str) -> Vec<String> {
    labels
        .iter()
        .map(|l| match ANGLE_POINTS.iter().find(|(a, _)| a == l) {
            Some(_) => "flexion, abduction, rotation (deg)".to_string(),
            None => format!("fused joint position ({frame} frame, {space})"),
        })
        .collect()
}

/// EVENT and EVENT_CONTEXT as Nexus writes them (contexts General, Left,
/// Right with Nexus's colours; times as (minutes, seconds) with minutes 0).
fn event_params(events: &[C3dEvent]) -> Result<Vec<Param>, C3dExportError> {
    if events.len() > MAX_DIMENSION {
        return Err(data_error(format!(
            "{} events: a C3D EVENT group holds at most {MAX_DIMENSION}",
            events.len()
        )));
    }
    let mut params = vec![
        int(EVENT_CONTEXT, "USED", 3),
        Param {
            group: EVENT_CONTEXT,
            name: "ICON_IDS",
            dims: vec![3],
            data: Data::Ints(vec![0, 1, 2]),
        },
        texts(EVENT_CONTEXT, "LABELS", &["General", "Left", "Right"], 16),
        texts(
            EVENT_CONTEXT,
            "DESCRIPTIONS",
            &["For other events", "Left side", "Right side"],
            32,
        ),
        Param {
            group: EVENT_CONTEXT,
            name: "COLOURS",
            dims: vec![3, 3],
            data: Data::Ints(vec![255, 164, 0, 255, 0, 0, 0, 255, 0]),
        },
        int(EVENT, "USED", events.len() as i16),
    ];
    if events.is_empty() {
        return Ok(params);
    }
    let n = events.len();
    let strings = |f: fn(&C3dEvent) -> String| events.iter().map(f).collect::<Vec<_>>();
    params.extend([
        texts(
            EVENT,
            "CONTEXTS",
            &strings(|e| e.context.as_str().into()),
            16,
        ),
        texts(EVENT, "LABELS", &strings(|e| e.label.clone()), 32),
        texts(
            EVENT,
            "DESCRIPTIONS",
            &strings(|e| e.description.clone()),
            0,
        ),
        // No subject name is known; Nexus shows such events on the trial.
        texts(EVENT, "SUBJECTS", &strings(|_| String::new()), 1),
        Param {
            group: EVENT,
            name: "TIMES",
            dims: vec![2, n],
            data: Data::Floats(events.iter().flat_map(|e| [0.0, e.time_s as f32]).collect()),
        },
        Param {
            group: EVENT,
            name: "ICON_IDS",
            dims: vec![n],
            data: Data::Ints(events.iter().map(|e| e.icon_id).collect()),
        },
        Param {
            group: EVENT,
            name: "GENERIC_FLAGS",
            dims: vec![n],
            data: Data::Bytes(vec![0; n]),
        },
    ]);
    Ok(params)
}

/// The parameter section from its first byte; POINT:DATA_START set to
/// `data_start`.
fn parameter_section(groups: &[(i8, &str, &str)], params: &[Param], data_start: i16) -> Vec<u8> {
    let mut records: Vec<Vec<u8>> = Vec::new();
    for &(id, name, description) in groups {
        let mut r = vec![name.len() as u8, (-id) as u8];
        r.extend(name.as_bytes());
        r.extend(((2 + 1 + description.len()) as i16).to_le_bytes());
        r.push(description.len() as u8);
        r.extend(description.as_bytes());
        records.push(r);
    }
    for p in params {
        let (kind, mut data): (i8, Vec<u8>) = match &p.data {
            Data::Chars(b) => (-1, b.clone()),
            Data::Bytes(b) => (1, b.clone()),
            Data::Ints(v) => (2, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
            Data::Floats(v) => (4, v.iter().flat_map(|x| x.to_le_bytes()).collect()),
        };
        if p.group == POINT && p.name == "DATA_START" {
            data = data_start.to_le_bytes().to_vec();
        }
        let mut r = vec![p.name.len() as u8, p.group as u8];
        r.extend(p.name.as_bytes());
        let next = 2 + 1 + 1 + p.dims.len() + data.len() + 1;
        r.extend((next as i16).to_le_bytes());
        r.push(kind as u8);
        r.push(p.dims.len() as u8);
        r.extend(p.dims.iter().map(|&d| d as u8));
        r.extend(data);
        // No descriptions: the names are the standard ones.
        r.push(0);
        records.push(r);
    }
    // The last record points nowhere: that ends the section for readers.
    if let Some(last) = records.last_mut() {
        let at = 2 + usize::from(last[0]);
        last[at..at + 2].copy_from_slice(&0i16.to_le_bytes());
    }
    let mut section = vec![1, 0x50, 0, PROCESSOR_INTEL];
    for r in records {
        section.extend(r);
    }
    section
}

/// The 512-byte header: float data, one analog sample per channel and
/// frame, no header events (Nexus too keeps its events in the parameters;
/// the 12345 key says the header could hold labelled ones). The last frame
/// saturates at 65 535: a long trial's count is in the parameters.
fn header(points: usize, channels: usize, frames: usize, rate: f32, data_start: usize) -> Vec<u8> {
    let mut h = vec![0u8; BLOCK];
    let mut word =
        |index: usize, v: u16| h[2 * index..2 * index + 2].copy_from_slice(&v.to_le_bytes());
    word(0, 0x5002);
    word(1, points as u16);
    word(2, channels as u16);
    word(3, 1);
    word(4, frames.min(MAX_HEADER_FRAMES) as u16);
    word(5, 0);
    word(8, data_start as u16);
    word(9, u16::from(channels > 0));
    word(149, 12345);
    word(150, 0);
    h[12..16].copy_from_slice(&POINT_SCALE.to_le_bytes());
    h[20..24].copy_from_slice(&rate.to_le_bytes());
    h
}
