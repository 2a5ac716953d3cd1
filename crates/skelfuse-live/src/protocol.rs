//! The live stream's line protocol: what a device bridge sends `skelfuse
//! live`, one message a line (UTF-8, `\n` or `\r\n`), over one TCP
//! connection, after its `hello,TOKEN` line (`super::link`: the run's
//! token, answered `ok`):
//!
//! - `imu,NAME,<a row of the sensor's session CSV>`: `time_s` on the
//!   sensor's own clock, `acc_x..z` (m/s²), `gyr_x..z` (rad/s), optionally
//!   `mag_x..z` (µT); empty or `nan` is a missing value, as in the files;
//! - `kinect,<a row of kinect.csv>`: `time_s` on the camera's clock, then
//!   `_x,_y,_z,_c` of the 15 joints, with the file's confidence rules;
//! - `mark,calibrate`: the protocol's plank, stand and jumps are done:
//!   calibrate on what has come so far and start fusing;
//! - empty lines and lines starting with `#` are ignored.
//!
//! Why rows of the session files: a bridge that can write a session can
//! stream one, the numbers mean exactly what they mean on disk (the same
//! formatting, `session::writer`, and the same joint rules,
//! `session::kinect_csv::kinect_joint`), and the receiver records the
//! stream as a session folder that `fuse` reads.

use nalgebra::Vector3;

use skelfuse_core::imu::ImuSample;
use skelfuse_io::session::kinect_csv::{kinect_joint, JointProblem};
use skelfuse_io::session::writer::{push_imu_row, push_kinect_row};
use skelfuse_io::session::{Joint, KinectFrame, KinectJoint, Session, IMU_COLUMNS, MAG_COLUMNS};

use super::engine::{recorded_arrivals, Arrival};
use skelfuse_core::pipeline::Calibration;

/// One message of the stream.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A sample of the sensor the manifest calls `sensor`; `has_mag`: the
    /// line carried the three magnetometer fields (empty ones included).
    Imu {
        /// The sensor's name, as the manifest gives it.
        sensor: String,
        /// The sample, time on the sensor's own clock, acc in m/s², gyr in rad/s.
        sample: ImuSample,
        /// Whether the line carried the three magnetometer fields (empty ones included).
        has_mag: bool,
        /// The magnetometer reading, µT, when the line carried a whole one.
        mag: Option<Vector3<f64>>,
    },
    /// A camera frame (boxed: 15 joints are ten times an IMU sample).
    Kinect(Box<KinectFrame>),
    /// An operator's mark.
    Mark(Mark),
}

/// What a `mark` line says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mark {
    /// Calibrate on the samples so far, then fuse.
    Calibrate,
}

impl Mark {
    /// Every mark, in the order the protocol lists them.
    pub const ALL: [Mark; 1] = [Mark::Calibrate];

    /// The mark as a `mark` line writes it (`calibrate`).
    pub fn as_str(self) -> &'static str {
        match self {
            Mark::Calibrate => "calibrate",
        }
    }
}

/// A line the protocol cannot take, with its 1-based number.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("stream line {line}: {problem}")]
pub struct ProtocolError {
    /// The 1-based number of the line on the stream.
    pub line: u64,
    /// What is wrong with the line.
    pub problem: String,
}

/// Reads line number `line` (for errors); `Ok(None)` for an empty or
/// comment line.
pub fn parse_line(text: &str, line: u64) -> Result<Option<Message>, ProtocolError> {
    let text = text.trim_end_matches(['\r', '\n']);
    if text.trim().is_empty() || text.starts_with('#') {
        return Ok(None);
    }
    let fail = |problem: String| ProtocolError { line, problem };
    let (kind, rest) = text.split_once(',').unwrap_or((text, ""));
    match kind {
        "imu" => parse_imu(rest).map(Some).map_err(fail),
        "kinect" => parse_kinect(rest).map(Some).map_err(fail),
        "mark" => Mark::ALL
            .into_iter()
            .find(|m| m.as_str() == rest)
            .map(|m| Some(Message::Mark(m)))
            .ok_or_else(|| {
                fail(format!(
                    "unknown mark {rest:?} (allowed: {})",
                    Mark::ALL.map(Mark::as_str).join(", ")
                ))
            }),
        other => Err(fail(format!(
            "unknown message {other:?} (allowed: imu, kinect, mark)"
        ))),
    }
}

