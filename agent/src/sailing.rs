//! A controller that plans with what one sail can really do (`control.law = "sailing"`).
//!
//! One sail at authority k = ρ v² S/m reaches only k·[p(θ), g(θ) cos φ, g(θ) sin φ]:
//! every bit of lift comes with 6–8× as much drag, and nothing pushes forward. So the
//! roles are separated (docs/sailing.md):
//!
//! * **swarm drag level** D(t) per unit k, which every agent computes alike from the
//!   scenario and from the swarm's state as it sees it: high (the lift attitude's drag,
//!   times the lift duty) during a *build phase*, low (`hold_drag`) after it. The
//!   common level costs only altitude: all satellites lose it together.
//! * **in-plane steering** by differential drag δd around D: a discrete LQR on the
//!   satellite's in-plane error relative to the swarm centroid (x, z, ẋ, ż) with the
//!   along-track force as its only input.
//! * **out-of-plane building** by lift along ±e2 phased with the satellite's own
//!   out-of-plane error velocity, a_y = −sat(2ζω ė_y) (bang-bang while far), in arcs of
//!   half-width α around the peaks of |ė_y| (α = 90°: continuously). The lateral force
//!   an attitude makes that is not wanted along e2 is turned into the radial direction,
//!   with alternating sign from step to step, so that it averages out.
//!
//! The attitude is the control variable: θ is found from the drag wanted (p is monotonic
//! on [0, π/2]), φ from the split of the lift between e2 and ±e3, and the force reported
//! is k·planar_force(attitude), on the reachable set by construction.
//!
//! Errors are taken relative to the swarm centroid as the agent sees it (mean of its
//! own and the peers' relative states), against its pixel's reference minus the mean
//! reference of the live satellites — exactly how docs/design.md §7 measures the image.

use crate::arcs::ArcTable;
use crate::controller::Controller;
use model::aero::{self, Attitude};
use model::frames::Relative;
use model::hcw;
use model::reference::pixel_references;
use model::V3;
use msgs::sailing::{SailingConfig, Scheme};
use msgs::{Command, Estimate};
use nalgebra::{Matrix4, RowVector4, Vector4};
use std::collections::VecDeque;

/// State the sailing controller keeps between steps.
#[derive(Clone, Debug, Default)]
pub struct SailingState {
    /// The build phase has ended (latched; every agent evaluates it at the same steps).
    pub built: bool,
    /// Hold-phase acceleration cap in force, m/s² (`hold_full_m`; re-evaluated at the
    /// build-check steps, so that every agent flies the same level).
    pub hold_level: Option<f64>,
    /// Cached in-plane gain and the ω and step it was designed for.
    gain: Option<(f64, f64, RowVector4<f64>)>,
    /// Phased scheme: the reachable set and the arc law's orbit means, and the build
    /// price with its orbit-mean drag.
    table: Option<(ArcTable, f64, f64)>,
    /// Phased scheme: this satellite is still building its out-of-plane amplitude.
    pub lifting: bool,
    /// Centroid radius over the last orbit (`orbit_mean_budget`), and the first full
    /// orbit's mean, m.
    radius_hist: VecDeque<f64>,
    radius_ref: Option<f64>,
    /// Diagnostics of the last step (for tests and plots).
    pub last: Diagnostics,
}

/// What the controller saw and decided at its last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Diagnostics {
    /// Own position and velocity error relative to the swarm centroid, OSK, against
    /// the reference.
    pub error_p: V3,
    pub error_v: V3,
    /// Own out-of-plane error amplitude, m.
    pub amp_y: f64,
    /// The build-phase quantile of the swarm's out-of-plane amplitudes, m.
    pub swarm_amp_q: f64,
    /// Swarm drag level D and this satellite's drag d, per unit k.
    pub swarm_drag: f64,
    pub drag: f64,
    /// Out-of-plane acceleration wanted, m/s².
    pub ay_wanted: f64,
    /// The satellite is inside a lift arc.
    pub in_arc: bool,
    /// Centroid altitude lost since t = 0, km.
    pub spent_km: f64,
    /// Phased scheme: building (flying the arc law) at this step, and the drag price.
    pub lifting: bool,
    pub price: f64,
    /// Phased scheme, building: the arc law's own drag and θ at this step (before the
    /// margin and the in-plane trim), per unit k and rad.
    pub law_drag: f64,
    pub law_theta: f64,
}

