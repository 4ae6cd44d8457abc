//! Real-sail plots and tables (docs/sailing.md): runs the sailing scenarios in
//! this process (world core + one controller per satellite, like `skywriter run
//! --in-process`), then draws with `launcher::report::plots`:
//!
//! * `sailing_tradeoff.png` — time to image against altitude lost, one point per
//!   setting, with the altitude budget's floors;
//! * `sailing_lift_phasing.png` — commanded cross-track acceleration against −ė_y for
//!   three satellites of the best 350 km run (in phase: the lift builds amplitude);
//! * `sailing_altitude.png` — mean altitude over time of the best runs.
//!
//! Usage (from the workspace root; tools/sailing_plots.sh):
//! `cargo run --release -p launcher --example sailing_plots -- OUT_DIR`.
//! Prints the trade-off points as a markdown table on stdout.

use agent::Controller;
use launcher::report::plots::{self, AltitudeRun, PhasingSeries, TradePoint};
use msgs::{Command, Scenario};
use plotters::prelude::*;
use rayon::prelude::*;
use world::Simulation;

/// What one run gives the plots.
struct Run {
    summary: serde_json::Value,
    t_h: Vec<f64>,
    alt_km: Vec<f64>,
    build_end_h: Option<f64>,
    phasing: Vec<PhasingSeries>,
}

fn run(path: &str, sets: &[&str], watch: &[usize]) -> Run {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let s =
        Scenario::from_file(std::path::Path::new(path), &sets).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(&s).expect("scenario");
    let mut agents: Vec<Controller> = (0..sim.satellites())
        .map(|k| Controller::from_scenario(&s, k, sim.pixels.clone()))
        .collect();
    let mut phasing: Vec<PhasingSeries> = watch
        .iter()
        .map(|k| PhasingSeries {
            label: format!("satellite {k}"),
            t_h: vec![],
            ay: vec![],
            ey_dot: vec![],
        })
        .collect();
    let mut build_end_h = None;
    let t0 = std::time::Instant::now();
    while !sim.done() {
        let est = sim.estimates();
        let cmds: Vec<Option<Command>> = agents
            .iter_mut()
            .zip(&est)
            .map(|(a, e)| e.as_ref().map(|e| a.command(e)))
            .collect();
        if build_end_h.is_none() && agents[0].sailing.built {
            build_end_h = Some(sim.t() / 3600.0);
        }
        for (p, &k) in phasing.iter_mut().zip(watch) {
            if let Some(c) = &cmds[k] {
                p.t_h.push(sim.t() / 3600.0);
                p.ay.push(c.force.y);
                p.ey_dot.push(agents[k].sailing.last.error_v.y);
            }
        }
        sim.step_with(&cmds);
    }
    sim.finish();
    let summary = world::rundir::summary(
        &sim,
        "in-process",
        t0.elapsed().as_secs_f64(),
        serde_json::Value::Null,
        0,
        serde_json::json!([]),
    );
    Run {
        summary,
        t_h: sim.records.iter().map(|r| r.t_s / 3600.0).collect(),
        alt_km: sim.records.iter().map(|r| r.alt_mean_km).collect(),
        build_end_h,
        phasing,
    }
}

/// `probe SCENARIO [KEY=VALUE]...`: one run with an hourly trace of the controller's
/// state (what the tables of docs/sailing.md are read from when a run is analysed).
fn probe(path: &str, sets: &[String]) {
    let s = Scenario::from_file(std::path::Path::new(path), sets).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(&s).expect("scenario");
    let n = sim.satellites();
    let mut agents: Vec<Controller> = (0..n)
        .map(|k| Controller::from_scenario(&s, k, sim.pixels.clone()))
        .collect();
    let per_h = (3600.0 / s.sim.step_s).round() as u64;
    let mut build_end: Option<(f64, f64, f64)> = None;
    let t0 = std::time::Instant::now();
    println!("   t_h  alt_km  inplace  p90_m  swarm_q  lifting  D/k   drag_dv  lift_dv  spent");
    while !sim.done() {
        let est = sim.estimates();
        let cmds: Vec<Option<Command>> = agents
            .iter_mut()
            .zip(&est)
            .map(|(a, e)| e.as_ref().map(|e| a.command(e)))
            .collect();
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
        if build_end.is_none() && agents[0].sailing.built {
            build_end = Some((
                sim.t() / 3600.0,
                sim.records.last().map(|r| r.alt_mean_km).unwrap_or(0.0),
                mean(&sim.dv_drag),
            ));
        }
        if std::env::var("PROBE_SATS").is_ok() && sim.step.is_multiple_of(per_h * 4) {
            // In-plane HCW constants of every satellite's error: δa = 2C1, ellipse b, x_c = C4.
            let mut rows: Vec<(f64, usize, f64, f64, f64, f64, bool)> = agents
                .iter()
                .map(|a| {
                    let d = a.sailing.last;
                    let w = sim.clock.omega0;
                    let (p, v) = (d.error_p, d.error_v);
                    let c1 = v.x / w + 2.0 * p.z;
                    let b = (v.z / w).hypot(-2.0 * v.x / w - 3.0 * p.z);
                    let c4 = p.x - 2.0 * v.z / w;
                    (p.x.hypot(p.y), a.sat, 2.0 * c1, b, c4, d.amp_y, d.lifting)
                })
                .collect();
            rows.sort_by(|a, b| b.0.total_cmp(&a.0));
            for r in rows.iter().take(4) {
                println!(
                    "      sat {:2} plane {:6.0} da {:6.0} b {:6.0} xc {:7.0} A {:5.0} lifting {}",
                    r.1, r.0, r.2, r.3, r.4, r.5, r.6
                );
            }
        }
        if sim.step.is_multiple_of(per_h) {
            let r = sim.records.last();
            let d = agents[0].sailing.last;
            println!(
                "{:6.1} {:7.1} {:7.2} {:6.0} {:7.0} {:7} {:6.3} {:7.2} {:7.2} {:6.1}",
                sim.t() / 3600.0,
                r.map(|r| r.alt_mean_km).unwrap_or(0.0),
                r.map(|r| r.image.in_place_frac).unwrap_or(0.0),
                r.map(|r| r.image.plane_p90_m).unwrap_or(0.0),
                d.swarm_amp_q,
                agents.iter().filter(|a| a.sailing.last.lifting).count(),
                d.swarm_drag,
                mean(&sim.dv_drag),
                mean(&sim.dv_lift),
                d.spent_km,
            );
        }
        sim.step_with(&cmds);
    }
    sim.finish();
    let sm = world::rundir::summary(
        &sim,
        "in-process",
        t0.elapsed().as_secs_f64(),
        serde_json::Value::Null,
        0,
        serde_json::json!([]),
    );
    let lost =
        f(&sm["altitude_start_km"]).unwrap_or(0.0) - f(&sm["altitude_end_km"]).unwrap_or(0.0);
    println!(
        "image_formed_h {:?} converged_h {:?} in_place {:.2} lost {:.1} km dv_drag {:.2} dv_lift {:.2} build_end {:?} reentry {:?}",
        f(&sm["image_formed_h"]),
        f(&sm["converged_h"]),
        f(&sm["final_in_place_frac"]).unwrap_or(0.0),
        lost,
        f(&sm["dv_drag_mps"]["mean"]).unwrap_or(0.0),
        f(&sm["dv_lift_mps"]["mean"]).unwrap_or(0.0),
        build_end,
        f(&sm["reentry_h"]),
    );
}

