//! The lab frame of the exports: the floor under the subject's feet at the
//! stand, vertical up, forward the way the subject faced at the stand. Gait
//! tools expect it (Nexus, Visual3D and Mokka draw their floor at z = 0;
//! OpenSim's ground is y up with x forward), while skelfuse fuses in the
//! camera's frame, whose floor lies wherever the camera stood.
//!
//! - Up: gravity as the sensors felt it over the stand (each sensor's mean
//!   specific force, turned into the camera frame by its fused orientation),
//!   not the camera's y axis, which tilts with the camera.
//! - Origin: the midpoint of the two foot joints at the stand (the fused
//!   skeleton's means over the stand), so the feet at the stand are at
//!   height 0.
//! - Forward: the subject's facing at the stand, from the left-right line of
//!   the hips and shoulders (right to left) crossed with up.
//!
//! Axes, as each format's tools expect: [`LabAxes::ZUp`] (C3D: x forward,
//! y left, z up) and [`LabAxes::YUp`] (OpenSim TRC/MOT/STO and BVH: x
//! forward, y up, z right). Both are right-handed.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use skelfuse_core::skeleton::{Joint, Pose};

/// Which of the lab's axes is up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabAxes {
    /// x forward, y left, z up (C3D, Vicon's convention).
    ZUp,
    /// x forward, y up, z right (OpenSim's ground).
    YUp,
}

/// Where the exports' coordinates are: a rigid map from the camera frame,
/// `p_file = rotation · (p_camera − origin)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExportFrame {
    /// `"lab"` or `"camera"`.
    pub name: &'static str,
    /// Camera → file.
    pub rotation: Rotation3<f64>,
    /// The file's origin in the camera frame, metres.
    pub origin_m: Vector3<f64>,
    /// The index of the file's up axis (0 x, 1 y, 2 z).
    pub up_axis: usize,
}

impl ExportFrame {
    /// The camera frame as it is (y up).
    pub fn camera() -> Self {
        ExportFrame {
            name: "camera",
            rotation: Rotation3::identity(),
            origin_m: Vector3::zeros(),
            up_axis: 1,
        }
    }

    /// A point (metres, camera frame) in this frame, metres.
    pub fn point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * (p - self.origin_m)
    }

    /// A pose (metres, camera frame) in this frame.
    pub fn pose(&self, pose: &Pose) -> Pose {
        Pose {
            joints: pose.joints.map(|j| j.map(|p| self.point(&p))),
        }
    }

    /// An orientation `sensor → camera` as `sensor → this frame`.
    pub fn orientation(&self, q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        UnitQuaternion::from_rotation_matrix(&self.rotation) * q
    }

    /// The frame in words and numbers, for file headers and the report:
    /// `p_file = R·(p_camera − o)`, R's rows, o in metres. No `=` and no
    /// tab: OpenSim splits its header lines at them.
    pub fn describe(&self) -> String {
        let m = self.rotation.matrix();
        let row = |i: usize| format!("[{:.6} {:.6} {:.6}]", m[(i, 0)], m[(i, 1)], m[(i, 2)]);
        format!(
            "{} frame, p_file from R*(p_camera - o): R rows {} {} {}, o [{:.6} {:.6} {:.6}] m",
            self.name,
            row(0),
            row(1),
            row(2),
            self.origin_m.x,
            self.origin_m.y,
            self.origin_m.z
        )
    }
}

/// Why no lab frame can be built.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LabFrameError {
    /// The gravity given is (near) zero: no sensor gave a usable specific force within the stand (start, end: s, session clock).
    #[error("lab frame: no sensor gives gravity over the stand {0:.3}..{1:.3} s")]
    NoGravity(f64, f64),
    /// The fused skeleton never has the named joint within the stand (start, end: s, session clock).
    #[error("lab frame: the fused skeleton has no {0} over the stand {1:.3}..{2:.3} s")]
    NoJoint(&'static str, f64, f64),
    /// The hips and shoulders at the stand lie along the vertical, so the subject's facing is undefined.
    #[error("lab frame: the hips and shoulders at the stand lie along the vertical")]
    NoFacing,
}

