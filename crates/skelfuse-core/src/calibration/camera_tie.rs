//! A session without a plank step: each filter's earth frame tied to the
//! camera frame from the recording itself, instead of paper section 2.3's
//! common plank.
//!
//! Filter i gives `q_i(t)`: sensor → its earth frame E_i (z up, its own
//! heading). The camera sees each sensor's segment: the bone (proximal to
//! distal joint) and, for the torso, the shoulder and hip lines. The spec's
//! mounting convention says what those directions are in the sensor frame
//! (a limb sensor's x along the bone toward the distal joint; the torso
//! sensor's x toward the ground, z toward the back, so y toward the subject's
//! right), to within the strapping's few degrees. So over the recording,
//! `R_i q_i(t) b ≈ d(t)` for the rotation `R_i`: E_i → camera sought.
//!
//! All earth frames share the vertical, the camera sees one vertical, so the
//! rotations share a tilt and differ by a heading. Two steps:
//! 1. each sensor's full rotation by Wahba's problem (Kabsch) over its
//!    sightings; the camera's up is the weighted mean of the earth verticals
//!    they carry into the camera (mounting errors average out over sensors);
//! 2. with that up, each sensor's heading alone, the one-angle fit of the
//!    drop-out recovery (outliers beyond 3 MAD out, near-vertical directions
//!    left out: they say nothing of heading).
//!
//! The residual of each sensor (RMS angle between carried and seen
//! directions) goes into the report: it is the strapping's misalignment plus
//! the camera's joint noise, and says how far the tie can be trusted.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use crate::fusion::camera::kabsch;
use crate::fusion::dropouts::{heading_fit, ReanchorSettings};
use crate::fusion::track::RotationTrack;
use crate::skeleton::{Joint, KinectFrame, Segment};

/// One sensor to tie: its earth-frame track and its segment.
#[derive(Debug, Clone, Copy)]
pub struct TieInput<'a> {
    /// The body segment the sensor is strapped to.
    pub segment: Segment,
    /// Sensor → filter earth frame, session clock.
    pub track: &'a RotationTrack,
}

/// One sensor's tie to the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorTie {
    /// Filter earth frame → camera.
    pub earth_to_camera: UnitQuaternion<f64>,
    /// Camera sightings the heading was fitted on.
    pub sightings: usize,
    /// RMS angle between the carried and the seen directions after the
    /// tie, degrees (`NaN` without sightings).
    pub residual_deg: f64,
}

/// Why a sensor could not be tied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TieError {
    /// The camera saw no segment whose sensor was moving, so no vertical could be tied to the sensors.
    #[error(
        "the camera saw no segment with its sensor in motion: no vertical to tie the sensors to"
    )]
    NoVertical,
    /// The camera showed too little of this sensor's segment away from the vertical to find its heading (`sightings`: how many it had).
    #[error("sensor on the {segment}: the camera showed too little of its segment away from the vertical ({sightings} sightings) to find its heading")]
    NoHeading {
        /// The segment whose sensor could not be tied.
        segment: Segment,
        /// How many camera sightings of its bone there were.
        sightings: usize,
    },
}

/// Settings of the tie.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TieSettings {
    /// Camera frames before this session time are not used (the sensors may
    /// not be on the body yet), s.
    pub from_s: f64,
    /// The heading fit's settings (vertical exclusion, outliers, minimum
    /// weight, the track's interpolation limit).
    pub heading: ReanchorSettings,
}

