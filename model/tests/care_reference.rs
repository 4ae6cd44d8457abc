//! LQR/CARE against independent solvers: `model/tests/fixtures/care_reference.json`,
//! made by `tools/fixtures/gen_care_reference.py` (SciPy `solve_continuous_are`,
//! python-control/SLICOT, refined by Newton–Kleinman in 80-digit mpmath arithmetic).

use model::lqr::{care_residual, diag3, diag6, lqr, relative_residual};
use model::{curvilinear, hcw};
use nalgebra::{Matrix3x6, Matrix6};
use serde_json::Value;

fn fixture() -> Value {
    let text = include_str!("fixtures/care_reference.json");
    serde_json::from_str(text).expect("fixture parses")
}

fn mat<const R: usize, const C: usize>(v: &Value) -> nalgebra::SMatrix<f64, R, C> {
    nalgebra::SMatrix::<f64, R, C>::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

/// Largest |x − ref| over entries, relative to the largest |ref| in the same row and
/// column (the entries of P span 1e4–1e28, so a global norm hides small ones).
fn entrywise_rel<const R: usize, const C: usize>(
    x: &nalgebra::SMatrix<f64, R, C>,
    r: &nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..R {
        for j in 0..C {
            let scale = (r[(i, i.min(C - 1))].abs() * r[(j.min(R - 1), j)].abs())
                .sqrt()
                .max(r[(i, j)].abs());
            let scale = if scale > 0.0 { scale } else { 1.0 };
            worst = worst.max((x[(i, j)] - r[(i, j)]).abs() / scale);
        }
    }
    worst
}

#[test]
fn cartesian_thesis_weights_match_reference() {
    let f = fixture();
    let c = &f["cartesian_thesis"];
    let omega = f["meta"]["parameters"]["omega_rad_s"].as_f64().unwrap();
    let (a, b) = hcw::system(omega);
    assert!((a - mat::<6, 6>(&c["A"])).norm() < 1e-18);
    let l = lqr(
        &a,
        &b,
        &[10.0, 10.0, 1.0, 10.0, 10.0, 1.0],
        &[1e14, 1e15, 1e15],
    )
    .unwrap();
    let pref: Matrix6<f64> = mat(&c["reference"]["P"]);
    let kref: Matrix3x6<f64> = mat(&c["reference"]["K"]);
    let ep = entrywise_rel(&l.p, &pref);
    let ek = (l.k - kref).abs().max() / kref.abs().max();
    // SciPy (balanced) reaches 2.4e-8 against this reference; we must do at least as well.
    assert!(ep < 1e-9, "P entrywise error {ep:e}");
    assert!(ek < 1e-9, "K error {ek:e}");
    for i in 0..3 {
        for j in 0..6 {
            let r = kref[(i, j)];
            if r != 0.0 {
                assert!(
                    ((l.k[(i, j)] - r) / r).abs() < 1e-8,
                    "K[{i},{j}] = {} vs {r}",
                    l.k[(i, j)]
                );
            } else {
                assert!(
                    l.k[(i, j)].abs() < 1e-20,
                    "K[{i},{j}] = {} should be 0",
                    l.k[(i, j)]
                );
            }
        }
    }
    // Relative residual (terms-normalised); the exact P rounded to double gives 5.5e-17.
    assert!(l.residual < 1e-12, "relative residual {:e}", l.residual);
}

#[test]
fn curvilinear_thesis_weights_match_reference() {
    // The a0²-scaled weights (entries 1e14–1e28) where every direct double solve of
    // the fixture failed (SciPy: "Failed to find a finite solution", SLICOT: "less than
    // n stable eigenvalues"); our state scaling must solve it.
    let f = fixture();
    let c = &f["curvilinear_thesis"];
    let omega = f["meta"]["parameters"]["omega_rad_s"].as_f64().unwrap();
    let a0 = c["a0_m"].as_f64().unwrap();
    let (a, b) = curvilinear::system(omega, a0);
    assert!((a - mat::<6, 6>(&c["A"])).abs().max() < 1e-9);
    let a2 = a0 * a0;
    let q = [10.0 * a2, 10.0 * a2, 1.0, 10.0 * a2, 10.0 * a2, 1.0];
    let r = [1e14 * a2, 1e15 * a2, 1e15];
    let l = lqr(&a, &b, &q, &r).unwrap();
    let pref: Matrix6<f64> = mat(&c["reference"]["P"]);
    let kref: Matrix3x6<f64> = mat(&c["reference"]["K"]);
    let ep = entrywise_rel(&l.p, &pref);
    assert!(ep < 1e-9, "P entrywise error {ep:e}");
    for i in 0..3 {
        for j in 0..6 {
            let rr = kref[(i, j)];
            if rr != 0.0 {
                assert!(
                    ((l.k[(i, j)] - rr) / rr).abs() < 1e-8,
                    "K[{i},{j}] = {} vs {rr}",
                    l.k[(i, j)]
                );
            } else {
                assert!(l.k[(i, j)].abs() < 1e-20);
            }
        }
    }
    // The result solves the *unscaled* problem: its relative residual is at rounding
    // level (the fixture's exact P rounded to double: 4.5e-17).
    let rel = relative_residual(&a, &b, &diag6(&q), &diag3(&r), &l.p);
    assert!(rel < 1e-12, "relative residual {rel:e}");
    assert!(care_residual(&a, &b, &diag6(&q), &diag3(&r), &l.p)
        .iter()
        .all(|v| v.is_finite()));
    // Closed loop is stable with the reference eigenvalues' slowest real part.
    let cl = a + b * l.k;
    let eig = cl.complex_eigenvalues();
    let slowest = eig.iter().map(|e| e.re).fold(f64::NEG_INFINITY, f64::max);
    let ref_slowest = c["reference"]["closed_loop_eigenvalues_re_im"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e[0].as_f64().unwrap())
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(slowest < 0.0);
    assert!(
        ((slowest - ref_slowest) / ref_slowest).abs() < 1e-6,
        "{slowest} vs {ref_slowest}"
    );
}

#[test]
fn hcw_closed_form_matches_matrix_exponential() {
    // Reference: `tools/fixtures/gen_hcw_reference.py`, mpmath 50-digit expm(A t) x0.
    let text = include_str!("fixtures/hcw_reference.json");
    let f: Value = serde_json::from_str(text).unwrap();
    let omega = f["meta"]["parameters"]["omega_rad_s"].as_f64().unwrap();
    let x0 = f["x0"].as_array().unwrap();
    let x0 = nalgebra::Vector6::from_iterator(x0.iter().map(|v| v.as_f64().unwrap()));
    let samples = f["samples"].as_array().unwrap();
    assert_eq!(samples.len(), 3);
    for s in samples {
        let t = s["t_s"].as_f64().unwrap();
        let want = nalgebra::Vector6::from_iterator(
            s["state"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap()),
        );
        let got = hcw::propagate(&x0, omega, t);
        assert!((got - want).norm() < 1e-9, "t = {t}: {got} vs {want}");
        assert!((hcw::stm(omega, t) * x0 - want).norm() < 1e-9);
    }
}
