//! Device adapters (`devices::ximu3`, `devices::xsens`, `skelfuse import`)
//! on real recordings: what they read equals the files' own numbers in
//! skelfuse's units, and our orientation filters, run on what they read,
//! agree with each vendor's own on-device orientation on inclination (the
//! part gravity makes observable; heading is free for a 6-axis filter).
//! Excerpts in tests/fixtures/devices; the whole shared recordings when
//! ../shared is there.

use std::path::{Path, PathBuf};
use std::process::Command;

use nalgebra::{UnitQuaternion, Vector3};

use skelfuse::devices::ximu3::{read_ximu3_device, read_ximu3_log};
use skelfuse::devices::xsens::read_xsens_txt;
use skelfuse::devices::DeviceRecording;
use skelfuse::imu::median_rate_hz;
use skelfuse::orientation::{madgwick, orient_all, vqf, FilterSettings};
use skelfuse::session::{read_imu_csv, shared_data_dir, skip_without_shared};

fn fixture(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/devices")
        .join(rel)
}

const XIMU3_DEVICE: &str = "ximu3/Right Lower Leg 64F61B2A (UDP)";
const XSENS_FILE: &str = "xsens/MT_012005D6_031-000_00B421AF_first1000.txt";

/// The data rows of a delimited text file, split, after its header (and
/// any `//` notes): parsed here independently of the readers.
fn rows(path: &Path, separator: char) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).expect("read");
    let mut lines = text.lines().filter(|l| !l.starts_with("//"));
    let header = lines
        .next()
        .expect("header")
        .split(separator)
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(separator).map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn ximu3_samples_are_the_files_numbers_in_si_units() {
    let dir = fixture(XIMU3_DEVICE);
    let d = read_ximu3_device(&dir).expect("device");
    assert_eq!(d.name, "Right_Lower_Leg");
    let (_, raw) = rows(&dir.join("Inertial.csv"), ',');
    assert_eq!(d.series.samples.len(), raw.len());
    for (s, r) in d.series.samples.iter().zip(&raw) {
        let v: Vec<f64> = r.iter().map(|c| c.parse().expect("number")).collect();
        assert!((s.time_s - v[0] / 1e6).abs() < 1e-9);
        for k in 0..3 {
            assert!((s.gyr[k] - v[1 + k].to_radians()).abs() < 1e-12);
            assert!((s.acc[k] - v[4 + k] * 9.80665).abs() < 1e-9);
        }
    }
    let rate = median_rate_hz(&d.series.samples).expect("rate");
    assert!((rate - 50.0).abs() < 1.0, "{rate}");
    let (_, q) = rows(&dir.join("Quaternion.csv"), ',');
    assert_eq!(d.orientation.rotation.len(), q.len());
    assert!(d.orientation.rotation.iter().all(Option::is_some));
}

#[test]
fn xsens_samples_are_the_files_numbers_and_the_matrix_is_the_rotation() {
    let path = fixture(XSENS_FILE);
    let d = read_xsens_txt(&path).expect("export");
    let (header, raw) = rows(&path, '\t');
    let col = |n: &str| header.iter().position(|h| h == n).expect(n);
    assert_eq!(d.series.samples.len(), raw.len());
    let counter0: f64 = raw[0][col("PacketCounter")].parse().expect("counter");
    for (s, r) in d.series.samples.iter().zip(&raw) {
        let f = |n: &str| -> f64 { r[col(n)].parse().expect(n) };
        // 100 Hz by the export's "Update Rate" note; no counter wrap here.
        assert!((s.time_s - f("PacketCounter") / 100.0).abs() < 1e-9);
        assert!(
            (s.time_s - counter0 / 100.0 - (f("PacketCounter") - counter0) * 0.01).abs() < 1e-9
        );
        for (k, a) in ["X", "Y", "Z"].iter().enumerate() {
            assert_eq!(s.acc[k], f(&format!("Acc_{a}")));
            assert_eq!(s.gyr[k], f(&format!("Gyr_{a}")));
        }
    }
    // The matrix maps the sensor's axes into the earth frame: at rest its
    // specific force is gravity, straight up (ENU z).
    let first = &d.series.samples[0];
    let q = d.orientation.rotation[0].expect("orientation");
    let up = q * first.acc.normalize();
    assert!(up.z > 0.99, "{up:?}");
}

/// Inclination error, degrees, between two sensor → earth orientations:
/// the angle between their gravity directions seen from the sensor.
fn inclination_deg(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let (ga, gb) = (a.inverse() * Vector3::z(), b.inverse() * Vector3::z());
    ga.angle(&gb).to_degrees()
}

/// Inclination RMSE of Madgwick and VQF (6-axis, default settings) against
/// the device's own orientation.
fn inclination_rmse(d: &DeviceRecording) -> [f64; 2] {
    let rate = median_rate_hz(&d.series.samples).expect("rate");
    let filters = [
        FilterSettings::Madgwick(madgwick::Settings::default()),
        FilterSettings::Vqf(vqf::Settings::new(rate)),
    ];
    filters.map(|settings| {
        let ours = orient_all(settings.build().as_mut(), &d.series.samples);
        let (sum, n) = ours
            .iter()
            .zip(&d.orientation.rotation)
            .filter_map(|(o, v)| v.map(|v| inclination_deg(o, &v).powi(2)))
            .fold((0.0, 0usize), |(s, n), e| (s + e, n + 1));
        assert!(n > 0, "{}: no device orientation", d.name);
        (sum / n as f64).sqrt()
    })
}

