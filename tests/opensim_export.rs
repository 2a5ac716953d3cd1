//! `fuse --opensim` as a user runs it: fused.trc, fused_angles.mot and
//! fused_orientations.sto hold what skeleton.csv, angles.csv and
//! orientations.csv hold, in OpenSim's layouts (parsed here by hand, as
//! OpenSim's readers split them: TRCFileAdapter drops empty trailing
//! fields, Storage stops at the first row with a NaN). On a session
//! simulated from the bundled clip, so no ../shared is needed. The camera
//! frame compares value for value; the lab frame puts the feet at the
//! stand on the floor (y = 0).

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

/// A 6 s kick simulated from the bundled clip into `dir`, fused with
/// `--opensim` and `extra`: (session, output) folders.
fn fuse_simulated(dir: &Path, extra: &[&str]) -> (std::path::PathBuf, std::path::PathBuf) {
    let session = dir.join("kick");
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
    let out = dir.join("out");
    let mut args = vec!["fuse", s, "--out", out.to_str().expect("path"), "--opensim"];
    args.extend(extra);
    run(&args);
    (session, out)
}

#[test]
fn opensim_files_hold_what_the_csv_files_hold() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (_, out) = fuse_simulated(tmp.path(), &["--frame", "camera"]);

    // fused.trc: the joints of skeleton.csv, mm, NaN where unknown.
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
        // Split as TRCFileAdapter does: trailing empty fields dropped.
        let fields: Vec<&str> = line.trim_end_matches('\t').split('\t').collect();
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

    // fused_angles.mot: the OpenSim coordinates of angles.csv's flexions,
    // from the first to the last row with all four known, no NaN (Storage
    // would stop there), the gaps between filled linearly.
    let (angle_header, angles) = csv(&out.join("angles.csv"));
    let coordinates = [
        ("knee_angle_r", "right_knee_flexion_deg"),
        ("knee_angle_l", "left_knee_flexion_deg"),
        ("elbow_flex_r", "right_elbow_flexion_deg"),
        ("elbow_flex_l", "left_elbow_flexion_deg"),
    ];
    let index: Vec<usize> = coordinates
        .iter()
        .map(|(_, c)| angle_header.iter().position(|h| h == c).expect(c))
        .collect();
    let known = |row: &Vec<f64>| index.iter().all(|&i| row[i].is_finite());
    let first = angles.iter().position(known).expect("a known row");
    let last = angles.iter().rposition(known).expect("a known row");
    assert!(
        first > 0 || last + 1 < angles.len(),
        "the simulated start has no angles yet: rows to trim expected"
    );
    let mot = std::fs::read_to_string(out.join("fused_angles.mot")).expect("mot");
    let (head, body) = mot.split_once("endheader\n").expect("endheader");
    assert!(head.contains("inDegrees=yes"));
    assert!(
        head.contains(&format!("nRows={}", last - first + 1)),
        "{head}"
    );
    assert!(head.contains(&format!(
        "{} at the start, {} at the end",
        first,
        angles.len() - 1 - last
    )));
    let mut body = body.lines();
    let columns: Vec<&str> = body.next().expect("columns").split('\t').collect();
    let names: Vec<&str> = coordinates.iter().map(|(n, _)| *n).collect();
    assert_eq!(columns[0], "time");
    assert_eq!(columns[1..], names);
    let rows: Vec<Vec<f64>> = body
        .map(|line| {
            line.split('\t')
                .map(|v| v.parse().expect("number"))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), last - first + 1);
    for (k, values) in rows.iter().enumerate() {
        let row = &angles[first + k];
        assert!(values.iter().all(|v| v.is_finite()), "row {k}: {values:?}");
        assert!(same(values[0], row[0], 1e-6));
        for (c, &i) in index.iter().enumerate() {
            if row[i].is_finite() {
                assert!(same(values[1 + c], row[i], 1e-6), "row {k}");
            }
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

/// The default lab frame: the TRC says its frame on its first line, the
/// feet at the stand are on the floor (y up: their midpoint at y = 0) and
/// the head above them.
#[test]
fn the_lab_frame_puts_the_trc_feet_on_the_floor() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (session, out) = fuse_simulated(tmp.path(), &[]);
    let trc = std::fs::read_to_string(out.join("fused.trc")).expect("trc");
    let lines: Vec<&str> = trc.lines().collect();
    assert!(lines[0].contains("fused.trc lab frame"), "{}", lines[0]);
    let manifest = std::fs::read_to_string(session.join("session.toml")).expect("manifest");
    let stand: Vec<f64> = manifest
        .lines()
        .find_map(|l| l.strip_prefix("stand = ["))
        .expect("the simulator writes the stand")
        .trim_end_matches(']')
        .split(',')
        .map(|v| v.trim().parse().expect("number"))
        .collect();
    let mut heights = [Vec::new(), Vec::new(), Vec::new()];
    for line in &lines[6..] {
        let f: Vec<f64> = line.split('\t').map(number).collect();
        if f[1] < stand[0] || f[1] > stand[1] {
            continue;
        }
        // Markers: head 0, right_foot 11, left_foot 14; y is the second.
        for (h, marker) in heights.iter_mut().zip([0, 11, 14]) {
            let y = f[2 + 3 * marker + 1];
            if y.is_finite() {
                h.push(y);
            }
        }
    }
    let mean = |v: &Vec<f64>| v.iter().sum::<f64>() / v.len() as f64;
    let (head, right, left) = (mean(&heights[0]), mean(&heights[1]), mean(&heights[2]));
    assert!(((right + left) / 2.0).abs() < 0.5, "{right} {left} mm");
    assert!(right.abs() < 25.0 && left.abs() < 25.0, "{right} {left} mm");
    assert!(head > 1000.0, "y is up: head at {head} mm");
}
