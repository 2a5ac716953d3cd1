//! The fused result in OpenSim's text formats: `fused.trc` (the joints as
//! markers, mm: for scaling and marker-based inverse kinematics),
//! `fused_angles.mot` (the knee and elbow angles as OpenSim coordinates,
//! degrees) and `fused_orientations.sto` (each sensor's orientation as
//! OpenSense reads IMU orientations: one quaternion `w,x,y,z` per sensor
//! column, named after the OpenSim body it rides on, `femur_r_imu` ...).
//!
//! Frame: the [`ExportFrame`] given, by default the lab frame with y up,
//! x forward and z to the subject's right (OpenSim's ground); its map from
//! the camera frame is written into each file: on the TRC's first line
//! after the file name (TRCFileAdapter keeps that text as the `header`
//! metadata; extra keys on lines 2-3 it refuses), as a header line of the
//! MOT and STO (`skelfuse_frame=...`, which OpenSim keeps as metadata).
//!
//! Unknown values: `NaN` in the TRC (OpenSim's missing marker; an empty
//! field at the end of a row would be dropped by TRCFileAdapter, which then
//! counts one column short) and in the STO. The MOT has none: OpenSim's
//! `Storage` stops reading at the first row holding a NaN, so
//! [`mot_coordinates`] trims the rows before the first and after the last
//! with every coordinate known and fills the gaps between linearly, and the
//! header and [`MotCoordinates::filled`] say which.

use std::io::{self, Write};
use std::path::Path;

use nalgebra::UnitQuaternion;

use crate::atomic::{write_atomically, WriteError};
use crate::export::lab_frame::ExportFrame;
use skelfuse_core::eval::angles::AngleSeries;
use skelfuse_core::imu::median_step;
use skelfuse_core::skeleton::{Joint, Pose, Segment};

/// The OpenSim body (Rajagopal / OpenSense models) a segment's sensor
/// rides on, as OpenSense names its IMU frames.
pub fn opensense_imu_name(segment: Segment) -> &'static str {
    match segment {
        Segment::Torso => "torso_imu",
        Segment::RightUpperArm => "humerus_r_imu",
        Segment::LeftUpperArm => "humerus_l_imu",
        Segment::RightForearm => "radius_r_imu",
        Segment::LeftForearm => "radius_l_imu",
        Segment::RightThigh => "femur_r_imu",
        Segment::LeftThigh => "femur_l_imu",
        Segment::RightShank => "tibia_r_imu",
        Segment::LeftShank => "tibia_l_imu",
    }
}

/// The sampling rate the headers declare: from the median step.
fn rate_hz(time_s: &[f64]) -> f64 {
    median_step(time_s).map_or(f64::NAN, |step| 1.0 / step)
}

/// Writes `fused.trc`: one marker per joint (named as in skeleton.csv), mm,
/// in `frame`.
pub fn write_trc(
    path: &Path,
    time_s: &[f64],
    poses: &[Pose],
    frame: &ExportFrame,
) -> Result<(), WriteError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    write_atomically(path, |out| trc_rows(out, &name, time_s, poses, frame))
}

