//! The simulator's physics against its own truth: the gyro integrates to the
//! true orientation, the accelerometer is gravity at rest, zero in flight
//! and the second derivative of the sensor's path in motion, landings hit
//! every sensor at once, the reference is the true skeleton's flexion, and
//! the clocks of truth.json are the clocks of the samples.

mod sim_support;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use sim_support::synthetic_clip;
use skelfuse::angles::FlexionAngles;
use skelfuse::imu::ImuSample;
use skelfuse::sim::{simulate, Preset, SimSettings, Simulator, SENSORS};

const G: f64 = 9.80665;

fn clean(seed: u64, motion_s: f64) -> SimSettings {
    SimSettings {
        preset: Preset::Clean,
        seed,
        duration_s: Some(motion_s),
        ..SimSettings::default()
    }
}

/// The samples of sensor `i` with their true times.
fn samples_true(sim: &Simulator, i: usize) -> Vec<(f64, ImuSample)> {
    let clock = sim.scenario.sensors[i].clock;
    sim.imu_stream(i)
        .map(|s| (clock.true_of(s.time_s), s))
        .collect()
}

fn rate_at(w: &[Vector3<f64>], k: usize, s: f64) -> Vector3<f64> {
    // Catmull-Rom between samples k and k+1.
    let p0 = w[k.saturating_sub(1)];
    let (p1, p2) = (w[k], w[k + 1]);
    let p3 = w[(k + 2).min(w.len() - 1)];
    let (m1, m2) = ((p2 - p0) * 0.5, (p3 - p1) * 0.5);
    let (s2, s3) = (s * s, s * s * s);
    p1 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m1 * (s3 - 2.0 * s2 + s)
        + p2 * (-2.0 * s3 + 3.0 * s2)
        + m2 * (s3 - s2)
}

fn qdot(q: &Quaternion<f64>, w: &Vector3<f64>) -> Quaternion<f64> {
    q * Quaternion::from_imag(*w) * 0.5
}

#[test]
fn sim_integrating_the_gyro_follows_the_true_orientation() {
    let clip = synthetic_clip(4.0);
    let sim = Simulator::new(&clip, &clean(11, 14.0)).unwrap();
    let sc = &sim.scenario;
    let (m0, _) = sc.timeline.motion;
    for (i, (name, _)) in SENSORS.iter().enumerate() {
        let all = samples_true(&sim, i);
        let window: Vec<&(f64, ImuSample)> = all
            .iter()
            .filter(|(t, _)| *t >= m0 + 1.0 && *t <= m0 + 11.0)
            .collect();
        let w: Vec<Vector3<f64>> = window.iter().map(|(_, s)| s.gyr).collect();
        let mut q = sc.sensor_pose(i, window[0].0, None).1.into_inner();
        let mut worst: f64 = 0.0;
        for k in 0..w.len() - 1 {
            let dt = window[k + 1].0 - window[k].0;
            let (a, b, c) = (
                rate_at(&w, k, 0.0),
                rate_at(&w, k, 0.5),
                rate_at(&w, k, 1.0),
            );
            let k1 = qdot(&q, &a);
            let k2 = qdot(&(q + k1 * (dt / 2.0)), &b);
            let k3 = qdot(&(q + k2 * (dt / 2.0)), &b);
            let k4 = qdot(&(q + k3 * dt), &c);
            q = (q + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0)).normalize();
            if k % 256 == 0 || k + 2 == w.len() {
                let truth = sc.sensor_pose(i, window[k + 1].0, None).1;
                let err = (UnitQuaternion::new_unchecked(q).inverse() * truth).angle();
                worst = worst.max(err.to_degrees());
            }
        }
        let span = window.last().unwrap().0 - window[0].0;
        eprintln!(
            "{}: {span:.1} s of gyro integration, largest error {worst:.4}°",
            name
        );
        assert!(span > 9.9);
        assert!(worst < 0.1, "{}: {worst}°", name);
    }
}

#[test]
fn sim_at_rest_the_accelerometer_reads_gravity_on_the_up_axis() {
    let clip = synthetic_clip(4.0);
    let sim = Simulator::new(&clip, &clean(12, 8.0)).unwrap();
    let sc = &sim.scenario;
    let tl = sc.timeline;
    for (i, (name, _)) in SENSORS.iter().enumerate() {
        let plank_end = sc.sensors[i].pickup;
        let (mut on_plank, mut standing) = (0, 0);
        for (t, s) in samples_true(&sim, i) {
            let plank = t > tl.plank.0 && t < plank_end - 0.01;
            let stand = t > tl.stand.0 + 0.01 && t < tl.stand.1 - 0.01;
            if !(plank || stand) {
                continue;
            }
            let q = sc.sensor_pose(i, t, None).1;
            let expected = q.inverse() * Vector3::new(0.0, G, 0.0);
            assert!(
                (s.acc.norm() - G).abs() < 1e-6,
                "{}: |a| = {}",
                name,
                s.acc.norm()
            );
            assert!(
                (s.acc - expected).norm() < 1e-6,
                "{}: {:?} vs {:?}",
                name,
                s.acc,
                expected
            );
            assert!(s.gyr.norm() < 1e-9, "{}: gyro {:?}", name, s.gyr);
            if plank {
                // Every sensor lies with the plank's orientation.
                assert!((q.inverse() * sc.plank_to_kinect).angle() < 1e-12);
                on_plank += 1;
            } else {
                standing += 1;
            }
        }
        assert!(on_plank > 500 && standing > 500, "{on_plank} {standing}");
    }
}