/// A field as a number, `None` when empty: the files' grammar (std's:
/// decimal, exponent, `nan`, `inf`). The error says why; the caller names
/// the field (only then: naming every field of every line would cost more
/// than reading it).
fn number(field: &str) -> Result<Option<f64>, String> {
    if field.is_empty() {
        return Ok(None);
    }
    field
        .parse::<f64>()
        .map(Some)
        .map_err(|_| format!("{field:?} is not a number"))
}

/// `why` about the field `name()` names.
fn in_field(name: impl FnOnce() -> String) -> impl FnOnce(String) -> String {
    move |why| format!("field {}: {why}", name())
}

fn time(field: &str, name: impl Fn() -> String) -> Result<f64, String> {
    match number(field).map_err(in_field(&name))? {
        Some(t) if t.is_finite() => Ok(t),
        _ => Err(in_field(name)("the time must be a finite number".into())),
    }
}

/// The IMU row's `k`th column name.
fn imu_column(k: usize) -> &'static str {
    IMU_COLUMNS
        .get(k)
        .or_else(|| MAG_COLUMNS.get(k - IMU_COLUMNS.len()))
        .copied()
        .unwrap_or("?")
}

fn parse_imu(rest: &str) -> Result<Message, String> {
    let (sensor, row) = rest
        .split_once(',')
        .ok_or_else(|| "imu: expected imu,NAME,time_s,acc_x,...".to_string())?;
    let fields: Vec<&str> = row.split(',').collect();
    let has_mag = match fields.len() {
        7 => false,
        10 => true,
        n => {
            return Err(format!(
                "imu {sensor}: {n} fields after the name, expected 7 ({}) or 10 (and {})",
                IMU_COLUMNS.join(","),
                MAG_COLUMNS.join(",")
            ))
        }
    };
    let name = |k: usize| move || format!("{sensor} {}", imu_column(k));
    // As the files: empty or NaN is a missing value, infinite an error.
    let value = |k: usize| -> Result<f64, String> {
        match number(fields[k]).map_err(in_field(name(k)))? {
            None => Ok(f64::NAN),
            Some(v) if v.is_infinite() => {
                Err(in_field(name(k))(format!("{:?} is not finite", fields[k])))
            }
            Some(v) => Ok(v),
        }
    };
    let vector = |first: usize| -> Result<Vector3<f64>, String> {
        Ok(Vector3::new(
            value(first)?,
            value(first + 1)?,
            value(first + 2)?,
        ))
    };
    let sample = ImuSample::new(time(fields[0], name(0))?, vector(1)?, vector(4)?);
    let mag = match has_mag {
        true => Some(vector(7)?).filter(|mag| mag.iter().all(|v| v.is_finite())),
        false => None,
    };
    Ok(Message::Imu {
        sensor: sensor.to_string(),
        sample,
        has_mag,
        mag,
    })
}

fn parse_kinect(row: &str) -> Result<Message, String> {
    let fields: Vec<&str> = row.split(',').collect();
    let expected = 1 + 4 * Joint::COUNT;
    if fields.len() != expected {
        return Err(format!(
            "kinect: {} fields, expected {expected} (time_s, then x,y,z,c of the {} joints)",
            fields.len(),
            Joint::COUNT
        ));
    }
    let time_s = time(fields[0], || "time_s".to_string())?;
    let mut joints = [KinectJoint {
        position: None,
        confidence: 0.0,
    }; Joint::COUNT];
    const PARTS: [&str; 4] = ["x", "y", "z", "c"];
    for (j, (joint, slot)) in Joint::ALL.iter().zip(joints.iter_mut()).enumerate() {
        let first = 1 + 4 * j;
        let name = |part: usize| move || format!("{}_{}", joint.as_str(), PARTS[part]);
        let read = |part: usize| number(fields[first + part]).map_err(in_field(name(part)));
        let xyz = [read(0)?, read(1)?, read(2)?];
        let confidence = read(3)?;
        *slot = kinect_joint(confidence, xyz).map_err(|problem| match problem {
            JointProblem::BadConfidence => in_field(name(3))(format!(
                "confidence {:?} is not 0, 0.5 or 1",
                fields[first + 3]
            )),
            JointProblem::MissingPosition { axis, confidence } => {
                in_field(name(axis))(format!("empty for a joint with confidence {confidence}"))
            }
            JointProblem::NonFinite { axis } => {
                in_field(name(axis))(format!("{:?} is not finite", fields[first + axis]))
            }
        })?;
    }
    Ok(Message::Kinect(Box::new(KinectFrame { time_s, joints })))
}

