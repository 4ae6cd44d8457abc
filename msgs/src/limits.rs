//! Upper (and lower) bounds of the scenario's numeric keys: values that `skywriter
//! check` accepts must never panic, abort or hang a run (docs/limits.md lists them all;
//! a test keeps that page equal to [`BOUNDS`]).
//!
//! Three kinds of limit:
//! * a range per key ([`BOUNDS`]): where a value outside it would overflow a
//!   conversion (`Duration::from_secs_f64` of a 1e300 ms deadline panics), overflow the
//!   physics to ±∞/NaN (a 1e300 m pixel spacing, a density ×1e300), or is simply not
//!   this simulator's business (a 1e9 h run);
//! * derived limits that involve several keys ([`check_derived`]): at least one control
//!   step, at most [`MAX_STEPS`] steps and [`MAX_SUBSTEPS`] integrator substeps, the
//!   exponential atmosphere's density at the re-entry altitude, the sail's area-to-mass
//!   ratio, and the memory the recording of the run needs, estimated up front
//!   ([`recording_bytes`], at most [`MAX_RECORDING_BYTES`]);
//! * the size of the image before it is drawn (text length, letter height, number of
//!   explicit pixels) and the number of satellites after ([`MAX_SATELLITES`]).

use crate::scenario::{AtmosphereModel, Scenario};

/// Most satellites (pixels) of a scenario. In-process a step costs O(N²) pair errors
/// (1000² ≈ 10⁶ per step); the processes mode has its own, lower limit
/// ([`MAX_PROCESS_SATELLITES`]).
pub const MAX_SATELLITES: usize = 1000;
/// Most satellites of a processes-mode run: one estimates sample carries up to N + N²
/// entries of 56 bytes (everyone hears everyone; fewer with `links.max_neighbors`) and
/// the world preallocates at least 8 of them in a 64 MiB segment
/// (`ipc::ESTIMATE_SEGMENT_BYTES`): 56 · (N + N²) · 8 ≤ 64 MiB gives N ≤ 386.
pub const MAX_PROCESS_SATELLITES: usize = 384;
/// Most control steps of a run (the thesis's 40 h at 60 s: 2 400).
pub const MAX_STEPS: u64 = 10_000_000;
/// Most integrator substeps of a run, all steps together (the thesis's run: 14 400; at
/// the limit a 58-satellite run takes about half a day).
pub const MAX_SUBSTEPS: f64 = 1e8;
/// Most memory the recording of a run may need ([`recording_bytes`]): 2 GiB.
pub const MAX_RECORDING_BYTES: u64 = 2 << 30;
/// Longest `image.text`, characters.
pub const MAX_TEXT_CHARS: usize = 200;
/// Most `[[faults]]` entries.
pub const MAX_FAULTS: usize = 10_000;
/// Largest area-to-mass ratio of the sail plus the bus, m²/kg (a CubeSat with a 4 × 4 m
/// sail: 0.89; the thinnest flown solar sails: a few m²/kg).
pub const MAX_AREA_TO_MASS: f64 = 100.0;
/// Densest exponential atmosphere at the re-entry altitude (100 km), kg/m³ (sea level:
/// 1.2).
pub const MAX_RHO_100KM: f64 = 10.0;
/// Bytes per satellite per step of the recording: one truth row (t, sat, ECI state).
pub const TRUTH_ROW_BYTES: u64 = 64;
/// Bytes per step of the recording besides the truth rows: the step record (two image
/// metrics, pair error, commands, altitudes), its line of steps.csv while it is
/// written, and slack.
pub const STEP_RECORD_BYTES: u64 = 2048;

/// A range of one numeric key: `lo ≤ v ≤ hi` (`lo < v` when `lo_open`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bound {
    /// Dotted key; `[i]` marks every entry of an array (`control.q[i]`).
    pub key: &'static str,
    pub lo: f64,
    pub hi: f64,
    pub lo_open: bool,
    /// Unit (for the message).
    pub unit: &'static str,
    /// Why the bound is there.
    pub why: &'static str,
}

