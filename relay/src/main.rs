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
    /// A TCP proxy that delays what it forwards and stalls it as a lost TCP segment
    /// would (for benchmarks where the kernel has no netem).
    Proxy {
        /// Address to listen on, e.g. 10.0.0.1:7448.
        #[arg(long)]
        listen: String,
        /// Address to forward each connection to, e.g. 10.0.0.2:7447.
        #[arg(long)]
        connect: String,
        /// Added one-way delay, ms (each direction).
        #[arg(long, default_value_t = 0.0)]
        delay_ms: f64,
        /// Probability that a chunk is lost: it and what follows it wait --rto-ms more.
        #[arg(long, default_value_t = 0.0)]
        loss: f64,
        /// What a loss costs, ms (a TCP retransmission timeout).
        #[arg(long, default_value_t = 200.0)]
        rto_ms: f64,
        /// Seed of the loss draws.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// A bare Zenoh ping-pong: `--listen` echoes, `--connect` times.
    BenchZenoh {
        #[arg(long, conflicts_with = "connect", required_unless_present = "connect")]
        listen: Option<String>,
        #[arg(long)]
        connect: Option<String>,
        /// Ping sizes, bytes (comma-separated).
        #[arg(long, value_delimiter = ',', default_value = "1652")]
        payload: Vec<usize>,
        /// Pongs per ping (a host sends one command per agent).
        #[arg(long, default_value_t = 1)]
        replies: u32,
        /// Bytes of each pong (a command: 128).
        #[arg(long, default_value_t = 128)]
        pong_bytes: u32,
        #[arg(long, default_value_t = 2000)]
        steps: usize,
        #[arg(long, default_value_t = 200)]
        warmup: usize,
        /// Write the results (JSON) here too.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
    },
}

fn ms(x: f64, what: &str) -> Result<std::time::Duration, String> {
    if x.is_finite() && x >= 0.0 {
        Ok(std::time::Duration::from_secs_f64(x / 1000.0))
    } else {
        Err(format!("{what} {x}: a number of ms ≥ 0"))
    }
}

fn proxy(
    listen: &str,
    connect: &str,
    delay_ms: f64,
    loss: f64,
    rto_ms: f64,
    seed: u64,
) -> Result<(), String> {
    use relay::proxy::{serve, Spec, Stats};
    let spec = Spec {
        delay: ms(delay_ms, "--delay-ms")?,
        loss,
        rto: ms(rto_ms, "--rto-ms")?,
        seed,
    };
    spec.check()?;
    relay::procs::catch_termination();
    let l = std::net::TcpListener::bind(listen).map_err(|e| format!("--listen {listen}: {e}"))?;
    eprintln!(
        "skywriter-relay proxy: {listen} → {connect}, delay {delay_ms} ms, loss {loss} (rto {rto_ms} ms, seed {seed})"
    );
    let stats = std::sync::Arc::new(Stats::default());
    serve(
        l,
        connect,
        spec,
        stats.clone(),
        std::sync::Arc::new(relay::procs::stopping),
    )?;
    eprintln!("skywriter-relay proxy: {}", stats.line());
    Ok(())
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
        What::Proxy {
            listen,
            connect,
            delay_ms,
            loss,
            rto_ms,
            seed,
        } => proxy(&listen, &connect, delay_ms, loss, rto_ms, seed),
        What::BenchZenoh {
            listen,
            connect,
            payload,
            replies,
            pong_bytes,
            steps,
            warmup,
            out,
            zenoh_config,
        } => match (listen, connect) {
            (Some(l), _) => relay::bench_zenoh::echo(&l, zenoh_config.as_deref()),
            (None, Some(c)) => {
                let t = relay::bench_zenoh::Timing {
                    payloads: payload,
                    steps,
                    warmup,
                    shape: relay::bench_zenoh::Shape {
                        replies,
                        pong_bytes,
                    },
                };
                relay::bench_zenoh::time(&c, zenoh_config.as_deref(), &t).and_then(|v| match out {
                    Some(p) => std::fs::write(&p, format!("{v:#}\n"))
                        .map_err(|e| format!("{}: {e}", p.display())),
                    None => Ok(()),
                })
            }
            (None, None) => Err("bench-zenoh: --listen or --connect".into()),
        },
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("skywriter-relay: error: {e}");
            ExitCode::from(2)
        }
    }
}
