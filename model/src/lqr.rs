//! Continuous algebraic Riccati equation and LQR gains for the 6×6 / 6×3 systems of
//! thesis eq. (9) and (14).
//!
//! CARE: AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0, gain K = −R⁻¹ Bᵀ P so that u = K e
//! (thesis sec. 2.2; the thesis prints a stray transpose, PBᵀR⁻¹BᵀP).
//!
//! The thesis's weights are badly scaled (R ≈ 1e15 against errors of 1e3 m; with the
//! curvilinear model's a0²-scaled weights the entries span 1e14–1e28). The solver
//! therefore (1) scales state and input, x = T x̃, u = S ũ with T = diag(1/√Q_ii),
//! S = diag(1/√R_kk), so that Q̃ = I and R̃ = I; (2) solves the scaled CARE with the
//! matrix sign function of the Hamiltonian (Newton iteration with determinant
//! scaling; Byers 1987, Roberts 1971); (3) refines with Newton–Kleinman steps
//! (Kleinman 1968) whose Lyapunov equations are solved by Kronecker vectorisation;
//! (4) maps back: P = T⁻¹ P̃ T⁻¹, K = S K̃ T⁻¹.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x6, Matrix6, Matrix6x3, SMatrix, Vector6};

type M12 = SMatrix<f64, 12, 12>;

/// Why a CARE could not be solved.
#[derive(Debug, Clone, PartialEq)]
pub enum CareError {
    /// Q or R is not a positive diagonal (the scaling needs positive diagonals).
    BadWeights(String),
    /// A matrix inversion in the sign iteration failed (e.g. eigenvalues on the
    /// imaginary axis: the problem is not stabilizable/detectable).
    Singular,
    /// The iteration did not converge.
    NoConvergence,
}

impl std::fmt::Display for CareError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CareError::BadWeights(s) => write!(f, "LQR weights: {s}"),
            CareError::Singular => write!(f, "CARE: singular Hamiltonian iteration"),
            CareError::NoConvergence => write!(f, "CARE: sign iteration did not converge"),
        }
    }
}
impl std::error::Error for CareError {}

/// Result of an LQR design.
#[derive(Debug, Clone)]
pub struct Lqr {
    /// Riccati solution P (symmetric positive definite).
    pub p: Matrix6<f64>,
    /// Gain K = −R⁻¹ Bᵀ P (u = K e).
    pub k: Matrix3x6<f64>,
    /// Relative residual of the unscaled CARE (see [`relative_residual`]).
    pub residual: f64,
}

/// Diagonal weight matrices from their diagonals.
pub fn diag6(q: &[f64; 6]) -> Matrix6<f64> {
    Matrix6::from_diagonal(&Vector6::from_column_slice(q))
}
pub fn diag3(r: &[f64; 3]) -> Matrix3<f64> {
    Matrix3::from_diagonal(&nalgebra::Vector3::from_column_slice(r))
}

/// The CARE residual AᵀP + PA − P B R⁻¹ Bᵀ P + Q.
pub fn care_residual(
    a: &Matrix6<f64>,
    b: &Matrix6x3<f64>,
    q: &Matrix6<f64>,
    r: &Matrix3<f64>,
    p: &Matrix6<f64>,
) -> Matrix6<f64> {
    let rinv = r.try_inverse().unwrap_or_else(Matrix3::zeros);
    a.transpose() * p + p * a - p * b * rinv * b.transpose() * p + q
}

