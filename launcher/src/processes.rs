//! `skywriter run` without `--in-process`: the world and N agents as child processes
//! over iceoryx2 (protocol in `msgs::ipc`, world in `world::server`, agent
//! in `agent::client`).
//!
//! Lifecycle: the launcher writes the resolved scenario into the run directory, starts
//! `skywriter-world` and `skywriter-agent --sat K` for every K, tells the world on its
//! stdin which process it started for each satellite (`agent K PID`, also after every
//! restart: the world pins each satellite's commands to that process's publisher),
//! forwards the world's progress, and waits. The agents get `PR_SET_PDEATHSIG =
//! SIGKILL` and the world `SIGTERM`: when the launcher is killed (-9) its agents die at
//! once and the world, told by the kernel, removes the run's iceoryx2 files and marks
//! `pids.json` as ended (`world::server::run`). The run fails with the name and exit status of the
//! first child that ends early or badly; SIGINT/SIGTERM end the run. Every child is
//! then ended (SIGTERM, then SIGKILL after a grace period) and reaped, and the run's
//! iceoryx2 files (prefix `<run id>_`) are removed, as are those of earlier runs whose
//! launcher is dead.
//!
//! Faults (`[[faults]]` of the scenario): the world decides *when* (at the boundary of
//! the fault's simulated step) and prints `fault <op> <sat> <step>` on its stdout; the
//! launcher carries it out — `kill`: SIGKILL (the agent's wait task reaps it),
//! `stop`/`cont`: SIGSTOP/SIGCONT, `restart`: start `skywriter-agent --sat K` again with
//! the same names — and answers `ok` or `err <why>` on the world's stdin; the world
//! waits for that answer, so a fault always lands on the same step. `delay` needs no
//! launcher: the agent reads its delay windows from the scenario.

use crate::run::Progress;
pub use msgs::files::{
    project_files, remove_empty_node_dirs, remove_run_files, run_files, sweep_stale, IOX_ROOT,
    SHM_ROOT,
};
pub use msgs::ipc::pid_alive;
use msgs::ipc::RunId;
use msgs::Scenario;
use serde_json::Value;
use std::fs;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::{Duration, Instant};
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::process::{Child, Command};
use tokio::task::JoinSet;

/// Grace period between SIGTERM and SIGKILL when ending children.
pub const GRACE: Duration = Duration::from_secs(2);

/// What the live page of a run (`--view`, launcher::page) gets from the processes
/// mode: the read end of the world's frame pipe, and every hand fault and clock change
/// (as summary.json `faults` entries; clock changes have no `sat`).
#[derive(Clone)]
pub struct PageHook {
    pub frames: std::sync::Arc<dyn Fn(std::os::fd::OwnedFd) + Send + Sync>,
    pub event: std::sync::Arc<dyn Fn(&Value) + Send + Sync>,
}

impl std::fmt::Debug for PageHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PageHook")
    }
}

/// Options of the processes mode (hidden CLI options, for tests).
#[derive(Clone, Debug, Default)]
pub struct ProcOptions {
    /// Use this run id instead of a fresh one (must start with `skyw-<pid>-`).
    pub run_id: Option<String>,
    /// Test hook: agent K exits with status 3 at step S.
    pub agent_exit: Option<(usize, u64)>,
    /// Test hook: agent K sends a corrupted copy before each command (a buggy agent).
    pub bad_commands: Option<usize>,
    /// Seconds the world waits for all agents to connect (default 30 + N/10).
    pub startup_timeout_s: Option<f64>,
    /// Propagation threads of the world (default: as `--in-process`).
    pub world_threads: Option<usize>,
    /// The live page, if any.
    pub page: Option<PageHook>,
    /// At most so many steps per second from the start (`run --pace`).
    pub pace: Option<f64>,
    /// `run --hosts HOSTS.toml`: satellites on other machines (docs/multihost.md).
    pub hosts: Option<PathBuf>,
}

/// What a processes run returns to `run`.
pub struct ProcResult {
    /// summary.json as written by the world (wall_s replaced by the launcher's).
    pub summary: Value,
    /// The run id used.
    pub run_id: RunId,
}

pub use msgs::exe::find_exe;

fn describe(st: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    if let Some(c) = st.code() {
        format!("exit status {c}")
    } else if let Some(s) = st.signal() {
        format!("signal {s}")
    } else {
        st.to_string()
    }
}

fn tail(path: &Path, lines: usize) -> String {
    let t = fs::read_to_string(path).unwrap_or_default();
    let v: Vec<&str> = t.lines().collect();
    let from = v.len().saturating_sub(lines);
    v[from..].join("\n")
}

/// Starts a child that the kernel signals (`death_signal`, PDEATHSIG) when the
/// launcher dies: SIGKILL for the agents, SIGTERM for the world (which then cleans up
/// the run). `own_group`: in a process
/// group of its own (agents: a SIGSTOPped agent in the launcher's group would get
/// SIGHUP from the kernel when that group becomes orphaned, e.g. when the shell that
/// started a background launcher exits; the launcher forwards SIGINT/SIGTERM anyway).
fn spawn(
    cmd: &mut Command,
    what: &str,
    own_group: bool,
    death_signal: libc::c_int,
) -> Result<Child, String> {
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            if own_group {
                libc::setpgid(0, 0);
            }
            libc::prctl(libc::PR_SET_PDEATHSIG, death_signal as libc::c_ulong);
            // The launcher may have died between fork and prctl.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    cmd.kill_on_drop(true)
        .spawn()
        .map_err(|e| format!("cannot start {what}: {e}"))
}

fn signal(pid: Option<u32>, sig: libc::c_int) {
    if let Some(pid) = pid {
        // SAFETY: plain kill(2) on a child we have not reaped yet.
        unsafe {
            libc::kill(pid as libc::pid_t, sig);
        }
    }
}

