//! `session.toml`: the manifest. Owns the [`Segment`] names, the typed
//! [`Manifest`], and the strict parse that turns TOML into it.
//!
//! Which parts are optional follows the spec literally: the spec marks
//! `calibration.plank`, `calibration.stand`, `calibration.stand_pose` and
//! `sync.window` optional (the steps detect or do without them), and its
//! version-1 extensions add `sync.windows` (jumps in several places),
//! `sync.method = "motion"` (no jumps: `sync.jumps` then absent), the
//! sensors' `acc_range_g` / `gyr_range_dps`, `stand_pose = "n-pose"`, and a
//! session without a plank step (no `plank`, no `plank_to_kinect`).
//! Everything else it shows (`format`, all three tables, `imu.rate_hz`,
//! `imu.clock`, at least the clock's sensor, `sync.method`, `sync.jumps` with
//! jumps) is required, because nothing could stand in for it.
//!
//! Parsing goes in three passes so that each fault gets the right message:
//! TOML syntax first, then the format version (a future version's new keys
//! must not be reported as typos), then the schema with unknown keys denied,
//! then the value checks serde cannot express. Values are read with their
//! spans so that even those last checks can name the line.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Component, Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};
use serde::Deserialize;
use toml::Spanned;

use skelfuse_core::session::manifest::*;

use super::error::SessionError;

