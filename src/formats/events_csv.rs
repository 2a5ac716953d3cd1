//! `events.csv`, what `fuse --events` writes: one row per event and sensor,
//! `time_s,kind,sensor,peak_acc_m_s2`, then the four flexion angles and their
//! velocities at the event, then the fused joint positions (`_x,_y,_z` in
//! kinect.csv order; empty where unknown).

use std::io::{self, Write};
use std::path::Path;

use super::atomic::{write_atomically, WriteError};
use super::skeleton_csv::{joint_columns, push_joint_fields};
use crate::angles::FLEXION_COLUMNS;
use crate::pipeline::EventRow;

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
    use crate::events::{Event, EventKind};
    use crate::skeleton::Pose;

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
}
