//! The processes mode's contract over iceoryx2: wire payloads, service
//! names under a per-run prefix, the one iceoryx2 [`Config`] every process builds, the
//! service openers with their quality of service (identical in every process, so start
//! order does not matter), protocol constants, and CLOCK_MONOTONIC time stamps.
//!
//! Services (run id `R`, all files of the run start with the file prefix `R_`):
//!
//! | service | pattern | payload | writers → readers |
//! |---|---|---|---|
//! | `R/estimates` | pub/sub | `[RelState]`, an index of N entries then N rows (one per agent, each as long as what it hears), header [`StepHeader`] | world → every agent |
//! | `R/estimates` | event | [`EV_DATA`] / [`EV_END`] | world → every agent |
//! | `R/commands` | pub/sub | [`CommandMsg`] | every agent → world |
//! | `R/commands` | event | [`EV_DATA`] / [`EV_HELLO`] | every agent → world |
//! | `R/truth` | pub/sub | `[TruthState]`, N entries, header [`StepHeader`] | world → observers |
//! | `R/truth` | event | [`EV_DATA`] / [`EV_END`] | world → observers |
//! | `R/pins` | pub/sub | `[Pin]`, N entries, header [`StepHeader`] | world → a relay's bridge, outside tools |
//!
//! Who may write (docs/ipc.md, "Who may write"): every service has one writer per
//! satellite or one writer at all. The estimates, truth and pins services admit a
//! single publisher, the world's; each agent pins it (the publisher whose node belongs
//! to the world's pid, `--world-pid`) and drops samples of any other. On the commands
//! service the world pins satellite k to the publisher named `agent-k` whose node
//! belongs to the process the launcher started for k (the launcher tells the world
//! each agent's pid, also after a restart, on the world's stdin), publishes that table
//! on `R/pins`, and drops commands from every other publisher. The agents read the
//! estimates alone: what an agent knows of its peers is what its row carries (the
//! world is the channel, docs/links.md). A relay that speaks for remote agents
//! (one named publisher per remote satellite in one process) is pinned the same way:
//! the launcher names the relay's pid for those satellites.
//!
//! All estimates of a step travel in one slice sample (one loan, one send, one notify);
//! agent i reads row i only, found through the index ([`sample_row`]). The rows are
//! sparse: row i holds agent i's own state and only the peers whose packets reached it
//! (`[links]`, docs/links.md), so the sample has N + Σᵢ(1 + heardᵢ) entries: N·(N + 1)
//! when everyone hears everyone (192 KB at N = 58, 3.7 MB at N = 256), N·(k + 2) with
//! `links.max_neighbors = k` (143 KB at N = 256, k = 8). The publisher's slices are at
//! most [`max_sample_len`] long, and its preallocation is capped ([`estimate_samples`])
//! instead of the worst case (2·(N+8)+1 samples, 1.9 GB at N = 256).
//!
//! Conversions to and from the plain types of [`crate::types`] copy every f64 bit for
//! bit, so the processes mode computes exactly what `--in-process` computes.

use crate::types::{Command, Estimate, Peer};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use model::aero::Attitude;
use model::frames::{Cartesian, Relative};
use model::V3;
use std::time::Duration;

/// Rate limit of the logs of rejected messages (world and agents): log the `count`-th
/// rejection of a kind? The first ten, then the 100th, 1000th, …
pub fn worth_logging(count: u64) -> bool {
    if count <= 10 {
        return true;
    }
    let mut c = count;
    while c.is_multiple_of(10) {
        c /= 10;
    }
    c == 1
}

/// Version of this wire protocol (in every [`StepHeader`]). 2: single-publisher
/// estimates, truth and pins services, the [`kind::END`] row, the rejection counters
/// of [`CommandMsg`]. 3: the [`kind::LEFT`] row and [`CommandMsg::show_site`]. 4:
/// sparse estimates rows behind an index ([`kind::ROW`], [`encode_sample`]). 5: the
/// same iceoryx2 messages; across hosts (the relay, docs/multihost.md) a host's
/// commands travel together, one Zenoh message per wake-up of its daemon
/// (`skyw/5/R/cmds/HOST` instead of one `cmd/K` per agent), so a daemon of version 4
/// and a bridge of 5 would not understand each other and must refuse each other.
pub const PROTOCOL_VERSION: u32 = 5;
/// Event id: new data (an estimate sample, a command, a truth sample).
pub const EV_DATA: usize = 1;
/// Event id: an agent has created all its ports (start-up gate).
pub const EV_HELLO: usize = 2;
/// Event id: the world has finished; agents and observers exit.
pub const EV_END: usize = 3;
/// The no-op world's (`skywriter bench latency`) last estimates sample carries this
/// step: the no-op agents exit on it.
pub const NOOP_END_STEP: u64 = u64::MAX;
/// Largest event id used.
pub const EV_MAX: usize = 7;
/// How long an agent blocks before it checks whether the world is still alive.
pub const AGENT_IDLE_CHECK: Duration = Duration::from_millis(500);
/// How long an agent waits for the world to appear at start-up.
pub const AGENT_START_TIMEOUT: Duration = Duration::from_secs(60);
/// Head-room above N in every port and node limit (observers, restarts).
pub const HEADROOM: usize = 8;
/// Upper bound of the estimates publisher's data segment, bytes (see [`estimate_samples`]).
pub const ESTIMATE_SEGMENT_BYTES: usize = 64 << 20;

