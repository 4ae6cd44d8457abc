//! `skywriter`: the user's command (docs/design.md, User-facing contract).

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
        /// Serve a live page of the run at ADDR:PORT (default 127.0.0.1 and a free
        /// port); its URL, with the token actions need, is printed on stderr.
        #[arg(long, value_name = "ADDR:PORT", num_args = 0..=1, default_missing_value = launcher::page::DEFAULT_BIND)]
        view: Option<String>,
        /// With --view: keep serving the finished run (as a replay, with its files)
        /// until Ctrl-C.
        #[arg(long, requires = "view")]
        view_keep: bool,
        /// At most so many steps per wall second (to watch a fast run; the page can
        /// change it). The trajectories do not change.
        #[arg(long, value_name = "STEPS_PER_S")]
        pace: Option<f64>,
        /// Run some satellites' agents on other machines: a hosts file of `[[host]]`
        /// entries (`connect = "tcp/ADDR:PORT"`, `satellites = [first, last]`), each
        /// served by `skywriter host --listen` there (docs/multihost.md).
        #[arg(long, value_name = "HOSTS.toml", conflicts_with = "in_process")]
        hosts: Option<PathBuf>,
        /// Processes mode: use this run id (starts with "skyw-<pid>-"; tests).
        #[arg(long, hide = true)]
        run_id: Option<String>,
        /// Processes mode, test hook: agent SAT exits with status 3 at STEP.
        #[arg(long, hide = true, value_name = "SAT:STEP")]
        agent_exit: Option<String>,
        /// Processes mode, test hook: agent SAT sends a corrupted copy of every command.
        #[arg(long, hide = true, value_name = "SAT")]
        bad_commands: Option<usize>,
        /// Processes mode: seconds the world waits for every agent to connect.
        #[arg(long, hide = true)]
        startup_timeout_s: Option<f64>,
        /// Processes mode: propagation threads of the world process.
        #[arg(long, hide = true)]
        world_threads: Option<usize>,
    },
    /// Run a scenario for each value of one key (in-process, one run per core at a time)
    /// and tabulate the results: DIR/sweep.csv, sweep.md, summaries.json, sweep.png.
    Sweep {
        /// The scenario file (TOML) every variant starts from.
        scenario: PathBuf,
        /// The key and its values: KEY=V1,V2,... (dotted key, comma-separated values,
        /// each read like a --set value), e.g. control.phase=fixed,tracking. K1+K2=V1,...
        /// sets several keys to each value (atmosphere.f107+atmosphere.f81=70,150).
        #[arg(long, value_name = "KEY=V1,V2,...")]
        param: String,
        /// Override a scenario key in every variant, by its dotted path, e.g.
        /// orbit.altitude_km=300 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output directory (default: a new directory under runs/, named for the
        /// scenario and the key).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// No per-variant lines while the sweep runs.
        #[arg(long, short)]
        quiet: bool,
        /// Not supported: a sweep runs its variants in-process on this machine (it is
        /// here to say so clearly).
        #[arg(long, value_name = "HOSTS.toml", hide = true)]
        hosts: Option<PathBuf>,
    },
    /// (Re)draw the plots and the animation of a finished run directory.
    Report {
        dir: PathBuf,
        /// Also write SVG copies of the plots.
        #[arg(long)]
        svg: bool,
        /// Draw image_final.png and image.gif as seen from the ground at their instant
        /// (the image turns once per orbit) instead of upright.
        #[arg(long)]
        as_seen: bool,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCmd,
    },
    /// Internal: the peer process of `skywriter bench latency`'s baselines.
    #[command(hide = true)]
    BenchPeer {
        #[command(subcommand)]
        what: PeerCmd,
    },
    /// Inject a fault by hand into a running processes-mode run: kill (SIGKILL), stop
    /// (SIGSTOP), cont (SIGCONT) or restart (start a killed agent again) SAT; delay SAT
    /// MS (its commands reach the world MS late; 0 ends it); the run's clock: pause,
    /// resume, pace STEPS_PER_S (0: full speed); or a link fault for --hours H of
    /// simulated time: jam SAT (it hears nothing and is heard by nobody), partition
    /// GROUP_A GROUP_B (e.g. 0-28 29-57: the groups cannot hear each other). The run's
    /// pids.json lists every pid, for signals sent directly.
    Fault {
        /// The run directory (as printed by `skywriter run`, or its --out).
        dir: PathBuf,
        /// kill | stop | cont | restart | delay | pause | resume | pace | jam | partition
        action: String,
        /// The satellite (agent) index; for delay also MS; for pace STEPS_PER_S; for
        /// partition the two groups (indices and ranges separated by commas, e.g.
        /// 0-28,40).
        #[arg(value_name = "ARGS")]
        args: Vec<String>,
        /// How long a jam or partition lasts, simulated hours.
        #[arg(long)]
        hours: Option<f64>,
        /// Seconds to wait for the run to start stepping (pids.json written, every
        /// agent connected).
        #[arg(long, default_value_t = 60.0, value_name = "SECONDS")]
        wait: f64,
    },
    /// Serve a finished run directory as a replay in the live page (time slider,
    /// curves, downloads) until Ctrl-C; the URL is printed on stderr.
    View {
        dir: PathBuf,
        /// Port (0: a free one).
        #[arg(long, default_value_t = 0)]
        port: u16,
        /// Address to listen on (loopback unless told otherwise).
        #[arg(long, default_value = "127.0.0.1")]
        addr: String,
    },
    /// Validate a scenario and print what would run, without running it.
    Check {
        scenario: PathBuf,
        /// Override a scenario key by its dotted path, e.g. orbit.altitude_km=300.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also check a hosts file: which satellite runs where, and whether each
        /// host's daemon answers.
        #[arg(long, value_name = "HOSTS.toml")]
        hosts: Option<PathBuf>,
    },
    /// Serve agents for runs launched on other machines (`run --hosts`): a daemon
    /// listening on a Zenoh endpoint, e.g. tcp/0.0.0.0:7447 (docs/multihost.md).
    /// Runs skywriter-relay (cargo build --release -p relay).
    Host {
        /// The Zenoh endpoint to listen on: tcp/ADDR:PORT or tls/ADDR:PORT.
        #[arg(long, value_name = "ENDPOINT")]
        listen: String,
        /// A Zenoh configuration file (JSON5): TLS certificates, access control.
        #[arg(long, value_name = "FILE")]
        zenoh_config: Option<PathBuf>,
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
    /// Messaging latency of the processes mode's lockstep protocol (no physics) against
    /// bare iceoryx2 and Unix-socket ping-pongs, on this machine.
    Latency {
        /// Number(s) of agents, comma-separated (a sweep), e.g. 1,8,64,256.
        #[arg(long, default_value = "1")]
        agents: String,
        /// Recorded steps per measurement.
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Warm-up steps, not recorded.
        #[arg(long, default_value_t = 200)]
        warmup: u64,
        /// Estimates sample size(s), comma-separated: BYTES, `row` (56·N) or `full`
        /// (56·N², what the real protocol sends).
        #[arg(long, default_value = "row")]
        payload: String,
        /// Output directory (latency.json, latency.png, one subdirectory per protocol run).
        #[arg(long, default_value = "runs/latency")]
        out: PathBuf,
        /// Skip the bare iceoryx2 and socket baselines.
        #[arg(long)]
        no_baselines: bool,
        /// Wait strateg(y/ies) of the protocol runs, comma-separated: block, spin, auto
        /// (as the scenario's sim.wait).
        #[arg(long, default_value = "block")]
        wait: String,
        /// Spin time before blocking with --wait spin/auto, µs (as sim.spin_us).
        #[arg(long, default_value_t = msgs::wait::DEFAULT_SPIN_US)]
        spin_us: f64,
    },
}

