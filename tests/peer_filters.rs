//! Our filters against the peer packages on real BROAD data: Madgwick against
//! Python `ahrs` 0.4.0 (same equations, so agreement to 1e-9 per component),
//! VQF against the official `vqf` 2.1.2 package. The fixtures and the script
//! that made them are described in tests/fixtures/peers/README.md.
//!
//! The excerpt tests always run (the excerpt is committed); the whole-trial
//! tests need ../shared and skip with a message without it.

use std::fs;
use std::path::{Path, PathBuf};

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use skelfuse::orientation::madgwick::{initial_orientation, Madgwick, Settings};
use skelfuse::orientation::vqf::{self, enu_to_nwu, Vqf};
use skelfuse::orientation::OrientationFilter;
use skelfuse::session::shared_data_dir;
use skelfuse::session::{read_imu_csv, skip_without_shared, ImuSeries};

/// ahrs and we evaluate the same expressions in a different order; the
/// difference stays at rounding level: measured at most 1.3e-13 over the
/// five whole trials.
const MADGWICK_TOLERANCE: f64 = 1e-9;
/// vqf-rs ports the same C++ code the Python package wraps; what differs is
/// rounding, and VQF's step from our timestamps (t[i] − t[i−1]) against the
/// package's fixed Ts, which differ in the 14th digit on BROAD. Measured:
/// at most 1.4e-11 over the five whole trials (trial 31, 9D).
const VQF_TOLERANCE: f64 = 1e-10;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// Peer output rows: (sample index, quaternion).
fn read_peer(path: &Path) -> Vec<(usize, UnitQuaternion<f64>)> {
    let text = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let indexed = header.starts_with("index,");
    lines
        .enumerate()
        .map(|(row, line)| {
            let fields: Vec<f64> = line
                .split(',')
                .map(|f| f.parse().expect("number"))
                .collect();
            let (index, q) = if indexed {
                (fields[0] as usize, &fields[2..6])
            } else {
                (row, &fields[1..5])
            };
            (
                index,
                UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
            )
        })
        .collect()
}

/// Largest component difference, q and −q being the same rotation.
fn distance(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let plus = (a.coords - b.coords).amax();
    let minus = (a.coords + b.coords).amax();
    plus.min(minus)
}

fn assert_agrees(
    ours: &[UnitQuaternion<f64>],
    peer: &[(usize, UnitQuaternion<f64>)],
    tolerance: f64,
    what: &str,
) {
    let mut worst = (0.0, 0);
    for (index, q) in peer {
        let d = distance(&ours[*index], q);
        if d > worst.0 {
            worst = (d, *index);
        }
    }
    eprintln!(
        "{what}: max component difference {:.2e} at sample {}",
        worst.0, worst.1
    );
    assert!(
        worst.0 <= tolerance,
        "{what}: differs by {:.3e} at sample {} (tolerance {tolerance:e})",
        worst.0,
        worst.1
    );
}

/// Madgwick driven as the peer harness drives ahrs: sample 0 initialises
/// with the peer's q0, every later sample steps by t[i] − t[i−1], and an
/// exactly zero gyro sample leaves q unchanged (ahrs returns early there;
/// that is ahrs's quirk, reproduced here and not in our filter).
fn madgwick_like_ahrs(
    series: &ImuSeries,
    beta: f64,
    mag: bool,
    q0: UnitQuaternion<f64>,
) -> Vec<UnitQuaternion<f64>> {
    let mut filter = Madgwick::new(Settings {
        beta,
        use_magnetometer: mag,
        initial: Some(q0),
        ..Settings::default()
    });
    let samples = &series.samples;
    filter.update_with_mag(&samples[0], series.mag_at(0).as_ref());
    let mut out = vec![filter.quaternion()];
    for (k, pair) in samples.windows(2).enumerate() {
        if pair[1].gyr != Vector3::zeros() {
            let mag = series.mag_at(k + 1);
            filter.advance(&pair[1], mag.as_ref(), pair[1].time_s - pair[0].time_s);
        }
        out.push(filter.quaternion());
    }
    out
}

fn vqf_run(series: &ImuSeries, ts: f64, mag: bool) -> Vec<UnitQuaternion<f64>> {
    let mut settings = vqf::Settings::new(1.0 / ts);
    settings.use_magnetometer = mag;
    let mut filter = Vqf::new(settings);
    // The peer's 9D output is in VQF's ENU earth frame; ours is NWU.
    let to_enu = enu_to_nwu().inverse();
    series
        .with_mag()
        .map(|(s, reading)| {
            filter.update_with_mag(s, reading.as_ref());
            if mag {
                to_enu * filter.quaternion()
            } else {
                filter.quaternion()
            }
        })
        .collect()
}

