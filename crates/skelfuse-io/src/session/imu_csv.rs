//! `imu/NAME.csv`: one inertial sensor's samples on its own clock. Also reads
//! any file in the same layout, such as the BROAD trials' `imu.csv` (the
//! 9-axis variant with `mag_*`).
//!
//! Gaps: the spec says samples can go missing, which a sensor that logs on
//! board shows as absent rows, but a logger that keeps the row may leave a
//! value empty or write `nan`. Those are a normal field condition, not a
//! corrupt file, so an empty or `nan` acc/gyr/mag field is read as NaN and
//! left to the filters (they take a gyro-only step on a bad accelerometer
//! and skip a step on a bad gyroscope). A magnetometer reading with any NaN
//! component is a missing reading for that sample (the series' `mag` holds
//! [`NO_MAG_READING`] there), since a partial field vector is unusable. What stays an error: text that is not a number
//! (`abc`), an infinite value (no sensor reports one; it means a broken
//! conversion), and any `time_s` that is empty, non-finite or not strictly
//! after the previous row's.
//!
//! Impossible values: a device cannot report beyond its full scale, so a
//! reading past it (a corrupted byte, a unit slip, a logger's sentinel like
//! 1e308) is not a measurement. Read with a [`FullScale`], such a sample's
//! accelerometer (or gyroscope) vector becomes a gap like an empty field,
//! and the reader lists it ([`SetAside`]: line, column, value) for the
//! report.

use std::io::Read;
use std::path::Path;

use super::csv_table::{expect_header, CsvTable};
use super::error::SessionError;
use nalgebra::Vector3;
use skelfuse_core::imu::{ImuSample, NO_MAG_READING};

/// The required columns, in order.
pub const IMU_COLUMNS: [&str; 7] = [
    "time_s", "acc_x", "acc_y", "acc_z", "gyr_x", "gyr_y", "gyr_z",
];

/// The optional magnetometer columns, which follow [`IMU_COLUMNS`].
pub const MAG_COLUMNS: [&str; 3] = ["mag_x", "mag_y", "mag_z"];

use skelfuse_core::session::imu_series::*;

/// A series read from `path`, with the magnetometer column beside the
/// samples when the file has one (see [`ImuSeries::mag`]); a file without
/// samples is an error.
pub fn series_from_samples(
    path: &Path,
    samples: Vec<ImuSample>,
    mag: Option<Vec<Vector3<f64>>>,
) -> Result<ImuSeries, SessionError> {
    if samples.is_empty() {
        return Err(SessionError::NoRows {
            path: path.to_path_buf(),
        });
    }
    Ok(ImuSeries {
        path: path.to_path_buf(),
        samples,
        mag,
    })
}

/// Reads an IMU CSV file; see the module doc for what is accepted.
pub fn read_imu_csv(path: &Path) -> Result<ImuSeries, SessionError> {
    let file = super::open_file(path)?;
    read_imu_csv_from_reader(file, path)
}

/// Reads an IMU CSV file of a device with full scale `scale`: readings
/// past it are gaps, listed in the second value.
pub fn read_imu_csv_within(
    path: &Path,
    scale: &FullScale,
) -> Result<(ImuSeries, Vec<SetAside>), SessionError> {
    let file = super::open_file(path)?;
    read_imu_csv_with(file, path, scale)
}

/// Reads IMU CSV text from any reader; `display_name` is the path that
/// errors and [`ImuSeries::path`] report.
pub fn read_imu_csv_from_reader<R: Read>(
    reader: R,
    display_name: impl AsRef<Path>,
) -> Result<ImuSeries, SessionError> {
    read_imu_csv_with(reader, display_name, &FullScale::NONE).map(|(series, _)| series)
}

