//! Functional hinge axes (`skelfuse::calibration::hinge`, Seel et al. 2012)
//! and the mounting rotation they give, on cases with a known answer:
//!
//! * synthetic hinges in closed form: the proximal segment turns by Euler
//!   angles that are sines of time, the distal one follows through a flexion
//!   about the segment's z; the body rates come from the analytic
//!   derivative, the sensors sit on the segments at known rotations;
//! * the shared simulated sessions, against hinge axes computed from the
//!   true sensor orientations (`truth_orientations.csv`) and the true
//!   mounting (`truth.json`), without any gyro.

mod truth_support;
use truth_support::{shared_session, truth_orientations};

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, UnitQuaternion, Vector3};
use skelfuse::calibration::hinge::{
    hinge_axes, hinge_axes_from_rates, mounting_rotation, HingeSettings,
};
use skelfuse::imu::ImuSample;
use skelfuse::pipeline::{session_times, synchronise_session};
use skelfuse::session::read_session;
use std::path::Path;

/// A small deterministic generator (xorshift64*), so every case is the same
/// on every run.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
    fn unit3(&mut self) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()).normalize()
    }
    fn rotation(&mut self, max_deg: f64) -> UnitQuaternion<f64> {
        let axis = nalgebra::Unit::new_normalize(self.unit3());
        UnitQuaternion::from_axis_angle(&axis, (max_deg * self.uniform()).to_radians())
    }
}

/// One synthetic hinge: sensor i sits on segment i at `mount[i]` (sensor
/// frame in the segment frame); the hinge is the segments' common z.
struct Hinge {
    mount: [UnitQuaternion<f64>; 2],
    /// Amplitudes (rad) of the proximal Euler angles z, y, x.
    swing: [f64; 3],
}

impl Hinge {
    /// The true axes in the sensor frames: z seen from each sensor.
    fn axes(&self) -> [Vector3<f64>; 2] {
        [
            self.mount[0].inverse() * Vector3::z(),
            self.mount[1].inverse() * Vector3::z(),
        ]
    }

    /// Body rates of the two sensors at time t, rad/s, from the closed-form
    /// derivative of R1 = Rz(a)·Ry(b)·Rx(c), R2 = R1·Rz(θ).
    fn rates(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        let [sa, sb, sc] = self.swing;
        let (b, c) = (sb * (0.9 * t).cos(), sc * (1.7 * t + 0.5).sin());
        let (da, db, dc) = (
            sa * 1.3 * (1.3 * t).cos(),
            -sb * 0.9 * (0.9 * t).sin(),
            sc * 1.7 * (1.7 * t + 0.5).cos(),
        );
        let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b);
        let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), c);
        // R = A·B·C  ⇒  ω_body = Cᵀ·Bᵀ·ω_A + Cᵀ·ω_B + ω_C.
        let w1 = rx.inverse() * (ry.inverse() * (Vector3::z() * da))
            + rx.inverse() * (Vector3::y() * db)
            + Vector3::x() * dc;
        // Knee-like flexion: 0.1 to 1.5 rad.
        let theta = 0.8 + 0.7 * (2.3 * t).sin();
        let dtheta = 0.7 * 2.3 * (2.3 * t).cos();
        let flex = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
        let w2 = flex.inverse() * w1 + Vector3::z() * dtheta;
        (self.mount[0].inverse() * w1, self.mount[1].inverse() * w2)
    }

    fn pairs(&self, n: usize, noise: f64, rng: &mut Rng) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        (0..n)
            .map(|k| {
                let (a, b) = self.rates(k as f64 / 256.0);
                let mut jitter = || Vector3::new(rng.normal(), rng.normal(), rng.normal()) * noise;
                (a + jitter(), b + jitter())
            })
            .collect()
    }
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    a.angle(b).to_degrees()
}

/// Angle between two lines (sign ignored).
fn line_angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let d = angle_deg(a, b);
    d.min(180.0 - d)
}

