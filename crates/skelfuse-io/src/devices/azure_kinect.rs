//! Azure Kinect body tracking, as the Body Tracking SDK's offline processor
//! writes it (`offline_processor <input.mkv> <output.json>`, in Microsoft's
//! Azure-Kinect-Samples): `joint_names` (the SDK's 32), then `frames`, each
//! with `timestamp_usec` (the device clock) and `bodies`, each with its
//! `body_id` and `joint_positions` (mm, depth camera frame: x right, y down,
//! z forward). Read into the session's camera frames (spec: kinect.csv, the
//! 15 NiTE joints, metres, y up, x toward the camera's left).
//!
//! Joint mapping (why): the spec's `hand` is the end of the forearm bone,
//! so it is the SDK's WRIST (its HAND is the palm, which wrist flexion moves
//! off the forearm's axis); `foot` is the end of the shank, the ANKLE; the
//! NiTE `torso` lies midway up the trunk, between SPINE_NAVEL and
//! SPINE_CHEST, so it is their midpoint. The offline processor writes no
//! confidence levels, so every joint of a tracked body gets confidence 1; a
//! frame without the chosen body has every joint at confidence 0 (a
//! tracking loss, as the spec has it). JSON has no NaN: the processor
//! writes `null` there, which is refused with its line and column.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use serde::Deserialize;

use skelfuse_core::skeleton::{Joint, KinectFrame, KinectJoint};

/// Why an Azure Kinect file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum AzureKinectError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file named in the message.
        path: PathBuf,
        /// The underlying I/O error.
        source: std::io::Error,
    },
    /// The text is not valid JSON of the offline processor's shape (including a `null` where a number belongs).
    #[error("{path}: not the offline processor's JSON: {source}")]
    Json {
        /// The file named in the message.
        path: PathBuf,
        /// The JSON error, with its line and column.
        source: serde_json::Error,
    },
    /// `joint_names` lacks one of the SDK joints the 15 spec joints are read from.
    #[error("{path}: joint_names has no {name} (has {count} names)")]
    MissingJoint {
        /// The file named in the message.
        path: PathBuf,
        /// The SDK joint name looked for.
        name: &'static str,
        /// How many names `joint_names` has.
        count: usize,
    },
    /// A body's `joint_positions` has a different length than `joint_names`.
    #[error("{path}: frames[{frame}] body {body}: joint_positions has {found} joints, joint_names {expected}")]
    JointCount {
        /// The file named in the message.
        path: PathBuf,
        /// Index of the frame in `frames`, from 0.
        frame: usize,
        /// The body's `body_id`.
        body: u32,
        /// Number of joint positions the body has.
        found: usize,
        /// Number of names in `joint_names`.
        expected: usize,
    },
    /// A frame's `timestamp_usec` is not strictly later than the previous frame's.
    #[error("{path}: frames[{frame}]: timestamp_usec {time_usec} is not after the previous frame's {previous_usec}")]
    NotIncreasing {
        /// The file named in the message.
        path: PathBuf,
        /// Index of the frame in `frames`, from 0.
        frame: usize,
        /// The frame's timestamp, µs on the device clock.
        time_usec: u64,
        /// The previous frame's timestamp, µs on the device clock.
        previous_usec: u64,
    },
    /// `joint_names` holds the same name twice.
    #[error("{path}: joint_names has {name} twice (at {first} and {second})")]
    DuplicateJoint {
        /// The file named in the message.
        path: PathBuf,
        /// The repeated joint name.
        name: String,
        /// Index of its first occurrence in `joint_names`.
        first: usize,
        /// Index of its second occurrence in `joint_names`.
        second: usize,
    },
    /// A frame lists the same `body_id` twice.
    #[error("{path}: frames[{frame}]: body {body} appears twice in the frame")]
    DuplicateBody {
        /// The file named in the message.
        path: PathBuf,
        /// Index of the frame in `frames`, from 0.
        frame: usize,
        /// The repeated `body_id`.
        body: u32,
    },
    /// A frame's `timestamp_usec` exceeds 2^53 µs, past which seconds as f64 lose microseconds.
    #[error("{path}: frames[{frame}]: timestamp_usec {time_usec} is beyond any device clock (at most 2^53 µs, which seconds hold to the microsecond)")]
    TimeRange {
        /// The file named in the message.
        path: PathBuf,
        /// Index of the frame in `frames`, from 0.
        frame: usize,
        /// The frame's timestamp, µs on the device clock.
        time_usec: u64,
    },
    /// A joint coordinate is beyond 1e5 mm (100 m) in magnitude, or not finite: a corrupt value.
    #[error("{path}: frames[{frame}] body {body}: joint {joint} at {value:e} mm is beyond any camera's reach (at most {MAX_POSITION_MM:e} mm)")]
    JointRange {
        /// The file named in the message.
        path: PathBuf,
        /// Index of the frame in `frames`, from 0.
        frame: usize,
        /// The body's `body_id`.
        body: u32,
        /// The SDK name of the joint (or `#index` past `joint_names`).
        joint: String,
        /// The offending coordinate, mm in the SDK's depth camera frame.
        value: f64,
    },
    /// No frame of the file tracks any body.
    #[error("{path}: no frame tracks a body")]
    NoBody {
        /// The body-tracking file.
        path: PathBuf,
    },
    /// The body asked for appears in no frame.
    #[error("{path}: no body {wanted}; the bodies tracked are {seen:?} (id: frames)")]
    NoSuchBody {
        /// The file named in the message.
        path: PathBuf,
        /// The `body_id` asked for.
        wanted: u32,
        /// Every body the file tracks, with the number of frames it is in.
        seen: BTreeMap<u32, usize>,
    },
}

