//! Equation 7 of the paper, `q_joint = q_proximal* ⊗ q_distal`, and its
//! decomposition into three anatomical angles by joint coordinate systems
//! (JCS): Grood & Suntay (1983, J Biomech Eng 105:136) for the knee and the
//! ISB recommendation (Wu et al. 2005, J Biomech 38:981, section 3.4.1) for
//! the elbow.
//!
//! # Conventions
//!
//! **Quaternions.** A segment orientation `q` rotates vectors written in the
//! segment frame into the global (camera or earth) frame,
//! `v_global = q ⊗ v_segment ⊗ q*`, the convention of
//! [`crate::orientation`]. Then `q_joint = q_proximal⁻¹ ⊗ q_distal` rotates
//! distal-frame vectors into the proximal frame: its rotation matrix has
//! the distal axes, written in proximal coordinates, as columns. It does not
//! depend on the global frame (a common rotation of both segments cancels),
//! which is why the paper can compare it across systems.
//!
//! **Segment frames.** Those of the spec's sensor mounting: x along the
//! bone toward the distal joint, z medial (toward the body's midline), y =
//! z × x. Standing with the limbs hanging, y therefore points *backwards*
//! on the right limbs and *forwards* on the left ones: z mirrors from side
//! to side, and a right-handed frame can only follow by turning y round.
//!
//! **The JCS.** Both references use the same construction: a flexion axis
//! fixed in the proximal segment (its medio-lateral z axis, G&S's e1), a
//! long-axis rotation about an axis fixed in the distal segment (its x
//! axis, e3), and a floating axis perpendicular to both (e2 = e1 × e3,
//! normalised) for the ab/adduction. Grood & Suntay show that this equals
//! the Cardan sequence z, y', x'' of the joint rotation,
//! `R_joint = Rz(α) · Ry(β) · Rx(γ)`, which is how it is computed here.
//!
//! **Signs.** α, β and γ are turned into anatomical angles with the same
//! meaning on both sides:
//!
//! | joint, side | flexion | abduction | rotation |
//! |-------------|---------|-----------|----------|
//! | knee, right | +α      | +β        | −γ       |
//! | knee, left  | −α      | +β        | +γ       |
//! | elbow, right| −α      | +β        | −γ       |
//! | elbow, left | +α      | +β        | +γ       |
//!
//! Why: +α about z turns the distal x toward +y, which is backwards on the
//! right and forwards on the left; the knee flexes backwards (the shank goes
//! behind the thigh), the elbow forwards (the hand comes in front). The
//! distal x axis has the component −sin β along the proximal z (medial) on
//! both sides, so +β moves the distal end laterally: abduction, i.e. knee
//! valgus, and for the elbow the carrying angle measured as valgus (a normal
//! arm's carrying angle comes out positive). +γ about x turns y toward z:
//! on the right that takes the back of the limb medially, so its front
//! turns laterally (external rotation, supination); on the left it takes
//! the front medially (internal rotation, pronation). Hence `rotation_deg`
//! is internal rotation of the tibia (knee) or pronation (elbow), positive.
//!
//! Mirroring a right-side motion through the sagittal plane and writing it
//! in the left frames gives `S R S` with `S = diag(1, −1, 1)`, which flips α
//! and γ and keeps β: the table makes a motion and its mirror image read
//! the same angles (a test checks it).
//!
//! **Zeros.** All three angles are zero when the two segment frames are
//! aligned, which the sensor mounting makes the straight limb (and, for
//! the forearm, the pronation-supination at which the strapping was
//! calibrated; ISB's zero is the supinated, palm-forward forearm). With
//! abduction and rotation zero, the flexion equals the bone-vector flexion
//! of [`super::flexion`] for flexions in [0°, 180°).
//!
//! **Ranges and the singularity.** Flexion and rotation in (−180°, 180°],
//! abduction in [−90°, 90°]. At abduction ±90° (the flexion axis along the
//! distal bone, which no knee or elbow reaches) flexion and rotation are
//! not separable; the decomposition still returns angles that recompose to
//! the rotation.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::skeleton::Side;