fn excerpt() -> ImuSeries {
    read_imu_csv(&fixtures().join("broad_excerpt/imu.csv")).expect("excerpt")
}

#[test]
fn madgwick_6d_matches_ahrs_on_the_excerpt() {
    let series = excerpt();
    let samples = &series.samples;
    let peer = read_peer(&fixtures().join("peers/excerpt_madgwick6d.csv"));
    // Our own initialisation from the first accelerometer sample is ahrs's
    // acc2q: roll, pitch from gravity, yaw zero.
    let q0 = initial_orientation(Some(samples[0].acc), None);
    assert!(
        distance(&q0, &peer[0].1) < 1e-15,
        "q0 {q0:?} vs {:?}",
        peer[0].1
    );
    let ours = madgwick_like_ahrs(&series, 0.033, false, q0);
    assert_agrees(&ours, &peer, MADGWICK_TOLERANCE, "madgwick 6D excerpt");
}

#[test]
fn madgwick_9d_matches_ahrs_on_the_excerpt() {
    let series = excerpt();
    let peer = read_peer(&fixtures().join("peers/excerpt_madgwick9d.csv"));
    // ahrs's ecompass builds the same North-West-Up frame from acc and mag.
    let q0 = initial_orientation(Some(series.samples[0].acc), series.mag_at(0));
    assert!(
        distance(&q0, &peer[0].1) < 1e-12,
        "q0 {q0:?} vs {:?}",
        peer[0].1
    );
    let ours = madgwick_like_ahrs(&series, 0.041, true, peer[0].1);
    assert_agrees(&ours, &peer, MADGWICK_TOLERANCE, "madgwick 9D excerpt");
}

/// The excerpt's own median step, the Ts the peer run used (manifest.toml).
const EXCERPT_TS: f64 = 0.0034999999999989484;
/// The whole trials' median step.
const TRIAL_TS: f64 = 0.003500000000002501;

#[test]
fn vqf_6d_matches_the_vqf_package_on_the_excerpt() {
    let peer = read_peer(&fixtures().join("peers/excerpt_vqf6d.csv"));
    assert_agrees(
        &vqf_run(&excerpt(), EXCERPT_TS, false),
        &peer,
        VQF_TOLERANCE,
        "vqf 6D excerpt",
    );
}

#[test]
fn vqf_9d_matches_the_vqf_package_on_the_excerpt() {
    let peer = read_peer(&fixtures().join("peers/excerpt_vqf9d.csv"));
    assert_agrees(
        &vqf_run(&excerpt(), EXCERPT_TS, true),
        &peer,
        VQF_TOLERANCE,
        "vqf 9D excerpt",
    );
}

const TRIALS: [(&str, &str); 5] = [
    ("02", "02_undisturbed_slow_rotation_B"),
    ("07", "07_undisturbed_fast_rotation_B"),
    ("16", "16_undisturbed_fast_translation_B"),
    ("25", "25_disturbed_tapping_B"),
    ("31", "31_disturbed_stationary_magnet_D"),
];

fn for_each_trial(check: impl Fn(&str, &ImuSeries)) {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared(
            "../shared/data/broad not found (set SKELFUSE_SHARED); the excerpt tests still ran",
        );
        return;
    };
    for (prefix, folder) in TRIALS {
        let series =
            read_imu_csv(&shared.join("data/broad").join(folder).join("imu.csv")).expect("trial");
        check(prefix, &series);
    }
}

#[test]
fn madgwick_matches_ahrs_over_whole_trials() {
    for_each_trial(|prefix, series| {
        for (name, beta, mag) in [("madgwick6d", 0.033, false), ("madgwick9d", 0.041, true)] {
            let peer = read_peer(&fixtures().join(format!("peers/{prefix}_{name}.csv")));
            let ours = madgwick_like_ahrs(series, beta, mag, peer[0].1);
            assert_agrees(
                &ours,
                &peer,
                MADGWICK_TOLERANCE,
                &format!("{name} trial {prefix}"),
            );
        }
    });
}

#[test]
fn vqf_matches_the_vqf_package_over_whole_trials() {
    for_each_trial(|prefix, series| {
        for (name, mag) in [("vqf6d", false), ("vqf9d", true)] {
            let peer = read_peer(&fixtures().join(format!("peers/{prefix}_{name}.csv")));
            let ours = vqf_run(series, TRIAL_TS, mag);
            assert_agrees(
                &ours,
                &peer,
                VQF_TOLERANCE,
                &format!("{name} trial {prefix}"),
            );
        }
    });
}
