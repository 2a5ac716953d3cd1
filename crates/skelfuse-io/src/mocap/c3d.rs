//! The C3D reader: a Vicon (or any C3D) trial as typed data, on top of the
//! `c3dio` parser. It owns what the rest of the crate needs from a gold
//! standard: the point rate and first frame, every point's per-frame
//! 3-vector (positions in millimetres, angles in degrees, NaN where the file
//! marks the point invalid), and each force plate's vertical force at the
//! analog rate, and the EVENT group's events. Everything else in the file
//! (EMG, segment data) is left to `c3dio` itself.
//!
//! Events are read here from the parameter section, not by `c3dio` (0.8):
//! it takes their times from the header's 18 slots and indexes past the
//! header's end when EVENT:USED is larger (a long gait trial, or a
//! `fused.c3d`), so the file it is handed has EVENT:USED set to 0.

use std::path::Path;

use c3dio::{C3d, C3dParseError, ForcePlatformType};
use nalgebra::Vector3;

use crate::mocap::error::MocapError;

/// One C3D trial.
#[derive(Debug, Clone)]
pub struct C3dTrial {
    /// The file as given, for messages.
    pub file: String,
    /// POINT:RATE, frames per second (Hz).
    pub point_rate_hz: f64,
    /// The file's number for its first frame (Vicon counts from the start of
    /// the capture, so a cropped trial starts well above 1).
    pub first_frame: usize,
    /// POINT:LABELS, one per point, in the file's order (the order of `points`).
    pub labels: Vec<String>,
    /// `points[label][frame]`: millimetres for positions, degrees for the
    /// labels in [`Self::angle_labels`], the file's own units for the other
    /// model outputs (forces, moments, powers). NaN where invalid.
    pub points: Vec<Vec<Vector3<f64>>>,
    /// The labels POINT:ANGLES declares as angles.
    pub angle_labels: Vec<String>,
    /// The force plates' vertical channels, in FORCE_PLATFORM order.
    pub force_plates: Vec<ForcePlate>,
    /// EVENT:TIMES, LABELS and CONTEXTS, in the file's order.
    pub events: Vec<TrialEvent>,
}

/// One event of the EVENT group.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialEvent {
    /// Seconds on the file's time axis (Nexus: frame 1 at 0 s).
    pub time_s: f64,
    /// `Left`, `Right`, `General`, ... (empty when the file has none).
    pub context: String,
    /// The event's label as the file gives it (e.g. `Foot Strike`).
    pub label: String,
}

/// One force plate's vertical channel.
#[derive(Debug, Clone)]
pub struct ForcePlate {
    /// The analog rate the plate's channel is sampled at, Hz.
    pub rate_hz: f64,
    /// Fz in the plate's own frame (N), sign as recorded: plates whose z axis
    /// points down read a load as negative, others as positive.
    pub fz_n: Vec<f64>,
    /// Fz signed so that a load on the plate is positive, whatever the
    /// plate's z direction (taken from the sign of the largest |Fz|).
    pub load_n: Vec<f64>,
    /// The four corners in the lab frame (mm), in the file's order.
    pub corners_mm: [Vector3<f64>; 4],
}

impl C3dTrial {
    /// Number of point frames.
    pub fn frames(&self) -> usize {
        self.points.first().map_or(0, Vec::len)
    }

    /// The per-frame vectors of `label`, or an error naming the file.
    pub fn point(&self, label: &str) -> Result<&[Vector3<f64>], MocapError> {
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| self.points[i].as_slice())
            .ok_or_else(|| MocapError::structure(&self.file, format!("no point labelled {label}")))
    }
}

impl ForcePlate {
    /// Whether `p`, seen from above the plate, lies within its outline
    /// widened by `margin_mm`: the test behind "which foot is on this plate".
    pub fn contains_xy(&self, p: &Vector3<f64>, margin_mm: f64) -> bool {
        let (lo, hi) = self.corners_mm.iter().fold(
            (
                Vector3::repeat(f64::INFINITY),
                Vector3::repeat(f64::NEG_INFINITY),
            ),
            |(lo, hi), c| (lo.inf(c), hi.sup(c)),
        );
        // The corners share one coordinate (the floor plane's normal), so the
        // box's two widest axes are the plate's surface.
        let extent = hi - lo;
        let normal = extent.imin();
        (0..3)
            .filter(|&a| a != normal)
            .all(|a| p[a] >= lo[a] - margin_mm && p[a] <= hi[a] + margin_mm)
    }
}