/// LQR with diagonal weights, robust to bad scaling (see the module docs).
pub fn lqr(
    a: &Matrix6<f64>,
    b: &Matrix6x3<f64>,
    q: &[f64; 6],
    r: &[f64; 3],
) -> Result<Lqr, CareError> {
    if q.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(CareError::BadWeights(format!(
            "Q diagonal must be positive, got {q:?}"
        )));
    }
    if r.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(CareError::BadWeights(format!(
            "R diagonal must be positive, got {r:?}"
        )));
    }
    let t = Vector6::from_iterator(q.iter().map(|v| 1.0 / v.sqrt()));
    let s = nalgebra::Vector3::from_iterator(r.iter().map(|v| 1.0 / v.sqrt()));
    let tm = Matrix6::from_diagonal(&t);
    let tinv = Matrix6::from_diagonal(&t.map(|v| 1.0 / v));
    let sm = Matrix3::from_diagonal(&s);
    let at = tinv * a * tm;
    let bt = tinv * b * sm;
    let qt = Matrix6::identity();
    let rt = Matrix3::identity();
    let mut pt = care_sign(&at, &bt, &qt, &rt)?;
    for _ in 0..3 {
        pt = kleinman_step(&at, &bt, &qt, &pt).unwrap_or(pt);
    }
    pt = 0.5 * (pt + pt.transpose());
    let kt = -(bt.transpose() * pt);
    let p = tinv * pt * tinv;
    let k = sm * kt * tinv;
    let p = 0.5 * (p + p.transpose());
    let residual = relative_residual(a, b, &diag6(q), &diag3(r), &p);
    Ok(Lqr { p, k, residual })
}

/// Relative CARE residual ‖AᵀP + PA − PGP + Q‖_F / (‖AᵀP‖_F + ‖PA‖_F + ‖PGP‖_F + ‖Q‖_F),
/// G = B R⁻¹ Bᵀ, every term measured in the coordinates scaled by T = diag(1/√Q_ii)
/// (T X T), so that entries of very different magnitude count alike. An exact P rounded
/// to double gives ≈ 1e-16.
pub fn relative_residual(
    a: &Matrix6<f64>,
    b: &Matrix6x3<f64>,
    q: &Matrix6<f64>,
    r: &Matrix3<f64>,
    p: &Matrix6<f64>,
) -> f64 {
    let t = Matrix6::from_diagonal(&q.diagonal().map(|v| 1.0 / v.sqrt()));
    let rinv = r.try_inverse().unwrap_or_else(Matrix3::zeros);
    let sc = |m: Matrix6<f64>| (t * m * t).norm();
    let atp = a.transpose() * p;
    let pa = p * a;
    let pgp = p * b * rinv * b.transpose() * p;
    let res = atp + pa - pgp + q;
    sc(res) / (sc(atp) + sc(pa) + sc(pgp) + sc(*q))
}

