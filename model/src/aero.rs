//! Aerodynamic force on a flat sail (thesis eq. 6, sec. 2.4; V. V. Beletsky's model).
//!
//! f = −(ρ v² S/m) [ (1−ε)(e_v·n) e_v + 2ε (e_v·n)² n + (1−ε) η (e_v·n) n ],
//! v the velocity relative to the air, e_v = v/|v|, n the sail normal oriented so
//! that e_v·n ≥ 0, η = ν/v (the thesis prints ν/v). The first term is drag, the
//! other two the "lift".

use crate::V3;
use serde::{Deserialize, Serialize};

/// Aerodynamic interaction coefficients (thesis: ε ≈ 0.1, η ≈ 0.1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct AeroCoeffs {
    pub epsilon: f64,
    pub eta: f64,
}

impl AeroCoeffs {
    /// The thesis's coefficients, ε = η = 0.1 (Table 1).
    pub const THESIS: AeroCoeffs = AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    };
}

/// Sail attitude in the orbital frame (thesis fig. 4): θ ∈ [0, π/2] the angle between
/// the sail plane and the flow (sin θ = e1·n), φ the azimuth of the normal's
/// cross-track/radial part.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Attitude {
    pub theta: f64,
    pub phi: f64,
}

impl Attitude {
    /// Sail edge-on to the flow: no force.
    pub const EDGE_ON: Attitude = Attitude {
        theta: 0.0,
        phi: 0.0,
    };

    /// The sail normal in OSK (thesis sec. 2.4): n = [sin θ, cos θ cos φ, cos θ sin φ].
    pub fn normal(&self) -> V3 {
        let (s, c) = self.theta.sin_cos();
        let (sp, cp) = self.phi.sin_cos();
        V3::new(s, c * cp, c * sp)
    }

    /// Inverse of [`Attitude::normal`] for a unit normal; the normal is first flipped
    /// so that n_x ≥ 0 (a sail has two faces), then θ = asin(n_x), φ = atan2(n_z, n_y).
    pub fn from_normal(n: &V3) -> Attitude {
        let n = if n.x < 0.0 { -n } else { *n };
        let n = n / n.norm();
        Attitude {
            theta: n.x.clamp(-1.0, 1.0).asin(),
            phi: n.z.atan2(n.y),
        }
    }
}

/// Eq. (6): aerodynamic acceleration for the air-relative velocity `v_air` (m/s),
/// sail normal `n` (unit, any orientation: it is flipped so e_v·n ≥ 0), density
/// `rho` (kg/m³) and `area_over_mass` S/m (m²/kg).
pub fn sail_acceleration(v_air: &V3, n: &V3, rho: f64, area_over_mass: f64, c: &AeroCoeffs) -> V3 {
    let v2 = v_air.norm_squared();
    if v2 == 0.0 || rho == 0.0 {
        return V3::zeros();
    }
    let vn = v2.sqrt();
    let ev = v_air / vn;
    let mut cn = ev.dot(n);
    let mut nn = *n;
    if cn < 0.0 {
        cn = -cn;
        nn = -nn;
    }
    let k = rho * v2 * area_over_mass;
    let eps = c.epsilon;
    -k * ((1.0 - eps) * cn * ev + (2.0 * eps * cn * cn + (1.0 - eps) * c.eta * cn) * nn)
}

/// Drag of the satellite's bus, modelled as a flat plate always facing the flow:
/// eq. (6) with n = e_v gives f = −ρ v² (A_body/m) (1 + ε + (1−ε)η) e_v, i.e. |p(π/2)|.
pub fn body_acceleration(v_air: &V3, rho: f64, body_area_over_mass: f64, c: &AeroCoeffs) -> V3 {
    if body_area_over_mass == 0.0 {
        return V3::zeros();
    }
    let vn = v_air.norm();
    if vn == 0.0 {
        return V3::zeros();
    }
    sail_acceleration(v_air, &(v_air / vn), rho, body_area_over_mass, c)
}

/// Along-track force coefficient p(θ) = −2ε s³ + η(ε−1) s² + (ε−1) s, s = sin θ
/// (thesis sec. 2.4): f_x = k p(θ) with e_v = e1.
pub fn p(theta: f64, c: &AeroCoeffs) -> f64 {
    let s = theta.sin();
    let (e, h) = (c.epsilon, c.eta);
    -2.0 * e * s * s * s + h * (e - 1.0) * s * s + (e - 1.0) * s
}

/// Lateral force coefficient g(θ) = −cos θ · s · (η − εη + 2ε s), s = sin θ
/// (thesis sec. 2.4): (f_y, f_z) = k g(θ) (cos φ, sin φ) with e_v = e1.
pub fn g(theta: f64, c: &AeroCoeffs) -> f64 {
    let (s, co) = theta.sin_cos();
    -co * s * (c.eta - c.epsilon * c.eta + 2.0 * c.epsilon * s)
}