fn random_hinge(rng: &mut Rng, max_misalignment_deg: f64) -> Hinge {
    Hinge {
        mount: [
            rng.rotation(max_misalignment_deg),
            rng.rotation(max_misalignment_deg),
        ],
        swing: [0.6, 0.5, 0.4],
    }
}

#[test]
fn random_axes_are_recovered_noise_free_and_with_gyro_noise() {
    let mut rng = Rng(0x5EE1_2012);
    for case in 0..12 {
        // Any mounting at all: the axes point anywhere in the sensor frames.
        let hinge = random_hinge(&mut rng, 180.0);
        let truth = hinge.axes();
        for (noise, tolerance) in [(0.0, 0.1), (0.01, 1.0)] {
            // 40 s at 256 Hz.
            let pairs = hinge.pairs(10240, noise, &mut rng);
            let fit = hinge_axes_from_rates(&pairs, &HingeSettings::default()).expect("fit");
            let e1 = line_angle_deg(&fit.proximal_axis, &truth[0]);
            let e2 = line_angle_deg(&fit.distal_axis, &truth[1]);
            eprintln!("case {case} noise {noise}: {e1:.4}°, {e2:.4}°, {fit:?}");
            assert!(
                e1 < tolerance && e2 < tolerance,
                "case {case}: {e1}°, {e2}°"
            );
            assert!(fit.proximal_axis.z >= 0.0 && fit.distal_axis.z >= 0.0);
            assert!(fit.is_well_determined(0.5, 0.05), "{fit:?}");
        }
    }
}

#[test]
fn outlier_samples_do_not_move_the_axes() {
    let mut rng = Rng(77);
    let hinge = random_hinge(&mut rng, 180.0);
    let truth = hinge.axes();
    let mut pairs = hinge.pairs(10240, 0.01, &mut rng);
    // 5 % of the pairs get a gross spike (a knock on the strap) on one side.
    for k in (0..pairs.len()).step_by(20) {
        let spike = rng.unit3() * 8.0;
        if k % 40 == 0 {
            pairs[k].0 += spike;
        } else {
            pairs[k].1 += spike;
        }
    }
    let fit = hinge_axes_from_rates(&pairs, &HingeSettings::default()).expect("fit");
    let e1 = line_angle_deg(&fit.proximal_axis, &truth[0]);
    let e2 = line_angle_deg(&fit.distal_axis, &truth[1]);
    eprintln!("outliers: {e1:.3}°, {e2:.3}°, {fit:?}");
    assert!(e1 < 1.0 && e2 < 1.0, "{e1}°, {e2}°");
    assert!(fit.outlier_fraction > 0.04, "{fit:?}");
}

#[test]
fn a_proximal_segment_at_rest_is_reported_as_poorly_excited() {
    // The thigh is still and the shank only flexes: the shank's axis is its
    // rate's direction, the thigh's is not in the data at all.
    let mut rng = Rng(3);
    let hinge = random_hinge(&mut rng, 10.0);
    let j2 = hinge.axes()[1];
    let pairs: Vec<_> = (0..5000)
        .map(|k| {
            let t = k as f64 / 256.0;
            let n = |rng: &mut Rng| Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.002;
            (n(&mut rng), j2 * 1.6 * (2.3 * t).cos() + n(&mut rng))
        })
        .collect();
    match hinge_axes_from_rates(&pairs, &HingeSettings::default()) {
        Ok(fit) => {
            eprintln!("at rest: {fit:?}");
            assert!(!fit.is_well_determined(2.0, 0.05), "{fit:?}");
        }
        Err(e) => eprintln!("at rest: refused ({e})"),
    }
}

