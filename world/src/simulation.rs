//! `Simulation`: the whole truth of a run as a transport-free core — cluster launch,
//! propagation, navigation estimates per agent, actuation of the commands (held
//! between steps), image metrics, recording, and the satellites that leave the swarm.
//! It knows nothing of processes: the in-process driver and the world process feed it
//! commands alike.
//!
//! Leaving the swarm (docs/design.md, Image metrics, "Leaving the swarm"): after each step, a satellite in the
//! swarm whose altitude is below [`REENTRY_KM`] has re-entered, and one whose integrated
//! state is not finite (a NaN or an infinity from a bad command or a broken model) is
//! stopped with the last finite state it had. Either way it leaves the swarm for good:
//! it is no longer integrated, gets no estimate, appears in nobody's estimate, is not
//! recorded in `truth.csv` or the image metrics, and is listed in
//! [`Simulation::departures`] with its time and reason. The run goes on with the others
//! (`sim.stop_on_reentry = true` ends it at the first re-entry instead) and ends early
//! only when no satellite is left. So the world never records a non-finite state.

use crate::channel::{Channel, Outgoing};
use crate::checks::{CommandCheck, Reject, Rejections};
use crate::environment::Environment;
use crate::launch::plan;
use crate::metrics::{image_metrics, image_positions, ImageMetrics};
use crate::propagator::{Actuation, Propagator};
use model::frames::{relative_in_frame, Cartesian, OrbitalFrame, Relative};
use model::reference::{pair_reference, PhaseClock};
use model::V3;
use msgs::scenario::{Actuation as ActuationMode, MissingCommand, Scenario};
use msgs::{Command, Estimate, Peer};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// Altitude below which a satellite has re-entered and leaves the swarm, km.
pub const REENTRY_KM: f64 = 100.0;

/// Why a satellite left the swarm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LeaveReason {
    /// Below [`REENTRY_KM`].
    Reentry,
    /// Its integrated state was not finite; it was stopped at its last finite state.
    NonFinite,
}

impl LeaveReason {
    /// The name in summary.json and the logs.
    pub fn as_str(self) -> &'static str {
        match self {
            LeaveReason::Reentry => "reentry",
            LeaveReason::NonFinite => "non_finite_state",
        }
    }

    /// The reason named by [`LeaveReason::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        [LeaveReason::Reentry, LeaveReason::NonFinite]
            .into_iter()
            .find(|r| r.as_str() == s)
    }
}

/// A satellite that left the swarm: when (the end of the step that took it out), why,
/// and its altitude then (of the last finite state for [`LeaveReason::NonFinite`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Departure {
    pub sat: usize,
    pub step: u64,
    pub t_s: f64,
    pub reason: LeaveReason,
    pub altitude_km: f64,
}

/// What the recorder keeps of one control step (at its start time).
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    pub step: u64,
    pub t_s: f64,
    /// Satellites in the swarm: separated from the carrier and not left (the ones
    /// `image` describes).
    pub separated: usize,
    /// Satellites that have left the swarm by now (re-entered or stopped).
    pub left: usize,
    pub image: ImageMetrics,
    /// Satellites in the swarm whose agent sent a fresh command for this step (alive
    /// and on time): the live swarm.
    pub live: usize,
    /// The image of those satellites alone (centred on them, docs/design.md, Image
    /// metrics): equal to `image` while every agent answers.
    pub image_live: ImageMetrics,
    /// Satellites in the swarm that are not live at this step (no fresh command).
    #[serde(skip)]
    pub not_live: Vec<usize>,
    /// Error of satellite 2 relative to satellite 1 (indices 1 and 0), truth, in OSK of
    /// satellite 1 (thesis fig. 8, 15), m.
    pub pair_error_m: [f64; 3],
    /// Satellite 1's averaged command u (eq. 12), m/s².
    pub u1: [f64; 3],
    /// Satellite 1's wanted force −u after the mapping, m/s².
    pub f_wanted1: [f64; 3],
    /// The force actually applied to satellite 1 at the step start, OSK, m/s².
    pub f_applied1: [f64; 3],
    /// Satellite 1's authority estimate k, m/s².
    pub k1: f64,
    pub alt_mean_km: f64,
    pub alt_min_km: f64,
    pub alt_max_km: f64,
    /// True density at satellite 1, kg/m³.
    pub rho1: f64,
}

fn finite(s: &Cartesian) -> bool {
    s.r.iter().chain(s.v.iter()).all(|x| x.is_finite())
}

