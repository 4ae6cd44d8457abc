//! Scenario files (docs/design.md §8): TOML with the sections below; every key has the
//! thesis's Table 1 value as its default. Unknown keys are errors, so a typo never
//! falls back to a default silently.

use serde::{Deserialize, Serialize};
use std::fmt;

/// A whole scenario. `Scenario::from_toml_str` parses, applies `--set` overrides and
/// validates; `to_toml` writes it back with every default filled in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub image: Image,
    #[serde(default)]
    pub orbit: Orbit,
    #[serde(default)]
    pub earth: Earth,
    #[serde(default)]
    pub atmosphere: Atmosphere,
    #[serde(default)]
    pub satellite: Satellite,
    #[serde(default)]
    pub launch: Launch,
    #[serde(default)]
    pub control: Control,
    #[serde(default)]
    pub navigation: Navigation,
    #[serde(default)]
    pub links: crate::links::Links,
    #[serde(default)]
    pub sim: Sim,
    /// `[show]`: sites on the ground and the show policy (`crate::show`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub show: Option<crate::show::Show>,
    #[serde(default)]
    pub faults: Vec<Fault>,
}

/// `[image]`: the inscription, or an explicit pixel list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Image {
    pub text: String,
    pub spacing_m: f64,
    pub letter_height_px: u32,
    /// Gap between letters, in grid units (pixels).
    pub letter_gap_px: f64,
    /// When given, replaces `text`: pixel positions [x_m, y_m] in the observer plane.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pixels: Option<Vec<[f64; 2]>>,
    /// Which satellite takes which pixel: "thesis" (satellite k → pixel k, in the
    /// order the glyphs are drawn) or "nearest" (an assignment minimizing the sum of
    /// squared initial errors).
    pub assignment: Assignment,
    /// Rotation of the image in the observer plane at reference phase 0, degrees.
    pub rotation_deg: f64,
    /// Who must read the text: "ground" (an observer on the ground looking up, with
    /// the flight direction to the right, sees +y pointing down, so the glyph rows are
    /// laid along −y) or "space" (viewed from above the swarm: rows along +y). Applies to
    /// `text`; explicit `pixels` are orbital-frame coordinates as given.
    pub view: View,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    Ground,
    Space,
}

