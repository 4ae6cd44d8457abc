//! `[control.sailing]`: settings of the controller that plans with what one sail can
//! really do (`control.law = "sailing"`, `agent::sailing`). Every key has a default, so
//! each idea of the controller can be switched on and off from a scenario (the
//! ablation of docs/sailing.md is reproducible by `--set control.sailing.KEY=VALUE`).

use serde::{Deserialize, Serialize};

/// How a building satellite chooses its attitude.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Lift at `theta_lift_deg` (continuously or in arcs of `arc_deg`), the in-plane
    /// LQR's differential drag added to it (the first real-sail controller).
    Reactive,
    /// Pontryagin-optimal arcs (`agent::arcs`): a satellite that still builds takes,
    /// each step, the attitude maximizing (out-of-plane benefit)·lift − `price`·drag;
    /// one that has built flies the swarm's orbit-mean drag with the in-plane LQR.
    Phased,
}

/// Settings of the realizable-force controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SailingConfig {
    /// "reactive" (default) or "phased" (see [`Scheme`]).
    pub scheme: Scheme,
    /// Phased: price of drag in units of out-of-plane benefit, 0 ≤ price < max l/d
    /// (0.166): 0 = continuous maximum lift (fastest, 22.6 km of altitude per km of
    /// amplitude), → 0.166 = ever narrower arcs at best l/d (the impulsive floor, 12 km
    /// per km, infinitely slow).
    pub price: f64,
    /// Phased: largest differential drag (per unit k) the in-plane LQR may add to a
    /// building satellite's arc drag (0: building satellites leave the in-plane motion
    /// to the others until they have built).
    pub lifter_trim: f64,
    /// Phased: inside a lift arc the builder's trim may take away at most this fraction
    /// of `lifter_trim` (1: symmetric; 0: inside the arcs the trim only adds drag, which
    /// moves θ towards maximum lift and never costs lift; less drag waits for the coast
    /// between the arcs, where there is none to take).
    pub arc_trim_down: f64,
    /// Phased: fraction of the builder's in-plane trim flown between its arcs (1: as
    /// inside them; 0: the coast stays at the margin, the trim is flown only inside the
    /// arcs). Between the arcs the law's drag is zero, so the trim there can only add
    /// drag, which raises the swarm's orbit mean; inside the arcs, at θ* where the lift
    /// bought per drag is price/|w|, a trim of zero orbit mean (the LQR's once-per-orbit
    /// part has opposite signs in the two arcs, half an orbit apart) costs neither drag
    /// nor lift to first order.
    pub coast_trim: f64,
    /// Phased: weight of the in-plane ellipse error in a building satellite's
    /// pointwise price (drag is cheaper where it shrinks the ellipse error, dearer
    /// where it grows it: the trim falls in the arc where it helps).
    pub trim_weight: f64,
    /// Phased: weight of the in-plane ellipse error on the radial part of the lift.
    pub radial_weight: f64,
    /// Ellipse error (m) at which the weights above apply in full (less in proportion).
    pub trim_full_m: f64,
    /// Phased: `radial_weight` only turns a building satellite's lift, θ stays the law's
    /// θ*(|w_y|) (false: θ from |w| = hypot(w_y, w_z), which raises θ and the drag). The
    /// lift is tilted by χ = atan(w_z/|w_y|) towards the radial push that shrinks the
    /// in-plane ellipse error: first order in in-plane control (a radial Δv moves C2 by
    /// Δv/ω), second order (1 − cos χ) in out-of-plane lift, nothing in drag.
    pub radial_tilt: bool,
    /// The radial part of the lateral force a satellite does not want cross-track
    /// points against its in-plane ellipse error, −sign(ż) (false: alternating ±e3 from
    /// step to step). A radial Δv moves C2 = ż/ω by Δv/ω and leaves the drift
    /// (δa = 2(ẋ/ω + 2z)) alone: free in-plane damping from lift that is flown anyway.
    pub radial_damp: bool,
    /// Phased: a building satellite adds this drag (per unit k) between its arcs while
    /// its in-plane ellipse error is at least `lift_tol_m` and the instant is within
    /// ±`pulse_deg` of the one where drag shrinks that error fastest (the bottom of
    /// the error ellipse): the in-plane trim scheduled into the part of the orbit where
    /// lift is not needed (0 = off).
    pub pulse_drag: f64,
    pub pulse_deg: f64,
    /// Phased: weight of the drift error in a building satellite's price: drag is
    /// cheaper while its relative semimajor axis δa = 4z + 2ẋ/ω is above the wanted one
    /// (it has flown less drag than the swarm), dearer below; full at `drift_scale_m`.
    pub drift_weight: f64,
    pub drift_scale_m: f64,
    /// The wanted δa closes the along-track offset x_c = x − 2ż/ω in this time, h
    /// (ẋ_c = −(3/2) ω δa), limited to ±`drift_max_m`.
    pub xc_time_h: f64,
    pub drift_max_m: f64,
    /// A satellite builds again when its own amplitude error exceeds `lift_tol_m` times
    /// this (hysteresis, ≥ 1).
    pub lift_resume: f64,
    /// Altitude budget and build tests on the centroid's radius averaged over the last
    /// orbit (from the first orbit's mean) instead of the instantaneous radius (from the
    /// carrier's).
    pub orbit_mean_budget: bool,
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
            scheme: Scheme::Reactive,
            price: 0.12,
            lifter_trim: 0.0,
            arc_trim_down: 1.0,
            coast_trim: 1.0,
            trim_weight: 0.0,
            radial_weight: 0.0,
            trim_full_m: 500.0,
            radial_tilt: false,
            radial_damp: false,
            pulse_drag: 0.0,
            pulse_deg: 45.0,
            drift_weight: 0.0,
            drift_scale_m: 200.0,
            xc_time_h: 3.0,
            drift_max_m: 100.0,
            lift_resume: 1.5,
            orbit_mean_budget: false,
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
