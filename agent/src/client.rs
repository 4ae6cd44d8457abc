//! The agent process of the processes mode (binary `skywriter-agent`): one
//! [`Controller`] answering the world's estimates over iceoryx2 (see [`msgs::ipc`]).
//!
//! The agent sleeps on the run's wake-up word ([`msgs::wake`]: one `FUTEX_WAIT`, no
//! busy polling; an idle agent uses no CPU), drains the estimates subscriber after every
//! wake-up (until it has answered a step: then it waits at once, the word it read before
//! the drain tells it of anything newer), answers each new step that carries an
//! estimate for it — checked and decoded in one pass into one reused buffer
//! ([`Inbox::check_into`]) — and exits when its row of a sample says the run is over for its satellite
//! ([`ipc::kind::END`]) or that its satellite has left the swarm
//! ([`ipc::kind::LEFT`]), on a terminating signal, or — checked on every idle timeout
//! of [`AGENT_IDLE_CHECK`] — when the world process is gone. Any process of the run's
//! user can bump the wake-up word or notify an event; that only wakes the agent, only
//! the world publishes samples.
//!
//! Every sample is checked first ([`crate::checks`]): estimates only from the world's
//! publisher (pinned by `--world-pid`), with this protocol's version and N, the next
//! step, a well-formed row and plausible finite states. What is dropped is counted (and
//! reported in every command: `rejected_estimates`) and logged, rate-limited; it never
//! ends the agent. The agent reads nothing else: what it knows of its peers is what
//! its row carries (the world is the channel, docs/links.md), so a peer that stops
//! commanding stops being heard and is forgotten after `control.peer_timeout_s`
//! ([`crate::peers`]).
//!
//! Signals: the agent's handler ([`crate::signals`], the same signals as iceoryx2's,
//! checked with one relaxed load per step) catches SIGTERM, SIGINT, SIGQUIT, SIGABRT,
//! SIGUSR1, SIGPROF and SIGVTALRM; the agent then leaves cleanly (its node's files go)
//! and ends by the same signal again ([`AgentEnd::Signal`]), so that the launcher sees,
//! records and can restart an agent ended by anyone's signal exactly like one that was
//! killed.
//! SIGCONT (after a SIGSTOP) and the other caught signals only interrupt a wait.
//!
//! A `delay` entry of the scenario's `[[faults]]` for this satellite makes it answer
//! `delay_ms` late while the step's simulated time is in the window
//! ([`Scenario::delay_ms_at`]). With `sim.wait = "spin"` it polls the estimates
//! subscriber for up to `sim.spin_us` before each blocking wait ([`msgs::wait`]).

use crate::checks::{worth_logging, EstReject, Got, Inbox};
use crate::Controller;
use iceoryx2::prelude::*;
use msgs::ipc::{self, CommandMsg, RunId, AGENT_IDLE_CHECK, AGENT_START_TIMEOUT, EV_HELLO};
use msgs::scenario::FaultAction;
use msgs::wait::Wait;
use msgs::wake::{Wake, Woke};
use msgs::{Estimate, Scenario};
use std::path::PathBuf;
use std::time::Instant;

/// Options of `skywriter-agent`.
#[derive(Clone, Debug)]
pub struct AgentArgs {
    /// The satellite this agent controls (index into the scenario's pixels).
    pub sat: usize,
    /// The run id (service-name and file prefix).
    pub run_id: String,
    /// The resolved scenario (written by the launcher).
    pub scenario: PathBuf,
    /// The world's pid, if known: a cheap liveness check (else iceoryx2's node state).
    pub world_pid: Option<u32>,
    /// Test hook: exit with status 3 on receiving this step.
    pub exit_at_step: Option<u64>,
    /// Test hook (a buggy agent): before each command, send one corrupted copy of it
    /// ([`bad_command`]); the world must reject every one and take the genuine one.
    pub bad_commands: bool,
}

/// How an agent ended (all normal ends; errors are `Err`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgentEnd {
    /// The world announced the end of the run.
    WorldFinished,
    /// The world process disappeared.
    WorldGone,
    /// SIGTERM or SIGINT (the no-op agent of the latency bench).
    Terminated,
    /// A signal that ends the process (its number): the caller ends by it again.
    Signal(i32),
    /// The `exit_at_step` test hook fired.
    TestExit,
    /// Its satellite left the swarm (re-entered or stopped) at this step: the world
    /// marked its row [`ipc::kind::LEFT`].
    LeftSwarm(u64),
}

