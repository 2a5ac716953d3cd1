//! The stand as a prior on the reference skeleton (spec: `stand_pose =
//! "neutral"`: upright, arms hanging, knees and elbows nearly straight;
//! `"n-pose"`: knees and elbows held straight on purpose). The camera's knee
//! and elbow angles in a still stand are off by several degrees (joint
//! centres placed centimetres wrong, knees bent the wrong way near full
//! extension), while people stand with their knees nearly straight and
//! their elbows slightly flexed. Each stand angle is the precision-weighted
//! mean of what the skeleton shows and what people do, and the distal bone
//! is turned to that angle.
//!
//! Two angles of the elbow must not be mixed: its flexion about the hinge,
//! and the carrying angle (the forearm's valgus, 5–15° in adults, out of the
//! hinge plane). With a fitted hinge axis the prior is on the flexion
//! alone; without one, on the included angle between the bones, which holds
//! both.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use crate::angles::flexion_deg;
use crate::skeleton::{HingeJoint, Joint, HINGE_JOINTS};

/// What people do in the stand, and how much to trust each source; degrees,
/// as (mean, spread between people).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandPrior {
    /// Knee flexion at the stand (slight flexion or a few degrees of
    /// hyperextension), signed about the hinge.
    pub knee_deg: (f64, f64),
    /// The knee's included angle between the bone axes, where no hinge is
    /// known: unsigned, so a hyperextended knee reads positive too.
    pub knee_included_deg: (f64, f64),
    /// Elbow flexion about its hinge at the stand: the resting tone of the
    /// flexors keeps a hanging elbow a few degrees flexed; not the carrying
    /// angle, which is out of the hinge plane.
    pub elbow_deg: (f64, f64),
    /// The elbow's included angle between the bone axes, where no hinge is
    /// known: flexion and the carrying angle together (about 10–15°,
    /// Zampagni et al. 2008).
    pub elbow_included_deg: (f64, f64),
    /// Spread of the skeleton's own stand angle, degrees.
    pub measured_sd_deg: f64,
}

/// How far the recording's own stand angle (the camera's bones, fitted
/// over the session, on the hinge plane, weighed against the mounting) is
/// from the truth: 3.6–5.0° rms per joint over 24 simulated subjects of
/// the `varied` preset (docs/accuracy.md). The camera's joint centres are
/// biased by 1–4 cm in their segments' frames, which a bone fit cannot tell
/// from the bone's direction (2–9° on a 25 cm forearm), so this is a floor
/// of the recording, not of the fit.
pub const MEASURED_SD_DEG: f64 = 4.5;

impl Default for StandPrior {
    fn default() -> Self {
        Self::neutral()
    }
}

impl StandPrior {
    /// The relaxed stand (`stand_pose = "neutral"`): knees 2° ± 2° (nearly
    /// straight), and the elbows at 11° ± 3° both about the hinge and as
    /// the included angle. The included angle is the carrying angle with a
    /// little flexion (Zampagni et al. 2008). About the hinge, people's
    /// flexion at a relaxed stand is smaller (a few degrees to about 15°;
    /// the simulated populations centre near 8°), but the recording reads
    /// the elbow's stand angle 2–3° less flexed than it is on average
    /// (docs/accuracy.md), and 8° ± 4.5° with the skeleton's measured 4.5°
    /// cost the long simulated walks' and the kick's elbows more than it
    /// gained elsewhere; until that bias is found, the neutral stand keeps
    /// these values, with which its sessions fuse as they did.
    pub fn neutral() -> Self {
        Self {
            knee_deg: (2.0, 2.0),
            knee_included_deg: (2.0, 2.0),
            elbow_deg: (11.0, 3.0),
            elbow_included_deg: (11.0, 3.0),
            measured_sd_deg: 4.0,
        }
    }