/// Reads and validates a `session.toml` file.
pub fn read_manifest(path: &Path) -> Result<Manifest, SessionError> {
    let text = fs::read_to_string(path).map_err(|source| SessionError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_manifest(&text, path)
}

/// Parses and validates manifest text; `display_name` is the path errors
/// report.
pub fn parse_manifest(
    text: &str,
    display_name: impl AsRef<Path>,
) -> Result<Manifest, SessionError> {
    let ctx = Ctx {
        path: display_name.as_ref(),
        text,
    };

    // Pass 1: syntax. The probe accepts any keys, so an error here can
    // only be TOML syntax.
    let probe: FormatProbe = toml::from_str(text).map_err(|e| {
        let (line, column) = e.span().map(|s| ctx.line_col(s.start)).unwrap_or((1, 1));
        SessionError::TomlSyntax {
            path: ctx.path.to_path_buf(),
            line,
            column,
            message: e.message().trim().to_string(),
        }
    })?;

    // Pass 2: the version, before the schema of this version is applied.
    let Some(format) = probe.format else {
        return Err(ctx.missing("format", None));
    };
    let format_line = ctx.line(format.span().start);
    match format.get_ref() {
        toml::Value::String(s) if s == FORMAT => {}
        other => {
            return Err(SessionError::UnsupportedFormat {
                path: ctx.path.to_path_buf(),
                line: format_line,
                found: match other {
                    toml::Value::String(s) => s.clone(),
                    v => v.to_string(),
                },
            })
        }
    }

    // Pass 3: the schema, unknown keys denied.
    let raw: RawManifest = toml::from_str(text).map_err(|e| ctx.schema_error(e))?;

    // Pass 4: the values.
    let imu = ctx.imu(raw.imu)?;
    let calibration = ctx.calibration(raw.calibration)?;
    let sync = ctx.sync(raw.sync)?;
    Ok(Manifest {
        imu,
        calibration,
        sync,
    })
}

#[derive(Deserialize)]
struct FormatProbe {
    format: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    #[allow(dead_code)] // checked in pass 2
    format: Option<toml::Value>,
    imu: Option<Spanned<RawImu>>,
    calibration: Option<Spanned<RawCalibration>>,
    sync: Option<Spanned<RawSync>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawImu {
    rate_hz: Option<Spanned<f64>>,
    clock: Option<Spanned<String>>,
    sensors: Option<BTreeMap<String, Spanned<RawSensor>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    file: Option<Spanned<String>>,
    segment: Option<Spanned<String>>,
    acc_range_g: Option<Spanned<f64>>,
    gyr_range_dps: Option<Spanned<f64>>,
}

// Arrays are read as Vec, not [f64; N]: toml silently drops the extra
// elements of a too-long array when filling a fixed-size array.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibration {
    plank: Option<Spanned<Vec<f64>>>,
    plank_to_kinect: Option<Spanned<Vec<f64>>>,
    stand: Option<Spanned<Vec<f64>>>,
    stand_pose: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSync {
    method: Option<Spanned<String>>,
    jumps: Option<Spanned<i64>>,
    window: Option<Spanned<Vec<f64>>>,
    windows: Option<Spanned<Vec<Vec<f64>>>>,
}

/// The text being parsed, for turning spans into lines.
struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Ctx<'_> {
    /// 1-based line and column (in characters) of a byte offset.
    fn line_col(&self, offset: usize) -> (u64, u64) {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &self.text[..offset];
        let line = before.matches('\n').count() as u64 + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() as u64 + 1;
        (line, column)
    }

    fn line(&self, offset: usize) -> u64 {
        self.line_col(offset).0
    }

    fn missing(&self, key: &str, table_start: Option<usize>) -> SessionError {
        SessionError::MissingKey {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            line: table_start.map(|o| self.line(o)),
        }
    }

    fn invalid(&self, key: &str, offset: usize, message: String) -> SessionError {
        SessionError::InvalidValue {
            path: self.path.to_path_buf(),
            line: Some(self.line(offset)),
            key: key.to_string(),
            message,
        }
    }

    /// Classifies a schema error: unknown keys get their own variant; wrong
    /// types and shapes keep toml's message, with the position.
    fn schema_error(&self, e: toml::de::Error) -> SessionError {
        let pos = e.span().map(|s| (s.start, self.line_col(s.start)));
        let message = e.message().trim().to_string();
        if let (Some((offset, (line, column))), Some((key, expected))) =
            (pos, parse_unknown_field(&message))
        {
            return SessionError::UnknownKey {
                path: self.path.to_path_buf(),
                line,
                column,
                table: self.table_around(offset, &key),
                key,
                expected,
            };
        }
        SessionError::TomlSchema {
            path: self.path.to_path_buf(),
            line: pos.map(|(_, (l, _))| l),
            column: pos.map(|(_, (_, c))| c),
            message,
        }
    }

    /// Best effort: the `[table]` a `key = ...` line at `offset` belongs
    /// to. `None` when the key is in a header or an inline table, or
    /// before any header, where the line number says enough.
    fn table_around(&self, offset: usize, key: &str) -> Option<String> {
        let mut offset = offset.min(self.text.len());
        while !self.text.is_char_boundary(offset) {
            offset -= 1;
        }
        let line_start = self.text[..offset].rfind('\n').map_or(0, |i| i + 1);
        let line = self.text[line_start..].lines().next().unwrap_or("");
        if !line.trim_start().starts_with(key) {
            return None;
        }
        self.text[..line_start].lines().rev().find_map(|l| {
            let l = l.trim();
            let inner = l.strip_prefix('[')?;
            let end = inner.find(']')?;
            Some(inner[..end].trim_matches(['[', ' ']).to_string())
        })
    }

    fn imu(&self, raw: Option<Spanned<RawImu>>) -> Result<ImuConfig, SessionError> {
        let raw = raw.ok_or_else(|| self.missing("imu", None))?;
        let at = raw.span().start;
        let raw = raw.into_inner();

        let rate = raw
            .rate_hz
            .ok_or_else(|| self.missing("imu.rate_hz", Some(at)))?;
        let rate_hz = *rate.get_ref();
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(self.invalid(
                "imu.rate_hz",
                rate.span().start,
                format!("{rate_hz} is not a positive rate in Hz"),
            ));
        }
        // Every interval and filter step is made from it: a rate no sensor
        // has would fail far downstream, under another name.
        if rate_hz > MAX_RATE_HZ {
            return Err(self.invalid(
                "imu.rate_hz",
                rate.span().start,
                format!("{rate_hz} Hz is beyond any IMU's rate (at most {MAX_RATE_HZ} Hz)"),
            ));
        }

        let raw_sensors = raw
            .sensors
            .ok_or_else(|| self.missing("imu.sensors", Some(at)))?;
        let mut sensors = BTreeMap::new();
        let mut by_segment: BTreeMap<Segment, String> = BTreeMap::new();
        let mut by_file: BTreeMap<PathBuf, String> = BTreeMap::new();
        for (name, entry) in raw_sensors {
            let entry_at = entry.span().start;
            if name.is_empty() {
                return Err(self.invalid("imu.sensors", entry_at, "a sensor name is empty".into()));
            }
            let entry = entry.into_inner();
            let key = |k: &str| format!("imu.sensors.{name}.{k}");

            let file = entry
                .file
                .ok_or_else(|| self.missing(&key("file"), Some(entry_at)))?;
            let file_at = file.span().start;
            let file = relative_path(file.get_ref())
                .map_err(|m| self.invalid(&key("file"), file_at, m))?;
            if let Some(other) = by_file.insert(file.clone(), name.clone()) {
                return Err(self.invalid(
                    &key("file"),
                    file_at,
                    format!(
                        "'{}' is already the file of sensor '{other}'",
                        file.display()
                    ),
                ));
            }

            let segment = entry
                .segment
                .ok_or_else(|| self.missing(&key("segment"), Some(entry_at)))?;
            let segment_line = self.line(segment.span().start);
            let seg: Segment =
                segment
                    .get_ref()
                    .parse()
                    .map_err(|_| SessionError::UnknownSegment {
                        path: self.path.to_path_buf(),
                        line: segment_line,
                        sensor: name.clone(),
                        found: segment.get_ref().clone(),
                    })?;
            if let Some(first) = by_segment.insert(seg, name.clone()) {
                return Err(SessionError::DuplicateSegment {
                    path: self.path.to_path_buf(),
                    line: segment_line,
                    segment: seg.to_string(),
                    first,
                    second: name,
                });
            }
            let acc_range_g = self.full_scale(&key("acc_range_g"), entry.acc_range_g)?;
            let gyr_range_dps = self.full_scale(&key("gyr_range_dps"), entry.gyr_range_dps)?;
            sensors.insert(
                name,
                SensorConfig {
                    file,
                    segment: seg,
                    acc_range_g: acc_range_g.unwrap_or(DEFAULT_ACC_RANGE_G),
                    gyr_range_dps: gyr_range_dps.unwrap_or(DEFAULT_GYR_RANGE_DPS),
                },
            );
        }

        let clock = raw
            .clock
            .ok_or_else(|| self.missing("imu.clock", Some(at)))?;
        if !sensors.contains_key(clock.get_ref()) {
            let names: Vec<&str> = sensors.keys().map(String::as_str).collect();
            return Err(self.invalid(
                "imu.clock",
                clock.span().start,
                format!(
                    "'{}' is not one of the sensors ({})",
                    clock.get_ref(),
                    if names.is_empty() {
                        "none are declared".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            ));
        }
        Ok(ImuConfig {
            rate_hz,
            clock: clock.into_inner(),
            sensors,
        })
    }

    fn calibration(
        &self,
        raw: Option<Spanned<RawCalibration>>,
    ) -> Result<CalibrationConfig, SessionError> {
        let raw = raw.ok_or_else(|| self.missing("calibration", None))?;
        let at = raw.span().start;
        let raw = raw.into_inner();

        // A plank interval without the rotation that ties it to the camera
        // would be a plank step that cannot be used: a forgotten key.
        let plank_to_kinect = match (&raw.plank_to_kinect, &raw.plank) {
            (None, Some(_)) => return Err(self.missing("calibration.plank_to_kinect", Some(at))),
            (None, None) => None,
            (Some(q), _) => Some(
                unit_quaternion(q.get_ref())
                    .map_err(|m| self.invalid("calibration.plank_to_kinect", q.span().start, m))?,
            ),
        };

        let stand_pose = match raw.stand_pose {
            None => None,
            Some(p) if p.get_ref() == "neutral" => Some(StandPose::Neutral),
            Some(p) if p.get_ref() == "n-pose" => Some(StandPose::NPose),
            Some(p) => {
                return Err(self.invalid(
                    "calibration.stand_pose",
                    p.span().start,
                    format!(
                        "'{}' is not a stand pose (they are 'neutral' and 'n-pose')",
                        p.get_ref()
                    ),
                ))
            }
        };
        Ok(CalibrationConfig {
            plank: self.interval("calibration.plank", raw.plank)?,
            plank_to_kinect,
            stand: self.interval("calibration.stand", raw.stand)?,
            stand_pose,
        })
    }

    fn sync(&self, raw: Option<Spanned<RawSync>>) -> Result<SyncConfig, SessionError> {
        let raw = raw.ok_or_else(|| self.missing("sync", None))?;
        let at = raw.span().start;
        let raw = raw.into_inner();

        let method = raw
            .method
            .ok_or_else(|| self.missing("sync.method", Some(at)))?;
        let method_at = method.span().start;
        let method = match method.get_ref().as_str() {
            "jumps" => SyncMethod::Jumps,
            "motion" => SyncMethod::Motion,
            other => {
                return Err(self.invalid(
                    "sync.method",
                    method_at,
                    format!("'{other}' is not a sync method (they are 'jumps' and 'motion')"),
                ))
            }
        };
        if method == SyncMethod::Motion {
            // Jump keys under motion sync say the manifest is confused about
            // what the recording holds: refuse rather than ignore them.
            if let Some(offset) = raw
                .jumps
                .as_ref()
                .map(|j| j.span().start)
                .or(raw.window.as_ref().map(|w| w.span().start))
                .or(raw.windows.as_ref().map(|w| w.span().start))
            {
                return Err(self.invalid(
                    "sync.method",
                    offset,
                    "method 'motion' is for a recording without jumps: remove jumps and window(s)"
                        .into(),
                ));
            }
            return Ok(SyncConfig {
                method,
                jumps: 0,
                windows: Vec::new(),
            });
        }
        let jumps = raw
            .jumps
            .ok_or_else(|| self.missing("sync.jumps", Some(at)))?;
        let n = *jumps.get_ref();
        let jumps_n = usize::try_from(n).ok().filter(|&n| n >= 1).ok_or_else(|| {
            self.invalid(
                "sync.jumps",
                jumps.span().start,
                format!("{n} is not a number of jumps (at least 1)"),
            )
        })?;
        let windows = match (raw.window, raw.windows) {
            (Some(_), Some(w)) => {
                return Err(self.invalid(
                    "sync.windows",
                    w.span().start,
                    "give either window or windows, not both".into(),
                ))
            }
            (window, None) => self.interval("sync.window", window)?.into_iter().collect(),
            (None, Some(w)) => self.windows(w)?,
        };
        Ok(SyncConfig {
            method,
            jumps: jumps_n,
            windows,
        })
    }

    /// `sync.windows`: at least one interval, in time order, disjoint.
    fn windows(&self, raw: Spanned<Vec<Vec<f64>>>) -> Result<Vec<Interval>, SessionError> {
        let at = raw.span().start;
        let windows = raw
            .get_ref()
            .iter()
            .map(|w| self.interval("sync.windows", Some(Spanned::new(raw.span(), w.clone()))))
            .collect::<Result<Vec<_>, _>>()?;
        let windows: Vec<Interval> = windows.into_iter().flatten().collect();
        if windows.is_empty() {
            return Err(self.invalid("sync.windows", at, "no window given".into()));
        }
        if let Some(pair) = windows.windows(2).find(|p| p[1].start_s <= p[0].end_s) {
            return Err(self.invalid(
                "sync.windows",
                at,
                format!(
                    "the windows must be in time order and not overlap: [{}, {}] then [{}, {}]",
                    pair[0].start_s, pair[0].end_s, pair[1].start_s, pair[1].end_s
                ),
            ));
        }
        Ok(windows)
    }

    /// A sensor's full scale: finite and positive when given.
    fn full_scale(
        &self,
        key: &str,
        raw: Option<Spanned<f64>>,
    ) -> Result<Option<f64>, SessionError> {
        let Some(raw) = raw else { return Ok(None) };
        let v = *raw.get_ref();
        if v.is_finite() && v > 0.0 {
            Ok(Some(v))
        } else {
            Err(self.invalid(
                key,
                raw.span().start,
                format!("{v} is not a sensor's full scale (a positive number)"),
            ))
        }
    }

    fn interval(
        &self,
        key: &str,
        raw: Option<Spanned<Vec<f64>>>,
    ) -> Result<Option<Interval>, SessionError> {
        let Some(raw) = raw else { return Ok(None) };
        match raw.get_ref().as_slice() {
            &[start_s, end_s] if start_s.is_finite() && end_s.is_finite() && start_s < end_s => {
                Ok(Some(Interval { start_s, end_s }))
            }
            v => Err(self.invalid(
                key,
                raw.span().start,
                format!("expected [start, end] in seconds with start < end, found {v:?}"),
            )),
        }
    }
}

/// Extracts key and allowed keys from serde's unknown-field message,
/// "unknown field `x`, expected one of `a`, `b`".
fn parse_unknown_field(message: &str) -> Option<(String, String)> {
    let rest = message.strip_prefix("unknown field `")?;
    let end = rest.find('`')?;
    let key = rest[..end].to_string();
    let tail = rest[end + 1..].trim_start_matches([',', ' ']);
    let expected = tail
        .strip_prefix("expected ")
        .unwrap_or(tail)
        .trim_start_matches("one of ")
        .replace('`', "");
    Some((key, expected))
}

fn relative_path(s: &str) -> Result<PathBuf, String> {
    let path = Path::new(s);
    if s.is_empty() {
        return Err("the file path is empty".into());
    }
    let inside = path
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir));
    if !inside || path.components().all(|c| c == Component::CurDir) {
        return Err(format!(
            "'{s}' must be a relative path inside the session folder (no leading '/', no '..')"
        ));
    }
    Ok(path.to_path_buf())
}