/// Force per unit k = ρ v² S/m in OSK when the flow is along e1 (the agent's planning
/// model, thesis sec. 2.4): [p(θ), g(θ) cos φ, g(θ) sin φ].
pub fn planar_force(att: &Attitude, c: &AeroCoeffs) -> V3 {
    let gg = g(att.theta, c);
    V3::new(p(att.theta, c), gg * att.phi.cos(), gg * att.phi.sin())
}

/// The θ of maximum |g| on [0, π/2], by golden-section search (unimodal there).
pub fn theta_max_lift(c: &AeroCoeffs) -> f64 {
    golden_max(|t| -g(t, c), 0.0, std::f64::consts::FRAC_PI_2)
}

/// The θ of maximum lift-to-drag ratio |g|/|p| on (0, π/2).
pub fn theta_best_lift_to_drag(c: &AeroCoeffs) -> f64 {
    golden_max(
        |t| g(t, c) / p(t, c),
        1e-6,
        std::f64::consts::FRAC_PI_2 - 1e-6,
    )
}

/// Golden-section maximisation of a unimodal function on [a, b] (to 1e-10 in x).
pub fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - r * (b - a);
    let mut x2 = a + r * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..200 {
        if (b - a).abs() < 1e-10 {
            break;
        }
        if f1 < f2 {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + r * (b - a);
            f2 = f(x2);
        } else {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - r * (b - a);
            f1 = f(x1);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    const C: AeroCoeffs = AeroCoeffs::THESIS;

    #[test]
    fn p_and_g_extrema_for_thesis_coefficients() {
        // Reference (docs/design.md §2, from the closed forms above): max|p| = 1.19 at θ = π/2;
        // max|g| ≈ 0.1201 at θ ≈ 0.907 rad.
        assert_relative_eq!(p(FRAC_PI_2, &C), -1.19, epsilon = 1e-12);
        let mut worst = 0.0f64;
        for k in 0..=1000 {
            worst = worst.max(p(k as f64 * FRAC_PI_2 / 1000.0, &C).abs());
        }
        assert_relative_eq!(worst, 1.19, epsilon = 1e-12);
        let t = theta_max_lift(&C);
        assert!((t - 0.907).abs() < 1e-3, "θ* = {t}");
        assert!((g(t, &C).abs() - 0.1201).abs() < 1e-4, "g* = {}", g(t, &C));
        // Issue 8's budget: best lift/drag ≈ 0.166 at θ ≈ 32°, ≈ 0.139 at max lift.
        let tb = theta_best_lift_to_drag(&C);
        assert!(
            (tb.to_degrees() - 32.0).abs() < 1.5,
            "θ_L/D = {}",
            tb.to_degrees()
        );
        assert!((g(tb, &C) / p(tb, &C) - 0.166).abs() < 2e-3);
        assert!((g(t, &C) / p(t, &C) - 0.139).abs() < 2e-3);
    }

    proptest! {
        #[test]
        fn eq6_reduces_to_p_g_with_flow_along_e1(theta in 0.0f64..FRAC_PI_2, phi in -PI..PI) {
            // With e_v = e1 the general eq. (6) equals k[p, g cos φ, g sin φ].
            let att = Attitude { theta, phi };
            let v = V3::new(7700.0, 0.0, 0.0);
            let rho = 3e-12;
            let som = 16.0 / 18.0;
            let k = rho * v.norm_squared() * som;
            let f = sail_acceleration(&v, &att.normal(), rho, som, &C);
            let expect = k * planar_force(&att, &C);
            prop_assert!((f - expect).norm() < 1e-12 * k);
            // Flipping the normal changes nothing: a sail has two faces.
            let f2 = sail_acceleration(&v, &(-att.normal()), rho, som, &C);
            prop_assert!((f - f2).norm() < 1e-15 * k);
        }

        #[test]
        fn attitude_normal_round_trip(theta in 0.0f64..1.57, phi in -3.1f64..3.1) {
            let att = Attitude { theta, phi };
            let back = Attitude::from_normal(&att.normal());
            prop_assert!((back.theta - theta).abs() < 1e-9);
            // φ is undefined for θ = π/2; otherwise it round-trips.
            prop_assert!(theta > 1.5 || (back.phi - phi).abs() < 1e-9);
        }

        #[test]
        fn force_never_has_forward_component(theta in 0.0f64..FRAC_PI_2, phi in -PI..PI,
                                             wy in -500.0f64..500.0, wz in -500.0f64..500.0) {
            // Drag only decelerates: the force never points along the flow.
            let v = V3::new(7700.0, wy, wz);
            let n = Attitude { theta, phi }.normal();
            let f = sail_acceleration(&v, &n, 3e-12, 0.9, &C);
            prop_assert!(f.dot(&v) <= 1e-30);
        }
    }
}