const fn b(
    key: &'static str,
    lo: f64,
    lo_open: bool,
    hi: f64,
    unit: &'static str,
    why: &'static str,
) -> Bound {
    Bound {
        key,
        lo,
        hi,
        lo_open,
        unit,
        why,
    }
}

const ANGLE: &str = "ten turns either way";

/// Every bounded numeric key of a scenario. `orbit.altitude_km`, `orbit.inclination_deg`,
/// `atmosphere.kp`, the ε/η keys and `sim.spin_us` keep their own checks (with the
/// same ranges) in [`Scenario::validate`].
#[rustfmt::skip]
pub const BOUNDS: &[Bound] = &[
    b(
        "image.spacing_m",
        0.01,
        false,
        1e5,
        "m",
        "an image of at most a few hundred km; larger values overflow the metrics, and below a centimetre the pixel grid overflows",
    ),
    b(
        "image.letter_height_px",
        3.0,
        false,
        100.0,
        "px",
        "checked before the text is drawn (100 000 px would draw 850 699 satellites)",
    ),
    b(
        "image.letter_gap_px",
        0.0,
        false,
        100.0,
        "px",
        "a gap of at most 100 letter heights",
    ),
    b("image.rotation_deg", -3600.0, false, 3600.0, "°", ANGLE),
    b(
        "image.pixels[i]",
        -1e6,
        false,
        1e6,
        "m",
        "every coordinate within 1000 km of the image centre",
    ),
    b("orbit.raan_deg", -3600.0, false, 3600.0, "°", ANGLE),
    b("orbit.arg_latitude_deg", -3600.0, false, 3600.0, "°", ANGLE),
    b("earth.mu", 1e13, false, 1e16, "m³/s²", "Earth: 3.986e14"),
    b("earth.j2", 0.0, false, 0.1, "", "Earth: 1.08e-3"),
    b("earth.radius_m", 1e6, false, 1e8, "m", "Earth: 6.4e6"),
    b(
        "earth.rotation_rad_s",
        0.0,
        false,
        1e-3,
        "rad/s",
        "Earth: 7.29e-5",
    ),
    b(
        "atmosphere.f107",
        0.0,
        true,
        400.0,
        "sfu",
        "GOST's tables are for 75–250 sfu; beyond 400 its formulas overflow",
    ),
    b("atmosphere.f81", 0.0, true, 400.0, "sfu", "as f107"),
    b(
        "atmosphere.rho0_kgm3",
        0.0,
        true,
        10.0,
        "kg/m³",
        "sea level: 1.2",
    ),
    b(
        "atmosphere.h0_km",
        0.0,
        false,
        3000.0,
        "km",
        "a reference altitude of the low-orbit range",
    ),
    b(
        "atmosphere.scale_km",
        1.0,
        false,
        1e4,
        "km",
        "shorter scales overflow exp()",
    ),
    b(
        "atmosphere.fluctuation_sigma",
        0.0,
        false,
        1.0,
        "",
        "a relative 1-σ of at most 100 %",
    ),
    b(
        "atmosphere.fluctuation_tau_s",
        0.0,
        false,
        1e9,
        "s",
        "longer is constant",
    ),
    b("satellite.mass_kg", 1e-2, false, 1e6, "kg", "10 g … 1000 t"),
    b(
        "satellite.sail_area_m2",
        0.0,
        false,
        1e4,
        "m²",
        "a 100 × 100 m sail",
    ),
    b(
        "satellite.body_area_m2",
        0.0,
        false,
        1e3,
        "m²",
        "a station-sized bus",
    ),
    b(
        "launch.interval_s",
        0.0,
        false,
        86400.0,
        "s",
        "one separation a day",
    ),
    b(
        "launch.speed_mps",
        0.0,
        false,
        1000.0,
        "m/s",
        "a deployer, not a rocket",
    ),
    b(
        "launch.speed_sigma_mps",
        0.0,
        false,
        100.0,
        "m/s",
        "as speed_mps",
    ),
    b(
        "launch.plan_max_mps",
        0.0,
        false,
        1000.0,
        "m/s",
        "as speed_mps",
    ),
    b(
        "launch.direction[i]",
        -1e6,
        false,
        1e6,
        "",
        "normalized; larger components overflow the norm",
    ),
    b(
        "control.q[i]",
        1e-30,
        false,
        1e30,
        "",
        "the Riccati solver's range",
    ),
    b(
        "control.r[i]",
        1e-30,
        false,
        1e30,
        "",
        "the Riccati solver's range",
    ),
    b(
        "control.threshold_m",
        0.0,
        false,
        1e8,
        "m",
        "beyond the orbit's size",
    ),
    b(
        "control.gain_update_rel",
        0.0,
        false,
        10.0,
        "",
        "a relative change of ω",
    ),
    b(
        "control.peer_timeout_s",
        0.0,
        false,
        1e9,
        "s",
        "longer is never",
    ),
    b(
        "control.sailing.theta_lift_deg",
        0.0,
        false,
        90.0,
        "°",
        "a sail angle",
    ),
    b(
        "control.sailing.arc_deg",
        0.0,
        false,
        90.0,
        "°",
        "a half-width of a quarter orbit",
    ),
    b(
        "control.sailing.margin_drag",
        0.0,
        false,
        10.0,
        "",
        "per unit k",
    ),
    b(
        "control.sailing.hold_drag",
        0.0,
        false,
        10.0,
        "",
        "per unit k",
    ),
    b(
        "control.sailing.hold_max_mps2",
        0.0,
        false,
        1.0,
        "m/s²",
        "an acceleration a sail can make",
    ),
    b(
        "control.sailing.hold_full_m",
        0.0,
        false,
        1e8,
        "m",
        "beyond the orbit's size",
    ),
    b(
        "control.sailing.hold_min_mps2",
        0.0,
        false,
        1.0,
        "m/s²",
        "as hold_max_mps2",
    ),
    b(
        "control.sailing.build_quantile",
        0.0,
        false,
        1.0,
        "",
        "a quantile",
    ),
    b(
        "control.sailing.build_tol_m",
        0.0,
        false,
        1e8,
        "m",
        "beyond the orbit's size",
    ),
    b(
        "control.sailing.budget_km",
        0.0,
        false,
        1e4,
        "km",
        "beyond the orbit's size",
    ),
    b(
        "control.sailing.build_max_h",
        0.0,
        false,
        1e6,
        "h",
        "as sim.duration_h",
    ),
    b(
        "control.sailing.build_check_steps",
        1.0,
        false,
        1e6,
        "steps",
        "0 would divide by zero",
    ),
    b(
        "control.sailing.lift_tol_m",
        0.0,
        false,
        1e8,
        "m",
        "beyond the orbit's size",
    ),
    b(
        "control.sailing.y_damping",
        0.0,
        false,
        100.0,
        "",
        "a damping ratio",
    ),
    b(
        "control.sailing.inplane_pos_m",
        0.0,
        true,
        1e8,
        "m",
        "a scale of the in-plane LQR (divides)",
    ),
    b(
        "control.sailing.inplane_vel_mps",
        0.0,
        true,
        1e4,
        "m/s",
        "a scale of the in-plane LQR (divides)",
    ),
    b(
        "control.sailing.inplane_acc_mps2",
        0.0,
        true,
        1.0,
        "m/s²",
        "a scale of the in-plane LQR (divides)",
    ),
    b(
        "control.sailing.inplane_x_weight",
        0.0,
        false,
        1e6,
        "",
        "a relative weight",
    ),
    b(
        "control.sailing.max_differential",
        0.0,
        false,
        10.0,
        "",
        "per unit k",
    ),
    b(
        "control.sailing.coast_trim",
        0.0,
        false,
        1.0,
        "",
        "a fraction of the builders' in-plane trim",
    ),
    b(
        "navigation.position_sigma_m",
        0.0,
        false,
        1e5,
        "m",
        "errors beyond the swarm's size",
    ),
    b(
        "navigation.velocity_sigma_mps",
        0.0,
        false,
        1e3,
        "m/s",
        "errors beyond the orbital speed's scale",
    ),
    b(
        "sim.duration_h",
        0.0,
        true,
        1e5,
        "h",
        "11 years; see also the step and memory limits",
    ),
    b(
        "sim.step_s",
        1e-3,
        false,
        86400.0,
        "s",
        "a control period between 1 ms and a day",
    ),
    b(
        "sim.deadline_ms",
        0.0,
        true,
        60_000.0,
        "ms",
        "a step waits at most a minute for an agent (1e300 panicked the world)",
    ),
    b(
        "sim.substep_s",
        1e-3,
        false,
        86400.0,
        "s",
        "see also the substep limit",
    ),
    b("faults[i].at_h", 0.0, false, 1e6, "h", "as sim.duration_h"),
    b(
        "faults[i].duration_h",
        0.0,
        true,
        1e6,
        "h",
        "as sim.duration_h",
    ),
    b(
        "faults[i].delay_ms",
        0.0,
        true,
        600_000.0,
        "ms",
        "an agent sleeps at most 10 min (1e300 panicked the agent)",
    ),
];

