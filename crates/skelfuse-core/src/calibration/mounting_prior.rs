//! The protocol's mounting as a prior on an arm bone's direction in its
//! sensor's frame (spec: sensor x along the bone toward the distal joint).
//!
//! Why: the camera's fit of a bone ([`super::bones`]) cannot see a joint
//! centre the tracker places a few centimetres off *in the segment's own
//! frame* (the Kinect's hand and elbow sit where its body model puts them,
//! the same way in every pose): that error turns the observed bone as the
//! limb turns, so no number of frames averages it away. On a 0.19 m forearm,
//! 2 cm of it across the bone is 6°, read straight as elbow flexion. The
//! person who strapped the sensor on aligned its x axis with the bone by eye,
//! to a few degrees. Each source has an error of a few degrees, independent
//! of the other, so their precision-weighted mean is closer than either.
//!
//! Only the direction within the plane across the joint's hinge axis is
//! weighed (out of that plane the hinge fit already holds the bone, to a
//! fraction of a degree). Without a hinge axis, the whole angle from x is.
//!
//! Measured (simulated sessions of CMU 131_01 and 11_01, seeds 1-6, and the
//! two shared sessions): elbow flexion RMSE, mean of the 14 sessions, right
//! 6.2° → 2.5°, left 4.6° → 3.0°; worst 16.3° → 7.7°. The knees got worse
//! (right 1.0° → 1.1–1.3°): their long bones give the camera a small angle
//! error, and the neutral stand's straight knee already sets their relative
//! angle about the hinge, so the prior is for the arms.

use nalgebra::{Unit, UnitQuaternion, Vector3};

/// How far each source is trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountingPrior {
    /// Spread of a hand-strapped sensor's x axis about the bone, within the
    /// hinge plane, degrees (a misalignment of several degrees about a
    /// random axis; 3°, 4° and 5° gave within 0.5° of each other, measured).
    pub mounting_sd_deg: f64,
    /// Spread of the camera's error on one joint centre across the bone,
    /// metres, per direction (the Kinect places joint centres 1-4 cm off).
    /// The bone's error is the difference of its two joints' errors.
    pub camera_joint_sd_m: f64,
    /// A camera fit further than this many combined spreads from x says the
    /// sensor was not mounted as the protocol asks: the prior is not used.
    pub max_disagreement_sd: f64,
}

impl Default for MountingPrior {
    fn default() -> Self {
        Self {
            mounting_sd_deg: 4.0,
            camera_joint_sd_m: 0.016,
            max_disagreement_sd: 3.0,
        }
    }
}

/// What the prior did to one bone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MountingPosterior {
    /// The bone's unit direction in the sensor frame after the prior.
    pub direction: Vector3<f64>,
    /// The camera fit's angle from the nominal mounting, degrees.
    pub camera_from_nominal_deg: f64,
    /// The camera fit's spread for this bone length, degrees.
    pub camera_sd_deg: f64,
    /// The prior's weight, 0 (camera only) to 1 (mounting only).
    pub prior_weight: f64,
    /// Whether the prior was used (the two sources agree).
    pub used: bool,
}

impl MountingPrior {
    /// The camera's angular spread on a bone of this length, degrees.
    pub fn camera_sd_deg(&self, length_m: f64) -> f64 {
        (self.camera_joint_sd_m * std::f64::consts::SQRT_2)
            .atan2(length_m)
            .to_degrees()
    }