    /// Knees and elbows held straight on purpose (`stand_pose = "n-pose"`):
    /// at the extension end range, straight or a few degrees beyond in lax
    /// joints; the included elbow angle is then the carrying angle.
    pub fn n_pose() -> Self {
        Self {
            knee_deg: (-1.5, 2.0),
            knee_included_deg: (2.0, 1.5),
            elbow_deg: (-1.5, 2.0),
            elbow_included_deg: (10.0, 3.0),
            measured_sd_deg: MEASURED_SD_DEG,
        }
    }
}

/// One joint's stand angle before and after the stand prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandAngle {
    /// The joint.
    pub joint: HingeJoint,
    /// As the skeleton showed it, degrees.
    pub measured_deg: f64,
    /// After the prior, degrees.
    pub target_deg: f64,
}

/// The reference skeleton with each knee and elbow set to its posterior
/// stand angle; returns each joint's angle before and after.
///
/// `flexion_axes` gives, per joint in the order right knee, left knee,
/// right elbow, left elbow, the joint's hinge axis in the skeleton's frame
/// where it is known, signed so that flexion turns the distal bone
/// positively about it. With an axis, the distal bone turns about it, and
/// the measured angle is signed (a hyperextended knee reads negative):
/// near full extension the plane of two almost parallel bones is set by
/// their errors, not by the joint. Without one, the bone turns in that plane.
pub fn apply_stand_prior(
    positions: &mut [Vector3<f64>; Joint::COUNT],
    prior: &StandPrior,
    flexion_axes: &[Option<Vector3<f64>>; 4],
) -> Vec<StandAngle> {
    let mut angles = Vec::new();
    for (joint, axis) in HINGE_JOINTS.into_iter().zip(flexion_axes) {
        let (p, d) = (joint.proximal.bone(), joint.distal.bone());
        let upper = positions[p.distal.index()] - positions[p.proximal.index()];
        let lower = positions[d.distal.index()] - positions[d.proximal.index()];
        let hinge = axis.and_then(|a| Unit::try_new(a, 1e-12));
        let measured = match hinge {
            Some(a) => signed_flexion_deg(&upper, &lower, &a),
            None => flexion_deg(upper, lower),
        };
        let (mean, sd) = match (joint.knee, hinge.is_some()) {
            (true, true) => prior.knee_deg,
            (true, false) => prior.knee_included_deg,
            (false, true) => prior.elbow_deg,
            (false, false) => prior.elbow_included_deg,
        };
        let (w_prior, w_measured) = (sd.powi(-2), prior.measured_sd_deg.powi(-2));
        let target = (mean * w_prior + measured * w_measured) / (w_prior + w_measured);
        // Without a hinge, the plane of the two bones keeps the joint's
        // bending direction; a straight limb has none, and is left alone.
        let Some(axis) = hinge.or_else(|| Unit::try_new(upper.cross(&lower), 1e-12)) else {
            continue;
        };
        let turn = UnitQuaternion::from_axis_angle(&axis, (target - measured).to_radians());
        let end = positions[d.proximal.index()] + turn * lower;
        shift_subtree(positions, d.distal, end - positions[d.distal.index()]);
        angles.push(StandAngle {
            joint,
            measured_deg: measured,
            target_deg: target,
        });
    }
    angles
}

/// The angle from `upper` to `lower` about `axis`, in the plane across it,
/// degrees: positive in flexion.
fn signed_flexion_deg(
    upper: &Vector3<f64>,
    lower: &Vector3<f64>,
    axis: &Unit<Vector3<f64>>,
) -> f64 {
    let across = |v: &Vector3<f64>| v - axis.into_inner() * axis.dot(v);
    let (u, l) = (across(upper), across(lower));
    u.cross(&l).dot(axis).atan2(u.dot(&l)).to_degrees()
}