/// The values of a bounded key in a scenario (several for `[i]` keys, none for an
/// absent optional value); None for a key this module does not know.
pub fn values(s: &Scenario, key: &str) -> Option<Vec<f64>> {
    let sc = &s.control.sailing;
    let one = |v: f64| Some(vec![v]);
    match key {
        "image.spacing_m" => one(s.image.spacing_m),
        "image.letter_height_px" => one(s.image.letter_height_px as f64),
        "image.letter_gap_px" => one(s.image.letter_gap_px),
        "image.rotation_deg" => one(s.image.rotation_deg),
        "image.pixels[i]" => Some(
            s.image
                .pixels
                .iter()
                .flatten()
                .flat_map(|p| p.iter().copied())
                .collect(),
        ),
        "orbit.raan_deg" => one(s.orbit.raan_deg),
        "orbit.arg_latitude_deg" => one(s.orbit.arg_latitude_deg),
        "earth.mu" => one(s.earth.mu),
        "earth.j2" => one(s.earth.j2),
        "earth.radius_m" => one(s.earth.radius_m),
        "earth.rotation_rad_s" => one(s.earth.rotation_rad_s),
        "atmosphere.f107" => one(s.atmosphere.f107),
        "atmosphere.f81" => one(s.atmosphere.f81),
        "atmosphere.rho0_kgm3" => one(s.atmosphere.rho0_kgm3),
        "atmosphere.h0_km" => one(s.atmosphere.h0_km),
        "atmosphere.scale_km" => one(s.atmosphere.scale_km),
        "atmosphere.fluctuation_sigma" => one(s.atmosphere.fluctuation_sigma),
        "atmosphere.fluctuation_tau_s" => one(s.atmosphere.fluctuation_tau_s),
        "satellite.mass_kg" => one(s.satellite.mass_kg),
        "satellite.sail_area_m2" => one(s.satellite.sail_area_m2),
        "satellite.body_area_m2" => one(s.satellite.body_area_m2),
        "launch.interval_s" => one(s.launch.interval_s),
        "launch.speed_mps" => one(s.launch.speed_mps),
        "launch.speed_sigma_mps" => one(s.launch.speed_sigma_mps),
        "launch.plan_max_mps" => one(s.launch.plan_max_mps),
        "launch.direction[i]" => Some(s.launch.direction.to_vec()),
        "control.q[i]" => Some(s.control.q.to_vec()),
        "control.r[i]" => Some(s.control.r.to_vec()),
        "control.threshold_m" => one(s.control.threshold_m),
        "control.gain_update_rel" => one(s.control.gain_update_rel),
        "control.peer_timeout_s" => one(s.control.peer_timeout_s),
        "control.sailing.theta_lift_deg" => one(sc.theta_lift_deg),
        "control.sailing.arc_deg" => one(sc.arc_deg),
        "control.sailing.margin_drag" => one(sc.margin_drag),
        "control.sailing.hold_drag" => one(sc.hold_drag),
        "control.sailing.hold_max_mps2" => one(sc.hold_max_mps2),
        "control.sailing.hold_full_m" => one(sc.hold_full_m),
        "control.sailing.hold_min_mps2" => one(sc.hold_min_mps2),
        "control.sailing.build_quantile" => one(sc.build_quantile),
        "control.sailing.build_tol_m" => one(sc.build_tol_m),
        "control.sailing.budget_km" => one(sc.budget_km),
        "control.sailing.build_max_h" => one(sc.build_max_h),
        "control.sailing.build_check_steps" => one(sc.build_check_steps as f64),
        "control.sailing.lift_tol_m" => one(sc.lift_tol_m),
        "control.sailing.y_damping" => one(sc.y_damping),
        "control.sailing.inplane_pos_m" => one(sc.inplane_pos_m),
        "control.sailing.inplane_vel_mps" => one(sc.inplane_vel_mps),
        "control.sailing.inplane_acc_mps2" => one(sc.inplane_acc_mps2),
        "control.sailing.inplane_x_weight" => one(sc.inplane_x_weight),
        "control.sailing.max_differential" => one(sc.max_differential),
        "control.sailing.coast_trim" => one(sc.coast_trim),
        "navigation.position_sigma_m" => one(s.navigation.position_sigma_m),
        "navigation.velocity_sigma_mps" => one(s.navigation.velocity_sigma_mps),
        "sim.duration_h" => one(s.sim.duration_h),
        "sim.step_s" => one(s.sim.step_s),
        "sim.deadline_ms" => one(s.sim.deadline_ms),
        "sim.substep_s" => one(s.sim.substep_s),
        "faults[i].at_h" => Some(s.faults.iter().map(|f| f.at_h).collect()),
        "faults[i].duration_h" => Some(s.faults.iter().filter_map(|f| f.duration_h).collect()),
        "faults[i].delay_ms" => Some(s.faults.iter().filter_map(|f| f.delay_ms).collect()),
        _ => None,
    }
}

