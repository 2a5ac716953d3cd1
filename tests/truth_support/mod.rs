//! Shared by the tests that compare against a simulated session's truth
//! folder (`<session>.truth/`): its CSV tables read by column name.

// Each test binary uses only some of these.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion};

/// A session of ../shared/data/sessions by name, with its truth folder;
/// `None`, with a message, when either is not there (a user's clone has no
/// ../shared; CI has it).
pub fn shared_session(name: &str) -> Option<PathBuf> {
    let dir = skelfuse::session::shared_session_dir(name)?;
    if !dir.with_extension("truth").is_dir() {
        skelfuse::session::skip_without_shared(&format!(
            "{name}: {} not found",
            dir.with_extension("truth").display()
        ));
        return None;
    }
    Some(dir)
}

/// The time column and the named columns of a truth CSV
/// (`truth_skeleton.csv`, `truth_orientations.csv`, ...) in the truth
/// folder next to the session folder `dir`. Unparsable cells are NaN.
pub fn truth_columns(dir: &Path, file: &str, names: &[&str]) -> (Vec<f64>, Vec<Vec<f64>>) {
    csv_columns(&dir.with_extension("truth").join(file), names)
}

/// The time column and the named columns of any CSV with a header whose
/// first column is the time. Unparsable or empty cells are NaN.
pub fn csv_columns(path: &Path, names: &[&str]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let index: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .unwrap_or_else(|| panic!("{}: no column {n}", path.display()))
        })
        .collect();
    let (mut time, mut columns) = (Vec::new(), vec![Vec::new(); names.len()]);
    for line in lines {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().unwrap_or(f64::NAN))
            .collect();
        time.push(cells[0]);
        for (c, &i) in columns.iter_mut().zip(&index) {
            c.push(cells[i]);
        }
    }
    (time, columns)
}

/// Per sensor: the true sensor → camera rotations, at the truth's times.
pub fn truth_orientations(
    dir: &Path,
    sensors: &[&str],
) -> (Vec<f64>, Vec<Vec<UnitQuaternion<f64>>>) {
    let names: Vec<String> = sensors
        .iter()
        .flat_map(|s| ["qw", "qx", "qy", "qz"].map(|c| format!("{s}_{c}")))
        .collect();
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let (time, columns) = truth_columns(dir, "truth_orientations.csv", &refs);
    let rotations = columns
        .chunks(4)
        .map(|q| {
            (0..time.len())
                .map(|i| {
                    UnitQuaternion::from_quaternion(Quaternion::new(
                        q[0][i], q[1][i], q[2][i], q[3][i],
                    ))
                })
                .collect()
        })
        .collect();
    (time, rotations)
}