/// The truth simulation of a scenario.
pub struct Simulation {
    pub scenario: Scenario,
    pub pixels: Vec<[f64; 2]>,
    pub prop: Propagator,
    pub clock: PhaseClock,
    pub step: u64,
    pub n_steps: u64,
    pub step_s: f64,
    held: Vec<Option<Command>>,
    /// Whether satellite k got a fresh command at the current step.
    fresh: Vec<bool>,
    fluct_state: Vec<f64>,
    fluct: Vec<f64>,
    fluct_rng: ChaCha8Rng,
    /// First re-entry: (time s, satellite).
    pub reentry: Option<(f64, usize)>,
    /// Every satellite that left the swarm, in order (see the module's doc).
    pub departures: Vec<Departure>,
    pub records: Vec<StepRecord>,
    /// Truth rows (t, satellite, state) for every separated satellite at every step.
    pub truth: Vec<(f64, usize, Cartesian)>,
    /// Worker threads for the propagation (results do not depend on it).
    pub threads: usize,
    /// Accumulated aerodynamic Δv of each satellite, m/s (docs/sailing.md), split into
    /// drag = ∫ max(0, −a·v̂_air) dt (the component of the aerodynamic acceleration, sail
    /// plus bus, against the velocity relative to the air) and lift = ∫ |a − (a·v̂_air)
    /// v̂_air| dt (the rest: cross-track and radial). Integrated by the trapezoidal rule
    /// over each control step from the held actuation at the step's start and end
    /// states (satellites separated at the step's start).
    pub dv_drag: Vec<f64>,
    pub dv_lift: Vec<f64>,
    /// The launch plan's seeded separation velocity of each satellite (carrier OSK at
    /// separation, m/s; zero for `launch.plan = "uniform"`) and whether it was clipped.
    pub launch_seeds: Vec<V3>,
    pub launch_clipped: Vec<bool>,
    /// The channel every estimate goes through (`[links]`, docs/links.md).
    pub links: Channel,
    /// The bounds every command is checked against ([`crate::checks`]).
    pub check: CommandCheck,
    /// Commands rejected so far (summary.json `rejected_commands`).
    pub rejected: Rejections,
    /// `[show]`: passes over the sites, what they see, the show attitude's actuation.
    pub show: Option<crate::show::ShowWorld>,
}

/// Drag and lift parts (m/s², see [`Simulation::dv_drag`]) of the aerodynamic
/// acceleration of a satellite in state `s` at time `t` under actuation `act`.
pub fn aero_parts(
    env: &Environment,
    slow: &crate::environment::SlowTerms,
    act: &Actuation,
    fluct: f64,
    t: f64,
    s: &Cartesian,
) -> (f64, f64) {
    let y = model::ode::Y::new(s.r.x, s.r.y, s.r.z, s.v.x, s.v.y, s.v.z);
    let d = crate::propagator::rhs_at(env, slow, act, fluct, t, &y);
    let a = V3::new(d[3], d[4], d[5]) - env.gravity.accel(&s.r);
    let va = env.air_velocity(&s.r, &s.v);
    let vn = va.norm();
    if vn <= 0.0 {
        return (0.0, a.norm());
    }
    let e = va / vn;
    let along = a.dot(&e);
    ((-along).max(0.0), (a - along * e).norm())
}

impl Simulation {
    /// Sets up a (validated) scenario: pixels, launch, propagator.
    pub fn new(s: &Scenario) -> Result<Simulation, String> {
        let pixels = s.pixels().map_err(|e| e.to_string())?;
        let n = pixels.len();
        let env = Environment::from_scenario(s);
        let planned = plan(s, &env, n, s.sim.integrator, s.sim.substep_s);
        let prop = Propagator::new(env, s.sim.integrator, s.sim.substep_s, planned.separations);
        let n_steps = (s.sim.duration_h * 3600.0 / s.sim.step_s).round() as u64;
        Ok(Simulation {
            scenario: s.clone(),
            pixels,
            prop,
            clock: s.phase_clock(),
            step: 0,
            n_steps,
            step_s: s.sim.step_s,
            held: vec![None; n],
            fresh: vec![false; n],
            fluct_state: vec![0.0; n],
            fluct: vec![1.0; n],
            fluct_rng: ChaCha8Rng::seed_from_u64(s.atmosphere.fluctuation_seed),
            reentry: None,
            departures: Vec::new(),
            records: Vec::with_capacity(n_steps as usize + 1),
            truth: Vec::with_capacity((n_steps as usize + 1) * n),
            threads: 1,
            dv_drag: vec![0.0; n],
            dv_lift: vec![0.0; n],
            launch_seeds: planned.seeds,
            launch_clipped: planned.clipped,
            links: Channel::new(
                &s.links,
                s.link_windows(n)?,
                n,
                s.sim.step_s,
                s.control.peer_timeout_s,
            ),
            check: CommandCheck::new(
                n,
                &model::aero::AeroCoeffs {
                    epsilon: s.satellite.epsilon,
                    eta: s.satellite.eta,
                },
                s.control.force_mapping,
            ),
            rejected: Rejections::new(n),
            show: crate::show::ShowWorld::from_scenario(s, n),
        })
    }

