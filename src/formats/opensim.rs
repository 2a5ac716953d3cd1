//! The fused result in OpenSim's text formats: `fused.trc` (the joints as
//! markers, mm: for scaling and marker-based inverse kinematics),
//! `fused_angles.mot` (the knee and elbow angles, degrees) and
//! `fused_orientations.sto` (each sensor's orientation as OpenSense reads
//! IMU orientations: one quaternion `w,x,y,z` per sensor column, named
//! after the OpenSim body it rides on, `femur_r_imu` ...).
//!
//! All are in the camera frame, y up like OpenSim's ground; OpenSense's
//! `sensor_to_opensim_rotations` can stay the identity for the vertical
//! (its heading is aligned to the base IMU anyway). Unknown values: an
//! empty TRC field (OpenSim's missing marker), `NaN` in .mot and .sto.

use std::io::{self, Write};
use std::path::Path;

use nalgebra::UnitQuaternion;

use super::atomic::{write_atomically, WriteError};
use crate::eval::angles::AngleSeries;
use crate::imu::median_step;
use crate::skeleton::{Joint, Pose, Segment};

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

/// Writes `fused.trc`: one marker per joint (named as in skeleton.csv), mm.
pub fn write_trc(path: &Path, time_s: &[f64], poses: &[Pose]) -> Result<(), WriteError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    write_atomically(path, |out| trc_rows(out, &name, time_s, poses))
}

fn trc_rows(out: &mut dyn Write, name: &str, time_s: &[f64], poses: &[Pose]) -> io::Result<()> {
    let frames = time_s.len().min(poses.len());
    let rate = rate_hz(time_s);
    writeln!(out, "PathFileType\t4\t(X/Y/Z)\t{name}")?;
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
    for (frame, (t, pose)) in time_s.iter().zip(poses).enumerate() {
        let mut line = format!("{}\t{t:.6}", frame + 1);
        for p in &pose.joints {
            match p.filter(|p| p.iter().all(|c| c.is_finite())) {
                Some(p) => {
                    for c in p.iter() {
                        line.push_str(&format!("\t{:.4}", c * 1000.0));
                    }
                }
                None => line.push_str("\t\t\t"),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// Writes `fused_angles.mot`: `time` then the series' columns (degrees).
pub fn write_mot(path: &Path, series: &AngleSeries) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "fused_angles")?;
        writeln!(out, "version=1")?;
        writeln!(out, "nRows={}", series.time_s.len())?;
        writeln!(out, "nColumns={}", series.columns.len() + 1)?;
        writeln!(out, "inDegrees=yes")?;
        writeln!(out, "endheader")?;
        let names: Vec<&str> = series.columns.iter().map(|(n, _)| n.as_str()).collect();
        writeln!(out, "time\t{}", names.join("\t"))?;
        for (k, t) in series.time_s.iter().enumerate() {
            let mut line = format!("{t:.6}");
            for (_, values) in &series.columns {
                line.push('\t');
                push_number(&mut line, values.get(k).copied().unwrap_or(f64::NAN), 6);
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

/// Writes `fused_orientations.sto` in OpenSense's layout.
pub fn write_orientations_sto(
    path: &Path,
    time_s: &[f64],
    sensors: &[SensorOrientations<'_>],
) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "DataRate={:.6}", rate_hz(time_s))?;
        writeln!(out, "DataType=Quaternion")?;
        writeln!(out, "version=3")?;
        writeln!(out, "OpenSimVersion=4.1")?;
        writeln!(out, "endheader")?;
        let names: Vec<&str> = sensors.iter().map(|s| s.name).collect();
        writeln!(out, "time\t{}", names.join("\t"))?;
        for (k, t) in time_s.iter().enumerate() {
            let mut line = format!("{t:.6}");
            for s in sensors {
                line.push('\t');
                match s.rotation.get(k).copied().flatten() {
                    Some(q) => {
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
        let mut out = Vec::new();
        trc_rows(&mut out, "x.trc", &[0.0, 0.01], &[pose, pose]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "PathFileType\t4\t(X/Y/Z)\tx.trc");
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
        assert_eq!(&row[..5], ["1", "0.000000", "", "", ""]);
        assert_eq!(&row[5..8], ["1.0000", "1000.0000", "-2500.0000"]);
    }

    #[test]
    fn sto_and_mot_layouts() {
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
        )
        .unwrap();
        let text = std::fs::read_to_string(&sto).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "DataRate=2.000000");
        assert_eq!(lines[4], "endheader");
        assert_eq!(lines[5], "time\ttibia_r_imu");
        let parts: Vec<f64> = lines[6]
            .split('\t')
            .nth(1)
            .unwrap()
            .split(',')
            .map(|v| v.parse().unwrap())
            .collect();
        assert!((parts[0] - q.w).abs() < 1e-9 && (parts[2] - q.j).abs() < 1e-9);
        assert_eq!(lines[7], "0.500000\tNaN,NaN,NaN,NaN");
        let mot = tmp.path().join("a.mot");
        let series = AngleSeries {
            time_s: vec![0.0, 0.5],
            columns: vec![("right_knee_flexion_deg".into(), vec![12.5, f64::NAN])],
        };
        write_mot(&mot, &series).unwrap();
        let text = std::fs::read_to_string(&mot).unwrap();
        assert!(text.contains("nRows=2\nnColumns=2\ninDegrees=yes\nendheader\ntime\tright_knee_flexion_deg\n0.000000\t12.500000\n0.500000\tNaN\n"), "{text}");
    }
}