/// The three angles of a joint coordinate system, in degrees, with the
/// anatomical signs of the [module table](self): flexion, abduction
/// (valgus) and internal rotation / pronation positive on both sides.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct JointAngles3 {
    /// About the proximal segment's medio-lateral axis; + flexion.
    pub flexion_deg: f64,
    /// About the floating axis; + abduction (valgus), − adduction (varus).
    /// For the elbow, the carrying angle.
    pub abduction_deg: f64,
    /// About the distal segment's long axis; + internal rotation (knee) or
    /// pronation (elbow).
    pub rotation_deg: f64,
}

impl JointAngles3 {
    /// The three angles, degrees, with the signs of the fields.
    pub const fn new(flexion_deg: f64, abduction_deg: f64, rotation_deg: f64) -> Self {
        JointAngles3 {
            flexion_deg,
            abduction_deg,
            rotation_deg,
        }
    }
}

/// The joints this module has a JCS for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointKind {
    /// Thigh → shank, Grood & Suntay (1983).
    Knee,
    /// Upper arm → forearm, ISB (Wu et al. 2005).
    Elbow,
}

/// Equation 7 of the paper: `q_joint = q_proximal* ⊗ q_distal`, the
/// orientation of the distal segment relative to the proximal one (it maps
/// distal-frame vectors into the proximal frame). The inverse of a unit
/// quaternion is its conjugate.
pub fn joint_rotation(
    q_proximal: &UnitQuaternion<f64>,
    q_distal: &UnitQuaternion<f64>,
) -> UnitQuaternion<f64> {
    q_proximal.inverse() * q_distal
}

/// The factors that turn (α, γ) into (flexion, rotation); β needs none.
/// See the module table for why.
const fn signs(kind: JointKind, side: Side) -> (f64, f64) {
    match (kind, side) {
        (JointKind::Knee, Side::Right) => (1.0, -1.0),
        (JointKind::Knee, Side::Left) => (-1.0, 1.0),
        (JointKind::Elbow, Side::Right) => (-1.0, -1.0),
        (JointKind::Elbow, Side::Left) => (1.0, 1.0),
    }
}

/// The Cardan angles (α, β, γ) in radians of `R = Rz(α) Ry(β) Rx(γ)`.
///
/// β comes from `atan2` of the sine against the cosine (not `asin`) so that
/// it stays accurate near ±90°. γ is taken from what is left once Rz(α) is
/// undone, `Rz(α)ᵀ R = Ry(β) Rx(γ)`, whose middle row is `[0, cos γ,
/// −sin γ]` whatever β: near the singularity, where α itself is poorly
/// determined, γ absorbs the error in α and the pair still recomposes to R.
fn cardan_zyx(q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    let alpha = m[(1, 0)].atan2(m[(0, 0)]);
    let beta = (-m[(2, 0)]).atan2(m[(0, 0)].hypot(m[(1, 0)]));
    let (sa, ca) = alpha.sin_cos();
    let gamma = (sa * m[(0, 2)] - ca * m[(1, 2)]).atan2(ca * m[(1, 1)] - sa * m[(0, 1)]);
    (alpha, beta, gamma)
}

/// Decomposes a joint rotation (equation 7, [`joint_rotation`]) into the
/// JCS angles of `kind` on `side`: the z, y', x'' Cardan sequence that
/// Grood & Suntay (1983, J Biomech Eng 105:136) show equal to their joint
/// coordinate system, with the ISB elbow (Wu et al. 2005, J Biomech 38:981)
/// built the same way, and the anatomical signs of the module table.
pub fn decompose(q_joint: &UnitQuaternion<f64>, kind: JointKind, side: Side) -> JointAngles3 {
    let (sf, sr) = signs(kind, side);
    let (alpha, beta, gamma) = cardan_zyx(q_joint);
    JointAngles3 {
        flexion_deg: sf * alpha.to_degrees(),
        abduction_deg: beta.to_degrees(),
        rotation_deg: sr * gamma.to_degrees(),
    }
}

/// The joint rotation (distal frame → proximal frame) with the given JCS
/// angles: the inverse of [`decompose`], `Rz(α) Ry(β) Rx(γ)`. A distal
/// orientation is then `q_proximal ⊗ compose(..)`; used to build motions.
pub fn compose(angles: &JointAngles3, kind: JointKind, side: Side) -> UnitQuaternion<f64> {
    let (sf, sr) = signs(kind, side);
    let rz =
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), sf * angles.flexion_deg.to_radians());
    let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), angles.abduction_deg.to_radians());
    let rx =
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), sr * angles.rotation_deg.to_radians());
    rz * ry * rx
}