/// Who ended and how.
enum Event {
    World(std::io::Result<ExitStatus>),
    /// Agent K of generation G (0 = first start, +1 per restart) ended.
    Agent(usize, u32, std::io::Result<ExitStatus>),
    /// The relay to the other hosts ended.
    Relay(std::io::Result<ExitStatus>),
    Signal(&'static str),
}

/// A request to the relay (remote agents, hosts) waiting for its `answer`.
enum Pending {
    /// A scheduled fault: the world waits for the answer on its stdin.
    World { op: String, k: usize, step: String },
    /// A request on the control socket (`what`: the satellite action, None for
    /// `restart-host`).
    Manual {
        reply: tokio::sync::oneshot::Sender<String>,
        what: Option<(String, usize)>,
        line: String,
        step: u64,
    },
}

/// The run directory's list of pids (`launcher`, `world`, `agents[K]`, `control`), the
/// run's state (`running`, `stepping`) and its iceoryx2 `run_id`.
pub const PIDS_FILE: &str = "pids.json";

/// The agents' processes and what faults did to them.
struct Agents {
    pids: Vec<Option<u32>>,
    /// Generation of each agent: 0 at the first start, +1 per restart.
    gen: Vec<u32>,
    /// Killed on purpose (a fault, or a signal sent by hand).
    killed: Vec<bool>,
    stopped: Vec<bool>,
    /// Agent processes not reaped yet.
    left: usize,
    /// The world has seen every agent connect (the run is stepping).
    ready: bool,
    /// `pids.json`, the world's pid and the control socket it lists.
    pids_path: PathBuf,
    world: Option<u32>,
    control: Option<PathBuf>,
    /// The run id (iceoryx2 service and file prefix), for observers.
    run_id: String,
    /// With `--hosts`: each agent's host name, the pids of remote agents (on their
    /// machines) and the relay's pid.
    hosts: Option<Vec<String>>,
    remote_pids: Vec<Option<u32>>,
    relay: Option<u32>,
}

impl Agents {
    fn new(n: usize, pids_path: PathBuf, world: Option<u32>, run_id: &str) -> Self {
        Self {
            run_id: run_id.to_string(),
            pids_path,
            world,
            control: None,
            pids: vec![None; n],
            gen: vec![0; n],
            killed: vec![false; n],
            stopped: vec![false; n],
            left: 0,
            ready: false,
            hosts: None,
            remote_pids: vec![None; n],
            relay: None,
        }
    }

    /// Carries out `op` (`kill`, `stop`, `cont`, `restart`) on agent k; `ok` or
    /// `err <why>`.
    fn fault(
        &mut self,
        op: &str,
        k: usize,
        start: &dyn Fn(usize, bool) -> Result<Child, String>,
        set: &mut JoinSet<Event>,
    ) -> String {
        match op {
            "kill" => match self.pids[k] {
                Some(pid) if !self.killed[k] => {
                    self.killed[k] = true;
                    self.stopped[k] = false;
                    signal(Some(pid), libc::SIGKILL);
                    "ok".to_string()
                }
                _ => format!("err agent {k} is not running"),
            },
            "stop" | "cont" => match self.pids[k] {
                Some(pid) if !self.killed[k] => {
                    let stop = op == "stop";
                    self.stopped[k] = stop;
                    signal(Some(pid), if stop { libc::SIGSTOP } else { libc::SIGCONT });
                    "ok".to_string()
                }
                _ => format!("err agent {k} is not running"),
            },
            "restart" if !self.killed[k] => {
                format!("err agent {k} is running (restart needs a kill first)")
            }
            "restart" => match start(k, true) {
                Ok(mut child) => {
                    self.gen[k] += 1;
                    self.killed[k] = false;
                    self.pids[k] = child.id();
                    self.left += 1;
                    let g = self.gen[k];
                    set.spawn(async move { Event::Agent(k, g, child.wait().await) });
                    "ok".to_string()
                }
                Err(e) => format!("err {e}"),
            },
            _ => format!("err unknown fault {op}"),
        }
    }