impl Default for Image {
    fn default() -> Self {
        Self {
            text: "ИПМ".into(),
            spacing_m: 700.0,
            letter_height_px: 7,
            letter_gap_px: 1.0,
            pixels: None,
            assignment: Assignment::Thesis,
            rotation_deg: 0.0,
            view: View::Ground,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Assignment {
    Thesis,
    Nearest,
}

/// `[orbit]`: the carrier's circular orbit at t = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Orbit {
    pub altitude_km: f64,
    pub inclination_deg: f64,
    pub raan_deg: f64,
    pub arg_latitude_deg: f64,
    pub epoch: String,
}

impl Default for Orbit {
    fn default() -> Self {
        Self {
            altitude_km: 350.0,
            inclination_deg: 51.7,
            raan_deg: 0.0,
            arg_latitude_deg: 0.0,
            epoch: "2020-03-20T00:00:00Z".into(),
        }
    }
}

/// `[earth]`: gravity constants (thesis eq. 4–5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Earth {
    pub mu: f64,
    pub j2: f64,
    pub radius_m: f64,
    pub gravity: GravityModel,
    /// The atmosphere co-rotates with the Earth (off in the thesis).
    pub rotating_atmosphere: bool,
    /// Earth rotation rate for the co-rotating atmosphere, rad/s.
    pub rotation_rad_s: f64,
}

impl Default for Earth {
    fn default() -> Self {
        Self {
            mu: 3.986e14,
            j2: 1082.23e-6,
            radius_m: 6.4e6,
            gravity: GravityModel::J2,
            rotating_atmosphere: false,
            rotation_rad_s: 7.292115e-5,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GravityModel {
    J2,
    Point,
}

/// `[atmosphere]`: the density model of the truth.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Atmosphere {
    pub model: AtmosphereModel,
    /// Daily 10.7 cm solar flux (sfu), GOST. The thesis gives no value; 150 sfu (mean
    /// solar activity) reproduces its 20 h and −30 km (docs/results.md).
    pub f107: f64,
    /// 81-day weighted mean of F10.7 (sfu), GOST.
    pub f81: f64,
    /// Daily planetary geomagnetic index Kp (0–9), GOST.
    pub kp: f64,
    /// Exponential model: ρ = rho0 exp(−(h − h0)/scale).
    pub rho0_kgm3: f64,
    pub h0_km: f64,
    pub scale_km: f64,
    /// Altitude used for density: "spherical" (|r| − radius_m, as the thesis) or
    /// "geodetic" (above the WGS-84 ellipsoid, as GOST defines it).
    pub altitude: AltitudeKind,
    /// Relative 1-σ random fluctuation of the true density, per satellite, held over a
    /// control step (0 = none).
    pub fluctuation_sigma: f64,
    /// Correlation time of the fluctuation (first-order Gauss–Markov), s; 0 = white
    /// from step to step.
    pub fluctuation_tau_s: f64,
    pub fluctuation_seed: u64,
}

impl Default for Atmosphere {
    fn default() -> Self {
        Self {
            model: AtmosphereModel::Gost2004,
            f107: 150.0,
            f81: 150.0,
            kp: 2.0,
            rho0_kgm3: 3.0e-12,
            h0_km: 350.0,
            scale_km: 50.0,
            altitude: AltitudeKind::Spherical,
            fluctuation_sigma: 0.0,
            fluctuation_tau_s: 0.0,
            fluctuation_seed: 7,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AtmosphereModel {
    Gost2004,
    Exponential,
}

use crate::links::partition_groups;
pub use model::density::AltitudeKind;

/// `[satellite]`: mass, sail and aerodynamic coefficients (thesis Table 1, eq. 6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Satellite {
    pub mass_kg: f64,
    pub sail_area_m2: f64,
    /// Nominal ε and η, known to the agents.
    pub epsilon: f64,
    pub eta: f64,
    /// ε and η of the truth, when they differ from the nominal values.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_epsilon: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_eta: Option<f64>,
    /// Aerodynamic forces on (false: no drag at all).
    pub aero: bool,
    /// Cross-section of the bus, always facing the flow (m²; 0 = a massless sail only).
    pub body_area_m2: f64,
}

impl Default for Satellite {
    fn default() -> Self {
        Self {
            mass_kg: 18.0,
            sail_area_m2: 16.0,
            epsilon: 0.1,
            eta: 0.1,
            true_epsilon: None,
            true_eta: None,
            aero: true,
            body_area_m2: 0.0,
        }
    }
}

/// `[launch]`: cluster launch from the carrier (docs/design.md §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Launch {
    /// Satellite k separates at t_k = k · interval_s.
    pub interval_s: f64,
    /// Separation speed relative to the carrier.
    pub speed_mps: f64,
    /// Separation direction in the carrier's orbital frame (along, cross, radial);
    /// normalized.
    pub direction: [f64; 3],
    /// Gaussian error of the separation velocity, per axis.
    pub speed_sigma_mps: f64,
    pub seed: u64,
    /// Per-satellite separation velocities: "uniform" (every satellite gets
    /// `speed_mps`·`direction`, the thesis) or "seeded" (on top of that, a cross-track
    /// and radial velocity computed from the satellite's pixel so that its relative
    /// orbit starts near the projected-circular orbit it needs: the reference's ẏ and
    /// ż at its separation time and phase, less the swarm mean; world/src/launch.rs).
    pub plan: LaunchPlan,
    /// Deployer budget of the seeded part: its norm is clipped to this, m/s (the
    /// clipped satellites are logged; `world::launch::seeded_velocities`).
    pub plan_max_mps: f64,
}

/// `launch.plan`: how the separation velocities are chosen.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LaunchPlan {
    /// Every satellite separates with the same velocity (thesis).
    #[default]
    Uniform,
    /// Cross-track and radial velocities seed each pixel's out-of-plane and in-plane
    /// oscillation (HCW: amplitude A needs ≈ nA at the right phase).
    Seeded,
}

impl Default for Launch {
    fn default() -> Self {
        Self {
            interval_s: 20.0,
            speed_mps: 1.5,
            direction: [1.0, 0.0, 0.0],
            speed_sigma_mps: 0.0,
            seed: 1,
            plan: LaunchPlan::Uniform,
            plan_max_mps: 2.0,
        }
    }
}

/// `[control]`: each agent's controller (docs/design.md §4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    pub law: ControlLaw,
    pub actuation: Actuation,
    pub q: [f64; 6],
    pub r: [f64; 3],
    pub threshold_m: f64,
    pub force_mapping: ForceMapping,
    /// Time base of the reference phase: "fixed" (ψ = ω0 t with the initial orbital
    /// rate) or "tracking" (ψ advances with each agent's current orbital rate
    /// estimated from its own state, ψ = ∫ ω dt, computed alike by every agent).
    pub phase: PhaseLaw,
    /// Frame of the relative velocities the pair errors use: "rotating" (ρ̇ seen in
    /// the rotating OSK_i, what HCW and eq. 14 describe) or "inertial" (R_i(v_j − v_i),
    /// without the −ω×ρ term — an experiment: a plausible slip in an implementation).
    pub relative_velocity: VelocityFrame,
    /// Settings of `law = "sailing"`.
    pub sailing: crate::sailing::SailingConfig,
    /// Relative change of the agent's orbital rate ω that triggers a new LQR design
    /// (the gain's dependence on a0 is exact scaling, docs/design.md §4 / `agent::controller`).
    pub gain_update_rel: f64,
    /// Silence after which an agent leaves a peer out of its averaging, s of simulated
    /// time: a peer whose newest state heard is older (the world carries a satellite
    /// only while its agent commands, docs/links.md) counts as dead or frozen until it
    /// is heard again (`agent::peers`). 0: never leave anybody out (the thesis's
    /// controller averages over every separated peer).
    pub peer_timeout_s: f64,
}

impl Default for Control {
    fn default() -> Self {
        Self {
            law: ControlLaw::Curvilinear,
            actuation: Actuation::Force,
            q: [10.0, 10.0, 1.0, 10.0, 10.0, 1.0],
            r: [1e14, 1e15, 1e15],
            threshold_m: 500.0,
            force_mapping: ForceMapping::Thesis,
            phase: PhaseLaw::Fixed,
            gain_update_rel: 1e-2,
            relative_velocity: VelocityFrame::Rotating,
            sailing: Default::default(),
            peer_timeout_s: 300.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControlLaw {
    Curvilinear,
    Cartesian,
    /// Plans with the forces one sail can really make (`agent::sailing`).
    Sailing,
    Off,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VelocityFrame {
    Rotating,
    Inertial,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Actuation {
    Force,
    Attitude,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForceMapping {
    /// Eq. (22) of the thesis as docs/design.md §4 restates it.
    Thesis,
    /// Eq. (22) as printed: the lateral part is dropped when the along-track part
    /// saturates.
    #[serde(rename = "thesis-literal")]
    ThesisLiteral,
    /// The reachable force closest to −u_i.
    Nearest,
    /// −u_i as it is, however large and in whatever direction (no sail can do this: a
    /// diagnostic that separates the control law from the actuation limits).
    Unlimited,
}

pub use model::reference::PhaseLaw;

/// `[navigation]`: errors of the estimates the world gives each agent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Navigation {
    pub position_sigma_m: f64,
    pub velocity_sigma_mps: f64,
    pub seed: u64,
}

impl Default for Navigation {
    fn default() -> Self {
        Self {
            position_sigma_m: 0.0,
            velocity_sigma_mps: 0.0,
            seed: 3,
        }
    }
}

/// `[sim]`: duration, control period, integrator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    pub duration_h: f64,
    /// Control period (thesis: 60 s).
    pub step_s: f64,
    /// Wall-clock deadline per step in the processes mode, ms.
    pub deadline_ms: f64,
    pub integrator: model::ode::Method,
    /// Largest integrator substep, s (each control step is split into equal substeps).
    pub substep_s: f64,
    /// What the sail of a satellite without a fresh command does over the step:
    /// `"hold"` keeps its last command (attitude, or planned force with
    /// `actuation = "force"`); `"edge_on"` turns the sail edge-on to the flow (the least
    /// drag and no lift: the safe attitude).
    pub missing_command: MissingCommand,
    /// How the world and the agents of the processes mode wait for each other's
    /// messages: `"block"` (default: block in the event listener, an idle process
    /// uses no CPU), `"spin"` (poll the subscriber for up to `spin_us`, then block:
    /// lower latency when every process has a core; with more processes than cores it
    /// steals CPU time from the ones that work, and the world warns), or `"auto"`
    /// (`spin` when N agents + the world ≤ cores, else `block`). Results do not depend
    /// on it (see `msgs::wait`, docs/latency.md).
    pub wait: crate::wait::WaitMode,
    /// With `wait = "spin"`/`"auto"`: how long to poll before blocking, µs (0 … 10⁶).
    pub spin_us: f64,
    /// End the run at the first re-entry (a satellite below 100 km). By default the
    /// re-entered satellite leaves the swarm and the run goes on with the others.
    pub stop_on_reentry: bool,
}

/// `sim.missing_command`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissingCommand {
    Hold,
    EdgeOn,
}

impl Default for Sim {
    fn default() -> Self {
        Self {
            duration_h: 40.0,
            step_s: 60.0,
            deadline_ms: 1000.0,
            integrator: model::ode::Method::Dp5,
            substep_s: 10.0,
            missing_command: MissingCommand::Hold,
            wait: crate::wait::WaitMode::Block,
            spin_us: crate::wait::DEFAULT_SPIN_US,
            stop_on_reentry: false,
        }
    }
}

/// `[[faults]]`: a fault injected at a simulated time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    pub at_h: f64,
    /// The satellite (every action but `partition`, which names `groups` instead);
    /// [`Fault::NO_SAT`] when the entry gives none.
    #[serde(default = "no_sat", skip_serializing_if = "is_no_sat")]
    pub sat: usize,
    pub action: FaultAction,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_h: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<f64>,
    /// `partition`: the two groups of satellites that cannot hear each other (one
    /// group alone: the other is every satellite not in it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub groups: Option<Vec<Vec<usize>>>,
}

impl Fault {
    /// `sat` of an entry that names no satellite.
    pub const NO_SAT: usize = usize::MAX;

    /// Whether this is a link fault (`partition`, `jam`): carried out by the world's
    /// channel itself (`world::links`), not on an agent.
    pub fn is_link(&self) -> bool {
        matches!(self.action, FaultAction::Partition | FaultAction::Jam)
    }
}

fn no_sat() -> usize {
    Fault::NO_SAT
}

fn is_no_sat(s: &usize) -> bool {
    *s == Fault::NO_SAT
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultAction {
    Kill,
    Stop,
    Delay,
    Restart,
    /// Two groups of satellites cannot hear each other for `duration_h`.
    Partition,
    /// Satellite `sat` hears nothing and is heard by nobody for `duration_h`.
    Jam,
}

/// A scenario error: where (file / override), which key, what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}
impl std::error::Error for ScenarioError {}

fn err(msg: impl Into<String>) -> ScenarioError {
    ScenarioError {
        message: msg.into(),
    }
}

/// Line and column (1-based) of a dotted key such as `satellite.mass_kg` or
/// `faults[2].sat` in scenario text: the `key =` line inside its `[table]` (or the
/// table header itself for a key that names a table). A plain line scan: enough to
/// point a user at what to fix.
pub fn locate_key(text: &str, dotted: &str) -> Option<(usize, usize)> {
    let clean = |s: &str| s.split('[').next().unwrap_or("").to_string();
    let parts: Vec<String> = dotted.split('.').map(clean).collect();
    let (table, leaf) = match parts.len() {
        0 => return None,
        1 => (String::new(), parts[0].clone()),
        n => (parts[..n - 1].join("."), parts[n - 1].clone()),
    };
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim_start();
        let col = raw.len() - line.len() + 1;
        if let Some(h) = line.strip_prefix('[') {
            let h = h.trim_start_matches('[');
            current = h.split(']').next().unwrap_or("").trim().to_string();
            if current == dotted {
                return Some((i + 1, col));
            }
            continue;
        }
        if current == table {
            if let Some(rest) = line.strip_prefix(leaf.as_str()) {
                if rest.trim_start().starts_with('=') {
                    return Some((i + 1, col));
                }
            }
        }
    }
    None
}

/// Parses a `--set KEY=VALUE` value: a TOML value when it is one, else a plain string.
pub fn parse_override_value(v: &str) -> toml::Value {
    let doc = format!("v = {v}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(v.into())),
        Err(_) => toml::Value::String(v.to_string()),
    }
}

/// Sets `value` at the dotted `path` of `table`, creating sub-tables as needed.
pub fn set_dotted(
    table: &mut toml::Table,
    path: &str,
    value: toml::Value,
) -> Result<(), ScenarioError> {
    let parts: Vec<&str> = path.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(err(format!("--set {path}: empty key segment")));
    }
    let mut cur = table;
    for p in &parts[..parts.len() - 1] {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = match entry {
            toml::Value::Table(t) => t,
            _ => return Err(err(format!("--set {path}: `{p}` is not a table"))),
        };
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

impl Scenario {
    /// The density field with the scenario's (nominal) inputs: the truth's, and what
    /// every agent assumes (docs/design.md §2).
    pub fn density_field(&self) -> model::density::DensityField {
        use model::atmosphere::{Exponential, GostInputs};
        use model::density::{DensityField, DensityModel};
        let epoch = model::time::Epoch::parse(&self.orbit.epoch).unwrap_or_else(|_| {
            model::time::Epoch::parse("2020-03-20T00:00:00Z").expect("constant epoch")
        });
        let a = &self.atmosphere;
        match a.model {
            AtmosphereModel::Gost2004 => DensityField::gost(
                GostInputs {
                    f107: a.f107,
                    f81: a.f81,
                    kp: a.kp,
                },
                a.altitude,
                self.earth.radius_m,
                epoch,
            ),
            AtmosphereModel::Exponential => DensityField {
                model: DensityModel::Exponential(Exponential {
                    rho0: a.rho0_kgm3,
                    h0_km: a.h0_km,
                    scale_km: a.scale_km,
                }),
                altitude: a.altitude,
                earth_radius_m: self.earth.radius_m,
                epoch,
            },
        }
    }

    /// The clock of the reference phase (docs/design.md §3), the same for every agent.
    pub fn phase_clock(&self) -> model::reference::PhaseClock {
        model::reference::PhaseClock::new(
            self.control.phase,
            self.earth.mu,
            self.earth.radius_m + self.orbit.altitude_km * 1e3,
            self.orbit.arg_latitude_deg.to_radians(),
        )
    }

    /// The gravity model of the scenario.
    pub fn gravity(&self) -> model::gravity::Gravity {
        model::gravity::Gravity {
            mu: self.earth.mu,
            j2: self.earth.j2,
            radius: self.earth.radius_m,
            use_j2: self.earth.gravity == GravityModel::J2,
        }
    }

    /// Parses scenario text (`origin` names it in messages, e.g. the file path),
    /// applies `overrides` (KEY=VALUE, dotted keys) and validates.
    pub fn from_toml_str(
        text: &str,
        origin: &str,
        overrides: &[String],
    ) -> Result<Scenario, ScenarioError> {
        // First the file alone, so that its errors carry its line and column.
        let parsed: Scenario = toml::from_str(text)
            .map_err(|e| err(format!("{origin}: {}", e.to_string().trim_end())))?;
        let scenario = if overrides.is_empty() {
            parsed
        } else {
            let mut table: toml::Table =
                toml::from_str(text).map_err(|e| err(format!("{origin}: {e}")))?;
            for o in overrides {
                let (k, v) = o
                    .split_once('=')
                    .ok_or_else(|| err(format!("--set {o}: expected KEY=VALUE")))?;
                set_dotted(&mut table, k.trim(), parse_override_value(v.trim()))?;
            }
            toml::Value::Table(table)
                .try_into::<Scenario>()
                .map_err(|e| {
                    err(format!(
                        "{origin} with --set {}: {}",
                        overrides.join(" "),
                        e.to_string().trim_end()
                    ))
                })?
        };
        scenario.validate().map_err(|e| {
            // Point at the offending key in the file when it is written there.
            let key = e.message.split([' ', ':']).next().unwrap_or("");
            match locate_key(text, key) {
                Some((line, col)) if overrides.iter().all(|o| !o.starts_with(key)) => {
                    err(format!("{origin}:{line}:{col}: {}", e.message))
                }
                _ => err(format!("{origin}: {}", e.message)),
            }
        })?;
        Ok(scenario)
    }

    /// Reads and parses a scenario file.
    pub fn from_file(
        path: &std::path::Path,
        overrides: &[String],
    ) -> Result<Scenario, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| err(format!("{}: cannot read: {e}", path.display())))?;
        Scenario::from_toml_str(&text, &path.display().to_string(), overrides)
    }

    /// The scenario with every default filled in, as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialize: {e}\n"))
    }

