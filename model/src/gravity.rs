//! Gravity: point mass and the J2 zonal harmonic (thesis eq. 4–5).

use crate::V3;
use serde::{Deserialize, Serialize};

/// Earth's gravity field as the thesis models it; constants come from the scenario
/// (thesis: μ = 3.986e14 m³/s², J2 = 1082.23e-6, R_E = 6.4e6 m).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gravity {
    pub mu: f64,
    pub j2: f64,
    pub radius: f64,
    /// Include the J2 term (false: point mass only).
    pub use_j2: bool,
}

impl Gravity {
    /// Point-mass acceleration, thesis eq. (4): −μ r / r³.
    pub fn point_mass(&self, r: &V3) -> V3 {
        let r2 = r.norm_squared();
        -self.mu / (r2 * r2.sqrt()) * r
    }

    /// J2 acceleration, thesis eq. (5): δ/r⁵ · [x(5z²/r² − 1), y(5z²/r² − 1), z(5z²/r² − 3)],
    /// δ = (3/2) J2 μ R_E².
    pub fn j2_accel(&self, r: &V3) -> V3 {
        let r2 = r.norm_squared();
        let delta = 1.5 * self.j2 * self.mu * self.radius * self.radius;
        let k = delta / (r2 * r2 * r2.sqrt());
        let s = 5.0 * r.z * r.z / r2;
        V3::new(
            k * r.x * (s - 1.0),
            k * r.y * (s - 1.0),
            k * r.z * (s - 3.0),
        )
    }

    /// Total gravitational acceleration (eq. 4 plus eq. 5 when enabled).
    pub fn accel(&self, r: &V3) -> V3 {
        if self.use_j2 {
            self.point_mass(r) + self.j2_accel(r)
        } else {
            self.point_mass(r)
        }
    }

    /// Specific potential energy matching [`Gravity::accel`]:
    /// U = −μ/r + (μ J2 R² / (2 r³)) (3 sin²φ − 1), sin φ = z/r
    /// (the degree-2 zonal term of the geopotential, −μ/r · [1 − J2 (R/r)² P₂(sin φ)]).
    pub fn potential(&self, r: &V3) -> f64 {
        let rn = r.norm();
        let mut u = -self.mu / rn;
        if self.use_j2 {
            let s = r.z / rn;
            u += self.mu * self.j2 * self.radius * self.radius / (2.0 * rn.powi(3))
                * (3.0 * s * s - 1.0);
        }
        u
    }

    /// Secular nodal regression rate of a near-circular orbit (first-order J2 theory):
    /// dΩ/dt = −(3/2) n J2 (R/a)² cos i / (1 − e²)², n = sqrt(μ/a³).
    pub fn nodal_rate(&self, a: f64, inc: f64, e: f64) -> f64 {
        let n = (self.mu / a.powi(3)).sqrt();
        -1.5 * n * self.j2 * (self.radius / a).powi(2) * inc.cos() / (1.0 - e * e).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn g() -> Gravity {
        Gravity {
            mu: 3.986e14,
            j2: 1082.23e-6,
            radius: 6.4e6,
            use_j2: true,
        }
    }

    #[test]
    fn acceleration_is_minus_gradient_of_potential() {
        // Central differences of U reproduce the analytic acceleration (eq. 4-5).
        let g = g();
        let r = V3::new(3.1e6, -4.2e6, 4.4e6);
        let h = 1.0;
        let mut num = V3::zeros();
        for k in 0..3 {
            let mut rp = r;
            let mut rm = r;
            rp[k] += h;
            rm[k] -= h;
            num[k] = -(g.potential(&rp) - g.potential(&rm)) / (2.0 * h);
        }
        assert_relative_eq!(num, g.accel(&r), max_relative = 1e-7);
    }

    #[test]
    fn j2_weakens_gravity_over_the_pole_and_strengthens_it_over_the_equator() {
        // Closed forms of eq. (5): over the pole the J2 term is +3 J2 (R/r)² of the
        // point-mass term, pointing outward; over the equator −(3/2) J2 (R/r)², inward.
        let g = g();
        let k = 1082.23e-6 * (6.4e6f64 / 6.75e6).powi(2);
        let pole = V3::new(0.0, 0.0, 6.75e6);
        let a = g.j2_accel(&pole);
        assert!(a.z > 0.0);
        assert_relative_eq!(
            a.norm() / g.point_mass(&pole).norm(),
            3.0 * k,
            max_relative = 1e-12
        );
        let eq = V3::new(6.75e6, 0.0, 0.0);
        let a = g.j2_accel(&eq);
        assert!(a.x < 0.0);
        assert_relative_eq!(
            a.norm() / g.point_mass(&eq).norm(),
            1.5 * k,
            max_relative = 1e-12
        );
    }
}