/// One point of the front: a setting, its run, and the budget's prediction.
struct FrontRow {
    group: &'static str,
    scenario: &'static str,
    sets: Vec<String>,
}

/// `front OUT_DIR`: every controller and setting tried, run in parallel, as
/// `sailing_front.png` (time to image against altitude lost, floors and the continuous
/// prediction as lines) and a markdown table on stdout.
/// What the arc law alone can do for a scenario's image, orbit and air
/// (`agent::build_cost`): a lower bound on the altitude of any run of the phased scheme
/// with the uniform launch (docs/sailing.md, "How far the law itself is from 85 km").
struct LawBound {
    name: String,
    /// The build's quantile, its amplitude there, and the amplitude to build, m.
    quantile: f64,
    amp_q_m: f64,
    amp_m: f64,
    build_tol_m: f64,
    /// The swarm's mean radius over the first orbit (m) and k there (m/s²).
    a0_m: f64,
    k0: f64,
    /// (price, 2D/E, build h, altitude km of the law alone, then the same with the
    /// in-plane ellipse made alongside) at constant prices.
    rows: Vec<(f64, f64, f64, f64, f64, f64)>,
    /// With the in-plane ellipse: the scenario's price, build h and km; the best
    /// schedule π0 → π1 (f^γ) no slower, its km.
    at: (f64, f64, f64),
    schedule: (f64, f64, f64, f64),
    /// The in-plane ellipse of the quantile's pixel, km of altitude.
    inplane_km: f64,
}

/// Prices of the bound's table (and of its curve on the front).
const BOUND_PRICES: [f64; 11] = [
    0.10, 0.11, 0.12, 0.125, 0.13, 0.135, 0.14, 0.145, 0.15, 0.155, 0.16,
];

