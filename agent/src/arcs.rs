//! Lift arcs that are optimal by Pontryagin's principle: pure math of the phased
//! sailing law (`control.sailing.scheme = "phased"`, docs/sailing.md).
//!
//! One sail at authority k reaches, per unit k, only the surface
//! {−d e1 + l (cos χ e2 + sin χ e3)} with d = |p(θ)|, l = |g(θ)|, θ ∈ [0, π/2]
//! (eq. 6 with e_v = e1; p, g of docs/design.md, "Frames and models"). A Δv applied now changes the error
//! phasors of the relative motion by Δv/ω in a direction fixed by the phase (HCW), so
//! the first-order value of an attitude is linear in the force:
//!
//!   J(θ, χ) = l(θ) ⟨w, (cos χ, sin χ)⟩ − π d(θ),
//!
//! w = the benefit, per unit lateral force, of pushing along e2 and e3 now (for the
//! out-of-plane amplitude A of the error oscillation: w_y = −ė_y/(ωA), the cosine of
//! the angle between this instant and the best one), π = the price of drag in units of
//! that benefit. Maximizing the integral of J over an orbit under one equality (the
//! orbit-mean drag, i.e. the altitude spent) decouples into the pointwise maximum of J
//! (Pontryagin: the Hamiltonian is linear in the force, the costates of the phasors
//! are constant over the orbit to first order). The maximizer: χ along w, and
//!
//!   θ*(|w|, π) = argmax_θ |w| l(θ) − π d(θ),
//!
//! i.e. edge-on (θ = 0, nothing) when |w| < π / max(l/d) — outside the *arcs* — and a
//! θ between best lift-to-drag (32° for ε = η = 0.1) and maximum lift (52°) inside
//! them. With |w| = |cos φ| (φ = phase from the best instant, uniform over an orbit)
//! the law has, per unit k, the orbit-mean drag D(π) = ⟨d(θ*)⟩ and amplitude rate
//! E(π) = ⟨|cos φ| l(θ*)⟩: dA/dt = k E/ω, da/dt = −2 k D/ω, so the altitude per km of
//! amplitude is 2D/E — from 12 (π → max l/d, the impulsive floor) to 22.6 (π = 0,
//! continuous maximum lift). The swarm agrees on π (a scenario setting) and every
//! agent that still builds flies the same mean drag D(π) without talking to anyone.

use model::aero::{self, AeroCoeffs};

/// Samples of θ on [0, π/2] in the table (0.125°).
const THETA_SAMPLES: usize = 721;
/// Samples of the phase φ on [0, π/2] for the orbit means (the law is symmetric).
const PHASE_SAMPLES: usize = 180;
/// Prices tabulated for the inverse (mean drag → price).
const LAW_SAMPLES: usize = 200;

/// The reachable set per unit k, tabulated, and the orbit means of the arc law.
#[derive(Clone, Debug)]
pub struct ArcTable {
    /// (θ, d = |p(θ)|, l = |g(θ)|).
    pts: Vec<(f64, f64, f64)>,
    /// Indices of the upper convex hull of (d, l) from (0, 0): the only θ a maximum of
    /// |w| l − π d can take for π ≥ 0.
    hull: Vec<usize>,
    /// Largest lift-to-drag ratio l/d.
    pub best_ld: f64,
    /// (price, D, E) of the arc law on a grid of prices from 0 to `best_ld`.
    law: Vec<(f64, f64, f64)>,
}

/// The pointwise optimum: θ, drag d and lift l per unit k.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    pub theta: f64,
    pub drag: f64,
    pub lift: f64,
}

