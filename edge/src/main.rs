//! `wayfinder-edge`: the wearable's command line. Parses the arguments, sets
//! up logging and hands over to [`wayfinder_edge::cli::run`].

use clap::Parser;

fn main() -> std::process::ExitCode {
    let cli = wayfinder_edge::cli::Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match wayfinder_edge::cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line: the error and its causes.
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
