//! Xsens MT Manager text exports (`.txt`: `// ` note lines, then a
//! tab-separated header and rows; the format of the Xsens MTw files in
//! OpenSim's OpenSense examples). Read: `PacketCounter` and, when filled,
//! `SampleTimeFine` for the time; `Acc_X/Y/Z` (m/s²), `Gyr_X/Y/Z` (rad/s);
//! the device's own orientation from `Quat_q0..q3` or the rotation matrix
//! `Mat[i][j]` (sensor → East-North-Up). Empty fields are gaps.
//!
//! Time: `SampleTimeFine` counts 10 kHz ticks (32 bits, wrapping); without
//! it, `PacketCounter` (16 bits, wrapping) over the `// Update Rate:` note.
//! The magnetometer is left out (arbitrary units, normalised to the local
//! field); an export without the rate gyro's columns is refused, since no
//! filter can run on it.

use std::io::Read;
use std::path::Path;

use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

use crate::devices::{file_stem, DeviceEarth, DeviceRecording, MAX_ACC_G, MAX_GYRO_DPS};
use crate::results::quaternion_csv::QuaternionSeries;
use crate::session::csv_table::{CsvTable, Dialect};
use crate::session::SessionError;
use skelfuse_core::imu::ImuSample;
use skelfuse_core::sync::STANDARD_GRAVITY;

const DIALECT: Dialect = Dialect {
    separator: b'\t',
    preamble: Some(b"//"),
};

/// `SampleTimeFine` ticks per second.
const FINE_TICKS_PER_S: f64 = 10_000.0;

const ACC: [&str; 3] = ["Acc_X", "Acc_Y", "Acc_Z"];
const GYR: [&str; 3] = ["Gyr_X", "Gyr_Y", "Gyr_Z"];
const QUAT: [&str; 4] = ["Quat_q0", "Quat_q1", "Quat_q2", "Quat_q3"];

/// Reads one MT Manager export; the device's name is the file's stem.
pub fn read_xsens_txt(path: &Path) -> Result<DeviceRecording, SessionError> {
    let file = crate::session::open_file(path)?;
    read_xsens_from_reader(file, path)
}

/// Reads an MT Manager export from any reader; `path` names the device
/// (its stem) and labels errors.
pub fn read_xsens_from_reader<R: Read>(
    source: R,
    path: &Path,
) -> Result<DeviceRecording, SessionError> {
    let mut table = CsvTable::open_with(source, path, DIALECT)?;
    let header_line = table.line();
    let columns = Columns::find(path, header_line, table.header())?;
    let rate_hz = update_rate_hz(table.preamble());
    let mut clock = Clock::default();
    let mut samples = Vec::new();
    let mut orientation = QuaternionSeries::default();
    while table.next_row()? {
        let time_s = match (columns.fine, rate_hz) {
            (Some(i), _) if table.number(i)?.is_some() => clock
                .fine_seconds(table.finite(i)?)
                .map_err(|why| table.implausible(i, why))?,
            (_, Some(rate)) => clock
                .packet_seconds(table.finite(columns.counter)?, rate)
                .map_err(|why| table.implausible(columns.counter, why))?,
            (_, None) => {
                return Err(SessionError::DeviceColumns {
                    path: path.to_path_buf(),
                    line: table.line(),
                    columns: vec!["SampleTimeFine".into()],
                    why: "this row has no time: SampleTimeFine is empty and there is no \
                          '// Update Rate:' note to time PacketCounter by"
                        .into(),
                });
            }
        };
        if samples
            .last()
            .is_some_and(|s: &ImuSample| time_s <= s.time_s)
        {
            return Err(SessionError::NonIncreasingTime {
                path: path.to_path_buf(),
                line: table.line(),
                previous: samples.last().map_or(f64::NAN, |s| s.time_s),
                found: time_s,
            });
        }
        samples.push(ImuSample::new(
            time_s,
            table.vector_within(columns.acc, MAX_ACC_G * STANDARD_GRAVITY, "m/s²")?,
            table.vector_within(columns.gyr, MAX_GYRO_DPS.to_radians(), "rad/s")?,
        ));
        if let Some(source) = &columns.orientation {
            orientation.time_s.push(time_s);
            orientation.rotation.push(source.read(&table)?);
        }
    }
    let series = crate::session::series_from_samples(path, samples, None)?;
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(DeviceRecording {
        name: file_stem(&stem),
        series,
        orientation,
        earth: DeviceEarth::Enu,
    })
}

