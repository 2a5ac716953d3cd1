//! The gold-standard joint angles (e.g. Vicon) on the session clock, for
//! evaluation only.

use std::path::PathBuf;

use crate::eval::angles::AngleSeries;

/// The columns every reference.csv has (and every `angles.csv` written by
/// `fuse`), in the spec's order.
pub const REFERENCE_COLUMNS: [&str; 4] = [
    "right_knee_flexion_deg",
    "left_knee_flexion_deg",
    "right_elbow_flexion_deg",
    "left_elbow_flexion_deg",
];

/// The reference angles as columns.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceAngles {
    /// The file it was read from.
    pub path: PathBuf,
    /// Seconds on the session clock, strictly increasing.
    pub time_s: Vec<f64>,
    /// Every column after `time_s`, in file order, each as long as `time_s`;
    /// NaN marks a gap.
    pub columns: Vec<(String, Vec<f64>)>,
}

impl ReferenceAngles {
    /// The values of the named column.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// Never true for a file that was read (it has at least one row).
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

impl From<ReferenceAngles> for AngleSeries {
    fn from(r: ReferenceAngles) -> Self {
        AngleSeries {
            time_s: r.time_s,
            columns: r.columns,
        }
    }
}
