//! The BROAD benchmark figures of our filters, through the same library path
//! as `skelfuse orient` + `eval-orientation`, against the peer figures of
//! ../shared/data/broad/README.md (measured there with the Python packages,
//! printed to two decimals). Needs ../shared; skips with a message without it.

use nalgebra::UnitQuaternion;

use skelfuse::eval::orientation::{orientation_errors, pair_by_row};
use skelfuse::imu::median_rate_hz;
use skelfuse::orientation::vqf::enu_to_nwu;
use skelfuse::orientation::{madgwick, orient_all_with_mag, vqf, FilterSettings};
use skelfuse::results::quaternion_csv::read_quaternion_csv;
use skelfuse::session::{read_imu_csv, shared_data_dir, skip_without_shared};

const TRIALS: [&str; 5] = [
    "02_undisturbed_slow_rotation_B",
    "07_undisturbed_fast_rotation_B",
    "16_undisturbed_fast_translation_B",
    "25_disturbed_tapping_B",
    "31_disturbed_stationary_magnet_D",
];

/// total / heading / inclination RMSE per trial, from the data README.
type PeerRow = [[f64; 3]; 5];
const AHRS_6D_0033: PeerRow = [
    [2.17, 2.08, 0.61],
    [6.95, 6.65, 2.05],
    [8.09, 6.90, 4.22],
    [10.06, 9.87, 1.92],
    [2.74, 0.71, 2.64],
];
const AHRS_9D_0041: PeerRow = [
    [1.72, 1.59, 0.65],
    [7.35, 6.95, 2.38],
    [9.62, 8.82, 3.86],
    [3.89, 3.57, 1.55],
    [2.26, 0.82, 2.11],
];
const AHRS_9D_012: PeerRow = [
    [1.67, 1.41, 0.89],
    [4.51, 3.89, 2.27],
    [4.41, 3.27, 2.97],
    [3.33, 1.86, 2.76],
    [4.50, 3.26, 3.10],
];
const VQF_6D: PeerRow = [
    [0.63, 0.46, 0.43],
    [1.55, 1.17, 1.02],
    [0.66, 0.38, 0.54],
    [1.74, 1.70, 0.38],
    [3.05, 2.83, 1.14],
];
const VQF_9D: PeerRow = [
    [1.38, 1.31, 0.43],
    [1.75, 1.43, 1.02],
    [0.74, 0.51, 0.54],
    [1.62, 1.57, 0.38],
    [3.21, 3.00, 1.14],
];

/// Half a unit of the peer table's last printed digit, plus rounding slack.
const TOLERANCE_DEG: f64 = 0.0051;

fn madgwick(beta: f64, mag: bool) -> impl Fn(f64) -> FilterSettings {
    move |_| {
        FilterSettings::Madgwick(madgwick::Settings {
            beta,
            use_magnetometer: mag,
            ..madgwick::Settings::default()
        })
    }
}

fn vqf(mag: bool) -> impl Fn(f64) -> FilterSettings {
    move |rate_hz| {
        let mut s = vqf::Settings::new(rate_hz);
        s.use_magnetometer = mag;
        FilterSettings::Vqf(s)
    }
}

fn check(
    name: &str,
    settings: impl Fn(f64) -> FilterSettings,
    heading_align: bool,
    peer: &PeerRow,
) {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared(&format!(
            "{name}: ../shared/data/broad not found (set SKELFUSE_SHARED)"
        ));
        return;
    };
    for (trial, expected) in TRIALS.iter().zip(peer) {
        let dir = shared.join("data/broad").join(trial);
        let series = read_imu_csv(&dir.join("imu.csv")).expect("imu");
        let samples = &series.samples;
        let truth = read_quaternion_csv(&dir.join("truth.csv")).expect("truth");
        let rate = median_rate_hz(samples).expect("rate");
        let mut filter = settings(rate).build();
        let estimate: Vec<Option<UnitQuaternion<f64>>> =
            orient_all_with_mag(filter.as_mut(), series.with_mag())
                .into_iter()
                .map(Some)
                .collect();
        let times: Vec<f64> = samples.iter().map(|s| s.time_s).collect();
        let paired = pair_by_row(
            (&times, &estimate),
            (&truth.time_s, &truth.rotation),
            &truth.movement,
            enu_to_nwu().inverse(),
            1e-9,
        )
        .expect("paired");
        let e = orientation_errors(&paired, heading_align).expect("movement samples");
        let ours = [e.total_deg, e.heading_deg, e.inclination_deg];
        eprintln!(
            "{name} {}: {:.2} / {:.2} / {:.2} (peer {:?})",
            &trial[..2],
            ours[0],
            ours[1],
            ours[2],
            expected
        );
        for (o, p) in ours.iter().zip(expected) {
            assert!(
                (o - p).abs() <= TOLERANCE_DEG,
                "{name} {trial}: ours {ours:?}, peer {expected:?}"
            );
        }
    }
}

#[test]
fn madgwick_6d_reproduces_ahrs() {
    check(
        "madgwick 6D β=0.033",
        madgwick(0.033, false),
        true,
        &AHRS_6D_0033,
    );
}

#[test]
fn madgwick_9d_reproduces_ahrs() {
    check(
        "madgwick 9D β=0.041",
        madgwick(0.041, true),
        false,
        &AHRS_9D_0041,
    );
    check(
        "madgwick 9D β=0.12",
        madgwick(0.12, true),
        false,
        &AHRS_9D_012,
    );
}

#[test]
fn vqf_reproduces_the_vqf_package() {
    check("vqf 6D", vqf(false), true, &VQF_6D);
    check("vqf 9D", vqf(true), false, &VQF_9D);
}
