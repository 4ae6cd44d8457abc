//! `skywriter-world --noop` (`skywriter bench latency`): the processes
//! mode's services, quality of service, start-up gate and lockstep step loop with the
//! physics replaced by nothing, so that only the messaging is measured.
//!
//! Per step: loan one estimates sample of `payload` bytes (entries of [`RelState`],
//! zero-filled), stamp CLOCK_MONOTONIC, send, wake the agents ([`msgs::wake`]) and
//! notify [`EV_DATA`](ipc::EV_DATA) for outside listeners; then gather one command per
//! agent exactly as [`crate::server`] does (drain the subscriber, otherwise sleep on
//! the arrivals word until the last agent wakes it or the deadline — never a
//! busy poll; with [`NoopArgs::wait`] spinning, the same [`Wait::spin_until`] poll as
//! the server's before each blocking wait). Steps below `warmup` are not recorded. At
//! the end: [`EV_END`], `latency.json` and `latency.csv` ([`Latency`]) in `out`; the
//! json also has the cost of the world's and the agents' `notify()` calls (`notify`).

use crate::server::{raise_nofile, Latency};
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use msgs::ipc::{self, RelState, RunId, StepHeader, EV_END};
use msgs::wait::Wait;
use msgs::wake::{Wake, Woke};
use serde_json::json;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Options of `skywriter-world --noop`.
#[derive(Clone, Debug)]
pub struct NoopArgs {
    pub run_id: String,
    /// Number of agents N.
    pub agents: usize,
    /// Recorded steps (after the warm-up).
    pub steps: u64,
    /// Warm-up steps, not recorded.
    pub warmup: u64,
    /// Bytes of each estimates sample (rounded up to whole 56-byte entries).
    pub payload: usize,
    /// Per-step deadline, ms.
    pub deadline_ms: f64,
    pub startup_timeout_s: f64,
    /// Directory for latency.json / latency.csv.
    pub out: PathBuf,
    /// Wait strategy of the gather (as `sim.wait`, resolved by the caller).
    pub wait: Wait,
}

fn terminated(node: &Node<ipc::Ipc>) -> bool {
    matches!(
        node.wait(Duration::ZERO),
        Err(NodeWaitFailure::TerminationRequest)
    )
}

fn wait_err(e: ListenerWaitError) -> Result<(), String> {
    match e {
        ListenerWaitError::InterruptSignal => Ok(()),
        e => Err(format!("waiting for commands: {e:?}")),
    }
}

/// Entries of [`RelState`] carrying `payload` bytes (at least 1).
pub fn entries(payload: usize) -> usize {
    payload.div_ceil(std::mem::size_of::<RelState>()).max(1)
}

