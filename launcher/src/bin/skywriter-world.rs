//! `skywriter-world`: the world process of `skywriter run` (processes mode). Started by
//! the launcher; see `world::server`.

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// The world process of a Skywriter run (started by `skywriter run`).
#[derive(Parser)]
#[command(name = "skywriter-world", version)]
struct Args {
    /// Run id (service-name and file prefix, starts with "skyw").
    #[arg(long)]
    run_id: String,
    /// The resolved scenario file.
    #[arg(long)]
    scenario: PathBuf,
    /// The run directory to write.
    #[arg(long)]
    out: PathBuf,
    /// Seconds to wait for all agents to connect.
    #[arg(long, default_value_t = 60.0)]
    startup_timeout_s: f64,
    /// Propagation worker threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Print progress lines on stdout.
    #[arg(long)]
    progress: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let r = world::server::run(&world::server::ServerArgs {
        run_id: a.run_id,
        scenario: a.scenario,
        out: a.out,
        startup_timeout_s: a.startup_timeout_s,
        threads: a.threads,
        progress: a.progress,
    });
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skywriter-world: error: {e}");
            ExitCode::from(2)
        }
    }
}