/// Every iceoryx2 file of the project starts with this (docs/design.md §1).
pub const FILE_PREFIX_ROOT: &str = "skyw";

/// iceoryx2's service type of this project: inter-process, single-threaded ports.
pub type Ipc = ipc::Service;

/// The header of every estimates and truth sample.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("skyw::StepHeader")]
pub struct StepHeader {
    /// Control step k.
    pub step: u64,
    /// Simulated time of the step, s since the epoch.
    pub t: f64,
    /// CLOCK_MONOTONIC time the world sent the sample, ns.
    pub t_send_ns: u64,
    /// Number of satellites N (rows of an estimates sample, entries of a truth sample).
    pub n: u32,
    /// [`PROTOCOL_VERSION`].
    pub version: u32,
}

/// Kind of a [`RelState`] entry.
pub mod kind {
    /// Unused entry (end of a row).
    pub const EMPTY: u32 = 0;
    /// The row's own ECI state estimate (always entry 0 of a row that has an estimate).
    pub const OWN: u32 = 1;
    /// Another satellite's relative state in the row owner's orbital frame.
    pub const PEER: u32 = 2;
    /// Entry 0 of a row: the run is over (its last sample); the row's agent exits. Unlike the end event
    /// (which any process may notify), it arrives in a sample of the pinned publisher.
    pub const END: u32 = 3;
    /// Entry 0 of the row of a satellite that has left the swarm (re-entered, or
    /// stopped on a non-finite state) while the run goes on: its agent ends.
    pub const LEFT: u32 = 4;
    /// Entry i of an estimates sample's index (entries 0..N): `sat` is the index of
    /// the first entry of row i; the row ends where row i + 1 begins (the last row at
    /// the end of the sample).
    pub const ROW: u32 = 5;
}

/// One entry of an estimates row: either the owner's ECI state (`p` = r, `v` = v) or a
/// peer's relative state in the owner's orbital frame.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("skyw::RelState")]
pub struct RelState {
    /// The satellite the entry describes.
    pub sat: u32,
    /// [`kind`]: EMPTY, OWN or PEER.
    pub kind: u32,
    pub p: [f64; 3],
    pub v: [f64; 3],
}

/// One satellite's true ECI state (the `truth` service).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("skyw::TruthState")]
pub struct TruthState {
    pub sat: u32,
    /// 1 once separated from the carrier (the state is valid), else 0.
    pub separated: u32,
    pub r: [f64; 3],
    pub v: [f64; 3],
}

/// An agent's command for step `step` with the time stamps of its round trip.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("skyw::CommandMsg")]
pub struct CommandMsg {
    pub step: u64,
    pub sat: u32,
    /// [`Command::averaged`].
    pub averaged: u32,
    pub force: [f64; 3],
    pub theta: f64,
    pub phi: f64,
    pub u: [f64; 3],
    pub k: f64,
    /// The estimate's [`StepHeader::t_send_ns`], echoed.
    pub t_world_send_ns: u64,
    /// CLOCK_MONOTONIC when the agent received the estimate, ns.
    pub t_agent_recv_ns: u64,
    /// CLOCK_MONOTONIC when the agent sent this command, ns.
    pub t_agent_send_ns: u64,
    /// Estimates samples this agent has rejected so far (since it started).
    pub rejected_estimates: u32,
    /// Always 0: agents read no peers' commands any more (they were heartbeats until
    /// the world became the channel, docs/links.md); kept so that the layout, and
    /// every reader of it, stays that of version 4 (and 5).
    pub rejected_heartbeats: u32,
    /// [`Command::show_site`] + 1; 0 = not showing.
    pub show_site: u32,
    pub reserved: u32,
}

/// One entry of the pin table (`R/pins`): the publisher that speaks for satellite
/// `sat` on the commands service, or none yet (`pid` 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("skyw::Pin")]
pub struct Pin {
    pub sat: u32,
    /// The process of that publisher (0: not pinned).
    pub pid: u32,
    /// Its iceoryx2 `UniquePublisherId`, low and high 64 bits.
    pub id_lo: u64,
    pub id_hi: u64,
}

impl Pin {
    /// The publisher id as one number (0: not pinned).
    pub fn id(&self) -> u128 {
        (self.id_hi as u128) << 64 | self.id_lo as u128
    }

    /// The entry for satellite `sat`, publisher `id` of process `pid`.
    pub fn new(sat: usize, pid: u32, id: u128) -> Pin {
        Pin {
            sat: sat as u32,
            pid,
            id_lo: id as u64,
            id_hi: (id >> 64) as u64,
        }
    }
}