    /// The pixel of each satellite (index k = satellite k), centred (docs/design.md §3): the
    /// image's pixels in drawing order, mirrored for the `view`, rotated, and assigned
    /// by `image.assignment`.
    pub fn pixels(&self) -> Result<Vec<[f64; 2]>, ScenarioError> {
        let px = self.image_pixels()?;
        Ok(match self.image.assignment {
            Assignment::Thesis => px,
            Assignment::Nearest => {
                let omega = self.phase_clock().omega0;
                let d = self.launch.direction;
                let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let dv = model::V3::new(d[0], d[1], d[2]) * (self.launch.speed_mps / dn);
                let cloud =
                    model::assignment::nominal_cloud(px.len(), self.launch.interval_s, dv, omega);
                let t_end = (px.len() - 1) as f64 * self.launch.interval_s;
                let ph = model::reference::Phase {
                    psi: omega * t_end,
                    omega,
                };
                let sigma = model::assignment::nearest_assignment(&cloud, &px, &ph);
                sigma.into_iter().map(|j| px[j]).collect()
            }
        })
    }

    /// The image's pixels in drawing order (before the assignment), centred.
    pub fn image_pixels(&self) -> Result<Vec<[f64; 2]>, ScenarioError> {
        let px = match &self.image.pixels {
            Some(p) => {
                model::image::explicit_pixels(p).map_err(|e| err(format!("image.pixels: {e}")))?
            }
            None => model::image::render_text(
                &self.image.text,
                self.image.spacing_m,
                self.image.letter_height_px,
                self.image.letter_gap_px,
            )
            .map_err(|e| err(format!("image.text: {e}")))?,
        };
        // Explicit pixels are orbital-frame coordinates as given; only text is mirrored.
        let flip = if self.image.view == View::Ground && self.image.pixels.is_none() {
            -1.0
        } else {
            1.0
        };
        let (s, c) = self.image.rotation_deg.to_radians().sin_cos();
        Ok(px
            .into_iter()
            .map(|[x, y]| [c * x - s * flip * y, s * x + c * flip * y])
            .collect())
    }