/// Samples of both sensors on their own time grids (the distal one 1.7 ms
/// late and missing a few samples), as a session gives them.
fn samples(hinge: &Hinge, rng: &mut Rng, seconds: f64) -> [(Vec<ImuSample>, Vec<f64>); 2] {
    let mut out: [(Vec<ImuSample>, Vec<f64>); 2] = Default::default();
    let n = (seconds * 256.0) as usize;
    for (side, lag) in [(0usize, 0.0), (1, 0.0017)] {
        for k in 0..n {
            if side == 1 && k % 97 == 13 {
                continue;
            }
            let t = k as f64 / 256.0 + lag;
            let (a, b) = hinge.rates(t);
            let w = if side == 0 { a } else { b };
            let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 0.0017;
            out[side]
                .0
                .push(ImuSample::new(t, Vector3::zeros(), w + noise));
            out[side].1.push(t);
        }
    }
    out
}

#[test]
fn a_known_mounting_rotation_is_recovered_within_one_degree() {
    let mut rng = Rng(0xB0E5);
    for case in 0..8 {
        // Misalignments like the simulator's (3–10°), a little more.
        let hinge = random_hinge(&mut rng, 15.0);
        let [(p, pt), (d, dt)] = samples(&hinge, &mut rng, 30.0);
        let fit = hinge_axes(&p, &pt, &d, &dt, &HingeSettings::default()).expect("fit");
        for (side, axis) in [(0, fit.proximal_axis), (1, fit.distal_axis)] {
            let truth = hinge.mount[side];
            // The bone, as the bone fit gives it: the segment's x seen from
            // the sensor.
            let bone = truth.inverse() * Vector3::x();
            let m = mounting_rotation(&bone, &axis).expect("mounting");
            let error = m.sensor_to_segment.angle_to(&truth).to_degrees();
            eprintln!(
                "case {case} side {side}: mounting {:.2}° (truth {:.2}°), error {error:.3}°",
                m.misalignment_deg,
                truth.angle().to_degrees()
            );
            assert!(error < 1.0, "case {case} side {side}: {error}°");
            assert!((m.misalignment_deg - truth.angle().to_degrees()).abs() < 1.0);
        }
    }
}

// ---------------------------------------------------------------- sessions

fn truth_json(dir: &Path) -> serde_json::Value {
    let path = dir.with_extension("truth").join("truth.json");
    serde_json::from_str(&std::fs::read_to_string(path).expect("truth.json")).expect("json")
}

/// `truth.json`'s misalignment of a sensor, as a rotation.
fn misalignment(truth: &serde_json::Value, sensor: &str) -> UnitQuaternion<f64> {
    let q = &truth["sensors"][sensor]["misalignment_wxyz"];
    let c = |k: usize| q[k].as_f64().expect("misalignment component");
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(c(0), c(1), c(2), c(3)))
}

/// The true hinge axes from the true orientations alone: the fixed (j1, j2)
/// with R1(t)·j1 = R2(t)·j2 at every instant (the axis is one line in
/// space), i.e. the smallest eigenvector of Σ [R1, −R2]ᵀ[R1, −R2]. Returns
/// the axes (j1 with z ≥ 0, j2 the same line) and the RMS angle between
/// R1·j1 and R2·j2, degrees: how far the joint is from a hinge.
fn true_axes(
    r1: &[UnitQuaternion<f64>],
    r2: &[UnitQuaternion<f64>],
) -> (Vector3<f64>, Vector3<f64>, f64) {
    let mut m = Matrix6::zeros();
    for (a, b) in r1.iter().zip(r2) {
        let (a, b): (Matrix3<f64>, Matrix3<f64>) = (
            a.to_rotation_matrix().into_inner(),
            b.to_rotation_matrix().into_inner(),
        );
        let mut row = nalgebra::Matrix3x6::zeros();
        row.fixed_view_mut::<3, 3>(0, 0).copy_from(&a);
        row.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-b));
        m += row.transpose() * row;
    }
    let eigen = SymmetricEigen::new(m);
    let k = eigen.eigenvalues.imin();
    let v = eigen.eigenvectors.column(k);
    let mut j1: Vector3<f64> = v.fixed_rows::<3>(0).into();
    let mut j2: Vector3<f64> = v.fixed_rows::<3>(3).into();
    (j1, j2) = (j1.normalize(), j2.normalize());
    if j1.z < 0.0 {
        (j1, j2) = (-j1, -j2);
    }
    let rms = (r1
        .iter()
        .zip(r2)
        .map(|(a, b)| (a * j1).angle(&(b * j2)).powi(2))
        .sum::<f64>()
        / r1.len() as f64)
        .sqrt()
        .to_degrees();
    (j1, j2, rms)
}