/// Measured on the excerpts: x-IMU3 lower leg Madgwick 0.86°, VQF 1.27°;
/// Xsens MTw (10 s) Madgwick 0.54°, VQF 0.47°.
#[test]
fn our_filters_agree_with_the_devices_own_on_inclination() {
    let devices = [
        read_ximu3_device(&fixture(XIMU3_DEVICE)).expect("x-IMU3"),
        read_xsens_txt(&fixture(XSENS_FILE)).expect("Xsens"),
    ];
    for d in &devices {
        let [madgwick, vqf] = inclination_rmse(d);
        eprintln!(
            "{}: inclination RMSE Madgwick {madgwick:.2}°, VQF {vqf:.2}°",
            d.name
        );
        assert!(madgwick < 2.0 && vqf < 2.0, "{}: {madgwick} {vqf}", d.name);
    }
}

/// Every device of the shared recordings, whole.
#[test]
fn whole_shared_recordings_agree_with_the_devices_own() {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared("../shared not found (set SKELFUSE_SHARED)");
        return;
    };
    let base = shared.join("data/imu-body");
    let log = base.join("x-imu3-lower-body/logged_lower_body");
    let gyro = base.join("xsens-opensense/with-gyro");
    if !log.is_dir() || !gyro.is_dir() {
        skip_without_shared(&format!(
            "{} or {} not found",
            log.display(),
            gyro.display()
        ));
        return;
    }
    let mut devices = read_ximu3_log(&log).expect("x-IMU3 log");
    assert_eq!(devices.len(), 7, "pelvis, thighs, shanks, feet");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&gyro)
        .expect("folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "txt"))
        .collect();
    files.sort();
    for f in &files {
        devices.push(read_xsens_txt(f).expect("Xsens export"));
    }
    // Measured: 0.6-3.4° RMS (worst: the x-IMU3 left foot, VQF 3.2°, whose
    // kicks reach 7.7° for an instant, where the two filters' gravity
    // corrections differ most).
    for d in &devices {
        let [madgwick, vqf] = inclination_rmse(d);
        eprintln!(
            "{}: inclination RMSE Madgwick {madgwick:.2}°, VQF {vqf:.2}°",
            d.name
        );
        assert!(madgwick < 4.0 && vqf < 4.0, "{}: {madgwick} {vqf}", d.name);
    }
    // The OpenSense walking exports have no gyroscope: refused, by name.
    // A missing folder would pass this part unseen: it says so instead.
    let walking = base.join("xsens-opensense/IMUData");
    let mut exports: Vec<PathBuf> = std::fs::read_dir(&walking)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    exports.retain(|p| p.extension().is_some_and(|e| e == "txt"));
    if exports.is_empty() {
        skip_without_shared(&format!("{}: no .txt export", walking.display()));
    }
    for f in &exports {
        let e = read_xsens_txt(f).expect_err("no gyro").to_string();
        assert!(e.contains("'Gyr_X'") && e.contains("line 6"), "{e}");
    }
}

/// `skelfuse import` writes what the readers read, in the session's IMU CSV
/// format (to its printed precision) and the device's orientation beside it.
#[test]
fn import_writes_session_imu_files() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let log = tmp.path().join("log");
    let device = log.join("Right Lower Leg 64F61B2A (UDP)");
    std::fs::create_dir_all(&device).expect("mkdir");
    for f in ["Inertial.csv", "Quaternion.csv"] {
        std::fs::copy(fixture(XIMU3_DEVICE).join(f), device.join(f)).expect("copy");
    }
    let out = tmp.path().join("out");
    let run = |args: &[&Path]| {
        Command::new(env!("CARGO_BIN_EXE_skelfuse"))
            .arg("import")
            .args(args)
            .output()
            .expect("run skelfuse")
    };
    let r = run(&[Path::new("ximu3"), &log, Path::new("--out"), &out]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("Right_Lower_Leg: 920 samples"));
    let written = read_imu_csv(&out.join("Right_Lower_Leg.csv")).expect("IMU CSV");
    let read = read_ximu3_device(&device).expect("device");
    assert_eq!(written.samples.len(), read.series.samples.len());
    for (w, r) in written.samples.iter().zip(&read.series.samples) {
        assert!((w.time_s - r.time_s).abs() < 1e-6);
        assert!((w.acc - r.acc).norm() < 1e-4 && (w.gyr - r.gyr).norm() < 1e-5);
    }
    assert!(out.join("Right_Lower_Leg.orientation.csv").is_file());

    // A bad file: refused with its line, and nothing written.
    let bad = tmp.path().join("bad.txt");
    let text = std::fs::read_to_string(fixture(XSENS_FILE)).expect("fixture");
    let broken: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 10 {
                l.replacen("\t", "\tx", 1) + "\n"
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(&bad, broken).expect("write");
    let out2 = tmp.path().join("out2");
    let r = run(&[
        Path::new("xsens"),
        &fixture(XSENS_FILE),
        &bad,
        Path::new("--out"),
        &out2,
    ]);
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success());
    assert!(err.contains("bad.txt line 11"), "{err}");
    assert!(!out2.exists(), "a failed import wrote {}", out2.display());
}