    /// Writes `pids.json` (atomically: a reader never sees half a file).
    fn write_pids(&self, running: bool) {
        let v = serde_json::json!({
            "running": running,
            "stepping": running && self.ready,
            "run_id": self.run_id,
            "launcher": std::process::id(),
            "world": self.world,
            "agents": self.pids,
            "control": self.control.as_ref().map(|c| c.display().to_string()),
        });
        let mut v = v;
        if let (Some(h), serde_json::Value::Object(o)) = (&self.hosts, &mut v) {
            // `agents[k]` stays a pid of this machine (null for a remote agent): tools
            // that signal the pids of pids.json never reach another machine's process.
            o.insert("agent_hosts".into(), serde_json::json!(h));
            o.insert("remote_agents".into(), serde_json::json!(self.remote_pids));
            o.insert("relay".into(), serde_json::json!(self.relay));
        }
        let tmp = self.pids_path.with_extension("json.tmp");
        if fs::write(&tmp, format!("{v:#}\n")).is_ok() {
            let _ = fs::rename(&tmp, &self.pids_path);
        }
    }
}

/// The control socket of `skywriter fault`: `DIR/control.sock`, or under /tmp when
/// that path is too long for a Unix socket address.
fn control_socket(dir: &Path, run_id: &str) -> Option<(PathBuf, tokio::net::UnixListener)> {
    let abs = dir
        .canonicalize()
        .unwrap_or_else(|_| dir.to_path_buf())
        .join("control.sock");
    let path = if abs.as_os_str().len() < 100 {
        abs
    } else {
        PathBuf::from(format!("/tmp/{run_id}.control.sock"))
    };
    let _ = fs::remove_file(&path);
    tokio::net::UnixListener::bind(&path)
        .ok()
        .map(|l| (path, l))
}

/// How long a control-socket client has to send its request line.
pub const CONTROL_READ_DEADLINE: Duration = Duration::from_secs(1);

/// One request of a control-socket client, with where its answer goes.
struct Request {
    line: String,
    reply: tokio::sync::oneshot::Sender<String>,
}

/// Serves one control-socket client on its own task: at most one line, read within
/// [`CONTROL_READ_DEADLINE`] (at most 256 bytes), handed to the main loop, whose answer
/// is written back. A client that says nothing is dropped at the deadline; the run
/// never waits for it.
async fn serve_client(stream: tokio::net::UnixStream, to_main: tokio::sync::mpsc::Sender<Request>) {
    use tokio::io::AsyncReadExt;
    let (rd, mut wr) = stream.into_split();
    let mut line = String::new();
    let mut rd = BufReader::new(rd.take(256));
    let got = tokio::time::timeout(CONTROL_READ_DEADLINE, rd.read_line(&mut line)).await;
    let answer = match got {
        Ok(Ok(_)) => {
            let (tx, rx) = tokio::sync::oneshot::channel();
            if to_main.send(Request { line, reply: tx }).await.is_err() {
                return;
            }
            match tokio::time::timeout(Duration::from_secs(30), rx).await {
                Ok(Ok(a)) => a,
                _ => "err the run did not answer".to_string(),
            }
        }
        Ok(Err(e)) => format!("err reading the request: {e}"),
        Err(_) => format!(
            "err no request within {} s",
            CONTROL_READ_DEADLINE.as_secs_f64()
        ),
    };
    let _ = tokio::time::timeout(
        CONTROL_READ_DEADLINE,
        wr.write_all(format!("{answer}\n").as_bytes()),
    )
    .await;
}

/// Writes one line to the world's stdin (dropped when the world has closed it).
async fn tell(w: &mut Option<tokio::process::ChildStdin>, line: &str) {
    if let Some(s) = w.as_mut() {
        let msg = format!("{line}\n");
        if s.write_all(msg.as_bytes()).await.is_err() || s.flush().await.is_err() {
            *w = None;
        }
    }
}

/// What the processes mode needs of a (valid) scenario beyond `--in-process`: at most
/// `MAX_PROCESS_SATELLITES` satellites and a fault schedule. Returns N.
pub fn check(s: &Scenario) -> Result<usize, String> {
    let n = s.satellites().map_err(|e| e.to_string())?;
    if n > msgs::limits::MAX_PROCESS_SATELLITES {
        return Err(format!(
            "image: {n} satellites; the processes mode runs at most {} (docs/limits.md): use --in-process",
            msgs::limits::MAX_PROCESS_SATELLITES
        ));
    }
    s.fault_schedule(n)?;
    Ok(n)
}

/// Runs the scenario as processes; writes `dir` (which must exist and be empty).
pub fn run(
    s: &Scenario,
    dir: &Path,
    p: &mut Progress,
    opts: &ProcOptions,
) -> Result<ProcResult, String> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| format!("tokio runtime: {e}"))?;
    // The children's PDEATHSIG is tied to the thread that forks them: the main thread
    // (current-thread runtime), which lives as long as the launcher.
    rt.block_on(run_async(s, dir, p, opts))
}