#[test]
fn sim_free_fall_reads_zero_and_landings_hit_every_sensor_at_once() {
    let clip = synthetic_clip(4.0);
    let sim = Simulator::new(&clip, &clean(13, 6.0)).unwrap();
    let sc = &sim.scenario;
    assert_eq!(sc.jumps.len(), 5);
    for (i, (name, _)) in SENSORS.iter().enumerate() {
        let samples = samples_true(&sim, i);
        for j in &sc.jumps {
            let (up, down) = (j.takeoff(), j.landing());
            let flight: Vec<_> = samples
                .iter()
                .filter(|(t, _)| *t > up + 0.01 && *t < down - 0.002)
                .collect();
            assert!(flight.len() > 60, "{}", flight.len());
            for (_, s) in &flight {
                assert!(s.acc.norm() < 1e-3, "{}: {} in flight", name, s.acc.norm());
                assert!(
                    s.gyr.norm() < 1e-3,
                    "{}: gyro {} in flight",
                    name,
                    s.gyr.norm()
                );
            }
            // The impact: above 0.4 g within 3 ms, several g within 40 ms.
            let first = samples.iter().find(|(t, _)| *t >= down + 0.003).unwrap();
            assert!(
                first.1.acc.norm() > 0.4 * G,
                "{}: {}",
                name,
                first.1.acc.norm()
            );
            let peak = samples
                .iter()
                .filter(|(t, _)| *t >= down && *t < down + 0.04)
                .map(|(_, s)| s.acc.norm())
                .fold(0.0, f64::max);
            assert!(
                peak > 2.0 * G && peak < 16.0 * G,
                "{}: peak {}",
                name,
                peak / G
            );
        }
    }
}

/// Simpson-free check: double integration of the accelerometer (rotated to
/// the camera frame, gravity added back) reproduces the sensor's path.
#[test]
fn sim_the_accelerometer_is_the_second_derivative_of_the_sensor_path() {
    let clip = synthetic_clip(4.0);
    let sim = Simulator::new(&clip, &clean(14, 10.0)).unwrap();
    let sc = &sim.scenario;
    let (m0, m1) = sc.timeline.motion;
    for (i, (name, _)) in SENSORS.iter().enumerate() {
        let samples = samples_true(&sim, i);
        for start in [m0 + 0.3, m0 + 2.1, 0.5 * (m0 + m1), m1 - 1.0] {
            let win: Vec<&(f64, ImuSample)> = samples
                .iter()
                .filter(|(t, _)| *t >= start && *t <= start + 0.5)
                .collect();
            let pos = |t: f64| sc.sensor_pose(i, t, None).0;
            let world = |k: usize| {
                let (t, s) = win[k];
                sc.sensor_pose(i, *t, None).1 * s.acc - Vector3::new(0.0, G, 0.0)
            };
            let t0 = win[0].0;
            let h = 1e-4;
            let mut v = (pos(t0 + h) - pos(t0 - h)) / (2.0 * h);
            let mut p = pos(t0);
            let mut a_prev = world(0);
            for k in 1..win.len() {
                let dt = win[k].0 - win[k - 1].0;
                let a = world(k);
                // Exact for piecewise-linear acceleration.
                p += v * dt + (a_prev * 2.0 + a) * (dt * dt / 6.0);
                v += (a_prev + a) * (dt / 2.0);
                a_prev = a;
            }
            let err = (p - pos(win.last().unwrap().0)).norm();
            assert!(err < 1e-3, "{} at {start:.2} s: {err} m", name);
        }
    }
}

