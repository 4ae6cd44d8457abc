//! The world process of the processes mode (binary `skywriter-world`): the same
//! [`Simulation`] as `--in-process`, driven in lockstep over iceoryx2 (see
//! [`msgs::ipc`] for the services).
//!
//! Per step k: compute every agent's estimate, write them into one slice sample (row i
//! for agent i), send it, wake every agent with one `FUTEX_WAKE` ([`msgs::wake`]; and
//! notify `EV_DATA` for outside listeners); then gather commands — drain the
//! subscriber, stop when every expected agent (it got an estimate and is alive) has
//! answered, otherwise sleep on the arrivals word (the agent whose command completes
//! the step wakes the world, once) until the wall-clock deadline `sim.deadline_ms`. Commands for other steps are ignored. On a miss the world runs
//! iceoryx2's dead-node cleanup and drops dead agents from the expected set (one
//! missed deadline per killed agent); an agent that answers again is expected again.
//! Then it applies, records, publishes the truth and integrates. Step 0 waits until
//! all N agents have every port connected (notifications sent before a listener
//! exists are lost). At the end it notifies [`EV_END`] and writes the run directory.
//! With `sim.wait = "spin"` the gather polls the commands subscriber for up to
//! `sim.spin_us` before each blocking wait ([`msgs::wait`]).

use crate::checks::{Reject, Rejections};
use crate::pins::{Launcher, Pins};
use crate::rundir;
use crate::Simulation;
use hdrhistogram::Histogram;
use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use msgs::ipc::{self, CommandMsg, RunId, StepHeader, TruthState, EV_END};
use msgs::scenario::{FaultEvent, FaultOp};
use msgs::wait::Wait;
use msgs::wake::{Wake, Woke};
use msgs::{Command, Scenario};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Options of `skywriter-world`.
#[derive(Clone, Debug)]
pub struct ServerArgs {
    /// The run id (service-name and file prefix).
    pub run_id: String,
    /// The resolved scenario (written by the launcher).
    pub scenario: PathBuf,
    /// The run directory to write.
    pub out: PathBuf,
    /// Give up when the agents have not all connected after this long, s.
    pub startup_timeout_s: f64,
    /// Worker threads of the propagation (results do not depend on it).
    pub threads: usize,
    /// Print `progress <done> <total> <in place> <live in place> <live> <in swarm> <n>`
    /// lines on stdout (the state after <done> steps), and `left <sat> <step> <t_s>
    /// <reason> <altitude km>` when a satellite leaves the swarm.
    pub progress: bool,
    /// The launcher carries out the scenario's kill/stop/cont/restart faults: at the
    /// fault's step the world prints `fault <op> <sat> <step>` on stdout and waits for
    /// the launcher's one-line answer on stdin (`ok` or `err <why>`). Without it those
    /// faults are recorded as skipped.
    pub fault_control: bool,
    /// The launcher names on stdin (`agent K PID`) the process it started for each
    /// satellite, and the world pins every satellite to that process's publisher
    /// ([`crate::pins`]). Without it the first publisher named `agent-K` is pinned.
    pub pin_stdin: bool,
    /// The launcher's hand controls come on stdin too (`pause`, `resume`, `pace X`,
    /// `delay K MS`: [`crate::control`]).
    pub control: bool,
    /// Write frames for a live page to this (inherited) pipe descriptor
    /// ([`crate::frame::PipeSink`]).
    pub frames_fd: Option<i32>,
}

/// Raises the soft RLIMIT_NOFILE to the hard limit (the world needs ≈ 5 fds per agent).
pub fn raise_nofile() -> (u64, u64) {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit/setrlimit read and write the rlimit we pass.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut r) == 0 && r.rlim_cur < r.rlim_max {
            r.rlim_cur = r.rlim_max;
            libc::setrlimit(libc::RLIMIT_NOFILE, &r);
            libc::getrlimit(libc::RLIMIT_NOFILE, &mut r);
        }
    }
    (r.rlim_cur, r.rlim_max)
}

/// The four latency histograms of a run (ns) plus the whole gather of a step.
pub struct Latency {
    /// World send → agent receive.
    pub world_to_agent: Histogram<u64>,
    /// Agent receive → agent send.
    pub agent_compute: Histogram<u64>,
    /// Agent send → world receive.
    pub agent_to_world: Histogram<u64>,
    /// World send → world receive (per agent).
    pub round_trip: Histogram<u64>,
    /// World send → last expected command (per step).
    pub step_gather: Histogram<u64>,
}

/// The round trip (world send → world receive, per agent) by the host the agent runs
/// on: index 0 this machine, i + 1 the launcher's i-th other host (`host K NAME`,
/// [`Pins::place`]). Only runs across machines have more than index 0.
#[derive(Default)]
pub struct ByHost {
    hist: Vec<Histogram<u64>>,
}

impl ByHost {
    /// Records one round trip (ns) of an agent on `host` (None: this machine).
    pub fn record(&mut self, host: Option<usize>, rt_ns: u64) {
        let i = host.map_or(0, |h| h + 1);
        while self.hist.len() <= i {
            self.hist.push(hist());
        }
        self.hist[i].saturating_record(rt_ns);
    }

    /// `{"local": {p50,…}, NAME: {p50,…}, …}` in µs with each count, or None when
    /// no agent ran on another host.
    pub fn to_json(&self, names: &[String]) -> Option<Value> {
        if self.hist.len() < 2 {
            return None;
        }
        let mut o = serde_json::Map::new();
        for (i, h) in self.hist.iter().enumerate() {
            let name = match i {
                0 => msgs::hosts::LOCAL.to_string(),
                _ => names
                    .get(i - 1)
                    .cloned()
                    .unwrap_or_else(|| format!("host-{i}")),
            };
            let mut p = Latency::percentiles_us(h);
            if let Value::Object(m) = &mut p {
                m.insert("count".into(), json!(h.len()));
            }
            o.insert(name, p);
        }
        Some(Value::Object(o))
    }
}

fn hist() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("valid histogram bounds")
}

impl Default for Latency {
    fn default() -> Self {
        Self::new()
    }
}

impl Latency {
    /// Empty histograms (1 ns … 1 h, 3 significant digits).
    pub fn new() -> Self {
        Latency {
            world_to_agent: hist(),
            agent_compute: hist(),
            agent_to_world: hist(),
            round_trip: hist(),
            step_gather: hist(),
        }
    }

    /// Records one command's time stamps (`recv` = world receive time, ns).
    pub fn record(&mut self, m: &CommandMsg, recv: u64) {
        self.world_to_agent
            .saturating_record(m.t_agent_recv_ns.saturating_sub(m.t_world_send_ns));
        self.agent_compute
            .saturating_record(m.t_agent_send_ns.saturating_sub(m.t_agent_recv_ns));
        self.agent_to_world
            .saturating_record(recv.saturating_sub(m.t_agent_send_ns));
        self.round_trip
            .saturating_record(recv.saturating_sub(m.t_world_send_ns));
    }

