//! Curvilinear relative coordinates (thesis sec. 2.3, eq. 13–21).
//!
//! The state of satellite j relative to i is y = [φ, θ, δr, φ̇, θ̇, δṙ]: φ the angle
//! in i's orbital plane between r_i and the projection of r_j on that plane, θ the
//! angle of r_j out of that plane, δr = |r_j| − |r_i|. Rates are taken in the
//! rotating frame OSK_i (origin at the Earth's centre), so that the linear model
//! (14) holds.
//!
//! Corrections to the printed thesis (re-derived here and tested numerically):
//! * eq. (20): the last term of V² is δṙ², not δr²;
//! * eq. (21): u_x has 2φ̇ δṙ cos θ (printed δr) and ρ φ̈ cos θ (printed ρ² φ̈ cos θ,
//!   the 1/H₁ factor was dropped); u_y has 2 δṙ θ̇ (printed δr); u_z begins with
//!   δr̈ (printed δr).

use crate::frames::{Cartesian, OrbitalFrame, Relative};
use crate::V3;
use nalgebra::{Matrix3x6, Matrix6, Matrix6x3, Vector6};

/// Geocentric position and rotating-frame velocity of a point in OSK_i → curvilinear
/// coordinates (eq. 13): φ = atan2(x, z), θ = asin(y/r), δr = r − r_i, with rates.
pub fn from_local(p: &V3, pd: &V3, r_i: f64, rdot_i: f64) -> Vector6<f64> {
    let r = p.norm();
    let rho_xz2 = p.x * p.x + p.z * p.z;
    let rho_xz = rho_xz2.sqrt();
    let rdot = p.dot(pd) / r;
    let phi = p.x.atan2(p.z);
    let theta = (p.y / r).clamp(-1.0, 1.0).asin();
    let phid = (pd.x * p.z - p.x * pd.z) / rho_xz2;
    let thetad = (pd.y * r - p.y * rdot) / (r * rho_xz);
    Vector6::new(phi, theta, r - r_i, phid, thetad, rdot - rdot_i)
}

/// Rates and radius part of eq. (13) for a geocentric position/velocity in OSK_i:
/// (δr, φ̇, θ̇, δṙ) and (sin θ, cos θ), without the angles themselves.
#[inline]
fn rates(p: &V3, pd: &V3, r_i: f64, rdot_i: f64) -> ([f64; 4], (f64, f64), f64) {
    let r = p.norm();
    let rho_xz2 = p.x * p.x + p.z * p.z;
    let rho_xz = rho_xz2.sqrt();
    let rdot = p.dot(pd) / r;
    let phid = (pd.x * p.z - p.x * pd.z) / rho_xz2;
    let thetad = (pd.y * r - p.y * rdot) / (r * rho_xz);
    (
        [r - r_i, phid, thetad, rdot - rdot_i],
        (p.y / r, rho_xz / r),
        rho_xz,
    )
}

/// The curvilinear error d = y − y_des of a pair (method 2 for both the actual and the
/// desired relative state) and the actual state's rates, computed with one atan2 per
/// angle: φ − φ_des = atan2(x z_d − z x_d, z z_d + x x_d) and
/// θ − θ_des = atan2(y ρ_d − y_d ρ, ρ ρ_d + y y_d), ρ = √(x² + z²) (angle-difference
/// identities of eq. 13). Returns (d, y with φ = θ = 0 — only its rates and δr are
/// meaningful — and (sin θ, cos θ) of the actual point) for [`lagrange_accel_sc`].
#[inline]
pub fn pair_error(
    r_i: f64,
    rdot_i: f64,
    rel: &Relative,
    des: &Relative,
) -> (Vector6<f64>, Vector6<f64>, (f64, f64)) {
    let up = V3::new(0.0, 0.0, r_i);
    let upd = V3::new(0.0, 0.0, rdot_i);
    let (p, pd) = (up + rel.p, upd + rel.v);
    let (q, qd) = (up + des.p, upd + des.v);
    let (a, sc, rho_a) = rates(&p, &pd, r_i, rdot_i);
    let (b, _, rho_b) = rates(&q, &qd, r_i, rdot_i);
    let dphi = (p.x * q.z - p.z * q.x).atan2(p.z * q.z + p.x * q.x);
    let dtheta = (p.y * rho_b - q.y * rho_a).atan2(rho_a * rho_b + p.y * q.y);
    let d = Vector6::new(
        dphi,
        dtheta,
        a[0] - b[0],
        a[1] - b[1],
        a[2] - b[2],
        a[3] - b[3],
    );
    let y = Vector6::new(0.0, 0.0, a[0], a[1], a[2], a[3]);
    (d, y, sc)
}

