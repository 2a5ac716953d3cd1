//! x-io Technologies x-IMU3 logs (the x-IMU3 GUI's "data logger" folders):
//! one folder per device, named `<name> <serial> (<interface>)`, with
//! `Inertial.csv` (`Timestamp (us)`, gyroscope °/s, accelerometer g) and
//! `Quaternion.csv` (the device's own AHRS, sensor → North-West-Up).
//! Timestamps are the device's clock in microseconds (the GUI synchronises
//! the devices' clocks when it logs several).
//!
//! The magnetometer (`Magnetometer.csv`) is left out: it is in arbitrary
//! units at its own lower rate, and the fusion does not use it.

use std::io::Read;
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion};

use crate::devices::{file_stem, DeviceEarth, DeviceRecording, MAX_ACC_G, MAX_GYRO_DPS};
use crate::results::quaternion_csv::QuaternionSeries;
use crate::session::csv_table::{expect_header, CsvTable};
use crate::session::open_file;
use crate::session::{ImuSeries, SessionError};
use skelfuse_core::imu::ImuSample;
use skelfuse_core::sync::STANDARD_GRAVITY;

const INERTIAL: &str = "Inertial.csv";
const QUATERNION: &str = "Quaternion.csv";

const INERTIAL_COLUMNS: [&str; 7] = [
    "Timestamp (us)",
    "Gyroscope X (deg/s)",
    "Gyroscope Y (deg/s)",
    "Gyroscope Z (deg/s)",
    "Accelerometer X (g)",
    "Accelerometer Y (g)",
    "Accelerometer Z (g)",
];

const QUATERNION_COLUMNS: [&str; 5] = ["Timestamp (us)", "W", "X", "Y", "Z"];

/// Every device of a log folder (the subfolders with an `Inertial.csv`),
/// in name order.
pub fn read_ximu3_log(dir: &Path) -> Result<Vec<DeviceRecording>, SessionError> {
    let io = |source| SessionError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut folders: Vec<_> = std::fs::read_dir(dir)
        .map_err(io)?
        .map(|entry| entry.map(|e| e.path()).map_err(io))
        .collect::<Result<_, _>>()?;
    folders.retain(|p| p.join(INERTIAL).is_file());
    folders.sort();
    if folders.is_empty() {
        return Err(SessionError::NoRecordings {
            dir: dir.to_path_buf(),
            what: format!("no device folder (a subfolder with {INERTIAL}) in this x-IMU3 log"),
        });
    }
    folders.iter().map(|f| read_ximu3_device(f)).collect()
}

/// One device folder.
pub fn read_ximu3_device(dir: &Path) -> Result<DeviceRecording, SessionError> {
    let folder = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let series = read_inertial(&dir.join(INERTIAL))?;
    let quaternion = dir.join(QUATERNION);
    let orientation = if quaternion.is_file() {
        read_quaternions(&quaternion)?
    } else {
        QuaternionSeries::default()
    };
    Ok(DeviceRecording {
        name: file_stem(device_name(&folder)),
        series,
        orientation,
        earth: DeviceEarth::Nwu,
    })
}

/// `Right Lower Leg 64F61B2A (UDP)` → `Right Lower Leg`; a folder not
/// named that way keeps its name.
fn device_name(folder: &str) -> &str {
    let without_interface = match folder.rsplit_once(" (") {
        Some((head, tail)) if tail.ends_with(')') => head,
        _ => folder,
    };
    match without_interface.rsplit_once(' ') {
        Some((name, serial))
            // x-IMU3 serial numbers are eight hex digits.
            if !name.is_empty() && serial.len() == 8 && serial.chars().all(|c| c.is_ascii_hexdigit()) =>
        {
            name
        }
        _ => without_interface,
    }
}

fn open<R: Read>(source: R, path: &Path, columns: &[&str]) -> Result<CsvTable<R>, SessionError> {
    let table = CsvTable::open(source, path)?;
    let expected: Vec<String> = columns.iter().map(|c| c.to_string()).collect();
    expect_header(path, table.header(), &expected)?;
    Ok(table)
}

fn read_inertial(path: &Path) -> Result<ImuSeries, SessionError> {
    read_inertial_from_reader(open_file(path)?, path)
}

/// An `Inertial.csv` from any reader; `path` labels errors.
pub fn read_inertial_from_reader<R: Read>(
    source: R,
    path: &Path,
) -> Result<ImuSeries, SessionError> {
    let mut table = open(source, path, &INERTIAL_COLUMNS)?;
    let mut samples = Vec::new();
    let mut previous = None;
    while table.next_row()? {
        let us = table.time_after(0, previous)?;
        previous = Some(us);
        let gyr = table
            .vector_within([1, 2, 3], MAX_GYRO_DPS, "°/s")?
            .map(f64::to_radians);
        let acc = table.vector_within([4, 5, 6], MAX_ACC_G, "g")? * STANDARD_GRAVITY;
        samples.push(ImuSample::new(us * 1e-6, acc, gyr));
    }
    crate::session::series_from_samples(path, samples, None)
}

fn read_quaternions(path: &Path) -> Result<QuaternionSeries, SessionError> {
    read_quaternions_from_reader(open_file(path)?, path)
}