/// Reads a C3D file.
pub fn read_c3d(path: impl AsRef<Path>) -> Result<C3dTrial, MocapError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| MocapError::Io {
        file: name.clone(),
        source,
    })?;
    parse_c3d(&bytes, &name)
}

/// Parses the bytes of a C3D file; `source_name` labels errors.
pub fn parse_c3d(bytes: &[u8], source_name: &str) -> Result<C3dTrial, MocapError> {
    let file = source_name;
    // c3dio subtracts 1 from the header's block numbers unchecked, so a
    // file that is not C3D at all is refused here, with a clear reason.
    if bytes.len() < 512 || bytes[1] != 0x50 || bytes[0] == 0 {
        return Err(MocapError::structure(
            file,
            "not a C3D file (no C3D header in the first 512 bytes)",
        ));
    }
    let parameters = raw_parameters(bytes);
    let events = trial_events(bytes, &parameters);
    let mut patched = bytes.to_vec();
    if let Some(used) = parameters
        .iter()
        .find(|p| p.group == "EVENT" && p.name == "USED" && p.kind == 2 && p.data.len() >= 2)
    {
        patched[used.data.start..used.data.start + 2].fill(0);
    }
    let bytes = patched.as_slice();
    // A malformed file may still trip an index panic deep in the parser;
    // the caller gets an error naming the file instead of a crash.
    let c3d =
        crate::panics::catch_quietly(|| C3d::from_bytes(bytes).map_err(|e| parse_error(file, e)))
            .map_err(|why| {
                MocapError::structure(
                    file,
                    format!("not a C3D file the parser can read (it failed: {why})"),
                )
            })??;
    let point_rate_hz = f64::from(c3d.points.frame_rate);
    if !(point_rate_hz.is_finite() && point_rate_hz > 0.0) {
        return Err(MocapError::structure(
            file,
            format!("point rate {point_rate_hz} Hz is not positive"),
        ));
    }
    let frames = c3d.points.rows();
    let header_frames =
        usize::from(c3d.points.last_frame).saturating_sub(usize::from(c3d.points.first_frame)) + 1;
    // c3dio returns the frames present when the data ends early; a
    // truncated file must not pass for a short trial.
    if frames < header_frames && c3d.points.cols() > 0 {
        return Err(MocapError::structure(
            file,
            format!("holds {frames} frames, its header says {header_frames} (truncated?)"),
        ));
    }
    let labels: Vec<String> = c3d
        .points
        .labels
        .iter()
        .map(|l| l.trim().to_string())
        .collect();
    if labels.len() != c3d.points.cols() {
        return Err(MocapError::structure(
            file,
            format!(
                "{} point labels for {} points",
                labels.len(),
                c3d.points.cols()
            ),
        ));
    }
    let group = |name: &str| -> Vec<String> {
        c3d.parameters
            .get("POINT", name)
            .and_then(|p| Vec::<String>::try_from(p).ok())
            .map(|v| v.iter().map(|s| s.trim().to_string()).collect())
            .unwrap_or_default()
    };
    let angle_labels = group("ANGLES");
    let model_outputs: Vec<String> = ["ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS"]
        .iter()
        .flat_map(|g| group(g))
        .collect();
    let position_scale = length_to_mm(file, &c3d.points.units.iter().collect::<String>())?;
    let angle_scale = match group("ANGLE_UNITS").first().map(String::as_str) {
        None | Some("deg") | Some("") => 1.0,
        Some("rad") => 180.0 / std::f64::consts::PI,
        Some(other) => {
            return Err(MocapError::structure(
                file,
                format!("unknown POINT:ANGLE_UNITS '{other}'"),
            ))
        }
    };
    let points = (0..labels.len())
        .map(|j| {
            let scale = if angle_labels.contains(&labels[j]) {
                angle_scale
            } else if model_outputs.contains(&labels[j]) {
                1.0
            } else {
                position_scale
            };
            (0..frames)
                .map(|i| {
                    let m = &c3d.points[i][j];
                    // The C3D spec marks an invalid point by a negative
                    // residual word. (c3dio reads the residual's low byte as
                    // signed, so a valid residual above 127 file units would
                    // read as invalid too; Vicon's are far below that.)
                    if m.residual < 0.0 {
                        Vector3::repeat(f64::NAN)
                    } else {
                        Vector3::new(m[0].into(), m[1].into(), m[2].into()) * scale
                    }
                })
                .collect()
        })
        .collect();
    let force_plates = force_plates(file, &c3d)?;
    Ok(C3dTrial {
        file: file.to_string(),
        point_rate_hz,
        first_frame: usize::from(c3d.points.first_frame),
        labels,
        points,
        angle_labels,
        force_plates,
        events,
    })
}

