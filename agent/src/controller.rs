//! The controller of satellite i (docs/design.md §4). It sees only its estimate: its own ECI
//! state and the relative states of the other satellites in its orbital frame.

use crate::mapping::Sail;
use crate::peers::PeerMemory;
use model::aero::{AeroCoeffs, Attitude};
use model::curvilinear;
use model::density::DensityField;
use model::frames::{orbital_rate, Cartesian, OrbitalFrame, Relative};
use model::lqr::lqr;
use model::reference::{pair_reference, pixel_references, Phase, PhaseClock};
use model::V3;
use msgs::scenario::{ControlLaw, ForceMapping, Scenario, VelocityFrame};
use msgs::{Command, Estimate};
use nalgebra::Matrix3x6;

/// What a controller needs to know from the scenario (the same for every agent).
#[derive(Clone, Debug)]
pub struct Config {
    pub law: ControlLaw,
    pub mapping: ForceMapping,
    pub q: [f64; 6],
    pub r: [f64; 3],
    pub threshold_m: f64,
    pub gain_update_rel: f64,
    pub relative_velocity: VelocityFrame,
    pub mu: f64,
    pub coeffs: AeroCoeffs,
    pub sail_aom: f64,
    pub rotating_atmosphere: Option<f64>,
    pub clock: PhaseClock,
    pub pixels: Vec<[f64; 2]>,
    /// Settings of `law = "sailing"` (`[control.sailing]`).
    pub sailing: msgs::sailing::SailingConfig,
    /// `control.peer_timeout_s`: a peer whose newest state is older is left out (0: never).
    pub peer_timeout_s: f64,
    /// Control period, s (`sim.step_s`).
    pub step_s: f64,
    /// `[show]` with `mode = "fly"`: when and where to turn the sail to a site.
    pub show: Option<crate::show::ShowPilot>,
    /// Age of every state heard when it arrives, s (`links.latency_steps` · `step_s`).
    pub link_age_s: f64,
    /// When the last satellite leaves the carrier, s (the launch schedule every agent
    /// knows: (N − 1) · `launch.interval_s`).
    pub all_separated_s: f64,
}

impl Config {
    pub fn from_scenario(s: &Scenario, pixels: Vec<[f64; 2]>) -> Self {
        let n = pixels.len();
        Self {
            law: s.control.law,
            mapping: s.control.force_mapping,
            q: s.control.q,
            r: s.control.r,
            threshold_m: s.control.threshold_m,
            gain_update_rel: s.control.gain_update_rel,
            relative_velocity: s.control.relative_velocity,
            mu: s.earth.mu,
            coeffs: AeroCoeffs {
                epsilon: s.satellite.epsilon,
                eta: s.satellite.eta,
            },
            sail_aom: s.satellite.sail_area_m2 / s.satellite.mass_kg,
            rotating_atmosphere: s
                .earth
                .rotating_atmosphere
                .then_some(s.earth.rotation_rad_s),
            clock: s.phase_clock(),
            pixels,
            sailing: s.control.sailing.clone(),
            peer_timeout_s: s.control.peer_timeout_s,
            step_s: s.sim.step_s,
            show: crate::show::ShowPilot::from_scenario(s),
            link_age_s: s.links.latency_steps as f64 * s.sim.step_s,
            all_separated_s: n.saturating_sub(1) as f64 * s.launch.interval_s,
        }
    }
}

/// A cached Cartesian LQR gain and the ω it was designed for.
#[derive(Clone, Debug)]
struct Gain {
    omega: f64,
    k: Matrix3x6<f64>,
}

/// One agent's controller.
#[derive(Clone, Debug)]
pub struct Controller {
    pub sat: usize,
    pub cfg: Config,
    density: DensityField,
    pub sail: Sail,
    gain: Option<Gain>,
    /// State of `law = "sailing"`.
    pub sailing: crate::sailing::SailingState,
    /// Gains designed so far (for reports).
    pub designs: u64,
    /// The peers heard so far, with the time each was measured (`crate::peers`); a
    /// peer unheard for longer than `control.peer_timeout_s` is forgotten there.
    pub memory: PeerMemory,
}

/// Diagnostics of one pair (i, j) at one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairError {
    pub sat: usize,
    /// e_ij = x_ij − x_ij^des in OSK_i, Cartesian.
    pub error: Relative,
}

