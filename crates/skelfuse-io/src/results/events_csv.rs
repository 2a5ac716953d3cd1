//! `events.csv`, what `fuse --events` writes: one row per event and sensor,
//! `time_s,kind,sensor,peak_acc_m_s2`, then the four flexion angles and their
//! velocities at the event, then the fused joint positions (`_x,_y,_z` in
//! kinect.csv order; empty where unknown).

use std::io::{self, Write};
use std::path::Path;

use crate::atomic::{write_atomically, WriteError};
use crate::results::skeleton_csv::{joint_columns, push_joint_fields};
use crate::session::csv_table::{expect_header, CsvTable};
use crate::session::SessionError;
use skelfuse_core::angles::FLEXION_COLUMNS;
use skelfuse_core::pipeline::EventRow;

/// The header line of events.csv (without line end): `time_s,kind,sensor,peak_acc_m_s2`, the four flexions (deg), their velocities (`_velocity_dps`), then the joints' `_x,_y,_z`.
pub fn header() -> String {
    let mut columns: Vec<String> = ["time_s", "kind", "sensor", "peak_acc_m_s2"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    columns.extend(FLEXION_COLUMNS.iter().map(|(name, _)| name.to_string()));
    columns.extend(
        FLEXION_COLUMNS
            .iter()
            .map(|(name, _)| name.replace("_deg", "_velocity_dps")),
    );
    columns.extend(joint_columns());
    columns.join(",")
}

/// Writes events.csv to `path` atomically, one row per event.
pub fn write_events_csv(path: &Path, rows: &[EventRow]) -> Result<(), WriteError> {
    write_atomically(path, |out| write_rows(out, rows))
}

fn write_rows(out: &mut dyn Write, rows: &[EventRow]) -> io::Result<()> {
    writeln!(out, "{}", header())?;
    for row in rows {
        let e = &row.event;
        // Sensor names are the manifest's keys, which TOML lets hold any
        // character; one that would break the row is refused, not written.
        if e.sensor.contains([',', '"', '\n', '\r']) {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!(
                    "sensor name '{}' cannot be written into events.csv",
                    e.sensor
                ),
            ));
        }
        let mut line = [
            e.time_s.to_string(),
            e.kind.as_str().to_string(),
            e.sensor.clone(),
            number(e.peak_acc_m_s2, 3),
        ]
        .join(",");
        for v in row.angles_deg.iter().chain(&row.velocities_dps) {
            line.push(',');
            line.push_str(&number(*v, 3));
        }
        push_joint_fields(&mut line, &row.pose, |line, c| line.push_str(&number(c, 6)));
        writeln!(out, "{line}")?;
    }
    Ok(())
}

/// One row of an events.csv as a viewer marks it: when, what and on which
/// sensor.
#[derive(Debug, Clone, PartialEq)]
pub struct EventMark {
    /// Session clock, s.
    pub time_s: f64,
    /// `landing`, `impact`, ... as written.
    pub kind: String,
    /// The manifest's name of the sensor that felt it.
    pub sensor: String,
}

/// Reads the time, kind and sensor of each row of an events.csv, in file
/// order (rows go event by event and sensor by sensor, so times may repeat
/// and need not increase).
pub fn read_event_marks(path: &Path) -> Result<Vec<EventMark>, SessionError> {
    let file = crate::session::open_file(path)?;
    let mut table = CsvTable::open(file, path)?;
    let expected: Vec<String> = header().split(',').map(String::from).collect();
    // Only the leading columns are read: a file with more angle or joint
    // columns than this build writes still marks its events.
    let found = &table.header()[..table.header().len().min(3)];
    expect_header(path, found, &expected[..3])?;
    let mut marks = Vec::new();
    while table.next_row()? {
        let text = |i: usize| String::from_utf8_lossy(table.raw(i)).into_owned();
        marks.push(EventMark {
            time_s: table.finite(0)?,
            kind: text(1),
            sensor: text(2),
        });
    }
    Ok(marks)
}

/// An empty field for an unknown value, as in the other outputs.
fn number(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skelfuse_core::events::{Event, EventKind};
    use skelfuse_core::skeleton::Pose;

    fn row(sensor: &str, peak: f64) -> EventRow {
        EventRow {
            event: Event {
                time_s: 1.5,
                kind: EventKind::Landing,
                sensor: sensor.to_string(),
                peak_acc_m_s2: peak,
            },
            angles_deg: vec![1.0; 4],
            velocities_dps: vec![2.0; 4],
            pose: Pose::default(),
        }
    }

    #[test]
    fn an_unknown_peak_is_an_empty_field_and_a_sensor_name_cannot_break_the_row() {
        let mut out = Vec::new();
        write_rows(&mut out, &[row("RS", f64::NAN)]).unwrap();
        let text = String::from_utf8(out).unwrap();
        let fields: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
        assert_eq!(&fields[..4], ["1.5", "landing", "RS", ""]);
        assert_eq!(fields.len(), header().split(',').count());
        let error = write_rows(&mut Vec::new(), &[row("R,S", 30.0)]).unwrap_err();
        assert!(error.to_string().contains("'R,S'"), "{error}");
    }

    #[test]
    fn marks_read_back_what_was_written_and_a_bad_time_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("events.csv");
        write_events_csv(&path, &[row("RS", 30.0), row("LS", f64::NAN)]).unwrap();
        let marks = read_event_marks(&path).unwrap();
        assert_eq!(marks.len(), 2);
        assert_eq!(
            marks[1],
            EventMark {
                time_s: 1.5,
                kind: "landing".into(),
                sensor: "LS".into()
            }
        );
        std::fs::write(&path, format!("{}\nsoon,landing,RS\n", header())).unwrap();
        let error = read_event_marks(&path).unwrap_err().to_string();
        assert!(error.contains("events.csv line 2"), "{error}");
        std::fs::write(&path, "when,kind,sensor\n").unwrap();
        let error = read_event_marks(&path).unwrap_err().to_string();
        assert!(error.contains("'when'"), "{error}");
    }
}