/// One parameter as found in the parameter section.
struct RawParameter {
    group: String,
    name: String,
    /// -1 char, 1 byte, 2 int16, 4 float.
    kind: i8,
    dims: Vec<usize>,
    /// Where its data lies in the file.
    data: std::ops::Range<usize>,
}

/// The parameters of an Intel-ordered file (what Nexus and skelfuse
/// write); none for another processor or a section that does not parse,
/// which leaves the file to `c3dio` alone.
fn raw_parameters(bytes: &[u8]) -> Vec<RawParameter> {
    let start = 512 * usize::from(bytes[0].max(1) - 1);
    if bytes.get(start + 3) != Some(&84) {
        return Vec::new();
    }
    let mut groups = std::collections::HashMap::new();
    let mut found = Vec::new();
    let mut at = start + 4;
    while let Some(&[len, id]) = bytes.get(at..at + 2) {
        let (len, id) = (usize::from((len as i8).unsigned_abs()), id as i8);
        if len == 0 || id == 0 {
            break;
        }
        let Some(name) = bytes.get(at + 2..at + 2 + len) else {
            break;
        };
        let name = String::from_utf8_lossy(name).to_string();
        let here = at + 2 + len;
        let Some(&[a, b]) = bytes.get(here..here + 2) else {
            break;
        };
        let next = u16::from_le_bytes([a, b]) as usize;
        if id < 0 {
            // -128 is a group id too: its negation overflows an i8.
            groups.insert(id.unsigned_abs(), name);
        } else if let Some(p) = raw_parameter(bytes, here + 2, id, name, &groups) {
            found.push(p);
        }
        if next == 0 {
            break;
        }
        at = here + next;
    }
    found
}

fn raw_parameter(
    bytes: &[u8],
    at: usize,
    group: i8,
    name: String,
    groups: &std::collections::HashMap<u8, String>,
) -> Option<RawParameter> {
    let kind = *bytes.get(at)? as i8;
    let count = usize::from(*bytes.get(at + 1)?);
    let dims: Vec<usize> = bytes
        .get(at + 2..at + 2 + count)?
        .iter()
        .map(|&d| usize::from(d))
        .collect();
    // Up to 255 dimensions of up to 255: their product overflows.
    let size = dims
        .iter()
        .try_fold(usize::from(kind.unsigned_abs()), |n, &d| n.checked_mul(d))?;
    let from = at + 2 + count;
    let data = from..from.checked_add(size)?;
    bytes.get(data.clone())?;
    Some(RawParameter {
        group: groups.get(&group.unsigned_abs())?.clone(),
        name,
        kind,
        dims,
        data,
    })
}

