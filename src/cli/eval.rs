//! `skelfuse eval`: an angles file (what `fuse` writes) against a
//! reference.csv, per column: RMSE, correlation C, mean offset, RMSE after
//! the offset and, on request, the lag, as the paper's Table 1 reports, and
//! Bland & Altman's 95 % limits of agreement.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use clap::Args as ClapArgs;

use skelfuse::eval::angles::{score, AngleSeries, ColumnScore, ScoreOptions};
use skelfuse::report::session::{write_report_json, Report};
use skelfuse::results::angles_csv::read_angles_csv;
use skelfuse::session::REFERENCE_COLUMNS;

/// Score estimated joint angles against a gold standard. The estimate is
/// resampled linearly onto the reference times; gaps (empty or NaN) on
/// either side are skipped. Both files are on the session clock.
#[derive(ClapArgs)]
pub struct Args {
    /// Estimated angles: time_s,<angle columns, degrees> (angles.csv or
    /// kinect_angles.csv of `fuse`).
    angles: PathBuf,
    /// Gold-standard angles in the reference.csv layout.
    reference: PathBuf,
    /// Search the lag in ±S seconds that maximises C and score at it.
    #[arg(long, value_name = "S")]
    max_lag: Option<f64>,
    /// Grid step of the lag search, seconds (default: the reference's
    /// median step; the best grid lag is refined by a parabola).
    #[arg(long, value_name = "S", requires = "max_lag")]
    lag_step: Option<f64>,
    /// Columns to score (default: the four flexion angles).
    #[arg(long, value_delimiter = ',', value_name = "A,B,...")]
    columns: Vec<String>,
    /// Score only reference times from S seconds on.
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Score only reference times up to S seconds.
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// Also write the scores as a JSON report.
    #[arg(long, value_name = "OUT")]
    json: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let estimate = read_angles_csv(&args.angles)?;
    let reference = read_angles_csv(&args.reference)?;
    let columns: Vec<String> = if args.columns.is_empty() {
        REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect()
    } else {
        args.columns.clone()
    };
    require_columns(&args.angles, &estimate, &columns)?;
    require_columns(&args.reference, &reference, &columns)?;
    let options = ScoreOptions {
        max_lag_s: args.max_lag,
        lag_step_s: args.lag_step,
        interval: interval(args.from, args.to)?,
    };
    let scores = score(&estimate, &reference, &columns, &options)?;
    print_table(&scores);
    if let Some(out) = &args.json {
        let report = report(&args, scores);
        write_report_json(out, &report)?;
        eprintln!("scores -> {}", out.display());
    }
    Ok(())
}

fn require_columns(path: &Path, series: &AngleSeries, columns: &[String]) -> Result<()> {
    for column in columns {
        if column.is_empty() {
            bail!("--columns has an empty name");
        }
        if series.column(column).is_none() {
            bail!(
                "{}: no column '{column}' (it has: {})",
                path.display(),
                series.column_names().collect::<Vec<_>>().join(", ")
            );
        }
    }
    Ok(())
}

fn interval(from: Option<f64>, to: Option<f64>) -> Result<Option<(f64, f64)>> {
    if from.is_none() && to.is_none() {
        return Ok(None);
    }
    let from = from.unwrap_or(f64::NEG_INFINITY);
    let to = to.unwrap_or(f64::INFINITY);
    if from.is_nan() || to.is_nan() || from >= to {
        bail!("--from {from} must come before --to {to}");
    }
    Ok(Some((from, to)))
}

fn print_table(scores: &[ColumnScore]) {
    let width = scores
        .iter()
        .map(|s| s.column.len())
        .chain(["column".len()])
        .max()
        .unwrap_or(6);
    println!(
        "{:<width$}  {:>8}  {:>9}  {:>7}  {:>10}  {:>15}  {:>8}  {:>11}  {:>12}",
        "column",
        "samples",
        "RMSE_deg",
        "C",
        "offset_deg",
        "RMSE_offset_deg",
        "lag_ms",
        "LoA_low_deg",
        "LoA_high_deg"
    );
    for s in scores {
        println!(
            "{:<width$}  {:>8}  {:>9}  {:>7}  {:>10}  {:>15}  {:>8}  {:>11}  {:>12}",
            s.column,
            s.samples,
            fixed(s.rmse_deg, 3),
            fixed(s.pearson_c, 4),
            fixed(s.mean_offset_deg, 3),
            fixed(s.rmse_after_offset_deg, 3),
            fixed(s.lag_s * 1000.0, 1),
            fixed(s.limits_of_agreement_deg.0, 3),
            fixed(s.limits_of_agreement_deg.1, 3)
        );
    }
}

/// `v` with `decimals` digits; a value that rounds to zero prints without a
/// sign, since "-0.0" reads as a finding.
fn fixed(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => text,
    }
}

fn report(args: &Args, scores: Vec<ColumnScore>) -> Report {
    let name = args
        .angles
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "estimate".into());
    let mut report = Report::new(format!("{} against {}", name, args.reference.display()));
    report.add_method(name, scores);
    let mut inputs = vec![
        format!("estimate: {}", args.angles.display()),
        format!("reference: {}", args.reference.display()),
    ];
    if let Some(m) = args.max_lag {
        inputs.push(format!("lag searched in ±{m} s (maximum C)"));
    }
    if args.from.is_some() || args.to.is_some() {
        inputs.push(format!(
            "reference times from {} to {} s",
            args.from.map_or("start".into(), |v| v.to_string()),
            args.to.map_or("end".into(), |v| v.to_string())
        ));
    }
    report.add_note("Inputs", inputs);
    report
}
