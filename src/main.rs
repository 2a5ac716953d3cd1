//! The `skelfuse` command: one subcommand per job, each a thin wrapper that
//! reads files, calls the library and writes results.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