async fn run_async(
    s: &Scenario,
    dir: &Path,
    p: &mut Progress,
    opts: &ProcOptions,
) -> Result<ProcResult, String> {
    let t0 = Instant::now();
    let n = check(s)?;
    let placement = match &opts.hosts {
        Some(h) => Some(msgs::hosts::read(h, n)?),
        None => None,
    };
    let relay_exe = match &placement {
        Some(_) => Some(find_exe("skywriter-relay").map_err(|e| {
            format!("--hosts: {e}; it is built apart from the rest: cargo build --release -p relay")
        })?),
        None => None,
    };
    let fault_control = !s.faults.is_empty();
    // The page's frames: a pipe whose write end only the world inherits.
    let frames = match &opts.page {
        Some(_) => Some(crate::page::frames_pipe()?),
        None => None,
    };
    let run_id = match &opts.run_id {
        Some(r) => RunId::new(r)?,
        None => RunId::fresh(),
    };
    let swept = sweep_stale();
    if swept > 0 {
        p.line(&format!(
            "removed {swept} stale iceoryx2 files of earlier runs"
        ));
    }
    let world_exe = find_exe("skywriter-world")?;
    let agent_exe = find_exe("skywriter-agent")?;
    // The resolved scenario, read back by every child; check that it round-trips.
    let scen_path = dir.join("scenario.toml");
    crate::rundir::write_file(&scen_path, s.to_toml())?;
    let back = Scenario::from_file(&scen_path, &[]).map_err(|e| e.to_string())?;
    if &back != s {
        return Err(format!(
            "{}: the resolved scenario does not read back identically (a serialization bug)",
            scen_path.display()
        ));
    }
    let world_log = dir.join("world.log");
    let agents_log = dir.join("agents.log");
    let wl = fs::File::create(&world_log).map_err(|e| format!("{}: {e}", world_log.display()))?;
    let al = fs::File::create(&agents_log).map_err(|e| format!("{}: {e}", agents_log.display()))?;
    let startup_timeout = opts.startup_timeout_s.unwrap_or(30.0 + n as f64 / 10.0);

    let mut wcmd = Command::new(&world_exe);
    wcmd.arg("--run-id")
        .arg(run_id.as_str())
        .arg("--scenario")
        .arg(&scen_path)
        .arg("--out")
        .arg(dir)
        .arg("--startup-timeout-s")
        .arg(startup_timeout.to_string())
        .arg("--threads")
        .arg(
            opts.world_threads
                .unwrap_or_else(crate::run::threads)
                .max(1)
                .to_string(),
        )
        .arg("--progress")
        // Always piped: the agents' pids (and fault answers) go to the world on it, and
        // the hand controls (pause, resume, pace, delay; world::control).
        .arg("--control")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(wl);
    wcmd.arg("--pin-stdin");
    if fault_control {
        wcmd.arg("--fault-control");
    }
    if let Some((_, w)) = &frames {
        crate::page::pass_fd(&mut wcmd, w, "--frames-fd");
    }
    let mut world = spawn(&mut wcmd, "skywriter-world", false, libc::SIGTERM)?;
    if let (Some((r, w)), Some(page)) = (frames, &opts.page) {
        drop(w);
        (page.frames)(r);
    }
    let mut world_stdin = world.stdin.take();
    if let (Some(p), Some(w)) = (opts.pace, world_stdin.as_mut()) {
        let _ = w.write_all(format!("pace {p}\n").as_bytes()).await;
    }
    let world_pid = world.id();
    let mut set: JoinSet<Event> = JoinSet::new();
    let stdout = world.stdout.take();
    set.spawn(async move { Event::World(world.wait().await) });

    let agent_cmd = |k: usize| -> Result<Command, String> {
        let mut c = Command::new(&agent_exe);
        c.arg("--sat")
            .arg(k.to_string())
            .arg("--run-id")
            .arg(run_id.as_str())
            .arg("--scenario")
            .arg(&scen_path)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(al.try_clone().map_err(|e| format!("agents.log: {e}"))?);
        if let Some(pid) = world_pid {
            c.arg("--world-pid").arg(pid.to_string());
        }
        if let Some((sat, step)) = opts.agent_exit {
            if sat == k {
                c.arg("--exit-at-step").arg(step.to_string());
            }
        }
        if opts.bad_commands == Some(k) {
            c.arg("--bad-commands");
        }
        Ok(c)
    };
    let start_agent = |k: usize, restart: bool| -> Result<Child, String> {
        agent_cmd(k).and_then(|mut c| {
            let what = format!(
                "skywriter-agent --sat {k}{}",
                if restart { " (restart)" } else { "" }
            );
            spawn(&mut c, &what, true, libc::SIGKILL)
        })
    };
    let mut ag = Agents::new(n, dir.join(PIDS_FILE), world_pid, run_id.as_str());
    let mut failure: Option<String> = None;
    // `--hosts`: the relay stands in for every remote agent (crate relay, its own
    // binary: the launcher never links Zenoh).
    let mut relay_stdin: Option<tokio::process::ChildStdin> = None;
    let mut relay_lines = None;
    if let Some(pl) = &placement {
        let mut rc = Command::new(relay_exe.as_ref().expect("found with the placement"));
        rc.arg("bridge")
            .arg("--run-id")
            .arg(run_id.as_str())
            .arg("--scenario")
            .arg(&scen_path)
            .arg("--hosts")
            .arg(opts.hosts.as_ref().expect("hosts with the placement"))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(
                fs::File::create(dir.join("relay.log")).map_err(|e| format!("relay.log: {e}"))?,
            );
        if let Some(pid) = world_pid {
            rc.arg("--world-pid").arg(pid.to_string());
        }
        let mut relay = spawn(&mut rc, "skywriter-relay bridge", true, libc::SIGTERM)?;
        ag.relay = relay.id();
        ag.hosts = Some((0..n).map(|k| pl.host_name(k).to_string()).collect());
        relay_stdin = relay.stdin.take();
        relay_lines = relay.stdout.take().map(|o| BufReader::new(o).lines());
        set.spawn(async move { Event::Relay(relay.wait().await) });
        p.line(&format!(
            "{} of {n} satellites on {} other host(s): {}",
            n - pl.local_sats().len(),
            pl.hosts.len(),
            pl.hosts
                .iter()
                .map(|h| format!("{} {}–{} ({})", h.name, h.first, h.last, h.connect))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let remote = |k: usize| placement.as_ref().is_some_and(|pl| pl.remote(k));
    for k in (0..n).filter(|&k| !remote(k)) {
        match start_agent(k, false) {
            Ok(mut child) => {
                ag.pids[k] = child.id();
                ag.left += 1;
                set.spawn(async move { Event::Agent(k, 0, child.wait().await) });
            }
            Err(e) => {
                failure = Some(e);
                break;
            }
        }
    }
    let spawned_s = t0.elapsed().as_secs_f64();
    // The world pins each satellite to the process started for it.
    for (k, pid) in ag.pids.iter().enumerate() {
        if let Some(pid) = pid {
            tell(&mut world_stdin, &format!("agent {k} {pid}")).await;
        }
    }
    // The relay speaks for the remote satellites (its publishers `agent-k`).
    // Each is first named with its host (`host K NAME`: the world's round trips by
    // host in summary.json), then pinned to the relay.
    if let (Some(rp), Some(pl)) = (ag.relay, placement.as_ref()) {
        for k in (0..n).filter(|&k| remote(k)) {
            tell(&mut world_stdin, &format!("host {k} {}", pl.host_name(k))).await;
            tell(&mut world_stdin, &format!("agent {k} {rp}")).await;
        }
    }
    // Requests to the relay waiting for its answer (`answer ID TEXT`).
    let mut pending: std::collections::HashMap<u64, Pending> = std::collections::HashMap::new();
    let mut next_id: u64 = 1;
    let mut relay_stats: Option<Value> = None;
    let mut relay_done = placement.is_none();
    // Hosts lost and not given their agents again yet.
    let mut lost_hosts: std::collections::HashSet<String> = std::collections::HashSet::new();
    // By hand: `skywriter fault DIR ACTION SAT` talks to this socket; pids.json lists
    // it with every pid (for signals sent by hand). Each client is served on a task of
    // its own with a short deadline ([`serve_client`]); the main loop only carries out
    // the requests, so a silent client never delays the run or its faults.
    let control = control_socket(dir, run_id.as_str());
    let (req_tx, mut req_rx) = tokio::sync::mpsc::channel::<Request>(16);
    ag.control = control.as_ref().map(|c| c.0.clone());
    ag.write_pids(true);
    let mut manual: Vec<Value> = Vec::new();
    let mut last_step: u64 = 0;
    let mut last_progress: Option<(u64, u64, crate::run::Headline)> = None;

    let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())
        .map_err(|e| format!("SIGINT handler: {e}"))?;
    let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .map_err(|e| format!("SIGTERM handler: {e}"))?;
    let mut lines = stdout.map(|o| BufReader::new(o).lines());
    let mut world_done = false;
    let mut world_ok = false;
    let mut ready_s: Option<f64> = None;
    let mut end_deadline: Option<tokio::time::Instant> = None;

    // Main wait: until the world has ended and the agents followed (or a failure).
    while failure.is_none() && (!world_done || ag.left > 0) {
        let ev = tokio::select! {
            line = async {
                match lines.as_mut() {
                    Some(l) => l.next_line().await,
                    None => std::future::pending().await,
                }
            } => {
                match line {
                    Ok(Some(l)) => {
                        let f: Vec<&str> = l.split_whitespace().collect();
                        match f.as_slice() {
                            ["progress", d, t, rest @ ..] => {
                                if let (Ok(d), Ok(t), Some(h)) = (d.parse(), t.parse(), crate::run::Headline::parse(rest)) {
                                    last_step = d;
                                    last_progress = Some((d, t, h));
                                    p.update(d, t, &h);
                                }
                            }
                            ["left", sat, step, t_s, reason, alt] => {
                                if let (Ok(sat), Ok(step), Ok(t_s), Some(reason), Ok(altitude_km)) = (
                                    sat.parse(), step.parse(), t_s.parse(),
                                    world::simulation::LeaveReason::parse(reason), alt.parse(),
                                ) {
                                    p.line(&crate::run::departure_line(&world::simulation::Departure {
                                        sat, step, t_s, reason, altitude_km,
                                    }));
                                }
                            }
                            ["fault", op, sat, step] if sat.parse::<usize>().is_ok_and(|k| k < n && remote(k)) => {
                                // A remote agent: its host carries it out; the world
                                // gets the answer when the relay has it.
                                let id = next_id;
                                next_id += 1;
                                tell(&mut relay_stdin, &format!("fault {id} {op} {sat}")).await;
                                pending.insert(id, Pending::World { op: op.to_string(), k: sat.parse().unwrap_or(0), step: step.to_string() });
                                if relay_stdin.is_none() {
                                    pending.remove(&id);
                                    tell(&mut world_stdin, "err the relay is gone").await;
                                }
                            }
                            ["fault", op, sat, step] => {
                                let answer = match sat.parse::<usize>() {
                                    Ok(k) if k < n => ag.fault(op, k, &start_agent, &mut set),
                                    _ => format!("err bad satellite {sat}"),
                                };
                                ag.write_pids(true);
                                p.line(&format!(
                                    "[{:.2} s] step {step}: {op} agent {sat}: {answer}",
                                    t0.elapsed().as_secs_f64()
                                ));
                                // A restarted agent's pid first, then the answer.
                                if let (true, Ok(k)) = (*op == "restart" && answer == "ok", sat.parse::<usize>()) {
                                    if let Some(pid) = ag.pids[k] {
                                        tell(&mut world_stdin, &format!("agent {k} {pid}")).await;
                                    }
                                }
                                tell(&mut world_stdin, &answer).await;
                            }
                            ["ready", secs] => {
                                ready_s = secs.parse().ok();
                                ag.ready = true;
                                ag.write_pids(true);
                                p.line(&format!(
                                    "{n} agents connected ({:.2} s after the launch)",
                                    t0.elapsed().as_secs_f64()
                                ));
                            }
                            _ => {}
                        }
                    }
                    _ => lines = None,
                }
                continue;
            }
            line = async {
                match relay_lines.as_mut() {
                    Some(l) => l.next_line().await,
                    None => std::future::pending().await,
                }
            } => {
                let l = match line {
                    Ok(Some(l)) => l,
                    _ => {
                        relay_lines = None;
                        continue;
                    }
                };
                let f: Vec<&str> = l.splitn(3, ' ').collect();
                let at = t0.elapsed().as_secs_f64();
                match f.as_slice() {
                    ["host", name, rest] => {
                        // A host given its agents again (`restart-host` after it was
                        // lost): the relay made new publishers for them, which the
                        // world pins when told the relay speaks for them again.
                        if lost_hosts.remove(*name) {
                            if let (Some(rp), Some(pl)) = (ag.relay, &placement) {
                                for k in pl.hosts.iter().filter(|h| h.name == *name).flat_map(|h| h.sats()) {
                                    tell(&mut world_stdin, &format!("agent {k} {rp}")).await;
                                }
                            }
                        }
                        let pids = rest.strip_prefix("ready").unwrap_or("").trim();
                        for kp in pids.split(',').filter(|x| !x.is_empty()) {
                            if let Some((k, pid)) = kp.split_once(':') {
                                if let (Ok(k), Ok(pid)) = (k.parse::<usize>(), pid.parse::<u32>()) {
                                    if k < n {
                                        ag.remote_pids[k] = Some(pid);
                                    }
                                }
                            }
                        }
                        ag.write_pids(true);
                        p.line(&format!("[{at:.2} s] host {name}: agents started"));
                    }
                    ["ready"] => p.line(&format!("[{at:.2} s] relay to the other hosts ready")),
                    ["lost", name] => {
                        lost_hosts.insert(name.to_string());
                        let sats = placement.as_ref().and_then(|pl| pl.hosts.iter().find(|h| h.name == *name)).map(|h| (h.first, h.last));
                        if let Some((a, b)) = sats {
                            for k in a..=b {
                                ag.remote_pids[k] = None;
                            }
                        }
                        ag.write_pids(!world_done);
                        if !world_done {
                            manual.push(serde_json::json!({
                                "action": "host-lost", "host": name, "sats": sats.map(|(a, b)| vec![a, b]),
                                "source": "link", "step": last_step,
                                "at_h": last_step as f64 * s.sim.step_s / 3600.0,
                                "wall_s": at, "result": "ok",
                            }));
                            if let (Some(page), Some(ev)) = (&opts.page, manual.last()) { (page.event)(ev); }
                            p.line(&format!("[{at:.2} s] near step {last_step}: host {name} lost; the run goes on without its agents"));
                        }
                    }
                    ["answer", id, text] => {
                        let text = text.to_string();
                        match id.parse::<u64>().ok().and_then(|id| pending.remove(&id)) {
                            Some(Pending::World { op, k, step }) => {
                                let ok = text == "ok" || text.starts_with("ok ");
                                if let (true, Some(pid)) = (op == "restart" && ok, text.strip_prefix("ok ").and_then(|x| x.parse::<u32>().ok())) {
                                    ag.remote_pids[k] = Some(pid);
                                    // The relay made a new publisher for it: pinned anew.
                                    if let Some(rp) = ag.relay {
                                        tell(&mut world_stdin, &format!("agent {k} {rp}")).await;
                                    }
                                }
                                ag.write_pids(true);
                                let answer = if ok { "ok".to_string() } else { text };
                                p.line(&format!("[{at:.2} s] step {step}: {op} agent {k} (on its host): {answer}"));
                                tell(&mut world_stdin, &answer).await;
                            }
                            Some(Pending::Manual { reply, what, line, step }) => {
                                let ok = text == "ok" || text.starts_with("ok ");
                                let answer = if ok { "ok".to_string() } else { text.clone() };
                                match &what {
                                    Some((op, k)) => {
                                        if op == "restart" && ok {
                                            if let Some(pid) = text.strip_prefix("ok ").and_then(|x| x.parse::<u32>().ok()) {
                                                ag.remote_pids[*k] = Some(pid);
                                            }
                                            if let Some(rp) = ag.relay {
                                                tell(&mut world_stdin, &format!("agent {k} {rp}")).await;
                                            }
                                        }
                                        manual.push(serde_json::json!({
                                            "action": op, "sat": k, "source": "manual", "host": placement.as_ref().map(|pl| pl.host_name(*k)),
                                            "step": step, "at_h": step as f64 * s.sim.step_s / 3600.0,
                                            "wall_s": at, "result": answer,
                                        }));
                                    }
                                    None => {
                                        let name = line.rsplit(' ').next().unwrap_or("");
                                        manual.push(serde_json::json!({
                                            "action": "restart-host", "host": name, "source": "manual",
                                            "step": step, "at_h": step as f64 * s.sim.step_s / 3600.0,
                                            // The host answers when its agents run again: the
                                            // world's step by then (starting them takes steps).
                                            "done_step": last_step,
                                            "wall_s": at, "result": answer,
                                        }));
                                    }
                                }
                                if let (Some(page), Some(ev)) = (&opts.page, manual.last()) { (page.event)(ev); }
                                ag.write_pids(true);
                                p.line(&format!("[{at:.2} s] near step {step}: {} by hand: {answer}", line.replace(" {id}", "")));
                                let _ = reply.send(answer);
                            }
                            None => {}
                        }
                    }
                    // A remote agent that ended by itself (somebody's signal, a crash):
                    // a fault, as for a local agent; it can be restarted.
                    ["exited", k, how] => {
                        if let Some(k) = k.parse::<usize>().ok().filter(|&k| k < n && remote(k)) {
                            ag.remote_pids[k] = None;
                            ag.write_pids(!world_done);
                            if !world_done {
                                let host = placement.as_ref().map(|pl| pl.host_name(k).to_string());
                                manual.push(serde_json::json!({
                                    "action": "kill", "sat": k, "source": how, "host": host,
                                    "step": last_step, "at_h": last_step as f64 * s.sim.step_s / 3600.0,
                                    "wall_s": at, "result": "ok",
                                }));
                                if let (Some(page), Some(ev)) = (&opts.page, manual.last()) { (page.event)(ev); }
                                p.line(&format!("[{at:.2} s] near step {last_step}: agent {k} (on its host) ended by itself ({how}); the run goes on without it"));
                            }
                        }
                    }
                    // A remote agent's stderr line: into agents.log, beside the
                    // local agents' (the same open file, so nothing is overwritten).
                    ["log", _host, line] => {
                        use std::io::Write as _;
                        let _ = (&al).write_all(format!("{line}\n").as_bytes());
                    }
                    ["stats", _, ..] => {
                        relay_stats = serde_json::from_str(l.trim_start_matches("stats ")).ok();
                    }
                    _ => {}
                }
                continue;
            }
            conn = async {
                match control.as_ref() {
                    Some(c) => c.1.accept().await,
                    None => std::future::pending().await,
                }
            } => {
                if let Ok((stream, _)) = conn {
                    tokio::spawn(serve_client(stream, req_tx.clone()));
                }
                continue;
            }
            req = req_rx.recv() => {
                let Some(req) = req else { continue };
                let line = req.line.clone();
                let f: Vec<&str> = line.split_whitespace().collect();
                let to_relay = match f.as_slice() {
                    [op @ ("kill" | "stop" | "cont" | "restart"), sat] if !world_done => sat
                        .parse::<usize>()
                        .ok()
                        .filter(|&k| k < n && remote(k))
                        .map(|k| (format!("fault {{id}} {op} {k}"), Some((op.to_string(), k)))),
                    ["restart-host", name] if !world_done && placement.is_some() => {
                        Some((format!("restart-host {{id}} {name}"), None))
                    }
                    _ => None,
                };
                if let Some((line, what)) = to_relay {
                    let id = next_id;
                    next_id += 1;
                    tell(&mut relay_stdin, &line.replace("{id}", &id.to_string())).await;
                    if relay_stdin.is_none() {
                        let _ = req.reply.send("err the relay is gone".into());
                    } else {
                        pending.insert(id, Pending::Manual { reply: req.reply, what, line: line.clone(), step: last_step });
                    }
                    continue;
                }
                let answer = match f.as_slice() {
                    [op @ ("kill" | "stop" | "cont" | "restart"), sat] => match sat.parse::<usize>() {
                        Ok(k) if k < n && !world_done => {
                            let a = ag.fault(op, k, &start_agent, &mut set);
                            ag.write_pids(true);
                            if *op == "restart" && a == "ok" {
                                if let Some(pid) = ag.pids[k] {
                                    tell(&mut world_stdin, &format!("agent {k} {pid}")).await;
                                }
                            }
                            manual.push(serde_json::json!({
                                "action": op, "sat": k, "source": "manual",
                                "step": last_step, "at_h": last_step as f64 * s.sim.step_s / 3600.0,
                                "wall_s": t0.elapsed().as_secs_f64(), "result": a,
                            }));
                            if let (Some(page), Some(ev)) = (&opts.page, manual.last()) { (page.event)(ev); }
                            p.line(&format!("[{:.2} s] near step {last_step}: {op} agent {k} by hand: {a}", t0.elapsed().as_secs_f64()));
                            a
                        }
                        Ok(_) if world_done => "err the run is ending".to_string(),
                        _ => format!("err bad satellite {sat} (0..{})", n - 1),
                    },
                    [op @ ("jam" | "partition"), ..] if world_done => {
                        format!("err the run is ending ({op})")
                    }
                    ["jam" | "partition", ..] => match msgs::links::ManualLink::parse(&f, n) {
                        Ok(m) => {
                            // The world's channel opens it at its next step and logs
                            // it in summary.json's faults (`"source": "manual"`).
                            tell(&mut world_stdin, &format!("link {}", m.line())).await;
                            p.line(&format!(
                                "[{:.2} s] near step {last_step}: {} by hand",
                                t0.elapsed().as_secs_f64(),
                                m.line()
                            ));
                            "ok".to_string()
                        }
                        Err(e) => format!("err {e}"),
                    },
                    // The clock and manual delays: carried out by the world (its stdin).
                    [_, ..] if crate::page::world_line(&f, n).is_some() => {
                        match crate::page::world_line(&f, n) {
                            Some(Ok(wl)) if !world_done && world_stdin.is_some() => {
                                tell(&mut world_stdin, &wl).await;
                                if world_stdin.is_some() {
                                    let ev = crate::page::event(&f, last_step, s.sim.step_s, t0.elapsed().as_secs_f64());
                                    p.line(&format!("[{:.2} s] near step {last_step}: {wl} by hand", t0.elapsed().as_secs_f64()));
                                    if let Some(page) = &opts.page { (page.event)(&ev); }
                                    if ev.get("sat").is_some() { manual.push(ev); }
                                    "ok".to_string()
                                } else {
                                    "err the world is not listening".to_string()
                                }
                            }
                            Some(Err(e)) => format!("err {e}"),
                            _ => "err the run is ending".to_string(),
                        }
                    }
                    _ => format!("err expected `kill|stop|cont|restart SAT`, `delay SAT MS`, `pause`, `resume`, `pace STEPS_PER_S`, `jam SAT HOURS` or `partition A B HOURS`, got {:?}", line.trim()),
                };
                let _ = req.reply.send(answer);
                continue;
            }
            j = set.join_next() => match j {
                Some(Ok(ev)) => ev,
                Some(Err(e)) => { failure = Some(format!("internal: {e}")); break; }
                None => break,
            },
            _ = sigint.recv() => Event::Signal("SIGINT"),
            _ = sigterm.recv() => Event::Signal("SIGTERM"),
            _ = async {
                match end_deadline {
                    Some(d) => tokio::time::sleep_until(d).await,
                    None => std::future::pending().await,
                }
            } => {
                // The world finished but some agents did not follow: end them.
                break;
            }
        };
        match ev {
            Event::World(st) => {
                world_done = true;
                match st {
                    Ok(st) if st.success() => {
                        world_ok = true;
                        end_deadline = Some(tokio::time::Instant::now() + GRACE);
                    }
                    Ok(st) => {
                        failure = Some(format!(
                            "skywriter-world failed ({}); last lines of {}:\n{}",
                            describe(&st),
                            world_log.display(),
                            tail(&world_log, 8)
                        ))
                    }
                    Err(e) => failure = Some(format!("skywriter-world: cannot wait: {e}")),
                }
            }
            Event::Agent(k, g, st) => {
                ag.left -= 1;
                if g != ag.gen[k] {
                    // An earlier generation (killed, then restarted): reaped now.
                    continue;
                }
                ag.pids[k] = None;
                if ag.killed[k] {
                    // Killed by a fault: reaped, not a failure.
                    ag.write_pids(!world_done);
                    continue;
                }
                // Killed by a signal somebody sent by hand (its pid is in pids.json):
                // a fault too; the run goes on without it (and it can be restarted).
                if let (false, Ok(Some(sig))) = (world_done, st.as_ref().map(|x| x.signal())) {
                    ag.killed[k] = true;
                    ag.stopped[k] = false;
                    ag.write_pids(true);
                    manual.push(serde_json::json!({
                        "action": "kill", "sat": k, "source": format!("signal {sig}"),
                        "step": last_step, "at_h": last_step as f64 * s.sim.step_s / 3600.0,
                        "wall_s": t0.elapsed().as_secs_f64(), "result": "ok",
                    }));
                    if let (Some(page), Some(ev)) = (&opts.page, manual.last()) {
                        (page.event)(ev);
                    }
                    p.line(&format!(
                        "[{:.2} s] near step {last_step}: agent {k} ended by signal {sig} (not by the launcher); the run goes on without it",
                        t0.elapsed().as_secs_f64()
                    ));
                    continue;
                }
                // An agent ends normally (status 0) on the world's end event, which
                // can overtake the world's own exit; anything else during the run is a
                // failure.
                let normal = matches!(&st, Ok(s) if s.success());
                if !world_done && !normal {
                    let how = match st {
                        Ok(st) => describe(&st),
                        Err(e) => format!("cannot wait: {e}"),
                    };
                    let lines: Vec<String> = fs::read_to_string(&agents_log)
                        .unwrap_or_default()
                        .lines()
                        .filter(|l| l.starts_with(&format!("skywriter-agent {k}:")))
                        .map(|l| l.to_string())
                        .collect();
                    failure = Some(format!(
                        "skywriter-agent --sat {k} ended during the run ({how}){}",
                        if lines.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", lines.join("; "))
                        }
                    ));
                }
            }
            Event::Relay(st) => {
                relay_done = true;
                if !world_done {
                    let how = match st {
                        Ok(st) => describe(&st),
                        Err(e) => format!("cannot wait: {e}"),
                    };
                    failure = Some(format!(
                        "skywriter-relay bridge ended during the run ({how}); last lines of relay.log:\n{}",
                        tail(&dir.join("relay.log"), 8)
                    ));
                }
            }
            Event::Signal(name) => failure = Some(format!("interrupted by {name}")),
        }
    }
    // The relay: told to end, its last line (`stats`) read, then reaped below.
    if !relay_done {
        tell(&mut relay_stdin, "end").await;
        if let Some(lines) = relay_lines.as_mut() {
            let until = tokio::time::Instant::now() + GRACE;
            while let Ok(Ok(Some(l))) = tokio::time::timeout_at(until, lines.next_line()).await {
                if let Some(j) = l.strip_prefix("stats ") {
                    relay_stats = serde_json::from_str(j).ok();
                }
            }
        }
    }
    for (_, pend) in pending.drain() {
        if let Pending::Manual { reply, .. } = pend {
            let _ = reply.send("err the run is ending".into());
        }
    }

    if let Some((d, t, h)) = last_progress {
        // Ends the progress line of a run that ended early (every satellite left).
        p.finish(d, t, &h);
    }
    // End every child that is still running: SIGTERM, then SIGKILL; reap all.
    if !world_done {
        signal(world_pid, libc::SIGTERM);
    }
    for (k, pid) in ag.pids.iter().enumerate() {
        if ag.stopped[k] {
            // A stopped agent would not see the SIGTERM before the SIGKILL.
            signal(*pid, libc::SIGCONT);
        }
        signal(*pid, libc::SIGTERM);
    }
    drop(world_stdin);
    drop(relay_stdin);
    signal(ag.relay, libc::SIGTERM);
    let kill_at = tokio::time::Instant::now() + GRACE;
    let mut killed = false;
    loop {
        let j = tokio::select! {
            j = set.join_next() => j,
            _ = tokio::time::sleep_until(kill_at), if !killed => {
                killed = true;
                if !world_done {
                    signal(world_pid, libc::SIGKILL);
                }
                for pid in &ag.pids {
                    signal(*pid, libc::SIGKILL);
                }
                signal(ag.relay, libc::SIGKILL);
                continue;
            }
        };
        match j {
            Some(Ok(Event::World(_))) => world_done = true,
            Some(Ok(Event::Relay(_))) => {}
            Some(Ok(Event::Agent(k, g, _))) => {
                if g == ag.gen[k] {
                    ag.pids[k] = None;
                }
            }
            Some(_) => {}
            None => break,
        }
    }
    if let Some((path, _)) = &control {
        let _ = fs::remove_file(path);
    }
    ag.control = None;
    ag.write_pids(false);
    let removed = remove_run_files(run_id.as_str());
    let wall = t0.elapsed().as_secs_f64();
    if let Some(f) = failure {
        return Err(f);
    }
    if !world_ok {
        return Err("skywriter-world did not finish".into());
    }
    let sp = dir.join("summary.json");
    let text = fs::read_to_string(&sp).map_err(|e| format!("{}: {e}", sp.display()))?;
    let mut summary: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", sp.display()))?;
    if let Value::Object(o) = &mut summary {
        if let Some(w) = o.get("wall_s").cloned() {
            o.insert("world_wall_s".into(), w);
        }
        o.insert("wall_s".into(), serde_json::json!(wall));
        o.insert("spawn_s".into(), serde_json::json!(spawned_s));
        if !manual.is_empty() {
            if let Some(Value::Array(f)) = o.get_mut("faults") {
                f.extend(manual);
            }
        }
        if let Some(r) = ready_s {
            o.insert("world_ready_s".into(), serde_json::json!(r));
        }
        if let Some(pl) = &placement {
            // Where each satellite ran and what crossed each host's link.
            let mut hosts = serde_json::json!({
                "hosts": pl.hosts.iter().map(|h| serde_json::json!({
                    "name": h.name, "connect": h.connect, "satellites": [h.first, h.last],
                })).collect::<Vec<_>>(),
            });
            if let (Some(Value::Object(st)), Value::Object(ho)) = (relay_stats.take(), &mut hosts) {
                ho.insert(
                    "links".into(),
                    st.get("hosts").cloned().unwrap_or(Value::Null),
                );
                // The bridge's own peak memory and CPU time.
                ho.insert(
                    "bridge".into(),
                    st.get("bridge").cloned().unwrap_or(Value::Null),
                );
            }
            o.insert("hosts".into(), hosts);
        }
    }
    let pretty = serde_json::to_string_pretty(&summary).map_err(|e| e.to_string())?;
    crate::rundir::write_file(&sp, pretty + "\n")?;
    let _ = removed;
    Ok(ProcResult { summary, run_id })
}
