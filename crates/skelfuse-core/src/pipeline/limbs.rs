//! The limbs' calibration over the whole session: each limb
//! bone fitted in its sensor's frame from the confident camera frames, the
//! knees' and elbows' hinge axes from their sensors' rates (bones held
//! perpendicular to them, the mounting reported), and the optional heading
//! correction of each limb sensor from the camera.

use nalgebra::{UnitQuaternion, Vector3};

use super::findings::{
    BoneFinding, DriftCorrection, FittedBone, HingeFinding, HingeHeadingFinding, HingeMounting,
    HingeSensor, MountingPriorFinding,
};
use super::{felt_on_plank, motion_start_s, FuseOptions, HingeAxes, SensorTrack};
use crate::calibration::bones::{fit_bone, BoneFit, BoneFitSettings};
use crate::calibration::hinge::{hinge_axes, mounting_rotation, HingeFit, HingeSettings};
use crate::calibration::mounting_prior::MountingPrior;
use crate::fusion::camera_aid::{
    estimate_correction, CameraAidPass, CameraAidSettings, Correction, Sighting,
};
use crate::fusion::dropouts::ReanchorSettings;
use crate::fusion::hinge_heading::share_hinge_heading;
use crate::fusion::LIMBS;
use crate::session::Session;
use crate::skeleton::{HingeJoint, Joint, KinectFrame, Segment, Side, HINGE_JOINTS};
use crate::sync::SyncResult;

/// One limb's bone fitted over the session: its sensor's index in the
/// tracks and the fit (`None`: too few confident frames).
pub(super) struct LimbFit {
    segment: Segment,
    sensor: usize,
    fit: Option<BoneFit>,
}

/// Every limb with a sensor, its bone's direction in the sensor frame fitted
/// over every confident camera frame of the session ([`fit_bone`]).
pub(super) fn fit_limb_bones(tracks: &[SensorTrack], kinect: &[KinectFrame]) -> Vec<LimbFit> {
    use rayon::prelude::*;
    // One fit per limb over the whole session: the limbs side by side.
    LIMBS
        .par_iter()
        .filter_map(|&segment| {
            let sensor = tracks.iter().position(|t| t.segment == segment)?;
            let observations: Vec<(UnitQuaternion<f64>, Vector3<f64>)> =
                confident_bones(kinect, segment)
                    .filter_map(|(t, d)| Some((tracks[sensor].track.at(t, MAX_GAP_FOR_FIT_S)?, d)))
                    .collect();
            Some(LimbFit {
                segment,
                sensor,
                fit: fit_bone(&observations, &BoneFitSettings::default()),
            })
        })
        .collect()
}

/// The camera frames that see both ends of a segment's bone confidently:
/// (time, bone vector in the camera frame).
fn confident_bones(
    kinect: &[KinectFrame],
    segment: Segment,
) -> impl Iterator<Item = (f64, Vector3<f64>)> + '_ {
    let bone = segment.bone();
    confident_vectors(kinect, (bone.proximal, bone.distal))
        .filter(move |(f, _)| !straight_kinect_knee(f, segment))
        .map(|(f, v)| (f.time_s, v))
}

/// The camera frames that see both joints confidently, with the vector
/// from the one to the other (camera frame).
fn confident_vectors(
    kinect: &[KinectFrame],
    (from, to): (Joint, Joint),
) -> impl Iterator<Item = (&KinectFrame, Vector3<f64>)> + '_ {
    kinect
        .iter()
        .filter(move |f| f.joint(from).confidence >= 1.0 && f.joint(to).confidence >= 1.0)
        .filter_map(move |f| Some((f, f.position(to)? - f.position(from)?)))
}

/// The line across the torso the camera aid holds the torso sensor's
/// heading by: its spine hangs near vertical, which says nothing about its
/// heading, while the shoulders' line is horizontal.
const TORSO_LINE: (Joint, Joint) = (Joint::RightShoulder, Joint::LeftShoulder);

/// How much of the torso sensor's track its shoulder line is fitted over,
/// s: the plank, the stand, the jumps and a minute of motion, before its
/// heading has run off.
const TORSO_LINE_FIT_S: f64 = 150.0;

/// What the camera aid corrects one sensor by: a vector fixed in the
/// sensor's frame (a limb's fitted bone, the torso's shoulder line) and
/// the camera's sightings of it, its constant error taken off.
struct Sighted {
    sensor: usize,
    in_sensor: Vector3<f64>,
    sightings: Vec<Sighting>,
}

