//! The environment of the truth: gravity (thesis eq. 4–5), density along the orbit
//! (GOST R 25645.166-2004 or exponential, `model::density`), and the aerodynamic force
//! of eq. (6) with the *true* ε, η.

use model::aero::{self, AeroCoeffs, Attitude};
use model::density::DensityField;
pub use model::density::SlowTerms;
use model::frames::OrbitalFrame;
use model::gravity::Gravity;
use model::V3;
use msgs::scenario::Scenario;

/// Everything the propagator needs to evaluate the force on one satellite.
#[derive(Clone, Debug)]
pub struct Environment {
    pub gravity: Gravity,
    pub density: DensityField,
    /// Earth rotation rate when the atmosphere co-rotates, else None.
    pub rotating_atmosphere: Option<f64>,
    /// Aerodynamic forces on at all.
    pub aero: bool,
    /// Sail area over mass S/m, m²/kg.
    pub sail_aom: f64,
    /// Bus cross-section over mass, m²/kg.
    pub body_aom: f64,
    /// The true aerodynamic coefficients.
    pub true_coeffs: AeroCoeffs,
    /// The nominal coefficients the agents plan with.
    pub nominal_coeffs: AeroCoeffs,
}

impl Environment {
    /// Builds the environment of a (validated) scenario.
    pub fn from_scenario(s: &Scenario) -> Environment {
        Environment {
            gravity: s.gravity(),
            density: s.density_field(),
            rotating_atmosphere: s
                .earth
                .rotating_atmosphere
                .then_some(s.earth.rotation_rad_s),
            aero: s.satellite.aero,
            sail_aom: s.satellite.sail_area_m2 / s.satellite.mass_kg,
            body_aom: s.satellite.body_area_m2 / s.satellite.mass_kg,
            true_coeffs: AeroCoeffs {
                epsilon: s.satellite.true_epsilon.unwrap_or(s.satellite.epsilon),
                eta: s.satellite.true_eta.unwrap_or(s.satellite.eta),
            },
            nominal_coeffs: AeroCoeffs {
                epsilon: s.satellite.epsilon,
                eta: s.satellite.eta,
            },
        }
    }

    /// Sun-dependent terms and day of year at simulation time t (s since the epoch).
    pub fn slow_terms(&self, t: f64) -> SlowTerms {
        self.density.slow_terms(t)
    }

    /// Altitude of a position, km (the density model's convention).
    #[inline]
    pub fn altitude_km(&self, r: &V3) -> f64 {
        self.density.altitude_km(r)
    }

    /// True density at position r (ECI), kg/m³.
    #[inline]
    pub fn density_at(&self, slow: &SlowTerms, r: &V3) -> f64 {
        self.density.density(slow, r)
    }

    /// Velocity relative to the air: v − ω_E × r when the atmosphere co-rotates.
    #[inline]
    pub fn air_velocity(&self, r: &V3, v: &V3) -> V3 {
        match self.rotating_atmosphere {
            Some(w) => v - V3::new(-w * r.y, w * r.x, 0.0),
            None => *v,
        }
    }

    /// Aerodynamic acceleration (eq. 6 plus the bus) for a sail attitude given in the
    /// satellite's own orbital frame, with density factor `fluct` applied.
    #[inline]
    pub fn attitude_accel(
        &self,
        slow: &SlowTerms,
        r: &V3,
        v: &V3,
        att: &Attitude,
        fluct: f64,
    ) -> V3 {
        if !self.aero {
            return V3::zeros();
        }
        let rho = self.density_at(slow, r) * fluct;
        let va = self.air_velocity(r, v);
        let f = OrbitalFrame::from_state(&model::frames::Cartesian::new(*r, *v));
        let n = f.to_eci(&att.normal());
        aero::sail_acceleration(&va, &n, rho, self.sail_aom, &self.true_coeffs)
            + aero::body_acceleration(&va, rho, self.body_aom, &self.true_coeffs)
    }

    /// Aerodynamic acceleration (eq. 6 plus the bus) for a sail normal `n` given in ECI
    /// (unit, either face), with density factor `fluct` (the show attitude).
    #[inline]
    pub fn normal_accel(&self, slow: &SlowTerms, r: &V3, v: &V3, n: &V3, fluct: f64) -> V3 {
        if !self.aero {
            return V3::zeros();
        }
        let rho = self.density_at(slow, r) * fluct;
        let va = self.air_velocity(r, v);
        aero::sail_acceleration(&va, n, rho, self.sail_aom, &self.true_coeffs)
            + aero::body_acceleration(&va, rho, self.body_aom, &self.true_coeffs)
    }

    /// The force the air really gives for a force planned with authority `k` and the
    /// nominal coefficients at sail angle θ (see `Actuation::Planned`), OSK, m/s².
    /// Nothing planned (f = 0, or no authority k ≤ 0) gives nothing, as in the
    /// propagator (0 · k_true/0 would be NaN).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn planned_force(
        &self,
        slow: &SlowTerms,
        r: &V3,
        v: &V3,
        f: &V3,
        k: f64,
        theta: f64,
        fluct: f64,
    ) -> V3 {
        if k.is_nan() || k <= 0.0 || f.norm_squared() == 0.0 {
            return V3::zeros();
        }
        let va = self.air_velocity(r, v);
        let k_true = self.density_at(slow, r) * fluct * va.norm_squared() * self.sail_aom;
        let s = k_true / k;
        let ratio = |t: f64, n: f64| if n.abs() > 1e-12 { t / n } else { 1.0 };
        let rx = ratio(
            aero::p(theta, &self.true_coeffs),
            aero::p(theta, &self.nominal_coeffs),
        );
        let rl = ratio(
            aero::g(theta, &self.true_coeffs),
            aero::g(theta, &self.nominal_coeffs),
        );
        V3::new(f.x * s * rx, f.y * s * rl, f.z * s * rl)
    }

    /// Bus drag alone (added to a directly applied force in the "force" actuation).
    #[inline]
    pub fn body_accel(&self, slow: &SlowTerms, r: &V3, v: &V3, fluct: f64) -> V3 {
        if !self.aero || self.body_aom == 0.0 {
            return V3::zeros();
        }
        let rho = self.density_at(slow, r) * fluct;
        let va = self.air_velocity(r, v);
        aero::body_acceleration(&va, rho, self.body_aom, &self.true_coeffs)
    }
}