/// EVENT:TIMES (minutes, seconds pairs), LABELS and CONTEXTS.
fn trial_events(bytes: &[u8], parameters: &[RawParameter]) -> Vec<TrialEvent> {
    let find = |name: &str| {
        parameters
            .iter()
            .find(|p| p.group == "EVENT" && p.name == name)
    };
    let Some(times) = find("TIMES").filter(|p| p.kind == 4 && p.dims.first() == Some(&2)) else {
        return Vec::new();
    };
    let strings = |name: &str| -> Vec<String> {
        find(name)
            .filter(|p| p.kind == -1 && p.dims.len() == 2 && p.dims[0] > 0)
            .map(|p| {
                bytes[p.data.clone()]
                    .chunks(p.dims[0])
                    .map(|s| String::from_utf8_lossy(s).trim().to_string())
                    .collect()
            })
            .unwrap_or_default()
    };
    let (labels, contexts) = (strings("LABELS"), strings("CONTEXTS"));
    bytes[times.data.clone()]
        .chunks_exact(8)
        .enumerate()
        .map(|(i, pair)| {
            let f = |k: usize| f32::from_le_bytes([pair[k], pair[k + 1], pair[k + 2], pair[k + 3]]);
            TrialEvent {
                time_s: 60.0 * f64::from(f(0)) + f64::from(f(4)),
                context: contexts.get(i).cloned().unwrap_or_default(),
                label: labels.get(i).cloned().unwrap_or_default(),
            }
        })
        .collect()
}

fn parse_error(file: &str, e: C3dParseError) -> MocapError {
    match e {
        C3dParseError::ReadError(source) if source.kind() != std::io::ErrorKind::UnexpectedEof => {
            MocapError::Io {
                file: file.to_string(),
                source,
            }
        }
        C3dParseError::ReadError(_) => {
            MocapError::structure(file, "the file ends before its header says it does")
        }
        other => MocapError::structure(file, format!("not a valid C3D file: {other:?}")),
    }
}

fn length_to_mm(file: &str, units: &str) -> Result<f64, MocapError> {
    match units.trim() {
        "mm" | "" => Ok(1.0),
        "cm" => Ok(10.0),
        "m" => Ok(1000.0),
        other => Err(MocapError::structure(
            file,
            format!("unknown POINT:UNITS '{other}'"),
        )),
    }
}

