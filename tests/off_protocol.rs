//! Recordings that stray from the protocol, made by hand from the shared
//! kick session the way real ones do: a jump one device did not catch (a
//! radio drop-out, the camera losing the body) or that nobody made, no plank
//! step, the session clock's sensor dying, an impossible sample, a short
//! hole during fast motion. Each must fuse, cover at least 95 % of the
//! motion the clean session scores, keep every joint within 1.5 × its clean
//! RMSE + 1°, and say in the report what it found. Needs ../shared; skips
//! with a message without it.

mod report_support;
mod truth_support;

use std::fs;
use std::path::{Path, PathBuf};

use report_support::{copy_session, fuse_cli, read_report};
use serde_json::Value;
use skelfuse::pipeline::synchronise_session;
use skelfuse::session::read_session;
use skelfuse::sync::SyncResult;
use truth_support::shared_session;

const SESSION: &str = "kick_cmu11_01";

/// Rewrites the data rows of a CSV file: `edit` gets each row's time and
/// fields and says whether to keep it.
fn edit_rows(path: &Path, mut edit: impl FnMut(f64, &mut Vec<String>) -> bool) {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let mut out = vec![lines.next().unwrap().to_string()];
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        let t: f64 = fields[0].parse().unwrap();
        if edit(t, &mut fields) {
            out.push(fields.join(","));
        }
    }
    fs::write(path, out.join("\n") + "\n").unwrap();
}

/// The clean session's synchronisation: where the jumps are on each clock.
struct Clean {
    dir: PathBuf,
    sync: SyncResult,
    scores: Vec<(String, f64, usize)>,
}

impl Clean {
    fn new() -> Option<Self> {
        let dir = shared_session(SESSION)?;
        let session = read_session(&dir).unwrap();
        let sync = synchronise_session(&session).unwrap();
        let out = tempfile::tempdir().unwrap();
        fuse_cli(&dir, out.path(), &[]);
        let scores = fused_scores(&read_report(out.path()));
        Some(Self { dir, sync, scores })
    }

    /// Sensor `name`'s own time of the session instant `t`.
    fn own_time(&self, name: &str, t: f64) -> f64 {
        let map = self.sync.sensor(name).unwrap().map;
        (t - map.offset_s) / map.rate
    }

    /// The camera's own time of the session instant `t`.
    fn camera_time(&self, t: f64) -> f64 {
        let map = self.sync.kinect.as_ref().unwrap().map;
        (t - map.offset_s) / map.rate
    }

    /// Removes sensor `name`'s samples within `half_s` of the session
    /// instant `t`.
    fn cut_sensor(&self, dir: &Path, name: &str, t: f64, half_s: f64) {
        let own = self.own_time(name, t);
        edit_rows(&dir.join(format!("imu/{name}.csv")), |time, _| {
            (time - own).abs() > half_s
        });
    }

    /// Removes the camera frames within `half_s` of the session instant `t`
    /// (the body lost).
    fn cut_camera(&self, dir: &Path, t: f64, half_s: f64) {
        let own = self.camera_time(t);
        edit_rows(&dir.join("kinect.csv"), |time, _| {
            (time - own).abs() > half_s
        });
    }

    fn sensors(&self) -> Vec<String> {
        self.sync.sensors.iter().map(|s| s.name.clone()).collect()
    }

    /// The third jump's flight, session clock: (landing, mid-flight).
    fn third_jump(&self) -> (f64, f64) {
        (
            self.sync.landings_session_s[2],
            self.sync.mid_flights_session_s[2],
        )
    }
}

/// (column, RMSE, samples) of the fused angles in report.json.
fn fused_scores(report: &Value) -> Vec<(String, f64, usize)> {
    report["methods"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["name"] == "fused")
        .unwrap()["scores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["column"].as_str().unwrap().to_string(),
                s["rmse_deg"].as_f64().unwrap_or(f64::NAN),
                s["samples"].as_u64().unwrap_or(0) as usize,
            )
        })
        .collect()
}