/// The reader itself, with the device's full scale.
fn read_imu_csv_with<R: Read>(
    reader: R,
    display_name: impl AsRef<Path>,
    scale: &FullScale,
) -> Result<(ImuSeries, Vec<SetAside>), SessionError> {
    let path = display_name.as_ref();
    let mut table = CsvTable::open(reader, path)?;
    let has_mag = check_header(path, table.header())?;

    let mut samples = Vec::new();
    let mut mag = has_mag.then(Vec::new);
    let mut set_aside = Vec::new();
    let mut previous = None;
    while table.next_row()? {
        let t = table.time_after(0, previous)?;
        previous = Some(t);
        let mut acc = table.vector_or_gap([1, 2, 3])?;
        let mut gyr = table.vector_or_gap([4, 5, 6])?;
        for (vector, limit, first_column) in [
            (&mut acc, scale.acc_m_s2, 1),
            (&mut gyr, scale.gyr_rad_s, 4),
        ] {
            let bound = limit * (1.0 + FULL_SCALE_HEADROOM);
            if let Some(k) = vector.iter().position(|v| v.abs() > bound) {
                set_aside.push(SetAside {
                    line: table.line(),
                    column: IMU_COLUMNS[first_column + k],
                    value: vector[k],
                    time_s: t,
                });
                *vector = Vector3::repeat(f64::NAN);
            }
        }
        samples.push(ImuSample::new(t, acc, gyr));
        if let Some(mag) = &mut mag {
            let reading = table.vector_or_gap([7, 8, 9])?;
            mag.push(match reading.iter().any(|v| v.is_nan()) {
                true => NO_MAG_READING,
                false => reading,
            });
        }
    }
    Ok((series_from_samples(path, samples, mag)?, set_aside))
}