    /// Number of satellites (one per pixel).
    pub fn satellites(&self) -> Result<usize, ScenarioError> {
        Ok(self.pixels()?.len())
    }

    /// Checks impossible values and the limits that protect the machine
    /// ([`crate::limits`], docs/limits.md); the message names the key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        use crate::limits;
        if self.name.trim().is_empty() {
            return Err(err("name: must not be empty"));
        }
        if self.name.contains(['/', '\\']) {
            return Err(err(format!(
                "name = {:?}: must not contain a path separator",
                self.name
            )));
        }
        // The image's size first: it is drawn below.
        let chars = self.image.text.chars().count();
        if self.image.pixels.is_none() && chars > limits::MAX_TEXT_CHARS {
            return Err(err(format!(
                "image.text: {chars} characters; at most {}",
                limits::MAX_TEXT_CHARS
            )));
        }
        if let Some(p) = &self.image.pixels {
            if p.len() > limits::MAX_SATELLITES {
                return Err(err(format!(
                    "image.pixels: {} pixels; at most {} (one satellite each)",
                    p.len(),
                    limits::MAX_SATELLITES
                )));
            }
        }
        if self.faults.len() > limits::MAX_FAULTS {
            return Err(err(format!(
                "faults: {} entries; at most {}",
                self.faults.len(),
                limits::MAX_FAULTS
            )));
        }
        limits::check_bounds(self).map_err(err)?;
        let o = &self.orbit;
        if !(o.altitude_km.is_finite() && o.altitude_km >= 100.0) {
            return Err(err(format!(
                "orbit.altitude_km = {}: must be at least 100 km (below it the satellite has re-entered)",
                o.altitude_km
            )));
        }
        if o.altitude_km > 2000.0 {
            return Err(err(format!(
                "orbit.altitude_km = {}: this is a low-orbit simulator (at most 2000 km)",
                o.altitude_km
            )));
        }
        if !(0.0..=180.0).contains(&o.inclination_deg) {
            return Err(err(format!(
                "orbit.inclination_deg = {}: must be within 0..180",
                o.inclination_deg
            )));
        }
        model::time::Epoch::parse(&o.epoch)
            .map_err(|e| err(format!("orbit.epoch = {:?}: {e}", o.epoch)))?;
        let a = &self.atmosphere;
        if !(0.0..=9.0).contains(&a.kp) {
            return Err(err(format!(
                "atmosphere.kp = {}: must be within 0..9",
                a.kp
            )));
        }
        let s = &self.satellite;
        for (k, v) in [
            ("satellite.epsilon", Some(s.epsilon)),
            ("satellite.eta", Some(s.eta)),
            ("satellite.true_epsilon", s.true_epsilon),
            ("satellite.true_eta", s.true_eta),
        ] {
            if let Some(v) = v {
                if !(0.0..=1.0).contains(&v) {
                    return Err(err(format!("{k} = {v}: must be within 0..1")));
                }
            }
        }
        let l = &self.launch;
        let dn = l.direction.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(dn.is_finite() && dn > 0.0) {
            return Err(err(format!(
                "launch.direction = {:?}: must be a non-zero vector",
                l.direction
            )));
        }
        if !(0.0..=crate::wait::MAX_SPIN_US).contains(&self.sim.spin_us) {
            return Err(err(format!(
                "sim.spin_us = {}: must be within 0 … {} (1 s)",
                self.sim.spin_us,
                crate::wait::MAX_SPIN_US
            )));
        }
        crate::show::validate(self)?;
        let n = self.image_pixels()?.len();
        if n < 2 {
            return Err(err(format!(
                "image: {n} pixel(s); a swarm needs at least 2"
            )));
        }
        if n > limits::MAX_SATELLITES {
            return Err(err(format!(
                "image.text: {n} satellites; at most {} (a shorter text or a smaller image.letter_height_px)",
                limits::MAX_SATELLITES
            )));
        }
        self.links
            .validate(self.sim.step_s, self.control.peer_timeout_s)
            .map_err(err)?;
        for (i, f) in self.faults.iter().enumerate() {
            if f.action == FaultAction::Partition {
                if f.sat != Fault::NO_SAT {
                    return Err(err(format!(
                        "faults[{i}].sat = {}: a partition names its two groups (groups = [[...], [...]]), not a satellite",
                        f.sat
                    )));
                }
                partition_groups(f, n).map_err(|m| err(format!("faults[{i}].groups: {m}")))?;
            } else if f.groups.is_some() {
                return Err(err(format!(
                    "faults[{i}].groups: only a partition has groups (action is {:?})",
                    f.action
                )));
            }
            if f.action != FaultAction::Partition && f.sat == Fault::NO_SAT {
                return Err(err(format!("faults[{i}]: action {:?} needs sat", f.action)));
            }
            if f.action != FaultAction::Partition && f.sat >= n {
                return Err(err(format!(
                    "faults[{i}].sat = {}: the swarm has satellites 0..{}",
                    f.sat,
                    n - 1
                )));
            }
            match f.action {
                FaultAction::Partition | FaultAction::Jam if f.duration_h.is_none() => {
                    return Err(err(format!(
                        "faults[{i}]: action {:?} needs duration_h",
                        f.action
                    )))
                }
                FaultAction::Stop | FaultAction::Delay if f.duration_h.is_none() => {
                    return Err(err(format!(
                        "faults[{i}]: action {:?} needs duration_h",
                        f.action
                    )))
                }
                FaultAction::Delay if f.delay_ms.is_none() => {
                    return Err(err(format!("faults[{i}]: action delay needs delay_ms")))
                }
                _ => {}
            }
        }
        limits::check_derived(self, n).map_err(err)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = "name = \"t\"\n";

