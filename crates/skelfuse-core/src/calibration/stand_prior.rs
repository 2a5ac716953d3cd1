//! The neutral stand as a prior on the reference skeleton (spec:
//! `stand_pose = "neutral"`: upright, arms hanging, knees and elbows nearly
//! straight). The camera's knee and elbow angles in a still stand are off by
//! several degrees (joint centres placed centimetres wrong, knees bent the
//! wrong way near full extension), while people stand with their knees
//! nearly straight and their elbows at the carrying angle. Each stand angle
//! is the precision-weighted mean of what the skeleton shows and what people
//! do, and the distal bone is turned within its plane to that angle.

use nalgebra::{Unit, UnitQuaternion, Vector3};

use crate::angles::flexion_deg;
use crate::skeleton::{HingeJoint, Joint, HINGE_JOINTS};

/// What people do in a neutral stand, and how much to trust each source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StandPrior {
    /// Knee flexion in a relaxed upright stand, degrees, and its spread
    /// between people (slight flexion or hyperextension of a few degrees).
    pub knee_deg: (f64, f64),
    /// Elbow angle between the bone axes with the arms hanging: the carrying
    /// angle, about 10–15° in adults (Zampagni et al. 2008), and its spread.
    pub elbow_deg: (f64, f64),
    /// Spread of the skeleton's own stand angle, degrees.
    pub measured_sd_deg: f64,
}

impl Default for StandPrior {
    fn default() -> Self {
        Self {
            knee_deg: (2.0, 2.0),
            elbow_deg: (11.0, 3.0),
            measured_sd_deg: 4.0,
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
        let (mean, sd) = if joint.knee {
            prior.knee_deg
        } else {
            prior.elbow_deg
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
}
