//! The plank frame of paper section 2.3. While all sensors lie still on one
//! rigid plank they share one orientation, the plank frame P, whatever each
//! filter believes. Filter i reports `q_i`: sensor → its own earth frame E_i
//! (z up, heading its own). At the plank, sensor = P, so `q_i(plank)` is
//! P → E_i, and with the known `plank_to_kinect` (P → camera) every filter's
//! earth frame is tied to the camera:
//!
//! `E_i → camera = plank_to_kinect ⊗ q_i(plank)*`,
//! `sensor_i(t) → camera = plank_to_kinect ⊗ q_i(plank)* ⊗ q_i(t)`.

use nalgebra::{Quaternion, UnitQuaternion};

/// The rotation that carries filter i's earth frame into the camera frame.
pub fn earth_to_camera(
    plank_to_kinect: UnitQuaternion<f64>,
    at_plank: UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    plank_to_kinect * at_plank.inverse()
}

/// The mean of rotations that lie close together (a still sensor's
/// estimates over an interval): the normalised sum after putting every
/// quaternion in the hemisphere of the first. For spreads of a few degrees
/// this equals the eigenvector mean of Markley et al. (2007) to second order.
/// `None` for no rotations.
pub fn mean_rotation(rotations: &[UnitQuaternion<f64>]) -> Option<UnitQuaternion<f64>> {
    let first = rotations.first()?.into_inner();
    let sum = rotations
        .iter()
        .fold(Quaternion::new(0.0, 0.0, 0.0, 0.0), |acc, q| {
            let q = q.into_inner();
            if q.dot(&first) < 0.0 {
                acc - q
            } else {
                acc + q
            }
        });
    (sum.norm() > 0.0).then(|| UnitQuaternion::new_normalize(sum))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn filters_with_different_headings_agree_in_the_camera_frame() {
        // Two sensors on the plank: each filter started with its own heading.
        let plank_to_kinect = UnitQuaternion::from_euler_angles(-1.2, 0.3, 0.8);
        let heading_a = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4);
        let heading_b = UnitQuaternion::from_euler_angles(0.0, 0.0, -2.1);
        let plank_in_earth = UnitQuaternion::from_euler_angles(0.05, -0.02, 0.0);
        let (at_plank_a, at_plank_b) = (heading_a * plank_in_earth, heading_b * plank_in_earth);
        // Later both sensors turn by the same rotation in the world.
        let turn = UnitQuaternion::from_euler_angles(0.7, 0.1, -0.3);
        let now_a = heading_a * turn * plank_in_earth;
        let now_b = heading_b * turn * plank_in_earth;
        let cam_a = earth_to_camera(plank_to_kinect, at_plank_a) * now_a;
        let cam_b = earth_to_camera(plank_to_kinect, at_plank_b) * now_b;
        assert!(cam_a.angle_to(&cam_b) < 1e-12);
        // At the plank itself, the sensor frame is the plank frame.
        let at_plank_cam = earth_to_camera(plank_to_kinect, at_plank_a) * at_plank_a;
        assert!(at_plank_cam.angle_to(&plank_to_kinect) < 1e-12);
    }

    #[test]
    fn mean_of_close_rotations_ignores_the_sign_of_each_quaternion() {
        let centre = UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        let spread: Vec<_> = [-0.01, 0.0, 0.01]
            .iter()
            .map(|d| centre * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *d))
            .collect();
        let mut flipped = spread.clone();
        flipped[1] = UnitQuaternion::new_unchecked(-flipped[1].into_inner());
        let mean = mean_rotation(&flipped).unwrap();
        assert!(mean.angle_to(&centre) < 1e-12);
        assert!(mean_rotation(&[]).is_none());
    }
}
