//! The truth propagator: N satellites under point-mass + J2 gravity and the
//! aerodynamic force, each sail's command held constant over a control step
//! (docs/design.md §1, data flow step 3). Each satellite is integrated on its own (no forces
//! between satellites) with a fixed-step Runge–Kutta method over equal substeps; a
//! satellite that separates inside a step is integrated from its exact separation
//! instant.

use crate::environment::{Environment, SlowTerms};
use model::aero::Attitude;
use model::frames::{Cartesian, OrbitalFrame};
use model::ode::{self, Method, Y};
use model::V3;

/// What acts on a satellite's sail during a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Actuation {
    /// A force per unit mass (m/s²) given in the satellite's orbital frame, applied as
    /// it is (the thesis's simulation, `control.actuation = "force"`).
    Force(V3),
    /// A sail attitude in the satellite's orbital frame; the force is eq. (6) with the
    /// true flow (`control.actuation = "attitude"`).
    Attitude(Attitude),
    /// The agent's wanted force per unit mass in its orbital frame, planned with its
    /// authority estimate `k` and the nominal ε, η (`control.actuation = "force"`, the
    /// thesis's simulation). What the air really gives scales with the truth:
    /// f = f_wanted · (k_true / k) · [p_true(θ)/p(θ), g_true(θ)/g(θ), g_true(θ)/g(θ)],
    /// k_true = ρ_true v² S/m with the true (fluctuating) density, θ the published
    /// attitude. With exact knowledge this is the wanted force itself.
    Planned { force: V3, k: f64, theta: f64 },
    /// The show attitude (`[show]`, `mode = "fly"`): the sail normal follows the
    /// bisector of the Sun and a site through the step; the force is eq. (6) with the
    /// true flow, whatever `control.actuation` says (`crate::show::Track`).
    Track(crate::show::Track),
}

impl Default for Actuation {
    fn default() -> Self {
        Actuation::Attitude(Attitude::EDGE_ON)
    }
}

/// One satellite of the truth.
#[derive(Clone, Debug)]
pub struct Body {
    /// Current ECI state (valid once separated).
    pub state: Cartesian,
    /// Separation time from the carrier, s.
    pub t_sep: f64,
    /// Has the satellite left the carrier (by the current time)?
    pub separated: bool,
    /// Has it left the swarm (re-entered, or its state stopped being finite)? It is
    /// then no longer integrated: its state stays the last one it had in the swarm.
    pub left: bool,
}

/// N satellites and their environment.
#[derive(Clone, Debug)]
pub struct Propagator {
    pub env: Environment,
    pub method: Method,
    pub max_substep: f64,
    pub bodies: Vec<Body>,
    pub t: f64,
}

/// Right-hand side ẏ = f(t, y) for one satellite (thesis eq. 4 with eq. 5–6).
/// Always inlined: the integrator calls it at every stage, and (with the show's
/// time-dependent [`rhs_at`] beside it) the compiler otherwise keeps it a call.
#[inline(always)]
pub fn rhs(env: &Environment, slow: &SlowTerms, act: &Actuation, fluct: f64, y: &Y) -> Y {
    let r = V3::new(y[0], y[1], y[2]);
    let v = V3::new(y[3], y[4], y[5]);
    let mut a = env.gravity.accel(&r);
    match act {
        Actuation::Force(f) => {
            if f.x != 0.0 || f.y != 0.0 || f.z != 0.0 {
                let fr = OrbitalFrame::from_state(&Cartesian::new(r, v));
                a += fr.to_eci(f);
            }
            a += env.body_accel(slow, &r, &v, fluct);
        }
        Actuation::Attitude(att) => a += env.attitude_accel(slow, &r, &v, att, fluct),
        Actuation::Planned { force, k, theta } => {
            if env.aero && *k > 0.0 && force.norm_squared() > 0.0 {
                let fr = OrbitalFrame::from_state(&Cartesian::new(r, v));
                a += fr.to_eci(&env.planned_force(slow, &r, &v, force, *k, *theta, fluct));
            }
            a += env.body_accel(slow, &r, &v, fluct);
        }
        // Needs the time: see `rhs_at`; without it the sail is taken edge-on.
        Actuation::Track(_) => a += env.body_accel(slow, &r, &v, fluct),
    }
    Y::new(v.x, v.y, v.z, a.x, a.y, a.z)
}