#[test]
fn sim_the_reference_is_the_flexion_of_the_true_skeleton() {
    let clip = synthetic_clip(4.0);
    let settings = SimSettings {
        seed: 15,
        duration_s: Some(6.0),
        ..SimSettings::default()
    };
    let sim = simulate(&clip, &settings).unwrap();
    let reference = sim.session.reference.as_ref().unwrap();
    assert_eq!(reference.time_s.len(), sim.truth.rows.len());
    for (k, row) in sim.truth.rows.iter().enumerate() {
        let a = FlexionAngles::from_pose(&row.pose);
        assert_eq!(a, row.angles);
        for (c, (_, values)) in reference.columns.iter().enumerate() {
            assert_eq!(values[k], a.values()[c]);
        }
        assert_eq!(reference.time_s[k], row.time_s);
    }
    // 250 Hz on the session clock.
    let dt: Vec<f64> = reference.time_s.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(dt.iter().all(|d| (d - 0.004).abs() < 1e-9));

    // And from the written files.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    skelfuse::sim::truth_files::write_simulated(&dir, &sim, &[]).unwrap();
    let truth_dir = tmp.path().join("s.truth");
    let written = skelfuse::session::read_reference_csv(&truth_dir.join("reference.csv")).unwrap();
    let session_ref = skelfuse::session::read_reference_csv(&dir.join("reference.csv")).unwrap();
    assert_eq!(written.time_s, session_ref.time_s);
    assert_eq!(written.columns, session_ref.columns);
    let mut reader = csv::Reader::from_path(truth_dir.join("truth_skeleton.csv")).unwrap();
    assert_eq!(
        reader
            .headers()
            .unwrap()
            .iter()
            .collect::<Vec<_>>()
            .join(","),
        skelfuse::results::skeleton_csv::header()
    );
    let mut worst: f64 = 0.0;
    for (k, rec) in reader.records().enumerate() {
        let rec = rec.unwrap();
        let v: Vec<f64> = rec.iter().map(|f| f.parse().unwrap()).collect();
        assert!((v[0] - written.time_s[k]).abs() < 1e-9);
        let pose = skelfuse::skeleton::Pose::from_positions(std::array::from_fn(|j| {
            Vector3::new(v[1 + 3 * j], v[2 + 3 * j], v[3 + 3 * j])
        }));
        let a = FlexionAngles::from_pose(&pose).values();
        for (c, (_, values)) in written.columns.iter().enumerate() {
            worst = worst.max((a[c] - values[k]).abs());
        }
    }
    assert!(worst < 0.01, "{worst}°");
}

#[test]
fn sim_the_clocks_of_truth_json_are_the_clocks_of_the_samples() {
    let clip = synthetic_clip(4.0);
    let settings = SimSettings {
        seed: 16,
        duration_s: Some(6.0),
        ..SimSettings::default()
    };
    let sim = simulate(&clip, &settings).unwrap();
    let info = &sim.truth.info;
    let rate = 256.0;
    for rec in &sim.session.imus {
        let clock = info.clocks[&rec.name];
        let t = &info.sensors[&rec.name].recording_true_s;
        let first = rec.series.samples[0].time_s;
        assert!((first - clock.own(t[0])).abs() < 1e-6, "{}", rec.name);
        let last = rec.series.samples.last().unwrap().time_s;
        assert!(last <= clock.own(t[1]) + 1e-9 && last > clock.own(t[1]) - 2.0 / rate);
        for w in rec.series.samples.windows(2) {
            let steps = (w[1].time_s - w[0].time_s) * rate;
            assert!(
                (steps - 1.0).abs() < 1e-6 || (steps - 2.0).abs() < 1e-6,
                "{}: step of {steps} samples",
                rec.name
            );
        }
    }
    // The session clock is T's: the truth rows and the manifest use it.
    let t = &sim.session.imus[0];
    assert_eq!(t.name, "T");
    let span = t.series.time_span().unwrap();
    let rows = &sim.truth.rows;
    assert!(rows[0].time_s >= span.0 && rows[0].time_s < span.0 + 0.004);
    assert!(rows.last().unwrap().time_s <= span.1 + 1e-9);
    let plank = sim.session.manifest.calibration.plank.unwrap();
    let t_clock = info.clocks["T"];
    let plank_true = info.phases_true_s["plank"];
    assert!((plank.start_s - (t_clock.own(plank_true[0]) + 0.1 * t_clock.rate())).abs() < 1e-5);
    // Landings found in each IMU, mapped with truth.json's clocks, fall on
    // truth.json's landings (session clock).
    for rec in &sim.session.imus {
        let clock = info.clocks[&rec.name];
        let found = skelfuse::sync::detect_landings(&rec.series.samples, 5, None).unwrap();
        for (l, truth) in found.iter().zip(&info.landings_session_s) {
            let session = t_clock.own(clock.true_of(l.time_s));
            assert!(
                (session - truth).abs() < 0.0025,
                "{}: landing at {session:.4} s, truth {truth:.4} s",
                rec.name
            );
        }
    }
    // The Kinect: flight apexes on the camera clock, mapped the same way,
    // are the mid-flights (the tracker's smoothing makes it late by up to
    // about a frame).
    let kclock = info.clocks["kinect"];
    let apexes = skelfuse::sync::detect_kinect_landings(&sim.session.kinect, 5, None).unwrap();
    for (j, jump) in apexes.iter().zip(info.jumps.as_array().unwrap()) {
        let mid = 0.5
            * (jump["takeoff_true_s"].as_f64().unwrap() + jump["landing_true_s"].as_f64().unwrap());
        let late = kclock.true_of(j.apex_s) - mid;
        assert!(late > -0.015 && late < 0.05, "apex {late} s late");
    }
}
