//! Cluster launch from a carrier (DESIGN §5): the carrier flies a circular orbit
//! (altitude, inclination, RAAN, argument of latitude at t = 0) under gravity alone
//! (its ballistic coefficient is unknown; over the ≈ 20 min of a 55-satellite
//! deployment its drag would move all satellites alike). Satellite k separates at
//! t_k = k·Δt with velocity = carrier velocity + Δv·d (d a unit vector in the carrier's
//! orbital frame) + a Gaussian error σ per axis (seeded).

use crate::environment::Environment;
use crate::propagator::{Actuation, Propagator};
use model::frames::{circular_orbit, Cartesian, OrbitalFrame};
use model::ode::Method;
use model::V3;
use msgs::scenario::Scenario;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// The carrier's ECI state at t = 0.
pub fn carrier_initial(s: &Scenario) -> Cartesian {
    circular_orbit(
        s.earth.mu,
        s.earth.radius_m + s.orbit.altitude_km * 1e3,
        s.orbit.inclination_deg.to_radians(),
        s.orbit.raan_deg.to_radians(),
        s.orbit.arg_latitude_deg.to_radians(),
    )
}

/// Separation times and separated states of `n` satellites. The carrier is
/// integrated from one separation instant to the next with the scenario's method.
pub fn separations(
    s: &Scenario,
    env: &Environment,
    n: usize,
    method: Method,
    max_substep: f64,
) -> Vec<(f64, Cartesian)> {
    let mut carrier_env = env.clone();
    carrier_env.aero = false;
    let prop = Propagator::new(carrier_env, method, max_substep, vec![]);
    let slow = prop.env.slow_terms(0.0);
    let d = V3::from_column_slice(&s.launch.direction).normalize();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.launch.seed);
    let normal = Normal::new(0.0, s.launch.speed_sigma_mps.max(0.0)).expect("sigma >= 0");
    let mut c = carrier_initial(s);
    let mut t = 0.0;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let tk = k as f64 * s.launch.interval_s;
        c = prop.integrate_body(&c, t, tk, &Actuation::Force(V3::zeros()), 1.0, &slow);
        t = tk;
        let f = OrbitalFrame::from_state(&c);
        let mut dv = s.launch.speed_mps * d;
        if s.launch.speed_sigma_mps > 0.0 {
            dv += V3::new(
                normal.sample(&mut rng),
                normal.sample(&mut rng),
                normal.sample(&mut rng),
            );
        }
        out.push((tk, Cartesian::new(c.r, c.v + f.to_eci(&dv))));
    }
    out
}