    pub fn satellites(&self) -> usize {
        self.pixels.len()
    }

    /// Current simulated time, s.
    pub fn t(&self) -> f64 {
        self.step as f64 * self.step_s
    }

    /// The run is over: every step done, or the first re-entry with
    /// `sim.stop_on_reentry`, or no satellite left in the swarm.
    pub fn done(&self) -> bool {
        self.step >= self.n_steps
            || (self.scenario.sim.stop_on_reentry && self.reentry.is_some())
            || self.departures.len() >= self.satellites()
    }

    /// Indices of the satellites that have separated from the carrier by now
    /// (including those that have left the swarm since).
    pub fn separated(&self) -> Vec<usize> {
        (0..self.satellites())
            .filter(|k| self.prop.bodies[*k].separated)
            .collect()
    }

    /// Whether satellite k is in the swarm: separated and not left.
    pub fn in_swarm(&self, k: usize) -> bool {
        self.prop
            .bodies
            .get(k)
            .is_some_and(|b| b.separated && !b.left)
    }

    /// Whether satellite k has left the swarm (re-entered or stopped).
    pub fn has_left(&self, k: usize) -> bool {
        self.prop.bodies.get(k).is_some_and(|b| b.left)
    }

    /// Indices of the satellites in the swarm.
    pub fn swarm(&self) -> Vec<usize> {
        (0..self.satellites())
            .filter(|k| self.in_swarm(*k))
            .collect()
    }

    /// Navigation estimates of this step, one per satellite in the swarm (None for the
    /// others), as the channel delivers them ([`Simulation::prepare_estimates`]).
    pub fn estimates(&mut self) -> Vec<Option<Estimate>> {
        self.prepare_estimates();
        self.links.current.clone()
    }

    /// Agent i's estimate of this step, once [`Simulation::prepare_estimates`] has run
    /// for it (None before separation, or when the step is not prepared).
    pub fn estimate_of(&self, i: usize) -> Option<Estimate> {
        self.estimate_ref(i).cloned()
    }

    /// [`Simulation::estimate_of`] without the copy.
    pub fn estimate_ref(&self, i: usize) -> Option<&Estimate> {
        if self.links.prepared != Some(self.step) {
            return None;
        }
        self.links.current.get(i)?.as_ref()
    }

    /// Sends this step's packets through the channel and keeps what reaches each agent
    /// (idempotent within a step): who hears whom by the link model (`world::links`:
    /// reach, neighbour cap, broadcast period, seeded loss, link faults, and the
    /// senders' liveness — a satellite is heard only while its agent commands), what
    /// arrives now after `links.latency_steps`, and the step's link metrics. Each
    /// receiver is computed on its own ([`Simulation::outgoing`]), so the result does
    /// not depend on the threads.
    pub fn prepare_estimates(&mut self) {
        if self.links.prepared == Some(self.step) {
            return;
        }
        let (separated, alive) = self.senders();
        let out = self.outgoing_all(&alive);
        let (step, t) = (self.step, self.t());
        self.links.step(step, t, &separated, &alive, out, None);
        self.group_metrics(&alive);
    }

    /// This step's estimates handed to the in-process agents: `f(i, &mut items[i],
    /// estimate of i)` for every satellite in the swarm, on `self.threads` threads; the
    /// channel has prepared the step afterwards ([`Simulation::prepare_estimates`]).
    /// When the channel is perfect and no link fault was ever added
    /// (`Channel::all_hear_all`: every live satellite hears every other one now, with
    /// no latency), a receiver's estimate is its own packets of this step, so each is
    /// made on the task that hands it over and the channel keeps the rows afterwards:
    /// one parallel section per step instead of two with the channel's bookkeeping
    /// between them (on two threads that fork–join and serial part cost the default
    /// run ≈ 10 % of its loop, docs/links.md "Speed"). Otherwise the channel prepares
    /// the step first and `f` gets [`Simulation::estimate_ref`]. The same estimates
    /// either way (a test: `tests/tests/it/links.rs`).
    pub fn with_estimates<A: Send, R: Send>(
        &mut self,
        items: &mut [A],
        f: impl Fn(usize, &mut A, &Estimate) -> Option<R> + Sync,
    ) -> Vec<Option<R>> {
        use rayon::prelude::*;
        let threads = self.threads;
        if self.links.prepared == Some(self.step) || !self.links.all_hear_all() {
            self.prepare_estimates();
            let this = &*self;
            let one = |(i, a): (usize, &mut A)| f(i, a, this.estimate_ref(i)?);
            return if threads <= 1 {
                items.iter_mut().enumerate().map(one).collect()
            } else {
                items.par_iter_mut().enumerate().map(one).collect()
            };
        }
        let (separated, alive) = self.senders();
        let pos = self.positions();
        let (step, t) = (self.step, self.t());
        // What each receiver knows is kept on its task too (`Channel::hear_row`).
        let mut known = std::mem::take(&mut self.links.known);
        let this = &*self;
        let one = |(i, (a, k)): (usize, (&mut A, &mut crate::channel::Known))| {
            let mut o = this.outgoing(i, &pos, &alive);
            let r = match o.own {
                Some(own) => {
                    // As `Channel::step` makes it from this step's row.
                    let est = Estimate {
                        step,
                        t,
                        sat: i,
                        own,
                        peers: std::mem::take(&mut o.packets),
                    };
                    let r = f(i, a, &est);
                    o.packets = est.peers;
                    r
                }
                None => None,
            };
            let fresh = this.links.hear_row(k, &o.packets, step, step);
            (o, r, fresh)
        };
        let done: Vec<(Outgoing, Option<R>, bool)> = if threads <= 1 {
            items
                .iter_mut()
                .zip(known.iter_mut())
                .enumerate()
                .map(one)
                .collect()
        } else {
            items
                .par_iter_mut()
                .zip(known.par_iter_mut())
                .enumerate()
                .map(one)
                .collect()
        };
        self.links.known = known;
        let mut out = Vec::with_capacity(done.len());
        let mut fresh = Vec::with_capacity(done.len());
        let mut rs = Vec::with_capacity(done.len());
        for (o, r, h) in done {
            out.push(o);
            rs.push(r);
            fresh.push(h);
        }
        self.links
            .step(step, t, &separated, &alive, out, Some(fresh));
        self.group_metrics(&alive);
        rs
    }