    #[test]
    fn defaults_are_table_1() {
        let s = Scenario::from_toml_str(MIN, "t.toml", &[]).unwrap();
        assert_eq!(s.image.text, "ИПМ");
        assert_eq!(s.image.spacing_m, 700.0);
        assert_eq!(s.satellite.mass_kg, 18.0);
        assert_eq!(s.satellite.sail_area_m2, 16.0);
        assert_eq!(s.launch.interval_s, 20.0);
        assert_eq!(s.launch.speed_mps, 1.5);
        assert_eq!(s.orbit.altitude_km, 350.0);
        assert_eq!(s.orbit.inclination_deg, 51.7);
        assert_eq!(s.sim.duration_h, 40.0);
        assert_eq!(s.sim.step_s, 60.0);
        assert_eq!(s.control.threshold_m, 500.0);
        // The resolved scenario round-trips.
        let back = Scenario::from_toml_str(&s.to_toml(), "back", &[]).unwrap();
        assert_eq!(back, s);
    }

    fn msg(text: &str, sets: &[&str]) -> String {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Scenario::from_toml_str(text, "bad.toml", &sets)
            .unwrap_err()
            .message
    }

    #[test]
    fn bad_input_names_the_key() {
        let m = msg("name = \"t\"\n[satellite]\nmas_kg = 3\n", &[]);
        assert!(m.contains("mas_kg") && m.contains("bad.toml"), "{m}");
        let m = msg("name = \"t\"\n[satellite]\nmass_kg = \"heavy\"\n", &[]);
        assert!(m.contains("mass_kg") || m.contains("line 3"), "{m}");
        let m = msg("name = \"t\"\n[satellite]\nmass_kg = -1.0\n", &[]);
        assert!(
            m.contains("satellite.mass_kg") && m.contains("bad.toml:3:1"),
            "{m}"
        );
        let m = msg("name = \"t\"\n[orbit]\naltitude_km = 90.0\n", &[]);
        assert!(m.contains("orbit.altitude_km"), "{m}");
        let m = msg("name = \"t\"\n[image]\ntext = \"И@\"\n", &[]);
        assert!(m.contains("image.text") && m.contains('@'), "{m}");
        let m = msg(MIN, &["control.law=sideways"]);
        assert!(m.contains("sideways"), "{m}");
        let m = msg(MIN, &["orbit.altitude_km=50"]);
        assert!(m.contains("orbit.altitude_km"), "{m}");
    }

