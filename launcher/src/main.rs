//! `skywriter`: the user's command (DESIGN §8).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

use launcher::{bench, check, run, sweep};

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
    /// Run a scenario and write its run directory.
    Run {
        scenario: PathBuf,
        /// Run the world and every agent in this one process.
        #[arg(long)]
        in_process: bool,
        /// Run directory (default runs/<scenario name>-<timestamp>/).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scenario key by its dotted path, e.g. orbit.altitude_km=300.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Run a scenario for each value of one key (in one process, across the cores) and
    /// tabulate the results.
    Sweep {
        scenario: PathBuf,
        /// KEY=V1,V2,... (dotted key, comma-separated values).
        #[arg(long)]
        param: String,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCmd,
    },
    /// Validate a scenario and print what would run, without running it.
    Check {
        scenario: PathBuf,
        /// Override a scenario key by its dotted path, e.g. orbit.altitude_km=300.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

#[derive(Subcommand)]
enum BenchCmd {
    /// Wall time of a whole in-process run and where it goes.
    Study {
        #[arg(default_value = "scenarios/ipm-350km.toml")]
        scenario: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Runs to time.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Check { scenario, set } => check::run(&scenario, &set),
        Cmd::Sweep {
            scenario,
            param,
            set,
            out,
            quiet,
        } => sweep::run(&scenario, &param, &set, out, run::threads(), quiet)
            .map(|d| println!("{}", d.display())),
        Cmd::Bench {
            what:
                BenchCmd::Study {
                    scenario,
                    set,
                    repeat,
                    threads,
                },
        } => bench::study(
            &scenario,
            &set,
            repeat,
            threads.unwrap_or_else(run::threads),
        ),
        Cmd::Run {
            scenario,
            in_process,
            out,
            set,
            quiet,
        } => run::run(&run::RunArgs {
            scenario,
            in_process,
            out,
            set,
            quiet,
        })
        .map(|dir| println!("{}", dir.display())),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