fn force_plates(file: &str, c3d: &C3d) -> Result<Vec<ForcePlate>, MocapError> {
    let analog = &c3d.analog;
    let rate_hz = f64::from(analog.rate);
    let channel = |plate: usize, number: u8| -> Result<Vec<f64>, MocapError> {
        let col = usize::from(number)
            .checked_sub(1)
            .filter(|&c| c < analog.cols())
            .ok_or_else(|| {
                MocapError::structure(
                    file,
                    format!(
                        "force plate {}: channel {number} is not one of the {} analog channels",
                        plate + 1,
                        analog.cols()
                    ),
                )
            })?;
        let unit = analog.units.get(col).map_or("", |u| u.trim());
        if !matches!(unit, "N" | "") {
            return Err(MocapError::structure(
                file,
                format!(
                    "force plate {}: channel {number} is in '{unit}', expected N",
                    plate + 1
                ),
            ));
        }
        Ok(analog.iter_col(col).copied().collect())
    };
    c3d.forces
        .iter()
        .enumerate()
        .map(|(i, plate)| {
            if !(rate_hz.is_finite() && rate_hz > 0.0) {
                return Err(MocapError::structure(
                    file,
                    format!("force plates present but the analog rate is {rate_hz} Hz"),
                ));
            }
            let fz_n = match plate.plate_type {
                ForcePlatformType::Type1 | ForcePlatformType::Type2 => {
                    channel(i, plate.channels[2])?
                }
                // Kistler: four vertical sensors, channels 5–8.
                ForcePlatformType::Type3 => {
                    let mut sum = channel(i, plate.channels[4])?;
                    for k in 5..8 {
                        for (s, v) in sum.iter_mut().zip(channel(i, plate.channels[k])?) {
                            *s += v;
                        }
                    }
                    sum
                }
                ForcePlatformType::Type4 => {
                    return Err(MocapError::structure(
                        file,
                        format!(
                            "force plate {}: type 4 (calibration matrix) is not supported",
                            i + 1
                        ),
                    ))
                }
            };
            let peak = fz_n
                .iter()
                .copied()
                .fold(0.0f64, |m, v| if v.abs() > m.abs() { v } else { m });
            let sign = if peak < 0.0 { -1.0 } else { 1.0 };
            let load_n = fz_n.iter().map(|v| v * sign).collect();
            let corners_mm = plate
                .corners
                .map(|c| Vector3::new(c[0].into(), c[1].into(), c[2].into()));
            Ok(ForcePlate {
                rate_hz,
                fz_n,
                load_n,
                corners_mm,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_what_is_not_c3d() {
        let err = parse_c3d(b"Frame,Sub Frame,X,Y,Z\n", "angles.csv").unwrap_err();
        assert!(
            err.to_string().starts_with("angles.csv: not a C3D file"),
            "{err}"
        );
        let mut header = vec![0u8; 512];
        header[0] = 2;
        header[1] = 0x50;
        let err = parse_c3d(&header, "short.c3d").unwrap_err();
        assert!(err.to_string().starts_with("short.c3d: "), "{err}");
    }

    /// A file whose parameter section (block 2, Intel) holds group EVENT
    /// and one parameter of it: `kind`, `dims`, nothing after them.
    fn with_event_parameter(name: &[u8], kind: u8, dims: &[u8]) -> Vec<u8> {
        let mut bytes = vec![0u8; 512];
        bytes[0] = 2;
        bytes[1] = 0x50;
        bytes.extend([1, 0x50, 1, 84]);
        bytes.extend([5, 0xFF]);
        bytes.extend(b"EVENT");
        bytes.extend([3, 0, 0]);
        bytes.extend([name.len() as u8, 1]);
        bytes.extend(name);
        bytes.extend([0, 0, kind, dims.len() as u8]);
        bytes.extend(dims);
        bytes
    }

    #[test]
    fn parameters_no_file_can_hold_are_an_error_not_a_panic() {
        // EVENT:USED with no data at the end of the file: its two bytes
        // were zeroed past the end. Found by fuzzing (fuzz/, target c3d).
        let e = parse_c3d(&with_event_parameter(b"USED", 2, &[0]), "used.c3d").unwrap_err();
        assert!(e.to_string().starts_with("used.c3d: "), "{e}");
        // 16 dimensions of 16: the size overflowed (a debug build panicked,
        // a release one wrapped to 0 bytes).
        let e = parse_c3d(&with_event_parameter(b"TIMES", 4, &[16; 16]), "big.c3d").unwrap_err();
        assert!(e.to_string().starts_with("big.c3d: "), "{e}");
        assert!(raw_parameters(&with_event_parameter(b"TIMES", 4, &[16; 16])).is_empty());
        // A group numbered -128: its negation overflowed (a debug build
        // panicked). Found by fuzzing too.
        let mut bytes = with_event_parameter(b"USED", 2, &[1]);
        bytes[512 + 5] = 0x80;
        bytes.extend([0, 0]);
        assert!(raw_parameters(&bytes).is_empty());
        assert!(parse_c3d(&bytes, "group.c3d").is_err());
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let err = read_c3d("/nonexistent/trial.c3d").unwrap_err();
        assert!(matches!(err, MocapError::Io { .. }), "{err}");
        assert!(err.to_string().contains("/nonexistent/trial.c3d"), "{err}");
    }

    #[test]
    fn plate_outline_test_uses_the_floor_plane() {
        let plate = ForcePlate {
            rate_hz: 1000.0,
            fz_n: vec![],
            load_n: vec![],
            corners_mm: [
                Vector3::new(-232.0, 1019.0, 0.0),
                Vector3::new(232.0, 1019.0, 0.0),
                Vector3::new(232.0, 511.0, 0.0),
                Vector3::new(-232.0, 511.0, 0.0),
            ],
        };
        assert!(plate.contains_xy(&Vector3::new(40.0, 560.0, 80.0), 0.0));
        assert!(!plate.contains_xy(&Vector3::new(40.0, 500.0, 80.0), 0.0));
        assert!(plate.contains_xy(&Vector3::new(40.0, 500.0, 80.0), 20.0));
    }
}