/// Eq. (16) and its time derivative: the geocentric position and rotating-frame
/// velocity in OSK_i of the point with curvilinear state y, for |r_i| = r_i and
/// d|r_i|/dt = rdot_i: p = (δr + r_i)(cos θ sin φ, sin θ, cos θ cos φ).
pub fn to_local(y: &Vector6<f64>, r_i: f64, rdot_i: f64) -> (V3, V3) {
    let (phi, th, dr, phid, thd, drd) = (y[0], y[1], y[2], y[3], y[4], y[5]);
    let rho = dr + r_i;
    let rhod = drd + rdot_i;
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = th.sin_cos();
    let u = V3::new(ct * sp, st, ct * cp);
    let du = V3::new(
        -st * thd * sp + ct * cp * phid,
        ct * thd,
        -st * thd * cp - ct * sp * phid,
    );
    (rho * u, rhod * u + rho * du)
}

/// Method 1 of sec. 2.3: curvilinear state of j relative to i from both ECI states.
pub fn from_eci(i: &Cartesian, j: &Cartesian) -> Vector6<f64> {
    let f = OrbitalFrame::from_state(i);
    let r_i = i.r.norm();
    let rdot_i = i.r.dot(&i.v) / r_i;
    let p = f.to_local(&j.r);
    let pd = f.to_local(&j.v) - f.omega_local().cross(&p);
    from_local(&p, &pd, r_i, rdot_i)
}

/// Method 2 of sec. 2.3: curvilinear state from i's |r_i|, d|r_i|/dt and the Cartesian
/// relative state of j in OSK_i: x_j = (0, 0, r_i) + ρ, ẋ_j = (0, 0, ṙ_i) + ρ̇, then eq. (13).
pub fn from_relative(r_i: f64, rdot_i: f64, rel: &Relative) -> Vector6<f64> {
    let p = V3::new(0.0, 0.0, r_i) + rel.p;
    let pd = V3::new(0.0, 0.0, rdot_i) + rel.v;
    from_local(&p, &pd, r_i, rdot_i)
}

/// Inverse of [`from_relative`]: the Cartesian relative state in OSK_i.
pub fn to_relative(y: &Vector6<f64>, r_i: f64, rdot_i: f64) -> Relative {
    let (p, pd) = to_local(y, r_i, rdot_i);
    Relative {
        p: p - V3::new(0.0, 0.0, r_i),
        v: pd - V3::new(0.0, 0.0, rdot_i),
    }
}

/// The linear model of eq. (14): ẏ = A y + B w, A = [[0, I], [C, D]],
/// C = diag(0, −ω², 3ω²), D = [[0, 0, −2ω/a0], [0, 0, 0], [2ω a0, 0, 0]], B = [0; I].
pub fn system(omega: f64, a0: f64) -> (Matrix6<f64>, Matrix6x3<f64>) {
    let (mut a, b) = crate::hcw::system(omega);
    a[(3, 5)] = -2.0 * omega / a0;
    a[(5, 3)] = 2.0 * omega * a0;
    (a, b)
}

/// Eq. (18)–(21), re-derived: the acceleration of j along the unit curvilinear axes
/// (e_φ, e_θ, e_r) that produces the coordinate accelerations w = (φ̈, θ̈, δr̈), from the
/// Lagrange form with V² = φ̇² ρ² cos² θ + θ̇² ρ² + δṙ², ρ = δr + r_i (Lamé coefficients
/// H₁ = ρ cos θ, H₂ = ρ, H₃ = 1, eq. 19):
/// u_φ = ρ cos θ φ̈ + 2 cos θ δṙ φ̇ − 2 ρ sin θ φ̇ θ̇,
/// u_θ = ρ θ̈ + 2 δṙ θ̇ + ρ φ̇² sin θ cos θ,
/// u_r = δr̈ − ρ (φ̇² cos² θ + θ̇²).
/// The thesis uses (u_φ, u_θ, u_r) as the OSK components (u_x, u_y, u_z).
pub fn lagrange_accel(y: &Vector6<f64>, w: &V3, r_i: f64) -> V3 {
    lagrange_accel_sc(y, y[1].sin_cos(), w, r_i)
}

/// [`lagrange_accel`] with (sin θ, cos θ) already known (e.g. sin θ = y/r and
/// cos θ = √(x² + z²)/r from the Cartesian position).
#[inline]
pub fn lagrange_accel_sc(y: &Vector6<f64>, (st, ct): (f64, f64), w: &V3, r_i: f64) -> V3 {
    let (dr, phid, thd, drd) = (y[2], y[3], y[4], y[5]);
    let rho = dr + r_i;
    V3::new(
        rho * ct * w.x + 2.0 * ct * drd * phid - 2.0 * rho * st * phid * thd,
        rho * w.y + 2.0 * drd * thd + rho * phid * phid * st * ct,
        w.z - rho * (phid * phid * ct * ct + thd * thd),
    )
}