pub use crate::signals::ending_signal;

/// A signal caught since the last call that should end the agent: one relaxed load
/// ([`crate::signals`]).
fn caught_signal() -> Option<i32> {
    crate::signals::take_ending()
}

/// How many kinds of corruption [`bad_command`] cycles through.
pub const BAD_KINDS: u64 = 20;

/// The test hook's corrupted copy of command `m` at `step` (kind `step % BAD_KINDS`),
/// and whether it is sent after the genuine one (a duplicate) instead of before.
pub fn bad_command(m: &CommandMsg, step: u64, n: usize) -> (CommandMsg, bool) {
    let mut b = *m;
    let mut after = false;
    match step % BAD_KINDS {
        0 => b.force[0] = f64::NAN,
        1 => b.force[1] = f64::INFINITY,
        2 => b.force[0] = -1e3,
        3 => b.theta = f64::INFINITY,
        4 => b.theta = f64::NEG_INFINITY,
        5 => b.theta = -0.1,
        6 => b.theta = 2.0,
        7 => b.phi = f64::NAN,
        8 => b.phi = 100.0,
        9 => b.k = 1e-300,
        10 => b.k = f64::NAN,
        11 => b.k = -1.0,
        12 => b.k = 1e30,
        13 => b.u[2] = f64::NAN,
        14 => b.averaged = 1000,
        15 => b.step = m.step + 1,
        16 => b.step = u64::MAX,
        17 => b.sat = (n + 5) as u32,
        18 => b.sat = ((m.sat as usize + 1) % n) as u32,
        _ => after = true,
    }
    (b, after)
}

/// The world's state as seen through the estimates publisher: None when there is no
/// publisher, else whether its node is alive.
fn world_alive(est: &ipc::EstimatesService, cfg: &Config, pid: Option<u32>) -> Option<bool> {
    if let Some(pid) = pid {
        return Some(msgs::ipc::pid_alive(pid));
    }
    let mut ids = Vec::new();
    est.dynamic_config().list_publishers(|d| {
        ids.push(d.node_id);
        CallbackProgression::Continue
    });
    if ids.is_empty() {
        return None;
    }
    Some(ids.into_iter().any(|id| {
        !matches!(
            Node::<ipc::Ipc>::state_of(cfg, id),
            Ok(Some(NodeState::Dead(_))) | Ok(None)
        )
    }))
}

/// What one wait for the world ended with.
pub(crate) enum Woken {
    /// A sample may be there (spin found one, a wake-up): drain and wait again.
    Continue,
    /// A signal interrupted the wait (e.g. the SIGCONT after a SIGSTOP, or a
    /// SIGTERM): check it, drain and wait again.
    Interrupted,
    /// [`AGENT_IDLE_CHECK`] passed without a wake-up: time to check on the world.
    Idle,
}

/// Waits for the world: `sim.wait`'s spin on the estimates subscriber first
/// ([`Wait::spin_until`]), then the run's wake-up word ([`msgs::wake`]) while it still
/// holds `seen` (read before the last drain) for at most [`AGENT_IDLE_CHECK`] (no busy
/// polling: the agent sleeps in `FUTEX_WAIT`). Shared by the real and the no-op agent.
pub(crate) fn wait_for_world(
    wake: &Wake,
    seen: u32,
    sub: &ipc::EstimatesSubscriber,
    wait: &Wait,
) -> Result<Woken, String> {
    if wait.spin_until(None, || {
        sub.has_samples()
            .map_err(|e| format!("poll estimates: {e:?}"))
    })? {
        return Ok(Woken::Continue);
    }
    Ok(match wake.wait_step(seen, AGENT_IDLE_CHECK) {
        Woke::Woken => Woken::Continue,
        Woke::Interrupted => Woken::Interrupted,
        Woke::TimedOut => Woken::Idle,
    })
}

/// Counts what one agent dropped, by kind, and logs it rate-limited.
struct Dropped {
    sat: usize,
    estimates: u32,
    by_estimate: [u64; EstReject::ALL.len()],
}

impl Dropped {
    fn estimate(&mut self, why: EstReject, step: u64) {
        self.estimates = self.estimates.saturating_add(1);
        let i = EstReject::ALL.iter().position(|r| *r == why).unwrap_or(0);
        self.by_estimate[i] += 1;
        if worth_logging(self.by_estimate[i]) {
            eprintln!(
                "skywriter-agent {}: dropped an estimates sample (step {step}): {} ({} so far)",
                self.sat,
                why.as_str(),
                self.by_estimate[i]
            );
        }
    }
}

