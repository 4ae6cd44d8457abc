//! Reference frames: ECI and the orbital frame OSK_i of a satellite (docs/design.md §2,
//! thesis sec. 1.1).
//!
//! OSK_i: e3 = r/|r| (radial, up), e2 = (r×v)/|r×v| (orbit normal), e1 = e2×e3
//! (≈ along-track). Coordinates (x, y, z) = (along-track, cross-track, radial).
//! The frame rotates about e2 with the orbital rate ω = |r×v|/|r|².

use crate::V3;
use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

/// An inertial (ECI) state: position in m, velocity in m/s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cartesian {
    pub r: V3,
    pub v: V3,
}

impl Cartesian {
    pub fn new(r: V3, v: V3) -> Self {
        Self { r, v }
    }
    /// State as a 6-vector [r, v].
    pub fn to_vec6(&self) -> nalgebra::Vector6<f64> {
        nalgebra::Vector6::new(self.r.x, self.r.y, self.r.z, self.v.x, self.v.y, self.v.z)
    }
    pub fn from_vec6(y: &nalgebra::Vector6<f64>) -> Self {
        Self {
            r: V3::new(y[0], y[1], y[2]),
            v: V3::new(y[3], y[4], y[5]),
        }
    }
}

/// A relative state in a rotating orbital frame: position ρ (m) and velocity ρ̇ (m/s),
/// components (x, y, z) = (along-track, cross-track, radial).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Relative {
    pub p: V3,
    pub v: V3,
}

impl Relative {
    pub fn to_vec6(&self) -> nalgebra::Vector6<f64> {
        nalgebra::Vector6::new(self.p.x, self.p.y, self.p.z, self.v.x, self.v.y, self.v.z)
    }
    pub fn from_vec6(y: &nalgebra::Vector6<f64>) -> Self {
        Self {
            p: V3::new(y[0], y[1], y[2]),
            v: V3::new(y[3], y[4], y[5]),
        }
    }
}

/// The orbital frame OSK of one satellite at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbitalFrame {
    /// Rows are e1, e2, e3 in ECI: `rot * v_eci` gives OSK components.
    pub rot: Matrix3<f64>,
    /// Orbital rate ω = |r×v| / |r|² (rad/s), the frame's rotation rate about e2.
    pub omega: f64,
}

impl OrbitalFrame {
    /// Builds OSK from an ECI state: e3 = r/|r|, e2 = r×v/|r×v|, e1 = e2×e3 (docs/design.md §2).
    pub fn from_state(s: &Cartesian) -> Self {
        let h = s.r.cross(&s.v);
        let r2 = s.r.norm_squared();
        let e3 = s.r / r2.sqrt();
        let e2 = h / h.norm();
        let e1 = e2.cross(&e3);
        let rot = Matrix3::from_rows(&[e1.transpose(), e2.transpose(), e3.transpose()]);
        Self {
            rot,
            omega: h.norm() / r2,
        }
    }
    pub fn e1(&self) -> V3 {
        self.rot.row(0).transpose()
    }
    pub fn e2(&self) -> V3 {
        self.rot.row(1).transpose()
    }
    pub fn e3(&self) -> V3 {
        self.rot.row(2).transpose()
    }
    /// ECI vector → OSK components.
    #[inline]
    pub fn to_local(&self, v: &V3) -> V3 {
        self.rot * v
    }
    /// OSK components → ECI vector.
    pub fn to_eci(&self, v: &V3) -> V3 {
        self.rot.transpose() * v
    }
    /// The frame's angular velocity in OSK components, ω e2 = (0, ω, 0).
    #[inline]
    pub fn omega_local(&self) -> V3 {
        V3::new(0.0, self.omega, 0.0)
    }
}

/// Orbital rate of a state, ω = |r×v|/|r|² (rad/s).
pub fn orbital_rate(s: &Cartesian) -> f64 {
    s.r.cross(&s.v).norm() / s.r.norm_squared()
}

/// Mean motion of a circular orbit of radius `a`: n = sqrt(μ/a³).
pub fn circular_rate(mu: f64, a: f64) -> f64 {
    (mu / (a * a * a)).sqrt()
}

/// Relative state of satellite j in the rotating frame OSK_i (docs/design.md §2):
/// ρ = R_i (r_j − r_i), ρ̇ = R_i (v_j − v_i) − ω × ρ.
pub fn relative_state(i: &Cartesian, j: &Cartesian) -> Relative {
    relative_in_frame(&OrbitalFrame::from_state(i), i, j)
}

/// [`relative_state`] with OSK_i already built (the frame of `i`).
#[inline]
pub fn relative_in_frame(f: &OrbitalFrame, i: &Cartesian, j: &Cartesian) -> Relative {
    let p = f.to_local(&(j.r - i.r));
    let v = f.to_local(&(j.v - i.v)) - f.omega_local().cross(&p);
    Relative { p, v }
}