/// Appends `message` as one line, `\n` included.
pub fn push_line(out: &mut String, message: &Message) {
    match message {
        Message::Imu {
            sensor,
            sample,
            has_mag,
            mag,
        } => {
            out.push_str("imu,");
            out.push_str(sensor);
            out.push(',');
            push_imu_row(out, sample, *has_mag, mag.as_ref());
        }
        Message::Kinect(frame) => {
            out.push_str("kinect,");
            push_kinect_row(out, frame);
        }
        Message::Mark(mark) => {
            out.push_str("mark,");
            out.push_str(mark.as_str());
        }
    }
    out.push('\n');
}

/// A recorded session's input (see `engine::recorded_arrivals`) as the
/// message a device bridge would have sent; `None` for an index outside
/// the session.
pub fn recorded_message(session: &Session, arrival: Arrival) -> Option<Message> {
    match arrival {
        Arrival::Imu { sensor, sample } => {
            let recording = session.imus.get(sensor)?;
            Some(Message::Imu {
                sensor: recording.name.clone(),
                sample: *recording.series.samples.get(sample)?,
                has_mag: recording.series.has_mag(),
                mag: recording.series.mag_at(sample),
            })
        }
        Arrival::Kinect { frame } => session
            .kinect
            .get(frame)
            .map(|f| Message::Kinect(Box::new(f.clone()))),
    }
}

