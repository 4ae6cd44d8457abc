//! `[control.sailing]`: settings of the controller that plans with what one sail can
//! really do (`control.law = "sailing"`, `agent::sailing`). Every key has a default, so
//! each idea of the controller can be switched on and off from a scenario (the
//! ablation of docs/sailing.md is reproducible by `--set control.sailing.KEY=VALUE`).

use serde::{Deserialize, Serialize};

/// Settings of the realizable-force controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SailingConfig {
    /// Sail angle θ of the lift arcs, degrees (51.97 = maximum lift, 32 ≈ best
    /// lift-to-drag ratio for ε = η = 0.1).
    pub theta_lift_deg: f64,
    /// Half-width α of the lift arcs around the peaks of the out-of-plane error
    /// velocity, degrees of orbital phase. 90 = continuous bang-bang; smaller arcs
    /// approach the impulsive limit (less drag per km, more time).
    pub arc_deg: f64,
    /// Extra swarm drag (per unit k) spread over the coasting part of the orbit, so
    /// that in-plane steering can also take drag away while a satellite coasts.
    pub margin_drag: f64,
    /// Swarm drag level (per unit k) after the build phase…
    pub hold_drag: f64,
    /// …but at most this acceleration, m/s² (at low altitude k grows by orders of
    /// magnitude; a fraction of it would spiral the swarm down).
    pub hold_max_mps2: f64,
    /// Adaptive hold (0 = off: the cap is `hold_max_mps2`): the cap is
    /// `hold_max_mps2`·q/`hold_full_m`, q the build quantile of the swarm's out-of-plane
    /// error amplitudes, m, clamped to [`hold_min_mps2`, `hold_max_mps2`] — the hold
    /// spends altitude on lift authority only while the image needs it.
    pub hold_full_m: f64,
    pub hold_min_mps2: f64,
    /// The build phase (swarm drag at the lift level) lasts while this quantile of
    /// the swarm's out-of-plane error amplitudes exceeds `build_tol_m`…
    pub build_quantile: f64,
    pub build_tol_m: f64,
    /// …and the centroid has lost less than this much altitude, km (0 = no limit).
    pub budget_km: f64,
    /// The build phase ends at this time at the latest, h (0 = no limit).
    pub build_max_h: f64,
    /// Steps between evaluations of the end-of-build test (all agents evaluate at the
    /// same steps, so they switch together).
    pub build_check_steps: u64,
    /// A satellite flies lift arcs while its own out-of-plane amplitude error exceeds
    /// this, m (below: continuous proportional lift).
    pub lift_tol_m: f64,
    /// Damping ratio ζ of the out-of-plane loop, a_y = −sat(2ζω ė_y).
    pub y_damping: f64,
    /// In-plane steering by differential drag (discrete LQR on x, z, ẋ, ż with the
    /// along-track input only). Off: every satellite flies the swarm drag level.
    pub inplane: bool,
    /// In-plane LQR scales: the error sizes and the differential acceleration that cost
    /// alike (Bryson's rule), m, m/s, m/s².
    pub inplane_pos_m: f64,
    pub inplane_vel_mps: f64,
    pub inplane_acc_mps2: f64,
    /// Along-track position error weight relative to radial (x in the observer plane
    /// matters, z does not for the image).
    pub inplane_x_weight: f64,
    /// Largest differential drag, per unit k.
    pub max_differential: f64,
}

impl Default for SailingConfig {
    fn default() -> Self {
        Self {
            theta_lift_deg: 51.97,
            arc_deg: 90.0,
            margin_drag: 0.1,
            hold_drag: 0.01,
            hold_max_mps2: 1e-4,
            hold_full_m: 0.0,
            hold_min_mps2: 5e-5,
            build_quantile: 0.9,
            build_tol_m: 200.0,
            budget_km: 0.0,
            build_max_h: 0.0,
            build_check_steps: 10,
            lift_tol_m: 100.0,
            y_damping: 0.5,
            inplane: true,
            inplane_pos_m: 100.0,
            inplane_vel_mps: 0.1,
            inplane_acc_mps2: 2e-5,
            inplane_x_weight: 1.0,
            max_differential: 0.35,
        }
    }
}
