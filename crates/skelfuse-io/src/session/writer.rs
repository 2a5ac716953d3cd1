//! Writes a session folder in the layout of ../shared/spec/session-format.md
//! (session.toml, imu/NAME.csv, kinect.csv, reference.csv): the simulator's
//! output, the live recording, a device import.
//! Every file goes through [`write_atomically`]: it appears whole or not at
//! all.
//!
//! Each CSV has a streaming writer taking an iterator of rows (an hour of
//! 256 Hz samples never needs to be in memory) and [`write_session`] writes in-memory data with the same functions, so both
//! give the same bytes. Numbers are fixed-point with the resolution the
//! data has: times to 1 µs (IMU, Kinect) or 0.1 ms (250 Hz truth), specific
//! force 1e-5 m/s², angular rate 1e-6 rad/s, Kinect positions 0.1 mm, truth
//! positions 10 µm, quaternions 1e-6, angles 1e-4 degrees. A value that is
//! not finite is an empty field (a gap, as the readers take it).

use std::io;
use std::path::{Path, PathBuf};

use crate::atomic::{write_atomically, WriteError};
use crate::session::{
    kinect_columns, ImuSeries, Manifest, Session, StandPose, SyncMethod, DEFAULT_ACC_RANGE_G,
    DEFAULT_GYR_RANGE_DPS, FORMAT, IMU_COLUMNS, KINECT_FILE, MAG_COLUMNS, MANIFEST_FILE,
    REFERENCE_FILE,
};
use nalgebra::Vector3;
use skelfuse_core::eval::angles::AngleSeries;
use skelfuse_core::imu::ImuSample;
use skelfuse_core::skeleton::KinectFrame;

/// Appends `x` with `decimals` digits after the point (round half away
/// from zero); nothing when `x` is not finite. Much faster than `format!`
/// for the millions of numbers of a long session, and exact for |x| < 9e9.
pub fn push_fixed(out: &mut String, x: f64, decimals: u32) {
    if !x.is_finite() {
        return;
    }
    let scale = 10u64.pow(decimals);
    let scaled = (x * scale as f64).round();
    if scaled.abs() >= 9.0e18 {
        out.push_str(&format!("{x:.*}", decimals as usize));
        return;
    }
    let v = scaled as i64;
    if v < 0 {
        out.push('-');
    }
    let v = v.unsigned_abs();
    let (int, frac) = (v / scale, v % scale);
    let mut digits = [0u8; 20];
    let mut n = 0;
    let mut i = int;
    loop {
        digits[n] = b'0' + (i % 10) as u8;
        n += 1;
        i /= 10;
        if i == 0 {
            break;
        }
    }
    for k in (0..n).rev() {
        out.push(digits[k] as char);
    }
    if decimals > 0 {
        out.push('.');
        let mut f = frac;
        let mut fd = [b'0'; 20];
        for k in (0..decimals as usize).rev() {
            fd[k] = b'0' + (f % 10) as u8;
            f /= 10;
        }
        for &d in &fd[..decimals as usize] {
            out.push(d as char);
        }
    }
}

/// An `InvalidData` error: data a writer was given that the format cannot hold.
pub fn invalid(msg: impl Into<String>) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.into())
}

/// Refuses a `what` time that is not finite or does not come after
/// `previous` (the session format's times strictly increase), and makes
/// it the new `previous`.
fn check_increasing(what: &str, time_s: f64, previous: &mut f64) -> io::Result<()> {
    if !(time_s.is_finite() && time_s > *previous) {
        return Err(invalid(format!(
            "{what} time {time_s} does not come after {previous}"
        )));
    }
    *previous = time_s;
    Ok(())
}