/// A `Quaternion.csv` from any reader; `path` labels errors.
pub fn read_quaternions_from_reader<R: Read>(
    source: R,
    path: &Path,
) -> Result<QuaternionSeries, SessionError> {
    let mut table = open(source, path, &QUATERNION_COLUMNS)?;
    let mut series = QuaternionSeries::default();
    let mut previous = None;
    while table.next_row()? {
        let us = table.time_after(0, previous)?;
        previous = Some(us);
        let q = Quaternion::new(
            table.finite_or_gap(1)?,
            table.finite_or_gap(2)?,
            table.finite_or_gap(3)?,
            table.finite_or_gap(4)?,
        );
        let norm = q.norm();
        series.time_s.push(us * 1e-6);
        // A gap (or a zero quaternion) is an unknown orientation, not an
        // error: the device simply did not send one.
        series
            .rotation
            .push((norm.is_finite() && norm > 0.5).then(|| UnitQuaternion::from_quaternion(q)));
    }
    Ok(series)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device(dir: &Path, inertial: &str, quaternion: Option<&str>) -> std::path::PathBuf {
        let folder = dir.join("Left Foot 64F0EBCE (UDP)");
        std::fs::create_dir_all(&folder).unwrap();
        std::fs::write(folder.join(INERTIAL), inertial).unwrap();
        if let Some(q) = quaternion {
            std::fs::write(folder.join(QUATERNION), q).unwrap();
        }
        folder
    }

    const HEAD: &str = "Timestamp (us),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g)";

    #[test]
    fn units_become_seconds_radians_and_metres_per_second_squared() {
        let tmp = tempfile::tempdir().unwrap();
        let folder = device(
            tmp.path(),
            &format!("{HEAD}\n1000000,180,0,-90,0,0,1\n1020000,0,0,0,0.5,0,0\n"),
            Some("Timestamp (us),W,X,Y,Z\n1000000,1,0,0,0\n1020000,0,0,0,0\n"),
        );
        let d = read_ximu3_device(&folder).unwrap();
        assert_eq!(d.name, "Left_Foot");
        let s = &d.series.samples;
        assert_eq!(s.len(), 2);
        assert!((s[0].time_s - 1.0).abs() < 1e-12 && (s[1].time_s - 1.02).abs() < 1e-12);
        assert!((s[0].gyr.x - std::f64::consts::PI).abs() < 1e-12);
        assert!((s[0].gyr.z + std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((s[0].acc.z - STANDARD_GRAVITY).abs() < 1e-12);
        assert!((s[1].acc.x - 0.5 * STANDARD_GRAVITY).abs() < 1e-12);
        assert_eq!(d.orientation.rotation[0], Some(UnitQuaternion::identity()));
        assert_eq!(
            d.orientation.rotation[1], None,
            "a zero quaternion is unknown"
        );
        assert_eq!(d.earth, DeviceEarth::Nwu);
    }

    #[test]
    fn faults_name_the_file_line_and_column() {
        let tmp = tempfile::tempdir().unwrap();
        let folder = device(
            tmp.path(),
            &format!("{HEAD}\n1000000,0,0,0,0,0,1\n1020000,0,zero,0,0,0,1\n"),
            None,
        );
        let e = read_ximu3_device(&folder).unwrap_err().to_string();
        assert!(e.contains("Inertial.csv") && e.contains("line 3"), "{e}");
        assert!(
            e.contains("Gyroscope Y (deg/s)") && e.contains("zero"),
            "{e}"
        );
        let folder = device(
            tmp.path(),
            &format!("{HEAD}\n1000000,0,0,0,0,0,1\n1000000,0,0,0,0,0,1\n"),
            None,
        );
        let e = read_ximu3_device(&folder).unwrap_err().to_string();
        assert!(e.contains("line 3"), "{e}");
        let folder = device(tmp.path(), "Timestamp (us),Gyroscope X (deg/s)\n", None);
        let e = read_ximu3_device(&folder).unwrap_err().to_string();
        assert!(e.contains("Inertial.csv"), "{e}");
        assert!(read_ximu3_log(&tmp.path().join("Left Foot 64F0EBCE (UDP)")).is_err());
    }

    #[test]
    fn values_beyond_any_device_range_are_refused() {
        let tmp = tempfile::tempdir().unwrap();
        for (row, column) in [
            ("1000000,0,1e23,0,0,0,1", "Gyroscope Y (deg/s)"),
            ("1000000,0,0,0,0,0,-2e4", "Accelerometer Z (g)"),
        ] {
            let folder = device(tmp.path(), &format!("{HEAD}\n{row}\n"), None);
            let e = read_ximu3_device(&folder).unwrap_err().to_string();
            assert!(
                e.contains("Inertial.csv line 2, column ") && e.contains(column),
                "{e}"
            );
            assert!(e.contains("beyond any sensor's range"), "{e}");
        }
        // The fastest real gyro's range reads.
        let folder = device(
            tmp.path(),
            &format!("{HEAD}\n1000000,4000,0,0,0,0,400\n"),
            None,
        );
        assert!(read_ximu3_device(&folder).is_ok());
    }

    #[test]
    fn device_names_drop_the_serial_and_the_interface() {
        assert_eq!(
            device_name("Right Lower Leg 64F61B2A (UDP)"),
            "Right Lower Leg"
        );
        assert_eq!(device_name("pelvis 64F0EDBF (USB)"), "pelvis");
        assert_eq!(device_name("my sensor"), "my sensor");
        assert_eq!(device_name("64F0EDBF"), "64F0EDBF");
    }
}
