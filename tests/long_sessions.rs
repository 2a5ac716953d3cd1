//! Twenty-minute and one-hour sessions with the protocol's jumps at the start only and
//! crystal-clock drifts of tens of ppm (the simulator's `realistic`
//! preset): without the clocks from the motion (`sync::motion`) the streams
//! end up to 100 ms apart, and without the camera aid the 6-axis headings
//! wander by tens of degrees. Asserted: every device's clock map against
//! the truth over the whole recording, and every joint's fused RMSE, on the
//! synthetic walk and CMU 11_01 always and on CMU 131_01 with the shared
//! data.

mod report_support;
mod sim_support;
mod truth_support;

use std::path::Path;

use nalgebra::{Quaternion, UnitQuaternion};

use report_support::{fuse_cli as fuse, read_report, scores};
use sim_support::{shared_mocap, synthetic_clip};
use skelfuse::mocap::asf_amc::read_asf_amc;
use skelfuse::mocap::bvh::read_bvh;
use skelfuse::mocap::clip::MotionClip;
use skelfuse::pipeline::synchronise_session;
use skelfuse::session::read_session;
use skelfuse::sim::{write_session, Preset, SimSettings};
use skelfuse::sync::ClockMap;
use truth_support::{csv_columns, truth_orientations};

const MINUTES_20: f64 = 1200.0;
const MINUTES_60: f64 = 3600.0;

/// A device's true clock: `own = offset + (1 + drift) true`.
#[derive(Debug, Clone, Copy)]
struct TrueClock {
    offset_s: f64,
    rate: f64,
}

impl TrueClock {
    fn own(&self, true_s: f64) -> f64 {
        self.offset_s + self.rate * true_s
    }
}

fn true_clocks(session: &Path) -> Vec<(String, TrueClock)> {
    let path = session.with_extension("truth").join("truth.json");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("truth.json")).expect("json");
    json["clocks"]
        .as_object()
        .expect("clocks")
        .iter()
        .map(|(name, c)| {
            let clock = TrueClock {
                offset_s: c["offset_s"].as_f64().expect("offset"),
                rate: 1.0 + c["drift_ppm"].as_f64().expect("drift") * 1e-6,
            };
            (name.clone(), clock)
        })
        .collect()
}

/// The spread, ms, between the devices' session times of one true
/// instant, at the start and at the end of the recording (each error is
/// linear in time, so its ends are its extremes), with each device's error
/// at the end.
fn clock_spread_ms(session: &Path, motion_s: f64) -> (f64, f64, Vec<(String, f64)>) {
    let clocks = true_clocks(session);
    let sync = synchronise_session(&read_session(session).expect("read")).expect("sync");
    let truth = |name: &str| clocks.iter().find(|(n, _)| n == name).expect("clock").1;
    let session_clock = truth(&sync.clock);
    let mut maps: Vec<(String, ClockMap)> = sync
        .sensors
        .iter()
        .map(|s| (s.name.clone(), s.map))
        .collect();
    maps.push((
        "kinect".to_owned(),
        sync.kinect.as_ref().expect("kinect").map,
    ));
    let error_at = |t: f64| -> Vec<(String, f64)> {
        maps.iter()
            .map(|(name, map)| {
                let seen = map.to_session(truth(name).own(t));
                (name.clone(), (seen - session_clock.own(t)) * 1e3)
            })
            .collect()
    };
    let spread = |errors: &[(String, f64)]| {
        let (lo, hi) = errors
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, e)| {
                (lo.min(*e), hi.max(*e))
            });
        hi - lo
    };
    // The session's true span: the truth's own clocks from T's own times.
    // The recording's true span, from the clock sensor's own first sample.
    let first = read_session(session)
        .expect("read")
        .imus
        .iter()
        .find(|r| r.name == sync.clock)
        .and_then(|r| r.series.samples.first().map(|s| s.time_s))
        .expect("clock samples");
    let start = (first - session_clock.offset_s) / session_clock.rate;
    let end = start + motion_s + 60.0;
    // The camera's map holds the tracker's smoothing lag on purpose (it
    // maps a frame to the instant of the pose it shows, see
    // `sync::session_sync`): its constant part is no clock error.
    let camera_lag_ms = error_at(start).last().expect("kinect").1;
    let relative = |mut errors: Vec<(String, f64)>| {
        if let Some(camera) = errors.last_mut() {
            camera.1 -= camera_lag_ms;
        }
        errors
    };
    let at_end = relative(error_at(end));
    (spread(&relative(error_at(start))), spread(&at_end), at_end)
}

