//! The `human-perspective` binary: parses the command line and runs it
//! ([`human_perspective::cli`]), printing an error and exiting with its code (2 bad input,
//! 1 internal) on failure.

use clap::Parser;

fn main() {
    let cli = human_perspective::cli::Cli::parse();
    if let Err(e) = human_perspective::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
