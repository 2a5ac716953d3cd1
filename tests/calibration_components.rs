//! Calibration components against a known answer on the shared sessions:
//! each sensor's gyroscope bias as the plank measures it against the
//! simulator's true bias (truth.json), and each fitted hinge's bones.

use skelfuse::calibration::plank::gyro_bias_at_rest;
use skelfuse::pipeline::{session_times, synchronise_session};
use skelfuse::session::{read_session, shared_session_dir};

/// How close a recovered gyro bias must be to the true one, °/s.
const BIAS_TOLERANCE_DPS: f64 = 0.1;

#[test]
fn the_plank_recovers_every_sensors_gyro_bias_within_a_tenth_of_a_degree_per_second() {
    for name in ["kick_cmu11_01", "walk_cmu131_01"] {
        let Some(dir) = shared_session_dir(name) else {
            continue;
        };
        let session = read_session(&dir).expect("session");
        let sync = synchronise_session(&session).expect("sync");
        let times = session_times(&session, &sync);
        let plank = session.manifest.calibration.plank.expect("plank interval");
        let truth: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.with_extension("truth").join("truth.json"))
                .expect("truth.json"),
        )
        .expect("json");
        for (recording, t) in session.imus.iter().zip(&times) {
            let bias =
                gyro_bias_at_rest(t, &recording.series.samples, (plank.start_s, plank.end_s))
                    .expect("samples on the plank");
            let errors = &truth["sensors"][&recording.name]["errors"];
            let true_bias: Vec<f64> = (0..3)
                .map(|k| errors["gyr_bias_rad_s"][k].as_f64().expect("bias"))
                .collect();
            let error_dps = (0..3)
                .map(|k| (bias[k] - true_bias[k]).powi(2))
                .sum::<f64>()
                .sqrt()
                .to_degrees();
            eprintln!(
                "{name} {}: bias {:.3} °/s, error {error_dps:.4} °/s",
                recording.name,
                bias.norm().to_degrees()
            );
            assert!(
                error_dps < BIAS_TOLERANCE_DPS,
                "{name} {}: {error_dps} °/s off",
                recording.name
            );
        }
    }
}