/// θ with |p(θ)| = d (per unit k), by bisection (|p| rises monotonically on [0, π/2]).
pub fn theta_for_drag(d: f64, c: &aero::AeroCoeffs) -> f64 {
    let (mut lo, mut hi) = (0.0, std::f64::consts::FRAC_PI_2);
    if d <= 0.0 {
        return 0.0;
    }
    if d >= aero::p(hi, c).abs() {
        return hi;
    }
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if aero::p(m, c).abs() < d {
            lo = m;
        } else {
            hi = m;
        }
    }
    0.5 * (lo + hi)
}

/// The attitude that makes drag `d` (per unit k) with lateral force, per unit k,
/// `ly` along e2 (clipped to what θ gives) and the rest along `zsign`·e3.
/// Returns the attitude and the lateral force actually made along e2 (per unit k).
pub fn attitude_for(d: f64, ly: f64, zsign: f64, c: &aero::AeroCoeffs) -> (Attitude, f64) {
    let theta = theta_for_drag(d, c);
    let l = aero::g(theta, c).abs();
    if l <= 0.0 {
        return (Attitude { theta, phi: 0.0 }, 0.0);
    }
    let fy = ly.clamp(-l, l);
    let fz = zsign * (l * l - fy * fy).max(0.0).sqrt();
    // Lateral force = g (cos φ, sin φ) with g < 0: (cos φ, sin φ) = −(fy, fz)/l.
    let phi = (-fz).atan2(-fy);
    (Attitude { theta, phi }, fy)
}

