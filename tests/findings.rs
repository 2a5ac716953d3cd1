//! The pipeline's findings as data: what a program reads instead of the
//! report's words. On the shared walk with one sensor left out of its
//! manifest, the findings must name exactly that segment as following the
//! camera, tie the other eight through the manifest's plank, and agree with
//! themselves (a correction is applied exactly when its RMS is beyond the
//! camera's spread; a stand angle moves toward the prior, never past it;
//! each joint with both sensors gets one heading, window by window).

mod report_support;
mod truth_support;

use std::fs;

use report_support::copy_session;
use skelfuse::calibration::stand_prior::StandPrior;
use skelfuse::pipeline::findings::{CameraOnly, Finding, PlankSource};
use skelfuse::pipeline::{fuse, FuseOptions};
use skelfuse::session::read_session;
use skelfuse::skeleton::Segment;
use truth_support::shared_session;

/// The session.toml without sensor `name`'s table.
fn without_sensor(toml: &str, name: &str) -> String {
    let header = format!("[imu.sensors.{name}]");
    let mut out = String::new();
    let mut skipping = false;
    for line in toml.lines() {
        if line.trim_start().starts_with('[') {
            skipping = line.trim() == header;
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

#[test]
fn findings_name_the_missing_segment_and_agree_with_themselves() {
    let Some(shared) = shared_session("walk_cmu131_01") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    copy_session(&shared, dir.path());
    let manifest = dir.path().join("session.toml");
    let toml = fs::read_to_string(&manifest).unwrap();
    let removed = without_sensor(&toml, "LF");
    assert_ne!(removed, toml, "the manifest has an LF sensor");
    fs::write(&manifest, removed).unwrap();
    let session = read_session(dir.path()).unwrap();
    let output = fuse(&session, &FuseOptions::default(), &mut |_| {}).unwrap();
    let findings = &output.findings;

    assert_eq!(findings.first(), Some(&Finding::Synchronisation));
    let plank = findings.iter().find_map(|f| match f {
        Finding::Plank(p) => Some(p),
        _ => None,
    });
    let plank = plank.expect("a plank finding");
    assert_eq!(plank.source, PlankSource::Manifest);
    assert_eq!(plank.sensors, 8);
    let manifest_plank = session.manifest.calibration.plank.expect("a plank");
    assert_eq!(
        plank.interval_s,
        (manifest_plank.start_s, manifest_plank.end_s)
    );
    let bias = plank.gyro_bias.as_ref().expect("gyro biases removed");
    assert_eq!(bias.sensors.len(), 8);
    assert!(bias.sensors.iter().all(|(name, _)| name != "LF"));

    let camera_only = findings.iter().find_map(|f| match f {
        Finding::CameraOnly(entries) => Some(entries),
        _ => None,
    });
    let entries = camera_only.expect("a segment follows the camera");
    assert!(
        entries.contains(&CameraOnly::NoSensor(vec![Segment::LeftForearm])),
        "{entries:?}"
    );

    let mut hinge_headings = 0;
    for f in findings {
        match f {
            Finding::DriftCorrection(sensors) => {
                for d in sensors {
                    assert_eq!(d.applied, d.rms_deg > d.min_deg, "{d:?}");
                    assert!(d.max_deg >= d.rms_deg, "{d:?}");
                }
            }
            Finding::HingeHeadings(joints) => {
                // The left elbow has no forearm sensor: no hinge to share.
                let names: Vec<&str> = joints.iter().map(|j| j.joint.name).collect();
                assert_eq!(names, ["right knee", "left knee", "right elbow"]);
                for j in joints {
                    let h = &j.heading;
                    let (low, high) = h.range_deg().expect("the axes showed the heading");
                    let mean = h.mean_deg().expect("a mean");
                    assert!(low <= mean && mean <= high && high - low < 10.0, "{j:?}");
                    assert!(mean.abs() < 10.0 && h.instants > 1000, "{j:?}");
                    assert_eq!(h.relative_deg.len(), h.windows, "{j:?}");
                }
                hinge_headings += 1;
            }
            Finding::StandPrior { angles, .. } => {
                assert_eq!(angles.len(), 4);
                let prior = StandPrior::default();
                for a in angles {
                    // The posterior lies between the skeleton's angle and
                    // the prior's mean.
                    let mean = match a.joint.knee {
                        true => prior.knee_deg.0,
                        false => prior.elbow_deg.0,
                    };
                    let (low, high) = (a.measured_deg.min(mean), a.measured_deg.max(mean));
                    assert!(
                        (low..=high).contains(&a.target_deg) && a.target_deg != a.measured_deg,
                        "{a:?}"
                    );
                }
            }
            _ => {}
        }
    }
    assert_eq!(hinge_headings, 1);
    assert!(matches!(findings.last(), Some(Finding::TorsoPath(_))));

    let without = FuseOptions {
        hinge_heading: false,
        ..FuseOptions::default()
    };
    let output = fuse(&session, &without, &mut |_| {}).unwrap();
    assert!(!output
        .findings
        .iter()
        .any(|f| matches!(f, Finding::HingeHeadings(_))));
}
