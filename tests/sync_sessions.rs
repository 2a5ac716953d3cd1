//! The jump synchronisation on the two shared simulated sessions, checked
//! against their truth (truth.json clocks; tests only may read the truth).
//!
//! Error of a device = estimated minus true session time of its own time, at
//! the true jump instants (landings for the IMUs, mid-flights and landings
//! for the Kinect). Figures print with `--nocapture`.

use std::path::Path;
use std::time::Instant;

use serde_json::Value;
use skelfuse::session::{read_session, shared_data_dir, skip_without_shared, Session};
use skelfuse::skeleton::Joint;
use skelfuse::sync::{synchronise, ClockMap, SyncRequest, SyncResult, SyncSettings};

const IMU_STEP_S: f64 = 1.0 / 256.0;
const KINECT_FRAME_S: f64 = 1.0 / 30.0;

/// `clock_time = offset_s + (1 + drift_ppm 1e-6) true_time`.
#[derive(Clone, Copy)]
struct TrueClock {
    offset_s: f64,
    rate: f64,
}

impl TrueClock {
    fn of(truth: &Value, name: &str) -> TrueClock {
        let c = &truth["clocks"][name];
        TrueClock {
            offset_s: c["offset_s"].as_f64().expect("offset_s"),
            rate: 1.0 + c["drift_ppm"].as_f64().expect("drift_ppm") * 1e-6,
        }
    }
    fn own(&self, true_s: f64) -> f64 {
        self.offset_s + self.rate * true_s
    }
    fn true_time(&self, own_s: f64) -> f64 {
        (own_s - self.offset_s) / self.rate
    }
}

struct Truth {
    json: Value,
    session_clock: TrueClock,
    landings: Vec<f64>,
    mids: Vec<f64>,
}

impl Truth {
    fn read(dir: &Path, clock: &str) -> Truth {
        let text = std::fs::read_to_string(dir.join("truth.json")).expect("truth.json");
        let json: Value = serde_json::from_str(&text).expect("truth.json parses");
        let times = |key: &str| -> Vec<f64> {
            json[key]
                .as_array()
                .expect(key)
                .iter()
                .map(|v| v.as_f64().expect("a time"))
                .collect()
        };
        let landings = times("landings_session_s");
        let takeoffs = times("takeoffs_session_s");
        let mids = takeoffs
            .iter()
            .zip(&landings)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        Truth {
            session_clock: TrueClock::of(&json, clock),
            json,
            landings,
            mids,
        }
    }

    /// Estimated minus true session time of the device's own time at the
    /// session instants `at`.
    fn errors(&self, device: &str, map: &ClockMap, at: &[f64]) -> Vec<f64> {
        let clock = TrueClock::of(&self.json, device);
        at.iter()
            .map(|&s| map.to_session(clock.own(self.session_clock.true_time(s))) - s)
            .collect()
    }
}

fn request(session: &Session) -> SyncRequest<'_> {
    skelfuse::pipeline::sync_request(session)
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, e| m.max(e.abs()))
}

/// The Kinect torso track's lag behind the true torso (truth skeleton,
/// session clock), over the jumps, by the shift that best overlays them:
/// what the tracker's smoothing adds to any data-driven Kinect sync.
fn tracker_lag_s(
    session: &Session,
    truth_dir: &Path,
    truth: &Truth,
    window: (f64, f64),
) -> Option<f64> {
    let text = std::fs::read_to_string(truth_dir.join("truth_skeleton.csv")).ok()?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next()?.split(',').collect();
    let col = header.iter().position(|h| *h == "torso_y")?;
    let (mut ts, mut ys) = (Vec::new(), Vec::new());
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        ts.push(f[0].parse::<f64>().ok()?);
        ys.push(f[col].parse::<f64>().ok()?);
    }
    let interp = |t: f64| {
        let i = ts.partition_point(|&x| x < t).clamp(1, ts.len() - 1);
        let u = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
        ys[i - 1] + u * (ys[i] - ys[i - 1])
    };
    let kinect = TrueClock::of(&truth.json, "kinect");
    let track: Vec<(f64, f64)> = session
        .kinect
        .iter()
        .filter_map(|f| {
            let s = truth.session_clock.own(kinect.true_time(f.time_s));
            let y = f.position(Joint::Torso)?.y;
            (s > window.0 && s < window.1).then_some((s, y))
        })
        .collect();
    // Mean square after the median offset (the tracker's joint bias), the
    // worst 10 % (outliers) left out.
    let cost = |lag: f64| {
        let d: Vec<f64> = track.iter().map(|&(s, y)| y - interp(s - lag)).collect();
        let mut sorted = d.clone();
        sorted.sort_by(f64::total_cmp);
        let m = sorted[sorted.len() / 2];
        let mut sq: Vec<f64> = d.iter().map(|x| (x - m).powi(2)).collect();
        sq.sort_by(f64::total_cmp);
        let keep = sq.len() * 9 / 10;
        sq[..keep].iter().sum::<f64>() / keep as f64
    };
    (-200..=200)
        .map(|k| k as f64 * 0.25e-3)
        .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
}