/// Inverse of [`relative_state`]: the ECI state of j from i's ECI state and j's
/// relative state in OSK_i: r_j = r_i + Rᵀρ, v_j = v_i + Rᵀ(ρ̇ + ω×ρ).
pub fn absolute_state(i: &Cartesian, rel: &Relative) -> Cartesian {
    let f = OrbitalFrame::from_state(i);
    Cartesian {
        r: i.r + f.to_eci(&rel.p),
        v: i.v + f.to_eci(&(rel.v + f.omega_local().cross(&rel.p))),
    }
}

/// ECI state of a circular orbit from (radius, inclination, RAAN, argument of
/// latitude), all angles in radians: r = a(cos Ω cos u − sin Ω sin u cos i, …).
pub fn circular_orbit(mu: f64, a: f64, inc: f64, raan: f64, arg_lat: f64) -> Cartesian {
    let (su, cu) = arg_lat.sin_cos();
    let (so, co) = raan.sin_cos();
    let (si, ci) = inc.sin_cos();
    // Unit vectors of the perifocal-like frame: P along the node, Q 90° ahead in-plane.
    let p = V3::new(co, so, 0.0);
    let q = V3::new(-so * ci, co * ci, si);
    let vc = (mu / a).sqrt();
    Cartesian {
        r: a * (cu * p + su * q),
        v: vc * (-su * p + cu * q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    const MU: f64 = 3.986e14;

    fn leo() -> Cartesian {
        circular_orbit(MU, 6.75e6, 51.7f64.to_radians(), 0.3, 1.1)
    }

    #[test]
    fn frame_is_right_handed_and_orthonormal() {
        let f = OrbitalFrame::from_state(&leo());
        let r = f.rot * f.rot.transpose();
        assert_relative_eq!(r, Matrix3::identity(), epsilon = 1e-14);
        assert_relative_eq!(f.rot.determinant(), 1.0, epsilon = 1e-14);
        // Along-track axis is the velocity direction for a circular orbit.
        let s = leo();
        assert_relative_eq!(f.e1(), s.v.normalize(), epsilon = 1e-12);
        assert_relative_eq!(f.omega, circular_rate(MU, 6.75e6), epsilon = 1e-15);
    }

    #[test]
    fn self_is_origin_at_rest() {
        let s = leo();
        let rel = relative_state(&s, &s);
        assert_eq!(rel.p.norm(), 0.0);
        assert_eq!(rel.v.norm(), 0.0);
    }

    #[test]
    fn co_orbiting_neighbour_is_at_rest_in_rotating_frame() {
        // Two points of the same circular orbit, 100 m apart along the orbit:
        // in OSK the neighbour is (≈100, 0, ≈-r(1-cos)) and its velocity ~0 (the
        // frame co-rotates), up to the curvature term.
        let a = 6.75e6;
        let du = 100.0 / a;
        let i = circular_orbit(MU, a, 0.9, 0.2, 0.4);
        let j = circular_orbit(MU, a, 0.9, 0.2, 0.4 + du);
        let rel = relative_state(&i, &j);
        assert_relative_eq!(rel.p.x, a * du.sin(), epsilon = 1e-6);
        assert!(rel.p.y.abs() < 1e-6);
        assert_relative_eq!(rel.p.z, -a * (1.0 - du.cos()), epsilon = 1e-6);
        assert!(rel.v.norm() < 1e-9, "rel v {}", rel.v);
    }

    proptest! {
        #[test]
        fn relative_round_trip(
            inc in 0.1f64..3.0, raan in 0.0f64..6.2, u in 0.0f64..6.2,
            dx in -5e3f64..5e3, dy in -5e3f64..5e3, dz in -5e3f64..5e3,
            dvx in -5.0f64..5.0, dvy in -5.0f64..5.0, dvz in -5.0f64..5.0,
            ecc in -30.0f64..30.0,
        ) {
            let mut i = circular_orbit(MU, 6.75e6, inc, raan, u);
            i.v += i.r.normalize() * ecc; // make it non-circular
            let rel = Relative { p: V3::new(dx, dy, dz), v: V3::new(dvx, dvy, dvz) };
            let j = absolute_state(&i, &rel);
            let back = relative_state(&i, &j);
            prop_assert!((back.p - rel.p).norm() < 1e-6);
            prop_assert!((back.v - rel.v).norm() < 1e-9);
        }

        #[test]
        fn local_eci_round_trip(x in -1e7f64..1e7, y in -1e7f64..1e7, z in -1e7f64..1e7) {
            let f = OrbitalFrame::from_state(&leo());
            let v = V3::new(x, y, z);
            prop_assert!((f.to_eci(&f.to_local(&v)) - v).norm() < 1e-7);
        }
    }
}