/// The torso sensor's heading error (the twist about the camera's
/// vertical of the fused orientation against the true one), degrees: its
/// mean in each sixth of the output after `from_s`.
fn torso_heading_by_sixth(session: &Path, out: &Path, from_s: f64) -> Vec<f64> {
    let (true_time, truth) = truth_orientations(session, &["T"]);
    let names = ["T_qw", "T_qx", "T_qy", "T_qz"];
    let (time, q) = csv_columns(&out.join("orientations.csv"), &names);
    let errors: Vec<f64> = (0..time.len())
        .step_by(10)
        .filter(|&i| time[i] >= from_s && q[0][i].is_finite())
        .map(|i| {
            let fused = UnitQuaternion::from_quaternion(Quaternion::new(
                q[0][i], q[1][i], q[2][i], q[3][i],
            ));
            let k = true_time
                .partition_point(|&t| t < time[i])
                .min(true_time.len() - 1);
            let error = fused * truth[0][k].inverse();
            // The twist about y (up): the heading part of the error.
            (2.0 * error.j.atan2(error.w)).to_degrees()
        })
        .map(|e| (e + 180.0).rem_euclid(360.0) - 180.0)
        .collect();
    errors
        .chunks(errors.len().div_ceil(6).max(1))
        .map(|c| c.iter().sum::<f64>() / c.len() as f64)
        .collect()
}

/// How the session's clocks are to be found.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Sync {
    /// The protocol's five jumps, at the start only.
    Jumps,
    /// `method = "motion"`: the jump keys removed from the manifest.
    Motion,
}

/// What a case must reach: the widest spread between the streams, ms; how
/// much that spread may grow from the start to the end of the recording
/// (the drifts), ms; each joint's fused RMSE, degrees.
struct Bounds {
    spread_ms: f64,
    growth_ms: f64,
    /// The widest gap between a knee's or an elbow's two sensors, ms.
    joint_ms: f64,
    rmse_deg: [f64; 4],
}

/// The widest gap between the two sensors of a knee or an elbow among
/// `errors` (each device's clock error, ms).
fn joint_spread_ms(errors: &[(String, f64)]) -> f64 {
    let error = |name: &str| errors.iter().find(|(n, _)| n == name).map(|(_, e)| *e);
    [("RT", "RS"), ("LT", "LS"), ("RA", "RF"), ("LA", "LF")]
        .iter()
        .filter_map(|(p, d)| Some((error(p)? - error(d)?).abs()))
        .fold(0.0, f64::max)
}

fn without_jumps(session: &Path) {
    let path = session.join("session.toml");
    let text = std::fs::read_to_string(&path).expect("manifest");
    let kept: Vec<String> = text
        .lines()
        .filter(|l| !l.starts_with("jumps") && !l.starts_with("window"))
        .map(|l| l.replace("method = \"jumps\"", "method = \"motion\""))
        .collect();
    std::fs::write(&path, kept.join("\n") + "\n").expect("manifest");
}

fn check(name: &str, clip: &MotionClip, seed: u64, minutes: f64, sync: Sync, bounds: Bounds) {
    let dir = tempfile::tempdir().expect("tmp");
    let tmp = dir.path();
    let session = tmp.join(name);
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed,
        duration_s: Some(minutes),
        ..SimSettings::default()
    };
    write_session(clip, &settings, &session, &|_| {}).expect("simulate");
    if sync == Sync::Motion {
        without_jumps(&session);
    }
    let (start, end, at_end) = clock_spread_ms(&session, minutes);
    let spread = start.max(end);
    eprintln!(
        "{name} {sync:?}: clocks at the end (ms): {at_end:?}; spread {start:.2} ms at the start, {end:.2} ms at the end"
    );
    assert!(
        spread <= bounds.spread_ms,
        "{name}: streams {spread:.2} ms apart ({at_end:?})"
    );
    assert!(
        end - start <= bounds.growth_ms,
        "{name}: the spread grew by {:.2} ms",
        end - start
    );
    let joint = joint_spread_ms(&at_end);
    eprintln!("{name} {sync:?}: a joint's two sensors at most {joint:.2} ms apart");
    assert!(
        joint <= bounds.joint_ms,
        "{name}: a joint's sensors {joint:.2} ms apart"
    );
    let out = tmp.join(format!("{name}.out"));
    fuse(&session, &out, &[]);
    let report = read_report(&out);
    let fused = scores(&report, "fused");
    let kinect = scores(&report, "Kinect");
    for ((joint, rmse, c), bound) in fused.iter().zip(bounds.rmse_deg) {
        eprintln!("{name} {sync:?} {joint}: fused {rmse:.2}° (C {c:.3})");
        assert!(*rmse <= bound, "{name} {joint}: {rmse:.2}° > {bound}°");
    }
    if sync == Sync::Jumps {
        // The torso's heading held by its shoulder line over the whole
        // recording (it ran off by 50-100° in 20-60 minutes without).
        let sixths = torso_heading_by_sixth(&session, &out, 150.0);
        eprintln!("{name}: torso heading error by sixth {sixths:.1?}");
        assert!(sixths.iter().all(|e| e.abs() <= 2.0), "{name}: {sixths:?}");
    }
    for ((joint, f, _), (_, k, _)) in fused.iter().zip(&kinect) {
        assert!(
            f < k,
            "{name} {joint}: fused {f:.2}° not below the Kinect's {k:.2}°"
        );
    }
}