    /// Which satellites are in the swarm (those that left neither send nor receive)
    /// and which of them are heard at this step ([`Channel::alive`]).
    fn senders(&self) -> (Vec<bool>, Vec<bool>) {
        let separated: Vec<bool> = (0..self.satellites()).map(|k| self.in_swarm(k)).collect();
        let alive = self.links.alive(self.step, &separated, &self.fresh);
        (separated, alive)
    }

    /// Each satellite's position while it is in the swarm (the link model's input).
    fn positions(&self) -> Vec<Option<V3>> {
        (0..self.satellites())
            .map(|k| self.in_swarm(k).then_some(self.prop.bodies[k].state.r))
            .collect()
    }

    /// [`Simulation::outgoing`] of every satellite, on `self.threads` threads.
    pub fn outgoing_all(&self, alive: &[bool]) -> Vec<Outgoing> {
        let pos = self.positions();
        let one = |i: usize| self.outgoing(i, &pos, alive);
        let n = self.satellites();
        if self.threads <= 1 {
            (0..n).map(one).collect()
        } else {
            use rayon::prelude::*;
            (0..n).into_par_iter().map(one).collect()
        }
    }

    /// What receiver i gets sent at this step: the senders it tracks, the packets of
    /// those that broadcast now and are not lost — each the sender's relative state in
    /// OSK_i, truth plus Gaussian noise (`[navigation]`) — and its own ECI state
    /// estimate. Each (step, receiver) draws its noise from its own seeded stream
    /// (the packets in sender order, then its own state), so nothing depends on the
    /// order or the threads the receivers are computed on.
    pub fn outgoing(&self, i: usize, pos: &[Option<V3>], alive: &[bool]) -> Outgoing {
        if !self.in_swarm(i) {
            return Outgoing::default();
        }
        let step = self.step;
        let cfg = &self.links.cfg;
        // Everyone hears everyone: the senders are the live satellites but i, and the
        // graph is not kept (the channel knows it is complete).
        let all = self.links.all_hear_all();
        let tracked = if all {
            Vec::new()
        } else {
            crate::links::tracked(i, pos, alive, cfg, |a, b| self.links.blocked(step, a, b))
        };
        let nav = &self.scenario.navigation;
        let (sp, sv) = (nav.position_sigma_m, nav.velocity_sigma_mps);
        let noisy = sp > 0.0 || sv > 0.0;
        // splitmix-style mixing of (seed, step, agent) into one stream seed.
        // (Seeded only when there is noise to draw: a perfect estimate needs no stream.)
        let mut rng = noisy.then(|| {
            ChaCha8Rng::seed_from_u64(
                nav.seed
                    ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ (i as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9),
            )
        });
        let mut noise = |sigma: f64| -> V3 {
            let Some(rng) = rng.as_mut().filter(|_| sigma != 0.0) else {
                return V3::zeros();
            };
            let mut g = || -> f64 { StandardNormal.sample(rng) };
            V3::new(g(), g(), g()) * sigma
        };
        let si = self.prop.bodies[i].state;
        let f = OrbitalFrame::from_state(&si);
        let mut out = Outgoing {
            packets: Vec::with_capacity(if all { pos.len() } else { tracked.len() }),
            ..Default::default()
        };
        let bodies = &self.prop.bodies;
        let sigmas = noisy.then_some((sp, sv));
        if all {
            // Every live satellite but i broadcasts now and nothing is lost.
            for (j, p) in pos.iter().enumerate() {
                if j != i && p.is_some() && alive[j] {
                    let rel = measured(&f, &si, &bodies[j].state, sigmas, &mut noise);
                    out.packets.push(Peer { sat: j, rel });
                }
            }
            out.sent = out.packets.len() as u64;
        } else {
            for &j in &tracked {
                if !crate::links::broadcasts(j, step, cfg.period_steps) {
                    continue;
                }
                out.sent += 1;
                if crate::links::lost(cfg.seed, step, i, j, cfg.loss) {
                    out.lost += 1;
                    continue;
                }
                let rel = measured(&f, &si, &bodies[j].state, sigmas, &mut noise);
                out.packets.push(Peer { sat: j, rel });
            }
        }
        out.own = Some(if noisy {
            Cartesian::new(si.r + noise(sp), si.v + noise(sv))
        } else {
            si
        });
        out.tracked = tracked;
        out
    }