fn law_bound(path: &str, sets: &[String]) -> LawBound {
    use agent::arcs::ArcTable;
    use agent::build_cost::{build_cost, Build};
    use model::aero::AeroCoeffs;
    use model::V3;
    let s = Scenario::from_file(std::path::Path::new(path), sets).unwrap_or_else(|e| panic!("{e}"));
    let mut sim = Simulation::new(&s).expect("scenario");
    let table = ArcTable::new(&AeroCoeffs {
        epsilon: s.satellite.epsilon,
        eta: s.satellite.eta,
    });
    let sc = &s.control.sailing;
    // Amplitudes to build: each pixel's distance from the image centre (the uniform
    // launch starts every satellite at the carrier's out-of-plane state).
    let px = &sim.pixels;
    let n = px.len() as f64;
    let (cx, cy) = px
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let mut amps: Vec<f64> = px.iter().map(|p| (p[0] - cx).hypot(p[1] - cy)).collect();
    amps.sort_by(f64::total_cmp);
    let q = sc.build_quantile.clamp(0.0, 1.0) * (amps.len() - 1) as f64;
    let (lo, hi) = (q.floor() as usize, q.ceil() as usize);
    let amp_q = amps[lo] + (amps[hi] - amps[lo]) * (q - lo as f64);
    let amp = (amp_q - sc.build_tol_m).max(0.0);
    // Orbit-mean authority k(a) = <ρ |v_air|²> S/m over a circular orbit of radius a in
    // the scenario's plane, at mid-run (the Sun's position and the day of the year).
    let df = s.density_field();
    let slow = df.slow_terms(0.5 * s.sim.duration_h * 3600.0);
    let (inc, raan) = (
        s.orbit.inclination_deg.to_radians(),
        s.orbit.raan_deg.to_radians(),
    );
    let mu = s.earth.mu;
    let rot = s
        .earth
        .rotating_atmosphere
        .then_some(s.earth.rotation_rad_s);
    let aom = s.satellite.sail_area_m2 / s.satellite.mass_kg;
    let authority = |a: f64| {
        let m = 72;
        let vc = (mu / a).sqrt();
        (0..m)
            .map(|i| {
                let u = (i as f64 + 0.5) / m as f64 * std::f64::consts::TAU;
                let (su, cu, si, ci, so, co) = (
                    u.sin(),
                    u.cos(),
                    inc.sin(),
                    inc.cos(),
                    raan.sin(),
                    raan.cos(),
                );
                let r = a * V3::new(cu * co - su * ci * so, cu * so + su * ci * co, su * si);
                let v = vc * V3::new(-su * co - cu * ci * so, -su * so + cu * ci * co, cu * si);
                let va = match rot {
                    Some(w) => v - V3::new(-w * r.y, w * r.x, 0.0),
                    None => v,
                };
                df.density(&slow, &r) * va.norm_squared() * aom
            })
            .sum::<f64>()
            / m as f64
    };
    let omega = |a: f64| (mu / (a * a * a)).sqrt();
    // The start: the swarm's mean radius over the first orbit, sails edge-on (the
    // osculating circular orbit of the carrier is not the mean one under J2).
    let orbit_steps = (std::f64::consts::TAU / sim.clock.omega0 / s.sim.step_s).ceil() as u64;
    let idle = vec![None; sim.satellites()];
    for _ in 0..orbit_steps {
        sim.step_with(&idle);
    }
    let a0 = sim.truth.iter().map(|(_, _, c)| c.r.norm()).sum::<f64>() / sim.truth.len() as f64;
    // The in-plane part: a pixel at distance A from the centre moves on a circle in the
    // sky, so its in-plane reference is the HCW ellipse of radial amplitude A/2. A
    // tangential Δv makes radial amplitude 2Δv/n and costs 2Δv/n of semimajor axis
    // (Gauss), so drag alone — the arcs are a quarter orbit from where it is needed —
    // spends A/2 of altitude on it, made alongside the out-of-plane amplitude.
    let inplane = amp_q / 2.0;
    let extra = if amp > 0.0 { inplane / amp } else { 0.0 };
    let build = |parts: usize, extra: f64| Build {
        amplitude_m: amp,
        parts,
        a0,
        extra,
    };
    let cost = |parts: usize, f: &dyn Fn(f64) -> f64| {
        build_cost(&table, &build(parts, extra), f, authority, omega)
    };
    let law_only =
        |f: &dyn Fn(f64) -> f64| build_cost(&table, &build(400, 0.0), f, authority, omega);
    let rows = BOUND_PRICES
        .iter()
        .map(|&p| {
            let (d, e) = table.means(p);
            let (c, l) = (cost(400, &|_| p), law_only(&|_| p));
            (
                p,
                2.0 * d / e,
                l.time_s / 3600.0,
                l.altitude_lost_m / 1e3,
                c.time_s / 3600.0,
                c.altitude_lost_m / 1e3,
            )
        })
        .collect();
    // The best schedule π(f) = π0 + (π1 − π0) f^γ no slower than the scenario's price:
    // searched with 100 parts (the midpoint rule's error is O(1/n²)), evaluated with 400.
    let at = sc.price;
    let reference = cost(400, &|_| at);
    let limit = cost(100, &|_| at).time_s;
    let found = (0..=40)
        .into_par_iter()
        .flat_map_iter(|i0| {
            (0..=40).flat_map(move |i1| [0.5, 1.0, 2.0, 3.0].map(move |g| (i0, i1, g)))
        })
        .filter_map(|(i0, i1, g)| {
            let p0 = 0.06 + 0.0025 * i0 as f64;
            let p1 = (0.06 + 0.0025 * i1 as f64).min(table.best_ld - 1e-3);
            let c = cost(100, &|f: f64| p0 + (p1 - p0) * f.powf(g));
            (c.time_s <= limit).then_some((c.altitude_lost_m, p0, p1, g))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let schedule = found.map_or(
        (at, at, 1.0, reference.altitude_lost_m / 1e3),
        |(_, p0, p1, g)| {
            let c = cost(400, &|f: f64| p0 + (p1 - p0) * f.powf(g));
            (p0, p1, g, c.altitude_lost_m / 1e3)
        },
    );
    LawBound {
        name: s.name.clone(),
        quantile: sc.build_quantile,
        amp_q_m: amp_q,
        amp_m: amp,
        build_tol_m: sc.build_tol_m,
        a0_m: a0,
        k0: authority(a0),
        rows,
        at: (
            at,
            reference.time_s / 3600.0,
            reference.altitude_lost_m / 1e3,
        ),
        schedule,
        inplane_km: inplane / 1e3,
    }
}

/// `budget SCENARIO [KEY=VALUE…]`: prints [`law_bound`] as markdown.
fn budget(path: &str, sets: &[String]) {
    let b = law_bound(path, sets);
    println!(
        "{}: amplitude to build {:.0} m ({:.0}th percentile {:.0} m − build_tol_m {:.0} m); mean radius {:.1} km, k there {:.3e} m/s²",
        b.name,
        b.amp_m,
        100.0 * b.quantile,
        b.amp_q_m,
        b.build_tol_m,
        b.a0_m / 1e3,
        b.k0
    );
    println!("| price | 2D/E km per km | law alone: build h | km | with the in-plane ellipse: build h | km |\n|---|---|---|---|---|---|");
    for (p, c, h, km, hi, kmi) in &b.rows {
        println!("| {p} | {c:.2} | {h:.2} | {km:.1} | {hi:.2} | {kmi:.1} |");
    }
    let (p0, p1, g, km) = b.schedule;
    println!(
        "with the in-plane ellipse, price {}: {:.2} h, {:.2} km; best schedule in {:.2} h: π {p0:.4} → {p1:.4} (f^{g}) for {km:.2} km ({:+.2} km)",
        b.at.0,
        b.at.1,
        b.at.2,
        b.at.1,
        km - b.at.2
    );
    println!(
        "in-plane ellipse of the {:.0}th-percentile pixel: {:.2} km of altitude (A/2)",
        100.0 * b.quantile,
        b.inplane_km
    );
}

fn front(out: &std::path::Path) {
    let b350 = "scenarios/ipm-350km-best.toml";
    let f350 = "scenarios/ipm-350km-floor.toml";
    let f300 = "scenarios/ipm-300km-floor.toml";
    let b300 = "scenarios/ipm-300km-best.toml";
    let w = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let mut rows: Vec<FrontRow> = vec![
        FrontRow {
            group: "350 km thesis LQR (force / real sails)",
            scenario: "scenarios/ipm-350km.toml",
            sets: w(&[]),
        },
        FrontRow {
            group: "350 km thesis LQR (force / real sails)",
            scenario: "scenarios/ipm-350km-physical.toml",
            sets: w(&[]),
        },
    ];
    for (sets, g) in [
        (w(&[]), "350 km reactive (ipm-350km-best), uniform"),
        (
            w(&["control.sailing.arc_deg=45"]),
            "350 km reactive (ipm-350km-best), uniform",
        ),
        (
            w(&[
                "control.sailing.arc_deg=45",
                "control.sailing.margin_drag=0.02",
            ]),
            "350 km reactive (ipm-350km-best), uniform",
        ),
        (w(&["launch.plan=seeded"]), "350 km reactive, seeded"),
        (
            w(&["launch.plan=seeded", "control.sailing.arc_deg=45"]),
            "350 km reactive, seeded",
        ),
    ] {
        rows.push(FrontRow {
            group: g,
            scenario: b350,
            sets,
        });
    }
    // 350 km with the first floor settings (lift hysteresis at 100 m, the LQR's ±0.35,
    // the fixed hold cap): the price sweep.
    let first350 = [
        "control.sailing.lift_tol_m=100",
        "control.sailing.max_differential=0.35",
        "control.sailing.hold_full_m=0",
    ];
    for price in ["0.06", "0.08", "0.10", "0.11", "0.12", "0.13"] {
        let mut sets = w(&first350);
        sets.extend(w(&[
            "launch.plan=uniform",
            &format!("control.sailing.price={price}"),
        ]));
        rows.push(FrontRow {
            group: "350 km phased, uniform",
            scenario: f350,
            sets,
        });
        let mut sets = w(&first350);
        sets.push(format!("control.sailing.price={price}"));
        rows.push(FrontRow {
            group: "350 km phased, seeded",
            scenario: f350,
            sets,
        });
    }
    // ipm-350km-floor as shipped (lift stop at 350 m, LQR ±0.15, adaptive hold), both
    // launches, prices and margin 0.
    for (launch, g) in [
        (
            "launch.plan=uniform",
            "350 km phased + lift stop + adaptive hold, uniform",
        ),
        (
            "launch.plan=seeded",
            "350 km phased + lift stop + adaptive hold, seeded (ipm-350km-floor)",
        ),
    ] {
        for extra in [
            "control.sailing.price=0.10",
            "control.sailing.price=0.12",
            "control.sailing.price=0.13",
            "control.sailing.margin_drag=0",
        ] {
            rows.push(FrontRow {
                group: g,
                scenario: f350,
                sets: w(&[launch, extra]),
            });
        }
    }
    // Inside the arcs the builders' trim only adds drag (`arc_trim_down = 0`).
    for (launch, g) in [
        (
            "launch.plan=uniform",
            "350 km phased + arcs trim only up, uniform",
        ),
        (
            "launch.plan=seeded",
            "350 km phased + arcs trim only up, seeded",
        ),
    ] {
        for price in ["control.sailing.price=0.13", "control.sailing.price=0.14"] {
            rows.push(FrontRow {
                group: g,
                scenario: f350,
                sets: w(&[launch, "control.sailing.arc_trim_down=0", price]),
            });
        }
    }
    rows.push(FrontRow {
        group: "300 km reactive (ipm-300km-best)",
        scenario: b300,
        sets: w(&[]),
    });
    // 300 km with the first floor settings (lift hysteresis at 100 m, the LQR's ±0.35):
    // the price, then the hold and the in-plane trims at 0.13, none of which moves the
    // altitude by more than 2 km.
    let first = [
        "control.sailing.lift_tol_m=100",
        "control.sailing.max_differential=0.35",
        "control.sailing.hold_full_m=0",
    ];
    for price in ["0.10", "0.12", "0.13", "0.14", "0.145"] {
        let mut sets = w(&first);
        sets.push(format!("control.sailing.price={price}"));
        rows.push(FrontRow {
            group: "300 km phased, seeded",
            scenario: f300,
            sets,
        });
    }
    for set in [
        "control.sailing.hold_max_mps2=1e-5",
        "control.sailing.max_differential=0.1",
        "control.sailing.lifter_trim=0.08",
        "control.sailing.build_quantile=0.8",
    ] {
        let mut sets = w(&first);
        sets.extend(w(&["control.sailing.price=0.13", set]));
        rows.push(FrontRow {
            group: "300 km phased, seeded",
            scenario: f300,
            sets,
        });
    }
    // Price 0.14, lift hysteresis at 350 m, LQR ±0.15, the fixed hold cap (the scenario
    // of the last session), and its neighbours.
    for set in [
        None,
        Some("control.sailing.lift_tol_m=300"),
        Some("control.sailing.max_differential=0.2"),
        Some("control.sailing.price=0.13"),
    ] {
        let mut sets = w(&["control.sailing.hold_full_m=0"]);
        sets.extend(set.map(String::from));
        rows.push(FrontRow {
            group: "300 km phased, seeded",
            scenario: f300,
            sets,
        });
    }
    // The scenario as shipped (the same with the adaptive hold), and its neighbours.
    for sets in [
        w(&[]),
        w(&["control.sailing.hold_full_m=200"]),
        w(&["control.sailing.hold_full_m=500"]),
        w(&["control.sailing.hold_min_mps2=1e-5"]),
        w(&["control.sailing.price=0.13"]),
        w(&["control.sailing.arc_trim_down=0"]),
        w(&["atmosphere.f107=130", "atmosphere.f81=130"]),
        w(&["atmosphere.f107=170", "atmosphere.f81=170"]),
    ] {
        rows.push(FrontRow {
            group: "300 km phased + adaptive hold, seeded (ipm-300km-floor)",
            scenario: f300,
            sets,
        });
    }
    // The builders' in-plane trim flown only partly between the arcs (`coast_trim`;
    // after the 300 km rows, so that the groups above keep their colours).
    for (launch, g, sets) in [
        (
            "launch.plan=uniform",
            "350 km phased + coast_trim, uniform",
            ["0", "0", "0.12"],
        ),
        (
            "launch.plan=uniform",
            "350 km phased + coast_trim, uniform",
            ["0", "0", "0.13"],
        ),
        (
            "launch.plan=uniform",
            "350 km phased + coast_trim, uniform",
            ["0.3", "0.02", "0.13"],
        ),
        (
            "launch.plan=uniform",
            "350 km phased + coast_trim, uniform",
            ["0.5", "0.01", "0.13"],
        ),
        (
            "launch.plan=uniform",
            "350 km phased + coast_trim, uniform",
            ["0.6", "0.02", "0.12"],
        ),
        (
            "launch.plan=seeded",
            "350 km phased + coast_trim, seeded",
            ["0", "0.02", "0.13"],
        ),
        (
            "launch.plan=seeded",
            "350 km phased + coast_trim, seeded",
            ["0.5", "0.02", "0.13"],
        ),
    ] {
        rows.push(FrontRow {
            group: g,
            scenario: f350,
            sets: vec![
                launch.to_string(),
                format!("control.sailing.coast_trim={}", sets[0]),
                format!("control.sailing.margin_drag={}", sets[1]),
                format!("control.sailing.price={}", sets[2]),
            ],
        });
    }
    // The in-plane ellipse steered by the radial part of the lift (`radial_tilt`: a
    // builder's lift turned, θ kept; `radial_damp`: the lift not wanted cross-track
    // against ż), after the groups above so that they keep their colours.
    let tilt = |c: &str, m: &str, p: &str, rw: &str, damp: bool| {
        let mut v = w(&[
            &format!("control.sailing.coast_trim={c}"),
            &format!("control.sailing.margin_drag={m}"),
            &format!("control.sailing.price={p}"),
            "control.sailing.radial_tilt=true",
            &format!("control.sailing.radial_weight={rw}"),
        ]);
        if damp {
            v.push("control.sailing.radial_damp=true".into());
        }
        v
    };
    let mut lt = tilt("0", "0", "0.12", "0.2", true);
    lt.push("control.sailing.lifter_trim=0.25".into());
    for (launch, g, sets) in [
        (
            "uniform",
            "350 km phased + radial tilt / damp, uniform",
            tilt("0.3", "0.02", "0.13", "0.1", true),
        ),
        (
            "uniform",
            "350 km phased + radial tilt / damp, uniform",
            tilt("0.3", "0.02", "0.13", "0.2", true),
        ),
        (
            "uniform",
            "350 km phased + radial tilt / damp, uniform",
            tilt("0", "0", "0.125", "0.5", false),
        ),
        ("uniform", "350 km phased + radial tilt / damp, uniform", lt),
        (
            "uniform",
            "350 km phased + radial tilt / damp, uniform",
            w(&["control.sailing.radial_damp=true"]),
        ),
        (
            "seeded",
            "350 km phased + radial tilt / damp, seeded",
            tilt("0.5", "0.02", "0.13", "0.1", true),
        ),
        (
            "seeded",
            "350 km phased + radial tilt / damp, seeded",
            w(&["control.sailing.radial_damp=true"]),
        ),
        // The arcs skewed by a small in-plane price (docs/sailing.md, "How far the law
        // itself is from 85 km").
        (
            "seeded",
            "350 km phased + arcs skewed (trim_weight)",
            w(&["control.sailing.trim_weight=0.002"]),
        ),
        (
            "seeded",
            "350 km phased + arcs skewed (trim_weight)",
            w(&["control.sailing.trim_weight=0.01"]),
        ),
        (
            "uniform",
            "350 km phased + arcs skewed (trim_weight)",
            tilt("0.3", "0.02", "0.13", "0.1", true)
                .into_iter()
                .chain(w(&["control.sailing.trim_weight=0.002"]))
                .collect(),
        ),
    ] {
        let mut v = vec![format!("launch.plan={launch}")];
        v.extend(sets);
        rows.push(FrontRow {
            group: g,
            scenario: f350,
            sets: v,
        });
    }
    let done: Vec<(TradePoint, String)> = rows
        .par_iter()
        .map(|r| {
            // The runner of `skywriter run --in-process` (one thread: the rows run in
            // parallel), so that every row is what its command gives.
            let sc = Scenario::from_file(std::path::Path::new(r.scenario), &r.sets)
                .unwrap_or_else(|e| panic!("{e}"));
            let t0 = std::time::Instant::now();
            let sim = launcher::inprocess::run(&sc, 1, &mut |_, _, _| {}).expect("run");
            let summary = world::rundir::summary(
                &sim,
                "in-process",
                t0.elapsed().as_secs_f64(),
                serde_json::Value::Null,
                0,
                serde_json::json!([]),
            );
            let s = &summary;
            let lost =
                f(&s["altitude_start_km"]).unwrap_or(0.0) - f(&s["altitude_end_km"]).unwrap_or(0.0);
            let image_h = if s["reentry_h"].is_null() { f(&s["image_formed_h"]) } else { None };
            let row = format!(
                "| {} | `skywriter run {} --in-process{}` | {} | {:.1} | {:.2} | {:.1} | {:.1} | {} |",
                r.group,
                r.scenario,
                r.sets.iter().map(|x| format!(" --set {x}")).collect::<String>(),
                image_h.map(|v| format!("{v:.2}")).unwrap_or("—".into()),
                lost,
                f(&s["final_in_place_frac"]).unwrap_or(0.0),
                f(&s["dv_drag_mps"]["mean"]).unwrap_or(0.0),
                f(&s["dv_lift_mps"]["mean"]).unwrap_or(0.0),
                f(&s["reentry_h"]).map(|v| format!("{v:.1}")).unwrap_or("—".into()),
            );
            (TradePoint { group: r.group.to_string(), alt_lost_km: lost, image_h }, row)
        })
        .collect();
    println!("| setting | command | image_formed_h | lost km | in place at 40 h | Δv_drag m/s | Δv_lift m/s | re-entry h |");
    println!("|---|---|---|---|---|---|---|---|");
    for (_, row) in &done {
        println!("{row}");
    }
    let points: Vec<TradePoint> = done.into_iter().map(|d| d.0).collect();
    let png = out.join("sailing_front.png");
    let root = BitMapBackend::new(&png, (1000, 640)).into_drawing_area();
    // The law's own bound for the uniform launch at 350 km (the in-plane ellipse can be
    // had from skewed arcs at second-order cost, so it is not part of the bound).
    let bound = law_bound(
        "scenarios/ipm-350km-floor.toml",
        &["launch.plan=uniform".into()],
    );
    let curve: Vec<(f64, f64)> = bound.rows.iter().map(|r| (r.3, r.2)).collect();
    draw_front(&root, &points, &curve).expect("plot");
    root.present().expect("png");
    eprintln!("wrote {}", png.display());
}

/// The front plot: points per group (hollow at the top: no image in 40 h), the impulsive
/// floors and the continuous best-L/D predictions of both launches as vertical lines.
fn draw_front<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    points: &[TradePoint],
    bound: &[(f64, f64)],
) -> Result<(), String> {
    let er = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(er)?;
    let (x0, x1, top) = (0.0, 170.0, 44.0);
    let mut ch = ChartBuilder::on(root)
        .caption(
            "«ИПМ», real sails: time to image vs altitude lost, every setting tried (40 h runs)",
            (plots::FONT, 19),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, 0.0..top)
        .map_err(er)?;
    ch.configure_mesh()
        .x_desc("altitude lost, first-orbit mean − last-orbit mean (km)")
        .y_desc("image_formed_h (h)")
        .light_line_style(WHITE)
        .draw()
        .map_err(er)?;
    // docs/sailing.md "Budget": 90th-percentile amplitude to build 6.6 km (uniform) and
    // 5.8 km (seeded) minus the 0.3 km tolerance; 12.07 km per km impulsive at best L/D,
    // 18.96 km per km continuous bang-bang at best L/D.
    let lines = [
        (
            76.4,
            "floor, uniform launch (impulsive, best L/D): 76 km",
            BLACK,
            false,
        ),
        (
            66.9,
            "floor, seeded launch: 67 km",
            RGBColor(120, 120, 120),
            false,
        ),
        (
            120.0,
            "continuous best-L/D prediction, uniform: 120 km",
            BLACK,
            true,
        ),
        (
            105.0,
            "continuous prediction, seeded: 105 km",
            RGBColor(120, 120, 120),
            true,
        ),
        // 300 km, seeded: ≈ 5.3 km to build (the controller's quantile after separation).
        (
            64.0,
            "300 km seeded: floor 64 km",
            RGBColor(44, 160, 44),
            false,
        ),
        (
            100.0,
            "300 km seeded: continuous prediction 100 km",
            RGBColor(44, 160, 44),
            true,
        ),
    ];
    for (x, label, col, dashed) in lines {
        let pts: Vec<(f64, f64)> = if dashed {
            (0..40)
                .filter(|i| i % 2 == 0)
                .flat_map(|i| [(x, i as f64 * top / 40.0), (x, (i + 1) as f64 * top / 40.0)])
                .collect()
        } else {
            vec![(x, 0.0), (x, top)]
        };
        let style = ShapeStyle::from(&col).stroke_width(2);
        if dashed {
            for seg in pts.chunks(2) {
                ch.draw_series(LineSeries::new(seg.to_vec(), style))
                    .map_err(er)?;
            }
            ch.draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(er)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 7, y)], col.stroke_width(2))
                });
        } else {
            ch.draw_series(LineSeries::new(pts, style))
                .map_err(er)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                });
        }
    }
    // Build time against altitude of the arc law alone at constant prices (`budget`): no
    // uniform-launch run can lie left of it.
    let bcol = RGBColor(60, 60, 60);
    let inside: Vec<(f64, f64)> = bound.iter().copied().filter(|p| p.1 <= top).collect();
    ch.draw_series(LineSeries::new(inside.clone(), bcol.stroke_width(2)))
        .map_err(er)?
        .label("bound, uniform 350 km: the arc law alone (build time)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], bcol.stroke_width(2)));
    ch.draw_series(
        inside
            .iter()
            .map(|&c| Cross::new(c, 4, bcol.stroke_width(2))),
    )
    .map_err(er)?;
    ch.draw_series(LineSeries::new(
        vec![(x0, 40.0), (x1, 40.0)],
        RGBColor(150, 150, 150),
    ))
    .map_err(er)?;
    // The targets: ≤ 85 km within 40 h (350 km) and within 20 h (300 km).
    for (h, label, col) in [
        (
            40.0,
            "target 350 km: ≤ 85 km, ≤ 40 h",
            RGBColor(255, 127, 14),
        ),
        (
            20.0,
            "target 300 km: ≤ 85 km, ≤ 20 h",
            RGBColor(44, 160, 44),
        ),
    ] {
        ch.draw_series(LineSeries::new(
            vec![(x0, h), (85.0, h), (85.0, 0.0)],
            ShapeStyle::from(&col).stroke_width(1),
        ))
        .map_err(er)?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(1)));
    }
    // In the order the groups first appear; the new settings' 300 km group takes the
    // 300 km target's green, the shipped 350 km one black.
    let colors = [
        RGBColor(120, 120, 120),
        RGBColor(31, 119, 180),
        RGBColor(23, 190, 207),
        RGBColor(214, 39, 40),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(0, 0, 0),
        RGBColor(188, 189, 34),
        RGBColor(23, 75, 130),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(44, 160, 44),
        RGBColor(200, 0, 120),
        RGBColor(0, 120, 110),
        RGBColor(255, 170, 0),
        RGBColor(90, 60, 200),
        RGBColor(128, 0, 0),
    ];
    let mut groups: Vec<&str> = Vec::new();
    for p in points {
        if !groups.contains(&p.group.as_str()) {
            groups.push(&p.group);
        }
    }
    for (gi, g) in groups.iter().enumerate() {
        let col = colors[gi % colors.len()];
        let formed: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.group == *g)
            .filter_map(|p| p.image_h.map(|h| (p.alt_lost_km, h)))
            .collect();
        let missed: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.group == *g && p.image_h.is_none())
            .map(|p| (p.alt_lost_km.min(x1 - 1.0), 42.0))
            .collect();
        ch.draw_series(formed.iter().map(|&c| Circle::new(c, 6, col.filled())))
            .map_err(er)?
            .label(g.to_string())
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, col.filled()));
        ch.draw_series(
            missed
                .iter()
                .map(|&c| Circle::new(c, 6, col.stroke_width(2))),
        )
        .map_err(er)?;
    }
    ch.draw_series(std::iter::once(Text::new(
        "hollow, at the top: no image within 40 h",
        (2.0, 41.0),
        (plots::FONT, 13)
            .into_font()
            .color(&RGBColor(110, 110, 110)),
    )))
    .map_err(er)?;
    ch.configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font((plots::FONT, 11))
        .draw()
        .map_err(er)?;
    Ok(())
}