/// Farthest joint coordinate a frame may hold, mm: twenty times the depth
/// camera's 5 m reach, so that only a corrupt value is refused.
const MAX_POSITION_MM: f64 = 1e5;

/// Latest timestamp, µs: past 2^53 an f64 no longer holds every
/// microsecond, and no device clock runs that long (285 years).
const MAX_TIME_USEC: u64 = 1 << 53;

#[derive(Deserialize)]
struct File {
    joint_names: Vec<String>,
    frames: Vec<Frame>,
}

#[derive(Deserialize)]
struct Frame {
    timestamp_usec: u64,
    #[serde(default)]
    bodies: Vec<Body>,
}

#[derive(Deserialize)]
struct Body {
    body_id: u32,
    joint_positions: Vec<[f64; 3]>,
}

/// One body's track in an Azure Kinect recording.
#[derive(Debug, Clone, PartialEq)]
pub struct AzureKinectTrack {
    /// The body read.
    pub body_id: u32,
    /// Every body the file tracks, with the number of frames it is in.
    pub bodies: BTreeMap<u32, usize>,
    /// One per frame of the file, time on the device clock in seconds.
    pub frames: Vec<KinectFrame>,
    /// Frames without the body (every joint at confidence 0).
    pub frames_without_body: usize,
}

/// The SDK's 32 joint names in its order (`k4abt_joint_id_t`), as the
/// offline processor writes them in `joint_names`.
pub const SDK_JOINT_NAMES: [&str; 32] = [
    "PELVIS",
    "SPINE_NAVEL",
    "SPINE_CHEST",
    "NECK",
    "CLAVICLE_LEFT",
    "SHOULDER_LEFT",
    "ELBOW_LEFT",
    "WRIST_LEFT",
    "HAND_LEFT",
    "HANDTIP_LEFT",
    "THUMB_LEFT",
    "CLAVICLE_RIGHT",
    "SHOULDER_RIGHT",
    "ELBOW_RIGHT",
    "WRIST_RIGHT",
    "HAND_RIGHT",
    "HANDTIP_RIGHT",
    "THUMB_RIGHT",
    "HIP_LEFT",
    "KNEE_LEFT",
    "ANKLE_LEFT",
    "FOOT_LEFT",
    "HIP_RIGHT",
    "KNEE_RIGHT",
    "ANKLE_RIGHT",
    "FOOT_RIGHT",
    "HEAD",
    "NOSE",
    "EYE_LEFT",
    "EAR_LEFT",
    "EYE_RIGHT",
    "EAR_RIGHT",
];

