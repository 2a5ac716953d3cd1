//! `skelfuse fuse <walk session> --out DIR --events` as a user runs it:
//! events.csv has the gait events the library detects on the same session,
//! in the documented columns, and report.md has the gait section.

mod truth_support;
use truth_support::shared_session;

use std::path::Path;
use std::process::Command;

use skelfuse::events::contacts::ContactSettings;
use skelfuse::events::gait::GaitKind;
use skelfuse::pipeline::gait::session_gait;
use skelfuse::pipeline::{fuse, FuseOptions};
use skelfuse::session::read_session;

/// events.csv writes times with full precision; the library's times are
/// the same computation, so only float formatting separates them.
const SAME_TIME_S: f64 = 1e-9;

/// `skelfuse fuse DIR --out OUT --events EXTRA...`, which must succeed;
/// returns events.csv.
fn fuse_events(dir: &Path, out: &Path, extra: &[&str]) -> String {
    let run = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .arg("fuse")
        .arg(dir)
        .arg("--out")
        .arg(out)
        .arg("--events")
        .args(extra)
        .output()
        .expect("run skelfuse");
    assert!(
        run.status.success(),
        "fuse failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    std::fs::read_to_string(out.join("events.csv")).expect("events.csv")
}

#[test]
fn fuse_events_writes_the_gait_events_and_section() {
    let Some(dir) = shared_session("walk_cmu131_01") else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("out");
    let text = fuse_events(&dir, &out, &[]);

    // The columns the spec and the events.csv notes name, built here.
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let flexion = [
        "right_knee_flexion_deg",
        "left_knee_flexion_deg",
        "right_elbow_flexion_deg",
        "left_elbow_flexion_deg",
    ];
    let mut expected: Vec<String> = ["time_s", "kind", "sensor", "peak_acc_m_s2"]
        .map(String::from)
        .to_vec();
    expected.extend(flexion.iter().map(|c| c.to_string()));
    expected.extend(flexion.iter().map(|c| c.replace("_deg", "_velocity_dps")));
    assert_eq!(&header[..12], expected.as_slice(), "{header:?}");
    assert!(
        (header.len() - 12) % 3 == 0 && header[12].ends_with("_x"),
        "joint positions follow: {header:?}"
    );

    // Gait rows: (time, kind, sensor), each with every column.
    let mut rows: Vec<(f64, String, String)> = Vec::new();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), header.len(), "{line}");
        if cells[1] == "initial_contact" || cells[1] == "toe_off" {
            let t: f64 = cells[0].parse().expect("time");
            // The knee angles are known at a gait event (the fusion covers
            // the motion phase).
            let knee: f64 = cells[4].parse().expect("right knee flexion");
            assert!(knee.is_finite(), "{line}");
            rows.push((t, cells[1].to_string(), cells[2].to_string()));
        }
    }

    // The library on the same session, with the defaults `fuse` uses.
    let session = read_session(&dir).expect("session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let legs = session_gait(&session, &output, &ContactSettings::default());
    let mut library: Vec<(f64, String, String)> = legs
        .iter()
        .flat_map(|leg| {
            leg.events.iter().map(|e| {
                let kind = match e.kind {
                    GaitKind::InitialContact => "initial_contact",
                    GaitKind::ToeOff => "toe_off",
                };
                (e.time_s, kind.to_string(), leg.sensor.clone())
            })
        })
        .collect();
    library.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        library.iter().any(|e| e.1 == "initial_contact")
            && library.iter().any(|e| e.1 == "toe_off"),
        "the walk has both kinds: {library:?}"
    );
    assert_eq!(rows.len(), library.len(), "{rows:?}\nvs\n{library:?}");
    for (row, lib) in rows.iter().zip(&library) {
        assert!((row.0 - lib.0).abs() < SAME_TIME_S, "{row:?} vs {lib:?}");
        assert_eq!((&row.1, &row.2), (&lib.1, &lib.2));
    }

    // The report's gait section names each leg with contacts.
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(report.contains("## Gait"), "{report}");
    for leg in legs.iter().filter(|l| !l.events.is_empty()) {
        assert!(
            report.contains(&leg.sensor),
            "{} in the gait section",
            leg.sensor
        );
    }
}

