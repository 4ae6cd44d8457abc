//! `skywriter run --in-process`: the world core and every agent's controller in one
//! process (DESIGN §1). Agents run on worker threads; each agent's computation is
//! independent, so the result does not depend on the thread count.

use agent::Controller;
use msgs::{Command, Scenario};
use world::Simulation;

/// Progress callback: (steps done, steps total, fraction of pixels in place).
pub type Progress<'a> = &'a mut dyn FnMut(u64, u64, f64);

/// Wall time spent in each part of a run, s (for `skywriter bench`; never used by the
/// physics).
#[derive(Clone, Copy, Debug, Default)]
pub struct Timings {
    /// Every agent's navigation estimate (relative states of all pairs) and command,
    /// computed together per agent on the worker threads.
    pub agents: f64,
    /// Metrics and recording.
    pub record: f64,
    /// Propagation of the truth (gravity, density, aerodynamics, integration).
    pub propagate: f64,
}

/// Runs a scenario to the end; returns the finished simulation.
pub fn run(s: &Scenario, threads: usize, progress: Progress) -> Result<Simulation, String> {
    run_timed(s, threads, progress).map(|(sim, _)| sim)
}

/// [`run`], also timing its parts.
pub fn run_timed(
    s: &Scenario,
    threads: usize,
    progress: Progress,
) -> Result<(Simulation, Timings), String> {
    use std::time::Instant;
    let mut sim = Simulation::new(s)?;
    sim.threads = threads;
    let mut agents: Vec<Controller> = (0..sim.satellites())
        .map(|k| Controller::from_scenario(s, k, sim.pixels.clone()))
        .collect();
    let mut tm = Timings::default();
    while !sim.done() {
        let t0 = Instant::now();
        let cmds = step_commands(&sim, &mut agents, threads);
        let t1 = Instant::now();
        sim.apply(&cmds);
        sim.record();
        let t2 = Instant::now();
        sim.advance();
        let t3 = Instant::now();
        tm.agents += (t1 - t0).as_secs_f64();
        tm.record += (t2 - t1).as_secs_f64();
        tm.propagate += (t3 - t2).as_secs_f64();
        let frac = sim
            .records
            .last()
            .map(|r| r.image.in_place_frac)
            .unwrap_or(0.0);
        progress(sim.step, sim.n_steps, frac);
    }
    sim.finish();
    Ok((sim, tm))
}

/// This step's commands: each separated satellite's agent gets its estimate
/// (`Simulation::estimate_of`, exactly what the world process publishes) and answers,
/// estimate and command in one task per agent (one parallel region per step).
pub fn step_commands(
    sim: &Simulation,
    agents: &mut [Controller],
    threads: usize,
) -> Vec<Option<Command>> {
    let live = sim.separated();
    let one = |(i, a): (usize, &mut Controller)| -> Option<Command> {
        if !sim.prop.bodies[i].separated {
            return None;
        }
        Some(a.command(&sim.estimate_of(i, &live)))
    };
    if threads <= 1 {
        return agents.iter_mut().enumerate().map(one).collect();
    }
    use rayon::prelude::*;
    agents.par_iter_mut().enumerate().map(one).collect()
}