/// Discrete-time LQR gain of the in-plane HCW motion (x, z, ẋ, ż) with the along-track
/// acceleration held over a step `dt` as the only input: u = −K e.
pub fn inplane_gain(omega: f64, dt: f64, cfg: &SailingConfig) -> RowVector4<f64> {
    const IDX: [usize; 4] = [0, 2, 3, 5];
    let sub = |m: &nalgebra::Matrix6<f64>| Matrix4::from_fn(|r, c| m[(IDX[r], IDX[c])]);
    let a = sub(&hcw::stm(omega, dt));
    // B_d = ∫0^dt Φ(dt − τ) e_ẋ dτ by Simpson's rule.
    let col = |t: f64| {
        let m = hcw::stm(omega, t);
        Vector4::new(m[(0, 3)], m[(2, 3)], m[(3, 3)], m[(5, 3)])
    };
    let b = dt / 6.0 * (col(dt) + 4.0 * col(0.5 * dt) + col(0.0));
    let (ps, vs) = (cfg.inplane_pos_m, cfg.inplane_vel_mps);
    let q = Matrix4::from_diagonal(&Vector4::new(
        cfg.inplane_x_weight / (ps * ps),
        1.0 / (ps * ps),
        1.0 / (vs * vs),
        1.0 / (vs * vs),
    ));
    let r = 1.0 / (cfg.inplane_acc_mps2 * cfg.inplane_acc_mps2);
    let mut p = q;
    let mut k = RowVector4::zeros();
    for _ in 0..200_000 {
        let pb = p * b;
        let s = r + (b.transpose() * pb)[(0, 0)];
        k = (pb.transpose() * a) / s;
        let next = q + a.transpose() * p * a - a.transpose() * pb * k;
        let change = (next - p).norm() / next.norm();
        p = next;
        if change < 1e-13 {
            break;
        }
    }
    k
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let pos = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

/// The command of step `est.step` for `control.law = "sailing"`.
pub fn command(ctrl: &mut Controller, est: &Estimate) -> Command {
    let mut cmd = Command {
        step: est.step,
        sat: ctrl.sat,
        ..Default::default()
    };
    if est.peers.is_empty() {
        cmd.attitude = Attitude::EDGE_ON;
        return cmd;
    }
    let cfg = ctrl.cfg.sailing.clone();
    let c = ctrl.cfg.coeffs;
    let k = ctrl.authority(est);
    let ph = ctrl.phase(est);
    let w = ph.omega;
    let refs = pixel_references(&ctrl.cfg.pixels, &ph);

    // Centroid of the live swarm relative to me (OSK_i), and the mean reference.
    let n = est.peers.len() as f64 + 1.0;
    let mut cp = V3::zeros();
    let mut cv = V3::zeros();
    let mut rp = refs[ctrl.sat].p;
    let mut rv = refs[ctrl.sat].v;
    for peer in &est.peers {
        cp += peer.rel.p;
        cv += peer.rel.v;
        rp += refs[peer.sat].p;
        rv += refs[peer.sat].v;
    }
    let (cp, cv, rp, rv) = (cp / n, cv / n, rp / n, rv / n);
    let err = |s: usize, p: V3, v: V3| Relative {
        p: p - cp - (refs[s].p - rp),
        v: v - cv - (refs[s].v - rv),
    };
    let amp = |e: &Relative| (e.p.y * e.p.y + (e.v.y / w) * (e.v.y / w)).sqrt();
    let own = err(ctrl.sat, V3::zeros(), V3::zeros());
    let amp_own = amp(&own);

    // Outer loop: the build phase, evaluated by every agent at the same steps.
    let a0 = (ctrl.cfg.mu / (ctrl.cfg.clock.omega0 * ctrl.cfg.clock.omega0)).cbrt();
    let centroid = Controller::centroid(est);
    // All separated, by the launch schedule (a satellite need not hear everyone).
    let separated = est.t >= ctrl.cfg.all_separated_s;
    let mut spent_km = (a0 - centroid.r.norm()) / 1e3;
    if cfg.orbit_mean_budget {
        // Mean centroid radius over the last orbit, against the first full orbit's mean
        // after separation: the J2 and eccentricity oscillations (± several km at
        // 300 km) average out, so neighbouring budgets end the build at different steps.
        let len = ((std::f64::consts::TAU / ctrl.cfg.clock.omega0) / ctrl.cfg.step_s.max(1.0))
            .round()
            .max(1.0) as usize;
        let st = &mut ctrl.sailing;
        if separated {
            st.radius_hist.push_back(centroid.r.norm());
            while st.radius_hist.len() > len {
                st.radius_hist.pop_front();
            }
        }
        if st.radius_hist.len() == len {
            let mean = st.radius_hist.iter().sum::<f64>() / len as f64;
            let r0 = *st.radius_ref.get_or_insert(mean);
            spent_km = (r0 - mean) / 1e3;
        } else {
            spent_km = 0.0;
        }
    }
    let mut amps: Vec<f64> = est
        .peers
        .iter()
        .map(|pr| amp(&err(pr.sat, pr.rel.p, pr.rel.v)))
        .collect();
    amps.push(amp_own);
    let swarm_q = quantile(&mut amps, cfg.build_quantile);
    let check = cfg.build_check_steps.max(1);
    if !ctrl.sailing.built && est.step.is_multiple_of(check) {
        let done_amp = separated && swarm_q < cfg.build_tol_m;
        let done_budget = cfg.budget_km > 0.0 && spent_km >= cfg.budget_km;
        let done_time = cfg.build_max_h > 0.0 && est.t >= cfg.build_max_h * 3600.0;
        ctrl.sailing.built = done_amp || done_budget || done_time;
    }
    let building = !ctrl.sailing.built;
    // Hold level: the cap hold_max_mps2, or, with hold_full_m > 0, scaled by the swarm's
    // out-of-plane error quantile (full at hold_full_m, never below hold_min_mps2): the
    // hold lift (≈ 0.1 of the hold drag at the small θ of the hold) must beat the
    // differential J2 nodal drift of the large-amplitude pixels (docs/sailing.md).
    if !building && (ctrl.sailing.hold_level.is_none() || est.step.is_multiple_of(check)) {
        let level = if cfg.hold_full_m > 0.0 {
            (cfg.hold_max_mps2 * swarm_q / cfg.hold_full_m)
                .clamp(cfg.hold_min_mps2.min(cfg.hold_max_mps2), cfg.hold_max_mps2)
        } else {
            cfg.hold_max_mps2
        };
        ctrl.sailing.hold_level = Some(level);
    }
    let hold_cap = ctrl.sailing.hold_level.unwrap_or(cfg.hold_max_mps2);

    // In-plane: the LQR's along-track acceleration (u = −K e, e = [x, z, ẋ, ż]) as a
    // drag difference per unit k (more drag = negative along-track acceleration).
    let mut dd_raw = 0.0;
    if cfg.inplane && k > 0.0 {
        let fresh = match ctrl.sailing.gain {
            Some((w0, dt0, _)) => ((w0 - w) / w0).abs() > ctrl.cfg.gain_update_rel || dt0 <= 0.0,
            None => true,
        };
        let dt = est.t / est.step.max(1) as f64;
        let dt = if est.step == 0 || dt <= 0.0 { 60.0 } else { dt };
        if fresh {
            ctrl.sailing.gain = Some((w, dt, inplane_gain(w, dt, &cfg)));
        }
        let kg = ctrl.sailing.gain.map(|g| g.2).unwrap_or_default();
        let e = Vector4::new(own.p.x, own.p.z, own.v.x, own.v.z);
        dd_raw = (kg * e)[(0, 0)] / k;
    }
    let dd = dd_raw.clamp(-cfg.max_differential, cfg.max_differential);

    // Out-of-plane: damping of the error oscillation, saturated (bang-bang when far).
    let ay_want = -2.0 * cfg.y_damping * w * own.v.y;
    // The lateral force not wanted cross-track goes radially: against the in-plane
    // ellipse error's ż with `radial_damp` (a radial Δv moves C2 = ż/ω by Δv/ω and
    // leaves the drift alone), else alternating so that it averages out.
    let zsign = if cfg.radial_damp && own.v.z != 0.0 {
        -own.v.z.signum()
    } else if est.step.is_multiple_of(2) {
        1.0
    } else {
        -1.0
    };
    let hold_drag = if k > 0.0 {
        cfg.hold_drag.min(hold_cap / k)
    } else {
        cfg.hold_drag
    };
    let ly = if k > 0.0 { ay_want / k } else { 0.0 };

    let (mut law_drag, mut law_theta) = (0.0, 0.0);
    let (att, swarm_drag, drag, in_arc, lifting, price) = match cfg.scheme {
        Scheme::Reactive => {
            // Swarm drag level.
            let theta_l = cfg.theta_lift_deg.to_radians();
            let p_l = aero::p(theta_l, &c).abs();
            let alpha = cfg.arc_deg.clamp(1.0, 90.0).to_radians();
            let continuous = cfg.arc_deg >= 90.0;
            let duty = if continuous {
                1.0
            } else {
                2.0 * alpha / std::f64::consts::PI
            };
            let swarm_drag = if building {
                duty * p_l + if continuous { 0.0 } else { cfg.margin_drag }
            } else {
                hold_drag
            };
            let lifting = building && !continuous && amp_own > cfg.lift_tol_m;
            let in_arc = lifting && own.v.y.abs() >= alpha.cos() * w * amp_own;
            let drag = if in_arc || (building && continuous) {
                p_l + dd
            } else if lifting {
                cfg.margin_drag / (1.0 - duty) + dd
            } else {
                swarm_drag + dd
            }
            .clamp(0.0, ctrl.sail.p_max);
            let ly = if lifting && !in_arc { 0.0 } else { ly };
            let (att, _) = attitude_for(drag, ly, zsign, &c);
            (att, swarm_drag, drag, in_arc, lifting, 0.0)
        }
        Scheme::Phased => {
            let st = &mut ctrl.sailing;
            if st.table.as_ref().is_none_or(|t| t.1 != cfg.price) {
                let t = ArcTable::new(&c);
                let d = t.means(cfg.price).0;
                st.table = Some((t, cfg.price, d));
            }
            let (table, _, d_build) = st.table.as_ref().expect("table");
            // The swarm's orbit-mean drag: the arc law's at the build price, the hold
            // level after; a satellite that builds in the hold pays the price whose arcs
            // have the hold level as their mean.
            let (swarm_drag, price) = if building {
                (*d_build + cfg.margin_drag, cfg.price)
            } else {
                (hold_drag, table.price_for_mean_drag(hold_drag))
            };
            let resume = cfg.lift_tol_m * cfg.lift_resume.max(1.0);
            st.lifting = if st.lifting {
                amp_own > cfg.lift_tol_m
            } else {
                amp_own > resume
            };
            let lifting = st.lifting && k > 0.0;
            if lifting {
                // Benefit of a lateral push along e2 now: cosine between this instant
                // and the best one for shrinking the amplitude.
                let wy = -own.v.y / (w * amp_own);
                // In-plane ellipse error phasor (HCW constants C2 = ż/ω,
                // C3 = −2ẋ/ω − 3z: z − z_c = C2 sin ωt + C3 cos ωt), its size b: a drag
                // Δv moves C3 by +2Δv/ω, a radial Δv moves C2 by Δv/ω.
                let c2 = own.v.z / w;
                let c3 = -2.0 * own.v.x / w - 3.0 * own.p.z;
                let b = c2.hypot(c3);
                let sb = if cfg.trim_full_m > 0.0 {
                    (b / cfg.trim_full_m).min(1.0)
                } else {
                    0.0
                };
                let (beta_drag, beta_z) = if b > 0.0 {
                    (-2.0 * c3 / b, -c2 / b)
                } else {
                    (0.0, 0.0)
                };
                let wz = cfg.radial_weight * sb * beta_z;
                // Drift: δa = 2C1 (C1 = ẋ/ω + 2z) against the δa that closes x_c.
                let da = 2.0 * (own.v.x / w + 2.0 * own.p.z);
                let xc = own.p.x - 2.0 * own.v.z / w;
                let da_want = if cfg.xc_time_h > 0.0 {
                    (2.0 * xc / (3.0 * w * cfg.xc_time_h * 3600.0))
                        .clamp(-cfg.drift_max_m, cfg.drift_max_m)
                } else {
                    0.0
                };
                let drift = if cfg.drift_scale_m > 0.0 {
                    ((da - da_want) / cfg.drift_scale_m).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
                let pr = price - cfg.trim_weight * sb * beta_drag - cfg.drift_weight * drift;
                let a = wy.hypot(wz);
                // `radial_tilt`: θ from the out-of-plane benefit alone; wz only turns
                // the lift (below).
                let ch = table.best(if cfg.radial_tilt { wy.abs() } else { a }, pr);
                (law_drag, law_theta) = (ch.drag, ch.theta);
                // The swarm's margin on top of the arcs, and the in-plane LQR's trim around
                // it (two-sided wherever the margin leaves room, also between the arcs).
                // Between the arcs, near the bottom of the in-plane error ellipse (C3/b =
                // −1: drag moves C3 by +2Δv/ω), a drag pulse shrinks it.
                let pulse = if building
                    && ch.drag <= 0.0
                    && b > cfg.lift_tol_m
                    && -c3 / b >= cfg.pulse_deg.clamp(0.0, 180.0).to_radians().cos()
                {
                    cfg.pulse_drag
                } else {
                    0.0
                };
                // Inside an arc, less drag means a smaller θ (θ* lies below maximum lift)
                // and so less lift: `arc_trim_down` limits that side of the trim there.
                let down = if ch.drag > 0.0 {
                    cfg.lifter_trim * cfg.arc_trim_down.clamp(0.0, 1.0)
                } else {
                    cfg.lifter_trim
                };
                // Between the arcs only `coast_trim` of it (docs/sailing.md, "The trim
                // inside the arcs").
                let lqr = dd_raw.clamp(-down, cfg.lifter_trim);
                let lqr = if ch.drag > 0.0 {
                    lqr
                } else {
                    cfg.coast_trim.clamp(0.0, 1.0) * lqr
                };
                let trim = cfg.margin_drag + pulse + lqr;
                let drag = (ch.drag + trim).clamp(0.0, ctrl.sail.p_max);
                let theta = if trim == 0.0 {
                    ch.theta
                } else {
                    theta_for_drag(drag, &c)
                };
                // Lateral force along (wy, wz): g < 0, so (cos φ, sin φ) = −w/|w|.
                let phi = if a > 0.0 { (-wz).atan2(-wy) } else { 0.0 };
                let att = Attitude { theta, phi };
                (att, swarm_drag, drag, ch.drag > 0.0, true, pr)
            } else {
                let drag = (swarm_drag + dd).clamp(0.0, ctrl.sail.p_max);
                let (att, _) = attitude_for(drag, ly, zsign, &c);
                (att, swarm_drag, drag, false, false, price)
            }
        }
    };
    let att = if k > 0.0 { att } else { Attitude::EDGE_ON };

    cmd.attitude = att;
    cmd.k = k;
    cmd.force = k * aero::planar_force(&att, &c);
    cmd.u = V3::new(-(swarm_drag + dd) * k, ay_want, 0.0);
    cmd.averaged = est.peers.len() as u32;
    ctrl.sailing.last = Diagnostics {
        error_p: own.p,
        error_v: own.v,
        amp_y: amp_own,
        swarm_amp_q: swarm_q,
        swarm_drag,
        drag,
        ay_wanted: ay_want,
        in_arc,
        spent_km,
        lifting,
        price,
        law_drag,
        law_theta,
    };
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::aero::AeroCoeffs;

    const C: AeroCoeffs = AeroCoeffs::THESIS;

    #[test]
    fn theta_for_drag_inverts_p() {
        for &t in &[0.05, 0.3, 0.56, 0.907, 1.3] {
            let d = aero::p(t, &C).abs();
            assert!((theta_for_drag(d, &C) - t).abs() < 1e-12);
        }
        assert_eq!(theta_for_drag(-1.0, &C), 0.0);
        assert_eq!(theta_for_drag(5.0, &C), std::f64::consts::FRAC_PI_2);
    }

    #[test]
    fn attitude_for_makes_the_drag_and_the_lift_asked_for() {
        for &(d, ly, zs) in &[(0.86, 0.05, 1.0), (0.86, -0.2, -1.0), (0.3, 0.01, 1.0)] {
            let (att, fy) = attitude_for(d, ly, zs, &C);
            let f = aero::planar_force(&att, &C);
            assert!((f.x + d).abs() < 1e-9, "drag {d}: {f:?}");
            let l = aero::g(att.theta, &C).abs();
            assert!((fy - ly.clamp(-l, l)).abs() < 1e-12);
            assert!((f.y - fy).abs() < 1e-12, "{f:?} vs fy {fy}");
            // The rest of the lateral force goes radially, with the sign asked for.
            assert!(f.z * zs >= -1e-15);
            assert!(((f.y * f.y + f.z * f.z).sqrt() - l).abs() < 1e-12);
        }
    }

    #[test]
    fn inplane_gain_stabilizes_hcw() {
        let w = 1.15e-3;
        let dt = 60.0;
        let cfg = SailingConfig::default();
        let k = inplane_gain(w, dt, &cfg);
        let idx = [0, 2, 3, 5];
        let m = hcw::stm(w, dt);
        let a = Matrix4::from_fn(|r, c| m[(idx[r], idx[c])]);
        let col = |t: f64| {
            let m = hcw::stm(w, t);
            Vector4::new(m[(0, 3)], m[(2, 3)], m[(3, 3)], m[(5, 3)])
        };
        let b = dt / 6.0 * (col(dt) + 4.0 * col(0.5 * dt) + col(0.0));
        let cl = a - b * k;
        let eig = cl.complex_eigenvalues();
        for e in eig.iter() {
            assert!(e.norm() < 1.0, "closed-loop eigenvalue {e}");
        }
    }
}