/// Where the fields the reader needs are.
struct Columns {
    counter: usize,
    fine: Option<usize>,
    acc: [usize; 3],
    gyr: [usize; 3],
    orientation: Option<OrientationColumns>,
}

enum OrientationColumns {
    /// w, x, y, z.
    Quaternion([usize; 4]),
    /// Row-major: `Mat[i][j]` is row i, column j of sensor → earth.
    Matrix([usize; 9]),
}

impl OrientationColumns {
    fn read<R: Read>(
        &self,
        table: &CsvTable<R>,
    ) -> Result<Option<UnitQuaternion<f64>>, SessionError> {
        let rotation = match self {
            OrientationColumns::Quaternion(c) => {
                let q = Quaternion::new(
                    table.finite_or_gap(c[0])?,
                    table.finite_or_gap(c[1])?,
                    table.finite_or_gap(c[2])?,
                    table.finite_or_gap(c[3])?,
                );
                let norm = q.norm();
                (norm.is_finite() && norm > 0.5).then(|| UnitQuaternion::from_quaternion(q))
            }
            OrientationColumns::Matrix(c) => {
                let mut m = Matrix3::zeros();
                for (k, &i) in c.iter().enumerate() {
                    m[(k / 3, k % 3)] = table.finite_or_gap(i)?;
                }
                // An exported matrix is orthonormal to its printed digits;
                // `from_matrix` finds the nearest rotation.
                (m.iter().all(|v| v.is_finite()) && (m.determinant() - 1.0).abs() < 0.1)
                    .then(|| UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&m)))
            }
        };
        Ok(rotation)
    }
}

impl Columns {
    fn find(path: &Path, line: u64, header: &[String]) -> Result<Self, SessionError> {
        let index = |name: &str| header.iter().position(|h| h == name);
        let all =
            |names: &[&str]| -> Option<Vec<usize>> { names.iter().map(|n| index(n)).collect() };
        let missing = |names: &[&str], why: &str| SessionError::DeviceColumns {
            path: path.to_path_buf(),
            line,
            columns: names
                .iter()
                .filter(|n| index(n).is_none())
                .map(|n| n.to_string())
                .collect(),
            why: why.into(),
        };
        let counter = index("PacketCounter")
            .ok_or_else(|| missing(&["PacketCounter"], "every MT Manager export has it"))?;
        let acc = all(&ACC).ok_or_else(|| missing(&ACC, "export the acceleration"))?;
        let gyr = all(&GYR).ok_or_else(|| {
            missing(
                &GYR,
                "an export without the rate of turn cannot drive an orientation filter; \
                 export it with 'Rate of turn' ticked",
            )
        })?;
        let matrix_names: Vec<String> = (1..=3)
            .flat_map(|i| (1..=3).map(move |j| format!("Mat[{i}][{j}]")))
            .collect();
        let matrix: Option<Vec<usize>> = matrix_names.iter().map(|n| index(n)).collect();
        let orientation = match (all(&QUAT), matrix) {
            (Some(q), _) => Some(OrientationColumns::Quaternion([q[0], q[1], q[2], q[3]])),
            (None, Some(m)) => m.try_into().ok().map(OrientationColumns::Matrix),
            (None, None) => None,
        };
        Ok(Self {
            counter,
            fine: index("SampleTimeFine"),
            acc: [acc[0], acc[1], acc[2]],
            gyr: [gyr[0], gyr[1], gyr[2]],
            orientation,
        })
    }
}

/// The rate in a `// Update Rate: 100.0Hz` note.
fn update_rate_hz(preamble: &[String]) -> Option<f64> {
    preamble.iter().find_map(|line| {
        let value = line.trim().strip_prefix("Update Rate:")?.trim();
        let number = value.trim_end_matches("Hz").trim();
        number
            .parse::<f64>()
            .ok()
            .filter(|r| r.is_finite() && *r > 0.0)
    })
}

