//! The `skelfuse` command: one subcommand per job, each a thin wrapper that
//! reads files, calls the library and writes results.

mod cli;

fn main() -> std::process::ExitCode {
    skelfuse::panics::install_one_line_hook();
    cli::run()
}