const JOINTS: [(&str, &str, &str); 4] = [
    ("right knee", "RT", "RS"),
    ("left knee", "LT", "LS"),
    ("right elbow", "RA", "RF"),
    ("left elbow", "LA", "LF"),
];

/// What the session test checks, per sensor.
struct SensorCheck {
    label: String,
    /// The fit's own verdict ([`HingeFit::is_well_determined`]).
    well_determined: bool,
    /// How far the true joint is from a hinge (RMS angle), degrees.
    hinge_rms_deg: f64,
    /// Estimated axis to the true axis, degrees.
    axis_error_deg: f64,
    /// The true axis to truth.json's segment z, degrees.
    segment_z_to_axis_deg: f64,
    /// Mounting from the true bone and the estimated axis to truth.json's
    /// misalignment, degrees.
    mounting_error_deg: f64,
}

/// A fit is trusted when its axes' σ floor is below 1° and its weakest
/// direction moves the residual by at least 0.1 rad/s per radian (the
/// motion phases give 0.3–1.5, the jumps, where the limbs barely turn
/// except about the knee, 0.004–0.024).
const WELL_DETERMINED_SD_DEG: f64 = 1.0;
const WELL_DETERMINED_RAD_S: f64 = 0.1;

/// On one shared session: the estimated axes against the true ones, per
/// joint and sensor; the mounting from the true bone and the estimated axis
/// against the mounting from the true bone and the true axis; and what
/// `truth.json`'s misalignment means. Returns the largest axis error of the
/// knees and of the elbows, degrees.
fn session_axes(name: &str, phase: &str) -> Option<Vec<SensorCheck>> {
    let dir = shared_session(name)?;
    let session = read_session(&dir).expect("session");
    let sync = synchronise_session(&session).expect("sync");
    let times = session_times(&session, &sync);
    let truth = truth_json(&dir);
    let names: Vec<&str> = JOINTS.iter().flat_map(|(_, p, d)| [*p, *d]).collect();
    let (truth_t, orientations) = truth_orientations(&dir, &names);
    // The simulator's knees and elbows hinge about different axes in its
    // synthetic jumps and in the motion-capture clip, so the fit and the
    // truth are taken over the same phase.
    let window = &truth["phases_session_s"][phase];
    let window = (
        window[0].as_f64().expect("phase start"),
        window[1].as_f64().expect("phase end"),
    );
    let settings = HingeSettings {
        window_s: Some(window),
        ..HingeSettings::default()
    };
    let on_body: Vec<usize> = (0..truth_t.len())
        .filter(|&i| truth_t[i] >= window.0 && truth_t[i] <= window.1)
        .collect();
    let index = |s: &str| {
        session
            .imus
            .iter()
            .position(|r| r.name == s)
            .expect("sensor")
    };
    let mut checks = Vec::new();
    for (k, (joint, p, d)) in JOINTS.iter().enumerate() {
        let (ip, id) = (index(p), index(d));
        let fit = hinge_axes(
            &session.imus[ip].series.samples,
            &times[ip],
            &session.imus[id].series.samples,
            &times[id],
            &settings,
        )
        .expect("hinge fit");
        let pick = |o: &Vec<UnitQuaternion<f64>>| -> Vec<UnitQuaternion<f64>> {
            on_body.iter().map(|&i| o[i]).collect()
        };
        let (t1, t2, hinge_rms) =
            true_axes(&pick(&orientations[2 * k]), &pick(&orientations[2 * k + 1]));
        let e1 = line_angle_deg(&fit.proximal_axis, &t1);
        let e2 = line_angle_deg(&fit.distal_axis, &t2);
        eprintln!(
            "{name} {phase} {joint}: axis error {p} {e1:.2}°, {d} {e2:.2}° (true joint off a hinge by {hinge_rms:.2}° RMS); \
             residual {:.3} rad/s, sd {:.2}°/{:.2}°, weakest {:.3} rad/s, cond {:.0}, {} used of {} usable, outliers {:.1} %",
            fit.residual_rms_rad_s,
            fit.observability.proximal_axis_sd_deg,
            fit.observability.distal_axis_sd_deg,
            fit.observability.weakest_rad_s,
            fit.observability.condition_number,
            fit.used,
            fit.usable,
            fit.outlier_fraction * 100.0
        );
        for (s, est, tru, error) in [(p, fit.proximal_axis, t1, e1), (d, fit.distal_axis, t2, e2)] {
            let q = misalignment(&truth, s);
            // truth.json: bone in the sensor frame = q⁻¹·x, the segment z
            // (medial) = q⁻¹·z.
            let bone = q.inverse() * Vector3::x();
            let seg_z = q.inverse() * Vector3::z();
            let with_est = mounting_rotation(&bone, &est).expect("mounting");
            let with_true = mounting_rotation(&bone, &tru).expect("mounting");
            eprintln!(
                "    {s}: true bone to true axis {:.2}° (to estimated {:.2}°); mounting (true bone) from estimated vs true axis {:.2}°; \
                 true axis to the truth's segment z {:.2}°; misalignment truth {:.2}°, from bone + true axis {:.2}° ({:.2}° apart), from bone + estimated axis {:.2}°",
                angle_deg(&bone, &tru),
                angle_deg(&bone, &est),
                with_est.sensor_to_segment.angle_to(&with_true.sensor_to_segment).to_degrees(),
                angle_deg(&tru, &seg_z),
                q.angle().to_degrees(),
                with_true.misalignment_deg,
                with_true.sensor_to_segment.angle_to(&q).to_degrees(),
                with_est.misalignment_deg,
            );
            checks.push(SensorCheck {
                label: format!("{name} {phase} {joint} {s}"),
                well_determined: fit
                    .is_well_determined(WELL_DETERMINED_SD_DEG, WELL_DETERMINED_RAD_S),
                hinge_rms_deg: hinge_rms,
                axis_error_deg: error,
                segment_z_to_axis_deg: angle_deg(&tru, &seg_z),
                mounting_error_deg: with_est.sensor_to_segment.angle_to(&q).to_degrees(),
            });
        }
    }
    Some(checks)
}