    /// The image of each component of this step's communication graph on its own
    /// (each centred on its own centroid, docs/design.md §7): the fraction of the nodes in
    /// components of two or more within half a spacing of their pixel (a lone
    /// satellite forms no image and counts as out of place), and the median 3-D error
    /// over those components' members. Stored in the step's [`crate::channel::LinkRecord`].
    fn group_metrics(&mut self, alive: &[bool]) {
        let labels = &self.links.labels;
        let count = labels
            .iter()
            .filter(|l| **l != usize::MAX)
            .max()
            .map_or(0, |m| m + 1);
        let mut groups: Vec<Vec<(usize, Cartesian)>> = vec![Vec::new(); count];
        for (k, l) in labels.iter().enumerate() {
            if *l != usize::MAX && alive[k] {
                groups[*l].push((k, self.prop.bodies[k].state));
            }
        }
        let t = self.t();
        let half = 0.5 * self.scenario.image.spacing_m;
        let mut errors: Vec<f64> = Vec::new();
        let mut in_place = 0usize;
        for g in groups.iter().filter(|g| g.len() >= 2) {
            let (act, des, _) = image_positions(g, &self.pixels, &self.clock, t);
            for (a, d) in act.iter().zip(&des) {
                let e = a - d;
                if (e.x * e.x + e.y * e.y).sqrt() <= half {
                    in_place += 1;
                }
                errors.push(e.norm());
            }
        }
        let nodes = alive.iter().filter(|a| **a).count();
        errors.sort_by(f64::total_cmp);
        if let Some(r) = self.links.records.last_mut() {
            r.groups_in_place_frac = in_place as f64 / nodes.max(1) as f64;
            r.groups_median_m = crate::metrics::percentile(&errors, 0.5);
        }
    }

    /// Takes this step's commands, entry k for satellite k. Each is checked first
    /// ([`crate::checks`]: its step and satellite, finite values, an attitude, a
    /// plausible k, a force the sail can make); a rejected one is counted in
    /// [`Simulation::rejected`] and treated as missing. A satellite without a fresh
    /// command flies by `sim.missing_command`.
    pub fn apply(&mut self, cmds: &[Option<Command>]) {
        self.fresh.iter_mut().for_each(|f| *f = false);
        for (k, c) in cmds.iter().enumerate() {
            if let Some(c) = c {
                match self.check_command(k, c) {
                    Ok(()) => {
                        self.held[k] = Some(*c);
                        self.fresh[k] = true;
                    }
                    Err(why) => {
                        self.rejected.count(k, why);
                    }
                }
            }
        }
    }

    /// Checks a command for satellite `slot` at the current step ([`crate::checks`]).
    pub fn check_command(&self, slot: usize, c: &Command) -> Result<(), Reject> {
        self.check.check(self.step, slot, c)
    }

    /// Counts a command rejected before [`Simulation::apply`] (the world process's wire
    /// checks); returns the count of that reason so far.
    pub fn reject(&mut self, sat: usize, why: Reject) -> u64 {
        self.rejected.count(sat, why)
    }

    /// Whether satellite k got a fresh command at the current step.
    pub fn is_fresh(&self, k: usize) -> bool {
        self.fresh.get(k).copied().unwrap_or(false)
    }

    /// The command satellite k's sail holds (its last one), if any.
    pub fn held_command(&self, k: usize) -> Option<&Command> {
        self.held.get(k)?.as_ref()
    }