impl Sighted {
    fn new(sensor: usize, fit: &BoneFit, seen: impl Iterator<Item = (f64, Vector3<f64>)>) -> Self {
        Self {
            sensor,
            in_sensor: fit.direction * fit.length_m,
            sightings: seen
                .map(|(time_s, d)| Sighting {
                    time_s,
                    bone_m: d - fit.camera_offset_m,
                })
                .collect(),
        }
    }
}

/// The torso sensor's shoulder line fitted over the first
/// `TORSO_LINE_FIT_S` of its track, with its sightings over the session;
/// `None` without a torso sensor or enough frames. The first minutes, not
/// the session: the torso's heading is what runs off (hundreds of degrees
/// in an hour, measured), and a fit over all of it would average that in.
fn sighted_torso(tracks: &[SensorTrack], kinect: &[KinectFrame]) -> Option<Sighted> {
    let sensor = tracks.iter().position(|t| t.segment == Segment::Torso)?;
    let track = &tracks[sensor].track;
    let fit_until = track.time_s.first()? + TORSO_LINE_FIT_S;
    let seen = || confident_vectors(kinect, TORSO_LINE).map(|(f, v)| (f.time_s, v));
    let observations: Vec<(UnitQuaternion<f64>, Vector3<f64>)> = seen()
        .filter(|(t, _)| *t <= fit_until)
        .filter_map(|(t, d)| Some((track.at(t, MAX_GAP_FOR_FIT_S)?, d)))
        .collect();
    let fit = fit_bone(&observations, &BoneFitSettings::default())?;
    Some(Sighted::new(sensor, &fit, seen()))
}

/// Below this knee flexion the Kinect's knee is not trusted for the thigh
/// and shank bones, degrees. Near full extension the tracker cannot tell
/// which way the knee bends and often bends it backwards by 5–15°
/// (measured on the shared sessions; Kinect v1/v2 skeletons are known to
/// hyperextend the knee in a stand), which tilts both bones the wrong way; bent knees
/// have no such ambiguity. Frames of a straight leg are plenty in any
/// recording, so leaving them out costs little.
const STRAIGHT_KNEE_DEG: f64 = 25.0;

/// Whether the frame shows the knee of this leg segment nearly straight (or
/// not at all); `false` for arm and torso segments.
fn straight_kinect_knee(f: &KinectFrame, segment: Segment) -> bool {
    let Some(knee) = HingeJoint::knee_of(segment) else {
        return false;
    };
    let (thigh, shank) = (knee.proximal.bone(), knee.distal.bone());
    let get = |j| f.position(j);
    match (get(thigh.proximal), get(thigh.distal), get(shank.distal)) {
        (Some(h), Some(k), Some(a)) => crate::angles::flexion_deg(k - h, a - k) < STRAIGHT_KNEE_DEG,
        _ => true,
    }
}

/// The limb bones of the reference skeleton re-made from their fitted
/// directions in the sensor frames, hung from the stand's torso joints in
/// hierarchical order. Limbs without a fit keep the stand's bone. With
/// `symmetric`, a bone fitted on both sides takes the mean of the two
/// lengths (`FuseOptions::symmetric_bones`).
pub(super) fn place_fitted_bones(
    fits: &[LimbFit],
    hinges: &[JointHinge],
    tracks: &[SensorTrack],
    at_reference: &[UnitQuaternion<f64>],
    stand: &[Vector3<f64>; Joint::COUNT],
    mounting_prior: Option<&MountingPrior>,
    symmetric: bool,
) -> ([Vector3<f64>; Joint::COUNT], Vec<BoneFinding>) {
    let mut positions = *stand;
    let mut found = Vec::new();
    let fitted_length = |segment: Segment| {
        fits.iter()
            .find(|f| f.segment == segment)
            .and_then(|f| f.fit.as_ref())
            .map(|f| f.length_m)
    };
    let length_of = |segment: Segment, own: f64| match segment.mirror().and_then(fitted_length) {
        Some(other) if symmetric => 0.5 * (own + other),
        _ => own,
    };
    for LimbFit {
        segment,
        sensor,
        fit,
    } in fits
    {
        let bone = segment.bone();
        let stand_bone = stand[bone.distal.index()] - stand[bone.proximal.index()];
        let vector = match fit {
            Some(fit) => {
                let axis = hinge_axis_of(hinges, *sensor);
                let mut direction = match axis {
                    Some(axis) => on_hinge_plane(&fit.direction, &axis),
                    None => fit.direction,
                };
                let prior = mounting_prior.filter(|_| segment.is_arm());
                let posterior = prior.map(|p| p.apply(&direction, axis.as_ref(), fit.length_m));
                if let Some(posterior) = &posterior {
                    direction = posterior.direction;
                }
                let length = length_of(*segment, fit.length_m);
                found.push(BoneFinding::Fitted(FittedBone {
                    segment: *segment,
                    sensor: tracks[*sensor].name.clone(),
                    off_x_deg: fit.direction.angle(&Vector3::x()).to_degrees(),
                    length_m: fit.length_m,
                    camera_offset_m: fit.camera_offset_m.norm(),
                    used: fit.used,
                    offered: fit.offered,
                    spread_deg: fit.spread_deg,
                    from_stand_deg: (at_reference[*sensor] * fit.direction)
                        .angle(&stand_bone)
                        .to_degrees(),
                    mounting_prior: posterior.map(|post| MountingPriorFinding {
                        used: post.used,
                        camera_from_nominal_deg: post.camera_from_nominal_deg,
                        camera_sd_deg: post.camera_sd_deg,
                        prior_weight: post.prior_weight,
                        on_hinge: axis.is_some(),
                    }),
                    symmetric_length_m: (length != fit.length_m).then_some(length),
                }));
                at_reference[*sensor] * direction * length
            }
            None => {
                found.push(BoneFinding::StandKept { segment: *segment });
                stand_bone
            }
        };
        positions[bone.distal.index()] = positions[bone.proximal.index()] + vector;
    }
    (positions, found)
}

