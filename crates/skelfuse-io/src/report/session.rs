//! The evaluation report, `report.md` for people and `report.json` for
//! scripts, both written atomically. The Markdown follows the paper's
//! Table 1: one row per joint angle, RMSE and correlation C for each
//! method (e.g. fused and Kinect); a second table gives what Table 1 does
//! not: the mean offset, the RMSE once it is removed, the lag and the
//! sample count. Free-form notes from the pipeline (sync residuals,
//! rejected frames, inputs) follow as sections.
//!
//! In the JSON an undefined metric (NaN) is `null`; in the Markdown it is
//! `n/a`. The JSON carries `schema_version` ([`REPORT_SCHEMA_VERSION`]),
//! the `skelfuse_version` that wrote it and the `input` session folder.
//! Angle scores are in degrees (`rmse_deg`, `mean_offset_deg`, ...);
//! velocity scores in deg/s under their own names (`rmse_dps`,
//! `mean_offset_dps`, `rmse_after_offset_dps`, `limits_of_agreement_dps`).
//!
//! `motion_s` is the scored interval `[from, to]` and `stand_s` the stand
//! the reference skeleton came from (s, session clock); a reader should
//! take both as optional.
//!
//! Schema versions: 2 added `schema_version`, `skelfuse_version`, `input`
//! and named the velocity scores `*_dps`; version 1 (no `schema_version`
//! key) had them under the angles' `*_deg` names.

use std::io;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::atomic::{write_atomically, WriteError};
use skelfuse_core::eval::angles::ColumnScore;
use skelfuse_core::events::gait::GaitKind;
use skelfuse_core::pipeline::gait::LegGait;

/// The layout of report.json (see the module's notes).
pub const REPORT_SCHEMA_VERSION: u32 = 2;

/// An evaluation report.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Report {
    /// Layout version of report.json, [`REPORT_SCHEMA_VERSION`] when written by this crate.
    pub schema_version: u32,
    /// Version of skelfuse that wrote the report (the crate's package version).
    pub skelfuse_version: String,
    /// The session folder as given.
    pub input: String,
    /// Heading of report.md (its first line, `# title`).
    pub title: String,
    /// The scored interval, session clock (s): the motion after the jumps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion_s: Option<(f64, f64)>,
    /// The stand the reference skeleton was taken from, session clock (s):
    /// the calibration pose for OpenSense's IMU placer.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stand_s: Option<(f64, f64)>,
    /// One entry per method compared with the reference, in table order.
    pub methods: Vec<MethodScores>,
    /// The same for the angles' time derivatives (deg/s), when scored.
    #[serde(serialize_with = "velocity_scores")]
    pub velocities: Vec<MethodScores>,
    /// Free-form sections (sync residuals, rejected frames, inputs), in order, after the tables.
    pub notes: Vec<Note>,
    /// Gait per leg (`fuse --events`), when steps were found.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub gait: Vec<GaitLeg>,
}

/// The gait of one leg: strides from initial contact to initial contact.
/// Means and standard deviations over the strides; NaN (JSON `null`) when
/// undefined.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GaitLeg {
    /// `right` or `left`.
    pub leg: String,
    /// Name of the shank sensor the contacts come from.
    pub sensor: String,
    /// Number of initial contacts (heel strikes) found within the motion.
    pub initial_contacts: usize,
    /// Number of toe-offs found within the motion.
    pub toe_offs: usize,
    /// Number of strides (initial contact to the next, with one toe-off between).
    pub strides: usize,
    /// Cadence, steps per minute; NaN when undefined.
    pub cadence_steps_per_min: f64,
    /// Stride duration, s.
    pub stride_s: MeanSd,
    /// Stance duration (initial contact to toe-off), s.
    pub stance_s: MeanSd,
    /// Swing duration (toe-off to the next initial contact), s.
    pub swing_s: MeanSd,
    /// Stance as a percentage of the stride; NaN when undefined.
    pub stance_percent: f64,
    /// Swing as a percentage of the stride; NaN when undefined.
    pub swing_percent: f64,
    /// Knee flexion range of motion per stride, degrees.
    pub knee_rom_deg: MeanSd,
    /// Why the leg has no contact, when it has none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// A mean and a standard deviation over strides; each NaN (JSON `null`) when undefined.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanSd {
    /// The mean, in the unit the field holding it names.
    pub mean: f64,
    /// The standard deviation, same unit as the mean.
    pub sd: f64,
}

