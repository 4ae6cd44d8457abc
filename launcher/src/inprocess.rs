//! `skywriter run --in-process`: the world core and every agent's controller in one
//! process (docs/design.md §1). Agents run on worker threads; each agent's computation is
//! independent, so the result does not depend on the thread count. The scenario's
//! `[[faults]]` are carried out on the cores ([`faults`]).

pub mod faults;

use agent::Controller;
use faults::FaultDriver;
use msgs::{Command, Scenario};
use serde_json::{json, Value};
use world::Simulation;

/// Progress callback: (steps done, steps total, fraction of pixels in place).
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64, f64);

/// Observer callback: the simulation after each record (the newest record is the
/// state at time `sim.step · step_s`), and once more after the final one.
pub type Observer<'a> = &'a mut dyn FnMut(&Simulation);

/// Wall time spent in each part of a run, s (for `skywriter bench`; never used by the
/// physics).
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    /// Every agent's navigation estimate (the channel: who hears whom, relative states
    /// of the pairs heard) and command, on the worker threads.
    pub agents: f64,
    /// Metrics and recording.
    pub record: f64,
    /// Propagation of the truth (gravity, density, aerodynamics, integration).
    pub propagate: f64,
}

/// What the in-process run did besides the physics: the faults it carried out.
#[derive(Clone, Debug)]
pub struct RunInfo {
    pub timings: Timings,
    pub faults: FaultDriver,
}

impl RunInfo {
    /// The fault keys of summary.json, as the world process writes them.
    pub fn add_to_summary(&self, summary: &mut Value) {
        if let Value::Object(o) = summary {
            // The agents' faults, with the channel's link faults already there.
            let mut all = self.faults.log.clone();
            if let Some(Value::Array(links)) = o.get("faults") {
                all.extend(links.iter().cloned());
            }
            all.sort_by_key(|f| f["step"].as_u64().unwrap_or(u64::MAX));
            o.insert("faults".into(), Value::Array(all));
            o.insert("missed_commands".into(), json!(self.faults.missed_expected));
            o.insert("missed_by_agent".into(), json!(self.faults.missed_by_agent));
            o.insert("late_by_agent".into(), json!(self.faults.late_by_agent));
            o.insert(
                "late_commands".into(),
                json!(self.faults.late_by_agent.iter().sum::<u64>()),
            );
        }
    }
}

/// Runs a scenario to the end; returns the finished simulation.
pub fn run(s: &Scenario, threads: usize, progress: Progress) -> Result<Simulation, String> {
    run_full(s, threads, progress).map(|(sim, _)| sim)
}

/// [`run`], also timing its parts.
pub fn run_timed(
    s: &Scenario,
    threads: usize,
    progress: Progress,
) -> Result<(Simulation, Timings), String> {
    run_full(s, threads, progress).map(|(sim, i)| (sim, i.timings))
}

/// A hand action on one agent (from the live page, launcher::page): carried out at
/// the next step boundary and answered (`ok` or `err <why>`) on `reply`.
pub struct Manual {
    /// `kill`, `stop`, `cont`, `restart` or `delay`.
    pub op: String,
    pub sat: usize,
    /// `delay`: ms (0 ends the delay).
    pub delay_ms: f64,
    pub reply: std::sync::mpsc::Sender<String>,
}

/// What a live page (or a paced run) does to an in-process run. Neither call may
/// change what the run computes.
pub trait Hooks {
    /// At each step boundary, before the step: the hand actions to carry out now, and
    /// whether the step may start (false: call again after carrying them out — the
    /// clock is paused, or more may come). `faults`: what has been carried out so far.
    fn boundary(&mut self, step: u64, faults: &FaultDriver) -> (Vec<Manual>, bool);
    /// After each record of a step (and after the final one, `last`).
    fn recorded(&mut self, sim: &Simulation, faults: &FaultDriver, last: bool);
}

/// [`run`], with the timings and the faults carried out (`[[faults]]`, see
/// [`faults`]). An agent knows of its peers only what its estimate carries (the world
/// is the channel, docs/links.md), in both modes, so `control.peer_timeout_s` acts the
/// same way in both.
pub fn run_full(
    s: &Scenario,
    threads: usize,
    progress: Progress,
) -> Result<(Simulation, RunInfo), String> {
    run_observed(s, threads, &mut |sim: &Simulation| {
        let frac = sim
            .records
            .last()
            .map(|r| r.image.in_place_frac)
            .unwrap_or(0.0);
        progress(sim.step, sim.n_steps, frac)
    })
}