/// The curvilinear LQR gain from the Cartesian one (sec. 3.2 weights): with
/// x̃ = T y, T = diag(a0, a0, 1, a0, a0, 1), and w̃ = U w, U = diag(a0, a0, 1), eq. (14)
/// with Q_c = diag(10a0², 10a0², 1, 10a0², 10a0², 1), R_c = diag(1e14 a0², 1e15 a0², 1e15)
/// becomes eq. (9) with Q = diag(10, 10, 1, 10, 10, 1), R = diag(1e14, 1e15, 1e15)
/// exactly, so K_c = U⁻¹ K T (for any diagonal Q, R scaled the same way).
pub fn gain_from_cartesian(k: &Matrix3x6<f64>, a0: f64) -> Matrix3x6<f64> {
    Matrix3x6::from_fn(|row, col| {
        let t = if col == 2 || col == 5 { 1.0 } else { a0 };
        let u = if row == 2 { 1.0 } else { a0 };
        k[(row, col)] * t / u
    })
}

/// Unit vectors (e_φ, e_θ, e_r) of the curvilinear axes at angles (φ, θ), in OSK_i.
pub fn unit_axes(phi: f64, theta: f64) -> [V3; 3] {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    [
        V3::new(cp, 0.0, -sp),
        V3::new(-st * sp, ct, -st * cp),
        V3::new(ct * sp, st, ct * cp),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{absolute_state, circular_orbit, relative_state};
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    const MU: f64 = 3.986e14;

    proptest! {
        #[test]
        fn local_round_trip(x in -8e3f64..8e3, y in -8e3f64..8e3, z in -8e3f64..8e3,
                            vx in -8.0f64..8.0, vy in -8.0f64..8.0, vz in -8.0f64..8.0,
                            rdot in -30.0f64..30.0) {
            let ri = 6.75e6;
            let rel = Relative { p: V3::new(x, y, z), v: V3::new(vx, vy, vz) };
            let c = from_relative(ri, rdot, &rel);
            let back = to_relative(&c, ri, rdot);
            prop_assert!((back.p - rel.p).norm() < 1e-6, "{} vs {}", back.p, rel.p);
            prop_assert!((back.v - rel.v).norm() < 1e-9);
        }

        #[test]
        fn methods_1_and_2_agree(inc in 0.1f64..3.0, u in 0.0f64..6.2,
                                 x in -8e3f64..8e3, y in -8e3f64..8e3, z in -8e3f64..8e3,
                                 vx in -8.0f64..8.0, vy in -8.0f64..8.0, vz in -8.0f64..8.0) {
            let mut i = circular_orbit(MU, 6.75e6, inc, 0.4, u);
            i.v += 10.0 * i.r.normalize();
            let rel = Relative { p: V3::new(x, y, z), v: V3::new(vx, vy, vz) };
            let j = absolute_state(&i, &rel);
            let r_i = i.r.norm();
            let m1 = from_eci(&i, &j);
            let m2 = from_relative(r_i, i.r.dot(&i.v) / r_i, &relative_state(&i, &j));
            for k in 0..6 {
                let scale = if k == 2 || k == 5 { 1.0 } else { 1.0 / r_i };
                prop_assert!((m1[k] - m2[k]).abs() < 1e-7 * scale.max(1e-7), "k={k} {} {}", m1[k], m2[k]);
            }
        }
    }

    proptest! {
        #[test]
        fn pair_error_is_the_difference_of_the_states(
            x in -8e3f64..8e3, y in -8e3f64..8e3, z in -8e3f64..8e3,
            dx in -8e3f64..8e3, dy in -8e3f64..8e3, dz in -8e3f64..8e3,
            vx in -8.0f64..8.0, vy in -8.0f64..8.0, vz in -8.0f64..8.0, rdot in -30.0f64..30.0) {
            let ri = 6.75e6;
            let rel = Relative { p: V3::new(x, y, z), v: V3::new(vx, vy, vz) };
            let des = Relative { p: V3::new(dx, dy, dz), v: V3::new(vz, vx, vy) };
            let (d, yy, (st, ct)) = pair_error(ri, rdot, &rel, &des);
            let full = from_relative(ri, rdot, &rel);
            let want = full - from_relative(ri, rdot, &des);
            for k in 0..6 {
                let scale = if k == 2 || k == 5 { 1.0 } else { 1e-6 };
                prop_assert!((d[k] - want[k]).abs() < 1e-9 * scale, "k={k}: {} vs {}", d[k], want[k]);
            }
            for k in 2..6 {
                prop_assert!((yy[k] - full[k]).abs() <= 1e-12 * full[k].abs().max(1e-9));
            }
            prop_assert!((st - full[1].sin()).abs() < 1e-15 && (ct - full[1].cos()).abs() < 1e-15);
        }
    }

    #[test]
    fn small_separations_match_cartesian_scaled() {
        // Near i, φ ≈ x/a0, θ ≈ y/a0, δr ≈ z.
        let ri = 6.75e6;
        let rel = Relative {
            p: V3::new(3.0, -2.0, 1.5),
            v: V3::new(0.01, 0.02, -0.03),
        };
        let c = from_relative(ri, 0.0, &rel);
        assert_relative_eq!(c[0] * ri, 3.0, max_relative = 1e-5);
        assert_relative_eq!(c[1] * ri, -2.0, max_relative = 1e-5);
        assert_relative_eq!(c[2], 1.5, max_relative = 1e-5);
        assert_relative_eq!(c[3] * ri, 0.01, max_relative = 1e-3);
    }

    #[test]
    fn lagrange_form_is_the_kinematic_acceleration() {
        // Reference: finite differences of eq. (16) along a curvilinear trajectory
        // y(t) with known second derivatives; the acceleration projected on the unit
        // axes must equal eq. (21) as re-derived (r_i held fixed, as in eq. 18).
        let ri = 6.75e6;
        let traj = |t: f64| -> [f64; 3] {
            [
                4e-4 * (0.001 * t).sin() + 1e-7 * t,
                -3e-4 * (0.0013 * t).cos(),
                900.0 * (0.0009 * t).sin() + 0.05 * t,
            ]
        };
        let pos = |t: f64| {
            let q = traj(t);
            let y = Vector6::new(q[0], q[1], q[2], 0.0, 0.0, 0.0);
            to_local(&y, ri, 0.0).0
        };
        let t0 = 1234.0;
        let h = 0.5;
        let acc = (pos(t0 + h) - 2.0 * pos(t0) + pos(t0 - h)) / (h * h);
        let q = traj(t0);
        let qd: Vec<f64> = (0..3)
            .map(|k| (traj(t0 + h)[k] - traj(t0 - h)[k]) / (2.0 * h))
            .collect();
        let qdd: Vec<f64> = (0..3)
            .map(|k| (traj(t0 + h)[k] - 2.0 * q[k] + traj(t0 - h)[k]) / (h * h))
            .collect();
        let y = Vector6::new(q[0], q[1], q[2], qd[0], qd[1], qd[2]);
        let u = lagrange_accel(&y, &V3::new(qdd[0], qdd[1], qdd[2]), ri);
        let ax = unit_axes(q[0], q[1]);
        for k in 0..3 {
            assert_relative_eq!(ax[k].dot(&acc), u[k], epsilon = 2e-6, max_relative = 1e-4);
        }
    }

    #[test]
    fn curvilinear_gain_is_the_scaled_cartesian_gain() {
        // Reference: a direct (scaled) CARE solve of eq. (14) with the a0²-weights.
        let (w, a0) = (1.1384e-3, 6.75e6);
        let (ah, bh) = crate::hcw::system(w);
        let kc = crate::lqr::lqr(
            &ah,
            &bh,
            &[10.0, 10.0, 1.0, 10.0, 10.0, 1.0],
            &[1e14, 1e15, 1e15],
        )
        .unwrap()
        .k;
        let (ac, bc) = system(w, a0);
        let a2 = a0 * a0;
        let q = [10.0 * a2, 10.0 * a2, 1.0, 10.0 * a2, 10.0 * a2, 1.0];
        let direct = crate::lqr::lqr(&ac, &bc, &q, &[1e14 * a2, 1e15 * a2, 1e15])
            .unwrap()
            .k;
        let scaled = gain_from_cartesian(&kc, a0);
        for i in 0..3 {
            for j in 0..6 {
                let d = direct[(i, j)];
                assert!(
                    (scaled[(i, j)] - d).abs() <= 1e-9 * d.abs() + 1e-25,
                    "K[{i},{j}] {} vs {d}",
                    scaled[(i, j)]
                );
            }
        }
    }

    #[test]
    fn linear_model_matches_hcw_near_origin() {
        // Eq. (14) is eq. (9) with x = a0 φ, y = a0 θ, z = δr.
        let w = 1.15e-3;
        let a0 = 6.75e6;
        let (ac, _) = system(w, a0);
        let (ah, _) = crate::hcw::system(w);
        let t = Matrix6::from_diagonal(&Vector6::new(a0, a0, 1.0, a0, a0, 1.0));
        let back = t * ac * t.try_inverse().unwrap();
        assert_relative_eq!(back, ah, epsilon = 1e-15, max_relative = 1e-12);
    }
}
