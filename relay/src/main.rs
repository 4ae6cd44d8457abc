//! `skywriter-relay`: the Zenoh side of Skywriter across machines. `skywriter host`
//! runs `skywriter-relay daemon`; `skywriter run --hosts` runs `skywriter-relay
//! bridge` (docs/multihost.md).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "skywriter-relay", version)]
struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Subcommand)]
enum What {
    /// Serve runs of other machines' launchers (`skywriter host`).
    Daemon {
        /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447.
        #[arg(long)]
        listen: String,
        /// A Zenoh configuration file (JSON5): TLS, access control.
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
    },
    /// Ask the daemon at an endpoint whether it answers (`skywriter check --hosts`).
    Probe {
        #[arg(long)]
        connect: String,
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
    },
    /// The launcher's end of a run's links (started by `skywriter run --hosts`).
    Bridge {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        scenario: PathBuf,
        #[arg(long)]
        hosts: PathBuf,
        #[arg(long)]
        world_pid: Option<u32>,
    },
}

fn main() -> ExitCode {
    let a = Args::parse();
    let r = match a.what {
        What::Daemon {
            listen,
            zenoh_config,
        } => relay::daemon::serve(&listen, zenoh_config.as_deref()),
        What::Probe {
            connect,
            zenoh_config,
        } => relay::daemon::probe(&connect, zenoh_config.as_deref()).map(|l| println!("{l}")),
        What::Bridge {
            run_id,
            scenario,
            hosts,
            world_pid,
        } => relay::bridge::run(&run_id, &scenario, &hosts, world_pid),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skywriter-relay: error: {e}");
            ExitCode::from(2)
        }
    }
}
