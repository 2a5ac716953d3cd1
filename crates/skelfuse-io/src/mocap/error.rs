//! What the motion-capture readers share: their error type [`MocapError`]
//! (all three; [`crate::mocap::c3d`], being binary, has no lines and uses `Io` and
//! `Structure`), and for the text formats ([`crate::mocap::bvh`],
//! [`crate::mocap::asf_amc`]) the length-unit choice [`Units`] and its detection
//! from the skeleton's height, the single-axis rotations both build their
//! Euler angles from, reading a file's text, and posing a skeleton into a
//! [`MotionClip`].
//!
//! Unit detection follows the CMU FAQ (mocap.cs.cmu.edu/faqs.php, "How do I
//! convert the lengths used in the asf/amc files into meters?": multiply by
//! (1.0/0.45)·2.54/100 = 0.056444) for the CMU unit, plus the usual metre,
//! centimetre, inch and millimetre scales of BVH exporters.

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use thiserror::Error;

use crate::mocap::clip::MotionClip;

/// Why a motion-capture file could not be read. Every variant names the
/// file; syntax errors also name the 1-based line and the offending token.
#[derive(Debug, Error)]
pub enum MocapError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file's name, as the message shows it.
        file: String,
        /// The underlying I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A problem at one place in the text, e.g.
    /// `131_01.bvh line 188: expected 96 numbers per frame, found 95`.
    #[error("{file} line {line}: {message}")]
    Syntax {
        /// The file's name, as the message shows it.
        file: String,
        /// The 1-based line number.
        line: usize,
        /// What is wrong on the line, with the offending token.
        message: String,
    },
    /// A problem with the file as a whole (a bone without a parent, a
    /// frame count that disagrees with the header, a bad unit scale).
    #[error("{file}: {message}")]
    Structure {
        /// The file, as named to the reader.
        file: String,
        /// What is wrong with its structure.
        message: String,
    },
}

impl MocapError {
    pub(crate) fn syntax(file: &str, line: usize, message: impl Into<String>) -> Self {
        MocapError::Syntax {
            file: file.to_string(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn structure(file: &str, message: impl Into<String>) -> Self {
        MocapError::Structure {
            file: file.to_string(),
            message: message.into(),
        }
    }
}

/// How to turn file lengths into metres.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Units {
    /// BVH: choose the scale from the skeleton's rest-pose height. ASF: use
    /// `:units length` when present (Acclaim: file unit = 1/length inch),
    /// else the height as for BVH. The decision goes into `unit_note`.
    #[default]
    Detect,
    /// Force this many metres per file unit (must be finite and > 0).
    MetresPerUnit(f64),
}

/// Metres per CMU length unit: `:units length 0.45` means 1 unit = 1/0.45 in.
pub const CMU_METRES_PER_UNIT: f64 = 0.0254 / 0.45;

/// Heights (m) accepted as an adult's. The readers measure the rest pose's
/// joint-to-joint vertical span (lowest foot joint to head end), which runs
/// 5–10 cm short of standing height (no sole, no crown above the head
/// joint), so the lower bound sits 0.1 m below the 1.4 m of a short adult.
pub const PLAUSIBLE_SPAN_M: (f64, f64) = (1.3, 2.1);

/// The typical span the detector aims for when no candidate is plausible.
const TYPICAL_SPAN_M: f64 = 1.65;

/// The scales BVH and Acclaim files are written in, largest first.
const CANDIDATES: [(f64, &str); 5] = [
    (1.0, "metres"),
    (0.0254, "inches"),
    (CMU_METRES_PER_UNIT, "CMU units (1/0.45 inch)"),
    (0.01, "centimetres"),
    (0.001, "millimetres"),
];

fn plausible(span_m: f64) -> bool {
    (PLAUSIBLE_SPAN_M.0..=PLAUSIBLE_SPAN_M.1).contains(&span_m)
}

/// Resolves `units` for a skeleton whose rest pose spans `span_units`
/// vertically: the metres per unit and a note saying how it was decided.
pub(crate) fn resolve_units(
    file: &str,
    units: Units,
    span_units: f64,
) -> Result<(f64, String), MocapError> {
    match units {
        Units::MetresPerUnit(m) => {
            let m = checked_scale(file, m)?;
            Ok((m, forced_note(m, span_units)))
        }
        Units::Detect => Ok(detect_from_span(span_units)),
    }
}

pub(crate) fn checked_scale(file: &str, m: f64) -> Result<f64, MocapError> {
    if m.is_finite() && m > 0.0 {
        Ok(m)
    } else {
        Err(MocapError::structure(
            file,
            format!("metres per unit must be finite and > 0, got {m}"),
        ))
    }
}

fn forced_note(m: f64, span_units: f64) -> String {
    format!(
        "{m} m/unit as given by the caller; {}",
        span_words(span_units * m)
    )
}

/// The rest-pose height in words, with a warning when it is not an adult's.
pub(crate) fn span_words(span_m: f64) -> String {
    if plausible(span_m) {
        format!("rest-pose height {span_m:.3} m")
    } else {
        format!(
            "WARNING: rest-pose height {span_m:.3} m is outside the plausible {}–{} m",
            PLAUSIBLE_SPAN_M.0, PLAUSIBLE_SPAN_M.1
        )
    }
}

/// Picks the candidate scale giving a plausible height; when none does
/// (a child, a partial skeleton), the one nearest a typical height in ratio,
/// with a warning. The candidates are ≥ 2.2× apart and the window is 1.6×
/// wide, so at most one is ever plausible.
pub(crate) fn detect_from_span(span_units: f64) -> (f64, String) {
    if !(span_units.is_finite() && span_units > 0.0) {
        return (
            1.0,
            "WARNING: skeleton has no vertical extent; assumed metres".to_string(),
        );
    }
    let nearest = |&&(m, _): &&(f64, &str)| (span_units * m / TYPICAL_SPAN_M).ln().abs();
    let (m, name) = CANDIDATES
        .iter()
        .find(|(m, _)| plausible(span_units * m))
        .or_else(|| {
            CANDIDATES
                .iter()
                .min_by(|a, b| nearest(a).total_cmp(&nearest(b)))
        })
        .copied()
        .unwrap_or((1.0, "metres"));
    let note = format!(
        "detected {name} ({m:.6} m/unit) from the rest-pose height of {span_units:.3} units; {}",
        span_words(span_units * m)
    );
    (m, note)
}

/// The vertical (y) extent of a set of points: the height of a y-up pose.
pub(crate) fn vertical_span(points: &[Vector3<f64>]) -> f64 {
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    if hi >= lo {
        hi - lo
    } else {
        0.0
    }
}

/// A file's name for messages and its whole text; the error names the file.
pub(crate) fn read_text(path: &Path) -> Result<(String, String), MocapError> {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((name, text)),
        Err(source) => Err(MocapError::Io { file: name, source }),
    }
}

/// The clip of a skeleton whose `joints` are (name, parent), posed at every
/// frame by `pose` (frame, metres per unit → per joint the position in
/// metres and the rotation), in `units` (metres per unit and how it was
/// decided).
pub(crate) fn posed_clip<'a, T>(
    source: String,
    frame_time_s: f64,
    joints: impl IntoIterator<Item = (&'a str, Option<usize>)>,
    frames: &[T],
    units: (f64, String),
    pose: impl Fn(&T, f64) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>),
) -> MotionClip {
    let (metres_per_unit, unit_note) = units;
    let (positions, rotations) = frames
        .iter()
        .map(|frame| pose(frame, metres_per_unit))
        .unzip();
    let (joint_names, parents) = joints
        .into_iter()
        .map(|(name, parent)| (name.to_string(), parent))
        .unzip();
    MotionClip {
        source,
        frame_time_s,
        joint_names,
        parents,
        positions,
        rotations,
        metres_per_unit,
        unit_note,
    }
}

