//! `skywriter bench latency`: what the processes mode's messaging costs, and
//! what it would cost at the least, on this machine, in one run.
//!
//! * **protocol**: `skywriter-world --noop` and N × `skywriter-agent --noop`
//!   ([`world::noop`], [`agent::noop`]): the real services, quality of service, start-up
//!   gate and lockstep loop (world blocks on its commands listener, agents in a
//!   WaitSet) with the physics and the controller replaced by nothing;
//! * **iox-event**: iceoryx2's bare publish-subscribe ping-pong between this process
//!   and a `skywriter bench-peer iox` child, both blocking on an event listener;
//! * **iox-poll**: the same, both busy-polling their subscriber (no events);
//! * **uds**: a Unix-domain stream socket ping-pong (std only) with `bench-peer uds`;
//! * **iox-fanout**: for every protocol run with N > 1, iceoryx2's bare fan-out at the
//!   same N and payload: one publisher (this process) → N `bench-peer iox-fan`
//!   subscriber processes → N replies, every side blocking on an event listener — the
//!   least that N agents in lockstep can cost.
//!
//! * **futex**: for every N of the protocol runs, one waker (this process) and N
//!   `bench-peer futex` waiter processes on one shared-memory futex word — the run's
//!   wake-up segment ([`msgs::wake`]) with no data and no iceoryx2: one `FUTEX_WAKE`
//!   for all, the last waiter to count itself wakes the waker. The physical limit of
//!   the lockstep's wake-ups; the protocol is given as a ratio to it.
//!
//! The protocol runs once per `--wait` strategy (`block`, `spin`, `auto`: the
//! scenario's `sim.wait`, [`msgs::wait`]).
//!
//! Every message carries CLOCK_MONOTONIC stamps (send, peer receive, peer reply), so
//! every series has world→agent (ping one way), agent→world (reply one way) and the
//! round trip, in the same [`Latency`] histograms the processes mode records. The
//! ping carries the payload, the reply the size of a [`CommandMsg`], as in the
//! protocol. The first `warmup` steps are not recorded.

use crate::processes::{find_exe, pid_alive, remove_run_files, sweep_stale};
use iceoryx2::prelude::*;
use msgs::ipc::{self, CommandMsg, RunId};
use msgs::wait::WaitMode;
use plotters::prelude::*;
use serde_json::{json, Value};
use std::fs;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use world::server::Latency;

/// Set by SIGINT/SIGTERM: the measurement stops, its children are ended and its files
/// removed (the drop guards), and the command fails.
static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, std::sync::atomic::Ordering::SeqCst);
}

fn install_signal_handlers() {
    // SAFETY: the handler only stores into an atomic (async-signal-safe).
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut sa.sa_mask);
        for sig in [libc::SIGINT, libc::SIGTERM] {
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

fn stopped() -> Result<(), String> {
    if STOP.load(std::sync::atomic::Ordering::SeqCst) {
        Err("interrupted by a signal".into())
    } else {
        Ok(())
    }
}

/// Bytes of one [`msgs::ipc::RelState`] (one estimates entry).
pub const ENTRY: usize = std::mem::size_of::<ipc::RelState>();

/// A payload size: bytes, or relative to N.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Payload {
    /// Exactly this many bytes (rounded up to whole entries).
    Bytes(usize),
    /// One satellite's estimates row: 56·N bytes.
    Row,
    /// The real estimates sample of the whole swarm: 56·N² bytes.
    Full,
}

impl Payload {
    /// Parses `row`, `full` or a number of bytes.
    pub fn parse(s: &str) -> Result<Payload, String> {
        match s.trim() {
            "row" => Ok(Payload::Row),
            "full" => Ok(Payload::Full),
            t => t
                .parse()
                .map(Payload::Bytes)
                .map_err(|_| format!("--payload {s:?}: expected BYTES, row or full")),
        }
    }

    /// Bytes for N agents (whole entries, at least one).
    pub fn bytes(self, n: usize) -> usize {
        let b = match self {
            Payload::Bytes(b) => b,
            Payload::Row => ENTRY * n,
            Payload::Full => ENTRY * n * n,
        };
        world::noop::entries(b) * ENTRY
    }

    fn label(self) -> String {
        match self {
            Payload::Bytes(b) => format!("{b} B"),
            Payload::Row => "row (56·N B)".into(),
            Payload::Full => "full (56·N² B)".into(),
        }
    }
}

/// Options of `skywriter bench latency`.
#[derive(Clone, Debug)]
pub struct LatencyArgs {
    pub agents: Vec<usize>,
    pub payloads: Vec<Payload>,
    pub steps: u64,
    pub warmup: u64,
    pub out: PathBuf,
    /// Skip the bare baselines.
    pub no_baselines: bool,
    /// Wait strategies of the protocol runs (`sim.wait`).
    pub waits: Vec<WaitMode>,
    /// Spin time, µs (`sim.spin_us`).
    pub spin_us: f64,
}

/// One measured series.
struct Series {
    name: String,
    kind: &'static str,
    /// The protocol's wait strategy ("block" for the event-driven baselines, "poll"
    /// for the busy-polling one, "-" for the socket).
    wait: &'static str,
    agents: usize,
    payload: usize,
    payload_spec: String,
    lat: Value,
    csv: String,
    extra: Value,
}

/// Child processes of one measurement: SIGTERM, then SIGKILL, reaped on drop; and the
/// run's iceoryx2 files removed.
struct Children {
    kids: Vec<(String, Child)>,
    run: Option<String>,
}

impl Children {
    fn new(run: Option<&RunId>) -> Self {
        Children {
            kids: Vec::new(),
            run: run.map(|r| r.as_str().to_string()),
        }
    }

    fn spawn(&mut self, what: &str, cmd: &mut Command) -> Result<u32, String> {
        let parent = std::process::id() as libc::pid_t;
        // SAFETY: only async-signal-safe calls between fork and exec.
        unsafe {
            cmd.pre_exec(move || {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
                if libc::getppid() != parent {
                    libc::_exit(1);
                }
                Ok(())
            });
        }
        let c = cmd
            .stdin(Stdio::null())
            .spawn()
            .map_err(|e| format!("cannot start {what}: {e}"))?;
        let pid = c.id();
        self.kids.push((what.to_string(), c));
        Ok(pid)
    }