    fn named(&self) -> [(&'static str, &Histogram<u64>); 5] {
        [
            ("world_to_agent", &self.world_to_agent),
            ("agent_compute", &self.agent_compute),
            ("agent_to_world", &self.agent_to_world),
            ("round_trip", &self.round_trip),
            ("step_gather", &self.step_gather),
        ]
    }

    /// {p50,p90,p99,p999,max} of a histogram in µs (null when empty).
    pub fn percentiles_us(h: &Histogram<u64>) -> Value {
        if h.is_empty() {
            return Value::Null;
        }
        let us = |v: u64| v as f64 / 1000.0;
        json!({
            "p50": us(h.value_at_quantile(0.5)),
            "p90": us(h.value_at_quantile(0.9)),
            "p99": us(h.value_at_quantile(0.99)),
            "p999": us(h.value_at_quantile(0.999)),
            "max": us(h.max()),
        })
    }

    /// latency.json: every histogram's percentiles (µs), count and mean.
    pub fn to_json(&self) -> Value {
        let mut m = serde_json::Map::new();
        for (name, h) in self.named() {
            let mut v = Self::percentiles_us(h);
            if let Value::Object(o) = &mut v {
                o.insert("count".into(), json!(h.len()));
                o.insert("mean".into(), json!(h.mean() / 1000.0));
                o.insert("min".into(), json!(h.min() as f64 / 1000.0));
            }
            m.insert(name.into(), v);
        }
        m.insert("unit".into(), json!("us"));
        Value::Object(m)
    }

    /// latency.csv: `histogram,upper_us,count`, logarithmic buckets (1 µs, ×2^(1/4)),
    /// non-empty buckets only; `count` = samples in (previous upper, upper].
    pub fn to_csv(&self) -> String {
        let mut out = String::from("histogram,upper_us,count\n");
        for (name, h) in self.named() {
            if h.is_empty() {
                continue;
            }
            for v in h.iter_log(1000, 2f64.powf(0.25)) {
                let c = v.count_since_last_iteration();
                if c > 0 {
                    out += &format!("{name},{},{c}\n", v.value_iterated_to() as f64 / 1000.0);
                }
            }
        }
        out
    }
}

struct Log {
    text: String,
}

impl Log {
    fn line(&mut self, s: &str) {
        eprintln!("skywriter-world: {s}");
        self.text.push_str(s);
        self.text.push('\n');
    }

    /// A rejected command, rate-limited per reason ([`Rejections::worth_logging`]).
    fn rejected(&mut self, count: u64, step: u64, sat: usize, why: Reject, detail: &str) {
        if Rejections::worth_logging(count) {
            let nth = if count > 10 {
                format!(" (the {count}th for this reason)")
            } else {
                String::new()
            };
            self.line(&format!(
                "step {step}: rejected a command for sat {sat}: {}{nth}; {detail}",
                why.as_str()
            ));
        }
    }
}

/// Ok(true) after a signal interrupted the wait (the caller checks for termination).
fn wait_err(e: ListenerWaitError) -> Result<bool, String> {
    match e {
        ListenerWaitError::InterruptSignal => Ok(true),
        e => Err(format!("waiting for commands: {e:?}")),
    }
}

/// Waits on the commands listener for at most `t`; Err when a signal asked the world
/// to terminate (SIGTERM, SIGINT, or the launcher's death: PDEATHSIG).
fn wait_commands(
    node: &Node<ipc::Ipc>,
    listener: &ipc::IpcListener,
    t: Duration,
) -> Result<(), String> {
    let interrupted = listener
        .timed_wait(|_| {}, t)
        .map(|_| false)
        .or_else(wait_err)?;
    if interrupted && terminated(node) {
        return Err(TERMINATED.into());
    }
    Ok(())
}

/// The error of a world ended by a signal.
const TERMINATED: &str = "terminated by a signal";

fn terminated(node: &Node<ipc::Ipc>) -> bool {
    matches!(
        node.wait(Duration::ZERO),
        Err(NodeWaitFailure::TerminationRequest)
    )
}

/// The satellites whose pinned commands publisher still exists (a publisher of
/// another process with the same name does not count).
fn connected_agents(cmd: &ipc::CommandsService, pins: &Pins) -> Vec<bool> {
    let mut v = vec![false; pins.pinned.len()];
    cmd.dynamic_config().list_publishers(|d| {
        if let Some(k) = pins.sat_of(d.publisher_id.value()) {
            v[k] = true;
        }
        CallbackProgression::Continue
    });
    v
}

/// Agents with every port connected: estimates subscriber, commands publisher +
/// notifier (by port name). (Agents wait on the run's wake-up word, `msgs::wake`,
/// not on an estimates listener; a listener named `agent-k` is not needed.)
pub fn fully_connected(
    est: &ipc::EstimatesService,
    est_ev: &ipc::EventService,
    cmd: &ipc::CommandsService,
    cmd_ev: &ipc::EventService,
    n: usize,
) -> Vec<bool> {
    fully_connected_by(est, est_ev, cmd, cmd_ev, &vec![None; n])
}

/// [`fully_connected`], counting a port named `agent-k` only when its node belongs to
/// process `expected[k]` (when known): ports of other processes with the same names
/// never make an agent look connected.
pub fn fully_connected_by(
    est: &ipc::EstimatesService,
    est_ev: &ipc::EventService,
    cmd: &ipc::CommandsService,
    cmd_ev: &ipc::EventService,
    expected: &[Option<u32>],
) -> Vec<bool> {
    let n = expected.len();
    let mut c = vec![0u8; n];
    let mut mark = |name: &str, node: &UniqueNodeId, bit: u8| {
        if let Some(k) = ipc::agent_index(name) {
            if k < n {
                let pid = node.pid::<ipc::Ipc>().map(|p| p.value().max(0) as u32).ok();
                if expected[k].is_none() || expected[k] == pid {
                    c[k] |= bit;
                }
            }
        }
    };
    est.dynamic_config().list_subscribers(|d| {
        mark(d.subscriber_name.as_str(), &d.node_id, 1);
        CallbackProgression::Continue
    });
    let _ = est_ev;
    cmd.dynamic_config().list_publishers(|d| {
        mark(d.publisher_name.as_str(), &d.node_id, 4);
        CallbackProgression::Continue
    });
    cmd_ev.dynamic_config().list_notifiers(|d| {
        mark(d.notifier_name.as_str(), &d.node_id, 8);
        CallbackProgression::Continue
    });
    c.into_iter().map(|x| x == 1 | 4 | 8).collect()
}

fn list(v: &[usize]) -> String {
    const MAX: usize = 20;
    let mut s: Vec<String> = v.iter().take(MAX).map(|k| k.to_string()).collect();
    if v.len() > MAX {
        s.push(format!("… ({} in all)", v.len()));
    }
    s.join(", ")
}

/// What the agents report about what they rejected (the counters of their commands),
/// summed over restarts.
#[derive(Clone, Debug, Default)]
struct AgentReports {
    /// (last value heard, total of earlier generations) per agent.
    estimates: Vec<(u32, u64)>,
}

impl AgentReports {
    fn new(n: usize) -> Self {
        Self {
            estimates: vec![(0, 0); n],
        }
    }

