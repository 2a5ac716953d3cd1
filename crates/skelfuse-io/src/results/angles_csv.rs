//! Joint-angle CSV files, the `angles.csv` and `kinect_angles.csv` that
//! `fuse` writes: `time_s` then one column per angle (degrees), in the
//! layout of reference.csv (see the session format), so one reader serves
//! them all: [`read_angles_csv`] is the reference.csv reader, which requires
//! the four flexion columns and keeps any others by name.
//!
//! Numbers are written with Rust's shortest round-trip formatting, so a file
//! read back gives the very same values. A gap (NaN) is written as an empty
//! field: the reader takes empty as a gap, and spreadsheets show a blank
//! cell instead of a text `NaN` that breaks their charts and sums.

use std::io::{self, Write};
use std::path::Path;

use crate::atomic::{write_atomically, WriteError};
use crate::results::numbers::push_shortest;
use crate::results::rows;
use crate::session::reference_csv::read_reference_csv;
use crate::session::SessionError;
use skelfuse_core::eval::angles::AngleSeries;

/// Reads an angles file (or a reference.csv) as an [`AngleSeries`].
pub fn read_angles_csv(path: &Path) -> Result<AngleSeries, SessionError> {
    read_reference_csv(path).map(AngleSeries::from)
}

/// Writes `time_s,<columns...>` atomically. Refuses (writing nothing) a
/// series the reader would reject: column lengths that differ from the
/// times, times not finite and strictly increasing, infinite values, or
/// column names that a plain CSV header cannot carry.
pub fn write_angles_csv(path: &Path, series: &AngleSeries) -> Result<(), WriteError> {
    write_atomically(path, |out| write_rows(out, series))
}

fn write_rows(out: &mut dyn Write, series: &AngleSeries) -> io::Result<()> {
    series.check().map_err(invalid)?;
    write_header(out, series)?;
    // Formatting into the block's text, not through a String per number:
    // the files have hundreds of thousands of numbers.
    rows::write_rows(out, series.time_s.len(), |row, line| {
        push_shortest(line, series.time_s[row]);
        for (name, values) in &series.columns {
            line.push(',');
            push_value(line, name, values[row])?;
        }
        line.push('\n');
        Ok(())
    })
}

fn write_header(out: &mut dyn Write, series: &AngleSeries) -> io::Result<()> {
    let columns: Vec<&str> = series.column_names().collect();
    write_header_of(out, &columns)
}

/// Writes the header `time_s,<columns...>`; refuses a name a plain CSV
/// header cannot carry.
pub(crate) fn write_header_of(out: &mut dyn Write, columns: &[&str]) -> io::Result<()> {
    for &name in columns {
        if name.is_empty() || name == "time_s" || name.contains([',', '"', '\n', '\r']) {
            return Err(invalid(format!("'{name}' cannot be an angle column name")));
        }
    }
    let names: Vec<&str> = std::iter::once("time_s")
        .chain(columns.iter().copied())
        .collect();
    writeln!(out, "{}", names.join(","))
}

/// Appends a value as the angle files write it: empty for a gap; an
/// infinite one is refused, naming `column`.
pub(crate) fn push_value(
    line: &mut String,
    column: impl std::fmt::Display,
    v: f64,
) -> io::Result<()> {
    if v.is_infinite() {
        return Err(invalid(format!("column {column}: {v} is not finite")));
    }
    if !v.is_nan() {
        push_shortest(line, v);
    }
    Ok(())
}

pub(crate) fn invalid(message: impl ToString) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::REFERENCE_COLUMNS;

    fn four(time_s: Vec<f64>, f: impl Fn(usize, usize) -> f64) -> AngleSeries {
        let columns = REFERENCE_COLUMNS
            .iter()
            .enumerate()
            .map(|(c, name)| {
                (
                    name.to_string(),
                    (0..time_s.len()).map(|r| f(r, c)).collect(),
                )
            })
            .collect();
        AngleSeries { time_s, columns }
    }

    #[test]
    fn round_trips_exactly_with_gaps_as_empty_fields() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.csv");
        let mut s = four(vec![36.424, 36.428, 36.4321], |r, c| {
            if r == 1 && c == 2 {
                f64::NAN
            } else {
                0.1 * r as f64 + 1.0 / (c + 3) as f64
            }
        });
        s.columns
            .push(("hip_deg".into(), vec![-1e-300, 2.5, 1e300]));
        write_angles_csv(&path, &s).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            format!("time_s,{},hip_deg", REFERENCE_COLUMNS.join(","))
        );
        assert!(lines[2].contains(",,"), "{}", lines[2]);
        let back = read_angles_csv(&path).unwrap();
        assert_eq!(back.time_s, s.time_s);
        for ((name, a), (name_back, b)) in s.columns.iter().zip(&back.columns) {
            assert_eq!(name, name_back);
            for (x, y) in a.iter().zip(b) {
                assert!(x == y || (x.is_nan() && y.is_nan()), "{name}: {x} vs {y}");
            }
        }
    }

    #[test]
    fn refuses_what_the_reader_would_reject_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("angles.csv");
        let cases = [
            four(vec![0.0, 0.0], |_, _| 1.0),
            four(
                vec![0.0, 1.0],
                |r, _| if r == 1 { f64::INFINITY } else { 0.0 },
            ),
            {
                let mut s = four(vec![0.0], |_, _| 1.0);
                s.columns[0].1.push(2.0);
                s
            },
            {
                let mut s = four(vec![0.0], |_, _| 1.0);
                s.columns.push(("a,b".into(), vec![1.0]));
                s
            },
        ];
        for s in &cases {
            let e = write_angles_csv(&path, s).unwrap_err().to_string();
            assert!(e.contains("angles.csv"), "{e}");
            assert!(!path.exists());
        }
    }

    #[test]
    fn reading_names_the_file_and_the_missing_columns() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("kinect_angles.csv");
        std::fs::write(&path, "time_s,right_knee_flexion_deg\n0,1\n").unwrap();
        let e = read_angles_csv(&path).unwrap_err().to_string();
        assert!(
            e.contains("kinect_angles.csv") && e.contains("left_knee_flexion_deg"),
            "{e}"
        );
    }
}
