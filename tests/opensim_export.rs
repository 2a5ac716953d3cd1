//! `fuse --opensim` as a user runs it: fused.trc, fused_angles.mot and
//! fused_orientations.sto hold what skeleton.csv, angles.csv and
//! orientations.csv hold, in OpenSim's layouts (parsed here by hand, as
//! OpenSim's readers split them). On a session simulated from the bundled
//! clip, so no ../shared is needed.

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(args)
        .output()
        .expect("run skelfuse");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A CSV's header and rows, empty fields as NaN.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).expect("csv");
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

fn number(field: &str) -> f64 {
    if field.is_empty() {
        f64::NAN
    } else {
        field.parse().expect("number")
    }
}

fn same(a: f64, b: f64, tolerance: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= tolerance
}

#[test]
fn opensim_files_hold_what_the_csv_files_hold() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let session = tmp.path().join("kick");
    let root = env!("CARGO_MANIFEST_DIR");
    let (amc, asf) = (
        format!("{root}/assets/mocap/11_01.amc"),
        format!("{root}/assets/mocap/11.asf"),
    );
    let s = session.to_str().expect("path");
    run(&[
        "simulate",
        "--motion",
        &amc,
        "--asf",
        &asf,
        "--out",
        s,
        "--seed",
        "5",
        "--duration",
        "6",
    ]);
    let out = tmp.path().join("out");
    let o = out.to_str().expect("path");
    run(&["fuse", s, "--out", o, "--opensim"]);

    // fused.trc: the joints of skeleton.csv, mm, empty where unknown.
    let (skel_header, skel) = csv(&out.join("skeleton.csv"));
    let trc = std::fs::read_to_string(out.join("fused.trc")).expect("trc");
    let lines: Vec<&str> = trc.lines().collect();
    let meta: Vec<&str> = lines[2].split('\t').collect();
    assert_eq!(meta[2].parse::<usize>().expect("frames"), skel.len());
    assert_eq!(meta[3], "15");
    assert_eq!(meta[4], "mm");
    let markers: Vec<&str> = lines[3]
        .split('\t')
        .skip(2)
        .filter(|m| !m.is_empty())
        .collect();
    let joints: Vec<String> = skel_header[1..]
        .iter()
        .step_by(3)
        .map(|c| c.trim_end_matches("_x").to_string())
        .collect();
    assert_eq!(markers, joints);
    let mut unknown = 0;
    for (row, line) in skel.iter().zip(&lines[6..]) {
        let fields: Vec<&str> = line.split('\t').collect();
        assert_eq!(fields.len(), 2 + 45, "{line}");
        assert!(same(number(fields[1]), row[0], 1e-6));
        for k in 0..45 {
            let mm = number(fields[2 + k]);
            unknown += usize::from(mm.is_nan());
            // skeleton.csv has 1 µm, the TRC 0.1 µm.
            assert!(same(mm, row[1 + k] * 1000.0, 2e-3), "{line}");
        }
    }
    assert!(
        unknown > 0,
        "the simulated camera loses joints: some gaps expected"
    );

    // fused_angles.mot: angles.csv without the velocities, degrees.
    let (angle_header, angles) = csv(&out.join("angles.csv"));
    let mot = std::fs::read_to_string(out.join("fused_angles.mot")).expect("mot");
    let (head, body) = mot.split_once("endheader\n").expect("endheader");
    assert!(head.contains("inDegrees=yes"));
    assert!(head.contains(&format!("nRows={}", angles.len())));
    let mut body = body.lines();
    let columns: Vec<&str> = body.next().expect("columns").split('\t').collect();
    let wanted: Vec<(usize, &String)> = angle_header
        .iter()
        .enumerate()
        .filter(|(_, c)| !c.ends_with("_velocity_dps"))
        .collect();
    assert_eq!(columns.len(), wanted.len());
    assert_eq!(columns[0], "time");
    for ((_, c), m) in wanted.iter().zip(&columns).skip(1) {
        assert_eq!(c.as_str(), *m);
    }
    for (row, line) in angles.iter().zip(body) {
        let values: Vec<f64> = line
            .split('\t')
            .map(|v| v.parse().expect("number"))
            .collect();
        for ((i, _), v) in wanted.iter().zip(&values) {
            assert!(same(*v, row[*i], 1e-6), "{line}");
        }
    }

    // fused_orientations.sto: orientations.csv per sensor, under the
    // OpenSense name of the sensor's segment.
    let (q_header, q) = csv(&out.join("orientations.csv"));
    let sto = std::fs::read_to_string(out.join("fused_orientations.sto")).expect("sto");
    let (head, body) = sto.split_once("endheader\n").expect("endheader");
    assert!(head.contains("DataType=Quaternion"));
    let mut body = body.lines();
    let names: Vec<&str> = body.next().expect("columns").split('\t').skip(1).collect();
    let segment_of: HashMap<&str, &str> = [
        ("T", "torso_imu"),
        ("RA", "humerus_r_imu"),
        ("LA", "humerus_l_imu"),
        ("RF", "radius_r_imu"),
        ("LF", "radius_l_imu"),
        ("RT", "femur_r_imu"),
        ("LT", "femur_l_imu"),
        ("RS", "tibia_r_imu"),
        ("LS", "tibia_l_imu"),
    ]
    .into_iter()
    .collect();
    let sensors: Vec<&str> = q_header[1..]
        .iter()
        .step_by(4)
        .map(|c| c.trim_end_matches("_qw"))
        .collect();
    let expected: Vec<&str> = sensors.iter().map(|s| segment_of[s]).collect();
    assert_eq!(
        names, expected,
        "the simulator's sensors ride the segments the spec names"
    );
    for (row, line) in q.iter().zip(body) {
        for (k, cell) in line.split('\t').skip(1).enumerate() {
            let parts: Vec<f64> = cell
                .split(',')
                .map(|v| v.parse().expect("number"))
                .collect();
            for c in 0..4 {
                assert!(same(parts[c], row[1 + 4 * k + c], 1e-8), "{line}");
            }
        }
    }
}
