//! `skeleton.csv`, what `fuse` writes: the fused joint positions over time,
//! session clock, the 15 joints in kinect.csv order as `_x,_y,_z` (metres,
//! camera frame). An unknown position is an empty field, as in kinect.csv.

use std::io::{self, Write};
use std::path::Path;

use crate::atomic::{write_atomically, WriteError};
use crate::results::numbers::{push_fixed6, push_shortest};
use crate::results::rows;
use crate::session::csv_table::{expect_header, CsvTable};
use crate::session::SessionError;
use skelfuse_core::skeleton::{Joint, Pose};

/// The header: `time_s` then [`joint_columns`].
pub fn header() -> String {
    std::iter::once("time_s".to_string())
        .chain(joint_columns())
        .collect::<Vec<_>>()
        .join(",")
}

/// `<joint>_x,<joint>_y,<joint>_z` per joint, in kinect.csv order: the
/// joint part of skeleton.csv, truth_skeleton.csv and events.csv.
pub fn joint_columns() -> impl Iterator<Item = String> {
    Joint::ALL
        .into_iter()
        .flat_map(|joint| ["x", "y", "z"].map(|axis| format!("{}_{axis}", joint.as_str())))
}

/// Appends `,x,y,z` per joint of `pose`, each coordinate as `coordinate`
/// writes it, and `,,,` for an unknown joint. Each file keeps its own
/// number format, so the format is the caller's.
pub fn push_joint_fields(
    line: &mut String,
    pose: &Pose,
    mut coordinate: impl FnMut(&mut String, f64),
) {
    for joint in Joint::ALL {
        match pose.position(joint) {
            Some(p) => {
                for c in p.iter() {
                    line.push(',');
                    coordinate(line, *c);
                }
            }
            None => line.push_str(",,,"),
        }
    }
}

/// Writes one row per pose, atomically.
pub fn write_skeleton_csv(path: &Path, time_s: &[f64], poses: &[Pose]) -> Result<(), WriteError> {
    write_atomically(path, |out| write_rows(out, time_s, poses))
}

fn write_rows(out: &mut dyn Write, time_s: &[f64], poses: &[Pose]) -> io::Result<()> {
    writeln!(out, "{}", header())?;
    let rows_count = time_s.len().min(poses.len());
    rows::write_rows(out, rows_count, |row, line| {
        push_skeleton_row(line, time_s[row], &poses[row]);
        Ok(())
    })
}

/// Appends one skeleton.csv row, its newline included.
pub fn push_skeleton_row(line: &mut String, time_s: f64, pose: &Pose) {
    push_shortest(line, time_s);
    // A joint with any non-finite coordinate is left empty as a whole,
    // not written as `NaN`: readers of this file take empty as unknown.
    let known = Pose {
        joints: pose
            .joints
            .map(|p| p.filter(|p| p.iter().all(|c| c.is_finite()))),
    };
    push_joint_fields(line, &known, push_fixed6);
    line.push('\n');
}

/// Reads a skeleton.csv back: the times and a pose per row. A joint with
/// any empty coordinate is unknown.
pub fn read_skeleton_csv(path: &Path) -> Result<(Vec<f64>, Vec<Pose>), SessionError> {
    let file = crate::session::open_file(path)?;
    let mut table = CsvTable::open(file, path)?;
    let expected: Vec<String> = header().split(',').map(String::from).collect();
    expect_header(path, table.header(), &expected)?;
    let (mut times, mut poses) = (Vec::new(), Vec::new());
    while table.next_row()? {
        let t = table.time_after(0, times.last().copied())?;
        let mut pose = Pose {
            joints: [None; Joint::COUNT],
        };
        for (k, joint) in pose.joints.iter_mut().enumerate() {
            let p = table.vector_or_gap([1 + 3 * k, 2 + 3 * k, 3 + 3 * k])?;
            *joint = p.iter().all(|c| c.is_finite()).then_some(p);
        }
        times.push(t);
        poses.push(pose);
    }
    Ok((times, poses))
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

    #[test]
    fn a_joint_with_a_non_finite_coordinate_is_empty_as_a_whole() {
        let mut pose = Pose::from_positions([Vector3::new(1.0, 2.0, 3.0); Joint::COUNT]);
        pose.set(Joint::Head, Some(Vector3::new(f64::NAN, 2.0, 3.0)));
        let mut out = Vec::new();
        write_rows(&mut out, &[0.0], &[pose]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let row = text.lines().nth(1).unwrap();
        assert!(row.starts_with("0,,,,1.000000,2.000000,3.000000,"), "{row}");
    }

    #[test]
    fn what_is_written_reads_back_to_the_printed_precision() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("skeleton.csv");
        let mut pose = Pose::from_positions(std::array::from_fn(|k| {
            Vector3::new(k as f64 * 0.1234567, -0.5, 2.25)
        }));
        pose.set(Joint::RightHand, None);
        write_skeleton_csv(&path, &[0.0, 0.004], &[pose, pose]).unwrap();
        let (times, poses) = read_skeleton_csv(&path).unwrap();
        assert_eq!(times, vec![0.0, 0.004]);
        for (read, joint) in poses[1].joints.iter().zip(pose.joints) {
            match (read, joint) {
                (Some(r), Some(p)) => assert!((r - p).norm() < 1e-6),
                (None, None) => {}
                other => panic!("{other:?}"),
            }
        }
        std::fs::write(&path, "time_s,head_x\n").unwrap();
        assert!(read_skeleton_csv(&path)
            .unwrap_err()
            .to_string()
            .contains("line 1"));
    }
}