/// A rotation by `radians` about the x (0), y (1) or z (2) axis.
pub(crate) fn axis_rotation(axis: usize, radians: f64) -> UnitQuaternion<f64> {
    let unit = match axis {
        0 => Vector3::x_axis(),
        1 => Vector3::y_axis(),
        _ => Vector3::z_axis(),
    };
    UnitQuaternion::from_axis_angle(&unit, radians)
}

/// Parses a finite number, or says why not (Rust's parser accepts `inf`
/// and `NaN`, which no mocap file means).
pub(crate) fn finite(token: &str) -> Result<f64, String> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("'{}' is not a number", clip_token(token))),
    }
}

/// A token shortened for messages, so garbage input cannot flood them.
pub(crate) fn clip_token(token: &str) -> String {
    const MAX: usize = 40;
    if token.chars().count() <= MAX {
        token.to_string()
    } else {
        let head: String = token.chars().take(MAX).collect();
        format!("{head}…")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detects_each_candidate_scale() {
        for (m, name) in CANDIDATES {
            let (got, note) = detect_from_span(1.7 / m);
            assert_eq!(got, m, "{note}");
            assert!(note.contains(name) && !note.contains("WARNING"), "{note}");
        }
    }

    #[test]
    fn implausible_height_picks_nearest_with_warning() {
        // 24.27 CMU units = 1.37 m is plausible; 20 units (1.13 m) is not.
        let (m, note) = detect_from_span(20.0);
        assert_eq!(m, CMU_METRES_PER_UNIT);
        assert!(note.contains("WARNING"), "{note}");
        let (m, note) = detect_from_span(0.0);
        assert_eq!(m, 1.0);
        assert!(note.contains("WARNING"), "{note}");
    }

    #[test]
    fn forced_scale_is_checked() {
        assert!(resolve_units("f", Units::MetresPerUnit(0.0), 1.0).is_err());
        assert!(resolve_units("f", Units::MetresPerUnit(f64::NAN), 1.0).is_err());
        let (m, note) = resolve_units("f", Units::MetresPerUnit(0.01), 170.0).unwrap();
        assert_eq!(m, 0.01);
        assert!(
            note.contains("caller") && !note.contains("WARNING"),
            "{note}"
        );
    }

    #[test]
    fn finite_rejects_inf_and_nan() {
        assert_eq!(finite("-1.5e-3"), Ok(-1.5e-3));
        assert_eq!(finite(".0083333"), Ok(0.0083333));
        assert!(finite("inf").is_err() && finite("NaN").is_err() && finite("x").is_err());
    }
}