/// The lab frame as the stand shows it (camera-frame measurements).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabFrame {
    /// Unit up, camera frame.
    pub up: Vector3<f64>,
    /// Unit forward (horizontal), camera frame.
    pub forward: Vector3<f64>,
    /// The floor point under the feet, camera frame, metres.
    pub origin_m: Vector3<f64>,
    /// The stand the frame was taken from, session clock.
    pub stand_s: (f64, f64),
}

impl LabFrame {
    /// From gravity in the camera frame (any length, pointing up) and the
    /// fused skeleton over the stand.
    pub fn from_stand(
        gravity_up: Vector3<f64>,
        time_s: &[f64],
        poses: &[Pose],
        stand_s: (f64, f64),
    ) -> Result<Self, LabFrameError> {
        let up = gravity_up
            .try_normalize(1e-9)
            .ok_or(LabFrameError::NoGravity(stand_s.0, stand_s.1))?;
        let mean = |joint: Joint| {
            let known: Vec<Vector3<f64>> = time_s
                .iter()
                .zip(poses)
                .filter(|(t, _)| **t >= stand_s.0 && **t <= stand_s.1)
                .filter_map(|(_, p)| p.position(joint))
                .filter(|p| p.iter().all(|c| c.is_finite()))
                .collect();
            match known.len() {
                0 => Err(LabFrameError::NoJoint(joint.as_str(), stand_s.0, stand_s.1)),
                n => Ok(known.iter().sum::<Vector3<f64>>() / n as f64),
            }
        };
        let feet = 0.5 * (mean(Joint::RightFoot)? + mean(Joint::LeftFoot)?);
        let leftward = (mean(Joint::LeftHip)? - mean(Joint::RightHip)?)
            + (mean(Joint::LeftShoulder)? - mean(Joint::RightShoulder)?);
        let left = (leftward - up * up.dot(&leftward))
            .try_normalize(1e-6)
            .ok_or(LabFrameError::NoFacing)?;
        Ok(LabFrame {
            up,
            forward: left.cross(&up),
            origin_m: feet,
            stand_s,
        })
    }

    /// The frame with `axes` as the file's.
    pub fn export_frame(&self, axes: LabAxes) -> ExportFrame {
        let left = self.up.cross(&self.forward);
        let (rows, up_axis) = match axes {
            LabAxes::ZUp => ([self.forward, left, self.up], 2),
            LabAxes::YUp => ([self.forward, self.up, -left], 1),
        };
        let m = Matrix3::from_rows(&rows.map(|r| r.transpose()));
        ExportFrame {
            name: "lab",
            rotation: Rotation3::from_matrix_unchecked(m),
            origin_m: self.origin_m,
            up_axis,
        }
    }

    /// The angle between up and the camera's y axis, degrees: the camera's
    /// tilt (and the stand's lean) that the lab frame takes out.
    pub fn camera_tilt_deg(&self) -> f64 {
        self.up.angle(&Vector3::y()).to_degrees()
    }
}

/// Gravity in the camera frame over `stand_s`: the sum over sensors of
/// their specific force turned by their orientation (sensor → camera) at
/// an output instant within a step of each sample (the lookup's choice). `sensors` yields, per sensor, its sample
/// times (session clock), specific forces and the orientation lookup.
pub fn stand_gravity<'a>(
    sensors: impl IntoIterator<Item = SensorAtStand<'a>>,
    stand_s: (f64, f64),
) -> Vector3<f64> {
    let mut sum = Vector3::zeros();
    for s in sensors {
        for (t, acc) in s.time_s.iter().zip(s.acc) {
            if *t < stand_s.0 || *t > stand_s.1 || !acc.iter().all(|c| c.is_finite()) {
                continue;
            }
            if let Some(q) = (s.orientation_at)(*t) {
                sum += q * acc;
            }
        }
    }
    sum
}