impl Controller {
    pub fn new(sat: usize, cfg: Config, density: DensityField) -> Self {
        Self {
            sat,
            memory: PeerMemory::new(cfg.pixels.len(), cfg.peer_timeout_s),
            sail: Sail::new(cfg.coeffs),
            cfg,
            density,
            gain: None,
            sailing: Default::default(),
            designs: 0,
        }
    }

    /// Builds the controller of satellite `sat` for a scenario.
    pub fn from_scenario(s: &Scenario, sat: usize, pixels: Vec<[f64; 2]>) -> Self {
        Self::new(sat, Config::from_scenario(s, pixels), s.density_field())
    }

    /// The centroid of the swarm as agent i sees it: its own state plus the mean of
    /// the relative states (taken back to ECI).
    pub fn centroid(est: &Estimate) -> Cartesian {
        let f = OrbitalFrame::from_state(&est.own);
        let n = est.peers.len() as f64 + 1.0;
        let mut p = V3::zeros();
        let mut v = V3::zeros();
        for peer in &est.peers {
            p += peer.rel.p;
            v += peer.rel.v + f.omega_local().cross(&peer.rel.p);
        }
        Cartesian::new(
            est.own.r + f.to_eci(&(p / n)),
            est.own.v + f.to_eci(&(v / n)),
        )
    }

    /// The reference phase as this agent computes it.
    pub fn phase(&self, est: &Estimate) -> Phase {
        self.cfg.clock.phase(est.t, &Self::centroid(est))
    }

    /// Agent's own estimate of its aerodynamic authority k = ρ v² S/m from the nominal
    /// density model at its estimated position (docs/design.md §2).
    pub fn authority(&self, est: &Estimate) -> f64 {
        let slow = self.density.slow_terms(est.t);
        let rho = self.density.density(&slow, &est.own.r);
        let v = match self.cfg.rotating_atmosphere {
            Some(w) => est.own.v - V3::new(-w * est.own.r.y, w * est.own.r.x, 0.0),
            None => est.own.v,
        };
        rho * v.norm_squared() * self.cfg.sail_aom
    }

    /// The LQR gain of this agent's law at orbital rate ω and radius a0.
    ///
    /// Cartesian: K from eq. (9) with the scenario's Q, R. Curvilinear: eq. (14) with
    /// the a0²-scaled weights of sec. 3.2. With x̃ = T y, T = diag(a0, a0, 1, a0, a0, 1),
    /// and w̃ = U w, U = diag(a0, a0, 1), the curvilinear problem *is* the Cartesian one
    /// (same A, B, Q, R), so K_curv = U⁻¹ K_cart T exactly; only ω needs a new design.
    /// A design is redone when ω has changed by more than `gain_update_rel`.
    fn gain(&mut self, omega: f64, a0: f64) -> Matrix3x6<f64> {
        let tol = self.cfg.gain_update_rel;
        let fresh = match &self.gain {
            Some(g) => ((g.omega - omega) / g.omega).abs() > tol,
            None => true,
        };
        if fresh {
            let (a, b) = model::hcw::system(omega);
            // Weights are validated positive and HCW is controllable, so the design
            // cannot fail; keep the last gain if it ever does.
            let k = match lqr(&a, &b, &self.cfg.q, &self.cfg.r) {
                Ok(l) => l.k,
                Err(_) => self
                    .gain
                    .as_ref()
                    .map(|g| g.k)
                    .unwrap_or_else(Matrix3x6::zeros),
            };
            self.designs += 1;
            self.gain = Some(Gain { omega, k });
        }
        let k = self
            .gain
            .as_ref()
            .map(|g| g.k)
            .unwrap_or_else(Matrix3x6::zeros);
        match self.cfg.law {
            ControlLaw::Curvilinear => curvilinear::gain_from_cartesian(&k, a0),
            _ => k,
        }
    }

    /// Pair errors e_ij against the references at the agent's phase.
    pub fn pair_errors(&self, est: &Estimate) -> Vec<PairError> {
        let ph = self.phase(est);
        let pi = self.cfg.pixels[self.sat];
        est.peers
            .iter()
            .map(|peer| {
                let des = pair_reference(pi, self.cfg.pixels[peer.sat], &ph);
                PairError {
                    sat: peer.sat,
                    error: Relative {
                        p: peer.rel.p - des.p,
                        v: peer.rel.v - des.v,
                    },
                }
            })
            .collect()
    }