/// Accepts exactly the 7 required columns, or those plus the 3 `mag_*`;
/// returns whether the magnetometer columns are there.
fn check_header(path: &Path, found: &[String]) -> Result<bool, SessionError> {
    let required: Vec<String> = IMU_COLUMNS.iter().map(|s| s.to_string()).collect();
    let with_mag: Vec<String> = IMU_COLUMNS
        .iter()
        .chain(MAG_COLUMNS.iter())
        .map(|s| s.to_string())
        .collect();
    // Unknown names are reported as such (the likeliest fault: an exporter
    // added a temperature or a counter column); a misspelt or reordered
    // known column is a plain mismatch.
    let unknown: Vec<String> = found
        .iter()
        .filter(|c| !with_mag.contains(c))
        .cloned()
        .collect();
    if !unknown.is_empty()
        && found.len() > required.len()
        && found[..required.len()] == required[..]
    {
        return Err(SessionError::UnknownColumns {
            path: path.to_path_buf(),
            columns: unknown,
            allowed: with_mag.join(","),
        });
    }
    let expected = if found.len() > required.len() {
        &with_mag
    } else {
        &required
    };
    // Accepted only when equal to the expected columns.
    expect_header(path, found, expected)?;
    Ok(expected.len() > required.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    const HEAD: &str = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z";
    const HEAD9: &str = "time_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z";

    fn read(text: &str) -> Result<ImuSeries, SessionError> {
        read_imu_csv_from_reader(text.as_bytes(), "imu/RA.csv")
    }

    fn err(text: &str) -> String {
        read(text).expect_err("should be rejected").to_string()
    }

    #[test]
    fn reads_six_axis_rows() {
        let s = read(&format!(
            "{HEAD}\n12.003906,0.132,-0.081,9.802,0.0012,-0.0031,0.0007\n12.0078,0,0,9.81,0,0,0\n"
        ))
        .unwrap();
        assert!(!s.has_mag());
        assert_eq!(s.mag, None);
        assert_eq!(s.samples.len(), 2);
        assert_eq!(s.samples[0].time_s, 12.003906);
        assert_eq!(s.samples[0].acc, Vector3::new(0.132, -0.081, 9.802));
        assert_eq!(s.samples[0].gyr, Vector3::new(0.0012, -0.0031, 0.0007));
        assert_eq!(s.mag_at(0), None);
        assert_eq!(s.time_span(), Some((12.003906, 12.0078)));
        assert_eq!(s.path, Path::new("imu/RA.csv"));
    }

    #[test]
    fn reads_nine_axis_rows() {
        let s = read(&format!("{HEAD9}\n0,0,0,9.8,0,0,0,1.5,16,-42\n")).unwrap();
        assert!(s.has_mag());
        assert_eq!(s.mag_at(0), Some(Vector3::new(1.5, 16.0, -42.0)));
        assert_eq!(s.mag_at(1), None);
    }

    #[test]
    fn empty_and_nan_sensor_values_are_gaps() {
        let s = read(&format!(
            "{HEAD9}\n0,,0,9.8,nan,0,0,1,2,3\n1,0,0,9.8,0,0,0,NaN,2,3\n2,0,0,9.8,0,0,0,,,\n"
        ))
        .unwrap();
        assert!(s.samples[0].acc.x.is_nan());
        assert!(s.samples[0].gyr.x.is_nan());
        assert_eq!(s.mag_at(0), Some(Vector3::new(1.0, 2.0, 3.0)));
        assert_eq!(s.mag_at(1), None);
        assert_eq!(s.mag_at(2), None);
        assert_eq!(s.mag.as_ref().map(Vec::len), Some(3));
        assert_eq!(s.gap_count(), 1);
    }

    #[test]
    fn not_a_number_names_file_line_and_column() {
        let msg = err(&format!("{HEAD}\n0,0,0,9.8,0,0,0\n1,0,0,9.8,0,abc,0\n"));
        assert_eq!(
            msg,
            "imu/RA.csv line 3, column gyr_y: 'abc' is not a number"
        );
    }

    #[test]
    fn readings_past_the_full_scale_are_gaps_named_by_line() {
        let text = format!(
            "{HEAD}\n0,0,0,9.8,0,0,0\n\n1,3000,0,9.8,0.1,0,0\n2,0,0,9.8,0,40,1e308\n3,-158,0,0,0,0,34.9\n"
        );
        let scale = FullScale::from_manifest(16.0, 2000.0);
        let (series, set_aside) = read_imu_csv_with(text.as_bytes(), "imu/RA.csv", &scale).unwrap();
        assert_eq!(series.samples.len(), 4);
        // Line 4 (a blank line before it): the accelerometer only.
        assert!(series.samples[1].acc.iter().all(|v| v.is_nan()));
        assert_eq!(series.samples[1].gyr, Vector3::new(0.1, 0.0, 0.0));
        // Line 5: the gyroscope's first component past 2000 °/s is named.
        assert!(series.samples[2].gyr.iter().all(|v| v.is_nan()));
        assert_eq!(series.samples[2].acc, Vector3::new(0.0, 0.0, 9.8));
        // 158 m/s² and 34.9 rad/s lie within 1 % of 16 g and 2000 °/s:
        // a saturated reading is still one.
        assert!(series.samples[3].acc.iter().all(|v| v.is_finite()));
        let found: Vec<(u64, &str, f64)> = set_aside
            .iter()
            .map(|s| (s.line, s.column, s.value))
            .collect();
        assert_eq!(found, vec![(4, "acc_x", 3000.0), (5, "gyr_y", 40.0)]);
        // Without a full scale, every value is a measurement.
        let series = read_imu_csv_from_reader(text.as_bytes(), "imu/RA.csv").unwrap();
        assert_eq!(series.samples[1].acc.x, 3000.0);
    }

    #[test]
    fn infinite_sensor_value_is_rejected() {
        let msg = err(&format!("{HEAD}\n0,0,0,inf,0,0,0\n"));
        assert!(
            msg.starts_with("imu/RA.csv line 2, column acc_z: 'inf' is not finite"),
            "{msg}"
        );
    }

    #[test]
    fn time_must_be_a_finite_number() {
        let msg = err(&format!("{HEAD}\n,0,0,9.8,0,0,0\n"));
        assert!(
            msg.starts_with("imu/RA.csv line 2, column time_s: empty"),
            "{msg}"
        );
        let msg = err(&format!("{HEAD}\nnan,0,0,9.8,0,0,0\n"));
        assert!(
            msg.starts_with("imu/RA.csv line 2, column time_s: 'nan' is not finite"),
            "{msg}"
        );
    }

    #[test]
    fn non_increasing_time_gives_both_times() {
        let msg = err(&format!(
            "{HEAD}\n0.5,0,0,9.8,0,0,0\n0.75,0,0,9.8,0,0,0\n0.25,0,0,9.8,0,0,0\n"
        ));
        assert_eq!(
            msg,
            "imu/RA.csv line 4, column time_s: 0.25 does not come after the previous row's 0.75 (times must strictly increase)"
        );
        // A repeated time is not an increase either.
        let msg = err(&format!("{HEAD}\n0.5,0,0,9.8,0,0,0\n0.5,0,0,9.8,0,0,0\n"));
        assert!(msg.contains("line 3"), "{msg}");
    }

    #[test]
    fn wrong_column_count_names_the_line() {
        let msg = err(&format!("{HEAD}\n0,0,0,9.8,0,0,0\n1,0,0,9.8,0,0\n"));
        assert_eq!(
            msg,
            "imu/RA.csv line 3: 6 fields, but the header has 7 columns"
        );
    }

    #[test]
    fn misspelt_header_names_the_column() {
        let msg = err("time_s,acc_x,acc_y,acc_Z,gyr_x,gyr_y,gyr_z\n0,0,0,9.8,0,0,0\n");
        assert!(
            msg.starts_with(
                "imu/RA.csv line 1: header does not match: column 4 is 'acc_Z', expected 'acc_z'"
            ),
            "{msg}"
        );
    }

    #[test]
    fn reordered_or_short_header_is_a_mismatch() {
        let msg = err("time_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n0,0,0,0,0,0,9.8\n");
        assert!(
            msg.contains("column 2 is 'gyr_x', expected 'acc_x'"),
            "{msg}"
        );
        let msg = err("time_s,acc_x,acc_y,acc_z\n0,0,0,9.8\n");
        assert!(msg.contains("first missing is 'gyr_x'"), "{msg}");
        let msg = err(&format!("{HEAD},mag_x,mag_y\n0,0,0,9.8,0,0,0,1,2\n"));
        assert!(msg.contains("first missing is 'mag_z'"), "{msg}");
    }

    #[test]
    fn unknown_extra_columns_are_named() {
        let msg = err(&format!("{HEAD},temp_c\n0,0,0,9.8,0,0,0,25\n"));
        assert!(
            msg.starts_with("imu/RA.csv line 1: unknown column(s) 'temp_c'"),
            "{msg}"
        );
        let msg = err(&format!("{HEAD9},counter\n0,0,0,9.8,0,0,0,1,2,3,7\n"));
        assert!(msg.contains("'counter'"), "{msg}");
    }

    #[test]
    fn empty_file_and_header_only_are_rejected() {
        assert_eq!(
            err(""),
            "imu/RA.csv: the file is empty (expected a header line)"
        );
        assert_eq!(
            err(&format!("{HEAD}\n")),
            "imu/RA.csv: the file has a header but no data rows"
        );
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nope.csv");
        let msg = read_imu_csv(&path).unwrap_err().to_string();
        assert!(msg.starts_with(&format!("{}: cannot read", path.display())));
    }

    #[test]
    fn reads_a_file_from_disk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("T.csv");
        std::fs::write(&path, format!("{HEAD}\n0,0,0,9.8,0,0,0\n")).unwrap();
        let s = read_imu_csv(&path).unwrap();
        assert_eq!(s.samples.len(), 1);
        assert_eq!(s.path, path);
    }

    #[test]
    fn reads_broad_trials_when_shared_data_is_present() {
        let Some(shared) = crate::session::shared_data_dir() else {
            crate::session::skip_without_shared("../shared not found (set SKELFUSE_SHARED)");
            return;
        };
        let path = shared.join("data/broad/02_undisturbed_slow_rotation_B/imu.csv");
        if !path.exists() {
            crate::session::skip_without_shared(&format!("{} not found", path.display()));
            return;
        }
        let s = read_imu_csv(&path).unwrap();
        assert!(s.has_mag());
        assert!(s.samples.len() > 40_000, "{}", s.samples.len());
        assert!(s.with_mag().all(|(_, mag)| mag.is_some()));
        // 285.714 Hz, as its README says.
        let (t0, t1) = s.time_span().unwrap();
        let rate = (s.samples.len() - 1) as f64 / (t1 - t0);
        assert!((rate - 285.714).abs() < 1.0, "{rate}");
    }

    proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let _ = read_imu_csv_from_reader(bytes.as_slice(), "x.csv");
        }

        #[test]
        fn arbitrary_rows_after_a_valid_header_never_panic(
            rows in proptest::collection::vec("[0-9a-z.,+\\-\n\"]{0,60}", 0..8)
        ) {
            let text = format!("{HEAD9}\n{}", rows.join("\n"));
            let _ = read_imu_csv_from_reader(text.as_bytes(), "x.csv");
        }
    }
}