/// The publisher of `s` that speaks for the world: the one of process `pid` when
/// known, else the only one (first seen).
fn world_publisher<P: IceoryxSend + std::fmt::Debug + ?Sized, H: std::fmt::Debug + ZeroCopySend>(
    s: &iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Ipc, P, H>,
    pid: Option<u32>,
) -> Option<u128> {
    match pid {
        Some(pid) => ipc::publisher_of(s, pid),
        None => ipc::publishers(s).first().map(|p| p.id),
    }
}

/// Whether anyone but the world listens to the commands event (a relay's bridge, a
/// tool such as `iox2`): the world itself sleeps on the arrivals word
/// ([`msgs::wake`]) during the steps and never reads the event there, so the agent
/// notifies it only for such listeners. The listeners are looked at again whenever
/// their number changes (one atomic load per step); without the world's pid every
/// listener counts as another.
struct Outside {
    listeners: Option<usize>,
    others: bool,
}

impl Outside {
    fn others(&mut self, ev: &ipc::EventService, world_pid: Option<u32>) -> bool {
        let dc = ev.dynamic_config();
        let now = dc.number_of_listeners();
        if self.listeners != Some(now) {
            self.listeners = Some(now);
            let mut others = false;
            dc.list_listeners(|l| {
                let pid = l.node_id.pid::<ipc::Ipc>().ok().map(|p| p.value());
                let world = world_pid.is_some_and(|w| pid == Some(w as i32))
                    && l.listener_name.as_str() == "world";
                others |= !world;
                CallbackProgression::Continue
            });
            self.others = others;
        }
        self.others
    }
}