    /// The fitted bone `camera_direction` (unit, sensor frame; on the hinge
    /// plane when `hinge_axis` is given) turned toward the sensor's x axis by
    /// the prior's weight.
    pub fn apply(
        &self,
        camera_direction: &Vector3<f64>,
        hinge_axis: Option<&Vector3<f64>>,
        length_m: f64,
    ) -> MountingPosterior {
        let camera_sd_deg = self.camera_sd_deg(length_m);
        let (m2, c2) = (self.mounting_sd_deg.powi(2), camera_sd_deg.powi(2));
        let prior_weight = c2 / (m2 + c2);
        let (nominal, turn_axis, angle) = match hinge_axis.and_then(|a| Unit::try_new(*a, 1e-12)) {
            Some(axis) => {
                let across = Vector3::x() - axis.into_inner() * axis.dot(&Vector3::x());
                let nominal = across.try_normalize(1e-9).unwrap_or_else(Vector3::x);
                let angle = nominal
                    .cross(camera_direction)
                    .dot(&axis)
                    .atan2(nominal.dot(camera_direction));
                (nominal, Some(axis), angle)
            }
            None => (
                Vector3::x(),
                Unit::try_new(Vector3::x().cross(camera_direction), 1e-12),
                Vector3::x().angle(camera_direction),
            ),
        };
        let camera_from_nominal_deg = angle.to_degrees();
        let used = camera_from_nominal_deg.abs() <= self.max_disagreement_sd * (m2 + c2).sqrt();
        let direction = match (used, turn_axis) {
            (true, Some(axis)) => {
                UnitQuaternion::from_axis_angle(&axis, (1.0 - prior_weight) * angle) * nominal
            }
            (true, None) => nominal,
            (false, _) => *camera_direction,
        };
        MountingPosterior {
            direction,
            camera_from_nominal_deg,
            camera_sd_deg,
            prior_weight,
            used,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn prior() -> MountingPrior {
        MountingPrior::default()
    }

    #[test]
    fn the_camera_spread_follows_the_bone_length() {
        // atan(0.016 * sqrt 2 / 0.19) = 6.791°; about half on a bone twice
        // as long.
        assert_relative_eq!(prior().camera_sd_deg(0.19), 6.7915, epsilon = 1e-4);
        assert_relative_eq!(prior().camera_sd_deg(0.38), 3.4077, epsilon = 1e-4);
    }

    #[test]
    fn on_the_hinge_plane_the_angle_shrinks_by_the_weights() {
        // Hinge axis z: the bone 10° from x about z; a 0.2 m bone.
        let p = prior();
        let sc = p.camera_sd_deg(0.2);
        let w = sc * sc / (sc * sc + 16.0);
        let bone =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 10f64.to_radians()) * Vector3::x();
        let post = p.apply(&bone, Some(&Vector3::z()), 0.2);
        assert!(post.used);
        assert_relative_eq!(post.prior_weight, w, epsilon = 1e-12);
        assert_relative_eq!(post.camera_from_nominal_deg, 10.0, epsilon = 1e-9);
        let turned = post.direction.y.atan2(post.direction.x).to_degrees();
        assert_relative_eq!(turned, 10.0 * (1.0 - w), epsilon = 1e-9);
        // Still a unit vector on the hinge plane.
        assert_relative_eq!(post.direction.norm(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(post.direction.z, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn a_tilted_hinge_axis_measures_from_x_projected_onto_its_plane() {
        // Axis 30° from z toward y: x is on its plane already; a bone on the
        // plane 8° from x about that axis comes back to 8° * (1 - w) from x.
        let axis = Vector3::new(0.0, -(30f64.to_radians().sin()), 30f64.to_radians().cos());
        let turn = UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), -8f64.to_radians());
        let bone = turn * Vector3::x();
        let p = prior();
        let post = p.apply(&bone, Some(&axis), 0.25);
        assert_relative_eq!(post.camera_from_nominal_deg, -8.0, epsilon = 1e-9);
        assert_relative_eq!(
            post.direction.angle(&Vector3::x()).to_degrees(),
            8.0 * (1.0 - post.prior_weight),
            epsilon = 1e-9
        );
        assert_relative_eq!(post.direction.dot(&axis), 0.0, epsilon = 1e-12);
    }

    #[test]
    fn without_a_hinge_the_whole_angle_from_x_shrinks() {
        let bone = Vector3::new(1.0, 0.1, -0.1).normalize();
        let p = prior();
        let post = p.apply(&bone, None, 0.24);
        let before = bone.angle(&Vector3::x());
        assert_relative_eq!(
            post.direction.angle(&Vector3::x()),
            before * (1.0 - post.prior_weight),
            epsilon = 1e-12
        );
        // Turned toward x in the plane of x and the bone.
        assert_relative_eq!(
            post.direction.angle(&bone),
            before * post.prior_weight,
            epsilon = 1e-12
        );
    }

    #[test]
    fn a_sensor_mounted_otherwise_keeps_the_camera_fit() {
        // 3 combined spreads on a 0.19 m forearm: 3 * sqrt(4² + 6.79²) =
        // 23.6°; a sensor 30° off its bone is beyond it, 20° within.
        let bone =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 30f64.to_radians()) * Vector3::x();
        let post = prior().apply(&bone, Some(&Vector3::z()), 0.19);
        assert!(!post.used);
        assert_eq!(post.direction, bone);
        let bone =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 20f64.to_radians()) * Vector3::x();
        assert!(prior().apply(&bone, Some(&Vector3::z()), 0.19).used);
    }

    #[test]
    fn a_bone_along_x_stays() {
        let post = prior().apply(&Vector3::x(), None, 0.2);
        assert!(post.used);
        assert_relative_eq!(post.direction, Vector3::x(), epsilon = 1e-12);
    }
}