fn a3(v: &V3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn v3(a: &[f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

impl CommandMsg {
    /// The wire form of `c` (time stamps zero; the agent fills them in).
    pub fn from_command(c: &Command) -> Self {
        CommandMsg {
            step: c.step,
            sat: c.sat as u32,
            averaged: c.averaged,
            force: a3(&c.force),
            theta: c.attitude.theta,
            phi: c.attitude.phi,
            u: a3(&c.u),
            k: c.k,
            show_site: c.show_site.map_or(0, |k| u32::from(k) + 1),
            ..Default::default()
        }
    }

    /// The plain command (exact).
    pub fn to_command(&self) -> Command {
        Command {
            step: self.step,
            sat: self.sat as usize,
            force: v3(&self.force),
            attitude: Attitude {
                theta: self.theta,
                phi: self.phi,
            },
            u: v3(&self.u),
            k: self.k,
            averaged: self.averaged,
            show_site: match self.show_site {
                0 => None,
                k => u16::try_from(k - 1).ok(),
            },
        }
    }
}

/// Writes agent i's estimate (or its absence) into row `row` (length N) of an estimates
/// sample: entry 0 the own state, then the peers in their order, then EMPTY entries.
pub fn encode_row(est: Option<&Estimate>, sat: usize, row: &mut [RelState]) {
    for e in row.iter_mut() {
        *e = RelState {
            sat: 0,
            kind: kind::EMPTY,
            p: [0.0; 3],
            v: [0.0; 3],
        };
    }
    let Some(est) = est else {
        if let Some(e) = row.first_mut() {
            e.sat = sat as u32;
        }
        return;
    };
    if row.len() < est.peers.len() + 1 {
        // Cannot happen for a sample of N rows of N entries; leave the row empty.
        return;
    }
    row[0] = RelState {
        sat: est.sat as u32,
        kind: kind::OWN,
        p: a3(&est.own.r),
        v: a3(&est.own.v),
    };
    for (e, peer) in row[1..].iter_mut().zip(&est.peers) {
        *e = RelState {
            sat: peer.sat as u32,
            kind: kind::PEER,
            p: a3(&peer.rel.p),
            v: a3(&peer.rel.v),
        };
    }
}

/// Marks row `row` of an estimates sample as the end of the run for satellite `sat`
/// ([`kind::END`] in entry 0, the rest EMPTY).
pub fn encode_end(sat: usize, row: &mut [RelState]) {
    encode_row(None, sat, row);
    if let Some(e) = row.first_mut() {
        e.kind = kind::END;
    }
}

/// Marks row `row` as that of satellite `sat`, which has left the swarm
/// ([`kind::LEFT`]): no estimate, and its agent ends.
pub fn encode_left(sat: usize, row: &mut [RelState]) {
    encode_row(None, sat, row);
    if let Some(e) = row.first_mut() {
        e.kind = kind::LEFT;
    }
}

/// What one row of an estimates sample says ([`encode_sample`]).
#[derive(Clone, Copy, Debug)]
pub enum RowOut<'a> {
    /// Agent `sat`'s estimate.
    Estimate(&'a Estimate),
    /// No estimate for satellite `sat` this step (not yet separated).
    Nothing(usize),
    /// The run is over for satellite `sat` ([`kind::END`]).
    End(usize),
    /// Satellite `sat` has left the swarm ([`kind::LEFT`]).
    Left(usize),
}

impl RowOut<'_> {
    /// Entries of this row: entry 0, then one per peer.
    pub fn len(&self) -> usize {
        match self {
            RowOut::Estimate(e) => 1 + e.peers.len(),
            _ => 1,
        }
    }

    /// Never empty (entry 0 is always there).
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// Entries of the estimates sample of these rows: the index (one per row) and the rows.
pub fn sample_len(rows: &[RowOut]) -> usize {
    rows.len() + rows.iter().map(|r| r.len()).sum::<usize>()
}

/// The longest estimates sample of `n` satellites when each hears at most
/// `max_peers` peers: N (index) + N · (1 + min(max_peers, N − 1)).
pub fn max_sample_len(n: usize, max_peers: usize) -> usize {
    (n + n * (1 + max_peers.min(n.saturating_sub(1)))).max(1)
}

/// Writes an estimates sample (length [`sample_len`]) through `put(entry, value)`:
/// entries 0..N the index ([`kind::ROW`], `sat` = where row i begins), then row i for
/// each i: entry 0 the own state ([`kind::OWN`]), nothing ([`kind::EMPTY`]) or the end
/// ([`kind::END`]) or the satellite's departure ([`kind::LEFT`]), then the peers heard ([`kind::PEER`]), no padding.
pub fn encode_sample(rows: &[RowOut], mut put: impl FnMut(usize, RelState)) {
    let entry = |sat: usize, kind: u32, p: [f64; 3], v: [f64; 3]| RelState {
        sat: sat as u32,
        kind,
        p,
        v,
    };
    let bare = |sat: usize, kind: u32| entry(sat, kind, [0.0; 3], [0.0; 3]);
    let mut at = rows.len();
    for (i, r) in rows.iter().enumerate() {
        put(i, bare(at, kind::ROW));
        at += r.len();
    }
    // Each entry written once, in order (what `encode_row` and its siblings write
    // into a row of exactly `r.len()` entries).
    let mut at = rows.len();
    for r in rows {
        match r {
            RowOut::Estimate(e) => {
                put(at, entry(e.sat, kind::OWN, a3(&e.own.r), a3(&e.own.v)));
                at += 1;
                for peer in &e.peers {
                    put(
                        at,
                        entry(peer.sat, kind::PEER, a3(&peer.rel.p), a3(&peer.rel.v)),
                    );
                    at += 1;
                }
            }
            RowOut::Nothing(k) => {
                put(at, bare(*k, kind::EMPTY));
                at += 1;
            }
            RowOut::End(k) => {
                put(at, bare(*k, kind::END));
                at += 1;
            }
            RowOut::Left(k) => {
                put(at, bare(*k, kind::LEFT));
                at += 1;
            }
        }
    }
}

/// Row `i` of an estimates sample of `n` rows, through its index; None when the index
/// entry is not [`kind::ROW`] or points outside the sample (or before the rows), or the
/// row would be empty or run backwards.
pub fn sample_row(entries: &[RelState], n: usize, i: usize) -> Option<&[RelState]> {
    if i >= n || entries.len() <= n {
        return None;
    }
    let start = |k: usize| -> Option<usize> {
        let e = entries.get(k)?;
        (e.kind == kind::ROW).then_some(e.sat as usize)
    };
    let from = start(i)?;
    let to = if i + 1 < n {
        start(i + 1)?
    } else {
        entries.len()
    };
    (n <= from && from < to && to <= entries.len()).then(|| &entries[from..to])
}

/// Reads an estimate back from its row (exact); None when the row has none.
pub fn decode_row(h: &StepHeader, row: &[RelState]) -> Option<Estimate> {
    let own = row.first()?;
    if own.kind != kind::OWN {
        return None;
    }
    let peers = row[1..]
        .iter()
        .take_while(|e| e.kind == kind::PEER)
        .map(|e| Peer {
            sat: e.sat as usize,
            rel: Relative {
                p: v3(&e.p),
                v: v3(&e.v),
            },
        })
        .collect();
    Some(Estimate {
        step: h.step,
        t: h.t,
        sat: own.sat as usize,
        own: Cartesian::new(v3(&own.p), v3(&own.v)),
        peers,
    })
}

/// CLOCK_MONOTONIC now, ns (one clock for every process of the host).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the valid timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// A run's identity: the prefix of its service names and (with `_`) of its files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunId(String);

impl RunId {
    /// Checks a run id: starts with `skyw`, then at most 40 of `[A-Za-z0-9-]`.
    pub fn new(s: &str) -> Result<RunId, String> {
        let ok = s.starts_with(FILE_PREFIX_ROOT)
            && s.len() <= 44
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if ok {
            Ok(RunId(s.to_string()))
        } else {
            Err(format!(
                "run id {s:?}: must start with {FILE_PREFIX_ROOT:?} and contain only letters, digits and '-' (at most 44)"
            ))
        }
    }

    /// A fresh run id for a launcher: `skyw-<pid>-<random hex>`.
    pub fn fresh() -> RunId {
        let pid = std::process::id();
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        // splitmix64 of time, pid and the monotonic clock.
        let mut z = t ^ ((pid as u64) << 32) ^ monotonic_ns().rotate_left(17);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        RunId(format!("skyw-{pid}-{:08x}", z as u32))
    }

    /// The id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run: `<run id>_`.
    pub fn file_prefix(&self) -> String {
        format!("{}_", self.0)
    }

    /// The launcher pid encoded in an id made by [`RunId::fresh`].
    pub fn launcher_pid(&self) -> Option<u32> {
        self.0.split('-').nth(1)?.parse().ok()
    }

    /// `<run id>/<what>`.
    pub fn service(&self, what: &str) -> Result<ServiceName, String> {
        let s = format!("{}/{what}", self.0);
        ServiceName::new(&s).map_err(|e| format!("service name {s:?}: {e:?}"))
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The iceoryx2 configuration of a run of `n` satellites, built in this one place:
/// root path [`crate::files::IOX_ROOT`] (in memory), file prefix `<run id>_`, limits
/// ≥ N + [`HEADROOM`], and no automatic dead-node scans (they make start-up O(N²)); the
/// world cleans up on deadline misses and the launcher removes the run's files after
/// the run.
pub fn config(run: &RunId, n: usize) -> Result<Config, String> {
    let mut c = Config::default();
    let root = format!("{}/", crate::files::IOX_ROOT);
    c.global.set_root_path(
        &iceoryx2::prelude::Path::new(root.as_bytes())
            .map_err(|e| format!("root path {root}: {e:?}"))?,
    );
    c.global.prefix = FileName::new(run.file_prefix().as_bytes())
        .map_err(|e| format!("file prefix {}: {e:?}", run.file_prefix()))?;
    c.global.node.cleanup_dead_nodes_on_creation = false;
    c.global.node.cleanup_dead_nodes_on_destruction = false;
    c.global.service.cleanup_dead_nodes_on_open = false;
    let cap = n + HEADROOM;
    let ps = &mut c.defaults.publish_subscribe;
    ps.max_nodes = cap;
    ps.max_publishers = cap;
    ps.max_subscribers = cap;
    let ev = &mut c.defaults.event;
    ev.max_nodes = cap;
    ev.max_listeners = cap;
    ev.max_notifiers = cap;
    ev.event_id_max_value = EV_MAX;
    Ok(c)
}

/// Sets iceoryx2's log level (IOX2_LOG_LEVEL, default Error: its warnings are noise
/// for 50–250 processes; errors still reach the process's stderr).
pub fn quiet_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Creates this process's node `name` for a run (SIGTERM/SIGINT reported by
/// `Node::wait` as termination requests).
pub fn node(name: &str, cfg: &Config) -> Result<Node<Ipc>, String> {
    node_with(name, cfg, SignalHandlingMode::HandleTerminationRequests)
}

/// [`node`] with another signal handling mode (the agent reads the signal itself).
pub fn node_with(name: &str, cfg: &Config, mode: SignalHandlingMode) -> Result<Node<Ipc>, String> {
    let nn = NodeName::new(name).map_err(|e| format!("node name {name:?}: {e:?}"))?;
    NodeBuilder::new()
        .name(&nn)
        .config(cfg)
        .signal_handling_mode(mode)
        .create::<Ipc>()
        .map_err(|e| format!("iceoryx2 node {name:?}: {e:?}"))
}

/// Retries an open/create a few times: concurrent start-up of many processes can see
/// transient states (`ServiceInCorruptedState`, `IsMarkedForDestruction`, `SystemInFlux`).
fn retry<T, E: std::fmt::Debug>(
    what: &str,
    mut f: impl FnMut() -> Result<T, E>,
) -> Result<T, String> {
    let mut last = String::new();
    for i in 0..20 {
        match f() {
            Ok(v) => return Ok(v),
            Err(e) => last = format!("{e:?}"),
        }
        std::thread::sleep(Duration::from_millis(10 + 10 * i));
    }
    Err(format!("{what}: {last}"))
}

/// The estimates pub/sub service type.
pub type EstimatesService = PubSubFactory<Ipc, [RelState], StepHeader>;
/// The commands pub/sub service type.
pub type CommandsService = PubSubFactory<Ipc, CommandMsg, ()>;
/// The truth pub/sub service type.
pub type TruthService = PubSubFactory<Ipc, [TruthState], StepHeader>;
/// The pins pub/sub service type.
pub type PinsService = PubSubFactory<Ipc, [Pin], StepHeader>;
/// The world's pins publisher.
pub type PinsPublisher = Publisher<Ipc, [Pin], StepHeader>;
/// A pins subscriber (a relay's bridge).
pub type PinsSubscriber = Subscriber<Ipc, [Pin], StepHeader>;
/// An event service.
pub type EventService = EventFactory<Ipc>;
/// The world's estimates publisher.
pub type EstimatesPublisher = Publisher<Ipc, [RelState], StepHeader>;
/// An agent's estimates subscriber.
pub type EstimatesSubscriber = Subscriber<Ipc, [RelState], StepHeader>;
/// An agent's commands publisher.
pub type CommandsPublisher = Publisher<Ipc, CommandMsg, ()>;
/// The world's commands subscriber.
pub type CommandsSubscriber = Subscriber<Ipc, CommandMsg, ()>;
/// The world's truth publisher.
pub type TruthPublisher = Publisher<Ipc, [TruthState], StepHeader>;
/// An observer's truth subscriber.
pub type TruthSubscriber = Subscriber<Ipc, [TruthState], StepHeader>;
/// A listener of this project.
pub type IpcListener = Listener<Ipc>;
/// A notifier of this project.
pub type IpcNotifier = Notifier<Ipc>;

/// Opens (or creates) `R/estimates` (pub/sub) for `n` satellites.
pub fn estimates_service(
    node: &Node<Ipc>,
    run: &RunId,
    n: usize,
) -> Result<EstimatesService, String> {
    let name = run.service("estimates")?;
    retry("open service estimates", || {
        node.service_builder(&name)
            .publish_subscribe::<[RelState]>()
            .user_header::<StepHeader>()
            // The world's alone.
            .max_publishers(1)
            .max_subscribers(n + HEADROOM)
            .max_nodes(n + HEADROOM)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// Samples preallocated for the estimates publisher whose slices are at most `max_len`
/// entries ([`max_sample_len`]): the worst case, capped so that the data segment stays
/// under [`ESTIMATE_SEGMENT_BYTES`] (at least 8; in lockstep at most ~2 are in use,
/// plus ≤ 2 per stopped agent).
pub fn estimate_samples(max_len: usize, worst: usize) -> usize {
    let bytes = max_len.max(1) * std::mem::size_of::<RelState>();
    worst.min((ESTIMATE_SEGMENT_BYTES / bytes).max(8))
}

/// The world's estimates publisher (slices of at most `max_len` entries,
/// [`max_sample_len`]).
pub fn estimates_publisher(
    s: &EstimatesService,
    max_len: usize,
) -> Result<EstimatesPublisher, String> {
    s.publisher_builder()
        .initial_max_slice_len(max_len.max(1))
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(1)
        .override_sample_preallocation(move |worst| estimate_samples(max_len, worst))
        .create()
        .map_err(|e| format!("estimates publisher: {e:?}"))
}

/// An agent's estimates subscriber (buffer 1: only the newest step matters).
pub fn estimates_subscriber(
    s: &EstimatesService,
    port: &str,
) -> Result<EstimatesSubscriber, String> {
    let pn = port_name(port)?;
    s.subscriber_builder()
        .buffer_size(1)
        .name(&pn)
        .create()
        .map_err(|e| format!("estimates subscriber: {e:?}"))
}

/// Opens (or creates) `R/commands` (pub/sub).
pub fn commands_service(
    node: &Node<Ipc>,
    run: &RunId,
    n: usize,
) -> Result<CommandsService, String> {
    let name = run.service("commands")?;
    retry("open service commands", || {
        node.service_builder(&name)
            .publish_subscribe::<CommandMsg>()
            .max_publishers(n + HEADROOM)
            // The world, a relay's bridge and outside tools: no agent reads commands.
            .max_subscribers(1 + HEADROOM)
            .max_nodes(n + HEADROOM)
            .subscriber_max_buffer_size(2)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// An agent's commands publisher, named `port` (`agent-K`).
pub fn commands_publisher(s: &CommandsService, port: &str) -> Result<CommandsPublisher, String> {
    let pn = port_name(port)?;
    s.publisher_builder()
        .max_loaned_samples(1)
        .name(&pn)
        .create()
        .map_err(|e| format!("commands publisher: {e:?}"))
}

/// The world's commands subscriber.
pub fn commands_subscriber(s: &CommandsService) -> Result<CommandsSubscriber, String> {
    s.subscriber_builder()
        .buffer_size(2)
        .create()
        .map_err(|e| format!("commands subscriber: {e:?}"))
}

/// Opens (or creates) `R/truth` (pub/sub) for observers.
pub fn truth_service(node: &Node<Ipc>, run: &RunId, n: usize) -> Result<TruthService, String> {
    let name = run.service("truth")?;
    let _ = n;
    retry("open service truth", || {
        node.service_builder(&name)
            .publish_subscribe::<[TruthState]>()
            .user_header::<StepHeader>()
            // The world's alone.
            .max_publishers(1)
            .max_subscribers(HEADROOM)
            .max_nodes(2 * HEADROOM)
            .subscriber_max_buffer_size(2)
            .subscriber_max_borrowed_samples(2)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// The world's truth publisher.
pub fn truth_publisher(s: &TruthService, n: usize) -> Result<TruthPublisher, String> {
    s.publisher_builder()
        .initial_max_slice_len(n.max(1))
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| format!("truth publisher: {e:?}"))
}

/// An observer's truth subscriber.
pub fn truth_subscriber(s: &TruthService) -> Result<TruthSubscriber, String> {
    s.subscriber_builder()
        .buffer_size(2)
        .create()
        .map_err(|e| format!("truth subscriber: {e:?}"))
}

/// Opens (or creates) `R/pins` (pub/sub): the world's table of who speaks for which
/// satellite on `R/commands` (history 1: an agent that starts late gets the newest).
pub fn pins_service(node: &Node<Ipc>, run: &RunId, n: usize) -> Result<PinsService, String> {
    let name = run.service("pins")?;
    retry("open service pins", || {
        node.service_builder(&name)
            .publish_subscribe::<[Pin]>()
            .user_header::<StepHeader>()
            .max_publishers(1)
            .max_subscribers(n + HEADROOM)
            .max_nodes(n + HEADROOM)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
    })
}

/// The world's pins publisher (N entries).
pub fn pins_publisher(s: &PinsService, n: usize) -> Result<PinsPublisher, String> {
    s.publisher_builder()
        .initial_max_slice_len(n.max(1))
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(1)
        .create()
        .map_err(|e| format!("pins publisher: {e:?}"))
}

/// One publisher of a pub/sub service: its port name, its id and its node's process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PublisherInfo {
    pub name: String,
    pub id: u128,
    pub pid: u32,
}

/// The publishers of a pub/sub service (the process of each from its node id, which
/// iceoryx2 derives from the creating process's pid).
pub fn publishers<P: IceoryxSend + std::fmt::Debug + ?Sized, H: std::fmt::Debug + ZeroCopySend>(
    s: &PubSubFactory<Ipc, P, H>,
) -> Vec<PublisherInfo> {
    let mut v = Vec::new();
    s.dynamic_config().list_publishers(|d| {
        let pid = d
            .node_id
            .pid::<Ipc>()
            .map(|p| p.value().max(0) as u32)
            .unwrap_or(0);
        v.push(PublisherInfo {
            name: d.publisher_name.as_str().to_string(),
            id: d.publisher_id.value(),
            pid,
        });
        CallbackProgression::Continue
    });
    v
}

/// The id of the publisher of service `s` that belongs to process `pid` (the first
/// one, by creation), if any.
pub fn publisher_of<
    P: IceoryxSend + std::fmt::Debug + ?Sized,
    H: std::fmt::Debug + ZeroCopySend,
>(
    s: &PubSubFactory<Ipc, P, H>,
    pid: u32,
) -> Option<u128> {
    publishers(s)
        .into_iter()
        .find(|p| p.pid == pid)
        .map(|p| p.id)
}

/// Opens (or creates) the event service `R/<what>` (`estimates`, `commands`, `truth`).
pub fn event_service(
    node: &Node<Ipc>,
    run: &RunId,
    what: &str,
    n: usize,
) -> Result<EventService, String> {
    let name = run.service(what)?;
    let cap = if what == "truth" {
        2 * HEADROOM
    } else {
        n + HEADROOM
    };
    retry(&format!("open event service {what}"), || {
        node.service_builder(&name)
            .event()
            .max_listeners(cap)
            .max_notifiers(cap)
            .max_nodes(cap)
            .event_id_max_value(EV_MAX)
            .open_or_create()
    })
}

/// A notifier (default event [`EV_DATA`]) named `port`.
pub fn notifier(s: &EventService, port: &str) -> Result<Notifier<Ipc>, String> {
    let pn = port_name(port)?;
    s.notifier_builder()
        .default_event_id(EventId::new(EV_DATA))
        .name(&pn)
        .create()
        .map_err(|e| format!("notifier {port}: {e:?}"))
}

/// A listener named `port`.
pub fn listener(s: &EventService, port: &str) -> Result<Listener<Ipc>, String> {
    let pn = port_name(port)?;
    s.listener_builder()
        .name(&pn)
        .create()
        .map_err(|e| format!("listener {port}: {e:?}"))
}

fn port_name(s: &str) -> Result<PortName, String> {
    PortName::new(s).map_err(|e| format!("port name {s:?}: {e:?}"))
}

/// The port and node name of agent `k`.
pub fn agent_name(k: usize) -> String {
    format!("agent-{k}")
}

/// The satellite index of a port named by [`agent_name`].
pub fn agent_index(port: &str) -> Option<usize> {
    port.strip_prefix("agent-")?.parse().ok()
}

/// Is process `pid` alive (exists and is not a zombie)? Reads `/proc/<pid>/stat`: the
/// state letter follows the last ')' of "pid (comm) S ...".
pub fn pid_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => {
            let st = s
                .rsplit(')')
                .next()
                .and_then(|t| t.trim_start().chars().next());
            !matches!(st, Some('Z') | Some('X') | None)
        }
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether entry 0 of a row has this kind.
    fn is_kind(row: &[RelState], k: u32) -> bool {
        row.first().is_some_and(|e| e.kind == k)
    }

    #[test]
    fn rows_round_trip_bit_for_bit() {
        let est = Estimate {
            step: 7,
            t: 420.0,
            sat: 2,
            own: Cartesian::new(
                V3::new(1.0e6, -0.1, f64::MIN_POSITIVE),
                V3::new(7.7e3, 1e-300, -0.0),
            ),
            peers: vec![
                Peer {
                    sat: 0,
                    rel: Relative {
                        p: V3::new(0.1 + 0.2, 3.0, -4.0),
                        v: V3::new(1.0 / 3.0, 5.0, 6.0),
                    },
                },
                Peer {
                    sat: 3,
                    rel: Relative {
                        p: V3::new(1.0, 2.0, 3.0),
                        v: V3::new(4.0, 5.0, 6.0),
                    },
                },
            ],
        };
        let h = StepHeader {
            step: 7,
            t: 420.0,
            ..Default::default()
        };
        let mut row = vec![RelState::default(); 4];
        encode_row(Some(&est), 2, &mut row);
        let back = decode_row(&h, &row).unwrap();
        assert_eq!(back, est);
        assert_eq!(back.own.v.z.to_bits(), (-0.0f64).to_bits());
        encode_row(None, 1, &mut row);
        assert!(decode_row(&h, &row).is_none());
        assert!(!is_kind(&row, kind::LEFT));
        encode_left(1, &mut row);
        assert!(decode_row(&h, &row).is_none() && is_kind(&row, kind::LEFT));
        encode_row(Some(&est), 2, &mut row);
        assert!(!is_kind(&row, kind::LEFT));
    }

    fn est(sat: usize, peers: &[usize]) -> Estimate {
        Estimate {
            step: 3,
            t: 180.0,
            sat,
            own: Cartesian::new(V3::new(6.7e6, sat as f64, 0.5), V3::new(0.0, 7.7e3, -0.0)),
            peers: peers
                .iter()
                .map(|&j| Peer {
                    sat: j,
                    rel: Relative {
                        p: V3::new(j as f64 + 0.1, -1.0 / 3.0, 2.0),
                        v: V3::new(1e-3, 0.0, j as f64),
                    },
                })
                .collect(),
        }
    }

    #[test]
    fn sparse_samples_carry_only_what_each_row_hears() {
        // 4 satellites: 0 hears 2, 1 hears nobody, 2 is not separated, 3 hears 0 and 1.
        let (e0, e1, e3) = (est(0, &[2]), est(1, &[]), est(3, &[0, 1]));
        let rows = [
            RowOut::Estimate(&e0),
            RowOut::Estimate(&e1),
            RowOut::Nothing(2),
            RowOut::Estimate(&e3),
        ];
        let len = sample_len(&rows);
        // The index (4) + the rows (2 + 1 + 1 + 3): not 4 · 4.
        assert_eq!(len, 11);
        assert!(len <= max_sample_len(4, 2));
        let mut sample = vec![RelState::default(); len];
        encode_sample(&rows, |j, e| sample[j] = e);
        let h = StepHeader {
            step: 3,
            t: 180.0,
            ..Default::default()
        };
        for (i, want) in [Some(&e0), Some(&e1), None, Some(&e3)]
            .into_iter()
            .enumerate()
        {
            let row = sample_row(&sample, 4, i).unwrap();
            assert_eq!(row.len(), 1 + want.map_or(0, |e| e.peers.len()));
            assert_eq!(row[0].sat as usize, i);
            assert_eq!(decode_row(&h, row).as_ref(), want);
        }
        // A broken index gives no row, never another agent's.
        let mut bad = sample.clone();
        bad[1].sat = 2; // row 1 would start inside the index
        assert!(sample_row(&bad, 4, 1).is_none());
        bad = sample.clone();
        bad[3].sat = 99; // row 3 beyond the sample, and row 2 would run past it
        assert!(sample_row(&bad, 4, 3).is_none());
        assert!(sample_row(&bad, 4, 2).is_none());
        bad = sample.clone();
        bad[2].kind = kind::PEER;
        assert!(sample_row(&bad, 4, 2).is_none() && sample_row(&bad, 4, 1).is_none());
        assert!(sample_row(&sample, 4, 4).is_none());
        assert!(sample_row(&sample[..4], 4, 0).is_none());
        // The end sample: every row one END entry.
        let ends: Vec<RowOut> = (0..4).map(RowOut::End).collect();
        let mut sample = vec![RelState::default(); sample_len(&ends)];
        encode_sample(&ends, |j, e| sample[j] = e);
        assert_eq!(sample.len(), 8);
        assert!((0..4).all(|i| is_kind(sample_row(&sample, 4, i).unwrap(), kind::END)));
        // Everyone hears everyone: N + N² entries, the most there can be.
        assert_eq!(max_sample_len(58, 57), 58 + 58 * 58);
        assert_eq!(max_sample_len(256, 8), 256 * 10);
    }

    #[test]
    fn the_sample_holds_exactly_what_the_row_encoders_write() {
        // Every kind of row, each entry written once: the sample equals the index
        // followed by `encode_row` / `encode_end` / `encode_left` of each row, and
        // every entry is written (none left at the filler).
        let (e0, e3) = (est(0, &[1, 3, 4]), est(3, &[0]));
        let rows = [
            RowOut::Estimate(&e0),
            RowOut::Nothing(1),
            RowOut::End(2),
            RowOut::Estimate(&e3),
            RowOut::Left(4),
        ];
        let filler = RelState {
            sat: 77,
            kind: 99,
            p: [f64::NAN; 3],
            v: [1.5; 3],
        };
        let mut sample = vec![filler; sample_len(&rows)];
        let mut writes = 0;
        encode_sample(&rows, |j, e| {
            sample[j] = e;
            writes += 1;
        });
        assert_eq!(writes, sample.len());
        let mut want: Vec<RelState> = Vec::new();
        let mut at = rows.len();
        for r in &rows {
            want.push(RelState {
                sat: at as u32,
                kind: kind::ROW,
                ..Default::default()
            });
            at += r.len();
        }
        for r in &rows {
            let mut row = vec![filler; r.len()];
            match r {
                RowOut::Estimate(e) => encode_row(Some(e), e.sat, &mut row),
                RowOut::Nothing(k) => encode_row(None, *k, &mut row),
                RowOut::End(k) => encode_end(*k, &mut row),
                RowOut::Left(k) => encode_left(*k, &mut row),
            }
            want.extend(row);
        }
        // Bit for bit (the own velocity has a −0.0).
        let bits = |v: &[RelState]| -> Vec<(u32, u32, [u64; 6])> {
            v.iter()
                .map(|e| {
                    let f = [e.p[0], e.p[1], e.p[2], e.v[0], e.v[1], e.v[2]];
                    (e.sat, e.kind, f.map(f64::to_bits))
                })
                .collect()
        };
        assert_eq!(bits(&sample), bits(&want));
    }

    #[test]
    fn commands_round_trip() {
        let c = Command {
            step: 3,
            sat: 5,
            force: V3::new(1e-7, -2e-9, 0.1 + 0.2),
            attitude: Attitude {
                theta: 0.907,
                phi: -1.0,
            },
            u: V3::new(1.0, 2.0, 3.0),
            k: 1.19e-5,
            averaged: 57,
            show_site: Some(3),
        };
        assert_eq!(CommandMsg::from_command(&c).to_command(), c);
        assert_eq!(CommandMsg::from_command(&c).show_site, 4);
        let flying = Command {
            show_site: None,
            ..c
        };
        assert_eq!(CommandMsg::from_command(&flying).show_site, 0);
        assert_eq!(CommandMsg::from_command(&flying).to_command(), flying);
    }

    #[test]
    fn wire_layouts_are_those_of_docs_ipc() {
        use std::mem::{align_of, size_of};
        assert_eq!((size_of::<StepHeader>(), align_of::<StepHeader>()), (32, 8));
        assert_eq!((size_of::<RelState>(), align_of::<RelState>()), (56, 8));
        assert_eq!((size_of::<TruthState>(), align_of::<TruthState>()), (56, 8));
        assert_eq!(
            (size_of::<CommandMsg>(), align_of::<CommandMsg>()),
            (128, 8)
        );
        assert_eq!((size_of::<Pin>(), align_of::<Pin>()), (24, 8));
        let p = Pin::new(3, 77, (5u128 << 64) | 9);
        assert_eq!(
            (p.sat, p.pid, p.id_hi, p.id_lo, p.id()),
            (3, 77, 5, 9, (5u128 << 64) | 9)
        );
        let mut row = vec![RelState::default(); 3];
        encode_end(2, &mut row);
        assert!(is_kind(&row, kind::END));
        let h = StepHeader::default();
        assert!(decode_row(&h, &row).is_none());
        encode_row(None, 2, &mut row);
        assert!(!is_kind(&row, kind::END));
    }

    #[test]
    fn run_ids() {
        let r = RunId::fresh();
        assert!(r.as_str().starts_with("skyw-"));
        assert_eq!(r.launcher_pid(), Some(std::process::id()));
        assert_eq!(RunId::new(r.as_str()).unwrap(), r);
        assert!(RunId::new("x-1").is_err());
        assert!(RunId::new("skyw/../x").is_err());
        assert!(config(&r, 300).is_ok());
        assert_eq!(agent_index(&agent_name(17)), Some(17));
    }
}