    fn take(&mut self, k: usize, m: &CommandMsg) {
        fn upd(e: &mut (u32, u64), v: u32) {
            if v < e.0 {
                // A new process (a restart) counts from 0 again.
                e.1 += e.0 as u64;
            }
            e.0 = v;
        }
        if k < self.estimates.len() {
            upd(&mut self.estimates[k], m.rejected_estimates);
        }
    }

    fn json(v: &[(u32, u64)]) -> Value {
        let by: Vec<u64> = v.iter().map(|(l, b)| *l as u64 + b).collect();
        json!({"total": by.iter().sum::<u64>(), "by_agent": by})
    }
}

/// Runs the world process to the end and writes the run directory. When the world's
/// launcher dies (the kernel's PDEATHSIG SIGTERM, or its stdin closing), the world
/// ends the run itself: it waits for the agents (which die with the launcher) to be
/// gone, removes every iceoryx2 file of the run and the control socket, and marks
/// `pids.json` as ended.
pub fn run(a: &ServerArgs) -> Result<(), String> {
    let t_start = Instant::now();
    let parent = crate::pins::parent_pid();
    let (nofile, _) = raise_nofile();
    ipc::quiet_logs();
    let s = Scenario::from_file(&a.scenario, &[]).map_err(|e| e.to_string())?;
    let run = RunId::new(&a.run_id)?;
    let sim = Simulation::new(&s)?;
    let n = sim.satellites();
    let mut pins = Pins::new(n, !a.pin_stdin);
    let mut launcher = if a.pin_stdin || a.fault_control || a.control {
        Launcher::stdin(n)
    } else {
        Launcher::none(n)
    };
    let go = |note| {
        serve(
            a,
            &s,
            &run,
            sim,
            nofile,
            t_start,
            &mut pins,
            &mut launcher,
            note,
        )
    };
    let r = match world_pool(a.threads) {
        Some((pool, note)) => pool.install(|| go(Some(note))),
        None => go(None),
    };
    let orphan = crate::pins::parent_pid() != parent || launcher.closed;
    match r {
        Err(e) if orphan && a.pin_stdin => {
            let removed = orphan_cleanup(a, &run, &pins);
            Err(format!(
                "{e}; the launcher is gone: the world removed the run's {removed} iceoryx2 files and marked pids.json as ended"
            ))
        }
        r => r,
    }
}

/// The world's worker threads (`--threads`, ≥ 2): a pool of its own whose thread 0 is
/// the world's main thread. The physics' parallel parts (`Simulation::threads`) then
/// run on the calling thread plus `threads − 1` workers, and the main thread never
/// blocks on them. With rayon's global pool the main thread handed every parallel
/// part to `threads` workers and slept, and every worker left idle yields the processor
/// 32 times before it sleeps — on 2 processors shared with the N agents it has just
/// woken, that was ≈ 35 context switches per step of the 40 h «ИПМ» run (≈ 100 per
/// step against ≈ 67 with this pool; docs/latency.md, "Where the processes' time
/// goes"). Its threads are pinned one processor each ([`crate::affinity`]); the note
/// says how, for the world's log. None (the global pool) for one thread or when the
/// pool cannot be made.
fn world_pool(threads: usize) -> Option<(rayon::ThreadPool, String)> {
    if threads <= 1 {
        return None;
    }
    // Thread i on processor cpus[i] (`crate::affinity`): the main thread here, the
    // workers as they start.
    let plan = crate::affinity::plan_here(threads)
        .and_then(|cpus| crate::affinity::pin_current_thread(cpus[0]).map(|()| cpus));
    let workers = plan.clone().unwrap_or_default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .use_current_thread()
        .start_handler(move |i| {
            if let Some(c) = workers.get(i) {
                // An allowed processor, as the main thread's was: a failure would only
                // leave this worker sharing processors (not logged).
                let _ = crate::affinity::pin_current_thread(*c);
            }
        })
        .build()
        .ok()?;
    let note = match plan {
        Ok(cpus) => format!(
            "world threads: {threads}, pinned to processors {}",
            cpus.iter()
                .map(|c| c.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Err(why) => format!("world threads: {threads}, not pinned: {why}"),
    };
    Some((pool, note))
}

/// The clean-up of a run whose launcher died (after every iceoryx2 object of the world
/// is dropped): the agents die with the launcher (PDEATHSIG SIGKILL); once they are
/// gone (at most 1 s) the run's files go. Returns the number of files removed.
fn orphan_cleanup(a: &ServerArgs, run: &RunId, pins: &Pins) -> usize {
    let t0 = Instant::now();
    let pids = pins.pids();
    while pids.iter().any(|p| ipc::pid_alive(*p)) && t0.elapsed() < Duration::from_secs(1) {
        std::thread::sleep(Duration::from_millis(5));
    }
    for p in pids.iter().filter(|p| ipc::pid_alive(**p)) {
        // SAFETY: kill(2) of a process the launcher started for this run.
        unsafe {
            libc::kill(*p as libc::pid_t, libc::SIGKILL);
        }
    }
    let removed = msgs::files::remove_run_files(run.as_str());
    let pj = a.out.join("pids.json");
    if let Ok(text) = std::fs::read_to_string(&pj) {
        if let Ok(mut v) = serde_json::from_str::<Value>(&text) {
            if let Some(c) = v["control"].as_str() {
                let _ = std::fs::remove_file(c);
            }
            v["running"] = json!(false);
            v["stepping"] = json!(false);
            v["control"] = Value::Null;
            v["ended"] =
                json!("the launcher was killed; the world ended the run and removed its files");
            let _ = rundir::write_file(&pj, format!("{v:#}\n"));
        }
    }
    removed
}

#[allow(clippy::too_many_arguments)]
fn serve(
    a: &ServerArgs,
    s: &Scenario,
    run: &RunId,
    mut sim: Simulation,
    nofile: u64,
    t_start: Instant,
    pins: &mut Pins,
    launcher: &mut Launcher,
    threads_note: Option<String>,
) -> Result<(), String> {
    sim.threads = a.threads.max(1);
    let n = sim.satellites();
    let schedule = s.fault_schedule(n)?;
    let mut log = Log {
        text: String::new(),
    };
    if let Some(t) = threads_note {
        log.line(&t);
    }
    if nofile < (5 * n + 64) as u64 {
        log.line(&format!(
            "warning: RLIMIT_NOFILE is {nofile}, the world needs about {} file descriptors",
            5 * n + 64
        ));
    }
    let cfg = ipc::config(run, n)?;
    let node = ipc::node("world", &cfg)?;
    // Install iceoryx2's signal handler now: a SIGTERM (also the launcher's death)
    // from here on ends the world cleanly.
    if terminated(&node) {
        return Err(TERMINATED.into());
    }
    let est = ipc::estimates_service(&node, run, n)?;
    let cmd = ipc::commands_service(&node, run, n)?;
    let cmd_ev = ipc::event_service(&node, run, "commands", n)?;
    let truth = ipc::truth_service(&node, run, n)?;
    let pins_svc = ipc::pins_service(&node, run, n)?;
    // The run's wake-up words (`msgs::wake`): the agents sleep on one, the world on the
    // other.
    let wake = Wake::open(run)?;
    // The listener first: an agent's hello sent after this is never lost.
    let cmd_listener = ipc::listener(&cmd_ev, "world")?;
    let cmd_sub = ipc::commands_subscriber(&cmd)?;
    // The single-publisher services: another process that took the one publisher
    // slot first makes the run fail here, it never feeds the agents.
    let max_len = ipc::max_sample_len(n, s.links.max_peers(n));
    let est_pub = ipc::estimates_publisher(&est, max_len)?;
    let truth_pub = ipc::truth_publisher(&truth, n)?;
    let pins_pub = ipc::pins_publisher(&pins_svc, n)?;
    // The estimates and truth event services only now (the world alone creates them:
    // the agents wait on `msgs::wake`): a tool that waits for them to exist finds the
    // single publisher slots taken.
    let est_ev = ipc::event_service(&node, run, "estimates", n)?;
    let est_notifier = ipc::notifier(&est_ev, "world")?;
    let truth_ev = ipc::event_service(&node, run, "truth", n)?;
    let truth_notifier = ipc::notifier(&truth_ev, "world")?;

    // Start-up gate: every agent has all four ports, and its publisher is pinned.
    let t_gate = Instant::now();
    let timeout = Duration::from_secs_f64(a.startup_timeout_s.max(0.1));
    loop {
        if terminated(&node) {
            return Err(format!("{TERMINATED} while waiting for the agents"));
        }
        launcher.drain(pins);
        if launcher.closed {
            return Err("the launcher is gone (stdin closed) while waiting for the agents".into());
        }
        let ok = fully_connected_by(&est, &est_ev, &cmd, &cmd_ev, &pins.expected);
        if pins.pending() {
            pins.resolve(&ipc::publishers(&cmd));
        }
        let missing: Vec<usize> = (0..n)
            .filter(|k| !ok[*k] || pins.pinned[*k].is_none())
            .collect();
        if missing.is_empty() {
            break;
        }
        if t_gate.elapsed() >= timeout {
            return Err(format!(
                "{} of {n} agents did not connect within {:.1} s: agents {}",
                missing.len(),
                timeout.as_secs_f64(),
                list(&missing)
            ));
        }
        // Nothing is due before step 0: whatever arrives is counted and dropped.
        while let Some(smp) = cmd_sub.receive().map_err(|e| format!("commands: {e:?}"))? {
            let id = smp.header().publisher_id().value();
            let k = smp.payload().sat as usize;
            drop(smp);
            let (sat, why) = match (k < n, k < n && pins.is(k, id)) {
                (false, _) => (pins.sat_of(id).unwrap_or(usize::MAX), Reject::Sat),
                (true, false) => (k, Reject::Publisher),
                (true, true) => (k, Reject::Step),
            };
            let c = sim.reject(sat, why);
            log.rejected(c, 0, k, why, "before the first step");
        }
        wait_commands(&node, &cmd_listener, Duration::from_millis(50))?;
    }
    publish_pins(pins, &pins_pub, 0, n)?;
    let startup_s = t_start.elapsed().as_secs_f64();
    log.line(&format!(
        "{}: {n} agents connected {:.3} s after the world started (run {run})",
        s.name, startup_s
    ));
    if a.progress {
        println!("ready {startup_s}");
    }

    let deadline = Duration::from_secs_f64(s.sim.deadline_ms / 1000.0);
    // `sim.wait`: the agents resolve the same strategy from the same scenario.
    let (wait, note) = Wait::resolve(s.sim.wait, s.sim.spin_us, n, msgs::wait::cores());
    if let Some(note) = note {
        log.line(&format!("warning: {note}"));
    }
    if wait.spins() {
        log.line(&format!("wait: spin {} µs, then block", s.sim.spin_us));
    }
    // The run's clock and hand controls (pause, pace, manual delays) and the page's
    // frames: see `control` and `frame`.
    let gate = launcher.gate.clone();
    let bad_control = (a.fault_control || a.control).then(|| launcher.bad_control.clone());
    let mut frames = match a.frames_fd {
        // SAFETY: the launcher passes the write end of a pipe it made for us alone.
        Some(fd) => Some((
            unsafe { crate::frame::PipeSink::from_raw_fd(fd) }?,
            crate::frame::FrameMaker::new(),
        )),
        None => None,
    };
    let mut held: crate::control::Held<CommandMsg> = Default::default();
    let mut lat = Latency::new();
    let mut by_host = ByHost::default();
    let mut live = vec![true; n];
    let mut next_fault = 0usize;
    let mut faults: Vec<Value> = Vec::new();
    let mut missed_by_agent = vec![0u64; n];
    let mut late_by_agent = vec![0u64; n];
    let mut reports = AgentReports::new(n);
    let mut missed: u64 = 0;
    let mut missed_steps: u64 = 0;
    let mut late: u64 = 0;
    let mut last_pct = -1i64;
    let mut last_line: Option<Instant> = None;
    // Wall time per phase: estimates + send, gather, record + truth, propagation; and
    // of the first, the send (encode, loan, send) and the wake-up of the agents (on
    // two processors the woken agents run before the call returns).
    let mut phases = [0.0f64; 6];
    let mut est_bytes = SampleSizes::default();
    let t_loop = Instant::now();
    let mut out = std::io::stdout();
    while !sim.done() {
        if terminated(&node) {
            return Err(format!(
                "{TERMINATED} at step {} of {}",
                sim.step, sim.n_steps
            ));
        }
        let step = sim.step;
        loop {
            match gate.wait_turn(&|| terminated(&node)) {
                crate::control::Turn::Go => break,
                crate::control::Turn::Woken => {}
                crate::control::Turn::Stop => {
                    return Err(format!(
                        "terminated by a signal while paused at step {step} of {}",
                        sim.n_steps
                    ))
                }
            }
        }
        while next_fault < schedule.len() && schedule[next_fault].step <= step {
            let ev = schedule[next_fault];
            next_fault += 1;
            let f = inject(
                &ev,
                a,
                &node,
                &Gate {
                    est: &est,
                    est_ev: &est_ev,
                    cmd: &cmd,
                    cmd_ev: &cmd_ev,
                    cmd_sub: &cmd_sub,
                    cmd_listener: &cmd_listener,
                },
                &mut live,
                pins,
                launcher,
            )?;
            let at_h = sim.t() / 3600.0;
            let wall_s = t_start.elapsed().as_secs_f64();
            log.line(&format!(
                "step {step} ({at_h:.3} h, wall {wall_s:.2} s): fault {} sat {}: {}",
                ev.op.as_str(),
                ev.sat,
                f.result
            ));
            let mut j = json!({
                "fault": ev.fault,
                "action": ev.op.as_str(),
                "sat": ev.sat,
                "step": step,
                "at_h": at_h,
                "wall_s": wall_s,
                "result": f.result,
            });
            if let Some(r) = f.rejoined_s {
                j["rejoined_after_s"] = json!(r);
            }
            if let Some(c) = f.cleaned_s {
                j["cleaned_after_s"] = json!(c);
            }
            if ev.op == FaultOp::DelayStart {
                j["delay_ms"] = json!(s.faults[ev.fault].delay_ms);
            }
            if matches!(ev.op, FaultOp::Stop | FaultOp::DelayStart) {
                j["duration_h"] = json!(s.faults[ev.fault].duration_h);
            }
            if let Some((_, fm)) = frames.as_mut() {
                if let Some(m) = crate::frame::fault_mark(&j, "scenario") {
                    fm.fault(m);
                }
            }
            faults.push(j);
        }
        // Restarts by hand: the launcher names the new process; pin its publisher and
        // tell the agents before this step's estimates.
        launcher.drain(pins);
        // Link faults by hand: the channel opens them from this step on.
        for m in std::mem::take(&mut launcher.links) {
            let r = m.and_then(|m| m.window(n, step, s.sim.step_s).map(|w| (m, w)));
            match r {
                Ok((m, w)) => {
                    log.line(&format!(
                        "step {step} ({:.3} h): link fault by hand: {} (steps {}..{})",
                        sim.t() / 3600.0,
                        m.line(),
                        w.from_step,
                        w.to_step
                    ));
                    sim.links.add_window(w);
                }
                Err(e) => log.line(&format!("step {step}: link fault by hand refused: {e}")),
            }
        }
        if pins.pending() {
            // A publisher pinned anew (an agent restarted on another host: the relay
            // speaks for it again) is waited for again from this step on: without it,
            // an agent marked gone is never expected, and its answers — a relay's
            // round trip behind the local agents' — arrive after every gather (late).
            for k in pins.resolve(&ipc::publishers(&cmd)) {
                live[k] = true;
            }
        }
        if pins.changed {
            publish_pins(pins, &pins_pub, step, n)?;
        } else {
            // A subscriber that connected since (a restarted agent) gets the newest
            // table (history 1) now; nothing happens when none did.
            let _ = pins_pub.update_connections();
        }
        let ph0 = Instant::now();
        sim.prepare_estimates();
        let estimates = &sim.links.current;
        let has_estimate: Vec<bool> = estimates.iter().map(Option::is_some).collect();
        let expected: Vec<bool> = (0..n).map(|k| has_estimate[k] && live[k]).collect();
        let need = expected.iter().filter(|x| **x).count();
        // Set before the send: the agent whose command completes the step wakes us.
        wake.expect(wake.arrivals(), need as u32);
        // One sample: the index, then row i = agent i's estimate (only what it hears).
        let rows_out: Vec<ipc::RowOut> = estimates
            .iter()
            .enumerate()
            .map(|(i, e)| match e {
                // Its satellite left the swarm: the agent ends.
                _ if sim.has_left(i) => ipc::RowOut::Left(i),
                Some(e) => ipc::RowOut::Estimate(e),
                None => ipc::RowOut::Nothing(i),
            })
            .collect();
        let ph_send = Instant::now();
        let len = ipc::sample_len(&rows_out);
        if len > max_len {
            return Err(format!(
                "step {step}: an estimates sample of {len} entries (at most {max_len})"
            ));
        }
        est_bytes.add(len);
        let mut sample = match est_pub.loan_slice_uninit(len) {
            Ok(x) => x,
            Err(_) => {
                // Stopped or dead agents may hold old samples: clean up once and retry.
                node.try_cleanup_dead_nodes();
                est_pub
                    .loan_slice_uninit(len)
                    .map_err(|e| format!("step {step}: cannot loan an estimates sample: {e:?}"))?
            }
        };
        {
            let rows = sample.payload_mut();
            ipc::encode_sample(&rows_out, |j, e| {
                rows[j].write(e);
            });
        }
        drop(rows_out);
        // SAFETY: encode_sample writes every one of the `len` entries.
        let mut sample = unsafe { sample.assume_init() };
        let t_send = ipc::monotonic_ns();
        *sample.user_header_mut() = StepHeader {
            step,
            t: sim.t(),
            t_send_ns: t_send,
            n: n as u32,
            version: ipc::PROTOCOL_VERSION,
        };
        sample
            .send()
            .map_err(|e| format!("step {step}: sending estimates: {e:?}"))?;
        let ph_wake = Instant::now();
        phases[4] += (ph_wake - ph_send).as_secs_f64();
        // One FUTEX_WAKE for all agents; the iceoryx2 event for outside listeners
        // (a relay, a tool): it costs one wake-up per such listener, none per agent.
        wake.publish_step();
        if est_ev.dynamic_config().number_of_listeners() > 0 {
            est_notifier
                .notify()
                .map_err(|e| format!("step {step}: notifying listeners: {e:?}"))?;
        }

        let ph1 = Instant::now();
        phases[5] += (ph1 - ph_wake).as_secs_f64();
        let mut cmds: Vec<Option<Command>> = vec![None; n];
        let mut got = 0usize;
        let t_deadline = Instant::now() + deadline;
        loop {
            // The arrivals before the drain: a command sent after this read changes
            // the word, and the wait below then returns at once.
            let seen = wake.arrivals();
            while let Some(smp) = cmd_sub
                .receive()
                .map_err(|e| format!("step {step}: receiving commands: {e:?}"))?
            {
                let id = smp.header().publisher_id().value();
                let m = *smp.payload();
                drop(smp);
                let recv = ipc::monotonic_ns();
                let k = m.sat as usize;
                // Who sent it: only the pinned publisher of satellite k commands k.
                if k >= n {
                    let c = sim.reject(pins.sat_of(id).unwrap_or(usize::MAX), Reject::Sat);
                    log.rejected(c, step, k, Reject::Sat, &format!("{n} satellites"));
                    continue;
                }
                if !pins.is(k, id) {
                    let c = sim.reject(k, Reject::Publisher);
                    let who = match pins.sat_of(id) {
                        Some(j) => format!("sent by the agent of sat {j}"),
                        None => format!("publisher {id:x} is not the agent the run started"),
                    };
                    log.rejected(c, step, k, Reject::Publisher, &who);
                    continue;
                }
                if m.step < step {
                    // Its own answer to an earlier step, after that step's deadline.
                    late += 1;
                    late_by_agent[k] += 1;
                    continue;
                }
                let c = m.to_command();
                let verdict = if m.step > step {
                    Err(Reject::Step)
                } else if cmds[k].is_some() || held.holds(k) {
                    Err(Reject::Duplicate)
                } else {
                    sim.check_command(k, &c)
                };
                match verdict {
                    // A manual delay (`delay K MS` from the launcher): a valid command
                    // is held back MS.
                    Ok(()) if gate.delay_ms(k) > 0.0 => {
                        let d = gate.delay_ms(k);
                        held.hold(Instant::now() + Duration::from_secs_f64(d / 1000.0), k, m);
                    }
                    Ok(()) => {
                        cmds[k] = Some(c);
                        lat.record(&m, recv);
                        by_host.record(pins.host[k], recv.saturating_sub(m.t_world_send_ns));
                        reports.take(k, &m);
                        if expected[k] {
                            got += 1;
                        }
                        live[k] = true;
                    }
                    Err(why) => {
                        // Treated as missing: the world waits on for a valid one.
                        let cnt = sim.reject(k, why);
                        log.rejected(cnt, step, k, why, &format!("step {}", m.step));
                    }
                }
            }
            for (k, m) in held.due(Instant::now()) {
                if cmds[k].is_none() {
                    cmds[k] = Some(m.to_command());
                    let recv = ipc::monotonic_ns();
                    lat.record(&m, recv);
                    by_host.record(pins.host[k], recv.saturating_sub(m.t_world_send_ns));
                    reports.take(k, &m);
                    if expected[k] {
                        got += 1;
                    }
                    live[k] = true;
                }
            }
            if got >= need {
                lat.step_gather
                    .saturating_record(ipc::monotonic_ns().saturating_sub(t_send));
                break;
            }
            let now = Instant::now();
            if now >= t_deadline {
                let absent: Vec<usize> = (0..n)
                    .filter(|k| expected[*k] && cmds[*k].is_none())
                    .collect();
                missed += absent.len() as u64;
                missed_steps += 1;
                node.try_cleanup_dead_nodes();
                let conn = connected_agents(&cmd, pins);
                let dead: Vec<usize> = absent.iter().copied().filter(|k| !conn[*k]).collect();
                for k in &dead {
                    live[*k] = false;
                }
                log.line(&format!(
                    "step {step}: deadline {} ms missed by agents {}{}",
                    s.sim.deadline_ms,
                    list(&absent),
                    if dead.is_empty() {
                        String::new()
                    } else {
                        format!(" (gone: {})", list(&dead))
                    }
                ));
                break;
            }
            // `sim.wait = "spin"`: poll before blocking (never past the deadline).
            let ready = wait.spin_until(Some(t_deadline), || {
                cmd_sub
                    .has_samples()
                    .map_err(|e| format!("step {step}: polling commands: {e:?}"))
            })?;
            if ready {
                continue;
            }
            let until = held.next().map_or(t_deadline, |h| h.min(t_deadline));
            // Woken once, by the command that completes the step (or earlier by one
            // that does not count: then drain and wait on).
            wake.expect(seen, (need - got) as u32);
            if wake.wait_arrivals(seen, until.saturating_duration_since(now)) == Woke::Interrupted
                && terminated(&node)
            {
                return Err(format!("{TERMINATED} at step {step} of {}", sim.n_steps));
            }
        }
        // Held past the deadline: late.
        for k in held.drain() {
            late += 1;
            late_by_agent[k] += 1;
        }
        for k in 0..n {
            if has_estimate[k] && cmds[k].is_none() {
                missed_by_agent[k] += 1;
            }
        }
        let ph2 = Instant::now();
        sim.apply(&cmds);
        sim.record();
        publish_truth(&sim, &truth_pub, &truth_ev, &truth_notifier, n)?;
        if let Some((sink, fm)) = frames.as_mut() {
            fm.after_record(
                &sim,
                sink,
                missed,
                late,
                &|| crate::frame::latency_view(&lat.round_trip),
                false,
            );
        }
        let ph3 = Instant::now();
        if a.progress && sim.step > 0 {
            let pct = (1000 * sim.step / sim.n_steps.max(1)) as i64;
            if pct != last_pct && last_line.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
                last_pct = pct;
                last_line = Some(Instant::now());
                progress_line(&mut out, &sim);
            }
        }
        let told = sim.departures.len();
        sim.advance();
        for d in &sim.departures[told..] {
            log.line(&format!(
                "step {} ({:.3} h): satellite {} left the swarm: {} at {:.1} km",
                d.step,
                d.t_s / 3600.0,
                d.sat,
                d.reason.as_str(),
                d.altitude_km
            ));
            if a.progress {
                let _ = writeln!(
                    out,
                    "left {} {} {} {} {}",
                    d.sat,
                    d.step,
                    d.t_s,
                    d.reason.as_str(),
                    d.altitude_km
                );
                let _ = out.flush();
            }
        }
        let ph4 = Instant::now();
        phases[0] += (ph1 - ph0).as_secs_f64();
        phases[1] += (ph2 - ph1).as_secs_f64();
        phases[2] += (ph3 - ph2).as_secs_f64();
        phases[3] += (ph4 - ph3).as_secs_f64();
    }
    sim.finish();
    if a.progress {
        progress_line(&mut out, &sim);
    }
    if let Some((sink, fm)) = frames.as_mut() {
        fm.after_record(
            &sim,
            sink,
            missed,
            late,
            &|| crate::frame::latency_view(&lat.round_trip),
            true,
        );
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    // Tell the agents that the run is over, in a sample of the pinned publisher (the
    // end event, which any process can notify, only wakes them), then the observers.
    let left: Vec<bool> = (0..n).map(|i| sim.has_left(i)).collect();
    send_end(&est_pub, sim.step, sim.t(), &left)?;
    wake.publish_step();
    let _ = est_notifier.notify();
    let _ = est_notifier.notify_with_custom_event_id(EventId::new(EV_END));
    let _ = truth_notifier.notify_with_custom_event_id(EventId::new(EV_END));
    let wall = t_start.elapsed().as_secs_f64();
    let rt = Latency::percentiles_us(&lat.round_trip);
    log.line(&format!(
        "{} steps in {loop_s:.2} s ({:.0} steps/s); round trip µs {}; missed commands {missed} in {missed_steps} steps; late commands {late}",
        sim.step,
        sim.step as f64 / loop_s.max(1e-9),
        rt
    ));
    log.line(&format!(
        "world time: estimates+send {:.2} s, gather {:.2} s, record+truth {:.2} s, propagation {:.2} s",
        phases[0], phases[1], phases[2], phases[3]
    ));
    let rej = &sim.rejected;
    let est_rej = AgentReports::json(&reports.estimates);
    log.line(&format!(
        "rejected: {} commands {}; agents rejected {} estimates",
        rej.total(),
        rej.to_json()["by_reason"],
        est_rej["total"]
    ));
    while next_fault < schedule.len() {
        // Scheduled after the end of the run (or after a re-entry): never injected.
        let ev = schedule[next_fault];
        next_fault += 1;
        log.line(&format!(
            "fault {} sat {} at step {}: after the end of the run, not injected",
            ev.op.as_str(),
            ev.sat,
            ev.step
        ));
    }
    let mut summary = rundir::summary(&sim, "processes", wall, rt, missed, Value::Array(faults));
    if let Value::Object(o) = &mut summary {
        o.insert("missed_by_agent".into(), json!(missed_by_agent));
        if let Some(b) = by_host.to_json(&pins.host_names) {
            o.insert("round_trip_by_host_us".into(), b);
        }
        o.insert("late_by_agent".into(), json!(late_by_agent));
        o.insert("rejected_estimates".into(), est_rej);
        o.insert("startup_s".into(), json!(startup_s));
        o.insert("loop_s".into(), json!(loop_s));
        o.insert("missed_steps".into(), json!(missed_steps));
        o.insert("late_commands".into(), json!(late));
        o.insert("deadline_ms".into(), json!(s.sim.deadline_ms));
        o.insert(
            "wait".into(),
            json!({"mode": s.sim.wait.as_str(), "spin_us": s.sim.spin_us, "spins": wait.spins()}),
        );
        o.insert("run_id".into(), json!(run.as_str()));
        o.insert("paused_s".into(), json!(gate.paused_s()));
        if let Some(b) = &bad_control {
            o.insert(
                "rejected_control_lines".into(),
                json!(b.load(std::sync::atomic::Ordering::Relaxed)),
            );
        }
        if let Some((_, fm)) = &frames {
            o.insert(
                "view_frames".into(),
                json!({"made": fm.made, "skipped": fm.skipped}),
            );
        }
        o.insert("estimates_sample".into(), est_bytes.json(max_len));
        o.insert(
            "world_phases_s".into(),
            json!({"estimates_send": phases[0], "send": phases[4], "wake": phases[5], "gather": phases[1], "record_truth": phases[2], "propagation": phases[3]}),
        );
    }
    write_outputs(&a.out, &sim, &summary, &log.text, &lat)
}

/// Sizes of the estimates samples sent (summary.json `estimates_sample`): the sparse
/// rows make them N + Σᵢ(1 + heardᵢ) entries of [`ipc::RelState`].
#[derive(Default)]
struct SampleSizes {
    sum: u64,
    count: u64,
    max: usize,
}

impl SampleSizes {
    fn add(&mut self, entries: usize) {
        self.sum += entries as u64;
        self.count += 1;
        self.max = self.max.max(entries);
    }

    fn json(&self, max_len: usize) -> Value {
        let b = std::mem::size_of::<ipc::RelState>() as f64;
        let h = std::mem::size_of::<StepHeader>() as f64;
        let mean = self.sum as f64 / self.count.max(1) as f64;
        json!({
            "samples": self.count,
            "mean_entries": mean,
            "mean_bytes": mean * b + h,
            "max_bytes": self.max as f64 * b + h,
            "slice_capacity_bytes": max_len as f64 * b + h,
        })
    }
}

/// Publishes the pin table on `R/pins`.
fn publish_pins(
    pins: &mut Pins,
    p: &ipc::PinsPublisher,
    step: u64,
    n: usize,
) -> Result<(), String> {
    let table = pins.table();
    let smp = p
        .loan_slice_uninit(n)
        .map_err(|e| format!("step {step}: cannot loan a pins sample: {e:?}"))?;
    let mut smp = smp.write_from_fn(|k| table[k]);
    *smp.user_header_mut() = StepHeader {
        step,
        t: 0.0,
        t_send_ns: ipc::monotonic_ns(),
        n: n as u32,
        version: ipc::PROTOCOL_VERSION,
    };
    smp.send()
        .map_err(|e| format!("step {step}: sending the pins: {e:?}"))?;
    pins.changed = false;
    Ok(())
}

/// The last estimates sample: every row [`ipc::kind::END`], but [`ipc::kind::LEFT`] for a
/// satellite that has left the swarm — so that its agent, had it missed every sample
/// since (the world does not wait for it; the estimates keep one sample), still ends
/// for that reason and not for the run's end.
fn send_end(p: &ipc::EstimatesPublisher, step: u64, t: f64, left: &[bool]) -> Result<(), String> {
    let out: Vec<ipc::RowOut> = left
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            if l {
                ipc::RowOut::Left(i)
            } else {
                ipc::RowOut::End(i)
            }
        })
        .collect();
    let mut rows = vec![ipc::RelState::default(); ipc::sample_len(&out)];
    ipc::encode_sample(&out, |j, e| rows[j] = e);
    let smp = p
        .loan_slice_uninit(rows.len())
        .map_err(|e| format!("step {step}: cannot loan the end sample: {e:?}"))?;
    let mut smp = smp.write_from_fn(|j| rows[j]);
    *smp.user_header_mut() = StepHeader {
        step,
        t,
        t_send_ns: ipc::monotonic_ns(),
        n: left.len() as u32,
        version: ipc::PROTOCOL_VERSION,
    };
    smp.send()
        .map_err(|e| format!("sending the end of the run: {e:?}"))?;
    Ok(())
}

/// The world's ports that a restart waits on.
struct Gate<'a> {
    est: &'a ipc::EstimatesService,
    est_ev: &'a ipc::EventService,
    cmd: &'a ipc::CommandsService,
    cmd_ev: &'a ipc::EventService,
    cmd_sub: &'a ipc::CommandsSubscriber,
    cmd_listener: &'a ipc::IpcListener,
}