/// Runs one agent until the run ends.
pub fn run(a: &AgentArgs) -> Result<AgentEnd, String> {
    // The signal handler first (iceoryx2's, then the agent's own over it,
    // `crate::signals`): a SIGTERM while the ports are being made is caught, and the
    // agent leaves cleanly at the check below, instead of dying by the default action
    // with its files left behind.
    crate::signals::install()?;
    if let Some(sig) = caught_signal() {
        return Ok(AgentEnd::Signal(sig));
    }
    ipc::quiet_logs();
    let s = Scenario::from_file(&a.scenario, &[]).map_err(|e| e.to_string())?;
    let pixels = s.pixels().map_err(|e| e.to_string())?;
    let n = pixels.len();
    if a.sat >= n {
        return Err(format!(
            "--sat {}: the scenario has {n} satellites (0..{})",
            a.sat,
            n.saturating_sub(1)
        ));
    }
    let sat = a.sat;
    let mut ctrl = Controller::from_scenario(&s, sat, pixels);
    let n_steps = msgs::limits::steps(&s) as u64;
    let mut inbox = Inbox::new(sat, n, s.sim.step_s, n_steps);
    // The estimate of each step is decoded into this one buffer.
    let mut est_buf = Estimate {
        step: 0,
        t: 0.0,
        sat,
        own: model::frames::Cartesian::new(model::V3::zeros(), model::V3::zeros()),
        peers: Vec::with_capacity(n),
    };
    // Whether the scenario delays this satellite's answers at all.
    let delays = s
        .faults
        .iter()
        .any(|f| f.sat == sat && f.action == FaultAction::Delay);
    let mut outside = Outside {
        listeners: None,
        others: true,
    };
    let mut dropped = Dropped {
        sat,
        estimates: 0,
        by_estimate: [0; EstReject::ALL.len()],
    };
    let run = RunId::new(&a.run_id)?;
    let cfg = ipc::config(&run, n)?;
    let name = ipc::agent_name(sat);
    let node = ipc::node_with(&name, &cfg, SignalHandlingMode::Disabled)?;
    let est = ipc::estimates_service(&node, &run, n)?;
    let wake = Wake::open(&run)?;
    let cmd = ipc::commands_service(&node, &run, n)?;
    let cmd_ev = ipc::event_service(&node, &run, "commands", n)?;
    let sub = ipc::estimates_subscriber(&est, &name)?;
    let publ = ipc::commands_publisher(&cmd, &name)?;
    let notifier = ipc::notifier(&cmd_ev, &name)?;
    let mut world_est: Option<u128> = None;
    // A signal caught while the ports were made (SIGTERM, SIGINT, …: the handler
    // installed at the start) is not lost.
    if let Some(sig) = caught_signal() {
        return Ok(AgentEnd::Signal(sig));
    }
    // All its ports exist: wake the world's start-up gate.
    notifier
        .notify_with_custom_event_id(EventId::new(EV_HELLO))
        .map_err(|e| format!("hello: {e:?}"))?;

    // The same strategy as the world's (same scenario, same machine).
    let (wait, _) = Wait::resolve(s.sim.wait, s.sim.spin_us, n, msgs::wait::cores());
    let t0 = Instant::now();
    let mut seen_world = false;
    loop {
        if let Some(sig) = caught_signal() {
            return Ok(AgentEnd::Signal(sig));
        }
        // The wake-up word before the drain: a sample sent after this read changes it,
        // and the wait below then returns at once.
        let seen = wake.step_seq();
        // Drain before blocking: a sample may have arrived with its wake-up consumed.
        while let Some(smp) = sub
            .receive()
            .map_err(|e| format!("receive estimate: {e:?}"))?
        {
            let t_recv = ipc::monotonic_ns();
            let h = *smp.user_header();
            let from = smp.header().publisher_id().value();
            if world_est.is_none() {
                world_est = world_publisher(&est, a.world_pid);
            }
            if world_est != Some(from) {
                drop(smp);
                dropped.estimate(EstReject::Publisher, h.step);
                continue;
            }
            seen_world = true;
            let rows = smp.payload();
            let verdict =
                inbox.check_into(&h, rows.len(), ipc::sample_row(rows, n, sat), &mut est_buf);
            drop(smp);
            let got = match verdict {
                Err(why) => {
                    dropped.estimate(why, h.step);
                    continue;
                }
                Ok(Got::End) => return Ok(AgentEnd::WorldFinished),
                Ok(Got::Left) => return Ok(AgentEnd::LeftSwarm(h.step)),
                Ok(g) => g,
            };
            if a.exit_at_step == Some(h.step) {
                return Ok(AgentEnd::TestExit);
            }
            if got != Got::Estimate {
                continue;
            }
            // A `delay` fault of the scenario: answer this step `delay_ms` late (the
            // world has moved on by then and discards the answer as late).
            let delay_ms = if delays { s.delay_ms_at(sat, h.t) } else { 0.0 };
            if delay_ms > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(delay_ms / 1000.0));
            }
            let c = ctrl.command(&est_buf);
            let mut m = CommandMsg::from_command(&c);
            m.t_world_send_ns = h.t_send_ns;
            m.t_agent_recv_ns = t_recv;
            m.rejected_estimates = dropped.estimates;
            let bad = a.bad_commands.then(|| bad_command(&m, h.step, n));
            if let Some((b, false)) = &bad {
                publ.send_copy(*b)
                    .map_err(|e| format!("step {}: send command: {e:?}", h.step))?;
            }
            m.t_agent_send_ns = ipc::monotonic_ns();
            publ.send_copy(m)
                .map_err(|e| format!("step {}: send command: {e:?}", h.step))?;
            if let Some((_, true)) = &bad {
                publ.send_copy(m)
                    .map_err(|e| format!("step {}: send command: {e:?}", h.step))?;
            }
            // Wake the world when this completes its step; the iceoryx2 event only
            // for other listeners (`Outside`).
            wake.command_sent();
            if outside.others(&cmd_ev, a.world_pid) {
                notifier
                    .notify()
                    .map_err(|e| format!("step {}: notify world: {e:?}", h.step))?;
            }
            // Answered: straight to the wait. A newer sample cannot be in the
            // subscriber unless the world published after `seen` was read, and then
            // the wait returns at once (one `receive()` per step instead of two).
            break;
        }
        match wait_for_world(&wake, seen, &sub, &wait)? {
            // A SIGTERM is seen at the top of the loop (caught_signal).
            Woken::Continue | Woken::Interrupted => continue,
            Woken::Idle => {}
        }
        match world_alive(&est, &cfg, a.world_pid) {
            Some(true) => seen_world = true,
            Some(false) => return Ok(AgentEnd::WorldGone),
            None if seen_world => return Ok(AgentEnd::WorldGone),
            None if t0.elapsed() > AGENT_START_TIMEOUT => {
                return Err(format!(
                    "no world appeared within {} s",
                    AGENT_START_TIMEOUT.as_secs()
                ))
            }
            None => {}
        }
    }
}