fn check_session(name: &str) {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared(&format!(
            "{name}: ../shared not found (set SKELFUSE_SHARED)"
        ));
        return;
    };
    let dir = shared.join("data/sessions").join(name);
    let truth_dir = shared.join("data/sessions").join(format!("{name}.truth"));
    if !dir.is_dir() || !truth_dir.is_dir() {
        skip_without_shared(&format!(
            "{name}: {} or its truth is missing",
            dir.display()
        ));
        return;
    }
    let session = read_session(&dir).expect("session reads");
    let truth = Truth::read(&truth_dir, &session.manifest.imu.clock);
    let started = Instant::now();
    let result = synchronise(&request(&session), &SyncSettings::default()).expect("sync succeeds");
    let elapsed = started.elapsed();
    eprintln!(
        "== {name}: synchronise took {:.1} ms",
        elapsed.as_secs_f64() * 1e3
    );
    check_imus(&result, &truth);
    check_kinect(&session, &result, &truth, &truth_dir);
    for (device, w) in result.warnings() {
        if !matches!(w, skelfuse::sync::SyncWarning::RateNotObservable { .. }) {
            eprintln!("   warning {device}: {w}");
        }
    }
}

fn check_imus(result: &SyncResult, truth: &Truth) {
    for sensor in &result.sensors {
        let errors = truth.errors(&sensor.name, &sensor.map, &truth.landings);
        let (m, worst) = (mean(&errors), max_abs(&errors));
        let true_drift = TrueClock::of(&truth.json, &sensor.name).rate / truth.session_clock.rate;
        eprintln!(
            "   {:>3}: offset error mean {:+.3} ms, max {:.3} ms ({:.2} samples), rms residual {:.3} ms, \
             rate {} (the true map's rate is 1 {:+.1} ppm)",
            sensor.name,
            m * 1e3,
            worst * 1e3,
            worst / IMU_STEP_S,
            sensor.fit.rms_residual_s * 1e3,
            if sensor.fit.rate_fitted { "fitted" } else { "1" },
            (1.0 / true_drift - 1.0) * 1e6,
        );
        assert!(worst < IMU_STEP_S, "{}: {worst} s off", sensor.name);
        assert!(
            m.abs() < 0.5 * IMU_STEP_S,
            "{}: mean {m} s off",
            sensor.name
        );
    }
}

fn check_kinect(session: &Session, result: &SyncResult, truth: &Truth, truth_dir: &Path) {
    let kinect = result.kinect.as_ref().expect("a Kinect result");
    let at_mid = truth.errors("kinect", &kinect.map, &truth.mids);
    let at_landing = truth.errors("kinect", &kinect.map, &truth.landings);
    let window = (
        truth.landings[0] - 1.0,
        truth.landings[truth.landings.len() - 1] + 1.0,
    );
    let lag = tracker_lag_s(session, truth_dir, truth, window);
    eprintln!(
        "   kinect: offset error mean {:+.2} ms ({:+.2} frames), max {:.2} ms at mid-flights, \
         max {:.2} ms at landings; rms residual {:.2} ms; tracker lag vs truth skeleton {}",
        mean(&at_mid) * 1e3,
        mean(&at_mid) / KINECT_FRAME_S,
        max_abs(&at_mid) * 1e3,
        max_abs(&at_landing) * 1e3,
        kinect.fit.rms_residual_s * 1e3,
        lag.map_or("n/a".to_owned(), |l| format!("{:+.1} ms", l * 1e3)),
    );
    for (j, k) in kinect.events.iter().enumerate() {
        if let Some(k) = k {
            eprintln!(
                "     jump {j}: apex {:.4} s, {} frames ({} rejected), curvature {:.2} m/s^2",
                k.apex_s, k.frames_used, k.frames_rejected, k.curvature_m_s2
            );
        }
    }
    assert!(
        max_abs(&at_mid) < 0.6 * KINECT_FRAME_S,
        "kinect: {at_mid:?}"
    );
    if let Some(lag) = lag {
        // What is left once the tracker's own lag is accounted for.
        let residual = mean(&at_mid) + lag;
        eprintln!(
            "   kinect: error net of the tracker lag {:+.2} ms",
            residual * 1e3
        );
        assert!(
            residual.abs() < 0.15 * KINECT_FRAME_S,
            "kinect net of lag: {residual}"
        );
    }
}

#[test]
fn sync_kick_cmu11_01() {
    check_session("kick_cmu11_01");
}

#[test]
fn sync_walk_cmu131_01() {
    check_session("walk_cmu131_01");
}