/// Every sensor tied to the camera, in the order given; see the module doc.
pub fn tie_to_camera(
    sensors: &[TieInput<'_>],
    kinect: &[KinectFrame],
    settings: &TieSettings,
) -> Result<Vec<SensorTie>, TieError> {
    let sightings: Vec<Vec<(Vector3<f64>, Vector3<f64>)>> = sensors
        .iter()
        .map(|s| sightings(s, kinect, settings))
        .collect();
    let up = camera_up(&sightings).ok_or(TieError::NoVertical)?;
    // Earth z (up) → camera up; the heading about it is each sensor's own.
    let tilt = UnitQuaternion::rotation_between(&Vector3::z(), &up).unwrap_or_else(|| {
        // z and up opposite: any half turn about a horizontal axis.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    // The heading fit turns about the camera's y: carry `up` onto y for it.
    let to_y = UnitQuaternion::rotation_between(&up, &Vector3::y()).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    sensors
        .iter()
        .zip(&sightings)
        .map(|(sensor, pairs)| {
            let levelled: Vec<(Vector3<f64>, Vector3<f64>)> = pairs
                .iter()
                .map(|(carried, seen)| (to_y * (tilt * carried), to_y * seen))
                .filter(|(c, s)| off_vertical(c, s, &settings.heading))
                .collect();
            let angle = heading_fit(&levelled, &settings.heading).ok_or(TieError::NoHeading {
                segment: sensor.segment,
                sightings: levelled.len(),
            })?;
            let heading = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angle);
            let earth_to_camera = to_y.inverse() * heading * to_y * tilt;
            Ok(SensorTie {
                earth_to_camera,
                sightings: levelled.len(),
                residual_deg: residual_deg(&earth_to_camera, pairs),
            })
        })
        .collect()
}

/// The directions the camera sees on `segment` (from, to) and the same
/// directions in the sensor frame by the mounting convention.
fn sensor_directions(segment: Segment) -> Vec<((Joint, Joint), Vector3<f64>)> {
    let bone = segment.bone();
    if segment == Segment::Torso {
        // x toward the ground, y toward the subject's right.
        vec![
            ((bone.proximal, bone.distal), -Vector3::x()),
            ((Joint::RightShoulder, Joint::LeftShoulder), -Vector3::y()),
            ((Joint::RightHip, Joint::LeftHip), -Vector3::y()),
        ]
    } else {
        vec![((bone.proximal, bone.distal), Vector3::x())]
    }
}

/// (carried into the earth frame, seen by the camera) for every confident
/// camera frame from `settings.from_s` on.
fn sightings(
    sensor: &TieInput<'_>,
    kinect: &[KinectFrame],
    settings: &TieSettings,
) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let directions = sensor_directions(sensor.segment);
    kinect
        .iter()
        .filter(|f| f.time_s >= settings.from_s)
        .flat_map(|f| {
            let q = sensor.track.at(f.time_s, settings.heading.max_gap_s);
            directions
                .iter()
                .filter_map(move |&(joints, b)| Some((q? * b, f.confident_direction(joints)?)))
        })
        .collect()
}

/// The camera's up: each sensor's Kabsch rotation applied to the earth's
/// vertical, weighted by its sightings' count.
fn camera_up(sightings: &[Vec<(Vector3<f64>, Vector3<f64>)>]) -> Option<Vector3<f64>> {
    let sum: Vector3<f64> = sightings
        .iter()
        .filter(|pairs| pairs.len() >= 3)
        .filter_map(|pairs| {
            let covariance: Matrix3<f64> = pairs.iter().map(|(c, s)| s * c.transpose()).sum();
            Some(kabsch(&covariance)? * Vector3::z() * pairs.len() as f64)
        })
        .sum();
    sum.try_normalize(1e-9)
}

fn off_vertical(carried: &Vector3<f64>, seen: &Vector3<f64>, settings: &ReanchorSettings) -> bool {
    let limit = settings.min_from_vertical_deg.to_radians().cos();
    carried.y.abs() < limit && seen.y.abs() < limit
}

fn residual_deg(
    earth_to_camera: &UnitQuaternion<f64>,
    pairs: &[(Vector3<f64>, Vector3<f64>)],
) -> f64 {
    let squares: f64 = pairs
        .iter()
        .map(|(c, s)| (earth_to_camera * c).angle(s).powi(2))
        .sum();
    (squares / pairs.len() as f64).sqrt().to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::KinectJoint;

    fn rotation(axis: Vector3<f64>, deg: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), deg.to_radians())
    }

    /// A camera frame with every joint at the origin but those given.
    fn frame(time_s: f64, joints: &[(Joint, Vector3<f64>)]) -> KinectFrame {
        let mut f = KinectFrame {
            time_s,
            joints: [KinectJoint {
                position: Some(Vector3::zeros()),
                confidence: 1.0,
            }; Joint::COUNT],
        };
        for &(j, p) in joints {
            f.joints[j.index()].position = Some(p);
        }
        f
    }

    /// Closed case: a camera tilted 10° about x, and three sensors whose
    /// earth frames differ by headings 0, 70 and −120°; a forearm swinging
    /// through many directions; the tie recovers every rotation exactly.
    #[test]
    fn recovers_known_ties_exactly() {
        let camera_from_world = rotation(Vector3::x(), 10.0) * rotation(Vector3::x(), -90.0);
        let headings = [0.0, 70.0, -120.0];
        let segments = [
            Segment::RightForearm,
            Segment::LeftShank,
            Segment::LeftUpperArm,
        ];
        let times: Vec<f64> = (0..400).map(|k| k as f64 / 100.0).collect();
        // Sensor orientation in the world (z up): varied swings.
        let in_world = |t: f64| {
            rotation(Vector3::z(), 90.0 * t) * rotation(Vector3::y(), 60.0 * (1.3 * t).sin() + 70.0)
        };
        let mut tracks = Vec::new();
        for h in headings {
            let earth_from_world = rotation(Vector3::z(), h);
            tracks.push(RotationTrack {
                time_s: times.clone(),
                rotation: times
                    .iter()
                    .map(|&t| earth_from_world * in_world(t))
                    .collect(),
            });
        }
        let frames: Vec<KinectFrame> = times
            .iter()
            .map(|&t| {
                let joints: Vec<(Joint, Vector3<f64>)> = segments
                    .iter()
                    .map(|s| {
                        (
                            s.bone().distal,
                            camera_from_world * (in_world(t) * Vector3::x()),
                        )
                    })
                    .collect();
                frame(t, &joints)
            })
            .collect();
        let inputs: Vec<TieInput<'_>> = segments
            .iter()
            .zip(&tracks)
            .map(|(&segment, track)| TieInput { segment, track })
            .collect();
        let settings = TieSettings {
            from_s: 0.0,
            heading: ReanchorSettings::default(),
        };
        let ties = tie_to_camera(&inputs, &frames, &settings).unwrap();
        for (tie, h) in ties.iter().zip(headings) {
            let expected = camera_from_world * rotation(Vector3::z(), h).inverse();
            assert!(
                tie.earth_to_camera.angle_to(&expected) < 1e-9,
                "heading {h}: off by {}",
                tie.earth_to_camera.angle_to(&expected)
            );
            assert!(tie.residual_deg < 1e-6);
            assert!(tie.sightings > 100);
        }
    }

    #[test]
    fn a_still_vertical_segment_cannot_give_a_heading() {
        let track = RotationTrack {
            time_s: vec![0.0, 1.0, 2.0],
            rotation: vec![rotation(Vector3::y(), 90.0); 3],
        };
        // The forearm hangs straight down, seen straight down.
        let frames: Vec<KinectFrame> = [0.0, 1.0, 2.0]
            .iter()
            .map(|&t| frame(t, &[(Joint::RightHand, -Vector3::y())]))
            .collect();
        let inputs = [TieInput {
            segment: Segment::RightForearm,
            track: &track,
        }];
        let settings = TieSettings {
            from_s: 0.0,
            heading: ReanchorSettings::default(),
        };
        assert!(matches!(
            tie_to_camera(&inputs, &frames, &settings),
            Err(TieError::NoHeading { .. })
        ));
    }
}
