use clap::Parser;

fn main() {
    let cli = human_perspective::cli::Cli::parse();
    if let Err(e) = human_perspective::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(e.exit_code());
    }
}
