//! A study's files: `study.csv`, every session's score per method and
//! joint (long form, for statistics tools), and `study.md`, the summary
//! over the sessions (mean ± sd, median, worst) with the sessions that
//! could not be fused and why.

use std::fmt::Write as _;
use std::path::Path;

use crate::atomic::{write_atomically, WriteError};
use crate::report::session::joint_label;
use skelfuse_core::eval::study::{summarise, PooledAgreement, SessionScores, Spread};

/// Columns of study.csv.
pub const STUDY_COLUMNS: [&str; 8] = [
    "session",
    "method",
    "column",
    "samples",
    "rmse",
    "pearson_c",
    "mean_offset",
    "rmse_after_offset",
];

/// Writes study.csv; angles in degrees, velocities (methods named
/// `... velocity`) in degrees per second.
pub fn write_study_csv(path: &Path, sessions: &[SessionScores]) -> Result<(), WriteError> {
    write_atomically(path, |out| {
        writeln!(out, "{}", STUDY_COLUMNS.join(","))?;
        for s in sessions {
            for (method, scores) in &s.methods {
                for c in scores {
                    writeln!(
                        out,
                        "{},{},{},{},{},{},{},{}",
                        s.session,
                        method,
                        c.column,
                        c.samples,
                        c.rmse_deg,
                        c.pearson_c,
                        c.mean_offset_deg,
                        c.rmse_after_offset_deg
                    )?;
                }
            }
        }
        Ok(())
    })
}

/// What became of a study's sessions.
pub struct StudyOutcome<'a> {
    /// Fused and scored against their reference.
    pub scored: &'a [SessionScores],
    /// Fused, but without a reference.csv to score against.
    pub unscored: &'a [String],
    /// Not fused: the session and why.
    pub failures: &'a [(String, String)],
}

/// Writes study.md: see [`render_study_markdown`].
pub fn write_study_markdown(
    path: &Path,
    title: &str,
    outcome: &StudyOutcome<'_>,
) -> Result<(), WriteError> {
    let text = render_study_markdown(title, outcome);
    write_atomically(path, |out| out.write_all(text.as_bytes()))
}

/// The summary table per method, then the sessions fused without a
/// reference and those not fused.
pub fn render_study_markdown(title: &str, outcome: &StudyOutcome<'_>) -> String {
    let (sessions, failures) = (outcome.scored, outcome.failures);
    let mut md = format!("# {title}\n\n");
    let _ = writeln!(
        md,
        "{} session(s) scored against their reference, {} fused without one, {} could not be \
         fused. Per joint, over the \
         sessions: RMSE mean ± sd (median, best–worst), Pearson C mean, mean offset ± sd \
         (estimate − reference), and the bias with its 95 % limits of agreement over every \
         instant of every session (Bland & Altman 2007, repeated measurements: the \
         between-session spread of the offsets and the within-session spread together). \
         Angles in degrees, velocities in degrees per second; every session's figures are in \
         study.csv.\n",
        sessions.len(),
        outcome.unscored.len(),
        failures.len()
    );
    let summary = summarise(sessions);
    let mut methods: Vec<&str> = Vec::new();
    for j in &summary {
        if !methods.contains(&j.method.as_str()) {
            methods.push(&j.method);
        }
    }
    for method in methods {
        let _ = writeln!(md, "## {method}\n");
        md.push_str(
            "| joint | sessions | RMSE | median (best–worst) | C | offset | bias [95 % limits] | worst session |\n",
        );
        md.push_str("|---|---|---|---|---|---|---|---|\n");
        for j in summary.iter().filter(|j| j.method == method) {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.2} ({:.2}–{:.2}) | {:.3} | {} | {} | {} |",
                joint_label(&j.column),
                j.sessions,
                mean_sd(&j.rmse_deg, 2),
                j.rmse_deg.median,
                j.rmse_deg.min,
                j.rmse_deg.max,
                j.pearson_c.mean,
                mean_sd(&j.mean_offset_deg, 2),
                agreement(j.agreement.as_ref()),
                j.worst_session
            );
        }
        md.push('\n');
    }
    if !outcome.unscored.is_empty() {
        md.push_str("## Fused without a reference (not scored)\n\n");
        for session in outcome.unscored {
            let _ = writeln!(md, "- {session}");
        }
        md.push('\n');
    }
    if !failures.is_empty() {
        md.push_str("## Sessions not fused\n\n");
        for (session, why) in failures {
            let _ = writeln!(md, "- {session}: {why}");
        }
    }
    md
}

/// `bias [low, high]`, or a dash with one session.
fn agreement(a: Option<&PooledAgreement>) -> String {
    match a {
        Some(a) => {
            let (low, high) = a.limits_deg();
            format!("{:.2} [{low:.2}, {high:.2}]", a.bias_deg)
        }
        None => "–".into(),
    }
}

fn mean_sd(s: &Spread, decimals: usize) -> String {
    if s.sd.is_finite() {
        format!("{:.*} ± {:.*}", decimals, s.mean, decimals, s.sd)
    } else {
        format!("{:.*}", decimals, s.mean)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use skelfuse_core::eval::angles::ColumnScore;

    fn session(name: &str, rmse: f64) -> SessionScores {
        SessionScores {
            session: name.into(),
            methods: vec![(
                "fused".into(),
                vec![ColumnScore {
                    column: "right_knee_flexion_deg".into(),
                    samples: 10,
                    rmse_deg: rmse,
                    pearson_c: 0.99,
                    mean_offset_deg: 0.5,
                    rmse_after_offset_deg: 0.1,
                    limits_of_agreement_deg: (0.3, 0.7),
                    lag_s: 0.0,
                }],
            )],
        }
    }

    #[test]
    fn the_summary_names_the_spread_the_worst_and_the_failures() {
        let sessions = [session("s1", 1.0), session("s2", 3.0)];
        let md = render_study_markdown(
            "Study",
            &StudyOutcome {
                scored: &sessions,
                unscored: &["s4".into()],
                failures: &[("s3".into(), "no session.toml".into())],
            },
        );
        assert!(
            md.contains(
                "2 session(s) scored against their reference, 1 fused without one, 1 could not be"
            ),
            "{md}"
        );
        assert!(
            md.contains("## Fused without a reference (not scored)\n\n- s4\n"),
            "{md}"
        );
        assert!(
            md.contains("| 2 | 2.00 ± 1.41 | 2.00 (1.00–3.00) | 0.990 |"),
            "{md}"
        );
        // Both sessions: offset 0.5, instants 0.1 about it (10 each): no
        // between-session spread, within 10·0.01·2 / (20 − 2).
        let sd = (0.2f64 / 18.0).sqrt();
        let limits = format!("0.50 [{:.2}, {:.2}]", 0.5 - 1.96 * sd, 0.5 + 1.96 * sd);
        assert!(
            md.contains(&format!("| {limits} | s2 |")),
            "{limits} in {md}"
        );
        assert!(md.contains("| s2 |"), "{md}");
        assert!(md.contains("- s3: no session.toml"), "{md}");
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("study.csv");
        write_study_csv(&path, &sessions).unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        assert_eq!(text.lines().count(), 3);
        assert_eq!(
            text.lines().nth(2).unwrap(),
            "s2,fused,right_knee_flexion_deg,10,3,0.99,0.5,0.1"
        );
    }
}