/// A recorded session as its devices would have streamed it: every sample
/// and frame in the order taken (the calibration's clock maps put them on
/// one clock; nothing else of it is used), each with its session time, and
/// `mark,calibrate` before the first input after `mark_s`. What `skelfuse
/// send` sends.
pub fn recorded_messages<'a>(
    session: &'a Session,
    calibration: &Calibration,
    mark_s: Option<f64>,
) -> impl Iterator<Item = (f64, Message)> + 'a {
    let mut mark_at = mark_s;
    recorded_arrivals(session, calibration)
        .into_iter()
        .flat_map(move |(time_s, arrival)| {
            let mark = mark_at.filter(|&m| time_s > m).map(|_| {
                mark_at = None;
                (time_s, Message::Mark(Mark::Calibrate))
            });
            let message = recorded_message(session, arrival).map(|m| (time_s, m));
            mark.into_iter().chain(message)
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Option<Message>, ProtocolError> {
        parse_line(text, 7)
    }

    fn err(text: &str) -> String {
        parse(text).expect_err("should be refused").to_string()
    }

    fn kinect_row(c: &str) -> String {
        let mut fields = vec!["12.5".to_string()];
        for j in 0..Joint::COUNT {
            fields.extend([format!("{j}"), "1".into(), "2.5".into(), c.into()]);
        }
        fields.join(",")
    }

    #[test]
    fn imu_lines_read_as_the_files_rows() {
        let Some(Message::Imu {
            sensor,
            sample,
            has_mag,
            mag,
        }) = parse("imu,RS,19.128906,0.0862,0.1293,10.0016,-0.00639,,nan\r\n").unwrap()
        else {
            panic!("not an IMU message");
        };
        assert_eq!(sensor, "RS");
        assert!(!has_mag);
        assert_eq!(mag, None);
        assert_eq!(sample.time_s, 19.128906);
        assert_eq!(sample.acc, Vector3::new(0.0862, 0.1293, 10.0016));
        assert_eq!(sample.gyr.x, -0.00639);
        assert!(sample.gyr.y.is_nan() && sample.gyr.z.is_nan());
        let Some(Message::Imu { has_mag, mag, .. }) =
            parse("imu,T,1,0,0,9.8,0,0,0,1.5,16,-42").unwrap()
        else {
            panic!("not an IMU message");
        };
        assert!(has_mag);
        assert_eq!(mag, Some(Vector3::new(1.5, 16.0, -42.0)));
        let Some(Message::Imu { has_mag, mag, .. }) =
            parse("imu,T,1,0,0,9.8,0,0,0,1.5,,-42").unwrap()
        else {
            panic!("not an IMU message");
        };
        assert!(has_mag);
        assert_eq!(mag, None);
    }

    #[test]
    fn kinect_lines_follow_the_joint_rules() {
        let Some(Message::Kinect(frame)) = parse(&format!("kinect,{}", kinect_row("0.5"))).unwrap()
        else {
            panic!("not a frame");
        };
        assert_eq!(frame.time_s, 12.5);
        assert_eq!(frame.joints[3].position, Some(Vector3::new(3.0, 1.0, 2.5)));
        assert_eq!(frame.joints[3].confidence, 0.5);
        // Confidence 0: the position is dropped whatever the fields say.
        let Some(Message::Kinect(frame)) = parse(&format!("kinect,{}", kinect_row("0"))).unwrap()
        else {
            panic!("not a frame");
        };
        assert!(frame.joints.iter().all(|j| j.position.is_none()));
    }

    #[test]
    fn bad_lines_name_the_line_and_the_field() {
        assert_eq!(
            err("imu,RS,1,0,0,9.8,0,abc,0"),
            "stream line 7: field RS gyr_y: \"abc\" is not a number"
        );
        assert!(err("imu,RS,1,0,0").contains("3 fields after the name, expected 7"));
        assert!(err("imu,RS,,0,0,9.8,0,0,0").contains("field RS time_s: the time must be"));
        assert!(err("imu,RS,inf,0,0,9.8,0,0,0").contains("finite"));
        assert_eq!(
            err("imu,RS,1,0,0,inf,0,0,0"),
            "stream line 7: field RS acc_z: \"inf\" is not finite"
        );
        assert!(err("imu").contains("expected imu,NAME"));
        let row = kinect_row("1");
        assert!(
            err(&format!("kinect,{}", row.replace(",2.5,1,", ",2.5,0.3,")))
                .contains("field head_c: confidence \"0.3\" is not 0, 0.5 or 1")
        );
        let missing = kinect_row("1").replacen(",0,1,2.5,1", ",0,,2.5,1", 1);
        assert!(err(&format!("kinect,{missing}")).contains("field head_y: empty"));
        assert!(err("kinect,1,2,3").contains("3 fields, expected 61"));
        assert!(err("mark,stand").contains("unknown mark \"stand\" (allowed: calibrate)"));
        assert!(err("imx,1").contains("unknown message \"imx\""));
    }

    #[test]
    fn empty_and_comment_lines_are_nothing() {
        assert_eq!(parse("").unwrap(), None);
        assert_eq!(parse("  \r\n").unwrap(), None);
        assert_eq!(parse("# bridge v1").unwrap(), None);
        assert_eq!(
            parse("mark,calibrate\n").unwrap(),
            Some(Message::Mark(Mark::Calibrate))
        );
    }

    #[test]
    fn written_lines_read_back() {
        let sample = ImuSample::new(
            3.25,
            Vector3::new(0.1, -9.81, 0.02),
            Vector3::new(1.5, -0.25, 0.0),
        );
        let mut joints = [KinectJoint {
            position: None,
            confidence: 0.0,
        }; Joint::COUNT];
        joints[2] = KinectJoint {
            position: Some(Vector3::new(0.1, 0.2, 2.5)),
            confidence: 1.0,
        };
        for message in [
            Message::Imu {
                sensor: "LF".into(),
                sample,
                has_mag: true,
                mag: Some(Vector3::new(20.0, -3.5, 40.25)),
            },
            Message::Imu {
                sensor: "LF".into(),
                sample,
                has_mag: true,
                mag: None,
            },
            Message::Kinect(Box::new(KinectFrame {
                time_s: 8.0,
                joints,
            })),
            Message::Mark(Mark::Calibrate),
        ] {
            let mut line = String::new();
            push_line(&mut line, &message);
            assert!(line.ends_with('\n') && line.matches('\n').count() == 1);
            assert_eq!(parse(&line).unwrap(), Some(message));
        }
    }
}
