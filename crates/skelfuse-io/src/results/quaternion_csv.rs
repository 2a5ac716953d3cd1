//! Orientation time series as CSV: `time_s,qw,qx,qy,qz`, what `skelfuse
//! orient` writes, and the same with a trailing `movement` column, the BROAD
//! ground truth (NaN where the optical system lost the markers).
//!
//! Values are written with Rust's shortest round-trip formatting, so reading
//! a file back gives the very same numbers.

use std::io::{self, Read, Write};
use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion};

use crate::atomic::{write_atomically, WriteError};
use crate::session::csv_table::{expect_header, CsvTable};
use crate::session::SessionError;

/// Columns of an orientation file.
pub const COLUMNS: [&str; 5] = ["time_s", "qw", "qx", "qy", "qz"];

/// An orientation per time; `None` where it is unknown.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QuaternionSeries {
    /// Times, s, as the file gives them (the recording's clock).
    pub time_s: Vec<f64>,
    /// The orientation at each time (sensor → earth), parallel to `time_s`; `None` where unknown (NaN in the file).
    pub rotation: Vec<Option<UnitQuaternion<f64>>>,
    /// The `movement` flag of a BROAD truth file; empty when there is none.
    pub movement: Vec<bool>,
}

/// Writes `time_s,qw,qx,qy,qz` atomically.
pub fn write_quaternion_csv(
    path: &Path,
    time_s: &[f64],
    rotation: &[UnitQuaternion<f64>],
) -> Result<(), WriteError> {
    write_atomically(path, |out| write_rows(out, time_s, rotation))
}

fn write_rows(
    out: &mut dyn Write,
    time_s: &[f64],
    rotation: &[UnitQuaternion<f64>],
) -> io::Result<()> {
    writeln!(out, "{}", COLUMNS.join(","))?;
    for (t, q) in time_s.iter().zip(rotation) {
        writeln!(out, "{t},{},{},{},{}", q.w, q.i, q.j, q.k)?;
    }
    Ok(())
}

/// Reads an orientation file, with or without a trailing `movement` column.
pub fn read_quaternion_csv(path: &Path) -> Result<QuaternionSeries, SessionError> {
    let file = crate::session::open_file(path)?;
    read_quaternion_csv_from(io::BufReader::new(file), path)
}

/// As [`read_quaternion_csv`], from any reader; `path` names it in errors.
pub fn read_quaternion_csv_from<R: Read>(
    source: R,
    path: &Path,
) -> Result<QuaternionSeries, SessionError> {
    let mut table = CsvTable::open(source, path)?;
    let with_movement = table.header().len() == COLUMNS.len() + 1;
    let mut expected: Vec<String> = COLUMNS.iter().map(|c| c.to_string()).collect();
    if with_movement {
        expected.push("movement".into());
    }
    expect_header(table.path(), table.header(), &expected)?;
    let mut series = QuaternionSeries::default();
    while table.next_row()? {
        let t = table.time_after(0, series.time_s.last().copied())?;
        let mut c = [0.0; 4];
        for (i, v) in c.iter_mut().enumerate() {
            *v = table.finite_or_gap(i + 1)?;
        }
        let rotation = if c.iter().any(|v| v.is_nan()) {
            None
        } else {
            let q = Quaternion::new(c[0], c[1], c[2], c[3]);
            if (q.norm() - 1.0).abs() > 1e-3 {
                return Err(SessionError::InvalidValue {
                    path: table.path().to_path_buf(),
                    line: Some(table.line()),
                    key: "qw,qx,qy,qz".into(),
                    message: format!("not a unit quaternion (norm {})", q.norm()),
                });
            }
            Some(UnitQuaternion::new_normalize(q))
        };
        if with_movement {
            series.movement.push(table.finite(5)? != 0.0);
        }
        series.time_s.push(t);
        series.rotation.push(rotation);
    }
    if series.time_s.is_empty() {
        return Err(SessionError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(series)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<QuaternionSeries, SessionError> {
        read_quaternion_csv_from(text.as_bytes(), Path::new("q.csv"))
    }

    #[test]
    fn round_trips_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("q.csv");
        let q = UnitQuaternion::from_euler_angles(0.1, -0.7, 2.9);
        write_quaternion_csv(&path, &[0.5, 0.503906], &[q, q.inverse()]).unwrap();
        let back = read_quaternion_csv(&path).unwrap();
        assert_eq!(back.time_s, vec![0.5, 0.503906]);
        assert_eq!(back.rotation[0].unwrap().coords, q.coords);
        assert!(back.movement.is_empty());
    }

    #[test]
    fn broad_truth_with_nan_and_movement() {
        let s =
            read("time_s,qw,qx,qy,qz,movement\n0.0,nan,nan,nan,nan,0\n0.0035,1,0,0,0,1\n").unwrap();
        assert_eq!(s.rotation[0], None);
        assert_eq!(s.rotation[1], Some(UnitQuaternion::identity()));
        assert_eq!(s.movement, vec![false, true]);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = read("time_s,qw,qx,qy,qz\n0,1,0,0,0\n1,1,x,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("q.csv line 3, column qx"), "{e}");
        let e = read("time_s,qw,qx,qy,qz\n0,2,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("unit quaternion"), "{e}");
        let e = read("time_s,qw,qy,qx,qz\n").unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("column 3"), "{e}");
        let e = read("time_s,qw,qx,qy,qz\n1,1,0,0,0\n1,1,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3"), "{e}");
    }
}