/// Where each spec joint comes from: one SDK joint, or the midpoint of two.
pub fn sources(joint: Joint) -> (&'static str, Option<&'static str>) {
    match joint {
        Joint::Head => ("HEAD", None),
        Joint::Neck => ("NECK", None),
        Joint::Torso => ("SPINE_NAVEL", Some("SPINE_CHEST")),
        Joint::RightShoulder => ("SHOULDER_RIGHT", None),
        Joint::RightElbow => ("ELBOW_RIGHT", None),
        Joint::RightHand => ("WRIST_RIGHT", None),
        Joint::LeftShoulder => ("SHOULDER_LEFT", None),
        Joint::LeftElbow => ("ELBOW_LEFT", None),
        Joint::LeftHand => ("WRIST_LEFT", None),
        Joint::RightHip => ("HIP_RIGHT", None),
        Joint::RightKnee => ("KNEE_RIGHT", None),
        Joint::RightFoot => ("ANKLE_RIGHT", None),
        Joint::LeftHip => ("HIP_LEFT", None),
        Joint::LeftKnee => ("KNEE_LEFT", None),
        Joint::LeftFoot => ("ANKLE_LEFT", None),
    }
}

/// The depth camera's frame (x right, y down, z forward, mm) into the
/// spec's (x left, y up, z forward, m): half a turn about z.
fn to_session_frame(p: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(-p[0], -p[1], p[2]) * 1e-3
}

/// Reads the offline processor's JSON; `body`: the body to read, default
/// the one tracked in the most frames (the subject, when others only pass
/// through the view).
pub fn read_azure_kinect_json(
    path: impl AsRef<Path>,
    body: Option<u32>,
) -> Result<AzureKinectTrack, AzureKinectError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| AzureKinectError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_azure_kinect_json(&text, path, body)
}

/// Parses the offline processor's JSON text; `path` labels errors.
pub fn parse_azure_kinect_json(
    text: &str,
    path: &Path,
    body: Option<u32>,
) -> Result<AzureKinectTrack, AzureKinectError> {
    let file: File = serde_json::from_str(text).map_err(|source| AzureKinectError::Json {
        path: path.to_path_buf(),
        source,
    })?;
    parse(path, &file, body)
}

/// What a frame must be whatever body is read: a time a clock gives, each
/// body once, joints where a camera sees.
fn check_frame(
    path: &Path,
    k: usize,
    frame: &Frame,
    joint_names: &[String],
) -> Result<(), AzureKinectError> {
    if frame.timestamp_usec > MAX_TIME_USEC {
        return Err(AzureKinectError::TimeRange {
            path: path.to_path_buf(),
            frame: k,
            time_usec: frame.timestamp_usec,
        });
    }
    for (i, b) in frame.bodies.iter().enumerate() {
        if frame.bodies[..i].iter().any(|o| o.body_id == b.body_id) {
            return Err(AzureKinectError::DuplicateBody {
                path: path.to_path_buf(),
                frame: k,
                body: b.body_id,
            });
        }
        let far = b.joint_positions.iter().enumerate().find_map(|(j, p)| {
            p.iter()
                .find(|v| !v.is_finite() || v.abs() > MAX_POSITION_MM)
                .map(|&v| (j, v))
        });
        if let Some((j, value)) = far {
            return Err(AzureKinectError::JointRange {
                path: path.to_path_buf(),
                frame: k,
                body: b.body_id,
                joint: joint_names
                    .get(j)
                    .cloned()
                    .unwrap_or_else(|| format!("#{j}")),
                value,
            });
        }
    }
    Ok(())
}

