//! `skywriter`: the user's command (DESIGN §8).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

mod check;

#[derive(Parser)]
#[command(
    name = "skywriter",
    version,
    about = "Simulate a CubeSat swarm writing an image into the night sky"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Validate a scenario and print what would run, without running it.
    Check {
        scenario: PathBuf,
        /// Override a scenario key by its dotted path, e.g. orbit.altitude_km=300.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Check { scenario, set } => check::run(&scenario, &set),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