/// A knee's or elbow's functional hinge axis, fitted from its two sensors'
/// angular rates over the motion ([`hinge_axes`]).
pub(super) struct JointHinge {
    joint: HingeJoint,
    proximal: usize,
    distal: usize,
    fit: HingeFit,
}

/// A hinge fit is trusted when the joint turned enough about every
/// direction the fit needs (the weakest excitation, rad/s; the per-axis
/// spreads are optimistic on time-correlated samples, so the excitation is
/// the gate that separates good fits from bad, hinge module tests) and its
/// residual says the joint behaved as a hinge (rad/s).
const HINGE_MIN_EXCITATION_RAD_S: f64 = 0.1;
const HINGE_MAX_RESIDUAL_RAD_S: f64 = 0.15;

/// Hinge axes of the knees and elbows whose two sensors are present, fitted
/// over the motion after the jumps (the jumps' knees bend about another
/// axis than the motion's, and the elbows hardly move in them).
pub(super) fn fit_hinges(
    session: &Session,
    times: &[Vec<f64>],
    sync: &SyncResult,
    options: &FuseOptions,
) -> Vec<JointHinge> {
    let settings = HingeSettings {
        window_s: Some((motion_start_s(session, sync, options).0, f64::INFINITY)),
        ..HingeSettings::default()
    };
    let sensor_of = |segment| session.imus.iter().position(|r| r.segment == segment);
    use rayon::prelude::*;
    HINGE_JOINTS
        .par_iter()
        .filter_map(|&joint| {
            let (proximal, distal) = (sensor_of(joint.proximal)?, sensor_of(joint.distal)?);
            let fit = hinge_axes(
                &session.imus[proximal].series.samples,
                &times[proximal],
                &session.imus[distal].series.samples,
                &times[distal],
                &settings,
            )
            .ok()?;
            Some(JointHinge {
                joint,
                proximal,
                distal,
                fit,
            })
        })
        .collect()
}

impl JointHinge {
    /// `(proximal sensor, its axis, distal sensor, its axis)`, sensor
    /// frames, when the fit is trusted.
    pub(super) fn trusted_axes(&self) -> Option<HingeAxes> {
        self.trusted().then_some(HingeAxes {
            proximal: self.proximal,
            proximal_axis: self.fit.proximal_axis,
            distal: self.distal,
            distal_axis: self.fit.distal_axis,
        })
    }

    fn trusted(&self) -> bool {
        self.fit.observability.weakest_rad_s >= HINGE_MIN_EXCITATION_RAD_S
            && self.fit.residual_rms_rad_s <= HINGE_MAX_RESIDUAL_RAD_S
    }
}

/// The length of the windows a joint's relative heading is fitted over, s:
/// some 30 strides or kicks, while the relative heading the camera aid
/// leaves wanders over minutes (2–4° between the sixths of simulated 20-
/// and 60-minute walks). Over the shared sessions and those walks, one
/// window for the whole motion and windows of 120, 60, 30 and 15 s gave a
/// mean flexion RMSE of 1.66, 1.57, 1.54, 1.52 and 1.51° (docs/recordings.md);
/// shorter windows follow the camera's noise on short sessions.
const HINGE_HEADING_WINDOW_S: f64 = 30.0;

