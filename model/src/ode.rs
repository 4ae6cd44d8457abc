//! Fixed-step explicit Runge–Kutta integrators for one satellite's 6-dimensional state.
//!
//! The thesis integrates with the classic RK4 at 60 s (sec. 3). The simulator splits
//! each control step into substeps; [`Method`] selects the scheme:
//! * `Rk4`: classic 4th-order Runge–Kutta (Butcher tableau 0; ½,½; ½,0,½; 1,0,0,1;
//!   b = 1/6, 1/3, 1/3, 1/6);
//! * `Dp5`: the 5th-order solution of Dormand & Prince (1980), "A family of embedded
//!   Runge–Kutta formulae", J. Comp. Appl. Math. 6, 19–26, used as a fixed-step method.

use nalgebra::Vector6;
use serde::{Deserialize, Serialize};

pub type Y = Vector6<f64>;

/// Integration scheme.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Rk4,
    Dp5,
}

impl Method {
    /// Number of right-hand-side evaluations per step.
    pub fn stages(self) -> usize {
        match self {
            Method::Rk4 => 4,
            Method::Dp5 => 6,
        }
    }
}

/// One step of size h from (t, y) of ẏ = f(t, y).
#[inline]
pub fn step(m: Method, f: &mut impl FnMut(f64, &Y) -> Y, t: f64, y: &Y, h: f64) -> Y {
    match m {
        Method::Rk4 => rk4(f, t, y, h),
        Method::Dp5 => dp5(f, t, y, h),
    }
}

/// Integrates from t0 to t1 in `n` equal steps.
pub fn integrate(
    m: Method,
    f: &mut impl FnMut(f64, &Y) -> Y,
    t0: f64,
    y0: &Y,
    t1: f64,
    n: usize,
) -> Y {
    let n = n.max(1);
    let h = (t1 - t0) / n as f64;
    let mut y = *y0;
    for k in 0..n {
        y = step(m, f, t0 + k as f64 * h, &y, h);
    }
    y
}

/// Classic RK4.
#[inline]
pub fn rk4(f: &mut impl FnMut(f64, &Y) -> Y, t: f64, y: &Y, h: f64) -> Y {
    let k1 = f(t, y);
    let k2 = f(t + 0.5 * h, &(y + 0.5 * h * k1));
    let k3 = f(t + 0.5 * h, &(y + 0.5 * h * k2));
    let k4 = f(t + h, &(y + h * k3));
    y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
}

/// Dormand–Prince 5th-order step (the propagating solution of DOPRI5(4)).
#[inline]
pub fn dp5(f: &mut impl FnMut(f64, &Y) -> Y, t: f64, y: &Y, h: f64) -> Y {
    let k1 = f(t, y);
    let k2 = f(t + h / 5.0, &(y + h * (k1 / 5.0)));
    let k3 = f(t + 0.3 * h, &(y + h * (3.0 / 40.0 * k1 + 9.0 / 40.0 * k2)));
    let k4 = f(
        t + 0.8 * h,
        &(y + h * (44.0 / 45.0 * k1 - 56.0 / 15.0 * k2 + 32.0 / 9.0 * k3)),
    );
    let k5 = f(
        t + 8.0 / 9.0 * h,
        &(y + h
            * (19372.0 / 6561.0 * k1 - 25360.0 / 2187.0 * k2 + 64448.0 / 6561.0 * k3
                - 212.0 / 729.0 * k4)),
    );
    let k6 = f(
        t + h,
        &(y + h
            * (9017.0 / 3168.0 * k1 - 355.0 / 33.0 * k2
                + 46732.0 / 5247.0 * k3
                + 49.0 / 176.0 * k4
                - 5103.0 / 18656.0 * k5)),
    );
    y + h
        * (35.0 / 384.0 * k1 + 500.0 / 1113.0 * k3 + 125.0 / 192.0 * k4 - 2187.0 / 6784.0 * k5
            + 11.0 / 84.0 * k6)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Harmonic oscillator in each pair (x, v): exact solution cos/sin.
    fn osc(_t: f64, y: &Y) -> Y {
        Y::new(y[3], y[4], y[5], -y[0], -y[1], -y[2])
    }

    #[test]
    fn convergence_orders() {
        // Halving h divides the global error by 2^p: p = 4 (RK4), 5 (DP5).
        let y0 = Y::new(1.0, 0.0, 0.5, 0.0, 1.0, 0.0);
        let exact = |t: f64| {
            Y::new(
                t.cos(),
                t.sin(),
                0.5 * t.cos(),
                -t.sin(),
                t.cos(),
                -0.5 * t.sin(),
            )
        };
        for (m, p) in [(Method::Rk4, 4.0), (Method::Dp5, 5.0)] {
            let e1 = (integrate(m, &mut osc, 0.0, &y0, 10.0, 100) - exact(10.0)).norm();
            let e2 = (integrate(m, &mut osc, 0.0, &y0, 10.0, 200) - exact(10.0)).norm();
            let order = (e1 / e2).log2();
            assert!((order - p).abs() < 0.25, "{m:?}: order {order}");
        }
    }
}