/// Moves a joint (the distal ends of the limbs have no children).
fn shift_subtree(positions: &mut [Vector3<f64>; Joint::COUNT], joint: Joint, by: Vector3<f64>) {
    positions[joint.index()] += by;
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn leg(knee_deg: f64) -> [Vector3<f64>; Joint::COUNT] {
        let mut p = [Vector3::new(0.0, 1.0, 2.5); Joint::COUNT];
        p[Joint::RightHip.index()] = Vector3::new(0.1, 0.0, 2.5);
        p[Joint::RightKnee.index()] = Vector3::new(0.1, -0.45, 2.5);
        let a = knee_deg.to_radians();
        p[Joint::RightFoot.index()] =
            p[Joint::RightKnee.index()] + Vector3::new(0.0, -a.cos(), a.sin()) * 0.42;
        p
    }

    #[test]
    fn the_stand_angle_moves_to_the_weighted_mean_and_the_bone_keeps_its_length() {
        let mut p = leg(10.0);
        let prior = StandPrior::default();
        apply_stand_prior(&mut p, &prior, &[None; 4]);
        let knee = p[Joint::RightKnee.index()];
        let shank = p[Joint::RightFoot.index()] - knee;
        let thigh = knee - p[Joint::RightHip.index()];
        // (2/2² + 10/4²) / (1/2² + 1/4²) = 3.6
        assert_relative_eq!(flexion_deg(thigh, shank), 3.6, epsilon = 1e-9);
        assert_relative_eq!(shank.norm(), 0.42, epsilon = 1e-12);
        // Still bending backwards (+z), in the same plane.
        assert!(shank.z > 0.0 && shank.x.abs() < 1e-12);
    }

    #[test]
    fn with_a_hinge_axis_a_hyperextended_knee_is_bent_forward_about_it() {
        // The skeleton shows the knee 4° the wrong way (−4° about the
        // hinge): the plane of the bones would bend it further back; the
        // axis turns it to (2/2² − 4/4²) / (1/2² + 1/4²) = 0.8° of flexion.
        let mut p = leg(-4.0);
        // Flexion turns the shank from −y toward +z: positive about −x.
        let axis = -Vector3::x();
        apply_stand_prior(
            &mut p,
            &StandPrior::default(),
            &[Some(axis), None, None, None],
        );
        let knee = p[Joint::RightKnee.index()];
        let shank = p[Joint::RightFoot.index()] - knee;
        let thigh = knee - p[Joint::RightHip.index()];
        assert_relative_eq!(flexion_deg(thigh, shank), 0.8, epsilon = 1e-9);
        assert!(shank.z > 0.0, "bent forward now: {shank:?}");
        assert_relative_eq!(shank.norm(), 0.42, epsilon = 1e-12);
    }

    #[test]
    fn with_a_hinge_the_elbow_prior_is_flexion_not_the_carrying_angle() {
        // Right elbow, upper arm down, forearm 6° forward about −x; the
        // n-pose prior (−1.5° ± 2) against the skeleton's 6° (± 4.5) gives
        // (−1.5·4.5² + 6·2²) / (4.5² + 2²) = −0.2629°: a little beyond
        // straight, bent back about the hinge (the carrying angle's 10° is
        // not used with a hinge).
        let mut p = [Vector3::new(0.0, 1.0, 2.5); Joint::COUNT];
        p[Joint::RightShoulder.index()] = Vector3::new(0.2, 1.4, 2.5);
        p[Joint::RightElbow.index()] = Vector3::new(0.2, 1.1, 2.5);
        let a = 6f64.to_radians();
        p[Joint::RightHand.index()] =
            p[Joint::RightElbow.index()] + Vector3::new(0.0, -a.cos(), a.sin()) * 0.26;
        let axis = -Vector3::x();
        apply_stand_prior(
            &mut p,
            &StandPrior::n_pose(),
            &[None, None, Some(axis), None],
        );
        let upper = p[Joint::RightElbow.index()] - p[Joint::RightShoulder.index()];
        let lower = p[Joint::RightHand.index()] - p[Joint::RightElbow.index()];
        assert_relative_eq!(
            flexion_deg(upper, lower),
            (1.5 * 20.25 - 24.0) / 24.25,
            epsilon = 1e-9
        );
        assert!(lower.z < 0.0, "bent back: {lower:?}");
        assert_relative_eq!(lower.norm(), 0.26, epsilon = 1e-12);
    }
}