#[test]
fn truth_misalignment_maps_the_sensor_frame_into_the_segment_frame() {
    // What truth.json's misalignment_wxyz means, checked on the data: the
    // true bone (knee → foot etc. from truth_skeleton.csv) seen from the
    // sensor (truth_orientations.csv) is q⁻¹·x, for every limb sensor.
    for name in ["kick_cmu11_01", "walk_cmu131_01"] {
        let Some(dir) = shared_session(name) else {
            continue;
        };
        let truth = truth_json(&dir);
        let bones = [
            ("RT", "right_hip", "right_knee"),
            ("RS", "right_knee", "right_foot"),
            ("LT", "left_hip", "left_knee"),
            ("LS", "left_knee", "left_foot"),
            ("RA", "right_shoulder", "right_elbow"),
            ("RF", "right_elbow", "right_hand"),
            ("LA", "left_shoulder", "left_elbow"),
            ("LF", "left_elbow", "left_hand"),
        ];
        let names: Vec<&str> = bones.iter().map(|b| b.0).collect();
        let (ot, orientations) = truth_orientations(&dir, &names);
        let text = std::fs::read_to_string(dir.with_extension("truth").join("truth_skeleton.csv"))
            .expect("truth skeleton");
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        let rows: Vec<Vec<f64>> = lines
            .map(|l| {
                l.split(',')
                    .map(|c| c.parse().unwrap_or(f64::NAN))
                    .collect()
            })
            .collect();
        assert_eq!(rows.len(), ot.len(), "truth files share their rows");
        let col = |n: String| header.iter().position(|h| *h == n).expect("column");
        for (k, (sensor, a, b)) in bones.iter().enumerate() {
            let ca = ["x", "y", "z"].map(|c| col(format!("{a}_{c}")));
            let cb = ["x", "y", "z"].map(|c| col(format!("{b}_{c}")));
            let q = misalignment(&truth, sensor);
            let (mut worst, mut worst_inverse) = (0.0f64, f64::INFINITY);
            // From the stand on (before it the sensors lie on the plank or
            // are being strapped on).
            let stand = truth["phases_session_s"]["stand"][0]
                .as_f64()
                .expect("stand");
            for ((row, r), _) in rows
                .iter()
                .zip(&orientations[k])
                .zip(&ot)
                .filter(|(_, &t)| t >= stand)
                .step_by(25)
            {
                let d = Vector3::new(
                    row[cb[0]] - row[ca[0]],
                    row[cb[1]] - row[ca[1]],
                    row[cb[2]] - row[ca[2]],
                );
                let in_sensor = r.inverse() * d;
                worst = worst.max(angle_deg(&in_sensor, &(q.inverse() * Vector3::x())));
                worst_inverse = worst_inverse.min(angle_deg(&in_sensor, &(q * Vector3::x())));
            }
            eprintln!("{name} {sensor}: bone vs q⁻¹·x at most {worst:.3}°; vs q·x at least {worst_inverse:.2}° (misalignment {:.2}°)", q.angle().to_degrees());
            assert!(worst < 0.5, "{name} {sensor}: {worst}°");
        }
    }
}