/// Each trusted knee's and elbow's two sensors put on one heading through
/// their hinge axis, fitted over the motion (`window_s`, session clock)
/// ([`share_hinge_heading`]); returns a line per joint.
pub(super) fn share_hinge_headings(
    hinges: &[JointHinge],
    tracks: &mut [SensorTrack],
    window_s: (f64, f64),
) -> Vec<HingeHeadingFinding> {
    hinges
        .iter()
        .filter(|h| h.trusted())
        .filter_map(|hinge| {
            let (proximal, distal) = two_mut(tracks, hinge.proximal, hinge.distal)?;
            let heading = share_hinge_heading(
                &mut proximal.track,
                hinge.fit.proximal_axis,
                &mut distal.track,
                hinge.fit.distal_axis,
                window_s,
                HINGE_HEADING_WINDOW_S,
                &ReanchorSettings::default(),
            );
            Some(HingeHeadingFinding {
                joint: hinge.joint,
                heading,
            })
        })
        .collect()
}

/// Items `a` and `b` of `items` at once; `None` when they are one or
/// either is out of range (`get_disjoint_mut` is newer than the MSRV).
fn two_mut<T>(items: &mut [T], a: usize, b: usize) -> Option<(&mut T, &mut T)> {
    if a == b || a.max(b) >= items.len() {
        return None;
    }
    let (low, high) = items.split_at_mut(a.max(b));
    let (first, second) = (&mut low[a.min(b)], &mut high[0]);
    Some(if a < b {
        (first, second)
    } else {
        (second, first)
    })
}

/// Each hinge joint's fit, and per sensor on it the mounting from the
/// fitted bone and the hinge axis.
pub(super) fn hinge_findings(
    hinges: &[JointHinge],
    fits: &[LimbFit],
    tracks: &[SensorTrack],
) -> Vec<HingeFinding> {
    hinges
        .iter()
        .map(|hinge| {
            let fit = &hinge.fit;
            let sensor = |sensor: usize, axis: Vector3<f64>| {
                let bone = fits
                    .iter()
                    .find(|f| f.sensor == sensor)
                    .and_then(|f| f.fit.as_ref());
                let mounting = bone.and_then(|b| {
                    let m = mounting_rotation(&on_hinge_plane(&b.direction, &axis), &axis).ok()?;
                    Some(HingeMounting {
                        misalignment_deg: m.misalignment_deg,
                        bone_from_axis_deg: b.direction.angle(&axis).to_degrees(),
                    })
                });
                HingeSensor {
                    sensor: tracks[sensor].name.clone(),
                    axis,
                    mounting,
                }
            };
            HingeFinding {
                joint: hinge.joint,
                used: fit.used,
                residual_rms_rad_s: fit.residual_rms_rad_s,
                weakest_rad_s: fit.observability.weakest_rad_s,
                trusted: hinge.trusted(),
                sensors: [
                    sensor(hinge.proximal, fit.proximal_axis),
                    sensor(hinge.distal, fit.distal_axis),
                ],
            }
        })
        .collect()
}

/// Each hinge joint's axis in the camera frame at the reference instant,
/// signed so that flexion is a positive turn of the distal bone about it
/// (the fit's axes point medially: the right knee and left elbow flex
/// positively about them, the left knee and right elbow negatively, as
/// measured on the shared sessions), in the order of [`HINGE_JOINTS`].
pub(super) fn flexion_axes(
    hinges: &[JointHinge],
    at_reference: &[UnitQuaternion<f64>],
) -> [Option<Vector3<f64>>; 4] {
    HINGE_JOINTS.map(|joint| {
        // Elbows too: turned in the plane of its two bones,
        // a forearm left the hinge plane it had just been put on (a 10° stand
        // bend is partly the carrying angle, out of that plane), which the
        // camera-only bones hid. With the arms' mounting prior, over 22
        // simulated and the two shared sessions the elbows' mean RMSE went
        // 2.78° → 2.08° and the worst 7.7° → 4.5° (docs/accuracy.md).
        let hinge = hinges.iter().find(|h| h.joint == joint && h.trusted())?;
        // A medial axis points to the other side on the left limbs, and the
        // elbow flexes the other way about it than the knee.
        let sign = match (joint.side, joint.knee) {
            (Side::Right, true) | (Side::Left, false) => 1.0,
            (Side::Left, true) | (Side::Right, false) => -1.0,
        };
        Some(at_reference[hinge.distal] * hinge.fit.distal_axis * sign)
    })
}