/// Unwraps the device's wrapping counters into seconds since its first
/// sample's count.
#[derive(Default)]
struct Clock {
    previous: Option<f64>,
    wraps: f64,
}

impl Clock {
    /// `count` on a counter that wraps at `modulus`, as a count since zero
    /// that does not wrap. A wrap goes from near the top to near zero, the
    /// samples lost across it skipped; a step of more than half the range,
    /// back or forth, is no wrap anyone can tell: rows out of order or a
    /// corrupt count, refused rather than read as minutes of lost samples.
    fn unwrap(&mut self, count: f64, modulus: f64) -> Result<f64, String> {
        if !(0.0..modulus).contains(&count) {
            return Err(format!(
                "{count} is not a count of this counter (0 to {})",
                modulus - 1.0
            ));
        }
        if let Some(p) = self.previous {
            let wrapped = count < p;
            let step = if wrapped {
                count + modulus - p
            } else {
                count - p
            };
            if step > modulus / 2.0 {
                return Err(format!(
                    "the count goes from {p} to {count}: rows out of order or a corrupt count \
                     (the counter wraps from near {} to near 0)",
                    modulus - 1.0
                ));
            }
            if wrapped {
                self.wraps += 1.0;
            }
        }
        self.previous = Some(count);
        Ok(count + self.wraps * modulus)
    }

    fn fine_seconds(&mut self, ticks: f64) -> Result<f64, String> {
        Ok(self.unwrap(ticks, 4_294_967_296.0)? / FINE_TICKS_PER_S)
    }