/// Shortest form of a bound for messages and docs: 1e5, 60000, 0.001.
pub fn fmt_bound(x: f64) -> String {
    if x != 0.0 && (x.abs() >= 1e5 || x.abs() < 1e-2) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

impl Bound {
    /// Whether `v` is inside (false for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_open {
            v > self.lo
        } else {
            v >= self.lo
        };
        above && v <= self.hi
    }

    /// `LO … HI UNIT` (with `>` for an open lower end).
    pub fn range(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        if self.lo_open {
            format!(
                "above {} and at most {}{unit}",
                fmt_bound(self.lo),
                fmt_bound(self.hi)
            )
        } else {
            format!(
                "within {} … {}{unit}",
                fmt_bound(self.lo),
                fmt_bound(self.hi)
            )
        }
    }

    /// The key with its entry index (`control.q[2]`, `faults[0].at_h`); for
    /// `image.pixels[i]` the pixel and coordinate.
    fn entry(&self, i: usize) -> String {
        match self.key {
            "image.pixels[i]" => format!("image.pixels[{}][{}]", i / 2, i % 2),
            k => k.replacen("[i]", &format!("[{i}]"), 1),
        }
    }
}

/// Checks every key of [`BOUNDS`]; the message names the key and the range.
pub fn check_bounds(s: &Scenario) -> Result<(), String> {
    for bd in BOUNDS {
        let vals = values(s, bd.key).unwrap_or_default();
        for (i, v) in vals.iter().enumerate() {
            if !bd.contains(*v) {
                let key = if bd.key.contains("[i]") {
                    bd.entry(i)
                } else {
                    bd.key.to_string()
                };
                return Err(format!("{key} = {v}: must be {} ({})", bd.range(), bd.why));
            }
        }
    }
    Ok(())
}