/// The scores of one method (a source of estimated angles).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodScores {
    /// Name of the method, as the tables show it (e.g. `fused`, `Kinect`).
    pub name: String,
    /// One score per angle column, in table order; for velocities the `*_deg` fields hold deg/s.
    pub scores: Vec<ColumnScore>,
}

/// A section of free-form notes: a heading and its lines.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Note {
    /// Section heading (a `##` heading in report.md).
    pub heading: String,
    /// Lines of the section, each a Markdown list item.
    pub lines: Vec<String>,
}

/// A velocity score as report.json names it: deg/s.
#[derive(Serialize)]
struct VelocityScore<'a> {
    column: &'a str,
    samples: usize,
    rmse_dps: f64,
    pearson_c: f64,
    mean_offset_dps: f64,
    rmse_after_offset_dps: f64,
    limits_of_agreement_dps: (f64, f64),
    lag_s: f64,
}

#[derive(Serialize)]
struct VelocityMethod<'a> {
    name: &'a str,
    scores: Vec<VelocityScore<'a>>,
}

fn velocity_scores<S: serde::Serializer>(
    methods: &[MethodScores],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let methods: Vec<VelocityMethod<'_>> = methods
        .iter()
        .map(|m| VelocityMethod {
            name: &m.name,
            scores: m
                .scores
                .iter()
                .map(|s| VelocityScore {
                    column: &s.column,
                    samples: s.samples,
                    rmse_dps: s.rmse_deg,
                    pearson_c: s.pearson_c,
                    mean_offset_dps: s.mean_offset_deg,
                    rmse_after_offset_dps: s.rmse_after_offset_deg,
                    limits_of_agreement_dps: s.limits_of_agreement_deg,
                    lag_s: s.lag_s,
                })
                .collect(),
        })
        .collect();
    serializer.collect_seq(methods)
}

impl Report {
    /// An empty report with `title`, the current schema and crate versions, and everything else empty or None.
    pub fn new(title: impl Into<String>) -> Self {
        Report {
            schema_version: REPORT_SCHEMA_VERSION,
            skelfuse_version: env!("CARGO_PKG_VERSION").to_string(),
            title: title.into(),
            ..Default::default()
        }
    }

    /// Appends the angle scores of one method (a column of Table 1).
    pub fn add_method(&mut self, name: impl Into<String>, scores: Vec<ColumnScore>) {
        self.methods.push(MethodScores {
            name: name.into(),
            scores,
        });
    }

    /// Appends a section of free-form notes.
    pub fn add_note(&mut self, heading: impl Into<String>, lines: Vec<String>) {
        self.notes.push(Note {
            heading: heading.into(),
            lines,
        });
    }

    /// Scores of the angular velocities of one method.
    pub fn add_velocity_method(&mut self, name: impl Into<String>, scores: Vec<ColumnScore>) {
        self.velocities.push(MethodScores {
            name: name.into(),
            scores,
        });
    }
}

/// The columns of some methods' scores, in first-seen order.
fn columns_of(methods: &[MethodScores]) -> Vec<&str> {
    let mut seen: Vec<&str> = Vec::new();
    for s in methods.iter().flat_map(|m| &m.scores) {
        if !seen.contains(&s.column.as_str()) {
            seen.push(&s.column);
        }
    }
    seen
}

/// Writes `report.md` and `report.json` into `dir`; returns their paths.
pub fn write_report(dir: &Path, report: &Report) -> Result<(PathBuf, PathBuf), WriteError> {
    let md = dir.join("report.md");
    let json = dir.join("report.json");
    write_report_markdown(&md, report)?;
    write_report_json(&json, report)?;
    Ok((md, json))
}