/// Solves a (well-scaled) CARE by the matrix sign function of the Hamiltonian
/// H = [[A, −G], [−Q, −Aᵀ]], G = B R⁻¹ Bᵀ: the stable invariant subspace is
/// range [I; P], so (sign H + I)[I; P] = 0, solved for P by least squares.
pub fn care_sign(
    a: &Matrix6<f64>,
    b: &Matrix6x3<f64>,
    q: &Matrix6<f64>,
    r: &Matrix3<f64>,
) -> Result<Matrix6<f64>, CareError> {
    let rinv = r.try_inverse().ok_or(CareError::Singular)?;
    let g = b * rinv * b.transpose();
    let mut h = M12::zeros();
    h.fixed_view_mut::<6, 6>(0, 0).copy_from(a);
    h.fixed_view_mut::<6, 6>(0, 6).copy_from(&(-g));
    h.fixed_view_mut::<6, 6>(6, 0).copy_from(&(-q));
    h.fixed_view_mut::<6, 6>(6, 6).copy_from(&(-a.transpose()));
    let mut z = h;
    let mut converged = false;
    for _ in 0..100 {
        let lu = z.lu();
        let det = lu.determinant();
        let zinv = lu.try_inverse().ok_or(CareError::Singular)?;
        let c = if det.is_finite() && det != 0.0 {
            det.abs().powf(-1.0 / 12.0)
        } else {
            1.0
        };
        let zn = 0.5 * (c * z + zinv / c);
        let diff = (zn - z).norm() / zn.norm();
        z = zn;
        if diff < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged || !z.iter().all(|v| v.is_finite()) {
        return Err(CareError::NoConvergence);
    }
    let w = z + M12::identity();
    // [W12; W22] P = −[W11; W21]
    let lhs = DMatrix::from_fn(12, 6, |i, j| w[(i, j + 6)]);
    let rhs = DMatrix::from_fn(12, 6, |i, j| -w[(i, j)]);
    let svd = lhs.svd(true, true);
    let sol = svd.solve(&rhs, 1e-14).map_err(|_| CareError::Singular)?;
    let p = Matrix6::from_fn(|i, j| sol[(i, j)]);
    Ok(0.5 * (p + p.transpose()))
}

/// One Newton–Kleinman step: with K = R⁻¹BᵀP_k (R = I here) and A_k = A − BK,
/// solve A_kᵀ P + P A_k = −(Q + Kᵀ K).
fn kleinman_step(
    a: &Matrix6<f64>,
    b: &Matrix6x3<f64>,
    q: &Matrix6<f64>,
    p: &Matrix6<f64>,
) -> Option<Matrix6<f64>> {
    let k = b.transpose() * p;
    let ak = a - b * k;
    let m = q + k.transpose() * k;
    lyapunov(&ak, &m)
}

/// Solves Aᵀ X + X A = −M by Kronecker vectorisation:
/// (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(X) = −vec(M) (column-major vec).
pub fn lyapunov(a: &Matrix6<f64>, m: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    let n = 6;
    let at = a.transpose();
    let mut big = DMatrix::<f64>::zeros(n * n, n * n);
    for i in 0..n {
        for j in 0..n {
            // vec index of X(i,j) is j*n + i; equation for entry (i, j):
            // Σ_k Aᵀ(i,k) X(k,j) + Σ_k X(i,k) A(k,j) = −M(i,j)
            let row = j * n + i;
            for k in 0..n {
                big[(row, j * n + k)] += at[(i, k)];
                big[(row, k * n + i)] += a[(k, j)];
            }
        }
    }
    let rhs = DVector::from_iterator(n * n, (0..n * n).map(|idx| -m[(idx % n, idx / n)]));
    let x = big.lu().solve(&rhs)?;
    let xm = Matrix6::from_fn(|i, j| x[j * n + i]);
    Some(0.5 * (xm + xm.transpose()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn double_integrator_closed_form() {
        // Textbook: A = [[0,1],[0,0]], B = [0;1], Q = I, R = 1 → P = [[√3, 1], [1, √3]].
        // Embedded in the 6×6 form: three decoupled double integrators.
        let mut a = Matrix6::zeros();
        for k in 0..3 {
            a[(k, k + 3)] = 1.0;
        }
        let mut b = Matrix6x3::zeros();
        for k in 0..3 {
            b[(k + 3, k)] = 1.0;
        }
        let l = lqr(&a, &b, &[1.0; 6], &[1.0; 3]).unwrap();
        let s3 = 3f64.sqrt();
        for k in 0..3 {
            assert_relative_eq!(l.p[(k, k)], s3, epsilon = 1e-12);
            assert_relative_eq!(l.p[(k, k + 3)], 1.0, epsilon = 1e-12);
            assert_relative_eq!(l.p[(k + 3, k + 3)], s3, epsilon = 1e-12);
            assert_relative_eq!(l.k[(k, k)], -1.0, epsilon = 1e-12);
            assert_relative_eq!(l.k[(k, k + 3)], -s3, epsilon = 1e-12);
        }
        assert!(l.residual < 1e-12);
    }

    #[test]
    fn lyapunov_solves() {
        let a = Matrix6::from_fn(|i, j| {
            if i == j {
                -1.0 - i as f64
            } else {
                0.1 * (i as f64 - j as f64)
            }
        });
        let m = Matrix6::identity();
        let x = lyapunov(&a, &m).unwrap();
        assert_relative_eq!(a.transpose() * x + x * a, -m, epsilon = 1e-12);
    }
}