/// The number of control steps of a run: round(duration / step), as
/// `world::Simulation` counts them.
pub fn steps(s: &Scenario) -> f64 {
    (s.sim.duration_h * 3600.0 / s.sim.step_s).round()
}

/// Integrator substeps per control step (equal substeps of at most `sim.substep_s`).
pub fn substeps_per_step(s: &Scenario) -> f64 {
    (s.sim.step_s / s.sim.substep_s - 1e-9).ceil().max(1.0)
}

/// The memory a run's recording needs, bytes, estimated up front: (steps + 1) records of
/// [`STEP_RECORD_BYTES`] plus N truth rows of [`TRUTH_ROW_BYTES`] each, plus one step's
/// estimates (N² relative states of 56 bytes, twice: computed and on the wire).
pub fn recording_bytes(s: &Scenario, n: usize) -> f64 {
    let n = n as f64;
    (steps(s) + 1.0) * (n * TRUTH_ROW_BYTES as f64 + STEP_RECORD_BYTES as f64) + 2.0 * 56.0 * n * n
}

/// The limits that involve several keys (after [`check_bounds`]); `n` satellites.
pub fn check_derived(s: &Scenario, n: usize) -> Result<(), String> {
    let sim = &s.sim;
    if sim.duration_h * 3600.0 < sim.step_s {
        return Err(format!(
            "sim.duration_h = {}: the run is shorter than one control step (sim.step_s = {} s)",
            sim.duration_h, sim.step_s
        ));
    }
    let k = steps(s);
    if k > MAX_STEPS as f64 {
        return Err(format!(
            "sim.duration_h = {}: {k:.3e} control steps of {} s; at most {} (raise sim.step_s or shorten the run)",
            sim.duration_h,
            sim.step_s,
            fmt_bound(MAX_STEPS as f64)
        ));
    }
    let sub = k * substeps_per_step(s);
    if sub > MAX_SUBSTEPS {
        return Err(format!(
            "sim.substep_s = {}: the run would take {sub:.3e} integrator substeps ({k} steps × {}); at most {} (the thesis's run: 14 400)",
            sim.substep_s,
            substeps_per_step(s),
            fmt_bound(MAX_SUBSTEPS)
        ));
    }
    let sat = &s.satellite;
    let aom = (sat.sail_area_m2 + sat.body_area_m2) / sat.mass_kg;
    if aom > MAX_AREA_TO_MASS {
        return Err(format!(
            "satellite.sail_area_m2 = {}: with body_area_m2 = {} and mass_kg = {} the area-to-mass ratio is {aom:.3e} m²/kg; at most {MAX_AREA_TO_MASS} m²/kg",
            sat.sail_area_m2, sat.body_area_m2, sat.mass_kg
        ));
    }
    let a = &s.atmosphere;
    if a.model == AtmosphereModel::Exponential {
        let rho100 = a.rho0_kgm3 * ((a.h0_km - 100.0) / a.scale_km).exp();
        if rho100.is_nan() || rho100 > MAX_RHO_100KM {
            return Err(format!(
                "atmosphere.rho0_kgm3 = {}: with h0_km = {} and scale_km = {} the density at 100 km is {rho100:.3e} kg/m³; at most {MAX_RHO_100KM} kg/m³",
                a.rho0_kgm3, a.h0_km, a.scale_km
            ));
        }
    }
    let mem = recording_bytes(s, n);
    if mem > MAX_RECORDING_BYTES as f64 {
        return Err(format!(
            "sim.duration_h = {}: recording {k} steps of {n} satellites needs about {:.1} GiB; at most {:.0} GiB (shorten the run, raise sim.step_s or use fewer satellites)",
            sim.duration_h,
            mem / (1u64 << 30) as f64,
            MAX_RECORDING_BYTES as f64 / (1u64 << 30) as f64
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scenario {
        Scenario::from_toml_str("name = \"t\"\n", "t", &[]).unwrap()
    }

    #[test]
    fn every_bounded_key_has_values_and_contains_its_default() {
        let mut s = base();
        s.image.pixels = Some(vec![[0.0, 0.0], [700.0, 0.0]]);
        s.faults.push(crate::scenario::Fault {
            at_h: 1.0,
            sat: 0,
            action: crate::scenario::FaultAction::Delay,
            duration_h: Some(1.0),
            delay_ms: Some(10.0),
            groups: None,
        });
        for bd in BOUNDS {
            let v = values(&s, bd.key).unwrap_or_else(|| panic!("no values for {}", bd.key));
            assert!(!v.is_empty(), "{}", bd.key);
            for x in v {
                assert!(bd.contains(x), "{} = {x}: the default is outside", bd.key);
            }
            assert!(bd.lo < bd.hi && bd.hi.is_finite(), "{}", bd.key);
            assert!(!bd.contains(f64::NAN) && !bd.contains(f64::INFINITY));
        }
        check_bounds(&s).unwrap();
        check_derived(&s, 2).unwrap();
    }

    #[test]
    fn the_thesis_run_needs_little_memory() {
        let s = base();
        let n = s.satellites().unwrap();
        assert_eq!(n, 58);
        assert_eq!(steps(&s), 2400.0);
        assert_eq!(substeps_per_step(&s), 6.0);
        // 2401 · (58 · 64 + 2048) + 2 · 56 · 58² = 13 829 760 + 376 768 bytes.
        assert_eq!(recording_bytes(&s, n), 14_206_528.0);
    }

    #[test]
    fn limits_name_the_key() {
        let msg = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Scenario::from_toml_str("name = \"t\"\n", "t.toml", &sets)
                .unwrap_err()
                .message
        };
        for (set, key) in [
            ("sim.deadline_ms=1e300", "sim.deadline_ms"),
            ("sim.duration_h=1e9", "sim.duration_h"),
            ("sim.step_s=1e-6", "sim.step_s"),
            ("image.letter_height_px=100000", "image.letter_height_px"),
            ("sim.substep_s=1e-9", "sim.substep_s"),
            ("sim.duration_h=1e-300", "sim.duration_h"),
            ("image.spacing_m=1e300", "image.spacing_m"),
            // Found by the property test in CI: a subnormal spacing overflowed the pixel
            // grid of the text renderer (model::image) with a panic.
            ("image.spacing_m=5e-324", "image.spacing_m"),
            ("control.q=[1,1,1,1,1,inf]", "control.q[5]"),
            ("image.pixels=[[0,0],[1e300,0]]", "image.pixels[1][0]"),
            ("satellite.mass_kg=0.05", "satellite.sail_area_m2"),
            ("sim.duration_h=99999", "sim.duration_h"),
            ("sim.substep_s=0.001", "sim.substep_s"),
        ] {
            let m = msg(&[set]);
            assert!(m.starts_with(&format!("t.toml: {key} = ")), "{set}: {m}");
        }
        let m = msg(&["sim.duration_h=0.01"]);
        assert!(m.contains("shorter than one control step"), "{m}");
        let m = msg(&[
            "atmosphere.model=exponential",
            "atmosphere.h0_km=2000",
            "atmosphere.scale_km=10",
        ]);
        assert!(
            m.contains("atmosphere.rho0_kgm3") && m.contains("100 km"),
            "{m}"
        );
        let m =
            msg(&["faults=[{at_h=1.0, sat=0, action=\"delay\", duration_h=1.0, delay_ms=1e300}]"]);
        assert!(m.starts_with("t.toml: faults[0].delay_ms = "), "{m}");
    }

    #[test]
    fn docs_list_every_bound() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/limits.md");
        let doc = std::fs::read_to_string(path).expect("docs/limits.md");
        for bd in BOUNDS {
            let row = format!("| `{}` | {} |", bd.key, bd.range());
            assert!(doc.contains(&row), "docs/limits.md lacks the row {row:?}");
        }
        for (what, v) in [
            ("MAX_SATELLITES", MAX_SATELLITES as f64),
            ("MAX_PROCESS_SATELLITES", MAX_PROCESS_SATELLITES as f64),
            ("MAX_STEPS", MAX_STEPS as f64),
            ("MAX_SUBSTEPS", MAX_SUBSTEPS),
            ("MAX_TEXT_CHARS", MAX_TEXT_CHARS as f64),
            ("MAX_FAULTS", MAX_FAULTS as f64),
            ("MAX_AREA_TO_MASS", MAX_AREA_TO_MASS),
            ("MAX_RHO_100KM", MAX_RHO_100KM),
        ] {
            let cell = format!("| `{what}` | {} |", fmt_bound(v));
            assert!(doc.contains(&cell), "docs/limits.md lacks {cell:?}");
        }
        assert!(doc.contains("| `MAX_RECORDING_BYTES` | 2 GiB |"));
    }
}