/// Writes report.md to `path`, atomically.
pub fn write_report_markdown(path: &Path, report: &Report) -> Result<(), WriteError> {
    let text = render_markdown(report);
    write_atomically(path, |out| out.write_all(text.as_bytes()))
}

/// Writes report.json to `path`, atomically, pretty-printed with a final newline.
pub fn write_report_json(path: &Path, report: &Report) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        serde_json::to_writer_pretty(&mut *out, report).map_err(io::Error::other)?;
        out.write_all(b"\n")
    })
}

/// The Markdown text of a report.
pub fn render_markdown(report: &Report) -> String {
    format!(
        "{}{}{}",
        markdown_title(report),
        markdown_tables(report),
        markdown_notes(report)
    )
}

/// The title line.
pub fn markdown_title(report: &Report) -> String {
    format!("# {}\n\n", one_line(&report.title))
}

/// Table 1 and the tables after it (agreement, velocities, gait).
pub fn markdown_tables(report: &Report) -> String {
    let mut md = String::new();
    if !report.methods.is_empty() {
        md.push_str(&table_1(
            "Joint angles against the reference",
            &report.methods,
            "°",
        ));
        md.push_str(&details_table(report));
    }
    if !report.velocities.is_empty() {
        md.push_str(&table_1(
            "Angular velocities against the reference's derivative",
            &report.velocities,
            "°/s",
        ));
    }
    if !report.gait.is_empty() {
        md.push_str(&gait_table(&report.gait));
    }
    md
}

/// The steps' notes, a section each.
pub fn markdown_notes(report: &Report) -> String {
    let mut md = String::new();
    for note in &report.notes {
        md.push_str(&format!("## {}\n\n", one_line(&note.heading)));
        for line in &note.lines {
            md.push_str(&format!("- {}\n", one_line(line)));
        }
        md.push('\n');
    }
    md
}

/// One row per leg: strides, cadence, phases, knee range of motion.
fn gait_table(legs: &[GaitLeg]) -> String {
    let header: Vec<String> = [
        "Leg",
        "Sensor",
        "ICs / TOs",
        "Strides",
        "Cadence (steps/min)",
        "Stride (s)",
        "Stance (s)",
        "Swing (s)",
        "Stance / swing (% of stride)",
        "Knee flexion ROM per stride (°)",
    ]
    .map(String::from)
    .to_vec();
    let pm =
        |m: MeanSd, d: usize| format!("{} ± {}", number(Some(m.mean), d), number(Some(m.sd), d));
    let rows = legs.iter().map(|g| {
        vec![
            cell(&g.leg),
            cell(&g.sensor),
            format!("{} / {}", g.initial_contacts, g.toe_offs),
            g.strides.to_string(),
            number(Some(g.cadence_steps_per_min), 1),
            pm(g.stride_s, 3),
            pm(g.stance_s, 3),
            pm(g.swing_s, 3),
            format!(
                "{} / {}",
                number(Some(g.stance_percent), 1),
                number(Some(g.swing_percent), 1)
            ),
            pm(g.knee_rom_deg, 1),
        ]
    });
    let notes: String = legs
        .iter()
        .filter_map(|g| {
            Some(format!(
                "- {} ({}): {}\n",
                cell(&g.leg),
                cell(&g.sensor),
                one_line(g.note.as_ref()?)
            ))
        })
        .collect();
    format!(
        "## Gait\n\nFoot contacts from each shank sensor (the ankle's height by \
         strapdown integration between rests) within the motion; a stride runs from \
         an initial contact to the next, with one toe-off between.\n\n{}\n{}",
        markdown_table(&header, rows),
        if notes.is_empty() {
            String::new()
        } else {
            format!("{notes}\n")
        }
    )
}

