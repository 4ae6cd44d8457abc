//! From the averaged command u_i to a force a sail can (or cannot) make, and the sail
//! attitude (thesis sec. 2.4, eq. 22; docs/design.md §4).
//!
//! Agent i wants f_i = −u_i. One sail at authority k = ρ v² S/m reaches only the
//! surface {k p(θ) e1 + k g(θ)(cos φ e2 + sin φ e3)}, with p ≤ 0 (drag only
//! decelerates) and g ≤ 0: the lateral force points along −(cos φ, sin φ).

use model::aero::{self, AeroCoeffs, Attitude};
use model::V3;

/// One sail's reachable set per unit authority k (eq. 6 with e_v = e1), tabulated once:
/// the maxima |p(π/2)|, max|g| and a grid of (θ, p(θ), |g(θ)|) for the nearest-force
/// search.
#[derive(Clone, Debug)]
pub struct Sail {
    pub coeffs: AeroCoeffs,
    /// max|p| = |p(π/2)|.
    pub p_max: f64,
    /// max|g| on [0, π/2].
    pub g_max: f64,
    table: Vec<(f64, f64, f64)>,
}

/// Grid intervals of the θ table.
const GRID: usize = 96;

impl Sail {
    pub fn new(coeffs: AeroCoeffs) -> Self {
        let h = std::f64::consts::FRAC_PI_2 / GRID as f64;
        let table = (0..=GRID)
            .map(|i| {
                let t = i as f64 * h;
                (t, aero::p(t, &coeffs), aero::g(t, &coeffs).abs())
            })
            .collect();
        Self {
            coeffs,
            p_max: aero::p(std::f64::consts::FRAC_PI_2, &coeffs).abs(),
            g_max: aero::g(aero::theta_max_lift(&coeffs), &coeffs).abs(),
            table,
        }
    }

    /// The thesis rule, eq. (22), as docs/design.md §4 restates its garbled print: saturate the
    /// along-track part, scale the lateral part down to its maximum keeping its
    /// direction, and apply nothing when u_x ≤ 0 (the wanted force would push forward):
    /// * u_x ≤ 0 → f = 0;
    /// * otherwise f = −[min(u_x, u_max^x), s·u_y, s·u_z], s = min(1, u_max^yz / |u_yz|),
    ///
    /// with u_max^x = k max|p| = k |p(π/2)| and u_max^yz = k max|g|. (The print's first
    /// case, f = −[u_max^x, 0, 0] when u_x > u_max^x, would drop the lateral part whenever
    /// the along-track part saturates — with the thesis's weights almost always — and
    /// leave the cross-track motion uncontrolled; [`Sail::thesis_force_literal`] keeps
    /// that reading.) The forces it asks for (lift with little drag) are in general not
    /// on the reachable surface.
    pub fn thesis_force(&self, u: &V3, k: f64) -> V3 {
        let (umax_x, umax_yz) = (k * self.p_max, k * self.g_max);
        if u.x <= 0.0 {
            return V3::zeros();
        }
        let lat = (u.y * u.y + u.z * u.z).sqrt();
        let s = if lat > umax_yz { umax_yz / lat } else { 1.0 };
        -V3::new(u.x.min(umax_x), s * u.y, s * u.z)
    }

    /// Eq. (22) read literally: as [`Sail::thesis_force`], but f = −[u_max^x, 0, 0] when
    /// u_x > u_max^x.
    pub fn thesis_force_literal(&self, u: &V3, k: f64) -> V3 {
        if u.x > k * self.p_max {
            return V3::new(-k * self.p_max, 0.0, 0.0);
        }
        self.thesis_force(u, k)
    }