fn trc_rows(
    out: &mut dyn Write,
    name: &str,
    time_s: &[f64],
    poses: &[Pose],
    frame: &ExportFrame,
) -> io::Result<()> {
    let frames = time_s.len().min(poses.len());
    let rate = rate_hz(time_s);
    writeln!(out, "PathFileType\t4\t(X/Y/Z)\t{name} {}", frame.describe())?;
    writeln!(
        out,
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames"
    )?;
    writeln!(
        out,
        "{rate:.6}\t{rate:.6}\t{frames}\t{}\tmm\t{rate:.6}\t1\t{frames}",
        Joint::COUNT
    )?;
    let mut names = String::from("Frame#\tTime");
    let mut axes = String::from("\t");
    for (k, joint) in Joint::ALL.iter().enumerate() {
        names.push_str(&format!("\t{}\t\t", joint.as_str()));
        axes.push_str(&format!("\tX{n}\tY{n}\tZ{n}", n = k + 1));
    }
    writeln!(out, "{names}")?;
    writeln!(out, "{axes}")?;
    writeln!(out)?;
    for (k, (t, pose)) in time_s.iter().zip(poses).enumerate() {
        let mut line = format!("{}\t{t:.6}", k + 1);
        for p in &pose.joints {
            match p.filter(|p| p.iter().all(|c| c.is_finite())) {
                Some(p) => {
                    for c in frame.point(&p).iter() {
                        line.push_str(&format!("\t{:.4}", c * 1000.0));
                    }
                }
                None => line.push_str("\tNaN\tNaN\tNaN"),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// skelfuse's angles as the coordinates of OpenSim's Rajagopal 2015
/// model (the OpenSense model): (coordinate, angles.csv column, sign).
/// In that model knee_angle and elbow_flex are 0 straight and positive in
/// flexion (ranges 0..120° and 0..150°), as skelfuse's flexions are. The
/// fused skeleton has no pelvis or foot orientation, so no hip or ankle
/// coordinate; the elbow's pronation is left out (pro_sup's zero is
/// the model's, not the ISB decomposition's). gait2392's knee_angle has
/// the opposite sign (negative in flexion): negate it for that model.
pub const OPENSIM_COORDINATES: [(&str, &str, f64); 4] = [
    ("knee_angle_r", "right_knee_flexion_deg", 1.0),
    ("knee_angle_l", "left_knee_flexion_deg", 1.0),
    ("elbow_flex_r", "right_elbow_flexion_deg", 1.0),
    ("elbow_flex_l", "left_elbow_flexion_deg", 1.0),
];

/// The MOT's table: OpenSim coordinates with every row known.
#[derive(Debug, Clone, PartialEq)]
pub struct MotCoordinates {
    /// The kept rows' times, s, session clock (the fused angles' own).
    pub time_s: Vec<f64>,
    /// (coordinate name, degrees).
    pub columns: Vec<(String, Vec<f64>)>,
    /// Rows of the input left out before and after the kept ones (some
    /// coordinate unknown there, nothing to interpolate from).
    pub trimmed: (usize, usize),
    /// Per coordinate, the runs filled by linear interpolation: (first,
    /// last) rows of the table, inclusive.
    pub filled: Vec<(String, Vec<(usize, usize)>)>,
}

/// Why there is no MOT.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MotError {
    /// The fused angles lack the named column an OpenSim coordinate is taken from.
    #[error("fused_angles.mot: the angles have no column {0}")]
    MissingColumn(&'static str),
    /// No instant has every coordinate known, so there is no row to write.
    #[error("fused_angles.mot: no instant has every coordinate known")]
    NoCompleteRow,
}

/// The coordinates of [`OPENSIM_COORDINATES`] from `angles`, trimmed and
/// filled as OpenSim's `Storage` needs (see the module's notes).
pub fn mot_coordinates(angles: &AngleSeries) -> Result<MotCoordinates, MotError> {
    let mut columns = Vec::new();
    for (name, column, sign) in OPENSIM_COORDINATES {
        let values = angles
            .column(column)
            .ok_or(MotError::MissingColumn(column))?;
        columns.push((
            name.to_string(),
            values.iter().map(|v| v * sign).collect::<Vec<f64>>(),
        ));
    }
    let n = angles.time_s.len();
    let complete = |k: usize| columns.iter().all(|(_, v)| v[k].is_finite());
    let first = (0..n)
        .find(|&k| complete(k))
        .ok_or(MotError::NoCompleteRow)?;
    let last = (0..n).rev().find(|&k| complete(k)).unwrap_or(first);
    let time_s = angles.time_s[first..=last].to_vec();
    let mut filled = Vec::new();
    for (name, values) in &mut columns {
        let mut kept = values[first..=last].to_vec();
        let runs = fill_linear(&time_s, &mut kept);
        *values = kept;
        filled.push((name.clone(), runs));
    }
    Ok(MotCoordinates {
        time_s,
        columns,
        trimmed: (first, n - 1 - last),
        filled,
    })
}

/// Fills every interior run of non-finite values linearly in time between
/// its known neighbours (the first and last values are known); returns the
/// runs filled.
fn fill_linear(time_s: &[f64], values: &mut [f64]) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut k = 0;
    while k < values.len() {
        if values[k].is_finite() {
            k += 1;
            continue;
        }
        let start = k;
        while !values[k].is_finite() {
            k += 1;
        }
        let (a, b) = (start - 1, k);
        for i in start..k {
            let f = (time_s[i] - time_s[a]) / (time_s[b] - time_s[a]);
            values[i] = values[a] + (values[b] - values[a]) * f;
        }
        runs.push((start, k - 1));
    }
    runs
}

/// Writes `fused_angles.mot`: `time` then the coordinates (degrees); the
/// header says what was trimmed and filled, and `frame_note` the frame of
/// the other exports (a MOT's angles are the same in any frame).
pub fn write_mot(path: &Path, table: &MotCoordinates, frame_note: &str) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "fused_angles")?;
        writeln!(out, "version=1")?;
        writeln!(out, "nRows={}", table.time_s.len())?;
        writeln!(out, "nColumns={}", table.columns.len() + 1)?;
        writeln!(out, "inDegrees=yes")?;
        writeln!(out, "skelfuse_frame={frame_note}")?;
        writeln!(
            out,
            "skelfuse_trimmed=rows with a coordinate unknown left out: {} at the start, {} at the end",
            table.trimmed.0, table.trimmed.1
        )?;
        for (name, runs) in &table.filled {
            let rows: usize = runs.iter().map(|(a, b)| b - a + 1).sum();
            writeln!(
                out,
                "skelfuse_filled_{name}={rows} rows in {} gaps filled linearly (fused_angles_filled.csv lists them)",
                runs.len()
            )?;
        }
        writeln!(out, "endheader")?;
        let names: Vec<&str> = table.columns.iter().map(|(n, _)| n.as_str()).collect();
        writeln!(out, "time\t{}", names.join("\t"))?;
        for (k, t) in table.time_s.iter().enumerate() {
            let mut line = format!("{t:.6}");
            for (_, values) in &table.columns {
                line.push('\t');
                push_number(&mut line, values[k], 6);
            }
            writeln!(out, "{line}")?;
        }
        Ok(())
    })
}