/// RMSE and C per joint and method, the paper's layout.
fn table_1(heading: &str, methods: &[MethodScores], unit: &str) -> String {
    let mut header = vec!["Joint angle".to_string()];
    for m in methods {
        let name = cell(&m.name);
        header.push(format!("{name} RMSE ({unit})"));
        header.push(format!("{name} C"));
    }
    let rows = columns_of(methods).into_iter().map(|column| {
        let mut row = vec![joint_label(column)];
        for m in methods {
            let s = find(m, column);
            row.push(number(s.map(|s| s.rmse_deg), 2));
            row.push(number(s.map(|s| s.pearson_c), 3));
        }
        row
    });
    format!("## {heading}\n\n{}\n", markdown_table(&header, rows))
}

/// Offset, RMSE after offset, lag and samples per joint and method.
fn details_table(report: &Report) -> String {
    let header: Vec<String> = [
        "Method",
        "Joint angle",
        "Mean offset (°)",
        "RMSE after offset (°)",
        "95 % limits of agreement (°)",
        "Lag (ms)",
        "Samples",
    ]
    .map(String::from)
    .to_vec();
    let rows = report.methods.iter().flat_map(|m| {
        m.scores.iter().map(|s| {
            vec![
                cell(&m.name),
                joint_label(&s.column),
                number(Some(s.mean_offset_deg), 2),
                number(Some(s.rmse_after_offset_deg), 2),
                limits(s.limits_of_agreement_deg),
                number(Some(s.lag_s * 1000.0), 1),
                s.samples.to_string(),
            ]
        })
    });
    format!(
        "Mean offset is estimate − reference; the limits of agreement are the offset ± 1.96 standard deviations of the difference (Bland & Altman 1986): 95 % of the instants' errors lie between them; lag > 0: the estimate is late.\n\n{}\n",
        markdown_table(&header, rows)
    )
}

fn find<'a>(method: &'a MethodScores, column: &str) -> Option<&'a ColumnScore> {
    method.scores.iter().find(|s| s.column == column)
}

fn markdown_table(header: &[String], rows: impl Iterator<Item = Vec<String>>) -> String {
    let mut text = format!("| {} |\n", header.join(" | "));
    // Names left, numbers right, as a reader scans them.
    let align: Vec<&str> = (0..header.len())
        .map(|i| if i == 0 { ":--" } else { "--:" })
        .collect();
    text.push_str(&format!("|{}|\n", align.join("|")));
    for row in rows {
        text.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    text
}

/// `right_knee_flexion_deg` → `Right knee flexion`: the unit moves to the
/// column header.
pub fn joint_label(column: &str) -> String {
    let stem = column
        .strip_suffix("_deg")
        .or_else(|| column.strip_suffix("_dps"))
        .unwrap_or(column);
    let words = stem.replace('_', " ");
    let mut chars = words.chars();
    let label = match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => String::new(),
    };
    cell(&label)
}

/// Limits of agreement as `low to high`.
fn limits((low, high): (f64, f64)) -> String {
    if low.is_finite() && high.is_finite() {
        format!("{low:.2} to {high:.2}")
    } else {
        "n/a".to_string()
    }
}

fn number(value: Option<f64>, decimals: usize) -> String {
    match value {
        Some(v) if v.is_finite() => format!("{v:.decimals$}"),
        _ => "n/a".to_string(),
    }
}

/// Text safe inside a table cell: a `|` or a line break would end it.
fn cell(text: &str) -> String {
    one_line(text).replace('|', "\\|")
}

fn one_line(text: &str) -> String {
    text.replace(['\r', '\n'], " ")
}