/// [`run_full`] with an observer that sees the whole simulation after every record
/// (the progress and headlines of `skywriter run`). The agent of a satellite that left
/// the swarm ends (its controller is dropped), as the agent process does.
pub fn run_observed(
    s: &Scenario,
    threads: usize,
    observe: Observer,
) -> Result<(Simulation, RunInfo), String> {
    run_hooked(s, threads, observe, None)
}

/// [`run_observed`] with a live page's (or a paced run's) [`Hooks`].
pub fn run_hooked(
    s: &Scenario,
    threads: usize,
    observe: Observer,
    mut hooks: Option<&mut dyn Hooks>,
) -> Result<(Simulation, RunInfo), String> {
    use std::time::Instant;
    let mut sim = Simulation::new(s)?;
    sim.threads = threads;
    let n = sim.satellites();
    let mut faults = FaultDriver::new(s, n)?;
    let mut agents: Vec<Option<Controller>> = (0..n)
        .map(|k| Some(Controller::from_scenario(s, k, sim.pixels.clone())))
        .collect();
    let mut tm = Timings::default();
    while !sim.done() {
        if let Some(h) = hooks.as_deref_mut() {
            loop {
                let (acts, go) = h.boundary(sim.step, &faults);
                for m in acts {
                    let (answer, ch) = faults.manual(&m.op, m.sat, m.delay_ms, sim.step, sim.t());
                    for &k in &ch.killed {
                        agents[k] = None;
                    }
                    for k in ch.restarted {
                        agents[k] = Some(Controller::from_scenario(s, k, sim.pixels.clone()));
                    }
                    let _ = m.reply.send(answer);
                }
                if go {
                    break;
                }
            }
        }
        let ch = faults.due(sim.step, sim.t());
        for &k in &ch.killed {
            agents[k] = None;
        }
        for k in ch.restarted {
            agents[k] = Some(Controller::from_scenario(s, k, sim.pixels.clone()));
        }
        for (k, a) in agents.iter_mut().enumerate() {
            if a.is_some() && sim.has_left(k) {
                *a = None;
            }
        }
        let t0 = Instant::now();
        let active: Vec<bool> = (0..n).map(|k| faults.computes(k)).collect();
        let mut cmds = step_commands(&mut sim, &mut agents, &active);
        for (k, c) in cmds.iter_mut().enumerate() {
            if c.is_some() && !faults.on_time(k) {
                *c = None;
                faults.late_by_agent[k] += 1;
            }
            if c.is_none() && sim.in_swarm(k) {
                faults.missed_by_agent[k] += 1;
                // As the world process counts: the answers it waits for in vain. It
                // orders a scheduled kill itself and expects nothing from that agent
                // from then on (world::server, `inject`): no missed deadline for it.
                if faults.state[k] != faults::AgentState::Killed {
                    faults.missed_expected += 1;
                }
            }
        }
        let t1 = Instant::now();
        sim.apply(&cmds);
        sim.record();
        if let Some(h) = hooks.as_deref_mut() {
            h.recorded(&sim, &faults, false);
        }
        let t2 = Instant::now();
        if sim.step > 0 {
            observe(&sim);
        }
        let t3 = Instant::now();
        sim.advance();
        let t4 = Instant::now();
        tm.agents += (t1 - t0).as_secs_f64();
        tm.record += (t2 - t1).as_secs_f64();
        tm.propagate += (t4 - t3).as_secs_f64();
    }
    sim.finish();
    observe(&sim);
    if let Some(h) = hooks {
        h.recorded(&sim, &faults, true);
    }
    Ok((
        sim,
        RunInfo {
            timings: tm,
            faults,
        },
    ))
}

/// This step's commands: each separated satellite whose agent is `active` gets its
/// estimate (exactly what the world process publishes: the channel prepares the step,
/// `Simulation::with_estimates`) and answers, one task per agent on `sim.threads`.
pub fn step_commands(
    sim: &mut Simulation,
    agents: &mut [Option<Controller>],
    active: &[bool],
) -> Vec<Option<Command>> {
    sim.with_estimates(agents, |i, a, est| {
        let a = a.as_mut()?;
        if !active.get(i).copied().unwrap_or(true) {
            return None;
        }
        Some(a.command(est))
    })
}