// The bounds are what this version reaches with a margin. Where they are
// above the 2° the project aims at, what is left is a constant offset
// from the reference stand (the synthetic right elbow -7.0°, RMSE after it
// 0.5°; the hour's left knee -1.9° and right elbow -2.8°), or, without
// jumps, the clocks: the gyros through each knee and elbow put its two
// sensors within 0.4 ms of each other, but the limbs rest on the foot
// strikes the sensors share, which time them against each other to
// 5-11 ms (the right leg 11 ms behind the chest).
// Without jumps only CMU's walk is tested: the synthetic walk is smooth
// sines without impacts, whose accelerometer norms lead each other by
// tens of milliseconds (measured: 95 ms between the widest two).
#[test]
fn twenty_minutes_of_the_synthetic_walk() {
    let bounds = Bounds {
        spread_ms: 2.5,
        growth_ms: 2.5,
        joint_ms: 1.5,
        rmse_deg: [1.6, 1.8, 8.0, 2.5],
    };
    check(
        "synthetic",
        &synthetic_clip(20.0),
        4,
        MINUTES_20,
        Sync::Jumps,
        bounds,
    );
}

/// CMU 11_01 (a kick), from the repository's assets: a second real motion
/// that every clone has.
#[test]
fn twenty_minutes_of_cmu_11_01() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/mocap");
    let clip = read_asf_amc(assets.join("11.asf"), assets.join("11_01.amc")).expect("11_01");
    let bounds = Bounds {
        spread_ms: 3.5,
        growth_ms: 3.5,
        joint_ms: 1.0,
        rmse_deg: [0.8, 0.8, 3.0, 1.5],
    };
    check("cmu11_01", &clip, 4, MINUTES_20, Sync::Jumps, bounds);
}

/// CMU 131_01 from the shared data (`None`, said, without it).
fn cmu_131_01() -> Option<MotionClip> {
    let Some(dir) = shared_mocap() else {
        skelfuse::session::skip_without_shared("the CMU clips are not there");
        return None;
    };
    Some(read_bvh(dir.join("131_01.bvh")).expect("bvh"))
}

#[test]
fn twenty_minutes_of_cmu_131_01() {
    let Some(clip) = cmu_131_01() else { return };
    let bounds = Bounds {
        spread_ms: 3.5,
        growth_ms: 3.5,
        joint_ms: 0.5,
        rmse_deg: [1.0, 1.2, 2.3, 1.2],
    };
    check("cmu131_01", &clip, 4, MINUTES_20, Sync::Jumps, bounds);
}

#[test]
fn twenty_minutes_of_cmu_131_01_without_jumps() {
    let Some(clip) = cmu_131_01() else { return };
    let bounds = Bounds {
        spread_ms: 20.0,
        growth_ms: 3.5,
        joint_ms: 1.0,
        rmse_deg: [3.0, 1.4, 2.8, 1.4],
    };
    check("cmu131_01", &clip, 4, MINUTES_20, Sync::Motion, bounds);
}

#[test]
fn an_hour_of_cmu_131_01() {
    let Some(clip) = cmu_131_01() else { return };
    let bounds = Bounds {
        spread_ms: 3.5,
        growth_ms: 3.5,
        joint_ms: 0.5,
        rmse_deg: [1.0, 3.4, 3.4, 1.2],
    };
    check("cmu131_01_hour", &clip, 5, MINUTES_60, Sync::Jumps, bounds);
}