impl ArcTable {
    pub fn new(c: &AeroCoeffs) -> Self {
        let h = std::f64::consts::FRAC_PI_2 / (THETA_SAMPLES - 1) as f64;
        let pts: Vec<(f64, f64, f64)> = (0..THETA_SAMPLES)
            .map(|i| {
                let t = i as f64 * h;
                (t, aero::p(t, c).abs(), aero::g(t, c).abs())
            })
            .collect();
        // d = |p| rises monotonically with θ: the points are ordered by d. Upper hull
        // (monotone chain), kept while l still rises (beyond maximum lift a larger d
        // buys less lift: never optimal for π ≥ 0).
        let mut hull: Vec<usize> = Vec::new();
        for i in 0..pts.len() {
            while hull.len() >= 2 {
                let (a, b) = (pts[hull[hull.len() - 2]], pts[hull[hull.len() - 1]]);
                let q = pts[i];
                let cross = (b.1 - a.1) * (q.2 - a.2) - (b.2 - a.2) * (q.1 - a.1);
                if cross >= 0.0 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(i);
        }
        let top = (0..hull.len())
            .max_by(|&a, &b| pts[hull[a]].2.total_cmp(&pts[hull[b]].2))
            .unwrap_or(0);
        hull.truncate(top + 1);
        let best_ld = pts.iter().skip(1).map(|p| p.2 / p.1).fold(0.0, f64::max);
        let mut t = Self {
            pts,
            hull,
            best_ld,
            law: Vec::new(),
        };
        t.law = (0..=LAW_SAMPLES)
            .map(|i| {
                let price = best_ld * i as f64 / LAW_SAMPLES as f64;
                let (d, e) = t.means(price);
                (price, d, e)
            })
            .collect();
        t
    }

    /// argmax over θ of `a`·l(θ) − `price`·d(θ), a ≥ 0. For price ≥ 0 the maximum lies
    /// on the hull; for price < 0 (drag wanted for its own sake) anywhere up to θ = π/2.
    pub fn best(&self, a: f64, price: f64) -> Choice {
        let a = a.max(0.0);
        let val = |i: usize| a * self.pts[i].2 - price * self.pts[i].1;
        let i = if price >= 0.0 {
            // Along the hull the value is concave in the hull index: walk up.
            let mut best = self.hull[0];
            for &i in &self.hull[1..] {
                if val(i) > val(best) {
                    best = i;
                } else {
                    break;
                }
            }
            best
        } else {
            (0..self.pts.len())
                .max_by(|&i, &j| val(i).total_cmp(&val(j)))
                .unwrap_or(0)
        };
        let (theta, drag, lift) = self.pts[i];
        Choice { theta, drag, lift }
    }

    /// Orbit means of the arc law at drag price `price` (|w| = |cos φ|, φ uniform):
    /// (D, E) = (⟨d(θ*)⟩, ⟨|cos φ| l(θ*)⟩), per unit k.
    pub fn means(&self, price: f64) -> (f64, f64) {
        let (mut d, mut e) = (0.0, 0.0);
        for i in 0..PHASE_SAMPLES {
            let phi = (i as f64 + 0.5) / PHASE_SAMPLES as f64 * std::f64::consts::FRAC_PI_2;
            let c = phi.cos();
            let ch = self.best(c, price);
            d += ch.drag;
            e += c * ch.lift;
        }
        (d / PHASE_SAMPLES as f64, e / PHASE_SAMPLES as f64)
    }

    /// The price whose arc law has orbit-mean drag `d` per unit k (D falls
    /// monotonically with the price; linear interpolation in the tabulated law).
    /// `d` above D(0) gives 0, `d` ≤ 0 the largest useful price (no arcs).
    pub fn price_for_mean_drag(&self, d: f64) -> f64 {
        let first = self.law[0];
        if d >= first.1 {
            return 0.0;
        }
        for w in self.law.windows(2) {
            let (a, b) = (w[0], w[1]);
            if d <= a.1 && d >= b.1 {
                let f = if a.1 > b.1 {
                    (a.1 - d) / (a.1 - b.1)
                } else {
                    0.0
                };
                return a.0 + f * (b.0 - a.0);
            }
        }
        self.best_ld
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: AeroCoeffs = AeroCoeffs::THESIS;

    /// Brute force over a fine θ grid and χ: nothing on the reachable set beats the
    /// table's choice by more than the grid resolution.
    #[test]
    fn best_is_the_maximum_over_the_reachable_set() {
        let t = ArcTable::new(&C);
        for &(a, price) in &[
            (1.0, 0.0),
            (1.0, 0.05),
            (1.0, 0.12),
            (0.6, 0.1),
            (0.2, 0.1),
            (1.0, 0.165),
            (0.3, -0.2),
            (0.0, -0.1),
            (0.0, 0.1),
        ] {
            let ch = t.best(a, price);
            let got = a * ch.lift - price * ch.drag;
            let mut brute = f64::NEG_INFINITY;
            for i in 0..=20000 {
                let th = i as f64 / 20000.0 * std::f64::consts::FRAC_PI_2;
                let v = a * aero::g(th, &C).abs() - price * aero::p(th, &C).abs();
                brute = brute.max(v);
            }
            assert!(
                got >= brute - 2e-5 && got <= brute + 1e-12,
                "a {a} price {price}: table {got} vs brute force {brute}"
            );
            // On the reachable set: drag and lift are those of θ.
            assert!((ch.drag - aero::p(ch.theta, &C).abs()).abs() < 1e-15);
            assert!((ch.lift - aero::g(ch.theta, &C).abs()).abs() < 1e-15);
        }
    }

    /// Published shape of eq. (6) for ε = η = 0.1 (docs/design.md, "Frames and models"): best l/d 0.166 at θ ≈ 32°,
    /// maximum lift 0.1201 at θ ≈ 0.907 rad; the arc law spans the budget's range:
    /// 2D/E → 2/0.166 = 12.0 km per km (impulsive floor) as π → max l/d, 22.6 at π = 0
    /// (continuous maximum lift, 2·|p(52°)|/(0.1201·2/π)).
    #[test]
    fn arc_law_spans_the_impulsive_floor_to_continuous_maximum_lift() {
        let t = ArcTable::new(&C);
        assert!((t.best_ld - 0.1657).abs() < 5e-4, "{}", t.best_ld);
        let ch0 = t.best(1.0, 0.0);
        assert!((ch0.theta - 0.907).abs() < 0.01, "{ch0:?}");
        assert!((ch0.lift - 0.1201).abs() < 2e-4);
        let (d0, e0) = t.means(0.0);
        let cont = 2.0 * aero::p(0.907, &C).abs() / (0.1201 * 2.0 / std::f64::consts::PI);
        assert!(
            ((2.0 * d0 / e0) - cont).abs() < 0.05,
            "{} vs {cont}",
            2.0 * d0 / e0
        );
        let (d1, e1) = t.means(t.best_ld * 0.999);
        assert!(d1 > 0.0 && (2.0 * d1 / e1 - 2.0 / t.best_ld).abs() < 0.1);
        // Monotonic in the price, and the inverse finds it.
        let mut last = f64::INFINITY;
        for i in 0..=16 {
            let price = i as f64 * 0.01;
            let (d, e) = t.means(price);
            assert!(d <= last + 1e-12 && e > 0.0);
            last = d;
            let back = t.price_for_mean_drag(d);
            assert!((t.means(back).0 - d).abs() < 2e-3, "price {price}: {back}");
        }
    }
}