/// Fuses a damaged copy made by `damage`, checks coverage and accuracy
/// against the clean run, and returns report.md for the test's own checks.
fn fuse_damaged(clean: &Clean, label: &str, damage: impl FnOnce(&Path)) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("session");
    copy_session(&clean.dir, &dir);
    damage(&dir);
    let out = tmp.path().join("out");
    fuse_cli(&dir, &out, &[]);
    let scores = fused_scores(&read_report(&out));
    for ((column, rmse, samples), (_, clean_rmse, clean_samples)) in
        scores.iter().zip(&clean.scores)
    {
        let bound = 1.5 * clean_rmse + 1.0;
        eprintln!("{label}: {column}: {rmse:.2}° (clean {clean_rmse:.2}°), {samples} of {clean_samples} samples");
        assert!(
            *rmse <= bound,
            "{label}: {column}: {rmse:.2}° > {bound:.2}° (clean {clean_rmse:.2}°)"
        );
        assert!(
            *samples as f64 >= 0.95 * *clean_samples as f64,
            "{label}: {column}: {samples} of the clean {clean_samples} samples scored"
        );
    }
    fs::read_to_string(out.join("report.md")).unwrap()
}

#[test]
fn no_plank_step_ties_each_sensor_to_the_camera() {
    let Some(clean) = Clean::new() else { return };
    let report = fuse_damaged(&clean, "no plank", |dir| {
        let path = dir.join("session.toml");
        let text = fs::read_to_string(&path).unwrap();
        let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("plank")).collect();
        fs::write(&path, kept.join("\n") + "\n").unwrap();
    });
    assert!(
        report.contains("## Sensors tied to the camera (no plank)"),
        "{report}"
    );
    assert!(
        report.contains("gyro biases measured over the stand"),
        "{report}"
    );
}

/// The session instant of sensor `name`'s fastest turn during the motion
/// (between `from_s` and `to_s`), from its file.
fn fastest_turn(clean: &Clean, dir: &Path, name: &str, from_s: f64, to_s: f64) -> f64 {
    let map = clean.sync.sensor(name).unwrap().map;
    let mut best = (f64::NEG_INFINITY, f64::NAN);
    edit_rows(&dir.join(format!("imu/{name}.csv")), |t, fields| {
        let session_t = map.to_session(t);
        let rate: f64 = fields[4..7]
            .iter()
            .map(|v| v.parse::<f64>().unwrap().powi(2))
            .sum();
        if (from_s..to_s).contains(&session_t) && rate > best.0 {
            best = (rate, session_t);
        }
        true
    });
    best.1
}

#[test]
fn impossible_readings_are_gaps_named_in_the_report() {
    let Some(clean) = Clean::new() else { return };
    let motion = clean.sync.landings_session_s[4] + 1.0;
    let report = fuse_damaged(&clean, "impossible readings", |dir| {
        // One accelerometer reading of 3000 m/s² and one of 1e308, a
        // second apart, during the motion of the right forearm.
        let at = [motion + 10.0, motion + 11.0].map(|t| clean.own_time("RF", t));
        let mut done = [false; 2];
        edit_rows(&dir.join("imu/RF.csv"), |t, fields| {
            for (k, (&own, value)) in at.iter().zip(["3000", "1e308"]).enumerate() {
                if !done[k] && t >= own {
                    fields[1] = value.to_string();
                    done[k] = true;
                }
            }
            true
        });
    });
    assert!(
        report.contains("## Impossible readings set aside"),
        "{report}"
    );
    assert!(
        report.contains("column acc_x: 3000 m/s² is past the sensor's full scale"),
        "{report}"
    );
    assert!(
        report.contains("column acc_x: 1e308 m/s² is past the sensor's full scale"),
        "{report}"
    );
}

#[test]
fn a_short_hole_in_fast_motion_is_bridged() {
    let Some(clean) = Clean::new() else { return };
    let motion = clean.sync.landings_session_s[4] + 1.0;
    fuse_damaged(&clean, "200 ms hole", |dir| {
        let at = fastest_turn(&clean, dir, "RF", motion, motion + 20.0);
        clean.cut_sensor(dir, "RF", at, 0.1);
    });
}

#[test]
fn a_jump_one_sensor_missed_is_left_out() {
    let Some(clean) = Clean::new() else { return };
    let (landing, _) = clean.third_jump();
    let report = fuse_damaged(&clean, "RA missed a jump", |dir| {
        clean.cut_sensor(dir, "RA", landing, 0.6);
    });
    assert!(report.contains("RA: jump 2: no landing found"), "{report}");
}