    fn packet_seconds(&mut self, counter: f64, rate_hz: f64) -> Result<f64, String> {
        Ok(self.unwrap(counter, 65_536.0)? / rate_hz)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    const NOTES: &str =
        "// Start Time: Unknown\n// Update Rate: 100.0Hz\n// Filter Profile: human (46.1)\n";

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn reads_packets_timed_by_the_update_rate_and_a_rotation_matrix() {
        let tmp = tempfile::tempdir().unwrap();
        let header = "PacketCounter\tSampleTimeFine\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\tMat[1][1]\tMat[2][1]\tMat[3][1]\tMat[1][2]\tMat[2][2]\tMat[3][2]\tMat[1][3]\tMat[2][3]\tMat[3][3]";
        // A quarter turn about z: x → y, y → −x.
        let rows = [
            "65534\t\t0\t0\t9.81\t0\t0\t1.5\t0\t1\t0\t-1\t0\t0\t0\t0\t1",
            "65535\t\t\t\t\t0\t0\t1.5\t\t\t\t\t\t\t\t\t",
            "00001\t\t0\t0\t9.81\t0\t0\t1.5\t0\t1\t0\t-1\t0\t0\t0\t0\t1",
        ];
        let path = write(
            tmp.path(),
            "MT_00B421AF.txt",
            &format!("{NOTES}{header}\n{}\n", rows.join("\n")),
        );
        let d = read_xsens_txt(&path).unwrap();
        assert_eq!(d.name, "MT_00B421AF");
        let t: Vec<f64> = d.series.samples.iter().map(|s| s.time_s).collect();
        // 65534, 65535, then 1 after the wrap (packet 0 was lost).
        assert!((t[0] - 655.34).abs() < 1e-9 && (t[1] - 655.35).abs() < 1e-9);
        assert!((t[2] - 655.37).abs() < 1e-9, "{t:?}");
        assert!(
            d.series.samples[1].acc.x.is_nan(),
            "an empty field is a gap"
        );
        assert!((d.series.samples[0].gyr.z - 1.5).abs() < 1e-12);
        let q = d.orientation.rotation[0].expect("orientation");
        assert!((q * Vector3::x() - Vector3::y()).norm() < 1e-9);
        assert_eq!(d.orientation.rotation[1], None);
        assert_eq!(d.earth, DeviceEarth::Enu);
    }

    #[test]
    fn sample_time_fine_wins_and_quaternions_are_read() {
        let tmp = tempfile::tempdir().unwrap();
        let header = "PacketCounter\tSampleTimeFine\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z\tQuat_q0\tQuat_q1\tQuat_q2\tQuat_q3";
        let text = format!(
            "// no rate note\n{header}\n1\t4294967200\t0\t0\t9.8\t0\t0\t0\t1\t0\t0\t0\n2\t4\t0\t0\t9.8\t0\t0\t0\t0\t1\t0\t0\n"
        );
        let d = read_xsens_txt(&write(tmp.path(), "a.txt", &text)).unwrap();
        let t: Vec<f64> = d.series.samples.iter().map(|s| s.time_s).collect();
        assert!(((t[1] - t[0]) - 0.01).abs() < 1e-9, "{t:?}");
        let q = d.orientation.rotation[1].expect("orientation");
        assert!((q.angle() - std::f64::consts::PI).abs() < 1e-9);
    }

    #[test]
    fn faults_name_the_file_line_and_column() {
        let tmp = tempfile::tempdir().unwrap();
        let no_gyro = format!("{NOTES}PacketCounter\tAcc_X\tAcc_Y\tAcc_Z\n1\t0\t0\t9.8\n");
        let e = read_xsens_txt(&write(tmp.path(), "g.txt", &no_gyro))
            .unwrap_err()
            .to_string();
        assert!(e.contains("g.txt line 4") && e.contains("'Gyr_X'"), "{e}");
        let header = "PacketCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z";
        let bad = format!("{NOTES}{header}\n1\t0\t0\t9.8\t0\t0\t0\n2\t0\tx\t9.8\t0\t0\t0\n");
        let e = read_xsens_txt(&write(tmp.path(), "b.txt", &bad))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("b.txt line 6") && e.contains("Acc_Y") && e.contains("'x'"),
            "{e}"
        );
        let untimed = format!("{header}\n1\t0\t0\t9.8\t0\t0\t0\n");
        let e = read_xsens_txt(&write(tmp.path(), "u.txt", &untimed))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("u.txt line 2") && e.contains("Update Rate"),
            "{e}"
        );
        let repeated = format!("{NOTES}{header}\n1\t0\t0\t9.8\t0\t0\t0\n1\t0\t0\t9.8\t0\t0\t0\n");
        let e = read_xsens_txt(&write(tmp.path(), "r.txt", &repeated))
            .unwrap_err()
            .to_string();
        assert!(e.contains("r.txt line 6"), "{e}");
    }

    #[test]
    fn rows_out_of_order_are_not_a_counter_wrap() {
        let tmp = tempfile::tempdir().unwrap();
        let header = "PacketCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z";
        let row = |n: u32| format!("{n}\t0\t0\t9.8\t0\t0\t0\n");
        // Packets 4578, 4580, 4579: the last is no wrap (that would put it
        // 655 s later), it is a row out of place.
        let swapped = format!("{NOTES}{header}\n{}{}{}", row(4578), row(4580), row(4579));
        let e = read_xsens_txt(&write(tmp.path(), "s.txt", &swapped))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.txt line 7, column PacketCounter") && e.contains("from 4580 to 4579"),
            "{e}"
        );
        // A real wrap across lost packets still reads.
        let wrap = format!("{NOTES}{header}\n{}{}", row(65530), row(3));
        let d = read_xsens_txt(&write(tmp.path(), "w.txt", &wrap)).unwrap();
        let dt = d.series.samples[1].time_s - d.series.samples[0].time_s;
        assert!((dt - 0.09).abs() < 1e-9, "{dt}");
        // A count the 16-bit counter cannot hold.
        let big = format!("{NOTES}{header}\n{}", row(70000));
        let e = read_xsens_txt(&write(tmp.path(), "b.txt", &big))
            .unwrap_err()
            .to_string();
        assert!(e.contains("b.txt line 5, column PacketCounter"), "{e}");
    }

    #[test]
    fn a_rate_of_turn_no_gyro_measures_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let header = "PacketCounter\tAcc_X\tAcc_Y\tAcc_Z\tGyr_X\tGyr_Y\tGyr_Z";
        let text = format!("{NOTES}{header}\n1\t0\t0\t9.8\t0\t1e23\t0\n");
        let e = read_xsens_txt(&write(tmp.path(), "g.txt", &text))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("g.txt line 5, column Gyr_Y") && e.contains("1e23"),
            "{e}"
        );
    }
}