/// One sensor's orientations for [`write_orientations_sto`].
pub struct SensorOrientations<'a> {
    /// The column name (see [`opensense_imu_name`]).
    pub name: &'a str,
    /// Sensor → camera, one per time; `None` where unknown.
    pub rotation: Vec<Option<UnitQuaternion<f64>>>,
}

/// Writes `fused_orientations.sto` in OpenSense's layout, each orientation
/// as sensor → `frame`.
pub fn write_orientations_sto(
    path: &Path,
    time_s: &[f64],
    sensors: &[SensorOrientations<'_>],
    frame: &ExportFrame,
) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "DataRate={:.6}", rate_hz(time_s))?;
        writeln!(out, "DataType=Quaternion")?;
        writeln!(out, "version=3")?;
        writeln!(out, "OpenSimVersion=4.1")?;
        writeln!(out, "skelfuse_frame={}", frame.describe())?;
        writeln!(out, "endheader")?;
        let names: Vec<&str> = sensors.iter().map(|s| s.name).collect();
        writeln!(out, "time\t{}", names.join("\t"))?;
        for (k, t) in time_s.iter().enumerate() {
            let mut line = format!("{t:.6}");
            for s in sensors {
                line.push('\t');
                match s.rotation.get(k).copied().flatten() {
                    Some(q) => {
                        let q = frame.orientation(&q);
                        line.push_str(&format!("{:.9},{:.9},{:.9},{:.9}", q.w, q.i, q.j, q.k))
                    }
                    None => line.push_str("NaN,NaN,NaN,NaN"),
                }
            }
            writeln!(out, "{line}")?;
        }
        Ok(())
    })
}