/// The report's gait section: every leg with a shank sensor, those without
/// a contact with the reason.
pub fn gait_report(legs: &[LegGait]) -> Vec<GaitLeg> {
    legs.iter()
        .filter(|l| l.note.is_some() || l.events.iter().any(|e| e.kind == GaitKind::InitialContact))
        .map(|l| {
            let count = |k| l.events.iter().filter(|e| e.kind == k).count();
            let s = &l.summary;
            let pair = |mean, sd| MeanSd { mean, sd };
            GaitLeg {
                leg: l.leg.to_string(),
                sensor: l.sensor.clone(),
                initial_contacts: count(GaitKind::InitialContact),
                toe_offs: count(GaitKind::ToeOff),
                strides: s.strides,
                cadence_steps_per_min: s.cadence_steps_per_min,
                stride_s: pair(s.mean_stride_s, s.sd_stride_s),
                stance_s: pair(s.mean_stance_s, s.sd_stance_s),
                swing_s: pair(s.mean_swing_s, s.sd_swing_s),
                stance_percent: s.stance_percent,
                swing_percent: s.swing_percent,
                knee_rom_deg: pair(s.mean_knee_rom_deg, s.sd_knee_rom_deg),
                note: l.note.clone(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(column: &str, rmse: f64, c: f64) -> ColumnScore {
        ColumnScore {
            column: column.into(),
            samples: 100,
            rmse_deg: rmse,
            pearson_c: c,
            mean_offset_deg: -1.25,
            rmse_after_offset_deg: 0.5,
            limits_of_agreement_deg: (-2.23, -0.27),
            lag_s: 0.012,
        }
    }

    fn example() -> Report {
        let mut r = Report::new("kick_cmu11_01");
        r.add_method(
            "fused",
            vec![
                s("right_knee_flexion_deg", 4.321, 0.98765),
                s("left_knee_flexion_deg", f64::NAN, f64::NAN),
            ],
        );
        r.add_method("Kinect", vec![s("right_knee_flexion_deg", 9.0, 0.9)]);
        r.add_velocity_method(
            "fused",
            vec![s("right_knee_flexion_velocity_dps", 30.5, 0.9)],
        );
        r.add_note("Sync", vec!["RA residual 3.1 ms".into(), "a|b".into()]);
        r
    }

    #[test]
    fn markdown_has_table_1_with_units_and_the_details() {
        let md = render_markdown(&example());
        assert!(md.starts_with("# kick_cmu11_01\n"), "{md}");
        assert!(
            md.contains("| Joint angle | fused RMSE (°) | fused C | Kinect RMSE (°) | Kinect C |"),
            "{md}"
        );
        assert!(
            md.contains("| Right knee flexion | 4.32 | 0.988 | 9.00 | 0.900 |"),
            "{md}"
        );
        assert!(
            md.contains("| Left knee flexion | n/a | n/a | n/a | n/a |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| fused | Right knee flexion | -1.25 | 0.50 | -2.23 to -0.27 | 12.0 | 100 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("## Sync\n\n- RA residual 3.1 ms\n- a|b\n"),
            "{md}"
        );
    }

    #[test]
    fn both_files_are_written_and_json_has_nulls_for_nan() {
        let dir = tempfile::tempdir().unwrap();
        let (md, json) = write_report(dir.path(), &example()).unwrap();
        assert_eq!(
            std::fs::read_to_string(md).unwrap(),
            render_markdown(&example())
        );
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(json).unwrap()).unwrap();
        let fused = &v["methods"][0];
        assert_eq!(fused["name"], "fused");
        assert_eq!(fused["scores"][0]["rmse_deg"], 4.321);
        assert!(fused["scores"][1]["pearson_c"].is_null());
        assert_eq!(v["notes"][0]["lines"][0], "RA residual 3.1 ms");
        assert_eq!(v["schema_version"], REPORT_SCHEMA_VERSION);
        assert_eq!(v["skelfuse_version"], env!("CARGO_PKG_VERSION"));
        let velocity = &v["velocities"][0]["scores"][0];
        assert_eq!(velocity["rmse_dps"], 30.5);
        assert_eq!(velocity["mean_offset_dps"], -1.25);
        assert!(velocity.get("rmse_deg").is_none(), "{velocity}");
        assert_eq!(fused["scores"][0]["mean_offset_deg"], -1.25);
    }

    #[test]
    fn labels_drop_the_unit_and_cells_stay_in_their_column() {
        assert_eq!(
            joint_label("right_elbow_flexion_deg"),
            "Right elbow flexion"
        );
        assert_eq!(joint_label("x|y"), "X\\|y");
        assert_eq!(joint_label(""), "");
    }
}