    /// The command of step `est.step` (docs/design.md §4), by the scenario's law, over the
    /// peers this agent has heard ([`PeerMemory`]: the states that reached it, stale ones
    /// carried to the present, none older than `control.peer_timeout_s`). The world is
    /// the channel (docs/links.md): a peer whose agent has stopped commanding is heard
    /// by nobody, so its newest state ages and it is left out of the averaging and of
    /// the swarm centroid once that state is older than the timeout, until it is heard
    /// again. During a show (`[show]`, `mode = "fly"`) the sail takes the show attitude
    /// instead (`crate::show`).
    pub fn command(&mut self, heard: &Estimate) -> Command {
        self.memory.hear(heard, self.sat, self.cfg.link_age_s);
        self.memory.expire(heard.t);
        // With everything held heard just now (the thesis's perfect links) the estimate
        // over the held peers is `heard` itself: no copy.
        let known = if self.memory.is_exactly(heard) {
            std::borrow::Cow::Borrowed(heard)
        } else {
            std::borrow::Cow::Owned(self.memory.estimate(heard))
        };
        let cmd = self.command_by_law(&known);
        crate::show::overlay(self, &known, cmd)
    }

    fn command_by_law(&mut self, est: &Estimate) -> Command {
        match self.cfg.law {
            ControlLaw::Sailing => crate::sailing::command(self, est),
            _ => self.thesis_command(est),
        }
    }

    /// The thesis's controller (Cartesian or curvilinear LQR, eq. 12 averaging, the
    /// scenario's force mapping), or edge-on sails when the law is off.
    pub fn thesis_command(&mut self, est: &Estimate) -> Command {
        let mut cmd = Command {
            step: est.step,
            sat: self.sat,
            ..Default::default()
        };
        if self.cfg.law == ControlLaw::Off || est.peers.is_empty() {
            cmd.attitude = Attitude::EDGE_ON;
            return cmd;
        }
        let omega = orbital_rate(&est.own);
        let r_i = est.own.r.norm();
        let rdot_i = est.own.r.dot(&est.own.v) / r_i;
        let k_gain = self.gain(omega, r_i);
        let ph = self.phase(est);
        // Every pixel's reference at this phase (eq. 8); pair references are differences.
        let refs: Vec<Relative> = pixel_references(&self.cfg.pixels, &ph);
        let ri_ref = refs[self.sat];
        let mut sum_all = V3::zeros();
        let mut sum_far = V3::zeros();
        let mut n_far = 0u32;
        let inertial = self.cfg.relative_velocity == VelocityFrame::Inertial;
        for peer in &est.peers {
            let mut peer = *peer;
            if inertial {
                // R_i(v_j − v_i) = ρ̇ + ω×ρ, ω×ρ = (ω ρ_z, 0, −ω ρ_x).
                peer.rel.v += V3::new(omega * peer.rel.p.z, 0.0, -omega * peer.rel.p.x);
            }
            let rj = &refs[peer.sat];
            let des = Relative {
                p: rj.p - ri_ref.p,
                v: rj.v - ri_ref.v,
            };
            let u = match self.cfg.law {
                ControlLaw::Curvilinear => {
                    let (d, y, sc) = curvilinear::pair_error(r_i, rdot_i, &peer.rel, &des);
                    let w = k_gain * d;
                    curvilinear::lagrange_accel_sc(&y, sc, &w, r_i)
                }
                _ => k_gain * (peer.rel.to_vec6() - des.to_vec6()),
            };
            sum_all += u;
            if (peer.rel.p - des.p).norm() > self.cfg.threshold_m {
                sum_far += u;
                n_far += 1;
            }
        }
        // Eq. (12): mean over the pairs beyond the threshold, over all when none is.
        let u = if n_far > 0 {
            cmd.averaged = n_far;
            sum_far / n_far as f64
        } else {
            cmd.averaged = est.peers.len() as u32;
            sum_all / est.peers.len() as f64
        };
        let k = self.authority(est);
        let (force, attitude) = match self.cfg.mapping {
            ForceMapping::Thesis | ForceMapping::ThesisLiteral => {
                let f = if self.cfg.mapping == ForceMapping::Thesis {
                    self.sail.thesis_force(&u, k)
                } else {
                    self.sail.thesis_force_literal(&u, k)
                };
                (f, self.sail.nearest_attitude(&f, k).0)
            }
            ForceMapping::Nearest => {
                let (att, f) = self.sail.nearest_attitude(&(-u), k);
                (f, att)
            }
            ForceMapping::Unlimited => (-u, self.sail.nearest_attitude(&(-u), k).0),
        };
        cmd.u = u;
        cmd.k = k;
        cmd.force = force;
        cmd.attitude = attitude;
        cmd
    }
}