/// Runs the no-op world and writes latency.json / latency.csv.
pub fn run(a: &NoopArgs) -> Result<(), String> {
    raise_nofile();
    ipc::quiet_logs();
    let run = RunId::new(&a.run_id)?;
    let n = a.agents.max(1);
    let len = entries(a.payload);
    let cfg = ipc::config(&run, n)?;
    let node = ipc::node("world", &cfg)?;
    let est = ipc::estimates_service(&node, &run, n)?;
    let est_ev = ipc::event_service(&node, &run, "estimates", n)?;
    let cmd = ipc::commands_service(&node, &run, n)?;
    let cmd_ev = ipc::event_service(&node, &run, "commands", n)?;
    let cmd_listener = ipc::listener(&cmd_ev, "world")?;
    let wake = Wake::open(&run)?;
    let cmd_sub = ipc::commands_subscriber(&cmd)?;
    // As ipc::estimates_publisher, with `len` entries instead of N·N.
    let est_pub = est
        .publisher_builder()
        .initial_max_slice_len(len)
        .allocation_strategy(AllocationStrategy::Static)
        .max_loaned_samples(1)
        .override_sample_preallocation(move |worst| {
            let bytes = len * std::mem::size_of::<RelState>();
            worst.min((ipc::ESTIMATE_SEGMENT_BYTES / bytes).max(8))
        })
        .create()
        .map_err(|e| format!("estimates publisher: {e:?}"))?;
    let est_notifier = ipc::notifier(&est_ev, "world")?;

    let t_gate = Instant::now();
    let timeout = Duration::from_secs_f64(a.startup_timeout_s.max(0.1));
    loop {
        if terminated(&node) {
            return Err("terminated while waiting for the agents".into());
        }
        let c = crate::server::fully_connected(&est, &est_ev, &cmd, &cmd_ev, n)
            .into_iter()
            .filter(|ok| *ok)
            .count();
        if c == n {
            break;
        }
        if t_gate.elapsed() >= timeout {
            return Err(format!("{c} of {n} agents connected within {timeout:?}"));
        }
        while cmd_sub
            .receive()
            .map_err(|e| format!("commands: {e:?}"))?
            .is_some()
        {}
        cmd_listener
            .timed_wait(|_| {}, Duration::from_millis(50))
            .map(|_| ())
            .or_else(wait_err)?;
    }
    let startup_s = t_gate.elapsed().as_secs_f64();

    let deadline = Duration::from_secs_f64(a.deadline_ms / 1000.0);
    let mut lat = Latency::new();
    let mut missed = 0u64;
    let mut got_k = vec![false; n];
    // Cost of notify() (ns): the world's per step, the agents' (CommandMsg::k).
    let mut notify_world = crate::server::Latency::new().round_trip;
    let mut send_world = crate::server::Latency::new().round_trip;
    let mut notify_agent = crate::server::Latency::new().round_trip;
    let total = a.warmup + a.steps;
    let t_loop = Instant::now();
    for step in 0..total {
        if terminated(&node) {
            return Err(format!("terminated at step {step}"));
        }
        let record = step >= a.warmup;
        let sample = match est_pub.loan_slice_uninit(len) {
            Ok(x) => x,
            Err(_) => {
                node.try_cleanup_dead_nodes();
                est_pub
                    .loan_slice_uninit(len)
                    .map_err(|e| format!("step {step}: loan: {e:?}"))?
            }
        };
        let mut sample = sample.write_from_fn(|_| RelState::default());
        let arrived = wake.arrivals();
        wake.expect(arrived, n as u32);
        let t_send = ipc::monotonic_ns();
        *sample.user_header_mut() = StepHeader {
            step,
            t: 0.0,
            t_send_ns: t_send,
            n: n as u32,
            version: ipc::PROTOCOL_VERSION,
        };
        sample
            .send()
            .map_err(|e| format!("step {step}: send: {e:?}"))?;
        let t_sent = ipc::monotonic_ns();
        wake.publish_step();
        est_notifier
            .notify()
            .map_err(|e| format!("step {step}: notify: {e:?}"))?;
        if record {
            send_world.saturating_record(t_sent.saturating_sub(t_send));
            notify_world.saturating_record(ipc::monotonic_ns().saturating_sub(t_sent));
        }
        got_k.iter_mut().for_each(|g| *g = false);
        let mut got = 0usize;
        let t_deadline = Instant::now() + deadline;
        loop {
            let seen = wake.arrivals();
            while let Some(smp) = cmd_sub
                .receive()
                .map_err(|e| format!("step {step}: receive: {e:?}"))?
            {
                let m = *smp.payload();
                drop(smp);
                let recv = ipc::monotonic_ns();
                let k = m.sat as usize;
                if m.step == step && k < n && !got_k[k] {
                    got_k[k] = true;
                    got += 1;
                    if record {
                        lat.record(&m, recv);
                        if m.k > 0.0 {
                            notify_agent.saturating_record(m.k as u64);
                        }
                    }
                }
            }
            if got >= n {
                if record {
                    lat.step_gather
                        .saturating_record(ipc::monotonic_ns().saturating_sub(t_send));
                }
                break;
            }
            let now = Instant::now();
            if now >= t_deadline {
                missed += (n - got) as u64;
                break;
            }
            let ready = a.wait.spin_until(Some(t_deadline), || {
                cmd_sub
                    .has_samples()
                    .map_err(|e| format!("step {step}: poll: {e:?}"))
            })?;
            if ready {
                continue;
            }
            wake.expect(seen, (n - got) as u32);
            if wake.wait_arrivals(seen, t_deadline - now) == Woke::Interrupted && terminated(&node)
            {
                return Err(format!("terminated at step {step}"));
            }
        }
    }
    let loop_s = t_loop.elapsed().as_secs_f64();
    // The last sample (step `NOOP_END_STEP`) ends the agents; the end event the listeners.
    if let Ok(sample) = est_pub.loan_slice_uninit(len) {
        let mut sample = sample.write_from_fn(|_| RelState::default());
        *sample.user_header_mut() = StepHeader {
            step: ipc::NOOP_END_STEP,
            n: n as u32,
            version: ipc::PROTOCOL_VERSION,
            ..Default::default()
        };
        let _ = sample.send();
        wake.publish_step();
    }
    let _ = est_notifier.notify_with_custom_event_id(EventId::new(EV_END));
    let mut js = lat.to_json();
    if let serde_json::Value::Object(o) = &mut js {
        o.insert(
            "run".into(),
            json!({
                "agents": n, "steps": a.steps, "warmup": a.warmup,
                "payload_bytes": len * std::mem::size_of::<RelState>(),
                "missed_commands": missed, "startup_s": startup_s,
                "loop_s": loop_s, "steps_per_s": total as f64 / loop_s.max(1e-9),
                "spin_us": a.wait.spin.map(|d| d.as_secs_f64() * 1e6),
            }),
        );
        // How long the world's send() and notify() and the agents' notify() take.
        o.insert(
            "notify".into(),
            json!({
                "world_send": Latency::percentiles_us(&send_world),
                "world_notify": Latency::percentiles_us(&notify_world),
                "agent_notify": Latency::percentiles_us(&notify_agent),
            }),
        );
    }
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    let p = a.out.join("latency.json");
    let text = serde_json::to_string_pretty(&js).map_err(|e| e.to_string())?;
    std::fs::write(&p, text + "\n").map_err(|e| format!("{}: {e}", p.display()))?;
    let p = a.out.join("latency.csv");
    std::fs::write(&p, lat.to_csv()).map_err(|e| format!("{}: {e}", p.display()))
}