fn f(v: &serde_json::Value) -> Option<f64> {
    v.as_f64()
}

/// The report's embedded font (plotters' `ab_glyph` text has no system fonts).
static FONT_BYTES: &[u8] = include_bytes!("../../report/assets/DejaVuSans.ttf");

fn main() {
    for style in [FontStyle::Normal, FontStyle::Bold] {
        if plotters::style::register_font(plots::FONT, style, FONT_BYTES).is_err() {
            panic!("embedded font DejaVuSans.ttf is not a valid font");
        }
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("probe") && args.len() >= 2 {
        probe(&args[1], &args[2..]);
        return;
    }
    if args.first().map(String::as_str) == Some("budget") && args.len() >= 2 {
        budget(&args[1], &args[2..]);
        return;
    }
    if args.first().map(String::as_str) == Some("front") {
        let out =
            std::path::PathBuf::from(args.get(1).cloned().unwrap_or_else(|| "docs/img".into()));
        std::fs::create_dir_all(&out).expect("output directory");
        front(&out);
        return;
    }
    let out = std::path::PathBuf::from(args.first().cloned().unwrap_or_else(|| "docs/img".into()));
    std::fs::create_dir_all(&out).expect("output directory");
    let b350 = "scenarios/ipm-350km-best.toml";
    let b300 = "scenarios/ipm-300km-best.toml";
    let seeded = "launch.plan=seeded";
    // (group, scenario, --set values)
    let mut settings: Vec<(&str, &str, Vec<String>)> = Vec::new();
    let with = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    for b in ["90", "110", "125", "140", "160"] {
        settings.push((
            "350 km, θ 32°, continuous",
            b350,
            with(&[&format!("control.sailing.budget_km={b}")]),
        ));
    }
    for b in ["120", "140"] {
        settings.push((
            "350 km, arcs ±45°",
            b350,
            with(&[
                &format!("control.sailing.budget_km={b}"),
                "control.sailing.arc_deg=45",
            ]),
        ));
    }
    for b in ["100", "120", "140"] {
        settings.push((
            "350 km, seeded launch 2 m/s",
            b350,
            with(&[&format!("control.sailing.budget_km={b}"), seeded]),
        ));
    }
    for b in ["60", "80", "100"] {
        settings.push((
            "350 km, 500 m spacing",
            b350,
            with(&[
                &format!("control.sailing.budget_km={b}"),
                "image.spacing_m=500",
            ]),
        ));
    }
    for b in ["80", "90", "100"] {
        settings.push((
            "300 km, uniform launch",
            b300,
            with(&[
                &format!("control.sailing.budget_km={b}"),
                "launch.plan=uniform",
            ]),
        ));
    }
    for b in ["80", "90", "100"] {
        settings.push((
            "300 km, seeded launch 2 m/s",
            b300,
            with(&[&format!("control.sailing.budget_km={b}"), seeded]),
        ));
    }
    let runs: Vec<(TradePoint, String)> = settings
        .par_iter()
        .map(|(g, scen, sets)| {
            let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
            let r = run(scen, &sets, &[]);
            let s = &r.summary;
            let lost =
                f(&s["altitude_start_km"]).unwrap_or(0.0) - f(&s["altitude_end_km"]).unwrap_or(0.0);
            let row = format!(
                "| {g} | {} | {} | {} | {:.2} | {:.0} | {:.1} | {:.1} | {} |",
                sets.join(" "),
                f(&s["converged_h"])
                    .map(|v| format!("{v:.1}"))
                    .unwrap_or("—".into()),
                f(&s["image_formed_h"])
                    .map(|v| format!("{v:.1}"))
                    .unwrap_or("—".into()),
                f(&s["final_in_place_frac"]).unwrap_or(0.0),
                lost,
                f(&s["dv_drag_mps"]["mean"]).unwrap_or(0.0),
                f(&s["dv_lift_mps"]["mean"]).unwrap_or(0.0),
                f(&s["reentry_h"])
                    .map(|v| format!("{v:.1}"))
                    .unwrap_or("—".into()),
            );
            let image_h = if s["reentry_h"].is_null() {
                f(&s["image_formed_h"])
            } else {
                None
            };
            (
                TradePoint {
                    group: g.to_string(),
                    alt_lost_km: lost,
                    image_h,
                },
                row,
            )
        })
        .collect();
    println!("| group | --set | converged_h | image_formed_h | final in place | alt lost km | Δv_drag m/s | Δv_lift m/s | re-entry h |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (_, row) in &runs {
        println!("{row}");
    }
    let points: Vec<TradePoint> = runs.into_iter().map(|r| r.0).collect();
    // docs/sailing.md "Budget": 90th-percentile pixel of the 700 m image ≈ 5.5 km of
    // amplitude to build; 12 km of altitude per km at the impulsive floor (best L/D),
    // 19 km per km continuous at best L/D.
    let floors = vec![
        (
            66.0,
            "floor: impulsive lift at best L/D (p90 pixel, 700 m)".to_string(),
        ),
        (
            105.0,
            "continuous bang-bang at best L/D (p90, 700 m)".to_string(),
        ),
        (47.0, "floor, 500 m spacing (p90)".to_string()),
    ];
    let png = out.join("sailing_tradeoff.png");
    {
        let root = BitMapBackend::new(&png, (900, 560)).into_drawing_area();
        plots::sailing_tradeoff(
            &root,
            "«ИПМ», real sails: time to image vs altitude lost (40 h runs)",
            &points,
            &floors,
            40.0,
        )
        .expect("plot");
        root.present().expect("png");
    }
    // The best runs: phasing and altitude.
    let best = run(b350, &[], &[0, 28, 57]);
    let best_seeded = run(b350, &[seeded], &[]);
    let best300 = run(b300, &[], &[]);
    let png = out.join("sailing_lift_phasing.png");
    {
        let root = BitMapBackend::new(&png, (900, 600)).into_drawing_area();
        let cut = |p: &PhasingSeries| {
            let n = p.t_h.iter().take_while(|t| **t <= 6.0).count();
            PhasingSeries {
                label: p.label.clone(),
                t_h: p.t_h[..n].to_vec(),
                ay: p.ay[..n].to_vec(),
                ey_dot: p.ey_dot[..n].to_vec(),
            }
        };
        let series: Vec<PhasingSeries> = best.phasing.iter().map(cut).collect();
        plots::sailing_lift_phasing(
            &root,
            "ipm-350km-best: commanded cross-track acceleration vs −ė_y (first 6 h)",
            &series,
        )
        .expect("plot");
        root.present().expect("png");
    }
    let png = out.join("sailing_altitude.png");
    {
        let root = BitMapBackend::new(&png, (900, 500)).into_drawing_area();
        let a = |label: &str, r: &Run| AltitudeRun {
            label: format!(
                "{label}: image {}",
                f(&r.summary["image_formed_h"])
                    .map(|v| format!("{v:.1} h"))
                    .unwrap_or("—".into())
            ),
            t_h: r.t_h.clone(),
            alt_km: r.alt_km.clone(),
            build_end_h: r.build_end_h,
        };
        plots::sailing_altitude(
            &root,
            "Mean altitude of the swarm (vertical lines: end of the build phase)",
            &[
                a("ipm-350km-best", &best),
                a("ipm-350km-best, seeded launch", &best_seeded),
                a("ipm-300km-best", &best300),
            ],
        )
        .expect("plot");
        root.present().expect("png");
    }
    eprintln!("wrote {}", out.display());
}
