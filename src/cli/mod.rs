//! Command-line parsing and dispatch. Commands only: every computation lives
//! in the library.

mod demo;
mod eval;
mod eval_orientation;
mod fuse;
mod import;
mod orient;
mod simulate;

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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
