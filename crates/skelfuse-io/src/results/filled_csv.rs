//! Which stretches of an export carry made-up values because the format
//! cannot say "unknown": `fused_angles_filled.csv` (the MOT's coordinates
//! filled linearly) and `fused_bvh_filled.csv` (BVH joints carried over
//! from the frame before). One row per run:
//! `name,first,last,from_s,to_s,count` with `first`/`last` the run's row or
//! frame indices in the export (from 0, inclusive) and `from_s`/`to_s`
//! their times on the session clock.

use std::path::Path;

use crate::atomic::{write_atomically, WriteError};

/// One filled run: `name`'s rows `first..=last`.
#[derive(Debug, Clone, PartialEq)]
pub struct FilledRun {
    /// What was filled: the column or joint name in the export.
    pub name: String,
    /// First filled row or frame index in the export, from 0, inclusive.
    pub first: usize,
    /// Last filled row or frame index in the export, from 0, inclusive.
    pub last: usize,
}

/// Writes the runs with their times (`time_s[k]` for index `k`).
pub fn write_filled_csv(
    path: &Path,
    runs: &[FilledRun],
    time_s: impl Fn(usize) -> f64,
) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "name,first,last,from_s,to_s,count")?;
        for r in runs {
            writeln!(
                out,
                "{},{},{},{:.6},{:.6},{}",
                r.name,
                r.first,
                r.last,
                time_s(r.first),
                time_s(r.last),
                r.last - r.first + 1
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_row_per_run_with_times() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("f.csv");
        let runs = [FilledRun {
            name: "knee_angle_r".into(),
            first: 2,
            last: 4,
        }];
        write_filled_csv(&path, &runs, |k| 10.0 + k as f64 * 0.5).unwrap();
        assert_eq!(
            std::fs::read_to_string(&path).unwrap(),
            "name,first,last,from_s,to_s,count\nknee_angle_r,2,4,11.000000,12.000000,3\n"
        );
    }
}
