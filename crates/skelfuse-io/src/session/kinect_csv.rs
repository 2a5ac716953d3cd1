//! `kinect.csv`: the depth camera's skeleton stream, one row per frame, the
//! 15 OpenNI2/NiTE2 joints ([`Joint`]) as `_x,_y,_z,_c`.
//!
//! A joint's confidence decides what its coordinates may hold. Confidence 0
//! means "no position": the tracker may leave the fields empty or repeat
//! stale numbers, so the position is dropped whatever it says (but text that
//! is not a number is still an error: that is a broken file, not a tracking
//! loss). Confidence 0.5 or 1 requires three finite numbers.

use std::io::Read;
use std::path::Path;

use nalgebra::Vector3;

pub use skelfuse_core::skeleton::{Joint, KinectFrame, KinectJoint};

use super::csv_table::{expect_header, CsvTable};
use super::error::SessionError;

/// The exact kinect.csv header: `time_s` then `<joint>_x,_y,_z,_c` per joint.
pub fn kinect_columns() -> Vec<String> {
    let mut cols = Vec::with_capacity(1 + 4 * Joint::COUNT);
    cols.push("time_s".to_string());
    for j in Joint::ALL {
        for axis in ["x", "y", "z", "c"] {
            cols.push(format!("{}_{axis}", j.as_str()));
        }
    }
    cols
}

/// Reads a kinect.csv file.
pub fn read_kinect_csv(path: &Path) -> Result<Vec<KinectFrame>, SessionError> {
    let file = super::open_file(path)?;
    read_kinect_csv_from_reader(file, path)
}