/// Knee angles by the joint coordinate system of Grood & Suntay (1983, J
/// Biomech Eng 105:136): flexion-extension about the thigh's medio-lateral
/// axis, ab/adduction about the floating axis, internal/external rotation
/// about the shank's long axis. `q_thigh`, `q_shank`: segment → global.
pub fn knee_grood_suntay(
    q_thigh: &UnitQuaternion<f64>,
    q_shank: &UnitQuaternion<f64>,
    side: Side,
) -> JointAngles3 {
    decompose(&joint_rotation(q_thigh, q_shank), JointKind::Knee, side)
}

/// Elbow angles by the ISB recommendation (Wu et al. 2005, J Biomech
/// 38:981, section 3.4.1): flexion about the humerus' medio-lateral axis,
/// the carrying angle about the floating axis, pronation-supination about
/// the forearm's long axis. `q_upper`, `q_fore`: segment → global.
pub fn elbow_isb(
    q_upper: &UnitQuaternion<f64>,
    q_fore: &UnitQuaternion<f64>,
    side: Side,
) -> JointAngles3 {
    decompose(&joint_rotation(q_upper, q_fore), JointKind::Elbow, side)
}

/// The knee rotation (shank frame → thigh frame) with the given Grood &
/// Suntay angles: `q_shank = q_thigh ⊗ knee_rotation(..)`.
pub fn knee_rotation(angles: &JointAngles3, side: Side) -> UnitQuaternion<f64> {
    compose(angles, JointKind::Knee, side)
}

