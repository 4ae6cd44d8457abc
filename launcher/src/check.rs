//! `skywriter check SCENARIO`: validate and summarize.

use msgs::scenario::{ControlLaw, Scenario};
use std::path::Path;

/// A one-screen summary of what a scenario would run.
pub fn summary(s: &Scenario) -> Result<String, msgs::scenario::ScenarioError> {
    let px = s.pixels()?;
    let (w, h) = model::image::bounding_box(&px);
    let what = match &s.image.pixels {
        Some(_) => format!("{} explicit pixels", px.len()),
        None => format!(
            "«{}», {} m spacing, letters {} px high",
            s.image.text, s.image.spacing_m, s.image.letter_height_px
        ),
    };
    let law = match s.control.law {
        ControlLaw::Off => "off (sails edge-on)".to_string(),
        l => format!(
            "{l:?} LQR, actuation {:?}, force mapping {:?}, threshold {} m, phase {:?}",
            s.control.actuation, s.control.force_mapping, s.control.threshold_m, s.control.phase
        )
        .to_lowercase(),
    };
    Ok(format!(
        "scenario   {}\n\
         satellites {}\n\
         image      {what}; {:.1} × {:.1} km (along × cross-track)\n\
         orbit      {} km circular, i = {}°, RAAN {}°, u0 = {}°, epoch {}\n\
         launch     every {} s at {} m/s along {:?} (σ {} m/s)\n\
         control    {law}\n\
         truth      gravity {:?}, atmosphere {:?} (F10.7 {}, F81 {}, Kp {}), aero {}\n\
         run        {} h, control step {} s, {:?} with {} s substeps\n\
         links      {}\n\
         faults     {}",
        s.name,
        px.len(),
        w / 1e3,
        h / 1e3,
        s.orbit.altitude_km,
        s.orbit.inclination_deg,
        s.orbit.raan_deg,
        s.orbit.arg_latitude_deg,
        s.orbit.epoch,
        s.launch.interval_s,
        s.launch.speed_mps,
        s.launch.direction,
        s.launch.speed_sigma_mps,
        s.earth.gravity,
        s.atmosphere.model,
        s.atmosphere.f107,
        s.atmosphere.f81,
        s.atmosphere.kp,
        s.satellite.aero,
        s.sim.duration_h,
        s.sim.step_s,
        s.sim.integrator,
        s.sim.substep_s,
        links(&s.links),
        s.faults.len(),
    ))
}

/// The `[links]` section in one line.
fn links(l: &msgs::links::Links) -> String {
    use msgs::links::LinkModel;
    if l.is_perfect() {
        return "all hear all, every step, perfectly (the thesis)".into();
    }
    let reach = match l.model {
        LinkModel::All => "any distance".to_string(),
        LinkModel::Range => format!("within {} m", l.range_m.unwrap_or(f64::NAN)),
    };
    let cap = if l.max_neighbors > 0 {
        format!(", the {} nearest", l.max_neighbors)
    } else {
        String::new()
    };
    format!(
        "{reach}{cap}; loss {}, latency {} step(s), broadcast every {} step(s)",
        l.loss, l.latency_steps, l.period_steps
    )
}

pub fn run(path: &Path, sets: &[String]) -> Result<(), String> {
    let s = Scenario::from_file(path, sets).map_err(|e| e.to_string())?;
    println!("{}", summary(&s).map_err(|e| e.to_string())?);
    Ok(())
}

/// `skywriter check SCENARIO --hosts HOSTS.toml`: which satellites run where, and
/// whether each host's daemon answers (Err when one does not).
pub fn hosts(path: &Path, sets: &[String], hosts: &Path) -> Result<(), String> {
    let s = Scenario::from_file(path, sets).map_err(|e| e.to_string())?;
    let n = s.satellites().map_err(|e| e.to_string())?;
    let pl = msgs::hosts::read(hosts, n)?;
    let local = pl.local_sats();
    println!(
        "hosts      {} on this machine{}",
        local.len(),
        if local.is_empty() {
            String::new()
        } else {
            format!(" ({})", ranges(&local))
        }
    );
    let mut down = Vec::new();
    for h in &pl.hosts {
        let state = match crate::hosts::probe(&h.connect, pl.zenoh_config.as_deref()) {
            Ok(t) => t,
            Err(e) => {
                down.push(h.name.clone());
                format!("NOT ANSWERING: {e}")
            }
        };
        println!(
            "           {} on {} at {}: satellites {}–{}: {state}",
            h.last + 1 - h.first,
            h.name,
            h.connect,
            h.first,
            h.last
        );
    }
    if down.is_empty() {
        Ok(())
    } else {
        Err(format!("{} did not answer", down.join(", ")))
    }
}

/// `0-3, 7, 9-12`.
fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if i == j {
            v[i].to_string()
        } else {
            format!("{}–{}", v[i], v[j])
        });
        i = j + 1;
    }
    out.join(", ")
}