#[test]
fn session_hinge_axes_match_the_truth() {
    for name in ["kick_cmu11_01", "walk_cmu131_01"] {
        let mut all = Vec::new();
        for phase in ["jumps", "motion"] {
            let Some(checks) = session_axes(name, phase) else {
                return;
            };
            // The motion-capture clip turns every limb: all its fits are
            // trusted.
            if phase == "motion" {
                for c in &checks {
                    assert!(c.well_determined, "{}: not well determined", c.label);
                }
            }
            all.extend(checks);
        }
        for c in &all {
            if !c.well_determined {
                eprintln!(
                    "{}: refused by its observability ({:.1}° off)",
                    c.label, c.axis_error_deg
                );
                continue;
            }
            // Where the true joint is a hinge (within 1° RMS), the trusted
            // axes are within 1°; the walk's left elbow turns up to ~9° off
            // any hinge (2.1° RMS), and its axis is within 5°.
            let tolerance = if c.hinge_rms_deg < 1.0 { 1.0 } else { 5.0 };
            assert!(
                c.axis_error_deg < tolerance,
                "{}: axis {:.2}°",
                c.label,
                c.axis_error_deg
            );
            // Where truth.json's segment z is the joint's functional axis,
            // its misalignment is the mounting the bone and the estimated
            // axis give: a known mounting rotation recovered within 1°.
            if c.segment_z_to_axis_deg < 0.5 {
                eprintln!(
                    "{}: mounting {:.2}° from the truth's",
                    c.label, c.mounting_error_deg
                );
                assert!(
                    c.mounting_error_deg < 1.0,
                    "{}: mounting {:.2}°",
                    c.label,
                    c.mounting_error_deg
                );
            }
        }
        assert!(
            all.iter()
                .any(|c| c.well_determined && c.segment_z_to_axis_deg < 0.5)
                || name != "kick_cmu11_01",
            "the kick's left knee has the truth's segment z as its axis"
        );
    }
}