/// One sensor for [`stand_gravity`].
pub struct SensorAtStand<'a> {
    /// The sensor's sample times, s, session clock.
    pub time_s: &'a [f64],
    /// Its specific force per sample, m/s², sensor frame, parallel to `time_s`.
    pub acc: Vec<Vector3<f64>>,
    /// Sensor → camera at a session time, `None` where unknown.
    pub orientation_at: Box<dyn Fn(f64) -> Option<UnitQuaternion<f64>> + 'a>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// A subject facing the camera (−z), camera tilted 10° about x: up is
    /// the camera's y turned by the tilt.
    fn standing(tilt: f64) -> (Vector3<f64>, Vec<f64>, Vec<Pose>) {
        let tilt = Rotation3::from_axis_angle(&Vector3::x_axis(), tilt);
        let at = |x: f64, y: f64| tilt * Vector3::new(x, y, 2.5);
        let mut joints = [Some(at(0.0, 0.0)); Joint::COUNT];
        joints[Joint::RightFoot.index()] = Some(at(0.1, -0.8));
        joints[Joint::LeftFoot.index()] = Some(at(-0.1, -0.8));
        // The subject's right is the camera's +x.
        joints[Joint::RightHip.index()] = Some(at(0.1, 0.0));
        joints[Joint::LeftHip.index()] = Some(at(-0.1, 0.0));
        joints[Joint::RightShoulder.index()] = Some(at(0.2, 0.5));
        joints[Joint::LeftShoulder.index()] = Some(at(-0.2, 0.5));
        let pose = Pose { joints };
        (tilt * Vector3::y() * 9.81, vec![0.0, 1.0], vec![pose, pose])
    }

    #[test]
    fn the_feet_are_at_the_origin_and_the_subject_faces_x() {
        let (g, t, poses) = standing(0.17);
        let lab = LabFrame::from_stand(g, &t, &poses, (0.0, 1.0)).unwrap();
        assert_relative_eq!(lab.camera_tilt_deg(), 0.17f64.to_degrees(), epsilon = 1e-9);
        for axes in [LabAxes::ZUp, LabAxes::YUp] {
            let f = lab.export_frame(axes);
            assert_relative_eq!(f.rotation.matrix().determinant(), 1.0, epsilon = 1e-12);
            for foot in [Joint::RightFoot, Joint::LeftFoot] {
                let p = f.point(&poses[0].position(foot).unwrap());
                assert_relative_eq!(p[f.up_axis], 0.0, epsilon = 1e-12);
            }
            let head = f.point(&poses[0].position(Joint::Head).unwrap());
            assert_relative_eq!(head[f.up_axis], 0.8, epsilon = 1e-12);
            // Facing the camera: forward is toward it (−z camera).
            let towards_camera =
                f.rotation * (Rotation3::from_axis_angle(&Vector3::x_axis(), 0.17) * -Vector3::z());
            assert_relative_eq!(towards_camera.x, 1.0, epsilon = 1e-12);
            let right = f.point(&poses[0].position(Joint::RightHip).unwrap());
            match axes {
                LabAxes::ZUp => assert!(right.y < 0.0, "left is +y: {right}"),
                LabAxes::YUp => assert!(right.z > 0.0, "right is +z: {right}"),
            }
        }
    }

    #[test]
    fn a_missing_foot_or_gravity_is_an_error() {
        let (g, t, mut poses) = standing(0.0);
        assert!(LabFrame::from_stand(Vector3::zeros(), &t, &poses, (0.0, 1.0)).is_err());
        for p in &mut poses {
            p.set(Joint::LeftFoot, None);
        }
        assert_eq!(
            LabFrame::from_stand(g, &t, &poses, (0.0, 1.0)),
            Err(LabFrameError::NoJoint("left_foot", 0.0, 1.0))
        );
    }
}