/// [`rhs`] at time `t` (s since the epoch), which the show attitude needs: its normal
/// turns with the site through the step.
#[inline]
pub fn rhs_at(
    env: &Environment,
    slow: &SlowTerms,
    act: &Actuation,
    fluct: f64,
    t: f64,
    y: &Y,
) -> Y {
    let Actuation::Track(tr) = act else {
        return rhs(env, slow, act, fluct, y);
    };
    let r = V3::new(y[0], y[1], y[2]);
    let v = V3::new(y[3], y[4], y[5]);
    let mut a = env.gravity.accel(&r);
    match tr.normal(&r, t) {
        Some(n) => a += env.normal_accel(slow, &r, &v, &n, fluct),
        None => a += env.body_accel(slow, &r, &v, fluct),
    }
    Y::new(v.x, v.y, v.z, a.x, a.y, a.z)
}

impl Propagator {
    /// Satellites with their separation times and states at separation.
    pub fn new(
        env: Environment,
        method: Method,
        max_substep: f64,
        launches: Vec<(f64, Cartesian)>,
    ) -> Self {
        let bodies = launches
            .into_iter()
            .map(|(t_sep, state)| Body {
                state,
                t_sep,
                separated: t_sep <= 0.0,
                left: false,
            })
            .collect();
        Propagator {
            env,
            method,
            max_substep,
            bodies,
            t: 0.0,
        }
    }

    /// Integrates one body from `t0` to `t1` with equal substeps of at most
    /// `max_substep`.
    pub fn integrate_body(
        &self,
        state: &Cartesian,
        t0: f64,
        t1: f64,
        act: &Actuation,
        fluct: f64,
        slow: &SlowTerms,
    ) -> Cartesian {
        let span = t1 - t0;
        if span <= 0.0 {
            return *state;
        }
        let n = (span / self.max_substep - 1e-9).ceil().max(1.0) as usize;
        let env = &self.env;
        let y0 = state.to_vec6();
        // Only the show attitude needs the time; the others get the time-free right-hand
        // side, so that their integration is compiled on its own (it inlines `rhs`).
        let y1 = if let Actuation::Track(_) = act {
            let mut f = |t: f64, y: &Y| rhs_at(env, slow, act, fluct, t, y);
            ode::integrate(self.method, &mut f, t0, &y0, t1, n)
        } else {
            let mut f = |_t: f64, y: &Y| rhs(env, slow, act, fluct, y);
            ode::integrate(self.method, &mut f, t0, &y0, t1, n)
        };
        Cartesian::from_vec6(&y1)
    }

    /// Advances every satellite to `t1` with the given per-satellite actuation and
    /// density factors (held over the step). Satellites separating in (t, t1] start
    /// at their separation instant; satellites that have left the swarm stay as they are.
    pub fn advance(&mut self, t1: f64, acts: &[Actuation], fluct: &[f64]) {
        self.advance_parallel(t1, acts, fluct, 1)
    }

    /// [`Propagator::advance`], on rayon's worker threads when `threads > 1`
    /// (satellites are independent, so the result is bit-identical either way).
    pub fn advance_parallel(&mut self, t1: f64, acts: &[Actuation], fluct: &[f64], threads: usize) {
        let t0 = self.t;
        let slow = self.env.slow_terms(t0);
        let one = |k: usize| -> Option<Cartesian> {
            let b = &self.bodies[k];
            if b.t_sep > t1 || b.left {
                return None;
            }
            let start = b.t_sep.max(t0);
            let act = acts.get(k).copied().unwrap_or_default();
            let fl = fluct.get(k).copied().unwrap_or(1.0);
            Some(self.integrate_body(&b.state, start, t1, &act, fl, &slow))
        };
        let n = self.bodies.len();
        let out: Vec<Option<Cartesian>> = if threads <= 1 {
            (0..n).map(one).collect()
        } else {
            use rayon::prelude::*;
            (0..n).into_par_iter().map(one).collect()
        };
        for (b, s) in self.bodies.iter_mut().zip(out) {
            if let Some(s) = s {
                b.state = s;
                b.separated = true;
            }
        }
        self.t = t1;
    }
}