    #[test]
    fn overrides_take_toml_values_or_strings() {
        let s = Scenario::from_toml_str(
            MIN,
            "t",
            &[
                "orbit.altitude_km=300".into(),
                "control.law=cartesian".into(),
                "image.pixels=[[0,0],[700,0],[0,700]]".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.orbit.altitude_km, 300.0);
        assert_eq!(s.control.law, ControlLaw::Cartesian);
        assert_eq!(s.satellites().unwrap(), 3);
    }
}

/// What the world does at a step boundary for a `[[faults]]` entry (the processes
/// mode): `Kill`, `Stop`, `Cont` (end of a stop) and `Restart` are carried out by the
/// launcher; `DelayStart`/`DelayEnd` only mark the window (the agent itself answers
/// late, see [`Scenario::delay_ms_at`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultOp {
    Kill,
    Stop,
    Cont,
    Restart,
    DelayStart,
    DelayEnd,
}

impl FaultOp {
    /// The word used in logs, summary.json and the world↔launcher lines.
    pub fn as_str(self) -> &'static str {
        match self {
            FaultOp::Kill => "kill",
            FaultOp::Stop => "stop",
            FaultOp::Cont => "cont",
            FaultOp::Restart => "restart",
            FaultOp::DelayStart => "delay",
            FaultOp::DelayEnd => "delay_end",
        }
    }
}

/// One scheduled fault operation: at control step `step`, on satellite `sat`;
/// `fault` is the index of its `[[faults]]` entry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultEvent {
    pub step: u64,
    pub sat: usize,
    pub op: FaultOp,
    pub fault: usize,
}

