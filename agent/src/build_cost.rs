//! What a build costs in time and altitude when the swarm flies the arc law
//! (docs/sailing.md, "Phased scheme") at a drag price that may change as the amplitude
//! grows: pure math behind the bound `sailing_plots -- budget` prints.
//!
//! Per unit authority k the arc law at price π has the orbit-mean drag D(π) and
//! amplitude rate E(π) ([`ArcTable::means`]):
//!
//!   dA/dt = k(a) E(π)/ω(a),   da/dt = −2 k(a) D(π)/ω(a)
//!
//! (HCW for the out-of-plane phasor, Gauss's equation for the semimajor axis of a
//! near-circular orbit). Dividing, da/dA = −2D/E does not depend on k: the altitude spent
//! per metre of amplitude is the price's alone, while the time dt = ω dA/(k E) is shorter
//! where the air is denser. A price schedule π(A) therefore trades time against altitude
//! in two ways: a low price early spends altitude faster, which raises k (and shortens)
//! everything after it. [`build_cost`] integrates both equations over the amplitude,
//! with `extra` metres of altitude per metre of amplitude spent alongside on something
//! else (the in-plane ellipse a pixel also needs): da/dA = −(2D/E + extra).

use crate::arcs::ArcTable;

/// Time and altitude of one build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BuildCost {
    /// Time to build the whole amplitude, s.
    pub time_s: f64,
    /// Semimajor axis lost, m.
    pub altitude_lost_m: f64,
}

/// One build: `amplitude_m` to build in `parts` equal parts (midpoint rule in the
/// amplitude, the radius advanced part by part) from radius `a0` (m), with `extra` metres
/// of altitude spent alongside per metre of amplitude (its drag lowers the orbit and so
/// raises k too).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Build {
    pub amplitude_m: f64,
    pub parts: usize,
    pub a0: f64,
    pub extra: f64,
}

/// Integrates `build`: `price(f)` is the drag price when the fraction f ∈ [0, 1] of the
/// amplitude is built, `authority(a)` the orbit-mean k at radius a (m/s²), `omega(a)`
/// the orbital rate (rad/s). A part whose rate E(π)·k is not positive makes the build
/// infinite.
pub fn build_cost(
    table: &ArcTable,
    build: &Build,
    price: impl Fn(f64) -> f64,
    authority: impl Fn(f64) -> f64,
    omega: impl Fn(f64) -> f64,
) -> BuildCost {
    let Build {
        amplitude_m,
        parts,
        a0,
        extra,
    } = *build;
    let parts = parts.max(1);
    let da_amp = amplitude_m / parts as f64;
    let (mut a, mut t) = (a0, 0.0);
    for i in 0..parts {
        let f = (i as f64 + 0.5) / parts as f64;
        let (d, e) = table.means(price(f));
        // Half the part's altitude first: the radius at the part's midpoint.
        let per_m = 2.0 * d / e + extra;
        let mid = a - 0.5 * per_m * da_amp;
        let rate = authority(mid) * e / omega(mid);
        if rate.is_nan() || rate <= 0.0 {
            return BuildCost {
                time_s: f64::INFINITY,
                altitude_lost_m: a0 - a,
            };
        }
        t += da_amp / rate;
        a -= per_m * da_amp;
    }
    BuildCost {
        time_s: t,
        altitude_lost_m: a0 - a,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::aero::AeroCoeffs;

    const C: AeroCoeffs = AeroCoeffs::THESIS;

    /// Constant k, ω and price: t = ωA/(kE), Δa = 2(D/E)A exactly.
    #[test]
    fn constant_air_gives_the_closed_form() {
        let t = ArcTable::new(&C);
        let (d, e) = t.means(0.13);
        let (k, w, amp) = (2.0e-5, 1.15e-3, 6330.0);
        let b = Build {
            amplitude_m: amp,
            parts: 7,
            a0: 6.75e6,
            extra: 0.0,
        };
        let c = build_cost(&t, &b, |_| 0.13, |_| k, |_| w);
        assert!(
            (c.time_s / (w * amp / (k * e)) - 1.0).abs() < 1e-12,
            "{c:?}"
        );
        assert!((c.altitude_lost_m / (2.0 * d / e * amp) - 1.0).abs() < 1e-12);
    }

    /// Exponential air k = k0·exp((a0 − a)/H), constant price and ω: with c = 2D/E + extra,
    /// a = a0 − cA and t = (ω/(k0 E))·(H/c)·(1 − exp(−cA/H)) (integral of
    /// exp(−cA/H) dA) — matched to the midpoint rule's O(1/n²).
    #[test]
    fn exponential_air_gives_the_closed_form() {
        let t = ArcTable::new(&C);
        let (d, e) = t.means(0.12);
        let (k0, w, amp, h, a0) = (1.0e-5, 1.15e-3, 6330.0, 48e3, 6.75e6);
        let extra = 0.5;
        let c = 2.0 * d / e + extra;
        let exact = w / (k0 * e) * h / c * (1.0 - (-c * amp / h).exp());
        let b = Build {
            amplitude_m: amp,
            parts: 400,
            a0,
            extra,
        };
        let got = build_cost(&t, &b, |_| 0.12, |a| k0 * ((a0 - a) / h).exp(), |_| w);
        assert!(
            (got.time_s / exact - 1.0).abs() < 1e-5,
            "{} vs {exact}",
            got.time_s
        );
        // Exact but for rounding: 400 decrements of a radius of 6.75e6 m (ulp 9e-10 m).
        assert!((got.altitude_lost_m / (c * amp) - 1.0).abs() < 1e-10);
        // Denser air below: faster than at the starting density throughout.
        assert!(got.time_s < w * amp / (k0 * e));
    }
}
