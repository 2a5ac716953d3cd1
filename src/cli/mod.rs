//! Command-line parsing and dispatch. Commands only: every computation lives
//! in the library.

mod bridge;
mod demo;
mod eval;
mod eval_orientation;
mod fuse;
mod import;
mod live;
mod orient;
mod send;
mod simulate;
mod study;
mod view;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Kinect + wearable IMU fusion into an accurate, high-rate human skeleton
/// and joint angles.
#[derive(Parser)]
#[command(name = "skelfuse", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Demo(demo::Args),
    Fuse(fuse::Args),
    Simulate(simulate::Args),
    Eval(eval::Args),
    Orient(orient::Args),
    EvalOrientation(eval_orientation::Args),
    Import(import::Args),
    Study(study::Args),
    View(view::Args),
    Live(live::Args),
    Send(send::Args),
    Bridge(bridge::Args),
}

pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(args) => demo::run(args),
        Command::Fuse(args) => fuse::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::Orient(args) => orient::run(args),
        Command::Eval(args) => eval::run(args),
        Command::EvalOrientation(args) => eval_orientation::run(args),
        Command::Import(args) => import::run(args),
        Command::Study(args) => study::run(args),
        Command::View(args) => view::run(args),
        Command::Live(args) => live::run(args),
        Command::Send(args) => send::run(args),
        Command::Bridge(args) => bridge::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error_chain(&err));
            ExitCode::FAILURE
        }
    }
}

/// The error and its causes, outermost first, joined by ": ". The library's
/// messages already quote their cause (so that they read whole on their
/// own), so a cause whose text the chain so far already holds is left out
/// instead of being printed twice.
fn error_chain(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let cause = cause.to_string();
        if text.contains(&cause) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&cause);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cause_the_message_already_quotes_is_said_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let err = anyhow::Error::new(skelfuse::atomic::WriteError {
            path: "out/a.csv".into(),
            source: io,
        })
        .context("writing results");
        assert_eq!(
            error_chain(&err),
            "writing results: out/a.csv: cannot write: no such file"
        );
        let plain = anyhow::anyhow!("inner").context("outer");
        assert_eq!(error_chain(&plain), "outer: inner");
    }
}