/// Reads kinect.csv text from any reader; `display_name` is the path that
/// errors report.
pub fn read_kinect_csv_from_reader<R: Read>(
    reader: R,
    display_name: impl AsRef<Path>,
) -> Result<Vec<KinectFrame>, SessionError> {
    let path = display_name.as_ref();
    let mut table = CsvTable::open(reader, path)?;
    expect_header(path, table.header(), &kinect_columns())?;

    let mut frames = Vec::new();
    let mut previous = None;
    while table.next_row()? {
        let time_s = table.time_after(0, previous)?;
        previous = Some(time_s);
        let mut joints = [KinectJoint {
            position: None,
            confidence: 0.0,
        }; Joint::COUNT];
        for (j, joint) in joints.iter_mut().enumerate() {
            *joint = read_joint(&table, 1 + 4 * j)?;
        }
        frames.push(KinectFrame { time_s, joints });
    }
    if frames.is_empty() {
        return Err(SessionError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(frames)
}

/// Reads the joint whose `_x` column is `first`.
fn read_joint<R: Read>(table: &CsvTable<R>, first: usize) -> Result<KinectJoint, SessionError> {
    let c_col = first + 3;
    let confidence = table.number(c_col)?;
    let mut xyz = [None; 3];
    for (k, v) in xyz.iter_mut().enumerate() {
        *v = table.number(first + k)?;
    }
    kinect_joint(confidence, xyz).map_err(|problem| match problem {
        JointProblem::BadConfidence => SessionError::BadConfidence {
            path: table.path().to_path_buf(),
            line: table.line(),
            column: table.column(c_col),
            value: table.quoted(c_col),
        },
        JointProblem::MissingPosition { axis, confidence } => SessionError::MissingPosition {
            path: table.path().to_path_buf(),
            line: table.line(),
            column: table.column(first + axis),
            confidence,
        },
        JointProblem::NonFinite { axis } => table.non_finite(first + axis),
    })
}

/// What is wrong with a joint's four fields (axis 0-2: x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointProblem {
    /// The confidence is missing or not 0, 0.5 or 1.
    BadConfidence,
    /// A tracked joint (confidence > 0) without this coordinate.
    MissingPosition {
        /// The coordinate (0 x, 1 y, 2 z) that is empty.
        axis: usize,
        /// The joint's confidence on that row.
        confidence: f64,
    },
    /// A tracked joint with an infinite or NaN coordinate.
    NonFinite {
        /// The coordinate (0 x, 1 y, 2 z) that is not finite.
        axis: usize,
    },
}

/// A joint from its fields as numbers (`None`: empty), by the rules of the
/// module notes; shared by the file reader and the live stream
/// (`live::protocol`), so a joint means the same from either.
pub fn kinect_joint(
    confidence: Option<f64>,
    xyz: [Option<f64>; 3],
) -> Result<KinectJoint, JointProblem> {
    let confidence = match confidence {
        Some(c) if c == 0.0 || c == 0.5 || c == 1.0 => c,
        _ => return Err(JointProblem::BadConfidence),
    };
    if confidence == 0.0 {
        return Ok(KinectJoint {
            position: None,
            confidence,
        });
    }
    let mut position = Vector3::zeros();
    for (axis, value) in xyz.into_iter().enumerate() {
        position[axis] = match value {
            None => return Err(JointProblem::MissingPosition { axis, confidence }),
            Some(v) if !v.is_finite() => return Err(JointProblem::NonFinite { axis }),
            Some(v) => v,
        };
    }
    Ok(KinectJoint {
        position: Some(position),
        confidence,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn header() -> String {
        kinect_columns().join(",")
    }

    /// A row with every joint at (j, 1, 2) and confidence `c`.
    fn row(t: f64, c: &str) -> String {
        let mut fields = vec![t.to_string()];
        for j in 0..Joint::COUNT {
            fields.extend([format!("{j}"), "1".into(), "2.5".into(), c.into()]);
        }
        fields.join(",")
    }

    fn read(text: &str) -> Result<Vec<KinectFrame>, SessionError> {
        read_kinect_csv_from_reader(text.as_bytes(), "kinect.csv")
    }

    fn err(text: &str) -> String {
        read(text).expect_err("should be rejected").to_string()
    }

    #[test]
    fn joint_order_and_names_follow_the_spec() {
        let names: Vec<&str> = Joint::ALL.iter().map(|j| j.as_str()).collect();
        assert_eq!(
            names.join(", "),
            "head, neck, torso, right_shoulder, right_elbow, right_hand, left_shoulder, \
             left_elbow, left_hand, right_hip, right_knee, right_foot, left_hip, left_knee, \
             left_foot"
        );
        for (i, j) in Joint::ALL.iter().enumerate() {
            assert_eq!(j.index(), i);
            assert_eq!(j.as_str().parse::<Joint>(), Ok(*j));
        }
        assert!("elbow".parse::<Joint>().is_err());
        assert_eq!(kinect_columns().len(), 61);
        assert_eq!(kinect_columns()[60], "left_foot_c");
    }

    #[test]
    fn reads_frames() {
        let frames = read(&format!(
            "{}\n{}\n{}\n",
            header(),
            row(7.0313, "1"),
            row(7.0646, "0.5")
        ))
        .unwrap();
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].time_s, 7.0313);
        assert_eq!(
            frames[0].position(Joint::RightHand),
            Some(Vector3::new(5.0, 1.0, 2.5))
        );
        assert_eq!(frames[1].joint(Joint::Head).confidence, 0.5);
    }

    #[test]
    fn confidence_zero_with_empty_fields_is_accepted() {
        let mut fields = vec!["3.5".to_string()];
        for _ in 0..Joint::COUNT {
            fields.extend(["".into(), "".into(), "".into(), "0".into()]);
        }
        let frames = read(&format!("{}\n{}\n", header(), fields.join(","))).unwrap();
        assert!(frames[0]
            .joints
            .iter()
            .all(|j| j.position.is_none() && j.confidence == 0.0));
    }

    #[test]
    fn confidence_zero_drops_stale_numbers() {
        let frames = read(&format!("{}\n{}\n", header(), row(1.0, "0"))).unwrap();
        assert_eq!(frames[0].position(Joint::Torso), None);
    }

    #[test]
    fn confidence_zero_with_garbage_is_still_an_error() {
        let text =
            format!("{}\n{}\n", header(), row(1.0, "0")).replacen(",0,1,2.5,0", ",zz,1,2.5,0", 1);
        assert_eq!(
            err(&text),
            "kinect.csv line 2, column head_x: 'zz' is not a number"
        );
    }

    #[test]
    fn tracked_joint_with_empty_coordinate_is_rejected() {
        let text =
            format!("{}\n{}\n", header(), row(1.0, "0.5")).replacen(",1,2.5,0.5", ",,2.5,0.5", 1);
        assert_eq!(
            err(&text),
            "kinect.csv line 2, column head_y: empty, but the joint's confidence is 0.5 (only confidence-0 joints may omit their position)"
        );
    }

    #[test]
    fn tracked_joint_with_nan_is_rejected() {
        let text = format!("{}\n{}\n", header(), row(1.0, "1")).replacen(",2.5,1", ",nan,1", 1);
        let msg = err(&text);
        assert!(
            msg.starts_with("kinect.csv line 2, column head_z: 'nan' is not finite"),
            "{msg}"
        );
    }

    #[test]
    fn confidence_outside_nite_values_is_rejected() {
        let msg = err(&format!("{}\n{}\n", header(), row(1.0, "0.7")));
        assert_eq!(
            msg,
            "kinect.csv line 2, column head_c: confidence '0.7' is not one of 0, 0.5, 1"
        );
        let msg = err(&format!("{}\n{}\n", header(), row(1.0, "")));
        assert!(msg.contains("confidence '' is not one of"), "{msg}");
        // Other spellings of the same values are fine.
        assert!(read(&format!("{}\n{}\n", header(), row(1.0, "1.0"))).is_ok());
        assert!(read(&format!("{}\n{}\n", header(), row(1.0, "0.50"))).is_ok());
    }

    #[test]
    fn header_mismatch_names_the_column() {
        let text = format!(
            "{}\n{}\n",
            header().replace("neck_y", "neck_Y"),
            row(1.0, "1")
        );
        let msg = err(&text);
        assert!(
            msg.starts_with(
                "kinect.csv line 1: header does not match: column 7 is 'neck_Y', expected 'neck_y'"
            ),
            "{msg}"
        );
    }

    #[test]
    fn non_increasing_time_is_rejected() {
        let msg = err(&format!(
            "{}\n{}\n{}\n",
            header(),
            row(2.0, "1"),
            row(1.5, "1")
        ));
        assert!(
            msg.starts_with(
                "kinect.csv line 3, column time_s: 1.5 does not come after the previous row's 2"
            ),
            "{msg}"
        );
    }

    #[test]
    fn wrong_column_count_is_rejected() {
        let msg = err(&format!("{}\n{},1\n", header(), row(1.0, "1")));
        assert_eq!(
            msg,
            "kinect.csv line 2: 62 fields, but the header has 61 columns"
        );
    }

    #[test]
    fn empty_file_is_rejected() {
        assert!(err("").contains("the file is empty"));
        assert!(err(&format!("{}\n", header())).contains("no data rows"));
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = read_kinect_csv_from_reader(bytes.as_slice(), "kinect.csv");
        }

        #[test]
        fn arbitrary_fields_after_a_valid_header_never_panic(
            fields in proptest::collection::vec(
                prop_oneof!["", "0", "0.5", "1", "nan", "inf", "-1e3", "x", "2.5"], 0..70)
        ) {
            let text = format!("{}\n{}\n", header(), fields.join(","));
            let _ = read_kinect_csv_from_reader(text.as_bytes(), "kinect.csv");
        }
    }
}