    /// The reachable force closest to `want` (Euclidean), and the attitude that makes it:
    /// φ puts the lateral force along the wanted lateral direction (φ = atan2(w_z, w_y) + π,
    /// since g ≤ 0), θ minimizes (k p(θ) − w_x)² + (k|g(θ)| − |w_yz|)² on [0, π/2] (the
    /// tabulated grid, then golden-section refinement around the best grid point).
    pub fn nearest_attitude(&self, want: &V3, k: f64) -> (Attitude, V3) {
        if k <= 0.0 {
            return (Attitude::EDGE_ON, V3::zeros());
        }
        let lat = (want.y * want.y + want.z * want.z).sqrt();
        let phi = if lat > 0.0 {
            want.z.atan2(want.y) + std::f64::consts::PI
        } else {
            0.0
        };
        let (wx, wl) = (want.x / k, lat / k);
        let mut best = 0usize;
        let mut best_cost = f64::INFINITY;
        for (i, (_, p, g)) in self.table.iter().enumerate() {
            let c = (p - wx) * (p - wx) + (g - wl) * (g - wl);
            if c < best_cost {
                best = i;
                best_cost = c;
            }
        }
        let c = &self.coeffs;
        let cost = |t: f64| {
            let dx = aero::p(t, c) - wx;
            let dl = aero::g(t, c).abs() - wl;
            dx * dx + dl * dl
        };
        let lo = self.table[best.saturating_sub(1)].0;
        let hi = self.table[(best + 1).min(GRID)].0;
        let theta = aero::golden_max(|t| -cost(t), lo, hi);
        let att = Attitude {
            theta,
            phi: wrap(phi),
        };
        (att, k * aero::planar_force(&att, c))
    }
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    const C: AeroCoeffs = AeroCoeffs::THESIS;

    fn nearest_attitude(w: &V3, k: f64, c: &AeroCoeffs) -> (Attitude, V3) {
        Sail::new(*c).nearest_attitude(w, k)
    }
    fn thesis_force(u: &V3, k: f64, c: &AeroCoeffs) -> V3 {
        Sail::new(*c).thesis_force(u, k)
    }
    fn thesis_force_literal(u: &V3, k: f64, c: &AeroCoeffs) -> V3 {
        Sail::new(*c).thesis_force_literal(u, k)
    }

    #[test]
    fn reachable_force_is_recovered_exactly() {
        // A force on the surface maps to itself (the nearest point of a set to a
        // point in the set is the point).
        let k = 1.6e-4;
        for &(theta, phi) in &[(0.3, 0.5), (0.9, -2.0), (1.2, 3.0), (0.05, 1.0)] {
            let att = Attitude { theta, phi };
            let f = k * aero::planar_force(&att, &C);
            let (a2, f2) = nearest_attitude(&f, k, &C);
            assert!((f2 - f).norm() < 1e-9 * k, "{att:?} → {a2:?}");
        }
    }

    #[test]
    fn nearest_is_on_the_surface_and_no_worse_than_any_sampled_attitude() {
        let k = 2e-4;
        let want = V3::new(-3e-5, 2e-5, -1e-5); // lift with little drag: unreachable
        let (att, f) = nearest_attitude(&want, k, &C);
        assert!((f - k * aero::planar_force(&att, &C)).norm() < 1e-18);
        let d = (f - want).norm();
        for i in 0..=60 {
            for j in 0..36 {
                let a = Attitude {
                    theta: i as f64 * FRAC_PI_2 / 60.0,
                    phi: j as f64 * 10f64.to_radians(),
                };
                assert!(d <= (k * aero::planar_force(&a, &C) - want).norm() + 1e-12 * k);
            }
        }
    }

    #[test]
    fn thesis_rule_cases() {
        let k = 1e-4;
        let c = &C;
        assert_eq!(thesis_force(&V3::new(-1e-6, 1e-6, 0.0), k, c), V3::zeros());
        let f = thesis_force(&V3::new(1.0, 0.0, 0.0), k, c);
        assert!((f.x + 1.19 * k).abs() < 1e-12 && f.y == 0.0);
        let f = thesis_force(&V3::new(1.0, 1.0, 0.0), k, c);
        assert!((f.x + 1.19 * k).abs() < 1e-12 && (f.y + 0.1201 * k).abs() < 1e-8);
        let f = thesis_force_literal(&V3::new(1.0, 1.0, 0.0), k, c);
        assert!((f.x + 1.19 * k).abs() < 1e-12 && f.y == 0.0);
        let f = thesis_force(&V3::new(1e-5, 1.0, 0.0), k, c);
        assert!((f.y + 0.1201 * k).abs() < 1e-8 && f.x == -1e-5);
        let u = V3::new(1e-5, 1e-6, -1e-6);
        assert_eq!(thesis_force(&u, k, c), -u);
    }
}