#[derive(Subcommand)]
enum PeerCmd {
    /// iceoryx2 pub/sub pong (blocking on a listener, or busy-polling with --poll).
    Iox {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        payload: usize,
        #[arg(long)]
        poll: bool,
    },
    /// iceoryx2 fan-out pong number `index` of `agents` (blocking on a listener).
    IoxFan {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        index: usize,
        #[arg(long)]
        agents: usize,
    },
    /// Futex-baseline waiter number `index` (the run's wake-up words, no data).
    Futex {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        index: usize,
        #[arg(long)]
        steps: u64,
    },
    /// Unix-domain socket pong.
    Uds {
        #[arg(long)]
        path: PathBuf,
        #[arg(long)]
        payload: usize,
    },
}

fn parse_list<T>(s: &str, f: impl Fn(&str) -> Result<T, String>) -> Result<Vec<T>, String> {
    s.split(',').map(|x| f(x.trim())).collect()
}

/// `SAT:STEP` of `--agent-exit`.
fn parse_agent_exit(v: Option<&str>) -> Result<Option<(usize, u64)>, String> {
    let Some(v) = v else { return Ok(None) };
    let bad = || format!("--agent-exit {v:?}: expected SAT:STEP, e.g. 3:10");
    let (a, b) = v.split_once(':').ok_or_else(bad)?;
    Ok(Some((
        a.parse().map_err(|_| bad())?,
        b.parse().map_err(|_| bad())?,
    )))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Check {
            scenario,
            set,
            hosts,
        } => check::run(&scenario, &set).and_then(|()| match hosts {
            Some(h) => check::hosts(&scenario, &set, &h),
            None => Ok(()),
        }),
        Cmd::Host {
            listen,
            zenoh_config,
        } => launcher::hosts::serve(&listen, zenoh_config.as_deref()),
        Cmd::Fault {
            dir,
            action,
            args,
            hours,
            wait,
        } => std::time::Duration::try_from_secs_f64(wait)
            .map_err(|_| format!("--wait {wait}: expected a number of seconds ≥ 0"))
            .and_then(|w| launcher::fault::command(&dir, &action, &args, hours, w))
            .map(|m| println!("{m}")),
        Cmd::View { dir, port, addr } => launcher::page::serve_replay(&dir, &addr, port),
        Cmd::Report { dir, svg, as_seen } => {
            launcher::report::draw_all(&dir, &launcher::report::ReportOptions { svg, as_seen }).map(
                |files| {
                    for f in files {
                        println!("{}", f.display());
                    }
                },
            )
        }
        Cmd::Sweep {
            hosts: Some(h),
            ..
        } => Err(format!(
            "sweep --hosts {}: a sweep runs every variant in-process on this machine; agents on other hosts work with `skywriter run --hosts` (docs/multihost.md)",
            h.display()
        )),
        Cmd::Sweep {
            scenario,
            param,
            set,
            out,
            quiet,
            hosts: None,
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
        Cmd::Bench {
            what:
                BenchCmd::Latency {
                    agents,
                    steps,
                    warmup,
                    payload,
                    out,
                    no_baselines,
                    wait,
                    spin_us,
                },
        } => parse_list(&agents, |x| {
            x.parse::<usize>()
                .ok()
                .filter(|n| *n >= 1)
                .ok_or_else(|| format!("--agents {x:?}: expected a positive number"))
        })
        .and_then(|agents| {
            let payloads = parse_list(&payload, launcher::latency::Payload::parse)?;
            let waits = parse_list(&wait, |w| {
                msgs::wait::WaitMode::parse(w).map_err(|e| format!("--{e}"))
            })?;
            if !(0.0..=msgs::wait::MAX_SPIN_US).contains(&spin_us) {
                return Err(format!("--spin-us {spin_us}: must be in 0 … 1e6"));
            }
            launcher::latency::run(&launcher::latency::LatencyArgs {
                waits,
                spin_us,
                agents,
                payloads,
                steps,
                warmup,
                out,
                no_baselines,
            })
        }),
        Cmd::BenchPeer { what } => match what {
            PeerCmd::Iox {
                run_id,
                payload,
                poll,
            } => launcher::latency::peer_iox(&run_id, payload, !poll),
            PeerCmd::IoxFan {
                run_id,
                index,
                agents,
            } => launcher::latency::peer_iox_fan(&run_id, index, agents),
            PeerCmd::Futex {
                run_id,
                index,
                steps,
            } => launcher::latency::peer_futex(&run_id, index, steps),
            PeerCmd::Uds { path, payload } => launcher::latency::peer_uds(&path, payload),
        },
        Cmd::Run {
            scenario,
            in_process,
            out,
            set,
            quiet,
            view,
            view_keep,
            pace,
            hosts,
            run_id,
            agent_exit,
            bad_commands,
            startup_timeout_s,
            world_threads,
        } => parse_agent_exit(agent_exit.as_deref()).and_then(|agent_exit| {
            let view = view
                .as_deref()
                .map(launcher::page::parse_bind)
                .transpose()?;
            if let Some(p) = pace {
                if !(p.is_finite() && (0.0..=view::action::MAX_PACE).contains(&p)) {
                    return Err(format!("--pace {p}: must be 0 … 1e6 steps per second"));
                }
            }
            run::run(&run::RunArgs {
                scenario,
                in_process,
                out,
                set,
                quiet,
                view,
                view_keep,
                pace: pace.filter(|p| *p > 0.0),
                proc: launcher::processes::ProcOptions {
                    run_id,
                    agent_exit,
                    bad_commands,
                    startup_timeout_s,
                    world_threads,
                    hosts,
                    ..Default::default()
                },
            })
            .map(|dir| println!("{}", dir.display()))
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