fn push_number(line: &mut String, value: f64, decimals: usize) {
    if value.is_finite() {
        line.push_str(&format!("{value:.decimals$}"));
    } else {
        line.push_str("NaN");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn trc_layout_and_gaps() {
        let mut pose = Pose::from_positions([Vector3::new(0.001, 1.0, -2.5); Joint::COUNT]);
        pose.set(Joint::Head, None);
        pose.set(Joint::LeftFoot, None);
        let mut out = Vec::new();
        trc_rows(
            &mut out,
            "x.trc",
            &[0.0, 0.01],
            &[pose, pose],
            &ExportFrame::camera(),
        )
        .unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(
            lines[0].starts_with("PathFileType\t4\t(X/Y/Z)\tx.trc camera frame"),
            "{}",
            lines[0]
        );
        assert_eq!(lines[0].split('\t').count(), 4);
        assert!(
            lines[2].starts_with("100.000000\t100.000000\t2\t15\tmm\t"),
            "{}",
            lines[2]
        );
        assert!(
            lines[3].starts_with("Frame#\tTime\thead\t\t\tneck\t\t\t"),
            "{}",
            lines[3]
        );
        assert!(lines[4].starts_with("\t\tX1\tY1\tZ1\tX2"), "{}", lines[4]);
        assert_eq!(lines[5], "");
        let row: Vec<&str> = lines[6].split('\t').collect();
        assert_eq!(row.len(), 2 + 3 * Joint::COUNT);
        assert_eq!(&row[..5], ["1", "0.000000", "NaN", "NaN", "NaN"]);
        assert_eq!(&row[5..8], ["1.0000", "1000.0000", "-2500.0000"]);
        // The last marker unknown: the row still ends in three fields.
        assert_eq!(&row[row.len() - 3..], ["NaN", "NaN", "NaN"]);
    }

    #[test]
    fn sto_layout() {
        let tmp = tempfile::tempdir().unwrap();
        let sto = tmp.path().join("o.sto");
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1.0);
        write_orientations_sto(
            &sto,
            &[0.0, 0.5],
            &[SensorOrientations {
                name: opensense_imu_name(Segment::RightShank),
                rotation: vec![Some(q), None],
            }],
            &ExportFrame::camera(),
        )
        .unwrap();
        let text = std::fs::read_to_string(&sto).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "DataRate=2.000000");
        assert!(lines[4].starts_with("skelfuse_frame=camera frame"));
        assert_eq!(lines[4].matches('=').count(), 1, "{}", lines[4]);
        assert_eq!(lines[5], "endheader");
        assert_eq!(lines[6], "time\ttibia_r_imu");
        let parts: Vec<f64> = lines[7]
            .split('\t')
            .nth(1)
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert!((parts[0] - q.w).abs() < 1e-9 && (parts[2] - q.j).abs() < 1e-9);
        assert_eq!(lines[8], "0.500000\tNaN,NaN,NaN,NaN");
    }

    fn four(time_s: Vec<f64>, knee_r: Vec<f64>) -> AngleSeries {
        let n = time_s.len();
        let mut columns = vec![("right_knee_flexion_deg".to_string(), knee_r)];
        for (_, c, _) in &OPENSIM_COORDINATES[1..] {
            columns.push((c.to_string(), (0..n).map(|k| k as f64).collect()));
        }
        AngleSeries { time_s, columns }
    }

    #[test]
    fn the_mot_is_trimmed_to_known_rows_and_filled_between() {
        let nan = f64::NAN;
        let t = vec![0.0, 0.1, 0.2, 0.3, 0.4, 0.6, 0.7, 0.8];
        let a = four(t, vec![nan, 10.0, nan, nan, 40.0, 60.0, 70.0, nan]);
        let m = mot_coordinates(&a).unwrap();
        assert_eq!(m.trimmed, (1, 1));
        assert_eq!(m.time_s, [0.1, 0.2, 0.3, 0.4, 0.6, 0.7]);
        assert_eq!(m.columns[0].0, "knee_angle_r");
        let knee = &m.columns[0].1;
        assert!((knee[1] - 20.0).abs() < 1e-12 && (knee[2] - 30.0).abs() < 1e-12);
        assert_eq!(m.filled[0], ("knee_angle_r".to_string(), vec![(1, 2)]));
        assert!(m.filled[1].1.is_empty());
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("a.mot");
        write_mot(&path, &m, "camera frame").unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let (head, body) = text.split_once("endheader\n").unwrap();
        assert!(
            head.contains("nRows=6\nnColumns=5\ninDegrees=yes\n"),
            "{head}"
        );
        assert!(!body.contains("NaN"), "{body}");
        assert!(body.starts_with("time\tknee_angle_r\tknee_angle_l\telbow_flex_r\telbow_flex_l\n0.100000\t10.000000\t1.000000"), "{body}");
        let all_nan = four(vec![0.0, 1.0], vec![nan, nan]);
        assert_eq!(mot_coordinates(&all_nan), Err(MotError::NoCompleteRow));
    }
}