impl Scenario {
    /// The first control step at or after simulated time `h` hours.
    pub fn step_at(&self, h: f64) -> u64 {
        let x = h * 3600.0 / self.sim.step_s;
        (x - 1e-9).ceil().max(0.0) as u64
    }

    /// The `[[faults]]` as step-boundary operations, sorted by step (stable: in file
    /// order within a step; a stop's end and a delay's end come at the first step at or
    /// after `at_h + duration_h`). Errors for a satellite index ≥ `n`, a negative or
    /// non-finite time, a stop or delay without a positive `duration_h`, a delay without
    /// a positive `delay_ms`.
    pub fn fault_schedule(&self, n: usize) -> Result<Vec<FaultEvent>, String> {
        let mut v = Vec::new();
        for (i, f) in self.faults.iter().enumerate() {
            if f.is_link() {
                continue;
            }
            let what = format!("faults[{i}] ({:?} sat {} at {} h)", f.action, f.sat, f.at_h);
            if f.sat >= n {
                return Err(format!(
                    "{what}: sat must be below the number of satellites, {n}"
                ));
            }
            if !(f.at_h.is_finite() && f.at_h >= 0.0) {
                return Err(format!("{what}: at_h must be zero or positive"));
            }
            let dur = || match f.duration_h {
                Some(d) if d.is_finite() && d > 0.0 => Ok(d),
                _ => Err(format!("{what}: needs a positive duration_h")),
            };
            let at = self.step_at(f.at_h);
            let ev = |step, op| FaultEvent {
                step,
                sat: f.sat,
                op,
                fault: i,
            };
            match f.action {
                // Carried out by the world's channel (`Scenario::link_windows`).
                FaultAction::Partition | FaultAction::Jam => {}
                FaultAction::Kill => v.push(ev(at, FaultOp::Kill)),
                FaultAction::Restart => v.push(ev(at, FaultOp::Restart)),
                FaultAction::Stop => {
                    let d = dur()?;
                    v.push(ev(at, FaultOp::Stop));
                    v.push(ev(self.step_at(f.at_h + d).max(at + 1), FaultOp::Cont));
                }
                FaultAction::Delay => {
                    let d = dur()?;
                    if !f.delay_ms.is_some_and(|x| x.is_finite() && x > 0.0) {
                        return Err(format!("{what}: needs a positive delay_ms"));
                    }
                    v.push(ev(at, FaultOp::DelayStart));
                    v.push(ev(self.step_at(f.at_h + d).max(at + 1), FaultOp::DelayEnd));
                }
            }
        }
        v.sort_by_key(|e| e.step);
        Ok(v)
    }