/// `fuse --events --kick` on the kick session adds the library's ball
/// contacts; without `--kick` there are none (a fast swing is a kick only
/// when the user says the trial is one).
#[test]
fn fuse_kick_writes_the_ball_contacts() {
    use skelfuse::events::kicks::KickSettings;
    use skelfuse::pipeline::gait::ball_contact_rows;
    let Some(dir) = shared_session("kick_cmu11_01") else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let ball_rows = |extra: &[&str]| -> Vec<(f64, String)> {
        let out = tmp.path().join(format!("out{}", extra.len()));
        let text = fuse_events(&dir, &out, extra);
        text.lines()
            .skip(1)
            .map(|l| l.split(',').collect::<Vec<_>>())
            .filter(|c| c[1] == "ball_contact")
            .map(|c| (c[0].parse().expect("time"), c[2].to_string()))
            .collect()
    };
    assert!(ball_rows(&[]).is_empty());
    let written = ball_rows(&["--kick"]);
    let session = read_session(&dir).expect("session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let library = ball_contact_rows(&session, &output, &KickSettings::default());
    assert!(!library.is_empty(), "the kick has ball contacts");
    assert_eq!(written.len(), library.len(), "{written:?}");
    for (w, l) in written.iter().zip(&library) {
        assert!((w.0 - l.event.time_s).abs() < SAME_TIME_S, "{w:?} vs {l:?}");
        assert_eq!(w.1, l.event.sensor);
    }
}

/// `--impact-sensor` chooses where impacts are looked for: the rows are the
/// library's detection with those sensors and that threshold, on them only.
#[test]
fn fuse_impacts_on_the_chosen_sensors() {
    use skelfuse::events::EventSettings;
    use skelfuse::pipeline::session_events;
    let Some(dir) = shared_session("kick_cmu11_01") else {
        return;
    };
    let tmp = tempfile::tempdir().expect("temp dir");
    let out = tmp.path().join("out");
    // 2 g: the torso and the right forearm spike past it on landings and
    // kicks, so there is something to find on both.
    let threshold = "19.6133";
    let text = fuse_events(
        &dir,
        &out,
        &[
            "--impact-sensor",
            "T",
            "--impact-sensor",
            "RF",
            "--impact-threshold",
            threshold,
        ],
    );
    let written: Vec<(f64, String)> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[1] == "impact")
        .map(|c| (c[0].parse().expect("time"), c[2].to_string()))
        .collect();
    let session = read_session(&dir).expect("session");
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse");
    let settings = EventSettings {
        impact_threshold_m_s2: threshold.parse().expect("threshold"),
        impact_sensors: vec!["T".into(), "RF".into()],
        ..EventSettings::default()
    };
    let library: Vec<(f64, String)> = session_events(&session, &output, &settings)
        .into_iter()
        .filter(|r| r.event.kind.as_str() == "impact")
        .map(|r| (r.event.time_s, r.event.sensor))
        .collect();
    for sensor in ["T", "RF"] {
        assert!(
            written.iter().any(|w| w.1 == sensor),
            "no impact on {sensor}: {written:?}"
        );
    }
    assert!(
        written.iter().all(|w| w.1 == "T" || w.1 == "RF"),
        "{written:?}"
    );
    assert_eq!(written.len(), library.len(), "{written:?}\nvs\n{library:?}");
    for (w, l) in written.iter().zip(&library) {
        assert!((w.0 - l.0).abs() < SAME_TIME_S, "{w:?} vs {l:?}");
        assert_eq!(w.1, l.1);
    }
}
