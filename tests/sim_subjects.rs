//! The `varied` preset's subjects and the n-pose stand: the stand angles the
//! truth reports follow from the drawn flexion and carrying angle by their
//! geometry, the manifest says which stand was held, and the other presets
//! do not carry the new draws.

mod sim_support;

use serde_json::Value;
use sim_support::synthetic_clip;
use skelfuse::session::{read_session, StandPose};
use skelfuse::sim::{write_session, Preset, SimSettings};

fn truth(preset: Preset, stand_pose: StandPose, seed: u64) -> (Value, Option<StandPose>) {
    let clip = synthetic_clip(4.0);
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("s");
    let settings = SimSettings {
        preset,
        seed,
        duration_s: Some(6.0),
        stand_pose,
        ..SimSettings::default()
    };
    write_session(&clip, &settings, &dir, &|_| {}).unwrap();
    let text = std::fs::read_to_string(tmp.path().join("s.truth/truth.json")).unwrap();
    let pose = read_session(&dir).unwrap().manifest.calibration.stand_pose;
    (serde_json::from_str(&text).unwrap(), pose)
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

#[test]
fn a_varied_subject_stands_with_its_flexion_and_carrying_angle_apart() {
    for (pose, knee, elbow) in [
        (StandPose::Neutral, (-5.0, 6.0), (0.0, 15.0)),
        (StandPose::NPose, (-5.0, 1.0), (-5.0, 2.0)),
    ] {
        let (t, manifest_pose) = truth(Preset::Varied, pose, 5);
        assert_eq!(manifest_pose, Some(pose));
        let sp = &t["stand_pose"];
        let drawn = &sp["drawn_deg"];
        for side in ["right", "left"] {
            let k = num(&drawn[format!("{side}_knee_deg")]);
            let f = num(&drawn[format!("{side}_elbow_deg")]);
            let c = num(&drawn[format!("{side}_elbow_carrying_deg")]);
            assert!((knee.0..=knee.1).contains(&k), "{pose:?} {side} knee {k}");
            assert!(
                (elbow.0..=elbow.1).contains(&f),
                "{pose:?} {side} elbow {f}"
            );
            assert!((5.0..=15.0).contains(&c), "{side} carrying angle {c}");
            // The knee bends about its hinge only: reference.csv's unsigned
            // angle is the drawn flexion's size (sway tilts the whole body).
            let reference = &sp["reference_at_stand_deg"];
            let rk = num(&reference[format!("{side}_knee_flexion_deg")]);
            assert!((rk - k.abs()).abs() < 0.05, "{side} knee {rk} vs {k}");
            // Flexion about the forearm's hinge is the drawn flexion, and
            // the included angle holds both: cos = cos(flexion) cos(carrying)
            // for a bend and a turn across it (the shoulder's abduction and
            // the trunk's tilt move the planes a little).
            let hinge = num(&sp["hinge_flexion_at_stand_deg"][format!("{side}_elbow_deg")]);
            assert!(
                (hinge - f).abs() < 0.5,
                "{side} elbow about the hinge {hinge} vs {f}"
            );
            let included = num(&reference[format!("{side}_elbow_flexion_deg")]);
            let expected = (f.to_radians().cos() * c.to_radians().cos())
                .acos()
                .to_degrees();
            assert!(
                (included - expected).abs() < 0.5,
                "{side} elbow included {included} vs {expected}"
            );
        }
        let subject = &sp["subject"];
        assert!((0.94..=1.06).contains(&num(&subject["stature_scale"])));
        let segments = subject["segment_scale"].as_array().unwrap();
        assert_eq!(segments.len(), 4);
        assert!(segments.iter().all(|s| (0.96..=1.04).contains(&num(s))));
    }
}

#[test]
fn the_other_presets_have_no_subject_draws_but_take_the_n_pose() {
    let (t, pose) = truth(Preset::Realistic, StandPose::Neutral, 5);
    assert_eq!(pose, Some(StandPose::Neutral));
    assert!(t["stand_pose"].get("subject").is_none());
    assert!(t["stand_pose"]["drawn_deg"]
        .get("right_elbow_carrying_deg")
        .is_none());
    assert!(t["preset_parameters"].get("subjects").is_none());
    let (t, pose) = truth(Preset::Realistic, StandPose::NPose, 5);
    assert_eq!(pose, Some(StandPose::NPose));
    assert_eq!(t["stand_pose"]["mode"], "n-pose");
    // Straight on instruction, proportions the clip's own.
    let k = num(&t["stand_pose"]["drawn_deg"]["right_knee_deg"]);
    assert!((-5.0..=1.0).contains(&k), "{k}");
    assert!(t["stand_pose"]["subject"].is_null());
}
