//! Hill–Clohessy–Wiltshire relative motion (thesis eq. 1–3, 8–9).
//!
//! Coordinates in the orbital frame: x along-track, y cross-track, z radial:
//! ẍ + 2ω ż = u_x,  ÿ + ω² y = u_y,  z̈ − 2ω ẋ − 3ω² z = u_z   (eq. 1).

use nalgebra::{Matrix6, Matrix6x3, Vector6};

/// System matrices of eq. (9): ẋ = A x + B u with x = [r, v],
/// A = [[0, I], [C, D]], C = diag(0, −ω², 3ω²), D = [[0,0,−2ω],[0,0,0],[2ω,0,0]], B = [0; I].
pub fn system(omega: f64) -> (Matrix6<f64>, Matrix6x3<f64>) {
    let mut a = Matrix6::zeros();
    for k in 0..3 {
        a[(k, k + 3)] = 1.0;
    }
    a[(4, 1)] = -omega * omega;
    a[(5, 2)] = 3.0 * omega * omega;
    a[(3, 5)] = -2.0 * omega;
    a[(5, 3)] = 2.0 * omega;
    let mut b = Matrix6x3::zeros();
    for k in 0..3 {
        b[(k + 3, k)] = 1.0;
    }
    (a, b)
}

/// Integration constants C1..C6 of eq. (3) from an initial state x0 = [x, y, z, ẋ, ẏ, ż]:
/// C1 = ẋ/ω + 2z, C2 = ż/ω, C3 = −2ẋ/ω − 3z, C4 = −2ż/ω + x, C5 = ẏ/ω, C6 = y.
pub fn constants(x0: &Vector6<f64>, omega: f64) -> [f64; 6] {
    let (x, y, z, vx, vy, vz) = (x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]);
    [
        vx / omega + 2.0 * z,
        vz / omega,
        -2.0 * vx / omega - 3.0 * z,
        -2.0 * vz / omega + x,
        vy / omega,
        y,
    ]
}

/// Closed-form solution of eq. (2) and its time derivative:
/// x = −3C1ωt + 2C2 cos ωt − 2C3 sin ωt + C4, y = C5 sin ωt + C6 cos ωt,
/// z = 2C1 + C2 sin ωt + C3 cos ωt.
pub fn from_constants(c: &[f64; 6], omega: f64, t: f64) -> Vector6<f64> {
    let (s, co) = (omega * t).sin_cos();
    Vector6::new(
        -3.0 * c[0] * omega * t + 2.0 * c[1] * co - 2.0 * c[2] * s + c[3],
        c[4] * s + c[5] * co,
        2.0 * c[0] + c[1] * s + c[2] * co,
        -3.0 * c[0] * omega - 2.0 * c[1] * omega * s - 2.0 * c[2] * omega * co,
        c[4] * omega * co - c[5] * omega * s,
        c[1] * omega * co - c[2] * omega * s,
    )
}

/// Free HCW motion from x0 over time t (eq. 2 with eq. 3).
pub fn propagate(x0: &Vector6<f64>, omega: f64, t: f64) -> Vector6<f64> {
    from_constants(&constants(x0, omega), omega, t)
}

/// State-transition matrix Φ(t) with x(t) = Φ(t) x0, from the closed form (columns are
/// the responses to unit initial states; eq. 2–3 are linear in x0).
pub fn stm(omega: f64, t: f64) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    for k in 0..6 {
        let mut e = Vector6::zeros();
        e[k] = 1.0;
        m.set_column(k, &propagate(&e, omega, t));
    }
    m
}

/// The projected circular reference of eq. (8) for a pixel (px, py) given at phase 0,
/// evaluated at phase ψ = ω t (+ offset): the x–y projection is the pixel rotated by ψ,
/// the orbit lies in the plane y = 2z:
/// x = px cos ψ − py sin ψ, y = px sin ψ + py cos ψ, z = y/2,
/// ẋ = −ω y, ẏ = ω x, ż = ω x / 2.
pub fn projected_circular(px: f64, py: f64, omega: f64, phase: f64) -> Vector6<f64> {
    let (s, c) = phase.sin_cos();
    let x = px * c - py * s;
    let y = px * s + py * c;
    Vector6::new(x, y, 0.5 * y, -omega * y, omega * x, 0.5 * omega * x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const W: f64 = 1.1486e-3;

    fn rk4_linear(a: &Matrix6<f64>, x0: &Vector6<f64>, t: f64, n: usize) -> Vector6<f64> {
        let h = t / n as f64;
        let mut x = *x0;
        for _ in 0..n {
            let k1 = a * x;
            let k2 = a * (x + 0.5 * h * k1);
            let k3 = a * (x + 0.5 * h * k2);
            let k4 = a * (x + h * k3);
            x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        x
    }

    #[test]
    fn closed_form_matches_numerical_integration_of_eq9() {
        // Reference: RK4 with 1 s steps of the linear system ẋ = A x (eq. 9).
        let (a, _) = system(W);
        let x0 = Vector6::new(100.0, 50.0, -30.0, 0.02, -0.01, 0.05);
        for &t in &[600.0, 3000.0, 5400.0, 20000.0] {
            let num = rk4_linear(&a, &x0, t, t as usize);
            let cf = propagate(&x0, W, t);
            assert_relative_eq!(cf, num, epsilon = 1e-7, max_relative = 1e-9);
        }
    }

    #[test]
    fn stm_is_a_group_and_starts_at_identity() {
        assert_relative_eq!(stm(W, 0.0), Matrix6::identity(), epsilon = 1e-15);
        let p = stm(W, 1000.0) * stm(W, 2500.0);
        assert_relative_eq!(p, stm(W, 3500.0), epsilon = 1e-9, max_relative = 1e-10);
    }

    #[test]
    fn projected_circular_is_free_motion_on_a_circle() {
        let (px, py) = (1400.0, -2100.0);
        let x0 = projected_circular(px, py, W, 0.0);
        let c = constants(&x0, W);
        // Eq. (8): C1 = C4 = 0 (closed, centred), C5 = 2 C2, C6 = 2 C3.
        assert!(c[0].abs() < 1e-9 && c[3].abs() < 1e-9);
        assert_relative_eq!(c[4], 2.0 * c[1], epsilon = 1e-9);
        assert_relative_eq!(c[5], 2.0 * c[2], epsilon = 1e-9);
        let r0 = (px * px + py * py).sqrt();
        for k in 0..50 {
            let t = k as f64 * 137.0;
            let x = propagate(&x0, W, t);
            assert_relative_eq!((x[0] * x[0] + x[1] * x[1]).sqrt(), r0, max_relative = 1e-12);
            assert_relative_eq!(x[1], 2.0 * x[2], epsilon = 1e-9);
            assert_relative_eq!(x, projected_circular(px, py, W, W * t), epsilon = 1e-8);
        }
    }

    #[test]
    fn pixel_pattern_rotates_rigidly() {
        // Distances between any two pixels' projections are preserved over time.
        let pix = [(0.0, 0.0), (700.0, 0.0), (0.0, 700.0), (-1400.0, 2100.0)];
        let d = |ph: f64, i: usize, j: usize| {
            let a = projected_circular(pix[i].0, pix[i].1, W, ph);
            let b = projected_circular(pix[j].0, pix[j].1, W, ph);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        };
        for ph in [0.3, 1.7, 4.0] {
            for i in 0..4 {
                for j in 0..4 {
                    assert_relative_eq!(d(ph, i, j), d(0.0, i, j), epsilon = 1e-9);
                }
            }
        }
    }
}