/// A TOML key: bare when it can be, quoted otherwise.
fn toml_key(key: &str) -> String {
    let bare = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        key.to_string()
    } else {
        toml_string(key)
    }
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The manifest as TOML text in the spec's layout, `comments` as `#` lines
/// on top; sensors in segment order.
pub fn manifest_toml(manifest: &Manifest, comments: &[String]) -> String {
    let mut s = String::new();
    for c in comments {
        for line in c.lines() {
            s.push_str("# ");
            s.push_str(line);
            s.push('\n');
        }
    }
    s.push_str(&format!("format = {}\n\n[imu]\n", toml_string(FORMAT)));
    s.push_str(&format!("rate_hz = {:?}\n", manifest.imu.rate_hz));
    s.push_str(&format!("clock = {}\n", toml_string(&manifest.imu.clock)));
    let mut sensors: Vec<_> = manifest.imu.sensors.iter().collect();
    sensors.sort_by_key(|(name, cfg)| (cfg.segment, (*name).clone()));
    for (name, cfg) in sensors {
        s.push_str(&format!("\n[imu.sensors.{}]\n", toml_key(name)));
        s.push_str(&format!(
            "file = {}\n",
            toml_string(&cfg.file.to_string_lossy().replace('\\', "/"))
        ));
        s.push_str(&format!(
            "segment = {}\n",
            toml_string(cfg.segment.as_str())
        ));
        // The defaults are left out: a manifest states a range only when
        // the device's differs.
        if cfg.acc_range_g != DEFAULT_ACC_RANGE_G {
            s.push_str(&format!("acc_range_g = {:?}\n", cfg.acc_range_g));
        }
        if cfg.gyr_range_dps != DEFAULT_GYR_RANGE_DPS {
            s.push_str(&format!("gyr_range_dps = {:?}\n", cfg.gyr_range_dps));
        }
    }
    let interval = |i: &crate::session::Interval| format!("[{:.6}, {:.6}]", i.start_s, i.end_s);
    let c = &manifest.calibration;
    s.push_str("\n[calibration]\n");
    if let Some(p) = &c.plank {
        s.push_str(&format!("plank = {}\n", interval(p)));
    }
    if let Some(q) = c.plank_to_kinect {
        s.push_str(&format!(
            "plank_to_kinect = [{:.9}, {:.9}, {:.9}, {:.9}]\n",
            q.w, q.i, q.j, q.k
        ));
    }
    if let Some(st) = &c.stand {
        s.push_str(&format!("stand = {}\n", interval(st)));
    }
    match c.stand_pose {
        Some(StandPose::Neutral) => s.push_str("stand_pose = \"neutral\"\n"),
        Some(StandPose::NPose) => s.push_str("stand_pose = \"n-pose\"\n"),
        None => {}
    }
    s.push_str("\n[sync]\n");
    match manifest.sync.method {
        SyncMethod::Jumps => {
            s.push_str("method = \"jumps\"\n");
            s.push_str(&format!("jumps = {}\n", manifest.sync.jumps));
        }
        SyncMethod::Motion => s.push_str("method = \"motion\"\n"),
    }
    match manifest.sync.windows.as_slice() {
        [] => {}
        [w] => s.push_str(&format!("window = {}\n", interval(w))),
        windows => {
            let list: Vec<String> = windows.iter().map(interval).collect();
            s.push_str(&format!("windows = [{}]\n", list.join(", ")));
        }
    }
    s
}

/// Writes the manifest (session.toml) to `path` atomically: [`manifest_toml`]'s text, `comments` as `#` lines on top.
pub fn write_manifest(
    path: &Path,
    manifest: &Manifest,
    comments: &[String],
) -> Result<(), WriteError> {
    let text = manifest_toml(manifest, comments);
    write_atomically(path, |out| out.write_all(text.as_bytes()))
}

/// Writes a 6-axis IMU CSV (`time_s,acc_*,gyr_*`); times must strictly
/// increase.
pub fn write_imu_csv<I>(path: &Path, samples: I) -> Result<(), WriteError>
where
    I: IntoIterator<Item = ImuSample>,
{
    write_imu_rows(path, samples.into_iter().map(|s| (s, None)), false)
}

/// Writes a 9-axis IMU CSV (`time_s,acc_*,gyr_*,mag_*`): each sample with
/// its magnetometer reading, µT (`None`: the row's mag fields empty);
/// times must strictly increase.
pub fn write_marg_csv<I>(path: &Path, rows: I) -> Result<(), WriteError>
where
    I: IntoIterator<Item = (ImuSample, Option<Vector3<f64>>)>,
{
    write_imu_rows(path, rows, true)
}