#[test]
fn a_jump_the_clock_sensor_missed_is_left_out() {
    let Some(clean) = Clean::new() else { return };
    let (landing, _) = clean.third_jump();
    let report = fuse_damaged(&clean, "T missed a jump", |dir| {
        clean.cut_sensor(dir, "T", landing, 0.6);
    });
    assert!(
        report.contains("the manifest announces 5 jumps; the clock sensor shows 4"),
        "{report}"
    );
}

#[test]
fn a_jump_the_camera_missed_is_left_out() {
    let Some(clean) = Clean::new() else { return };
    let (_, mid_flight) = clean.third_jump();
    let report = fuse_damaged(&clean, "the camera lost a jump", |dir| {
        clean.cut_camera(dir, mid_flight, 0.8);
    });
    assert!(
        report.contains("kinect: jump 2: no landing found"),
        "{report}"
    );
}

#[test]
fn a_jump_nobody_made_is_left_out() {
    let Some(clean) = Clean::new() else { return };
    let (landing, mid_flight) = clean.third_jump();
    let report = fuse_damaged(&clean, "four jumps of five", |dir| {
        for name in clean.sensors() {
            clean.cut_sensor(dir, &name, landing, 0.6);
        }
        clean.cut_camera(dir, mid_flight, 0.8);
    });
    assert!(
        report.contains("the manifest announces 5 jumps; the clock sensor shows 4"),
        "{report}"
    );
}

#[test]
fn the_output_goes_on_when_the_clock_sensor_dies() {
    let Some(clean) = Clean::new() else { return };
    let report = fuse_damaged(&clean, "T dead at 60 %", |dir| {
        let path = dir.join("imu/T.csv");
        let (mut first, mut last) = (f64::NAN, f64::NAN);
        edit_rows(&path, |t, _| {
            first = first.min(t);
            last = last.max(t);
            true
        });
        let dies = first + 0.6 * (last - first);
        edit_rows(&path, |t, _| t < dies);
    });
    assert!(
        report.contains("T (torso): its recording stops at"),
        "{report}"
    );
}

/// `[sync] method = "motion"`: the jump keys removed, the clocks found from
/// the motion alone (`sync::motion`, its fine windows an eighth of the
/// recording). Measured: the arms within 2 ms of the jump sync, the right
/// leg 2 ms, the left thigh and shank 16 and 18 ms; fused RMSE 1.72 / 2.32
/// / 0.83 / 1.56° against the jumps' 1.87 / 1.01 / 0.97 / 0.87°, every
/// joint within the 3° the project asks of a session without jumps.
#[test]
fn a_session_without_jumps_is_synchronised_by_its_motion() {
    let Some(clean) = Clean::new() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("session");
    copy_session(&clean.dir, &dir);
    let path = dir.join("session.toml");
    let text = fs::read_to_string(&path).unwrap();
    let kept: Vec<String> = text
        .lines()
        .filter(|l| !l.starts_with("jumps") && !l.starts_with("window"))
        .map(|l| l.replace("method = \"jumps\"", "method = \"motion\""))
        .collect();
    fs::write(&path, kept.join("\n") + "\n").unwrap();
    let motion = synchronise_session(&read_session(&dir).unwrap()).unwrap();
    assert!(motion.landings_session_s.is_empty());
    let middle = clean.sync.landings_session_s[4] + 20.0;
    for (by_motion, by_jumps) in motion.sensors.iter().zip(&clean.sync.sensors) {
        let own = by_jumps.map.to_own(middle);
        let apart_ms = (by_motion.map.to_session(own) - middle).abs() * 1e3;
        eprintln!("{}: {apart_ms:.1} ms from the jump sync", by_motion.name);
        assert!(apart_ms < 25.0, "{}: {apart_ms:.1} ms", by_motion.name);
    }
    let out = tmp.path().join("out");
    fuse_cli(&dir, &out, &[]);
    let report = fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("no jumps: the offsets rest on the motion alone"),
        "{report}"
    );
    for ((joint, rmse, _), (_, clean_rmse, _)) in
        fused_scores(&read_report(&out)).iter().zip(&clean.scores)
    {
        eprintln!("{joint}: {rmse:.2}° without jumps, {clean_rmse:.2}° with");
        assert!(*rmse <= 3.0, "{joint}: {rmse:.2}°");
    }
}