/// The trusted hinge axis of a sensor, in its frame.
fn hinge_axis_of(hinges: &[JointHinge], sensor: usize) -> Option<Vector3<f64>> {
    hinges.iter().filter(|h| h.trusted()).find_map(|h| {
        (h.proximal == sensor)
            .then_some(h.fit.proximal_axis)
            .or((h.distal == sensor).then_some(h.fit.distal_axis))
    })
}

/// The bone turned onto the plane across the hinge axis: the bones of a
/// hinge are perpendicular to it (to 0.3° on the shared sessions' knees and
/// elbows, hinge module), while the camera's fit leaves a few degrees of
/// error in every direction; out of that plane, an error reads as flexion
/// wherever the joint is near straight.
fn on_hinge_plane(direction: &Vector3<f64>, axis: &Vector3<f64>) -> Vector3<f64> {
    let across = direction - axis * axis.dot(direction);
    match across.try_normalize(1e-9) {
        Some(d) => d,
        None => *direction,
    }
}

/// The camera aid of one run: the pass, and the RMS a sensor's correction
/// must exceed to be applied (`FuseOptions::camera_aid_min_deg`).
#[derive(Debug, Clone, Copy)]
pub(super) struct CameraAid {
    pub pass: CameraAidPass,
    pub min_deg: f64,
}

/// Each limb sensor's orientation corrected toward what the camera shows of
/// its bone, and the torso sensor's toward its shoulder line
/// ([`estimate_correction`]), where the correction is larger than the
/// camera errs; returns a line per sensor, and whether a limb's was applied
/// (the limbs' bones, fitted through their sensors, are then fitted again).
pub(super) fn correct_drift(
    session: &Session,
    plank: (f64, f64),
    tracks: &mut [SensorTrack],
    fits: &[LimbFit],
    kinect: &[KinectFrame],
    aid: CameraAid,
) -> (Vec<DriftCorrection>, bool) {
    use rayon::prelude::*;
    // Each limb and the torso has its own sensor (one per segment), so the
    // corrections are independent: estimated side by side, then applied.
    let mut sighted: Vec<Sighted> = fits
        .iter()
        .filter_map(|limb| {
            let fit = limb.fit.as_ref()?;
            Some(Sighted::new(
                limb.sensor,
                fit,
                confident_bones(kinect, limb.segment),
            ))
        })
        .collect();
    sighted.extend(sighted_torso(tracks, kinect));
    let estimated: Vec<(usize, Correction)> = sighted
        .par_iter()
        .map(|seen| {
            // Heading only: correcting the tilt too made every joint worse on
            // the measured sessions (docs/accuracy.md), the accelerometer holds it better.
            let heading_only = felt_on_plank(session, &tracks[seen.sensor], seen.sensor, plank)
                .and_then(|g| g.try_normalize(1e-9));
            let correction = estimate_correction(
                &tracks[seen.sensor].track,
                &seen.in_sensor,
                &seen.sightings,
                MAX_GAP_FOR_FIT_S,
                aid.pass,
                &CameraAidSettings {
                    heading_only,
                    ..CameraAidSettings::default()
                },
            );
            (seen.sensor, correction)
        })
        .collect();
    let taken = |correction: &Correction| correction.rms_deg() > aid.min_deg;
    // Each taken correction turns its own sensor's track: side by side too.
    let mut by_sensor: Vec<Option<&Correction>> = vec![None; tracks.len()];
    for (sensor, correction) in &estimated {
        by_sensor[*sensor] = taken(correction).then_some(correction);
    }
    tracks
        .par_iter_mut()
        .zip(by_sensor)
        .for_each(|(track, correction)| {
            if let Some(correction) = correction {
                correction.apply_in_place(&mut track.track);
            }
        });
    let mut found = Vec::new();
    let mut applied = false;
    for (sensor, correction) in estimated {
        let track = &tracks[sensor];
        let (rms, take) = (correction.rms_deg(), taken(&correction));
        applied |= take && track.segment != Segment::Torso;
        found.push(DriftCorrection {
            sensor: track.name.clone(),
            segment: track.segment,
            used: correction.used,
            rejected: correction.rejected,
            rms_deg: rms,
            max_deg: correction.max_deg(),
            applied: take,
            min_deg: aid.min_deg,
        });
    }
    (found, applied)
}

/// An observation is used only where the sensor's orientation is sampled
/// densely around the camera frame.
const MAX_GAP_FOR_FIT_S: f64 = 0.05;