/// Writes `series` as it was read: with the `mag_*` columns when it has them.
pub fn write_imu_series(path: &Path, series: &ImuSeries) -> Result<(), WriteError> {
    match series.has_mag() {
        true => write_marg_csv(path, series.with_mag().map(|(s, mag)| (*s, mag))),
        false => write_imu_csv(path, series.samples.iter().copied()),
    }
}

fn write_imu_rows<I>(path: &Path, rows: I, has_mag: bool) -> Result<(), WriteError>
where
    I: IntoIterator<Item = (ImuSample, Option<Vector3<f64>>)>,
{
    write_atomically(path, |out| {
        let mut header: Vec<&str> = IMU_COLUMNS.to_vec();
        if has_mag {
            header.extend(MAG_COLUMNS);
        }
        writeln!(out, "{}", header.join(","))?;
        let mut line = String::with_capacity(96);
        let mut previous = f64::NEG_INFINITY;
        for (s, mag) in rows {
            check_increasing("IMU", s.time_s, &mut previous)?;
            line.clear();
            push_imu_row(&mut line, &s, has_mag, mag.as_ref());
            line.push('\n');
            out.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

/// Appends one IMU CSV row (no line end): the file's and the live
/// stream's (`live::protocol`) numbers are the same text. With `has_mag`
/// the row has the three magnetometer fields: `mag`'s reading, or empty.
pub fn push_imu_row(line: &mut String, s: &ImuSample, has_mag: bool, mag: Option<&Vector3<f64>>) {
    push_fixed(line, s.time_s, 6);
    for v in s.acc.iter() {
        line.push(',');
        push_fixed(line, *v, 5);
    }
    for v in s.gyr.iter() {
        line.push(',');
        push_fixed(line, *v, 6);
    }
    if has_mag {
        for k in 0..3 {
            line.push(',');
            if let Some(m) = mag {
                push_fixed(line, m[k], 4);
            }
        }
    }
}

/// Appends one kinect.csv row (no line end), confidence-0 joints with
/// empty coordinates.
pub fn push_kinect_row(line: &mut String, f: &KinectFrame) {
    push_fixed(line, f.time_s, 6);
    for j in &f.joints {
        let c = j.confidence;
        match j.position {
            Some(p) if c > 0.0 && p.iter().all(|v| v.is_finite()) => {
                for v in p.iter() {
                    line.push(',');
                    push_fixed(line, *v, 4);
                }
            }
            _ => line.push_str(",,,"),
        }
        line.push(',');
        line.push_str(if c >= 1.0 {
            "1"
        } else if c > 0.0 {
            "0.5"
        } else {
            "0"
        });
    }
}

/// Writes kinect.csv: confidence-0 joints have empty coordinates.
pub fn write_kinect_csv<I>(path: &Path, frames: I) -> Result<(), WriteError>
where
    I: IntoIterator<Item = KinectFrame>,
{
    write_atomically(path, |out| {
        writeln!(out, "{}", kinect_columns().join(","))?;
        let mut line = String::with_capacity(512);
        let mut previous = f64::NEG_INFINITY;
        for f in frames {
            check_increasing("Kinect", f.time_s, &mut previous)?;
            line.clear();
            push_kinect_row(&mut line, &f);
            line.push('\n');
            out.write_all(line.as_bytes())?;
        }
        Ok(())
    })
}

/// The reference.csv layout: `time_s,<names>` then, per row, the time and
/// the angles, all to 1e-4.
fn write_reference_lines<'a, I, V>(
    out: &mut dyn io::Write,
    names: impl IntoIterator<Item = &'a str>,
    rows: I,
) -> io::Result<()>
where
    I: IntoIterator<Item = (f64, V)>,
    V: IntoIterator<Item = f64>,
{
    let header: Vec<&str> = std::iter::once("time_s").chain(names).collect();
    writeln!(out, "{}", header.join(","))?;
    let mut line = String::with_capacity(64);
    for (t, values) in rows {
        line.clear();
        push_fixed(&mut line, t, 4);
        for v in values {
            line.push(',');
            push_fixed(&mut line, v, 4);
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Writes reference.csv from rows of (session time, the four flexion
/// angles in `FLEXION_COLUMNS` order).
pub fn write_reference_rows<I>(path: &Path, rows: I) -> Result<(), WriteError>
where
    I: IntoIterator<Item = (f64, [f64; 4])>,
{
    let names = skelfuse_core::angles::FLEXION_COLUMNS
        .iter()
        .map(|(n, _)| *n);
    write_atomically(path, |out| write_reference_lines(out, names, rows))
}

/// Writes an [`AngleSeries`] in the reference.csv layout (any columns, in
/// the series' order), with the same number format as
/// [`write_reference_rows`].
pub fn write_reference_csv(path: &Path, series: &AngleSeries) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        series.check().map_err(|e| invalid(e.to_string()))?;
        let rows = series.time_s.iter().enumerate().map(|(row, t)| {
            let values = series.columns.iter().map(move |(_, v)| v[row]);
            (*t, values)
        });
        write_reference_lines(out, series.column_names(), rows)
    })
}

/// Writes a whole session (manifest, the manifest's sensor files, kinect.csv
/// and reference.csv when there is one) into `dir`.
pub fn write_session(dir: &Path, session: &Session, comments: &[String]) -> Result<(), WriteError> {
    write_manifest(&dir.join(MANIFEST_FILE), &session.manifest, comments)?;
    for rec in &session.imus {
        let file = session
            .manifest
            .imu
            .sensors
            .get(&rec.name)
            .map(|c| c.file.clone())
            .unwrap_or_else(|| PathBuf::from(format!("imu/{}.csv", rec.name)));
        write_imu_series(&dir.join(file), &rec.series)?;
    }
    write_kinect_csv(&dir.join(KINECT_FILE), session.kinect.iter().cloned())?;
    if let Some(r) = &session.reference {
        let series = AngleSeries {
            time_s: r.time_s.clone(),
            columns: r.columns.clone(),
        };
        write_reference_csv(&dir.join(REFERENCE_FILE), &series)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_numbers() {
        let f = |x: f64, d: u32| {
            let mut s = String::new();
            push_fixed(&mut s, x, d);
            s
        };
        assert_eq!(f(1.5, 3), "1.500");
        assert_eq!(f(-0.00390625, 6), "-0.003906");
        assert_eq!(f(36.42578125, 6), "36.425781");
        assert_eq!(f(-0.00001, 4), "0.0000");
        assert_eq!(f(9.80665, 0), "10");
        assert_eq!(f(f64::NAN, 3), "");
        assert_eq!(f(123456.0, 2), "123456.00");
        for x in [0.1234567, -2.5, 1e-9, 987.654321] {
            assert_eq!(f(x, 6), format!("{x:.6}").replace("-0.000000", "0.000000"));
        }
    }

    #[test]
    fn imu_files_with_and_without_mag_columns_write_back_as_read() {
        let nine = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z\n\
                    12.003906,0.00000,-0.02000,9.81000,0.000000,-0.002130,0.001060,1.5000,16.2000,-42.7000\n\
                    12.007812,0.00840,-0.01080,9.82000,0.001000,-0.002130,0.001060,,,\n\
                    12.011719,0.00910,0.00830,9.83000,0.002000,-0.002130,0.001060,1.5200,-16.2000,42.7000\n";
        let six = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z\n\
                   0.500000,0.00000,0.00000,9.81000,0.000000,0.000000,0.000000\n";
        let tmp = tempfile::tempdir().unwrap();
        for (name, text, has_mag) in [("nine.csv", nine, true), ("six.csv", six, false)] {
            let series = crate::session::read_imu_csv_from_reader(text.as_bytes(), name).unwrap();
            assert_eq!(series.has_mag(), has_mag);
            let path = tmp.path().join(name);
            write_imu_series(&path, &series).unwrap();
            assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
            let back = crate::session::read_imu_csv(&path).unwrap();
            assert_eq!(back.samples, series.samples);
            assert_eq!(back.mag.is_some(), has_mag);
            assert!((0..series.samples.len()).all(|i| back.mag_at(i) == series.mag_at(i)));
        }
        let series = crate::session::read_imu_csv_from_reader(nine.as_bytes(), "nine.csv").unwrap();
        assert_eq!(series.mag_at(0), Some(Vector3::new(1.5, 16.2, -42.7)));
        assert_eq!(series.mag_at(1), None);
        assert_eq!(series.mag_at(2), Some(Vector3::new(1.52, -16.2, 42.7)));
    }
}