fn unit_quaternion(v: &[f64]) -> Result<UnitQuaternion<f64>, String> {
    let &[w, x, y, z] = v else {
        return Err(format!(
            "expected a unit quaternion [w, x, y, z], found {} numbers",
            v.len()
        ));
    };
    let q = Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !norm.is_finite() || (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(format!(
            "{v:?} is not a unit quaternion [w, x, y, z]: its norm is {norm}"
        ));
    }
    Ok(UnitQuaternion::new_normalize(q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::Vector3;

    /// The spec's example manifest with all nine sensors.
    pub(crate) const FULL: &str = r#"format = "session/1"

[imu]
rate_hz = 256.0
clock = "T"

[imu.sensors.T]
file = "imu/T.csv"
segment = "torso"
[imu.sensors.RA]
file = "imu/RA.csv"
segment = "right_upper_arm"
[imu.sensors.LA]
file = "imu/LA.csv"
segment = "left_upper_arm"
[imu.sensors.RF]
file = "imu/RF.csv"
segment = "right_forearm"
[imu.sensors.LF]
file = "imu/LF.csv"
segment = "left_forearm"
[imu.sensors.RT]
file = "imu/RT.csv"
segment = "right_thigh"
[imu.sensors.LT]
file = "imu/LT.csv"
segment = "left_thigh"
[imu.sensors.RS]
file = "imu/RS.csv"
segment = "right_shank"
[imu.sensors.LS]
file = "imu/LS.csv"
segment = "left_shank"

[calibration]
plank = [0.5, 4.5]
plank_to_kinect = [1.0, 0.0, 0.0, 0.0]
stand = [20.0, 23.0]
stand_pose = "neutral"

[sync]
method = "jumps"
jumps = 5
window = [23.0, 33.0]
"#;

    /// A minimal manifest: one sensor, optional keys left out.
    const MINIMAL: &str = r#"format = "session/1"
[imu]
rate_hz = 100
clock = "T"
[imu.sensors.T]
file = "imu/T.csv"
segment = "torso"
[calibration]
plank_to_kinect = [1, 0, 0, 0]
[sync]
method = "jumps"
jumps = 3
"#;

    fn parse(text: &str) -> Result<Manifest, SessionError> {
        parse_manifest(text, "session.toml")
    }

    fn err(text: &str) -> String {
        parse(text).expect_err("should be rejected").to_string()
    }

    /// Line (1-based) of the first line of `text` containing `needle`.
    fn line_of(text: &str, needle: &str) -> usize {
        text.lines()
            .position(|l| l.contains(needle))
            .expect("needle")
            + 1
    }

    #[test]
    fn segment_names_follow_the_spec() {
        assert_eq!(
            Segment::names(),
            "torso, right_upper_arm, left_upper_arm, right_forearm, left_forearm, right_thigh, left_thigh, right_shank, left_shank"
        );
        for s in Segment::ALL {
            assert_eq!(s.as_str().parse::<Segment>(), Ok(s));
            // serde's snake_case agrees with as_str.
            let v: toml::Value = toml::Value::try_from(s).unwrap();
            assert_eq!(v.as_str(), Some(s.as_str()));
        }
    }

    #[test]
    fn reads_the_spec_example() {
        let m = parse(FULL).unwrap();
        assert_eq!(m.imu.rate_hz, 256.0);
        assert_eq!(m.imu.clock, "T");
        assert_eq!(m.imu.sensors.len(), 9);
        assert_eq!(m.imu.sensors["RA"].file, Path::new("imu/RA.csv"));
        assert_eq!(m.imu.sensors["RA"].segment, Segment::RightUpperArm);
        assert_eq!(m.sensor_for(Segment::LeftShank).map(|(n, _)| n), Some("LS"));
        assert_eq!(
            m.calibration.plank,
            Some(Interval {
                start_s: 0.5,
                end_s: 4.5
            })
        );
        assert_eq!(
            m.calibration.plank_to_kinect,
            Some(UnitQuaternion::identity())
        );
        assert_eq!(m.calibration.stand.map(|i| i.duration_s()), Some(3.0));
        assert_eq!(m.calibration.stand_pose, Some(StandPose::Neutral));
        assert_eq!(m.sync.method, SyncMethod::Jumps);
        assert_eq!(m.sync.jumps, 5);
        assert!(m.sync.window().is_some_and(|w| w.contains(30.0)));
        assert_eq!(m.sync.windows.len(), 1);
        assert_eq!(m.imu.sensors["RA"].acc_range_g, DEFAULT_ACC_RANGE_G);
        assert_eq!(m.imu.sensors["RA"].gyr_range_dps, DEFAULT_GYR_RANGE_DPS);
    }

    #[test]
    fn optional_keys_may_be_absent_and_integers_read_as_floats() {
        let m = parse(MINIMAL).unwrap();
        assert_eq!(m.imu.rate_hz, 100.0);
        assert_eq!(m.imu.sensors.len(), 1);
        assert_eq!(m.sensor_for(Segment::RightShank), None);
        assert_eq!(m.calibration.plank, None);
        assert_eq!(m.calibration.stand, None);
        assert_eq!(m.calibration.stand_pose, None);
        assert_eq!(m.sync.window(), None);
    }

    #[test]
    fn several_jump_windows_are_read_in_order() {
        let text = MINIMAL.replace(
            "jumps = 3\n",
            "jumps = 3\nwindows = [[23.0, 33.0], [1810, 1820.5]]\n",
        );
        let m = parse(&text).unwrap();
        let w: Vec<(f64, f64)> = m
            .sync
            .windows
            .iter()
            .map(|w| (w.start_s, w.end_s))
            .collect();
        assert_eq!(w, vec![(23.0, 33.0), (1810.0, 1820.5)]);
        assert_eq!(m.sync.window().map(|w| w.start_s), Some(23.0));
    }

    #[test]
    fn jump_windows_must_be_ordered_disjoint_and_not_doubled() {
        let with = |w: &str| MINIMAL.replace("jumps = 3\n", &format!("jumps = 3\n{w}\n"));
        let text = with("windows = [[23.0, 33.0], [30.0, 40.0]]");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, key sync.windows: the windows must be in time order and not overlap",
                line_of(&text, "windows")
            )),
            "{msg}"
        );
        let msg = err(&with("windows = []"));
        assert!(msg.contains("key sync.windows: no window given"), "{msg}");
        let msg = err(&with("windows = [[5.0, 1.0]]"));
        assert!(
            msg.contains("key sync.windows: expected [start, end]"),
            "{msg}"
        );
        let msg = err(&with("window = [1.0, 2.0]\nwindows = [[5.0, 6.0]]"));
        assert!(msg.contains("either window or windows, not both"), "{msg}");
    }

    #[test]
    fn motion_sync_takes_no_jumps() {
        let text = MINIMAL.replace("method = \"jumps\"\njumps = 3\n", "method = \"motion\"\n");
        let m = parse(&text).unwrap();
        assert_eq!(m.sync.method, SyncMethod::Motion);
        assert!(m.sync.windows.is_empty());
        let text = MINIMAL.replace("method = \"jumps\"", "method = \"motion\"");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, key sync.method: method 'motion' is for a recording without jumps",
                line_of(&text, "jumps = 3")
            )),
            "{msg}"
        );
    }

    #[test]
    fn sensor_ranges_are_read_and_checked() {
        let text = MINIMAL.replace(
            "segment = \"torso\"\n",
            "segment = \"torso\"\nacc_range_g = 8\ngyr_range_dps = 500.0\n",
        );
        let m = parse(&text).unwrap();
        assert_eq!(m.imu.sensors["T"].acc_range_g, 8.0);
        assert_eq!(m.imu.sensors["T"].gyr_range_dps, 500.0);
        let text = MINIMAL.replace(
            "segment = \"torso\"\n",
            "segment = \"torso\"\nacc_range_g = -1\n",
        );
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, key imu.sensors.T.acc_range_g: -1 is not a sensor's full scale",
                line_of(&text, "acc_range_g")
            )),
            "{msg}"
        );
    }

    #[test]
    fn a_session_may_have_no_plank_step_but_not_half_of_one() {
        let none = MINIMAL.replace("plank_to_kinect = [1, 0, 0, 0]\n", "");
        let m = parse(&none).unwrap();
        assert_eq!(m.calibration.plank_to_kinect, None);
        assert_eq!(m.calibration.plank, None);
        let half = none.replace("[calibration]\n", "[calibration]\nplank = [0.5, 4.5]\n");
        let msg = err(&half);
        assert!(
            msg.contains("missing required key 'calibration.plank_to_kinect'"),
            "{msg}"
        );
    }

    #[test]
    fn the_n_pose_is_a_stand_pose() {
        let text = MINIMAL.replace(
            "[calibration]\n",
            "[calibration]\nstand_pose = \"n-pose\"\n",
        );
        let pose = parse(&text).unwrap().calibration.stand_pose;
        assert_eq!(pose, Some(StandPose::NPose));
        assert!(pose.is_some_and(StandPose::is_upright_extended));
    }

    #[test]
    fn quaternion_is_read_w_first_and_normalised() {
        let text = MINIMAL.replace("[1, 0, 0, 0]", "[0.7071068, 0.0, 0.0, 0.7071068]");
        let q = parse(&text).unwrap().calibration.plank_to_kinect.unwrap();
        assert_relative_eq!(q.quaternion().norm(), 1.0, epsilon = 1e-15);
        // 90 degrees about z: x goes to y.
        assert_relative_eq!(q * Vector3::x(), Vector3::y(), epsilon = 1e-6);
    }

    #[test]
    fn non_unit_quaternion_is_rejected() {
        let text = MINIMAL.replace("[1, 0, 0, 0]", "[1, 0, 0, 0.1]");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, key calibration.plank_to_kinect: [1.0, 0.0, 0.0, 0.1] is not a unit quaternion",
                line_of(&text, "plank_to_kinect")
            )),
            "{msg}"
        );
        let msg = err(&MINIMAL.replace("[1, 0, 0, 0]", "[1, 0, 0]"));
        assert!(msg.contains("found 3 numbers"), "{msg}");
    }

    #[test]
    fn syntax_error_gives_line_and_column() {
        let text = MINIMAL.replace("[sync]", "[sync");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, column 6: TOML syntax error",
                line_of(&text, "[sync")
            )),
            "{msg}"
        );
    }

    #[test]
    fn unknown_key_is_named_with_its_table_and_line() {
        let text = MINIMAL.replace("jumps = 3", "jumps = 3\njumsp = 4");
        assert_eq!(
            err(&text),
            format!(
                "session.toml line {}, column 1: unknown key 'jumsp' in [sync] (allowed here: method, jumps, window, windows)",
                line_of(&text, "jumsp")
            )
        );
        let text = MINIMAL.replace("segment = \"torso\"", "segment = \"torso\"\nside = 1");
        let msg = err(&text);
        assert!(
            msg.contains("unknown key 'side' in [imu.sensors.T]"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_table_is_an_unknown_key() {
        let text = format!("{MINIMAL}[extra]\nx = 1\n");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, column 2: unknown key 'extra'",
                line_of(&text, "[extra]")
            )),
            "{msg}"
        );
    }

    #[test]
    fn missing_keys_are_named() {
        let msg = err(&MINIMAL.replace("rate_hz = 100\n", ""));
        assert_eq!(
            msg,
            "session.toml line 2: missing required key 'imu.rate_hz'"
        );
        let text = MINIMAL.replace("segment = \"torso\"\n", "");
        assert_eq!(
            err(&text),
            format!(
                "session.toml line {}: missing required key 'imu.sensors.T.segment'",
                line_of(&text, "[imu.sensors.T]")
            )
        );
        let text = MINIMAL.replace("[sync]\nmethod = \"jumps\"\njumps = 3\n", "");
        assert_eq!(err(&text), "session.toml: missing required key 'sync'");
        let msg = err(&MINIMAL.replace("format = \"session/1\"\n", ""));
        assert_eq!(msg, "session.toml: missing required key 'format'");
    }

    #[test]
    fn other_format_versions_are_rejected_before_the_schema() {
        // A session/2 key must not be reported as a typo.
        let text = MINIMAL.replace("session/1", "session/2") + "[new_in_v2]\n";
        assert_eq!(
            err(&text),
            "session.toml line 1, key format: 'session/2' is not supported; this reader reads 'session/1' only"
        );
        let msg = err(&MINIMAL.replace("\"session/1\"", "1"));
        assert!(msg.contains("'1' is not supported"), "{msg}");
    }

    #[test]
    fn wrong_type_keeps_toml_message_and_position() {
        let text = MINIMAL.replace("rate_hz = 100", "rate_hz = \"fast\"");
        let msg = err(&text);
        assert!(
            msg.starts_with("session.toml line 3, column 11: invalid type: string \"fast\""),
            "{msg}"
        );
    }

    #[test]
    fn unknown_segment_is_named() {
        let text = MINIMAL.replace("\"torso\"", "\"chest\"");
        let msg = err(&text);
        assert!(
            msg.starts_with(&format!(
                "session.toml line {}, key imu.sensors.T.segment: 'chest' is not a segment name (expected one of: torso, ",
                line_of(&text, "chest")
            )),
            "{msg}"
        );
    }

    #[test]
    fn duplicate_segment_is_rejected() {
        let text = FULL.replace(
            "segment = \"left_upper_arm\"",
            "segment = \"right_upper_arm\"",
        );
        let msg = err(&text);
        // The map is visited in name order: LA comes before RA.
        assert!(
            msg.contains("segment 'right_upper_arm' already has sensor 'LA'"),
            "{msg}"
        );
        assert!(msg.contains("imu.sensors.RA.segment"), "{msg}");
        assert!(msg.starts_with("session.toml line "), "{msg}");
    }

    #[test]
    fn clock_must_name_a_sensor() {
        let text = MINIMAL.replace("clock = \"T\"", "clock = \"X\"");
        assert_eq!(
            err(&text),
            "session.toml line 4, key imu.clock: 'X' is not one of the sensors (T)"
        );
    }

    #[test]
    fn intervals_must_be_ordered_pairs() {
        let text = FULL.replace("plank = [0.5, 4.5]", "plank = [4.5, 0.5]");
        assert_eq!(
            err(&text),
            format!(
                "session.toml line {}, key calibration.plank: expected [start, end] in seconds with start < end, found [4.5, 0.5]",
                line_of(&text, "plank =")
            )
        );
        let msg = err(&FULL.replace("window = [23.0, 33.0]", "window = [23.0, 33.0, 40.0]"));
        assert!(msg.contains("key sync.window"), "{msg}");
        let msg = err(&FULL.replace("stand = [20.0, 23.0]", "stand = [20.0, nan]"));
        assert!(msg.contains("key calibration.stand"), "{msg}");
    }

    #[test]
    fn rate_must_be_positive_and_finite() {
        for bad in ["0", "-256.0", "nan", "inf", "1e300", "100001"] {
            let msg = err(&MINIMAL.replace("rate_hz = 100", &format!("rate_hz = {bad}")));
            assert!(
                msg.starts_with("session.toml line 3, key imu.rate_hz: "),
                "{msg}"
            );
        }
    }

    #[test]
    fn only_known_enum_values_are_accepted() {
        let msg = err(&MINIMAL.replace("method = \"jumps\"", "method = \"claps\""));
        assert!(
            msg.contains("key sync.method: 'claps' is not a sync method"),
            "{msg}"
        );
        let msg = err(&MINIMAL.replace(
            "plank_to_kinect",
            "stand_pose = \"t_pose\"\nplank_to_kinect",
        ));
        assert!(
            msg.contains("key calibration.stand_pose: 't_pose'"),
            "{msg}"
        );
        let msg = err(&MINIMAL.replace("jumps = 3", "jumps = 0"));
        assert!(
            msg.contains("key sync.jumps: 0 is not a number of jumps"),
            "{msg}"
        );
        let msg = err(&MINIMAL.replace("jumps = 3", "jumps = -2"));
        assert!(msg.contains("key sync.jumps: -2"), "{msg}");
    }

    #[test]
    fn sensor_files_must_stay_inside_the_session() {
        for bad in ["/etc/passwd", "../other/T.csv", "imu/../../T.csv", "", "."] {
            let text = MINIMAL.replace("\"imu/T.csv\"", &format!("{bad:?}"));
            let msg = err(&text);
            assert!(
                msg.starts_with(&format!(
                    "session.toml line {}, key imu.sensors.T.file: ",
                    line_of(&text, "file =")
                )),
                "{bad}: {msg}"
            );
        }
        let text = FULL.replace("imu/RA.csv", "imu/T.csv");
        let msg = err(&text);
        assert!(msg.contains("is already the file of sensor"), "{msg}");
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
            let _ = parse(&text);
        }

        #[test]
        fn damaged_manifests_never_panic_and_always_name_the_file(
            start in 0usize..1200, len in 0usize..40, insert in "[\\[\\]=\"a-z0-9. \n,é]{0,8}"
        ) {
            let mut text: Vec<char> = FULL.chars().collect();
            let start = start.min(text.len());
            let end = (start + len).min(text.len());
            text.splice(start..end, insert.chars());
            let text: String = text.into_iter().collect();
            if let Err(e) = parse(&text) {
                proptest::prop_assert!(e.to_string().starts_with("session.toml"), "{}", e);
            }
        }
    }

    #[test]
    fn missing_file_names_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("session.toml");
        let msg = read_manifest(&path).unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("{}: cannot read", path.display())),
            "{msg}"
        );
    }
}