fn parse(
    path: &Path,
    file: &File,
    body: Option<u32>,
) -> Result<AzureKinectTrack, AzureKinectError> {
    let index = |name: &'static str| {
        file.joint_names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| AzureKinectError::MissingJoint {
                path: path.to_path_buf(),
                name,
                count: file.joint_names.len(),
            })
    };
    let columns: Vec<(usize, Option<usize>)> = Joint::ALL
        .iter()
        .map(|&j| {
            let (a, b) = sources(j);
            Ok((index(a)?, b.map(index).transpose()?))
        })
        .collect::<Result<_, AzureKinectError>>()?;
    for (second, name) in file.joint_names.iter().enumerate() {
        if let Some(first) = file.joint_names[..second].iter().position(|n| n == name) {
            return Err(AzureKinectError::DuplicateJoint {
                path: path.to_path_buf(),
                name: name.clone(),
                first,
                second,
            });
        }
    }
    let mut bodies: BTreeMap<u32, usize> = BTreeMap::new();
    let mut previous: Option<u64> = None;
    for (k, frame) in file.frames.iter().enumerate() {
        check_frame(path, k, frame, &file.joint_names)?;
        if let Some(previous_usec) = previous.filter(|&p| frame.timestamp_usec <= p) {
            return Err(AzureKinectError::NotIncreasing {
                path: path.to_path_buf(),
                frame: k,
                time_usec: frame.timestamp_usec,
                previous_usec,
            });
        }
        previous = Some(frame.timestamp_usec);
        for b in &frame.bodies {
            if b.joint_positions.len() != file.joint_names.len() {
                return Err(AzureKinectError::JointCount {
                    path: path.to_path_buf(),
                    frame: k,
                    body: b.body_id,
                    found: b.joint_positions.len(),
                    expected: file.joint_names.len(),
                });
            }
            *bodies.entry(b.body_id).or_default() += 1;
        }
    }
    let body_id = match body {
        Some(wanted) if bodies.contains_key(&wanted) => wanted,
        Some(wanted) => {
            return Err(AzureKinectError::NoSuchBody {
                path: path.to_path_buf(),
                wanted,
                seen: bodies,
            })
        }
        // The most frames; on a tie the lowest id.
        None => bodies
            .iter()
            .max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))
            .map(|(&id, _)| id)
            .ok_or_else(|| AzureKinectError::NoBody {
                path: path.to_path_buf(),
            })?,
    };
    let mut frames_without_body = 0;
    let frames = file
        .frames
        .iter()
        .map(|frame| {
            let time_s = frame.timestamp_usec as f64 * 1e-6;
            let Some(b) = frame.bodies.iter().find(|b| b.body_id == body_id) else {
                frames_without_body += 1;
                return KinectFrame {
                    time_s,
                    joints: [KinectJoint {
                        position: None,
                        confidence: 0.0,
                    }; Joint::COUNT],
                };
            };
            let mut joints = [KinectJoint {
                position: None,
                confidence: 0.0,
            }; Joint::COUNT];
            for (slot, &(a, second)) in joints.iter_mut().zip(&columns) {
                let p = match second {
                    Some(c) => {
                        0.5 * (to_session_frame(&b.joint_positions[a])
                            + to_session_frame(&b.joint_positions[c]))
                    }
                    None => to_session_frame(&b.joint_positions[a]),
                };
                *slot = KinectJoint {
                    position: Some(p),
                    confidence: 1.0,
                };
            }
            KinectFrame { time_s, joints }
        })
        .collect();
    Ok(AzureKinectTrack {
        body_id,
        bodies,
        frames,
        frames_without_body,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn body(id: u32, offset_mm: f64) -> String {
        // Joint k at (k, 2k, 1000 + k) mm plus the offset on x.
        let joints: Vec<String> = (0..32)
            .map(|k| format!("[{}, {}, {}]", k as f64 + offset_mm, 2 * k, 1000 + k))
            .collect();
        format!(
            r#"{{"body_id": {id}, "joint_positions": [{}], "joint_orientations": []}}"#,
            joints.join(", ")
        )
    }

    fn json(frames: &[(u64, Vec<String>)]) -> String {
        let names: Vec<String> = SDK_JOINT_NAMES.iter().map(|n| format!("\"{n}\"")).collect();
        let frames: Vec<String> = frames
            .iter()
            .enumerate()
            .map(|(k, (t, bodies))| {
                format!(
                    r#"{{"timestamp_usec": {t}, "frame_id": {k}, "num_bodies": {}, "bodies": [{}]}}"#,
                    bodies.len(),
                    bodies.join(", ")
                )
            })
            .collect();
        format!(
            r#"{{"k4abt_sdk_version": "1.1.2", "source_file": "x.mkv", "joint_names": [{}], "bone_list": [], "frames": [{}]}}"#,
            names.join(", "),
            frames.join(", ")
        )
    }

    fn read(text: &str, body: Option<u32>) -> Result<AzureKinectTrack, AzureKinectError> {
        let file: File = serde_json::from_str(text).expect("json");
        parse(Path::new("t.json"), &file, body)
    }

    #[test]
    fn joints_are_mapped_and_turned_into_the_session_frame() {
        let text = json(&[
            (1_000_000, vec![body(1, 0.0)]),
            (1_033_333, vec![body(1, 0.0)]),
        ]);
        let track = read(&text, None).expect("read");
        assert_eq!(track.body_id, 1);
        assert_eq!(track.frames.len(), 2);
        assert_relative_eq!(track.frames[1].time_s, 1.033333, epsilon = 1e-12);
        let at = |j: Joint| track.frames[0].position(j).expect("position");
        // WRIST_RIGHT is joint 14: (14, 28, 1014) mm → (-0.014, -0.028, 1.014) m.
        assert_relative_eq!(
            at(Joint::RightHand),
            Vector3::new(-0.014, -0.028, 1.014),
            epsilon = 1e-12
        );
        // ANKLE_LEFT is 20.
        assert_relative_eq!(
            at(Joint::LeftFoot),
            Vector3::new(-0.020, -0.040, 1.020),
            epsilon = 1e-12
        );
        // Torso: midway between SPINE_NAVEL (1) and SPINE_CHEST (2).
        assert_relative_eq!(
            at(Joint::Torso),
            Vector3::new(-0.0015, -0.003, 1.0015),
            epsilon = 1e-12
        );
        assert!(track.frames[0].joints.iter().all(|j| j.confidence == 1.0));
    }

    #[test]
    fn the_body_in_most_frames_is_read_and_frames_without_it_are_losses() {
        let text = json(&[
            (10, vec![body(7, 0.0)]),
            (20, vec![body(3, 500.0), body(7, 0.0)]),
            (30, vec![]),
            (40, vec![body(7, 0.0)]),
        ]);
        let track = read(&text, None).expect("read");
        assert_eq!(track.body_id, 7);
        assert_eq!(track.bodies, BTreeMap::from([(3, 1), (7, 3)]));
        assert_eq!(track.frames_without_body, 1);
        assert!(track.frames[2]
            .joints
            .iter()
            .all(|j| j.confidence == 0.0 && j.position.is_none()));
        // Asked for, the other body is read, and lost where it is absent.
        let other = read(&text, Some(3)).expect("read body 3");
        assert_eq!(other.frames_without_body, 3);
        assert_relative_eq!(
            other.frames[1].position(Joint::Head).expect("head").x,
            -(26.0 + 500.0) * 1e-3
        );
    }

    #[test]
    fn bad_files_are_named_with_what_is_wrong() {
        let short = json(&[(10, vec![body(1, 0.0).replace("[0, 0, 1000], ", "")])]);
        let e = read(&short, None).expect_err("31 joints");
        assert!(
            matches!(
                e,
                AzureKinectError::JointCount {
                    frame: 0,
                    body: 1,
                    found: 31,
                    expected: 32,
                    ..
                }
            ),
            "{e}"
        );
        let backwards = json(&[(20, vec![body(1, 0.0)]), (10, vec![body(1, 0.0)])]);
        let e = read(&backwards, None).expect_err("time goes back");
        assert!(e.to_string().contains("frames[1]"), "{e}");
        let e = read(&json(&[(10, vec![])]), None).expect_err("nobody");
        assert!(matches!(e, AzureKinectError::NoBody { .. }));
        let e = read(&json(&[(10, vec![body(1, 0.0)])]), Some(2)).expect_err("no body 2");
        assert!(e.to_string().contains("no body 2"), "{e}");
        let renamed = json(&[(10, vec![body(1, 0.0)])]).replace("\"WRIST_RIGHT\"", "\"WRIST_R\"");
        let e = read(&renamed, None).expect_err("renamed joint");
        assert!(e.to_string().contains("WRIST_RIGHT"), "{e}");
    }

    #[test]
    fn values_no_camera_gives_are_refused_with_their_frame() {
        let good = body(1, 0.0);
        let far = json(&[
            (10, vec![good.clone()]),
            (
                20,
                vec![good.replace("[14, 28, 1014]", "[14, 1e305, 1014]")],
            ),
        ]);
        let e = read(&far, None).expect_err("1e305 mm").to_string();
        assert!(
            e.contains("frames[1] body 1: joint WRIST_RIGHT at 1e305 mm"),
            "{e}"
        );
        let late = json(&[(10, vec![good.clone()]), (u64::MAX, vec![good.clone()])]);
        let e = read(&late, None).expect_err("2^64-1 µs").to_string();
        assert!(
            e.contains("frames[1]: timestamp_usec 18446744073709551615"),
            "{e}"
        );
        let twice = json(&[(10, vec![good.clone(), body(1, 5.0)])]);
        let e = read(&twice, None).expect_err("body 1 twice").to_string();
        assert!(e.contains("frames[0]: body 1 appears twice"), "{e}");
        let named_twice = json(&[(10, vec![good])]).replace("\"NOSE\"", "\"HEAD\"");
        let e = read(&named_twice, None)
            .expect_err("HEAD twice")
            .to_string();
        assert!(
            e.contains("joint_names has HEAD twice (at 26 and 27)"),
            "{e}"
        );
    }
}
