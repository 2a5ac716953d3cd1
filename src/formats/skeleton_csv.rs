//! `skeleton.csv`, what `fuse` writes: the fused joint positions over time,
//! session clock, the 15 joints in kinect.csv order as `_x,_y,_z` (metres,
//! camera frame). An unknown position is an empty field, as in kinect.csv.

use std::io::{self, Write};
use std::path::Path;

use super::atomic::{write_atomically, WriteError};
use crate::skeleton::{Joint, Pose};

/// The header: `time_s` then `<joint>_x,<joint>_y,<joint>_z` per joint.
pub fn header() -> String {
    let mut columns = vec!["time_s".to_string()];
    for joint in Joint::ALL {
        for axis in ["x", "y", "z"] {
            columns.push(format!("{}_{axis}", joint.as_str()));
        }
    }
    columns.join(",")
}

/// Writes one row per pose, atomically.
pub fn write_skeleton_csv(path: &Path, time_s: &[f64], poses: &[Pose]) -> Result<(), WriteError> {
    write_atomically(path, |out| write_rows(out, time_s, poses))
}

fn write_rows(out: &mut dyn Write, time_s: &[f64], poses: &[Pose]) -> io::Result<()> {
    writeln!(out, "{}", header())?;
    let mut line = String::new();
    for (t, pose) in time_s.iter().zip(poses) {
        line.clear();
        line.push_str(&t.to_string());
        for joint in Joint::ALL {
            match pose.position(joint) {
                Some(p) if p.iter().all(|c| c.is_finite()) => {
                    for c in p.iter() {
                        line.push(',');
                        line.push_str(&format!("{c:.6}"));
                    }
                }
                _ => line.push_str(",,,"),
            }
        }
        writeln!(out, "{line}")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn rows_follow_the_kinect_joint_order_and_leave_unknowns_empty() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("skeleton.csv");
        let mut pose =
            Pose::from_positions(std::array::from_fn(|k| Vector3::new(k as f64, 0.5, 2.0)));
        pose.set(Joint::LeftFoot, None);
        write_skeleton_csv(&path, &[1.5], &[pose]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        let head = lines.next().unwrap();
        assert!(head.starts_with("time_s,head_x,head_y,head_z,head_c".trim_end_matches(",head_c")));
        assert!(head.ends_with("left_foot_x,left_foot_y,left_foot_z"));
        let row = lines.next().unwrap();
        assert!(
            row.starts_with("1.5,0.000000,0.500000,2.000000,1.000000,"),
            "{row}"
        );
        assert!(row.ends_with(",,,"), "{row}");
        assert_eq!(row.split(',').count(), 1 + 45);
    }
}
