//! `skywriter-agent --noop` (`skywriter bench latency`): the agent loop of
//! [`crate::client`] — same services, ports, wake-up wait ([`msgs::wake`], no busy
//! polling) and
//! drain-before-wait — with the controller replaced by nothing: every new estimates
//! sample is answered at once with a [`CommandMsg`] carrying the time stamps. With a
//! spinning [`Wait`] it polls the subscriber before each blocking wait, as the real
//! agent does. `CommandMsg::k` carries how long the agent's previous `notify()` took
//! (ns), for the bench's notify-cost figures.

use crate::client::Woken;
use iceoryx2::prelude::*;
use msgs::ipc::{self, CommandMsg, RunId, EV_HELLO};
use msgs::wait::Wait;
use msgs::wake::Wake;

/// Runs agent `sat` of `n` until the world's last sample ([`ipc::NOOP_END_STEP`]), a termination
/// request, or the world process `world_pid` is gone.
pub fn run(
    run_id: &str,
    sat: usize,
    n: usize,
    world_pid: Option<u32>,
    wait: Wait,
) -> Result<(), String> {
    ipc::quiet_logs();
    let run = RunId::new(run_id)?;
    let cfg = ipc::config(&run, n)?;
    let name = ipc::agent_name(sat);
    let node = ipc::node(&name, &cfg)?;
    // Installs iceoryx2's signal handler: a SIGTERM then interrupts the wait below.
    let _ = node.wait(std::time::Duration::ZERO);
    let est = ipc::estimates_service(&node, &run, n)?;
    let wake = Wake::open(&run)?;
    let cmd = ipc::commands_service(&node, &run, n)?;
    let cmd_ev = ipc::event_service(&node, &run, "commands", n)?;
    let sub = ipc::estimates_subscriber(&est, &name)?;
    let publ = ipc::commands_publisher(&cmd, &name)?;
    let notifier = ipc::notifier(&cmd_ev, &name)?;
    notifier
        .notify_with_custom_event_id(EventId::new(EV_HELLO))
        .map_err(|e| format!("hello: {e:?}"))?;
    let mut last_step: Option<u64> = None;
    let mut last_notify_ns = 0u64;
    loop {
        let seen = wake.step_seq();
        while let Some(smp) = sub
            .receive()
            .map_err(|e| format!("receive estimate: {e:?}"))?
        {
            let t_recv = ipc::monotonic_ns();
            let h = *smp.user_header();
            // Touch the payload as a reader would (its first entry).
            std::hint::black_box(smp.payload().first().map(|e| e.kind));
            drop(smp);
            if h.step == ipc::NOOP_END_STEP {
                return Ok(());
            }
            if last_step.is_some_and(|l| h.step <= l) {
                continue;
            }
            last_step = Some(h.step);
            let m = CommandMsg {
                step: h.step,
                sat: sat as u32,
                t_world_send_ns: h.t_send_ns,
                t_agent_recv_ns: t_recv,
                t_agent_send_ns: ipc::monotonic_ns(),
                k: last_notify_ns as f64,
                ..Default::default()
            };
            publ.send_copy(m)
                .map_err(|e| format!("step {}: send command: {e:?}", h.step))?;
            let t = ipc::monotonic_ns();
            wake.command_sent();
            notifier
                .notify()
                .map_err(|e| format!("step {}: notify world: {e:?}", h.step))?;
            last_notify_ns = ipc::monotonic_ns().saturating_sub(t);
        }
        match crate::client::wait_for_world(&wake, seen, &sub, &wait)? {
            Woken::Continue => continue,
            Woken::Interrupted => {
                if matches!(
                    node.wait(std::time::Duration::ZERO),
                    Err(iceoryx2::node::NodeWaitFailure::TerminationRequest)
                ) {
                    return Ok(());
                }
                continue;
            }
            Woken::Idle => {}
        }
        if world_pid.is_some_and(|pid| !ipc::pid_alive(pid)) {
            return Ok(());
        }
    }
}