    /// Fails when a child has ended badly.
    fn check(&mut self) -> Result<(), String> {
        for (what, c) in &mut self.kids {
            if let Ok(Some(st)) = c.try_wait() {
                if !st.success() {
                    return Err(format!("{what} ended early ({st})"));
                }
            }
        }
        Ok(())
    }

    /// Waits for every child to end by itself within `grace`; true when all did.
    fn wait_all(&mut self, grace: Duration) -> bool {
        let t = Instant::now() + grace;
        loop {
            let all = self
                .kids
                .iter_mut()
                .all(|(_, c)| matches!(c.try_wait(), Ok(Some(_))));
            if all {
                return true;
            }
            if Instant::now() >= t {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn end(&mut self) {
        let sig = |c: &Child, s: libc::c_int| {
            // SAFETY: kill(2) on our own child that has not been reaped.
            unsafe { libc::kill(c.id() as libc::pid_t, s) };
        };
        let running = |c: &mut Child| matches!(c.try_wait(), Ok(None));
        for (_, c) in &mut self.kids {
            if running(c) {
                sig(c, libc::SIGTERM);
            }
        }
        if !self.wait_all(crate::processes::GRACE) {
            for (_, c) in &mut self.kids {
                if running(c) {
                    sig(c, libc::SIGKILL);
                }
            }
        }
        for (_, c) in &mut self.kids {
            let _ = c.wait();
        }
        self.kids.clear();
        if let Some(r) = self.run.take() {
            remove_run_files(&r);
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.end();
    }
}

fn exe_skywriter() -> Result<PathBuf, String> {
    std::env::current_exe()
        .ok()
        .filter(|p| p.file_name().is_some_and(|n| n == "skywriter"))
        .map(Ok)
        .unwrap_or_else(|| find_exe("skywriter"))
}

fn read_json(p: &Path) -> Result<Value, String> {
    let t = fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&t).map_err(|e| format!("{}: {e}", p.display()))
}

/// The protocol with N no-op agents.
fn protocol(
    n: usize,
    spec: Payload,
    wait: WaitMode,
    a: &LatencyArgs,
    dir: &Path,
) -> Result<Series, String> {
    let bytes = spec.bytes(n);
    let run = RunId::fresh();
    fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let world_exe = find_exe("skywriter-world")?;
    let agent_exe = find_exe("skywriter-agent")?;
    let log = |name: &str| {
        fs::File::create(dir.join(name)).map_err(|e| format!("{}: {e}", dir.display()))
    };
    let wl = log("world.log")?;
    let al = log("agents.log")?;
    let mut kids = Children::new(Some(&run));
    let wpid = kids.spawn(
        "skywriter-world --noop",
        Command::new(&world_exe)
            .args(["--noop", "--run-id", run.as_str(), "--out"])
            .arg(dir)
            .args(["--agents", &n.to_string()])
            .args(["--steps", &a.steps.to_string()])
            .args(["--warmup", &a.warmup.to_string()])
            .args(["--payload", &bytes.to_string()])
            .args(["--startup-timeout-s", &(30.0 + n as f64 / 5.0).to_string()])
            .args(["--wait", wait.as_str(), "--spin-us", &a.spin_us.to_string()])
            .stdout(Stdio::null())
            .stderr(wl),
    )?;
    for k in 0..n {
        let err = al.try_clone().map_err(|e| format!("agents.log: {e}"))?;
        kids.spawn(
            &format!("skywriter-agent --noop --sat {k}"),
            Command::new(&agent_exe)
                .args(["--noop", "--run-id", run.as_str()])
                .args(["--sat", &k.to_string(), "--agents", &n.to_string()])
                .args(["--world-pid", &wpid.to_string()])
                .args(["--wait", wait.as_str(), "--spin-us", &a.spin_us.to_string()])
                .stdout(Stdio::null())
                .stderr(err),
        )?;
    }
    let t0 = Instant::now();
    // Generous: start-up plus 10 ms per agent-step.
    let limit = Duration::from_secs_f64(
        60.0 + n as f64 / 2.0 + 0.01 * n as f64 * (a.steps + a.warmup) as f64,
    );
    loop {
        stopped()?;
        kids.check().map_err(|e| {
            let t = fs::read_to_string(dir.join("world.log")).unwrap_or_default();
            format!("N = {n}: {e}\n{t}")
        })?;
        if !pid_alive(wpid) {
            break;
        }
        if t0.elapsed() > limit {
            return Err(format!(
                "N = {n}: the world did not finish within {limit:?}"
            ));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let wall = t0.elapsed().as_secs_f64();
    kids.wait_all(crate::processes::GRACE);
    kids.check()?;
    kids.end();
    let lat = read_json(&dir.join("latency.json"))?;
    let csv = fs::read_to_string(dir.join("latency.csv")).unwrap_or_default();
    let extra = json!({
        "wall_s": wall, "run": lat.get("run").cloned(), "notify": lat.get("notify").cloned(),
    });
    Ok(Series {
        name: format!("protocol N={n} {bytes} B {}", wait.as_str()),
        kind: "protocol",
        wait: wait.as_str(),
        agents: n,
        payload: bytes,
        payload_spec: spec.label(),
        lat,
        csv,
        extra,
    })
}

// ---------------------------------------------------------------------------
// iceoryx2 bare ping-pong

/// Time stamps of a bare ping-pong message (user header / socket message head).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("skyw::BenchStamp")]
pub struct Stamp {
    /// Sequence number; [`END`] ends the peer.
    pub seq: u64,
    pub t_send_ns: u64,
    pub t_recv_ns: u64,
    pub t_reply_ns: u64,
    /// The replying peer (fan-out).
    pub from: u64,
}

/// The end marker.
pub const END: u64 = u64::MAX;
/// A fan-out peer's hello (all its ports exist).
pub const HELLO: u64 = u64::MAX - 1;
/// Bytes of a reply (as an agent's command).
pub const REPLY: usize = std::mem::size_of::<CommandMsg>();

type BytesPub = iceoryx2::port::publisher::Publisher<ipc::Ipc, [u8], Stamp>;
type BytesSub = iceoryx2::port::subscriber::Subscriber<ipc::Ipc, [u8], Stamp>;

struct IoxPorts {
    _node: Node<ipc::Ipc>,
    publ: BytesPub,
    sub: BytesSub,
    notifier: ipc::IpcNotifier,
    listener: ipc::IpcListener,
}

/// Ports of one side: publishes on `tx`, subscribes to `rx`.
fn iox_ports(run: &RunId, me: &str, tx: &str, rx: &str, len: usize) -> Result<IoxPorts, String> {
    iox_ports_n(run, me, tx, rx, len, 1)
}

/// [`iox_ports`] for services shared by `n` peers (fan-out): room for n + 1
/// publishers/subscribers/listeners/notifiers; the publisher's preallocation capped
/// as the estimates publisher's ([`ipc::ESTIMATE_SEGMENT_BYTES`]).
fn iox_ports_n(
    run: &RunId,
    me: &str,
    tx: &str,
    rx: &str,
    len: usize,
    n: usize,
) -> Result<IoxPorts, String> {
    let cap = n + 1;
    let cfg = ipc::config(run, cap)?;
    // As ipc::node, but leaving SIGINT/SIGTERM to this module's handler.
    let nn = NodeName::new(me).map_err(|e| format!("node name {me:?}: {e:?}"))?;
    let node = NodeBuilder::new()
        .name(&nn)
        .config(&cfg)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Ipc>()
        .map_err(|e| format!("iceoryx2 node {me:?}: {e:?}"))?;
    let ps = |what: &str| {
        let name = run.service(what)?;
        node.service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<Stamp>()
            .max_publishers(cap)
            .max_subscribers(cap)
            .max_nodes(cap + 2)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| format!("service {what}: {e:?}"))
    };
    let ev = |what: &str| {
        let name = run.service(what)?;
        node.service_builder(&name)
            .event()
            .max_listeners(cap)
            .max_notifiers(cap)
            .max_nodes(cap + 2)
            .event_id_max_value(ipc::EV_MAX)
            .open_or_create()
            .map_err(|e| format!("event service {what}: {e:?}"))
    };
    let txs = ps(tx)?;
    let rxs = ps(rx)?;
    let txe = ev(tx)?;
    let rxe = ev(rx)?;
    let listener = ipc::listener(&rxe, me)?;
    let sub = rxs
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .map_err(|e| format!("subscriber: {e:?}"))?;
    let publ = txs
        .publisher_builder()
        .initial_max_slice_len(len.max(1))
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(1)
        .override_sample_preallocation(move |worst| {
            worst.min((ipc::ESTIMATE_SEGMENT_BYTES / len.max(1)).max(8))
        })
        .create()
        .map_err(|e| format!("publisher: {e:?}"))?;
    let notifier = ipc::notifier(&txe, me)?;
    Ok(IoxPorts {
        _node: node,
        publ,
        sub,
        notifier,
        listener,
    })
}

impl IoxPorts {
    /// Sends a `len`-byte message with header `h` (send time stamped when 0, reply
    /// time when `u64::MAX`) and notifies when `notify`; returns how long the
    /// `notify()` took, ns (0 without).
    fn send(&self, len: usize, h: Stamp, notify: bool) -> Result<u64, String> {
        let s = self
            .publ
            .loan_slice_uninit(len.max(1))
            .map_err(|e| format!("loan: {e:?}"))?;
        let mut s = s.write_from_fn(|_| 0u8);
        let mut h = h;
        if h.seq != END && h.t_send_ns == 0 {
            h.t_send_ns = ipc::monotonic_ns();
        }
        if h.t_reply_ns == u64::MAX {
            h.t_reply_ns = ipc::monotonic_ns();
        }
        *s.user_header_mut() = h;
        s.send().map_err(|e| format!("send: {e:?}"))?;
        if notify {
            let t = ipc::monotonic_ns();
            self.notifier
                .notify()
                .map_err(|e| format!("notify: {e:?}"))?;
            return Ok(ipc::monotonic_ns().saturating_sub(t).max(1));
        }
        Ok(0)
    }

    /// The next message (its header and the receive time); blocks on the listener
    /// (`event`) or spins; None after `timeout` (start-up only).
    fn recv(&self, event: bool, timeout: Option<Duration>) -> Result<Option<(Stamp, u64)>, String> {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.sub.receive().map_err(|e| format!("receive: {e:?}"))? {
                let t = ipc::monotonic_ns();
                std::hint::black_box(s.payload().first());
                return Ok(Some((*s.user_header(), t)));
            }
            match timeout {
                Some(d) if t0.elapsed() >= d => return Ok(None),
                Some(_) => {
                    let _ = self.listener.timed_wait(|_| {}, Duration::from_millis(20));
                }
                None if event => {
                    self.listener
                        .blocking_wait(|_| {})
                        .map_err(|e| format!("wait: {e:?}"))?;
                }
                None => std::hint::spin_loop(),
            }
        }
    }
}

/// `skywriter bench-peer iox`: the pong side (subscribes to `ping`, answers on `pong`).
pub fn peer_iox(run_id: &str, payload: usize, event: bool) -> Result<(), String> {
    ipc::quiet_logs();
    let run = RunId::new(run_id)?;
    let p = iox_ports(&run, "pong", "pong", "ping", REPLY)?;
    let _ = payload;
    // Hello: the ping side's subscriber exists before this process is started.
    p.send(REPLY, Stamp::default(), true)?;
    loop {
        let Some((h, t_recv)) = p.recv(event, None)? else {
            continue;
        };
        if h.seq == END {
            return Ok(());
        }
        p.send(
            REPLY,
            Stamp {
                seq: h.seq,
                t_send_ns: h.t_send_ns,
                t_recv_ns: t_recv,
                t_reply_ns: u64::MAX,
                from: 0,
            },
            event,
        )?;
    }
}

fn record_stamp(lat: &mut Latency, h: &Stamp, recv: u64) {
    let m = CommandMsg {
        t_world_send_ns: h.t_send_ns,
        t_agent_recv_ns: h.t_recv_ns,
        t_agent_send_ns: h.t_reply_ns,
        ..Default::default()
    };
    lat.record(&m, recv);
}

fn finish(lat: &Latency, name: String, kind: &'static str, bytes: usize, extra: Value) -> Series {
    Series {
        name,
        kind,
        wait: "-",
        agents: 1,
        payload: bytes,
        payload_spec: format!("{bytes} B"),
        lat: lat.to_json(),
        csv: lat.to_csv(),
        extra,
    }
}

/// iceoryx2's bare pub/sub ping-pong with a child process.
fn bare_iox(bytes: usize, event: bool, a: &LatencyArgs) -> Result<Series, String> {
    let run = RunId::fresh();
    let p = iox_ports(&run, "ping", "ping", "pong", bytes)?;
    let mut kids = Children::new(Some(&run));
    let exe = exe_skywriter()?;
    kids.spawn(
        "skywriter bench-peer iox",
        Command::new(exe)
            .args(["bench-peer", "iox", "--run-id", run.as_str()])
            .args(["--payload", &bytes.to_string()])
            .args(if event { vec![] } else { vec!["--poll"] })
            .stdout(Stdio::null()),
    )?;
    let t0 = Instant::now();
    while p.recv(true, Some(Duration::from_millis(100)))?.is_none() {
        kids.check()?;
        if t0.elapsed() > Duration::from_secs(20) {
            return Err("bench-peer iox did not start within 20 s".into());
        }
    }
    let mut lat = Latency::new();
    let mut notify = Latency::new().round_trip;
    let t_loop = Instant::now();
    for seq in 0..a.warmup + a.steps {
        stopped()?;
        let ns = p.send(
            bytes,
            Stamp {
                seq,
                ..Default::default()
            },
            event,
        )?;
        if ns > 0 && seq >= a.warmup {
            notify.saturating_record(ns);
        }
        loop {
            let (h, t) = p.recv(event, None)?.expect("blocking receive");
            if h.seq == seq {
                if seq >= a.warmup {
                    record_stamp(&mut lat, &h, t);
                }
                break;
            }
        }
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    p.send(
        bytes,
        Stamp {
            seq: END,
            ..Default::default()
        },
        true,
    )?;
    kids.wait_all(Duration::from_secs(2));
    kids.end();
    drop(p);
    remove_run_files(run.as_str());
    let kind = if event { "iox-event" } else { "iox-poll" };
    let mut s = finish(
        &lat,
        format!("{kind} {bytes} B"),
        kind,
        bytes,
        json!({"loop_s": loop_s, "notify": Latency::percentiles_us(&notify)}),
    );
    s.wait = if event { "block" } else { "poll" };
    Ok(s)
}

/// `skywriter bench-peer iox-fan`: fan-out pong `index` of `n`: subscribes to
/// `fan-ping`, answers every ping on `fan-pong` (one publisher per peer), blocking
/// on its listener in between, until the end marker.
pub fn peer_iox_fan(run_id: &str, index: usize, n: usize) -> Result<(), String> {
    ipc::quiet_logs();
    let run = RunId::new(run_id)?;
    let me = ipc::agent_name(index);
    let p = iox_ports_n(&run, &me, "fan-pong", "fan-ping", REPLY, n)?;
    let hello = Stamp {
        seq: HELLO,
        from: index as u64,
        t_send_ns: 1,
        ..Default::default()
    };
    p.send(REPLY, hello, true)?;
    loop {
        let Some((h, t_recv)) = p.recv(true, None)? else {
            continue;
        };
        if h.seq == END {
            return Ok(());
        }
        if h.seq == HELLO {
            // The ping side asks again (it has not heard every hello yet).
            p.send(REPLY, hello, true)?;
            continue;
        }
        p.send(
            REPLY,
            Stamp {
                seq: h.seq,
                t_send_ns: h.t_send_ns,
                t_recv_ns: t_recv,
                t_reply_ns: u64::MAX,
                from: index as u64,
            },
            true,
        )?;
    }
}

/// iceoryx2's bare fan-out to `n` peer processes and back (event-driven).
fn bare_fanout(n: usize, bytes: usize, a: &LatencyArgs) -> Result<Series, String> {
    let run = RunId::fresh();
    let p = iox_ports_n(&run, "ping", "fan-ping", "fan-pong", bytes, n)?;
    let mut kids = Children::new(Some(&run));
    let exe = exe_skywriter()?;
    for k in 0..n {
        kids.spawn(
            &format!("skywriter bench-peer iox-fan --index {k}"),
            Command::new(&exe)
                .args(["bench-peer", "iox-fan", "--run-id", run.as_str()])
                .args(["--index", &k.to_string(), "--agents", &n.to_string()])
                .stdout(Stdio::null()),
        )?;
    }
    // Start-up: every peer's hello. Peers that said hello before this side's
    // publisher saw their subscriber are asked again (a HELLO ping) until all answer.
    let mut seen = vec![false; n];
    let mut count = 0usize;
    let t0 = Instant::now();
    let limit = Duration::from_secs_f64(30.0 + n as f64 / 5.0);
    while count < n {
        stopped()?;
        kids.check()?;
        if t0.elapsed() > limit {
            return Err(format!(
                "bench-peer iox-fan: {count} of {n} peers started within {limit:?}"
            ));
        }
        while let Some(smp) = p.sub.receive().map_err(|e| format!("receive: {e:?}"))? {
            let h = *smp.user_header();
            let k = h.from as usize;
            if h.seq == HELLO && k < n && !seen[k] {
                seen[k] = true;
                count += 1;
            }
        }
        if count < n {
            let _ = p.listener.timed_wait(|_| {}, Duration::from_millis(50));
            p.send(
                bytes,
                Stamp {
                    seq: HELLO,
                    t_send_ns: 1,
                    ..Default::default()
                },
                true,
            )?;
        }
    }
    let mut lat = Latency::new();
    let mut notify = Latency::new().round_trip;
    let mut gather = Latency::new().round_trip;
    let mut missed = 0u64;
    let t_loop = Instant::now();
    for seq in 0..a.warmup + a.steps {
        stopped()?;
        let record = seq >= a.warmup;
        let t_send = ipc::monotonic_ns();
        let ns = p.send(
            bytes,
            Stamp {
                seq,
                t_send_ns: t_send,
                ..Default::default()
            },
            true,
        )?;
        if record {
            notify.saturating_record(ns);
        }
        seen.iter_mut().for_each(|x| *x = false);
        let mut got = 0usize;
        let t_deadline = Instant::now() + Duration::from_secs(10);
        while got < n {
            while let Some(smp) = p.sub.receive().map_err(|e| format!("receive: {e:?}"))? {
                let h = *smp.user_header();
                drop(smp);
                let t = ipc::monotonic_ns();
                let k = h.from as usize;
                if h.seq == seq && k < n && !seen[k] {
                    seen[k] = true;
                    got += 1;
                    if record {
                        record_stamp(&mut lat, &h, t);
                    }
                }
            }
            if got >= n {
                if record {
                    gather.saturating_record(ipc::monotonic_ns().saturating_sub(t_send));
                }
                break;
            }
            let now = Instant::now();
            if now >= t_deadline {
                missed += (n - got) as u64;
                break;
            }
            let _ = p.listener.timed_wait(|_| {}, t_deadline - now);
        }
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    p.send(
        bytes,
        Stamp {
            seq: END,
            ..Default::default()
        },
        true,
    )?;
    kids.wait_all(Duration::from_secs(2));
    kids.end();
    drop(p);
    remove_run_files(run.as_str());
    let total = a.warmup + a.steps;
    let mut s = finish(
        &lat,
        format!("iox-fanout N={n} {bytes} B"),
        "iox-fanout",
        bytes,
        json!({
            "loop_s": loop_s, "steps_per_s": total as f64 / loop_s.max(1e-9),
            "missed_replies": missed,
            "notify": Latency::percentiles_us(&notify),
            "step_gather": Latency::percentiles_us(&gather),
        }),
    );
    s.agents = n;
    s.wait = "block";
    Ok(s)
}

// ---------------------------------------------------------------------------
// The futex baseline: the physical limit of the wake-up path

/// `skywriter bench-peer futex`: waiter `index` of a futex baseline: sleeps on the
/// run's step word ([`msgs::wake`]), and answers every step by counting itself in the
/// arrivals word (the last one wakes the waker), until step `steps` + 1 (the end) or
/// its parent is gone. No data, no iceoryx2: only the wake-ups.
pub fn peer_futex(run_id: &str, index: usize, steps: u64) -> Result<(), String> {
    let run = RunId::new(run_id)?;
    let w = msgs::wake::Wake::open(&run)?;
    let parent = unsafe { libc::getppid() } as u32;
    let mut seen = w.step_seq();
    let _ = index;
    // Hello: counted like an answer.
    w.command_sent();
    let mut count = 0u64;
    loop {
        let r = w.wait_step(seen, ipc::AGENT_IDLE_CHECK);
        let now = w.step_seq();
        if now != seen {
            seen = now;
            count += 1;
            if count > steps {
                return Ok(());
            }
            w.command_sent();
        } else if r == msgs::wake::Woke::TimedOut && !pid_alive(parent) {
            return Ok(());
        }
    }
}

/// One waker (this process) and `n` waiter processes on one shared-memory futex word:
/// per step one increment + one `FUTEX_WAKE` for all, each waiter counts itself in
/// the arrivals word, the last one wakes the waker (`FUTEX_WAKE(1)`). The round trip
/// is the waker's send → the last arrival seen, once per step: the least the
/// lockstep's wake-ups can cost at N on this machine.
fn futex_baseline(n: usize, a: &LatencyArgs) -> Result<Series, String> {
    use msgs::wake::{reached, Wake};
    let run = RunId::fresh();
    let w = Wake::open(&run)?;
    let mut kids = Children::new(Some(&run));
    let exe = exe_skywriter()?;
    let total = a.warmup + a.steps;
    let a0 = w.arrivals();
    w.expect(a0, n as u32);
    for k in 0..n {
        kids.spawn(
            &format!("skywriter bench-peer futex --index {k}"),
            Command::new(&exe)
                .args(["bench-peer", "futex", "--run-id", run.as_str()])
                .args(["--index", &k.to_string(), "--steps", &total.to_string()])
                .stdout(Stdio::null()),
        )?;
    }
    // Start-up: every waiter's hello.
    let t0 = Instant::now();
    let limit = Duration::from_secs_f64(30.0 + n as f64 / 5.0);
    loop {
        stopped()?;
        kids.check()?;
        let cur = w.arrivals();
        if reached(cur, a0.wrapping_add(n as u32)) {
            break;
        }
        if t0.elapsed() > limit {
            return Err(format!(
                "bench-peer futex: {} of {n} waiters started within {limit:?}",
                cur.wrapping_sub(a0)
            ));
        }
        w.wait_arrivals(cur, Duration::from_millis(50));
    }
    let mut lat = Latency::new();
    let mut wake = Latency::new().round_trip;
    let mut missed = 0u64;
    let t_loop = Instant::now();
    for step in 0..total {
        stopped()?;
        let record = step >= a.warmup;
        let base = w.arrivals();
        w.expect(base, n as u32);
        let t_send = ipc::monotonic_ns();
        w.publish_step();
        let t_woke = ipc::monotonic_ns();
        let t_deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let cur = w.arrivals();
            if reached(cur, base.wrapping_add(n as u32)) {
                if record {
                    lat.round_trip
                        .saturating_record(ipc::monotonic_ns().saturating_sub(t_send));
                    wake.saturating_record(t_woke.saturating_sub(t_send));
                }
                break;
            }
            let now = Instant::now();
            if now >= t_deadline {
                missed += 1;
                break;
            }
            w.wait_arrivals(cur, t_deadline - now);
        }
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    // The end: one more step, not answered.
    w.publish_step();
    kids.wait_all(Duration::from_secs(2));
    kids.end();
    drop(w);
    remove_run_files(run.as_str());
    let mut s = finish(
        &lat,
        format!("futex N={n}"),
        "futex",
        0,
        json!({
            "loop_s": loop_s, "steps_per_s": total as f64 / loop_s.max(1e-9),
            "missed_steps": missed,
            "futex_wake": Latency::percentiles_us(&wake),
        }),
    );
    s.agents = n;
    s.wait = "block";
    Ok(s)
}

// ---------------------------------------------------------------------------
// Unix-domain socket ping-pong

fn put(buf: &mut [u8], h: &Stamp) {
    for (i, v) in [h.seq, h.t_send_ns, h.t_recv_ns, h.t_reply_ns]
        .into_iter()
        .enumerate()
    {
        buf[8 * i..8 * i + 8].copy_from_slice(&v.to_ne_bytes());
    }
}

fn get(buf: &[u8]) -> Stamp {
    let w = |i: usize| u64::from_ne_bytes(buf[8 * i..8 * i + 8].try_into().unwrap_or([0; 8]));
    Stamp {
        seq: w(0),
        t_send_ns: w(1),
        t_recv_ns: w(2),
        t_reply_ns: w(3),
        from: 0,
    }
}

/// `skywriter bench-peer uds`: connects to `path`, answers every `payload`-byte
/// message with a [`REPLY`]-byte one until the socket closes.
pub fn peer_uds(path: &Path, payload: usize) -> Result<(), String> {
    let mut s = UnixStream::connect(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut buf = vec![0u8; payload.max(32)];
    let mut out = vec![0u8; REPLY.max(32)];
    loop {
        if s.read_exact(&mut buf).is_err() {
            return Ok(());
        }
        let t_recv = ipc::monotonic_ns();
        let mut h = get(&buf);
        h.t_recv_ns = t_recv;
        h.t_reply_ns = ipc::monotonic_ns();
        put(&mut out, &h);
        s.write_all(&out).map_err(|e| format!("write: {e}"))?;
    }
}

fn bare_uds(bytes: usize, a: &LatencyArgs) -> Result<Series, String> {
    let path = std::env::temp_dir().join(format!("skyw-{}-uds-{bytes}.sock", std::process::id()));
    let _ = fs::remove_file(&path);
    let l = UnixListener::bind(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let cleanup = |r: Result<Series, String>| {
        let _ = fs::remove_file(&path);
        r
    };
    let mut kids = Children::new(None);
    let exe = exe_skywriter()?;
    let r = (|| {
        kids.spawn(
            "skywriter bench-peer uds",
            Command::new(exe)
                .args(["bench-peer", "uds", "--path"])
                .arg(&path)
                .args(["--payload", &bytes.max(32).to_string()])
                .stdout(Stdio::null()),
        )?;
        l.set_nonblocking(true).map_err(|e| e.to_string())?;
        let t0 = Instant::now();
        let mut s = loop {
            match l.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    kids.check()?;
                    if t0.elapsed() > Duration::from_secs(20) {
                        return Err("bench-peer uds did not connect within 20 s".into());
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
                Err(e) => return Err(format!("accept: {e}")),
            }
        };
        s.set_nonblocking(false).map_err(|e| e.to_string())?;
        let mut buf = vec![0u8; bytes.max(32)];
        let mut back = vec![0u8; REPLY.max(32)];
        let mut lat = Latency::new();
        let t_loop = Instant::now();
        for seq in 0..a.warmup + a.steps {
            stopped()?;
            put(
                &mut buf,
                &Stamp {
                    seq,
                    t_send_ns: ipc::monotonic_ns(),
                    ..Default::default()
                },
            );
            s.write_all(&buf).map_err(|e| format!("write: {e}"))?;
            s.read_exact(&mut back).map_err(|e| format!("read: {e}"))?;
            let t = ipc::monotonic_ns();
            if seq >= a.warmup {
                record_stamp(&mut lat, &get(&back), t);
            }
        }
        let loop_s = t_loop.elapsed().as_secs_f64();
        drop(s);
        kids.wait_all(Duration::from_secs(2));
        Ok(finish(
            &lat,
            format!("uds {bytes} B"),
            "uds",
            bytes,
            json!({"loop_s": loop_s}),
        ))
    })();
    kids.end();
    cleanup(r)
}

// ---------------------------------------------------------------------------
// The whole benchmark

fn pct(s: &Series, hist: &str, q: &str) -> Option<f64> {
    s.lat.get(hist)?.get(q)?.as_f64()
}

fn fmt_us(v: Option<f64>) -> String {
    match v {
        Some(v) if v >= 10_000.0 => format!("{:.1}ms", v / 1000.0),
        Some(v) if v >= 100.0 => format!("{v:.0}"),
        Some(v) => format!("{v:.1}"),
        None => "-".into(),
    }
}

fn row(s: &Series) -> String {
    let q = |h: &str| {
        ["p50", "p90", "p99", "p999", "max"]
            .iter()
            .map(|q| fmt_us(pct(s, h, q)))
            .collect::<Vec<_>>()
            .join("/")
    };
    format!(
        "{:<28} w→a {:<34} a→w {:<34} rtt {}",
        s.name,
        q("world_to_agent"),
        q("agent_to_world"),
        q("round_trip")
    )
}

/// /proc/loadavg (the machine is shared: the load goes into latency.json).
fn loadavg() -> String {
    fs::read_to_string("/proc/loadavg").unwrap_or_default()
}

/// Runs the benchmark, prints the table and writes `latency.json` and `latency.png`.
pub fn run(a: &LatencyArgs) -> Result<(), String> {
    ipc::quiet_logs();
    install_signal_handlers();
    world::server::raise_nofile();
    let swept = sweep_stale();
    if swept > 0 {
        println!("removed {swept} stale iceoryx2 files of earlier runs");
    }
    fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!(
        "bench latency: agents {:?}, payloads {:?}, {} steps after {} warm-up steps; µs p50/p90/p99/p999/max",
        a.agents,
        a.payloads.iter().map(|p| p.label()).collect::<Vec<_>>(),
        a.steps,
        a.warmup
    );
    let load_start = loadavg();
    println!("load average (1, 5, 15 min): {}", load_start.trim());
    let mut series: Vec<Series> = Vec::new();
    let mut baseline_bytes: Vec<usize> = Vec::new();
    for spec in &a.payloads {
        for &n in &a.agents {
            let b = spec.bytes(n);
            if !baseline_bytes.contains(&b) && (n == 1 || matches!(spec, Payload::Bytes(_))) {
                baseline_bytes.push(b);
            }
        }
    }
    if baseline_bytes.is_empty() {
        baseline_bytes.push(ENTRY);
    }
    if !a.no_baselines {
        for &b in &baseline_bytes {
            for s in [
                bare_iox(b, true, a)?,
                bare_iox(b, false, a)?,
                bare_uds(b, a)?,
            ] {
                println!("{}", row(&s));
                series.push(s);
            }
        }
        // The futex baseline at every N of the protocol runs.
        for &n in &a.agents {
            let s = futex_baseline(n, a)?;
            println!("{}", row(&s));
            series.push(s);
        }
        // Bare fan-out at the protocol's N > 1 and payloads.
        let mut done: Vec<(usize, usize)> = Vec::new();
        for spec in &a.payloads {
            for &n in a.agents.iter().filter(|n| **n > 1) {
                let b = spec.bytes(n);
                if !done.contains(&(n, b)) {
                    done.push((n, b));
                    let s = bare_fanout(n, b, a)?;
                    println!("{}", row(&s));
                    series.push(s);
                }
            }
        }
    }
    // One protocol series per (N, bytes, wait): at N = 1 `row` and `full` are the
    // same 56 B sample, measured once.
    let mut measured: Vec<(usize, usize)> = Vec::new();
    for spec in &a.payloads {
        for &n in &a.agents {
            if measured.contains(&(n, spec.bytes(n))) {
                continue;
            }
            measured.push((n, spec.bytes(n)));
            for &w in &a.waits {
                let dir = a
                    .out
                    .join(format!("protocol-n{n}-b{}-{}", spec.bytes(n), w.as_str()));
                let s = protocol(n, *spec, w, a, &dir)?;
                println!("{}", row(&s));
                series.push(s);
            }
        }
    }
    // Ratios and targets.
    let find = |kind: &str, wait: &str, n: usize, b: usize| {
        series
            .iter()
            .find(|s| s.kind == kind && s.wait == wait && s.agents == n && s.payload == b)
    };
    let r = |x: Option<&Series>, y: Option<&Series>, q: &str| -> Option<f64> {
        Some(pct(x?, "round_trip", q)? / pct(y?, "round_trip", q)?)
    };
    let f = |x: Option<f64>| x.map(|x| format!("{x:.2}")).unwrap_or("-".into());
    let both = |x: Option<&Series>, y: Option<&Series>| json!({"p50": r(x, y, "p50"), "p99": r(x, y, "p99")});
    let mut ratios = Vec::new();
    for &b in &baseline_bytes {
        let ev = find("iox-event", "block", 1, b);
        let poll = find("iox-poll", "poll", 1, b);
        let uds = find("uds", "-", 1, b);
        let proto = find("protocol", "block", 1, b);
        let spin = find("protocol", "spin", 1, b).or(find("protocol", "auto", 1, b));
        let v = json!({
            "payload_bytes": b,
            "protocol_n1_over_iox_event": both(proto, ev),
            "protocol_spin_n1_over_iox_poll": both(spin, poll),
            "protocol_spin_n1_over_uds": both(spin, uds),
            "protocol_spin_n1_over_protocol_block_n1": both(spin, proto),
            "iox_poll_over_uds": both(poll, uds),
            "iox_event_over_uds": both(ev, uds),
        });
        println!(
            "ratios at {b} B (round trip p50, p99): protocol N=1 block / bare iox event = {} , {} (target ≤ 1.5); protocol N=1 spin / bare iox busy-poll = {} , {} (target ≤ 3); spin / uds = {} , {} (target < 1); iox busy-poll / uds = {} , {}; iox event / uds = {} , {}",
            f(r(proto, ev, "p50")),
            f(r(proto, ev, "p99")),
            f(r(spin, poll, "p50")),
            f(r(spin, poll, "p99")),
            f(r(spin, uds, "p50")),
            f(r(spin, uds, "p99")),
            f(r(poll, uds, "p50")),
            f(r(poll, uds, "p99")),
            f(r(ev, uds, "p50")),
            f(r(ev, uds, "p99")),
        );
        ratios.push(v);
    }
    for s in series
        .iter()
        .filter(|s| s.kind == "protocol" && s.agents > 1)
    {
        let Some(fan) = find("iox-fanout", "block", s.agents, s.payload) else {
            continue;
        };
        println!(
            "ratio {} / bare iox fan-out (round trip p50, p99): {} , {}",
            s.name,
            f(r(Some(s), Some(fan), "p50")),
            f(r(Some(s), Some(fan), "p99")),
        );
        ratios.push(json!({
            "payload_bytes": s.payload, "agents": s.agents, "wait": s.wait,
            "protocol_over_iox_fanout": both(Some(s), Some(fan)),
        }));
    }
    // The protocol against the futex baseline at the same N: its per-agent round trip
    // and its whole step (send → last command) over the baseline's whole step.
    for s in series.iter().filter(|s| s.kind == "protocol") {
        let Some(fx) = series
            .iter()
            .find(|x| x.kind == "futex" && x.agents == s.agents)
        else {
            continue;
        };
        let gather = |q: &str| pct(s, "step_gather", q);
        let base = |q: &str| pct(fx, "round_trip", q);
        let rt = |q: &str| Some(pct(s, "round_trip", q)? / base(q)?);
        let st = |q: &str| Some(gather(q)? / base(q)?);
        println!(
            "ratio {} / futex N={} (p50, p99): round trip {} , {}; whole step {} , {}",
            s.name,
            s.agents,
            f(rt("p50")),
            f(rt("p99")),
            f(st("p50")),
            f(st("p99")),
        );
        ratios.push(json!({
            "payload_bytes": s.payload, "agents": s.agents, "wait": s.wait,
            "protocol_round_trip_over_futex": {"p50": rt("p50"), "p99": rt("p99")},
            "protocol_step_over_futex": {"p50": st("p50"), "p99": st("p99")},
        }));
    }
    for s in series
        .iter()
        .filter(|s| s.kind == "protocol" && s.agents == 256)
    {
        let p99 = pct(s, "round_trip", "p99");
        println!(
            "target N=256 ({} B, {}): round-trip p99 {:.0} µs < 10 ms: {}",
            s.payload,
            s.wait,
            p99.unwrap_or(f64::NAN),
            if p99.is_some_and(|v| v < 10_000.0) {
                "met"
            } else {
                "NOT met"
            }
        );
    }
    for s in &series {
        let nf = s.extra.get("notify");
        if let Some(nf) = nf.filter(|v| !v.is_null()) {
            println!("notify cost µs, {}: {nf}", s.name);
        }
    }
    let host = json!({
        "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "kernel": fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default().trim(),
        "iceoryx2": "0.10.0",
        "loadavg_start": load_start.trim(),
        "loadavg_end": loadavg().trim(),
    });
    let out = json!({
        "unit": "us",
        "steps": a.steps,
        "warmup": a.warmup,
        "spin_us": a.spin_us,
        "waits": a.waits.iter().map(|w| w.as_str()).collect::<Vec<_>>(),
        "host": host,
        "series": series.iter().map(|s| json!({
            "name": s.name, "kind": s.kind, "wait": s.wait, "agents": s.agents,
            "payload_bytes": s.payload, "payload": s.payload_spec,
            "latency": s.lat, "extra": s.extra,
        })).collect::<Vec<_>>(),
        "ratios": ratios,
    });
    let p = a.out.join("latency.json");
    let text = serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?;
    fs::write(&p, text + "\n").map_err(|e| format!("{}: {e}", p.display()))?;
    let png = a.out.join("latency.png");
    plot(&png, &series)?;
    println!("{}", p.display());
    println!("{}", png.display());
    Ok(())
}

/// Round-trip buckets `(upper µs, count)` of a series' latency.csv text.
fn buckets(csv: &str) -> Vec<(f64, f64)> {
    csv.lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.len() == 3 && f[0] == "round_trip" {
                Some((f[1].parse().ok()?, f[2].parse().ok()?))
            } else {
                None
            }
        })
        .collect()
}

/// latency.png: the round trip's histogram of every series, fraction of samples per
/// logarithmic bucket (×2^¼) against the bucket's upper edge, log time axis.
fn plot(path: &Path, series: &[Series]) -> Result<(), String> {
    crate::report::ensure_font()?;
    let one: Vec<&Series> = series.iter().filter(|s| s.agents == 1).collect();
    let many: Vec<&Series> = series.iter().filter(|s| s.agents > 1).collect();
    let panels = [
        (
            "N = 1: protocol (block / spin) and bare ping-pong baselines, round trip",
            one,
        ),
        (
            "N > 1: protocol and bare iceoryx2 fan-out at the same N, round trip",
            many,
        ),
    ];
    let panels: Vec<_> = panels.into_iter().filter(|p| !p.1.is_empty()).collect();
    let h = 800 * panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (1400, h)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for ((title, ss), area) in panels.iter().zip(areas.iter()) {
        plot_panel(area, title, ss)?;
    }
    root.present().map_err(|e| e.to_string())
}

fn plot_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    series: &[&Series],
) -> Result<(), String> {
    const FONT: &str = "sans-serif";
    fn er<E: std::fmt::Display>(e: E) -> String {
        e.to_string()
    }
    let data: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|s| {
            let b = buckets(&s.csv);
            let tot: f64 = b.iter().map(|x| x.1).sum::<f64>().max(1.0);
            (
                s.name.clone(),
                b.into_iter().map(|(x, c)| (x, c / tot)).collect(),
            )
        })
        .filter(|(_, v): &(String, Vec<(f64, f64)>)| !v.is_empty())
        .collect();
    let xs = || data.iter().flat_map(|(_, v)| v.iter().map(|p| p.0));
    let lo = xs().fold(f64::INFINITY, f64::min).clamp(0.1, 1e9) / 1.5;
    let hi = xs().fold(0.0f64, f64::max).max(lo * 10.0) * 1.5;
    let ymax = data
        .iter()
        .flat_map(|(_, v)| v.iter().map(|p| p.1))
        .fold(0.0f64, f64::max)
        .max(0.01)
        * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo..hi).log_scale(), 0.0..ymax)
        .map_err(er)?;
    chart
        .configure_mesh()
        .x_desc("round trip, µs (log scale)")
        .y_desc("fraction of samples per bucket (×2^¼)")
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 18))
        .draw()
        .map_err(er)?;
    // The report's palette (report::plots).
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(110, 110, 110),
        BLACK,
        CYAN,
        MAGENTA,
        RGBColor(188, 189, 34),
        RGBColor(0, 0, 128),
        RGBColor(227, 119, 194),
    ];
    for (i, (name, v)) in data.iter().enumerate() {
        let c = colors[i % colors.len()];
        // Steps: each bucket spans (upper / 2^¼, upper].
        let mut pts = Vec::with_capacity(2 * v.len() + 2);
        let w = 2f64.powf(0.25);
        for &(x, y) in v {
            pts.push((x / w, 0.0));
            pts.push((x / w, y));
            pts.push((x, y));
            pts.push((x, 0.0));
        }
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(er)?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 15))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(er)?;
    Ok(())
}