    fn actuation(&self, k: usize) -> Actuation {
        if !self.fresh[k] && self.scenario.sim.missing_command == MissingCommand::EdgeOn {
            // The safe attitude: least drag, no lift.
            return Actuation::Attitude(model::aero::Attitude::EDGE_ON);
        }
        if let Some(a) = self
            .show
            .as_ref()
            .and_then(|s| s.actuation(self.held[k].as_ref(), self.t()))
        {
            return a;
        }
        match (self.scenario.control.actuation, &self.held[k]) {
            (ActuationMode::Force, Some(c)) => Actuation::Planned {
                force: c.force,
                k: c.k,
                theta: c.attitude.theta,
            },
            (ActuationMode::Force, None) => Actuation::Force(V3::zeros()),
            (ActuationMode::Attitude, Some(c)) => Actuation::Attitude(c.attitude),
            (ActuationMode::Attitude, None) => Actuation::default(),
        }
    }

    /// Records the state at the current step (call after `apply`).
    pub fn record(&mut self) {
        let t = self.t();
        let live = self.swarm();
        let states: Vec<(usize, Cartesian)> = live
            .iter()
            .map(|k| (*k, self.prop.bodies[*k].state))
            .collect();
        for (k, s) in &states {
            self.truth.push((t, *k, *s));
        }
        let image = image_metrics(
            &states,
            &self.pixels,
            &self.clock,
            t,
            self.scenario.image.spacing_m,
        );
        let live_states: Vec<(usize, Cartesian)> = states
            .iter()
            .copied()
            .filter(|(k, _)| self.fresh[*k])
            .collect();
        let not_live: Vec<usize> = live.iter().copied().filter(|k| !self.fresh[*k]).collect();
        let image_live = if live_states.len() == states.len() {
            image.clone()
        } else {
            image_metrics(
                &live_states,
                &self.pixels,
                &self.clock,
                t,
                self.scenario.image.spacing_m,
            )
        };
        let env = &self.prop.env;
        let slow = env.slow_terms(t);
        let alts: Vec<f64> = states.iter().map(|(_, s)| env.altitude_km(&s.r)).collect();
        let b0 = &self.prop.bodies[0].state;
        let mut pair_error_m = [0.0; 3];
        if live.contains(&0) && live.contains(&1) {
            let rel = relative_in_frame(
                &OrbitalFrame::from_state(b0),
                b0,
                &self.prop.bodies[1].state,
            );
            let ph = self.clock.phase(
                t,
                &crate::metrics::centroid(&states.iter().map(|s| s.1).collect::<Vec<_>>()),
            );
            let des: Relative = pair_reference(self.pixels[0], self.pixels[1], &ph);
            let e = rel.p - des.p;
            pair_error_m = [e.x, e.y, e.z];
        }
        let c0 = self.held[0].unwrap_or_default();
        let f_applied = match self.actuation(0) {
            Actuation::Force(f) => f,
            Actuation::Planned { force, k, theta } => {
                env.planned_force(&slow, &b0.r, &b0.v, &force, k, theta, self.fluct[0])
            }
            Actuation::Attitude(a) => {
                let fr = OrbitalFrame::from_state(b0);
                fr.to_local(&env.attitude_accel(&slow, &b0.r, &b0.v, &a, self.fluct[0]))
            }
            Actuation::Track(tr) => {
                let fr = OrbitalFrame::from_state(b0);
                let n = tr.normal(&b0.r, t).unwrap_or_else(|| fr.e2());
                fr.to_local(&env.normal_accel(&slow, &b0.r, &b0.v, &n, self.fluct[0]))
            }
        };
        let n = alts.len() as f64;
        let (alt_min_km, alt_max_km) = if alts.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            (
                alts.iter().cloned().fold(f64::INFINITY, f64::min),
                alts.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        self.records.push(StepRecord {
            step: self.step,
            t_s: t,
            separated: live.len(),
            left: self.departures.len(),
            image,
            live: live_states.len(),
            image_live,
            not_live,
            pair_error_m,
            u1: [c0.u.x, c0.u.y, c0.u.z],
            f_wanted1: [c0.force.x, c0.force.y, c0.force.z],
            f_applied1: [f_applied.x, f_applied.y, f_applied.z],
            k1: c0.k,
            alt_mean_km: alts.iter().sum::<f64>() / n,
            alt_min_km,
            alt_max_km,
            rho1: env.density_at(&slow, &b0.r) * self.fluct[0],
        });
    }

    /// Integrates one control step with the held commands, measures the aerodynamic Δv,
    /// draws the next density fluctuations, and takes out of the swarm the satellites
    /// that re-entered or whose state is no longer finite (see the module's doc).
    pub fn advance(&mut self) {
        let acts: Vec<Actuation> = (0..self.satellites()).map(|k| self.actuation(k)).collect();
        let show_before = crate::show::snapshot(self);
        let t1 = (self.step + 1) as f64 * self.step_s;
        let t0 = self.t();
        // The states before the step (a satellite whose integration fails is stopped at
        // its own; one that separates in this step at its separation state) and the
        // aerodynamic parts of those in the swarm.
        let prev: Vec<Cartesian> = self.prop.bodies.iter().map(|b| b.state).collect();
        let before: Vec<Option<(f64, f64)>> = {
            let slow = self.prop.env.slow_terms(t0);
            (0..self.satellites())
                .map(|k| {
                    self.in_swarm(k).then(|| {
                        aero_parts(&self.prop.env, &slow, &acts[k], self.fluct[k], t0, &prev[k])
                    })
                })
                .collect()
        };
        self.prop
            .advance_parallel(t1, &acts, &self.fluct, self.threads);
        self.step += 1;
        let t = self.t();
        // Non-finite states: stopped at the last finite state, out of the swarm.
        for (k, before) in prev.iter().enumerate() {
            let b = &self.prop.bodies[k];
            if b.separated && !b.left && !finite(&b.state) {
                self.prop.bodies[k].state = *before;
                self.leave(k, LeaveReason::NonFinite, t);
            }
        }
        {
            let slow = self.prop.env.slow_terms(t1);
            let dt = t1 - t0;
            for (k, b0) in before.iter().enumerate() {
                if let Some((d0, l0)) = b0 {
                    if self.prop.bodies[k].left {
                        continue;
                    }
                    let s1 = self.prop.bodies[k].state;
                    let (d1, l1) =
                        aero_parts(&self.prop.env, &slow, &acts[k], self.fluct[k], t1, &s1);
                    self.dv_drag[k] += 0.5 * (d0 + d1) * dt;
                    self.dv_lift[k] += 0.5 * (l0 + l1) * dt;
                }
            }
        }
        crate::show::observe(self, show_before, &acts);
        let a = &self.scenario.atmosphere;
        if a.fluctuation_sigma > 0.0 {
            let phi = if a.fluctuation_tau_s > 0.0 {
                (-self.step_s / a.fluctuation_tau_s).exp()
            } else {
                0.0
            };
            for k in 0..self.fluct.len() {
                let xi: f64 = StandardNormal.sample(&mut self.fluct_rng);
                self.fluct_state[k] =
                    phi * self.fluct_state[k] + (1.0 - phi * phi).sqrt() * a.fluctuation_sigma * xi;
                self.fluct[k] = (1.0 + self.fluct_state[k]).max(0.0);
            }
        }
        for k in self.swarm() {
            if self.prop.env.altitude_km(&self.prop.bodies[k].state.r) < REENTRY_KM {
                self.leave(k, LeaveReason::Reentry, t);
            }
        }
    }

    /// Takes satellite k out of the swarm at time `t_s` (see the module's doc).
    fn leave(&mut self, k: usize, reason: LeaveReason, t_s: f64) {
        let b = &mut self.prop.bodies[k];
        b.left = true;
        let altitude_km = self.prop.env.altitude_km(&b.state.r);
        self.departures.push(Departure {
            sat: k,
            step: self.step,
            t_s,
            reason,
            altitude_km,
        });
        if reason == LeaveReason::Reentry && self.reentry.is_none() {
            self.reentry = Some((t_s, k));
        }
        self.held[k] = None;
        self.fresh[k] = false;
    }

    /// One whole step: take the commands, record, integrate.
    pub fn step_with(&mut self, cmds: &[Option<Command>]) {
        self.apply(cmds);
        self.record();
        self.advance();
    }

    /// Records the final state (after the last step).
    pub fn finish(&mut self) {
        self.prepare_estimates();
        self.record();
    }
}

/// Sender j's state relative to receiver i, as i measures it: the truth in i's orbital
/// frame (`relative_in_frame`, docs/design.md §2) plus Gaussian noise of σ = `sigmas`
/// (position, velocity) when there is noise. A function of its own, inlined into the
/// receiver's loop: as a closure shared by both of the loop's branches it was not
/// inlined and cost as much again as the frame transformation itself.
#[inline(always)]
fn measured(
    f: &OrbitalFrame,
    si: &Cartesian,
    sj: &Cartesian,
    sigmas: Option<(f64, f64)>,
    noise: &mut impl FnMut(f64) -> V3,
) -> Relative {
    let mut rel = relative_in_frame(f, si, sj);
    if let Some((sp, sv)) = sigmas {
        rel.p += noise(sp);
        rel.v += noise(sv);
    }
    rel
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Six satellites at 130 km in a dense exponential atmosphere, with a 1 m² bus
    /// always facing the flow: they fall below 100 km within hours, at different times
    /// (launch velocity errors of 5 m/s give them orbits kilometres apart).
    fn falling(extra: &[&str]) -> Scenario {
        let mut sets: Vec<String> = [
            "orbit.altitude_km=130",
            "sim.duration_h=12",
            "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
            "atmosphere.model=exponential",
            "atmosphere.rho0_kgm3=2e-10",
            "atmosphere.h0_km=130",
            "atmosphere.scale_km=10",
            "satellite.body_area_m2=1",
            "launch.speed_sigma_mps=5",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        sets.extend(extra.iter().map(|s| s.to_string()));
        Scenario::from_toml_str("name = \"falling\"\n", "test", &sets).unwrap()
    }

    /// Steps with no commands (sails edge-on) until `stop` says so or the run is done.
    fn run_until(sim: &mut Simulation, stop: impl Fn(&Simulation) -> bool) {
        let none = vec![None; sim.satellites()];
        while !sim.done() && !stop(sim) {
            sim.step_with(&none);
        }
    }

    #[test]
    fn a_reentered_satellite_leaves_the_swarm_and_the_run_goes_on() {
        let mut sim = Simulation::new(&falling(&[])).unwrap();
        run_until(&mut sim, |s| !s.departures.is_empty());
        let d = sim.departures[0];
        assert_eq!(d.reason, LeaveReason::Reentry);
        assert!(d.altitude_km < REENTRY_KM, "{d:?}");
        assert_eq!(sim.reentry, Some((d.t_s, d.sat)));
        assert_eq!(d.t_s, sim.t());
        assert!(!sim.done(), "one re-entry ended the run");
        // No longer integrated: its state stays as it was.
        let frozen = sim.prop.bodies[d.sat].state;
        let others = sim.swarm();
        assert!(!others.contains(&d.sat) && !others.is_empty());
        // In no estimate: none of its own, in nobody's peers.
        let est = sim.estimates();
        assert!(est[d.sat].is_none());
        for e in est.iter().flatten() {
            assert!(e.peers.iter().all(|p| p.sat != d.sat));
            assert_eq!(e.peers.len(), others.len() - 1);
        }
        let rows_before = sim.truth.iter().filter(|r| r.1 == d.sat).count();
        sim.step_with(&vec![None; 6]);
        sim.step_with(&vec![None; 6]);
        assert_eq!(sim.prop.bodies[d.sat].state, frozen);
        // Not recorded any more, and not in the image.
        assert_eq!(
            sim.truth.iter().filter(|r| r.1 == d.sat).count(),
            rows_before
        );
        let r = sim.records.last().unwrap();
        assert_eq!(
            (r.separated, r.left, r.image.n),
            (others.len(), sim.departures.len(), others.len())
        );
        // The run ends when nobody is left, before its 12 h.
        run_until(&mut sim, |_| false);
        assert_eq!(sim.departures.len(), 6);
        assert!(sim.step < sim.n_steps, "{} of {}", sim.step, sim.n_steps);
        assert!(sim
            .departures
            .iter()
            .all(|d| d.reason == LeaveReason::Reentry));
    }

    #[test]
    fn stop_on_reentry_ends_the_run_at_the_first() {
        let mut sim = Simulation::new(&falling(&["sim.stop_on_reentry=true"])).unwrap();
        run_until(&mut sim, |_| false);
        assert!(sim.done());
        assert!(!sim.departures.is_empty());
        assert_eq!(sim.t(), sim.departures[0].t_s);
        assert!(sim.departures.len() < 6);
    }

    #[test]
    fn a_non_finite_state_stops_the_satellite_and_is_never_recorded() {
        // A satellite put (finitely) at the centre of the Earth: gravity μ r/|r|³
        // overflows and its integrated state is NaN.
        let mut sim = Simulation::new(&falling(&["sim.duration_h=1"])).unwrap();
        run_until(&mut sim, |s| s.swarm().len() == 6);
        let bad = model::V3::new(1e-200, 0.0, 0.0);
        sim.prop.bodies[2].state.r = bad;
        sim.step_with(&vec![None; 6]);
        assert_eq!(sim.departures.len(), 1, "{:?}", sim.departures);
        let d = sim.departures[0];
        assert_eq!((d.sat, d.reason), (2, LeaveReason::NonFinite));
        assert_eq!(sim.reentry, None);
        // Stopped at its last (finite) state.
        assert_eq!(sim.prop.bodies[2].state.r, bad);
        assert!(!sim.in_swarm(2) && sim.estimates()[2].is_none());
        run_until(&mut sim, |_| false);
        sim.finish();
        assert_eq!(sim.step, sim.n_steps, "the others fly on");
        // Nothing non-finite in the truth or the records.
        assert!(sim.truth.iter().all(|(_, _, s)| s
            .r
            .iter()
            .chain(s.v.iter())
            .all(|x| x.is_finite())));
        assert!(sim.records.iter().all(|r| {
            let m = &r.image;
            [m.rms_m, m.max_m, m.median_m, r.alt_mean_km, r.rho1]
                .iter()
                .all(|x| x.is_finite())
        }));
        assert!(sim
            .dv_drag
            .iter()
            .chain(&sim.dv_lift)
            .all(|x| x.is_finite()));
    }
}