/// What became of one fault operation.
struct Injected {
    result: String,
    rejoined_s: Option<f64>,
    cleaned_s: Option<f64>,
}

/// Carries out one fault operation at a step boundary (before the step's estimates
/// are sent). kill/stop/cont/restart go to the launcher (stdout line, answer on
/// stdin). After a restart the world cleans up the dead node and waits (at most the
/// start-up timeout) until the new agent has all four ports and its publisher is
/// pinned, so it rejoins at this step.
#[allow(clippy::too_many_arguments)]
fn inject(
    ev: &FaultEvent,
    a: &ServerArgs,
    node: &Node<ipc::Ipc>,
    g: &Gate,
    live: &mut [bool],
    pins: &mut Pins,
    launcher: &mut Launcher,
) -> Result<Injected, String> {
    let mut r = Injected {
        result: "ok".into(),
        rejoined_s: None,
        cleaned_s: None,
    };
    if matches!(ev.op, FaultOp::DelayStart | FaultOp::DelayEnd) {
        // The agent answers late by itself (it reads the same scenario).
        return Ok(r);
    }
    if !a.fault_control {
        r.result = "skipped: no launcher to carry it out".into();
        return Ok(r);
    }
    if ev.op == FaultOp::Restart {
        // The old agent's ports must be gone before the new one's can be told apart.
        node.try_cleanup_dead_nodes();
    }
    let mut out = std::io::stdout();
    writeln!(out, "fault {} {} {}", ev.op.as_str(), ev.sat, ev.step)
        .and_then(|_| out.flush())
        .map_err(|e| format!("fault at step {}: writing to the launcher: {e}", ev.step))?;
    let line = loop {
        if terminated(node) {
            return Err(format!("{TERMINATED} while waiting for the launcher"));
        }
        match launcher.answer(pins, Duration::from_millis(50)) {
            Ok(Some(l)) => break l,
            Ok(None) => {}
            Err(e) => return Err(format!("fault at step {}: {e}", ev.step)),
        }
    };
    let line = line.trim();
    if line != "ok" {
        r.result = line.strip_prefix("err ").unwrap_or(line).to_string();
        return Ok(r);
    }
    match ev.op {
        FaultOp::Kill => {
            // Not expected any more (no missed deadline for it), and its stale iceoryx2
            // resources go as soon as the kill has taken effect: iceoryx2's dead-node
            // cleanup, retried until its commands publisher is gone (at most 5 s).
            live[ev.sat] = false;
            let t0 = Instant::now();
            loop {
                node.try_cleanup_dead_nodes();
                if !connected_agents(g.cmd, pins)[ev.sat] {
                    r.cleaned_s = Some(t0.elapsed().as_secs_f64());
                    break;
                }
                if t0.elapsed() > Duration::from_secs(5) {
                    r.result =
                        "ok, but its iceoryx2 resources were not cleaned up within 5 s".into();
                    break;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        FaultOp::Restart => {
            let t0 = Instant::now();
            let timeout = Duration::from_secs_f64(a.startup_timeout_s.max(0.1));
            loop {
                launcher.drain(pins);
                if pins.pending() {
                    pins.resolve(&ipc::publishers(g.cmd));
                }
                let full = fully_connected_by(g.est, g.est_ev, g.cmd, g.cmd_ev, &pins.expected);
                if full[ev.sat] && pins.pinned[ev.sat].is_some() {
                    live[ev.sat] = true;
                    r.rejoined_s = Some(t0.elapsed().as_secs_f64());
                    break;
                }
                if t0.elapsed() >= timeout {
                    r.result = format!(
                        "restarted, but not connected within {:.1} s",
                        timeout.as_secs_f64()
                    );
                    break;
                }
                while g
                    .cmd_sub
                    .receive()
                    .map_err(|e| format!("commands: {e:?}"))?
                    .is_some()
                {}
                wait_commands(node, g.cmd_listener, Duration::from_millis(20))?;
            }
        }
        _ => {}
    }
    Ok(r)
}

/// The shortest wall time between two progress lines (the last one, after the run, is
/// always written). Each line wakes the launcher: at every 0.1 % of a 2.5 s run that
/// was 1000 wake-ups, each 14–30 µs of the launcher on the processor the world's
/// propagation was about to use (a scheduler trace, docs/latency.md, "The run's files
/// in memory, the world's threads apart"); 40 lines a second still move a progress
/// bar smoothly.
const PROGRESS_EVERY: Duration = Duration::from_millis(25);

/// `progress DONE TOTAL IN_PLACE LIVE_IN_PLACE LIVE IN_SWARM N` on stdout for the
/// launcher: the newest record (the state after DONE steps).
fn progress_line(out: &mut std::io::Stdout, sim: &Simulation) {
    if let Some(r) = sim.records.last() {
        let _ = writeln!(
            out,
            "progress {} {} {} {} {} {} {}",
            sim.step,
            sim.n_steps,
            r.image.in_place_frac,
            r.image_live.in_place_frac,
            r.live,
            r.separated,
            sim.satellites()
        );
        let _ = out.flush();
    }
}

/// Publishes the truth of the step just recorded and notifies the truth event's
/// listeners (an observer, the Python binding, `iox2`), if there are any: nothing in
/// the run itself waits on it.
fn publish_truth(
    sim: &Simulation,
    p: &ipc::TruthPublisher,
    truth_ev: &ipc::EventService,
    notifier: &ipc::IpcNotifier,
    n: usize,
) -> Result<(), String> {
    let step = sim.step;
    let smp = p
        .loan_slice_uninit(n)
        .map_err(|e| format!("step {step}: cannot loan a truth sample: {e:?}"))?;
    let mut smp = smp.write_from_fn(|k| {
        let b = &sim.prop.bodies[k];
        TruthState {
            sat: k as u32,
            // In the swarm: separated and not left (re-entered or stopped).
            separated: (b.separated && !b.left) as u32,
            r: [b.state.r.x, b.state.r.y, b.state.r.z],
            v: [b.state.v.x, b.state.v.y, b.state.v.z],
        }
    });
    *smp.user_header_mut() = StepHeader {
        step,
        t: sim.t(),
        t_send_ns: ipc::monotonic_ns(),
        n: n as u32,
        version: ipc::PROTOCOL_VERSION,
    };
    smp.send()
        .map_err(|e| format!("step {step}: sending the truth: {e:?}"))?;
    if truth_ev.dynamic_config().number_of_listeners() > 0 {
        notifier
            .notify()
            .map_err(|e| format!("step {step}: notifying observers: {e:?}"))?;
    }
    Ok(())
}

fn write_outputs(
    dir: &Path,
    sim: &Simulation,
    summary: &Value,
    log: &str,
    lat: &Latency,
) -> Result<(), String> {
    rundir::write_all(dir, sim, summary, log)?;
    let js = serde_json::to_string_pretty(&lat.to_json()).map_err(|e| e.to_string())?;
    rundir::write_file(&dir.join("latency.json"), js + "\n")?;
    rundir::write_file(&dir.join("latency.csv"), lat.to_csv())
}

#[cfg(test)]
mod tests {
    use super::ByHost;

    #[test]
    fn round_trips_are_split_by_host_and_absent_for_one_machine() {
        let mut b = ByHost::default();
        b.record(None, 1_000_000);
        assert_eq!(b.to_json(&[]), None, "one machine: no split");
        b.record(Some(0), 5_000_000);
        b.record(Some(0), 7_000_000);
        let j = b.to_json(&["b".to_string()]).unwrap();
        assert_eq!(j["local"]["count"], 1);
        assert_eq!(j["b"]["count"], 2);
        let p50 = |h: &str| j[h]["p50"].as_f64().unwrap();
        assert!((p50("local") - 1000.0).abs() < 1.0, "{j}");
        assert!((p50("b") - 5000.0).abs() < 5.0, "{j}");
        assert!(
            (j["b"]["max"].as_f64().unwrap() - 7000.0).abs() < 7.0,
            "{j}"
        );
    }
}