/// The elbow rotation (forearm frame → upper-arm frame) with the given ISB
/// angles: `q_fore = q_upper ⊗ elbow_rotation(..)`.
pub fn elbow_rotation(angles: &JointAngles3, side: Side) -> UnitQuaternion<f64> {
    compose(angles, JointKind::Elbow, side)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::angles::flexion::{axis_flexion_deg, flexion_deg};
    use approx::assert_relative_eq;
    use nalgebra::{Matrix3, Rotation3, Unit};
    use proptest::prelude::*;

    const KINDS: [JointKind; 2] = [JointKind::Knee, JointKind::Elbow];
    const TOL: f64 = 1e-9;

    fn rot(axis: Vector3<f64>, deg: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), deg.to_radians())
    }

    /// The angle of the rotation between two orientations, radians, from
    /// atan2 rather than nalgebra's `acos` so that tiny differences are not
    /// blown up to ~1e-8.
    fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
        let d = a.inverse() * b;
        2.0 * d.imag().norm().atan2(d.scalar().abs())
    }

    /// A segment orientation from its x and z axes in camera coordinates,
    /// y = z × x as the mounting convention says.
    fn frame(x: Vector3<f64>, z: Vector3<f64>) -> UnitQuaternion<f64> {
        let m = Matrix3::from_columns(&[x, z.cross(&x), z]);
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
    }

    /// A limb hanging straight down, subject facing the camera: camera x is
    /// the subject's right, y up, z toward the subject's back.
    fn hanging(side: Side) -> UnitQuaternion<f64> {
        let medial = match side {
            Side::Right => -Vector3::x(),
            Side::Left => Vector3::x(),
        };
        frame(-Vector3::y(), medial)
    }

    /// Camera-frame directions of the subject's lateral side and back.
    fn lateral(side: Side) -> Vector3<f64> {
        match side {
            Side::Right => Vector3::x(),
            Side::Left => -Vector3::x(),
        }
    }
    const BACK: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

    fn assert_angles(got: JointAngles3, want: JointAngles3) {
        let ok = (got.flexion_deg - want.flexion_deg).abs() < TOL
            && (got.abduction_deg - want.abduction_deg).abs() < TOL
            && (got.rotation_deg - want.rotation_deg).abs() < TOL;
        assert!(ok, "got {got:?}, want {want:?}");
    }

    fn angles_of(
        kind: JointKind,
        q_p: &UnitQuaternion<f64>,
        q_d: &UnitQuaternion<f64>,
        side: Side,
    ) -> JointAngles3 {
        match kind {
            JointKind::Knee => knee_grood_suntay(q_p, q_d, side),
            JointKind::Elbow => elbow_isb(q_p, q_d, side),
        }
    }

    #[test]
    fn the_frames_mirror_as_documented() {
        // y = z × x points backwards on the right, forwards on the left.
        assert_relative_eq!(hanging(Side::Right) * Vector3::y(), BACK, epsilon = 1e-15);
        assert_relative_eq!(hanging(Side::Left) * Vector3::y(), -BACK, epsilon = 1e-15);
    }

    #[test]
    fn equation_7_is_relative_and_frame_free() {
        let q_p = rot(Vector3::new(1.0, 2.0, -0.5), 40.0);
        let q_d = rot(Vector3::new(-0.3, 1.0, 0.2), 75.0);
        let q = joint_rotation(&q_p, &q_d);
        // It maps distal-frame vectors to proximal-frame ones.
        let v = Vector3::new(0.2, -0.7, 1.1);
        assert_relative_eq!(q_p * (q * v), q_d * v, epsilon = 1e-14);
        let g = rot(Vector3::new(0.0, 1.0, 1.0), -130.0);
        assert!(angle_between(&joint_rotation(&(g * q_p), &(g * q_d)), &q) < 1e-14);
        assert!(joint_rotation(&q_p, &q_p).imag().norm() < 1e-15);
    }

    #[test]
    fn aligned_segments_read_zero() {
        for kind in KINDS {
            for side in Side::ALL {
                let q = hanging(side);
                assert_angles(angles_of(kind, &q, &q, side), JointAngles3::default());
            }
        }
    }

    /// The anatomical signs, from motions described in the camera frame.
    #[test]
    fn knee_flexion_is_the_shank_swinging_backwards_on_both_sides() {
        for side in Side::ALL {
            let thigh = hanging(side);
            for deg in [10.0, 60.0, 90.0, 135.0] {
                // Rotation about −x_camera takes −y (down) toward +z (back).
                let shank = rot(-Vector3::x(), deg) * thigh;
                assert!((shank * Vector3::x()).z > 0.0);
                let a = knee_grood_suntay(&thigh, &shank, side);
                assert_angles(a, JointAngles3::new(deg, 0.0, 0.0));
            }
            let hyper = rot(Vector3::x(), 5.0) * thigh;
            assert_angles(
                knee_grood_suntay(&thigh, &hyper, side),
                JointAngles3::new(-5.0, 0.0, 0.0),
            );
        }
    }

    #[test]
    fn elbow_flexion_is_the_hand_coming_forwards_on_both_sides() {
        for side in Side::ALL {
            let upper = hanging(side);
            for deg in [10.0, 60.0, 90.0, 145.0] {
                let fore = rot(Vector3::x(), deg) * upper;
                assert!((fore * Vector3::x()).z < 0.0);
                let a = elbow_isb(&upper, &fore, side);
                assert_angles(a, JointAngles3::new(deg, 0.0, 0.0));
            }
        }
    }

    #[test]
    fn abduction_is_the_distal_end_moving_laterally() {
        for kind in KINDS {
            for side in Side::ALL {
                let prox = hanging(side);
                for deg in [-15.0, 8.0, 30.0] {
                    // About the back-front axis, taking "down" toward lateral.
                    let axis = lateral(side).cross(&-Vector3::y());
                    let dist = rot(-axis, deg) * prox;
                    assert!(deg * (dist * Vector3::x()).dot(&lateral(side)) > 0.0);
                    assert_angles(
                        angles_of(kind, &prox, &dist, side),
                        JointAngles3::new(0.0, deg, 0.0),
                    );
                }
            }
        }
    }

    #[test]
    fn rotation_is_the_front_turning_medially() {
        let front = -BACK;
        for kind in KINDS {
            for side in Side::ALL {
                let prox = hanging(side);
                let medial = -lateral(side);
                for deg in [-20.0, 12.0, 70.0] {
                    // About the vertical, taking the front toward medial.
                    let axis = front.cross(&medial);
                    let dist = rot(axis, deg) * prox;
                    assert_angles(
                        angles_of(kind, &prox, &dist, side),
                        JointAngles3::new(0.0, 0.0, deg),
                    );
                }
            }
        }
    }

    #[test]
    fn flexed_then_rotated_about_the_distal_bone() {
        for side in Side::ALL {
            let medial = -lateral(side);
            // Knee at 90°: the shank points back, the shin faces down.
            let thigh = hanging(side);
            let bent = rot(-Vector3::x(), 90.0) * thigh;
            let down = -Vector3::y();
            let internal = rot(down.cross(&medial), 25.0) * bent;
            assert_angles(
                knee_grood_suntay(&thigh, &internal, side),
                JointAngles3::new(90.0, 0.0, 25.0),
            );
            // Elbow at 90°: the forearm points forward, the palm faces up.
            let upper = hanging(side);
            let bent = rot(Vector3::x(), 90.0) * upper;
            let up = Vector3::y();
            let pronated = rot(up.cross(&medial), 40.0) * bent;
            assert_angles(
                elbow_isb(&upper, &pronated, side),
                JointAngles3::new(90.0, 0.0, 40.0),
            );
        }
    }

    #[test]
    fn axis_angle_rotations_reproduce_each_angle_alone() {
        // In the proximal frame: flexion about z, abduction about y, rotation about x.
        for kind in KINDS {
            for side in Side::ALL {
                let (sf, sr) = signs(kind, side);
                for deg in [-170.0, -45.0, 0.0, 1e-6, 30.0, 179.0] {
                    let q = rot(Vector3::z(), sf * deg);
                    assert_angles(decompose(&q, kind, side), JointAngles3::new(deg, 0.0, 0.0));
                    let q = rot(Vector3::x(), sr * deg);
                    assert_angles(decompose(&q, kind, side), JointAngles3::new(0.0, 0.0, deg));
                }
                for deg in [-89.0, -20.0, 0.0, 15.0, 89.0] {
                    let q = rot(Vector3::y(), deg);
                    assert_angles(decompose(&q, kind, side), JointAngles3::new(0.0, deg, 0.0));
                }
            }
        }
    }

    #[test]
    fn combinations_reproduce_their_angles() {
        for kind in KINDS {
            for side in Side::ALL {
                let (sf, sr) = signs(kind, side);
                for (f, b, r) in [
                    (60.0, 10.0, -25.0),
                    (120.0, -5.0, 80.0),
                    (-10.0, 30.0, 170.0),
                ] {
                    let q = rot(Vector3::z(), sf * f)
                        * rot(Vector3::y(), b)
                        * rot(Vector3::x(), sr * r);
                    let want = JointAngles3::new(f, b, r);
                    assert_angles(decompose(&q, kind, side), want);
                    // Through segment orientations in an arbitrary global frame.
                    let q_p = rot(Vector3::new(0.4, -1.0, 2.0), 77.0);
                    assert_angles(angles_of(kind, &q_p, &(q_p * q), side), want);
                }
            }
        }
    }

    #[test]
    fn flexion_matches_the_bone_vector_angle_when_alone() {
        for kind in KINDS {
            for side in Side::ALL {
                let prox = hanging(side) * rot(Vector3::new(1.0, 1.0, 0.0), 33.0);
                for deg in [0.0, 1e-7, 5.0, 45.0, 90.0, 150.0, 179.9] {
                    let dist = prox * compose(&JointAngles3::new(deg, 0.0, 0.0), kind, side);
                    let jcs = angles_of(kind, &prox, &dist, side).flexion_deg;
                    assert!((jcs - deg).abs() < TOL, "{kind:?} {side}: {jcs} vs {deg}");
                    assert!((axis_flexion_deg(&prox, &dist) - deg).abs() < TOL);
                }
            }
        }
    }

    #[test]
    fn gimbal_lock_still_recomposes() {
        for kind in KINDS {
            for side in Side::ALL {
                for b in [90.0, -90.0] {
                    let q = compose(&JointAngles3::new(30.0, b, 20.0), kind, side);
                    let a = decompose(&q, kind, side);
                    assert!((a.abduction_deg - b).abs() < 1e-6);
                    assert!(angle_between(&compose(&a, kind, side), &q) < TOL);
                }
            }
        }
    }

    fn quaternion() -> impl Strategy<Value = UnitQuaternion<f64>> {
        (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64)
            .prop_filter("not too short", |(w, x, y, z)| {
                w * w + x * x + y * y + z * z > 0.01
            })
            .prop_map(|(w, x, y, z)| {
                UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z))
            })
    }

    fn kind_side() -> impl Strategy<Value = (JointKind, Side)> {
        (0..4usize).prop_map(|i| (KINDS[i / 2], Side::ALL[i % 2]))
    }

    proptest! {
        #[test]
        fn decompose_then_compose_gives_back_the_rotation(q in quaternion(), (kind, side) in kind_side()) {
            let a = decompose(&q, kind, side);
            prop_assert!(angle_between(&compose(&a, kind, side), &q) < TOL);
        }

        #[test]
        fn compose_then_decompose_gives_back_the_angles(
            f in -179.0..179.0f64, b in -89.0..89.0f64, r in -179.0..179.0f64,
            (kind, side) in kind_side(),
        ) {
            let want = JointAngles3::new(f, b, r);
            let got = decompose(&compose(&want, kind, side), kind, side);
            prop_assert!((got.flexion_deg - f).abs() < TOL, "{got:?}");
            prop_assert!((got.abduction_deg - b).abs() < TOL, "{got:?}");
            prop_assert!((got.rotation_deg - r).abs() < TOL, "{got:?}");
        }

        /// Grood & Suntay's own vector definitions: e1 = proximal z, e3 =
        /// distal x, e2 = e1 × e3; β from e1·e3, α from e2 against the
        /// proximal axes, γ from e2 against the distal axes.
        #[test]
        fn matches_the_grood_suntay_vector_definitions(
            q_p in quaternion(), q_d in quaternion(), (kind, side) in kind_side(),
        ) {
            let (sf, sr) = signs(kind, side);
            let e1 = q_p * Vector3::z();
            let e3 = q_d * Vector3::x();
            let e2 = e1.cross(&e3);
            prop_assume!(e2.norm() > 1e-3);
            let e2 = e2.normalize();
            let alpha = (-(q_p * Vector3::x()).dot(&e2)).atan2((q_p * Vector3::y()).dot(&e2));
            let beta = (-e1.dot(&e3)).asin();
            let gamma = (-(q_d * Vector3::z()).dot(&e2)).atan2((q_d * Vector3::y()).dot(&e2));
            let a = angles_of(kind, &q_p, &q_d, side);
            prop_assert!((a.flexion_deg - sf * alpha.to_degrees()).abs() < 1e-6, "{a:?}");
            prop_assert!((a.abduction_deg - beta.to_degrees()).abs() < 1e-6, "{a:?}");
            prop_assert!((a.rotation_deg - sr * gamma.to_degrees()).abs() < 1e-6, "{a:?}");
        }

        /// The bone-vector angle between the x axes is acos(cos α cos β),
        /// whatever the long-axis rotation.
        #[test]
        fn bone_angle_follows_flexion_and_abduction(
            f in -180.0..180.0f64, b in -90.0..90.0f64, r in -180.0..180.0f64,
            (kind, side) in kind_side(),
        ) {
            let q = compose(&JointAngles3::new(f, b, r), kind, side);
            let bone = flexion_deg(Vector3::x(), q * Vector3::x());
            let want = (f.to_radians().cos() * b.to_radians().cos()).acos().to_degrees();
            prop_assert!((bone - want).abs() < 1e-5);
        }

        #[test]
        fn a_common_rotation_of_both_segments_changes_nothing(
            q_p in quaternion(), q_d in quaternion(), g in quaternion(),
            (kind, side) in kind_side(),
        ) {
            let a = angles_of(kind, &q_p, &q_d, side);
            prop_assume!(a.abduction_deg.abs() < 85.0);
            let b = angles_of(kind, &(g * q_p), &(g * q_d), side);
            prop_assert!((a.flexion_deg - b.flexion_deg).abs() < 1e-8);
            prop_assert!((a.abduction_deg - b.abduction_deg).abs() < 1e-8);
            prop_assert!((a.rotation_deg - b.rotation_deg).abs() < 1e-8);
        }

        /// A right-side motion mirrored through the sagittal plane, written
        /// in the left frames (S R S, S = diag(1, −1, 1)), reads the same.
        #[test]
        fn mirror_images_read_the_same_angles(
            f in -179.0..179.0f64, b in -89.0..89.0f64, r in -179.0..179.0f64,
            kind in prop_oneof![Just(JointKind::Knee), Just(JointKind::Elbow)],
        ) {
            let a = JointAngles3::new(f, b, r);
            let s = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
            let right = compose(&a, kind, Side::Right).to_rotation_matrix().into_inner();
            let mirrored = s * right * s;
            let left = compose(&a, kind, Side::Left).to_rotation_matrix().into_inner();
            prop_assert!((mirrored - left).abs().max() < 1e-12);
        }
    }
}
