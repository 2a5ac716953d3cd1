//! `skelfuse study`: every session of a folder fused as `fuse` does (in
//! parallel), each into its own output folder, and the study's summary:
//! study.csv (every session's scores) and study.md (per joint over the
//! sessions). A session that cannot be fused is named with its reason and
//! the others go on.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args as ClapArgs, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use skelfuse::eval::study::SessionScores;
use skelfuse::pipeline::FuseOptions;
use skelfuse::report::session::Report;
use skelfuse::report::study::{write_study_csv, write_study_markdown, StudyOutcome};
use skelfuse::results::output_set::{OutputSet, RunInfo};

use skelfuse::fused::{fuse_folder, session_name, EventRequest, Exports};

use super::fuse::ExportArgs;

/// Fuse every session folder (a subfolder with a session.toml) of a study
/// and summarise the accuracy over the sessions.
#[derive(ClapArgs)]
pub struct Args {
    /// The folder whose subfolders are the sessions.
    sessions: PathBuf,
    /// Output folder: one subfolder per session (what `fuse` writes),
    /// study.csv and study.md.
    #[arg(long)]
    out: PathBuf,
    /// `full`: every calibration (default); `paper`: the paper's method.
    #[arg(long, value_enum, default_value_t = Method::Full)]
    method: Method,
    /// Also detect key events in every session (events.csv, gait).
    #[arg(long)]
    events: bool,
    /// Sessions fused at once; default: one per core.
    #[arg(long)]
    jobs: Option<usize>,
    /// Every session's exports, as `fuse` writes them.
    #[command(flatten)]
    exports: ExportArgs,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    Paper,
    Full,
}

pub fn run(args: Args) -> Result<()> {
    let sessions = session_folders(&args.sessions)?;
    let options = match args.method {
        Method::Paper => FuseOptions::paper(),
        Method::Full => FuseOptions::default(),
    };
    let events = args.events.then(|| EventRequest::new(false));
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(jobs) = args.jobs {
        if jobs == 0 {
            bail!("--jobs must be at least 1");
        }
        pool = pool.num_threads(jobs);
    }
    let pool = pool.build().context("starting the worker threads")?;
    let overall = ProgressBar::new(sessions.len() as u64);
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} sessions") {
        overall.set_style(style);
    }
    let exports = Exports::from(&args.exports);
    let results: Vec<(String, Result<Option<Report>>)> = pool.install(|| {
        sessions
            .par_iter()
            .map(|dir| {
                let name = session_name(dir);
                let result = fuse_folder(
                    dir,
                    &args.out.join(&name),
                    &options,
                    events.as_ref(),
                    &exports,
                    &mut |_| {},
                )
                .map_err(anyhow::Error::from);
                overall.inc(1);
                overall.println(format!(
                    "{name}: {}",
                    if result.is_ok() { "fused" } else { "failed" }
                ));
                (name, result)
            })
            .collect()
    });
    overall.finish_and_clear();
    let (mut scored, mut unscored, mut failures) = (Vec::new(), Vec::new(), Vec::new());
    for (name, result) in results {
        match result {
            Ok(Some(report)) => scored.push(session_scores(name, &report)),
            // Fused all the same: a study of unlabelled recordings is a batch.
            Ok(None) => unscored.push(name),
            Err(e) => failures.push((name, format!("{e:#}"))),
        }
    }
    let mut set = OutputSet::begin(&args.out)?;
    write_study_csv(&set.file("study.csv"), &scored)?;
    let title = format!("Study: {}", args.sessions.display());
    let outcome = StudyOutcome {
        scored: &scored,
        unscored: &unscored,
        failures: &failures,
    };
    write_study_markdown(&set.file("study.md"), &title, &outcome)?;
    set.finish(&RunInfo {
        input: args.sessions.clone(),
        options: serde_json::json!({
            "fuse": options,
            "events": events,
            "exports": exports,
        }),
    })?;
    println!(
        "{} of {} sessions scored -> {}",
        scored.len(),
        sessions.len(),
        args.out.join("study.md").display()
    );
    for (name, why) in &failures {
        eprintln!("{name}: {why}");
    }
    if !failures.is_empty() {
        bail!(
            "{} session(s) could not be fused (see study.md)",
            failures.len()
        );
    }
    Ok(())
}

/// The subfolders holding a session.toml, in name order.
fn session_folders(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.join("session.toml").is_file())
        .collect();
    found.sort();
    if found.is_empty() {
        bail!(
            "{}: no session folder (a subfolder with a session.toml)",
            dir.display()
        );
    }
    Ok(found)
}

/// The report's angle and velocity scores; velocity methods are named
/// `<method> velocity` (their unit is deg/s).
fn session_scores(session: String, report: &Report) -> SessionScores {
    let angles = report
        .methods
        .iter()
        .map(|m| (m.name.clone(), m.scores.clone()));
    let velocities = report
        .velocities
        .iter()
        .map(|m| (format!("{} velocity", m.name), m.scores.clone()));
    SessionScores {
        session,
        methods: angles.chain(velocities).collect(),
    }
}