    /// How late (ms) agent `sat` answers the step at simulated time `t_s` (s since the
    /// start): the largest `delay_ms` of its delay faults whose window contains the
    /// step, 0 outside every window.
    pub fn delay_ms_at(&self, sat: usize, t_s: f64) -> f64 {
        let step = (t_s / self.sim.step_s).round() as u64;
        self.faults
            .iter()
            .filter(|f| f.sat == sat && f.action == FaultAction::Delay)
            .filter_map(|f| {
                let d = f.duration_h?;
                let from = self.step_at(f.at_h);
                let to = self.step_at(f.at_h + d).max(from + 1);
                (step >= from && step < to).then_some(f.delay_ms.unwrap_or(0.0))
            })
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod fault_tests {
    use super::*;

    #[test]
    fn fault_schedule_and_delay_windows() {
        let mut s = Scenario::from_file(
            std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../scenarios/ipm-350km-faults.toml"
            )),
            &[],
        )
        .unwrap();
        let v = s.fault_schedule(58).unwrap();
        let ops: Vec<(u64, usize, FaultOp)> = v.iter().map(|e| (e.step, e.sat, e.op)).collect();
        assert_eq!(
            ops,
            vec![
                (300, 5, FaultOp::Kill),
                (300, 17, FaultOp::Kill),
                (300, 40, FaultOp::Kill),
                (480, 23, FaultOp::Stop),
                (540, 23, FaultOp::Cont),
                (600, 17, FaultOp::Restart),
                (720, 31, FaultOp::DelayStart),
                (840, 31, FaultOp::DelayEnd),
            ]
        );
        assert_eq!(s.delay_ms_at(31, 12.0 * 3600.0), 600.0);
        assert_eq!(s.delay_ms_at(31, 14.0 * 3600.0 - 60.0), 600.0);
        assert_eq!(s.delay_ms_at(31, 14.0 * 3600.0), 0.0);
        assert_eq!(s.delay_ms_at(30, 13.0 * 3600.0), 0.0);
        assert!(s.fault_schedule(40).is_err());
        s.faults[3].duration_h = None;
        assert!(s.fault_schedule(58).is_err());
    }
}
