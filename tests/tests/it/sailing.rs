//! Physics-level facts of the realizable-force controller (`control.law = "sailing"`)
//! on short runs with small images, driven step by step like the in-process
//! runner (world core + one controller per satellite).

use agent::Controller;
use model::aero;
use model::frames::{Cartesian, Relative};
use model::V3;
use msgs::{Command, Estimate, Peer, Scenario};
use skywriter_tests::scenario;
use world::Simulation;

/// Six pixels up to 2.8 km from the image centre, real sails, sailing law.
const SIX: &str = r#"
name = "six"
[image]
pixels = [[-2800.0, 0.0], [-1400.0, 700.0], [0.0, -700.0], [700.0, 700.0], [1400.0, 0.0], [2100.0, -700.0]]
[earth]
gravity = "point"
[control]
law = "sailing"
actuation = "attitude"
phase = "tracking"
[control.sailing]
theta_lift_deg = 32.0
arc_deg = 45.0
"#;

/// Steps a scenario to the end as the in-process runner does, one agent per
/// satellite; `each` sees every step's simulation (before the step), agents and
/// commands. Returns the finished simulation.
fn fly(
    s: &Scenario,
    mut each: impl FnMut(&Simulation, &[Controller], &[Option<Command>]),
) -> Simulation {
    let mut sim = Simulation::new(s).expect("scenario");
    let mut agents: Vec<Controller> = (0..sim.satellites())
        .map(|k| Controller::from_scenario(s, k, sim.pixels.clone()))
        .collect();
    while !sim.done() {
        let est = sim.estimates();
        let cmds: Vec<Option<Command>> = agents
            .iter_mut()
            .zip(&est)
            .map(|(a, e)| e.as_ref().map(|e| a.command(e)))
            .collect();
        each(&sim, &agents, &cmds);
        sim.step_with(&cmds);
    }
    sim.finish();
    sim
}

/// Steps a scenario to the end; returns the simulation and every command given.
fn run(s: &Scenario) -> (Simulation, Vec<Vec<Option<Command>>>) {
    let mut all = Vec::new();
    let sim = fly(s, |_, _, cmds| all.push(cmds.to_vec()));
    (sim, all)
}

/// Semimajor axis of a point-mass orbit (vis-viva).
fn sma(mu: f64, s: &Cartesian) -> f64 {
    1.0 / (2.0 / s.r.norm() - s.v.norm_squared() / mu)
}

#[test]
fn every_commanded_force_is_the_force_the_world_applies() {
    // The sailing law plans with what one sail can make: the force it publishes is the
    // one the world really applies for the published attitude — eq. (6) with the true
    // flow direction and the true density (the same model here: no fluctuation, no
    // navigation noise, no rotating atmosphere), taken from the world's own right-hand
    // side minus gravity. The two differ only by the flow's angle to e1 (the
    // flight-path angle, ~1e-3 rad). A law that asked for forces off the reachable set
    // (lift with little drag, as the thesis's eq. 22 does) would miss by ~0.1 k.
    let s = scenario(SIX, &["sim.duration_h=3"]);
    let (sim, cmds) = run(&s);
    let env = &sim.prop.env;
    let state: std::collections::HashMap<(u64, usize), Cartesian> = sim
        .truth
        .iter()
        .map(|(t, k, st)| (((t / s.sim.step_s).round() as u64, *k), *st))
        .collect();
    let (mut n, mut worst) = (0, 0.0f64);
    for (step, c_step) in cmds.iter().enumerate() {
        let slow = env.slow_terms(step as f64 * s.sim.step_s);
        for cmd in c_step.iter().flatten() {
            let att = cmd.attitude;
            assert!((0.0..=std::f64::consts::FRAC_PI_2 + 1e-12).contains(&att.theta));
            let st = state[&(step as u64, cmd.sat)];
            let y = model::ode::Y::new(st.r.x, st.r.y, st.r.z, st.v.x, st.v.y, st.v.z);
            let d = world::propagator::rhs(env, &slow, &world::Actuation::Attitude(att), 1.0, &y);
            let a = V3::new(d[3], d[4], d[5]) - env.gravity.accel(&st.r);
            let applied = model::frames::OrbitalFrame::from_state(&st).to_local(&a);
            // The true authority k = ρ v² S/m at the satellite (the agent's k is its
            // own estimate; 0 when it has no peers yet and sets the sail edge-on).
            let k_true =
                env.density_at(&slow, &st.r) * st.v.norm_squared() * s.satellite.sail_area_m2
                    / s.satellite.mass_kg;
            let miss = (applied - cmd.force).norm() / k_true;
            assert!(
                miss <= 3e-3,
                "step {step} sat {}: wanted {:?}, the world applies {applied:?} (k = {:.3e})",
                cmd.sat,
                cmd.force,
                cmd.k
            );
            worst = worst.max(miss);
            assert!(cmd.force.x <= 0.0, "no attitude pushes forward");
            n += 1;
        }
    }
    println!("{n} commands: worst |applied − wanted| = {worst:.2e} k");
    assert!(n > 500, "{n} commands");
}

#[test]
fn a_pair_needing_out_of_plane_motion_gets_lift_of_the_right_sign_and_phase() {
    // Two satellites side by side at rest; pixels ±2 km along x: at ψ = 0 the
    // reference wants ẏ = ω px, so satellite 0 (px = −2 km) must gain −y velocity
    // relative to the centroid: lift along −e2, at the peak of its error velocity
    // (inside the arc). Satellite 1 the mirror image.
    let s = scenario(
        r#"
name = "pair"
[image]
pixels = [[-2000.0, 0.0], [2000.0, 0.0]]
[control]
law = "sailing"
actuation = "attitude"
[control.sailing]
theta_lift_deg = 32.0
arc_deg = 45.0
"#,
        &[],
    );
    let sim = Simulation::new(&s).unwrap();
    let r: f64 = 6.4e6 + 350e3;
    let v = (3.986e14 / r).sqrt();
    let own = Cartesian::new(V3::new(r, 0.0, 0.0), V3::new(0.0, v, 0.0));
    for (sat, sign) in [(0usize, -1.0), (1, 1.0)] {
        let mut ctrl = Controller::from_scenario(&s, sat, sim.pixels.clone());
        let est = Estimate {
            step: 0,
            t: 0.0,
            sat,
            own,
            peers: vec![Peer {
                sat: 1 - sat,
                rel: Relative {
                    p: V3::new(0.0, 0.0, 0.0),
                    v: V3::zeros(),
                },
            }],
        };
        let cmd = ctrl.command(&est);
        let d = ctrl.sailing.last;
        assert!(d.in_arc, "satellite {sat}: |ė_y| is at its peak");
        assert!(
            cmd.force.y * sign > 0.0,
            "satellite {sat}: lift {:?} has the wrong sign",
            cmd.force
        );
        // All the lateral force goes along e2. Its size is k|g(θ)| at the lift attitude
        // trimmed by the in-plane loop (here up to ±0.35 k of drag, which moves θ a
        // lot at this start from rest: docs/sailing.md, "what does not work").
        let c = ctrl.cfg.coeffs;
        let gl = aero::g(ctrl.cfg.sailing.theta_lift_deg.to_radians(), &c).abs();
        assert!(cmd.force.y.abs() > 0.15 * cmd.k * gl, "{cmd:?}");
        assert!(cmd.force.z.abs() < 1e-9 * cmd.k);
        // Out of phase (error velocity zero, error position at its peak): no lift arc.
        let mut est2 = est.clone();
        est2.peers[0].rel.p.y = if sat == 0 { 4000.0 } else { -4000.0 };
        est2.peers[0].rel.v.y = if sat == 0 { 4000.0 } else { -4000.0 } * ctrl.phase(&est).omega;
        let cmd2 = ctrl.command(&est2);
        let d2 = ctrl.sailing.last;
        assert!(d2.amp_y > 1000.0);
        assert!(!d2.in_arc, "satellite {sat}: {d2:?}");
        assert!(cmd2.force.y.abs() < 1e-3 * cmd2.k);
    }
}

#[test]
fn altitude_lost_matches_two_drag_dv_over_n() {
    // Point-mass gravity: the osculating semimajor axis is exact, da = 2 a² v·f/μ ≈
    // (2/n) f_x dt for a near-circular orbit. The planned drag (k from the agent's
    // nominal density, flow along e1) against the true change of a.
    let s = scenario(SIX, &["sim.duration_h=4"]);
    let (sim, cmds) = run(&s);
    let mu = s.earth.mu;
    let n_sat = sim.satellites();
    let dt = s.sim.step_s;
    let mut predicted = 0.0;
    let mut measured = 0.0;
    for k in 0..n_sat {
        // From the first step this satellite has a command to the end.
        let first = cmds.iter().position(|c| c[k].is_some()).unwrap();
        let t_first = first as f64 * dt;
        let s0 = sim
            .truth
            .iter()
            .find(|(t, j, _)| *j == k && (*t - t_first).abs() < 1e-6)
            .unwrap()
            .2;
        let s1 = sim.prop.bodies[k].state;
        let a0 = sma(mu, &s0);
        let nn = (mu / (a0 * a0 * a0)).sqrt();
        let dv: f64 = cmds[first..]
            .iter()
            .map(|c| c[k].map(|c| c.force.x).unwrap_or(0.0) * dt)
            .sum();
        predicted += 2.0 * dv / nn;
        measured += sma(mu, &s1) - a0;
    }
    let (predicted, measured) = (predicted / n_sat as f64, measured / n_sat as f64);
    assert!(measured < -1000.0, "drag lowered the orbit: {measured} m");
    assert!(
        ((measured - predicted) / predicted).abs() < 0.03,
        "Δa measured {measured:.0} m vs 2Δv/n {predicted:.0} m"
    );
}

#[test]
fn the_swarm_mean_drag_stays_within_its_budget() {
    // A 3 km altitude budget: the build phase ends when the centroid has lost it, and
    // after that the swarm flies the hold level; the whole run loses little more.
    let s = scenario(
        SIX,
        &[
            "sim.duration_h=8",
            "control.sailing.budget_km=3.0",
            "control.sailing.build_tol_m=1.0",
        ],
    );
    let (sim, cmds) = run(&s);
    let mu = s.earth.mu;
    let a_start = 6.4e6 + 350e3;
    let mean_a = |states: Vec<Cartesian>| {
        states.iter().map(|s| sma(mu, s)).sum::<f64>() / states.len() as f64
    };
    let end = mean_a(sim.prop.bodies.iter().map(|b| b.state).collect());
    let lost_km = (a_start - end) / 1e3;
    // The satellites separate 1.5 m/s faster than the carrier: their orbits start
    // higher; the budget counts from the carrier's (the altitude the swarm is given).
    let n_sat = sim.satellites();
    let launched = mean_a(
        (0..n_sat)
            .map(|k| sim.truth.iter().find(|(_, j, _)| *j == k).unwrap().2)
            .collect(),
    );
    // Mean drag Δv per satellite over the run, and the altitude it buys (2Δv/n).
    let nn = (mu / (a_start * a_start * a_start)).sqrt();
    let dv_mean: f64 = cmds
        .iter()
        .flat_map(|c| c.iter().flatten())
        .map(|c| -c.force.x * s.sim.step_s)
        .sum::<f64>()
        / n_sat as f64;
    let budget_dv = (3e3 + launched - a_start) * nn / 2.0;
    assert!(lost_km > 2.5, "the budget was spent: {lost_km:.2} km");
    assert!(lost_km < 3.6, "budget 3 km, lost {lost_km:.2} km");
    assert!(
        dv_mean < 1.15 * budget_dv,
        "mean drag Δv {dv_mean:.2} m/s vs budget {budget_dv:.2} m/s"
    );
    // The last hours fly at the hold level: almost no drag.
    let last: Vec<&Command> = cmds[cmds.len() - 60..]
        .iter()
        .flat_map(|c| c.iter().flatten())
        .collect();
    let mean_frac = last.iter().map(|c| -c.force.x / c.k).sum::<f64>() / last.len() as f64;
    assert!(mean_frac < 0.2, "hold drag fraction {mean_frac:.3}");
}

#[test]
fn recorded_drag_dv_matches_altitude_lost_and_lift_stays_below_best_lift_to_drag() {
    // The world's own record (Simulation::dv_drag, dv_lift) instead of the agents'
    // planned forces: Δa = −2Δv_drag/n for a near-circular orbit (point-mass gravity,
    // osculating semimajor axis exact), and every m/s of lift costs ≥ 1/0.166 m/s of
    // drag (eq. 6, ε = η = 0.1; the bus only adds drag).
    let s = scenario(SIX, &["sim.duration_h=4"]);
    let (sim, cmds) = run(&s);
    let mu = s.earth.mu;
    let n_sat = sim.satellites();
    let dt = s.sim.step_s;
    let (mut predicted, mut measured) = (0.0, 0.0);
    for k in 0..n_sat {
        let first = cmds.iter().position(|c| c[k].is_some()).unwrap();
        let t_first = first as f64 * dt;
        let s0 = sim
            .truth
            .iter()
            .find(|(t, j, _)| *j == k && (*t - t_first).abs() < 1e-6)
            .unwrap()
            .2;
        let a0 = sma(mu, &s0);
        let a1 = sma(mu, &sim.prop.bodies[k].state);
        let nn = (mu / (0.5 * (a0 + a1)).powi(3)).sqrt();
        predicted -= 2.0 * sim.dv_drag[k] / nn;
        measured += a1 - a0;
        assert!(sim.dv_lift[k] > 0.0, "satellite {k} got lift");
        assert!(
            sim.dv_lift[k] <= 0.167 * sim.dv_drag[k],
            "satellite {k}: lift {:.3} m/s for drag {:.3} m/s",
            sim.dv_lift[k],
            sim.dv_drag[k]
        );
    }
    let (predicted, measured) = (predicted / n_sat as f64, measured / n_sat as f64);
    eprintln!("Δa measured {measured:.1} m, −2Δv_drag/n {predicted:.1} m");
    assert!(measured < -1000.0, "drag lowered the orbit: {measured} m");
    assert!(
        ((measured - predicted) / predicted).abs() < 0.02,
        "Δa measured {measured:.0} m vs −2Δv_drag/n {predicted:.0} m (recorded)"
    );
}

/// Runs a scenario with no aerodynamics and no commands for `hours`.
fn coast(s: &Scenario) -> Simulation {
    let mut sim = Simulation::new(s).expect("scenario");
    let none = vec![None; sim.satellites()];
    while !sim.done() {
        sim.step_with(&none);
    }
    sim.finish();
    sim
}

#[test]
fn seeded_launch_gives_the_intended_hcw_amplitudes() {
    // Each satellite of a seeded launch against the same satellite of a uniform launch
    // (same separation point and time; only the seed differs): the difference is an HCW
    // oscillation of amplitude |ẏ₀|/n out of plane and |ż₀|/n radially (2|ż₀|/n
    // along-track), with ẏ₀, ż₀ the recorded seeds.
    let text = r#"
name = "seed"
[image]
pixels = [[-2800.0, 0.0], [-1400.0, 700.0], [0.0, -700.0], [700.0, 700.0], [1400.0, 0.0], [2100.0, -700.0]]
[earth]
gravity = "point"
[satellite]
aero = false
[control]
law = "sailing"
[launch]
plan_max_mps = 2.5
"#;
    let sets = ["sim.duration_h=1.6"];
    let uni = coast(&scenario(text, &sets));
    let seeded = coast(&scenario(text, &[sets[0], "launch.plan=seeded"]));
    assert!(uni.launch_seeds.iter().all(|v| v.norm() == 0.0));
    let n = uni.clock.omega0;
    let (mut any_clipped, mut checked) = (false, 0);
    for k in 0..uni.satellites() {
        let seed = seeded.launch_seeds[k];
        assert!(seed.x == 0.0 && seed.norm() <= 2.5 + 1e-12);
        any_clipped |= seeded.launch_clipped[k];
        // Largest relative excursion over the run (≥ one orbit after separation).
        let (mut ay, mut az, mut ax) = (0.0f64, 0.0f64, 0.0f64);
        for ((t, j, a), (_, _, b)) in uni.truth.iter().zip(&seeded.truth) {
            if *j != k || *t < 1.0 {
                continue;
            }
            let f = model::frames::OrbitalFrame::from_state(a);
            let d = f.to_local(&(b.r - a.r));
            ay = ay.max(d.y.abs());
            az = az.max(d.z.abs());
            ax = ax.max(d.x.abs());
        }
        let (wy, wz) = (seed.y.abs() / n, seed.z.abs() / n);
        if wy < 300.0 {
            continue;
        }
        checked += 1;
        assert!(
            (ay - wy).abs() < 0.03 * wy,
            "sat {k}: y amplitude {ay:.0} m vs |ẏ₀|/n {wy:.0} m"
        );
        assert!(
            (az - wz).abs() < 0.03 * wz + 5.0,
            "sat {k}: z {az:.0} m vs {wz:.0} m"
        );
        assert!(
            (ax - 4.0 * wz).abs() < 0.05 * 4.0 * wz + 10.0,
            "sat {k}: x {ax:.0} m vs 4|ż₀|/n"
        );
    }
    assert!(checked >= 4, "{checked} satellites with a sizeable seed");
    assert!(any_clipped, "the 2.5 m/s budget clips the farthest pixels");
}

/// The swarm's out-of-plane error amplitude quantile `q` from the truth: each
/// satellite's position and velocity relative to the swarm centroid (its orbital frame)
/// minus its centred pixel reference, A = √(e_y² + (ė_y/ω)²), quantile as the build's.
fn truth_amplitude_quantile(
    sim: &Simulation,
    states: &[(usize, Cartesian)],
    t: f64,
    q: f64,
) -> f64 {
    let cs: Vec<Cartesian> = states.iter().map(|s| s.1).collect();
    let c = world::metrics::centroid(&cs);
    let f = model::frames::OrbitalFrame::from_state(&c);
    let ph = sim.clock.phase(t, &c);
    let refs: Vec<Relative> = states
        .iter()
        .map(|(k, _)| model::reference::pixel_reference(sim.pixels[*k], &ph))
        .collect();
    let n = refs.len() as f64;
    let (rp, rv) = refs.iter().fold((V3::zeros(), V3::zeros()), |a, r| {
        (a.0 + r.p / n, a.1 + r.v / n)
    });
    let mut amps: Vec<f64> = states
        .iter()
        .zip(&refs)
        .map(|((_, st), r)| {
            let rel = model::frames::relative_in_frame(&f, &c, st);
            let (ey, vy) = (rel.p.y - (r.p.y - rp.y), rel.v.y - (r.v.y - rv.y));
            (ey * ey + (vy / ph.omega) * (vy / ph.omega)).sqrt()
        })
        .collect();
    amps.sort_by(f64::total_cmp);
    let pos = q * (amps.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    amps[lo] + (amps[hi] - amps[lo]) * (pos - lo as f64)
}

/// Runs SIX with an adaptive hold of `hold_full_m` and checks, at every hold step,
/// that the swarm drag the world applies is the adaptive level of the truth's q;
/// returns (hold steps, mean q m, mean drag m/s²).
fn adaptive_hold_run(hold_full_m: f64) -> (usize, f64, f64) {
    let s = scenario(
        SIX,
        &[
            "sim.duration_h=8",
            "control.sailing.budget_km=3.0",
            "control.sailing.build_tol_m=1.0",
            "control.sailing.hold_drag=1.0",
            "control.sailing.inplane=false",
            "control.sailing.hold_max_mps2=2e-4",
            &format!("control.sailing.hold_full_m={hold_full_m}"),
            "control.sailing.hold_min_mps2=1e-5",
        ],
    );
    let (sim, cmds) = run(&s);
    let cfg = &s.control.sailing;
    let env = &sim.prop.env;
    let dt = s.sim.step_s;
    let mut by_step: std::collections::BTreeMap<u64, Vec<(usize, Cartesian)>> = Default::default();
    for (t, k, st) in &sim.truth {
        by_step
            .entry((t / dt).round() as u64)
            .or_default()
            .push((*k, *st));
    }
    let n = sim.satellites();
    let a0 = (s.earth.mu / (sim.clock.omega0 * sim.clock.omega0)).cbrt();
    let (mut checked, mut sum_q, mut sum_drag, mut worst) = (0, 0.0, 0.0, 0.0f64);
    // The level is set at the build-check steps and held until the next one.
    let mut level: Option<(f64, f64)> = None;
    for (step, c_step) in cmds.iter().enumerate() {
        let step = step as u64;
        let states = &by_step[&step];
        if states.len() < n {
            continue;
        }
        let t = step as f64 * dt;
        if step.is_multiple_of(cfg.build_check_steps) {
            // The build is over once the centroid has lost the budget (the agents'
            // test; they may see it one check later: that step is skipped).
            let c = world::metrics::centroid(&states.iter().map(|s| s.1).collect::<Vec<_>>());
            if (a0 - c.r.norm()) / 1e3 >= cfg.budget_km || level.is_some() {
                let q = truth_amplitude_quantile(&sim, states, t, cfg.build_quantile);
                let l = (cfg.hold_max_mps2 * q / cfg.hold_full_m)
                    .clamp(cfg.hold_min_mps2, cfg.hold_max_mps2);
                level = Some((q, l));
            }
            continue;
        }
        let Some((q, l)) = level else { continue };
        let slow = env.slow_terms(t);
        let drag: f64 = states
            .iter()
            .map(|(k, st)| {
                let att = c_step[*k].expect("a command").attitude;
                let act = world::Actuation::Attitude(att);
                world::simulation::aero_parts(env, &slow, &act, 1.0, t, st).0
            })
            .sum::<f64>()
            / n as f64;
        let miss = (drag - l).abs() / l;
        worst = worst.max(miss);
        assert!(
            miss < 0.03,
            "hold_full_m {hold_full_m}, step {step}: the world applies {drag:.3e} m/s² of swarm drag, the adaptive level of q = {q:.0} m is {l:.3e}"
        );
        sum_q += q;
        sum_drag += drag;
        checked += 1;
    }
    let c = checked.max(1) as f64;
    println!(
        "hold_full_m {hold_full_m}: {checked} hold steps, mean q {:.0} m, mean drag {:.3e} m/s², worst miss {:.2} %",
        sum_q / c,
        sum_drag / c,
        100.0 * worst
    );
    (checked, sum_q / c, sum_drag / c)
}

#[test]
fn the_adaptive_hold_spends_drag_in_proportion_to_the_out_of_plane_error() {
    // After the build (3 km budget) the swarm's drag is capped at
    // hold_max·q/hold_full_m, clamped to [hold_min, hold_max] (docs/sailing.md,
    // "Adaptive hold"), q the 90th percentile of the out-of-plane error amplitudes.
    // Checked from outside the agents: q from the truth, and the drag the world applies
    // (its own right-hand side, the component against the flow, swarm mean), at every
    // hold step. hold_drag = 1 makes the cap bind (at 350 km, 1 % of k is below
    // hold_min); no in-plane steering, so every satellite flies the swarm level; the
    // hold_full_m of 5 and 2.5 km keep the level between the clamps (q ≈ 2.2 km here).
    let (n1, q1, d1) = adaptive_hold_run(5000.0);
    let (n2, q2, d2) = adaptive_hold_run(2500.0);
    assert!(n1 > 60 && n2 > 60, "{n1}, {n2} hold steps");
    // Half the full-scale error, twice the drag for the same error.
    let ratio = (d2 / q2) / (d1 / q1);
    assert!(
        (ratio - 2.0).abs() < 0.06,
        "drag per metre of error: ×{ratio:.3}"
    );
}

#[test]
fn a_peer_no_longer_heard_is_left_out_of_the_sailing_laws_centroid() {
    // Satellite 0 stops hearing peer 3 after 5 steps (as when 3's agent stops
    // commanding: the world's channel then carries 3 to nobody). Within
    // control.peer_timeout_s (300 s = 5 steps) its memory carries 3's last state on;
    // after it, 0's command is its command from estimates without peer 3 — and differs
    // from the command with peer 3 heard.
    let s = scenario(SIX, &["sim.duration_h=1"]);
    let mut sim = Simulation::new(&s).unwrap();
    while sim.separated().len() < sim.satellites() {
        sim.advance();
    }
    let fresh = || Controller::from_scenario(&s, 0, sim.pixels.clone());
    // `all` hears everybody, `silent` everybody but 3 from step 5 on, `blind` never
    // hears 3: 20 steps.
    let (mut all, mut silent, mut blind) = (fresh(), fresh(), fresh());
    let mut last = None;
    for k in 0..20 {
        let est = sim.estimates()[0].clone().unwrap();
        assert_eq!(est.peers.len(), 5);
        let mut without = est.clone();
        without.peers.retain(|p| p.sat != 3);
        let cmds = (
            all.command(&est),
            silent.command(if k < 5 { &est } else { &without }),
            blind.command(&without),
        );
        // Heard last at step 4: held through step 9 (300 s old), forgotten at 10.
        let holds_3 = silent.memory.heard().iter().any(|h| h.sat == 3);
        assert_eq!(holds_3, k < 10, "step {k}: peer 3 held: {holds_3}");
        if (5..10).contains(&k) {
            assert_eq!(
                cmds.1.averaged, 5,
                "step {k}: 3 carried on within the timeout"
            );
        }
        last = Some(cmds);
        // Every satellite commands (edge-on), so that the world's channel keeps hearing
        // it next step (a sender is heard only while its agent commands).
        let edge_on: Vec<Option<Command>> = (0..sim.satellites())
            .map(|k| {
                Some(Command {
                    step: sim.step,
                    sat: k,
                    attitude: aero::Attitude::EDGE_ON,
                    ..Default::default()
                })
            })
            .collect();
        sim.apply(&edge_on);
        assert_eq!(sim.rejected.total(), 0);
        sim.advance();
    }
    let (c_all, c_silent, c_blind) = last.unwrap();
    // The same command as without 3 (up to the gain each designed at its first step,
    // when `silent` still heard 3), far from the command with 3.
    let (same, with) = (
        (c_silent.force - c_blind.force).norm(),
        (c_all.force - c_blind.force).norm(),
    );
    println!("|silent − blind| = {same:.3e}, |all − blind| = {with:.3e} m/s²");
    assert!(
        same < 0.01 * with,
        "forgotten peer 3 still counts: {same:.3e} vs {with:.3e}"
    );
    assert_eq!(c_silent.averaged, 4);
    assert_eq!(c_all.averaged, 5);
}

#[test]
fn launch_plan_defaults_and_validation() {
    let s = scenario(SIX, &[]);
    assert_eq!(s.launch.plan, msgs::scenario::LaunchPlan::Uniform);
    assert_eq!(s.launch.plan_max_mps, 2.0);
    let e = Scenario::from_toml_str(SIX, "six", &["launch.plan_max_mps=-1".into()]).unwrap_err();
    assert!(e.to_string().contains("launch.plan_max_mps"), "{e}");
    let e = Scenario::from_toml_str(SIX, "six", &["launch.plan=fan".into()]).unwrap_err();
    assert!(e.to_string().contains("launch.plan"), "{e}");
}

/// SIX with the phased scheme (Pontryagin arcs, `agent::arcs`) and its in-plane trims.
const PHASED: [&str; 6] = [
    "control.sailing.scheme=phased",
    "control.sailing.price=0.12",
    "control.sailing.margin_drag=0.02",
    "control.sailing.lifter_trim=0.15",
    "control.sailing.hold_drag=0.03",
    "control.sailing.theta_lift_deg=32",
];

/// What [`run_recording`] gives: the simulation, every command, each satellite's
/// recorded drag Δv (world, true flow) before every step, and which agents were
/// building (flying the arc law) at every step.
type Recorded = (
    Simulation,
    Vec<Vec<Option<Command>>>,
    Vec<Vec<f64>>,
    Vec<Vec<bool>>,
);

/// Steps a scenario like the in-process runner and records it ([`Recorded`]).
fn run_recording(s: &Scenario) -> Recorded {
    let (mut all, mut drag, mut lifting) = (Vec::new(), Vec::new(), Vec::new());
    let sim = fly(s, |sim, agents, cmds| {
        drag.push(sim.dv_drag.clone());
        lifting.push(agents.iter().map(|a| a.sailing.last.lifting).collect());
        all.push(cmds.to_vec());
    });
    // The Δv after the last step (finish() does not change it).
    drag.push(sim.dv_drag.clone());
    (sim, all, drag, lifting)
}

#[test]
fn phased_attitudes_make_under_eq6_the_forces_they_plan() {
    // Each command's sail normal, put into eq. (6) (model::aero::sail_acceleration, the
    // world's formula) with the flow along e1 at the agent's authority k, gives the
    // force the agent planned; its lateral part is never more than the largest
    // lift-to-drag ratio of the set (brute force over θ here: 0.1657 for ε = η = 0.1);
    // and the world, flying those attitudes in the true flow, records the planned drag
    // and lift Δv of every satellite within 3 %.
    let sets: Vec<&str> = PHASED.iter().copied().chain(["sim.duration_h=3"]).collect();
    let s = scenario(SIX, &sets);
    let (sim, cmds, _, _) = run_recording(&s);
    let c = aero::AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    };
    let best_ld = (1..20000)
        .map(|i| {
            let th = i as f64 / 20000.0 * std::f64::consts::FRAC_PI_2;
            aero::g(th, &c).abs() / aero::p(th, &c).abs()
        })
        .fold(0.0, f64::max);
    assert!((best_ld - 0.1657).abs() < 5e-4, "{best_ld}");
    let dt = s.sim.step_s;
    let n = sim.satellites();
    let (mut plan_drag, mut plan_lift) = (vec![0.0; n], vec![0.0; n]);
    let mut lifting = 0;
    for step in &cmds {
        for cmd in step.iter().flatten() {
            let att = cmd.attitude;
            assert!((0.0..=std::f64::consts::FRAC_PI_2 + 1e-12).contains(&att.theta));
            // Eq. (6): f = −(ρ v² S/m)[(1−ε)(e_v·n) e_v + 2ε(e_v·n)² n + (1−ε)η(e_v·n) n],
            // with ρ v² S/m = k: unit ρ, S/m, and |v|² = k.
            let v = V3::new(cmd.k.sqrt(), 0.0, 0.0);
            let eq6 = aero::sail_acceleration(&v, &att.normal(), 1.0, 1.0, &c);
            assert!(
                (cmd.force - eq6).norm() <= 1e-9 * cmd.k.max(1e-30),
                "step {}: planned {:?} vs eq. (6) {eq6:?}",
                cmd.step,
                cmd.force
            );
            let lat = cmd.force.y.hypot(cmd.force.z);
            assert!(lat <= best_ld * (-cmd.force.x) + 1e-12 * cmd.k, "{cmd:?}");
            plan_drag[cmd.sat] += -cmd.force.x * dt;
            plan_lift[cmd.sat] += lat * dt;
            lifting += usize::from(lat > 0.05 * cmd.k);
        }
    }
    assert!(lifting > 200, "{lifting} commands with lift");
    for k in 0..n {
        let (d, l) = (sim.dv_drag[k], sim.dv_lift[k]);
        assert!(d > 0.5, "satellite {k}: drag Δv {d}");
        assert!(
            (d - plan_drag[k]).abs() < 0.03 * d,
            "satellite {k}: drag Δv recorded {d:.3} vs planned {:.3} m/s",
            plan_drag[k]
        );
        assert!(
            (l - plan_lift[k]).abs() < 0.03 * l + 0.01,
            "satellite {k}: lift Δv recorded {l:.3} vs planned {:.3} m/s",
            plan_lift[k]
        );
    }
}

/// For every building satellite's step inside a lift arc of a 3 h run of SIX with the
/// phased law and `arc_trim_down`: (steps in arcs, steps whose drag is below the law's
/// plus the margin, steps at or below maximum lift whose lift |g(θ)| is below the law's).
fn arc_trims(arc_trim_down: &str) -> (usize, usize, usize) {
    let down = format!("control.sailing.arc_trim_down={arc_trim_down}");
    let sets: Vec<&str> = PHASED
        .iter()
        .copied()
        .chain(["sim.duration_h=3", down.as_str()])
        .collect();
    let s = scenario(SIX, &sets);
    let c = aero::AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    };
    // θ of maximum lift, brute force (51.97° for ε = η = 0.1).
    let max_lift = (0..=20000)
        .map(|i| i as f64 / 20000.0 * std::f64::consts::FRAC_PI_2)
        .max_by(|a, b| aero::g(*a, &c).abs().total_cmp(&aero::g(*b, &c).abs()))
        .unwrap();
    assert!(
        (max_lift.to_degrees() - 51.97).abs() < 0.05,
        "{}",
        max_lift.to_degrees()
    );
    let margin = s.control.sailing.margin_drag;
    let (mut arcs, mut less_drag, mut less_lift) = (0, 0, 0);
    fly(&s, |_, agents, cmds| {
        for (a, cmd) in agents.iter().zip(cmds) {
            let (Some(cmd), d) = (cmd, a.sailing.last) else {
                continue;
            };
            if !(d.lifting && d.in_arc) || cmd.k <= 0.0 {
                continue;
            }
            arcs += 1;
            // The drag flown, from the commanded attitude through the reachable set.
            let flown = aero::p(cmd.attitude.theta, &c).abs();
            less_drag += usize::from(flown < d.law_drag + margin - 1e-9);
            if cmd.attitude.theta <= max_lift {
                let lift = aero::g(cmd.attitude.theta, &c).abs();
                less_lift += usize::from(lift < aero::g(d.law_theta, &c).abs() - 1e-12);
            }
        }
    });
    (arcs, less_drag, less_lift)
}

#[test]
fn phased_arc_trim_down_zero_never_takes_lift_inside_the_arcs() {
    // Inside an arc θ* lies between best l/d (32°) and maximum lift (52°), where lift
    // |g(θ)| rises with θ: a trim that takes drag away there lowers θ and the lift with
    // it. With arc_trim_down = 0 the trim inside the arcs only adds drag: the drag flown
    // is never below the law's plus the margin, and at or below maximum lift the lift is
    // never below the law's. With the symmetric trim (1, the default) it is, at many
    // steps: what the key removes.
    let (arcs, less_drag, less_lift) = arc_trims("0");
    assert!(arcs > 100, "{arcs} steps in arcs");
    assert_eq!(
        less_drag, 0,
        "{less_drag} of {arcs} arc steps below the law's drag"
    );
    assert_eq!(
        less_lift, 0,
        "{less_lift} of {arcs} arc steps below the law's lift"
    );
    let (arcs1, less_drag1, less_lift1) = arc_trims("1");
    assert!(
        less_drag1 > arcs1 / 20 && less_lift1 > arcs1 / 20,
        "symmetric trim: {less_drag1} / {less_lift1} of {arcs1} arc steps below the law's drag / lift"
    );
}

/// One run of SIX plus a satellite at the image centre (no amplitude to build: it flies
/// the swarm level from the start) with the phased law and `extra` settings: each
/// satellite's drag Δv recorded by the world over the 3rd orbit, and the law's
/// prediction for it, (D(0.12) + margin)·k̄·T (agent::arcs: the arc law's orbit mean).
fn orbit_drag(extra: &[&str]) -> (Vec<f64>, f64) {
    let sets: Vec<&str> = PHASED
        .iter()
        .copied()
        .chain(["sim.duration_h=7", "control.sailing.budget_km=0"])
        .chain(extra.iter().copied())
        .collect();
    let seven = SIX.replace("[2100.0, -700.0]]", "[2100.0, -700.0], [0.0, 0.0]]");
    let s = scenario(&seven, &sets);
    let (sim, cmds, drag, lifting) = run_recording(&s);
    let n = sim.satellites();
    let period = std::f64::consts::TAU / sim.clock.omega0;
    let (i0, i1) = (
        (2.0 * period / s.sim.step_s).round() as usize,
        (3.0 * period / s.sim.step_s).round() as usize,
    );
    let building = |k: usize| lifting[i0..i1].iter().filter(|l| l[k]).count();
    assert!(
        (0..n).any(|k| building(k) == i1 - i0) && (0..n).any(|k| building(k) == 0),
        "the orbit has satellites that build throughout and ones that never build"
    );
    let per_sat: Vec<f64> = (0..n).map(|k| drag[i1][k] - drag[i0][k]).collect();
    let table = agent::arcs::ArcTable::new(&aero::AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    });
    let d_law = table.means(0.12).0 + 0.02;
    let k_mean: f64 = cmds[i0..i1]
        .iter()
        .flat_map(|c| c.iter().flatten())
        .map(|c| c.k)
        .sum::<f64>()
        / ((i1 - i0) * n) as f64;
    (per_sat, d_law * k_mean * (i1 - i0) as f64 * s.sim.step_s)
}

#[test]
fn phased_orbit_mean_drag_is_the_same_for_every_agent() {
    // During the build every agent flies, over an orbit, the swarm's drag D = D(price) +
    // margin per unit k — the builders through their arcs, the others as a steady level —
    // so that no one drifts away in altitude. Measured by the world (true flow and
    // density) over the 3rd orbit.
    //
    // 1. The law alone (builders without in-plane trim, `lifter_trim = 0`): each
    //    satellite within 5 % of the swarm's mean (measured −3.0 … +1.9 %), the mean
    //    within 3 % of (D(0.12) + margin)·k̄·T (measured 1.081 vs 1.071 m/s, +1.0 %).
    let (per_sat, predicted) = orbit_drag(&["control.sailing.lifter_trim=0"]);
    let mean = per_sat.iter().sum::<f64>() / per_sat.len() as f64;
    eprintln!("law alone: orbit drag Δv {per_sat:.3?} m/s, mean {mean:.3}, law {predicted:.3}");
    for (k, d) in per_sat.iter().enumerate() {
        assert!(
            (d - mean).abs() < 0.05 * mean,
            "satellite {k}: orbit drag Δv {d:.3} m/s vs swarm mean {mean:.3}: {per_sat:?}"
        );
    }
    assert!(
        (mean - predicted).abs() < 0.03 * predicted,
        "swarm drag Δv {mean:.3} m/s over the orbit vs D·k̄·T = {predicted:.3}"
    );
    // 2. As flown (the builders' in-plane trim ±0.15 k): still the same for every agent,
    //    within 8 % (measured −5.0 … +2.4 %). The trim can only add drag between the arcs
    //    (the drag there is clipped at zero), and the others' in-plane LQR follows the
    //    builders' mean: the swarm flies above the law, by less than 12 % (measured
    //    1.173 vs 1.078 m/s, +8.8 %), never below it.
    let (per_sat, predicted) = orbit_drag(&[]);
    let mean = per_sat.iter().sum::<f64>() / per_sat.len() as f64;
    eprintln!("as flown: orbit drag Δv {per_sat:.3?} m/s, mean {mean:.3}, law {predicted:.3}");
    for (k, d) in per_sat.iter().enumerate() {
        assert!(
            (d - mean).abs() < 0.08 * mean,
            "satellite {k}: orbit drag Δv {d:.3} m/s vs swarm mean {mean:.3}: {per_sat:?}"
        );
    }
    assert!(
        mean >= 0.99 * predicted && mean < 1.12 * predicted,
        "swarm drag Δv {mean:.3} m/s over the orbit vs the law's D·k̄·T = {predicted:.3}"
    );
}

/// Every building satellite's step of a 3 h run of SIX with the phased law and `extra`
/// settings: (inside an arc, the drag flown p(θ) of the commanded attitude per unit k,
/// the law's own drag there).
fn builder_steps(extra: &[&str]) -> Vec<(bool, f64, f64)> {
    let sets: Vec<&str> = PHASED
        .iter()
        .copied()
        .chain(["sim.duration_h=3"])
        .chain(extra.iter().copied())
        .collect();
    let s = scenario(SIX, &sets);
    let c = aero::AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    };
    let mut out = Vec::new();
    fly(&s, |_, agents, cmds| {
        for (a, cmd) in agents.iter().zip(cmds) {
            let (Some(cmd), d) = (cmd, a.sailing.last) else {
                continue;
            };
            if d.lifting && cmd.k > 0.0 {
                let flown = aero::p(cmd.attitude.theta, &c).abs();
                out.push((d.in_arc, flown, d.law_drag));
            }
        }
    });
    out
}

#[test]
fn phased_coast_trim_zero_trims_only_inside_the_arcs_and_flies_the_laws_mean() {
    // Between the arcs the law's drag is zero: a builder's in-plane trim there can only
    // add drag (it is clipped at zero below the margin), so the swarm flies above the
    // law (+8.8 % in the test above). With coast_trim = 0 the trim is flown only inside
    // the arcs, where it has both signs: between them a builder flies exactly the
    // margin, ...
    let margin = 0.02;
    let steps = builder_steps(&["control.sailing.coast_trim=0"]);
    let coast: Vec<f64> = steps.iter().filter(|s| !s.0).map(|s| s.1).collect();
    let arcs = steps.len() - coast.len();
    assert!(
        coast.len() > 100 && arcs > 100,
        "{} coast, {arcs} arc steps",
        coast.len()
    );
    let off = coast.iter().filter(|d| (*d - margin).abs() > 1e-9).count();
    assert_eq!(
        off,
        0,
        "{off} of {} coast steps not at the margin",
        coast.len()
    );
    // ... inside them below the law's drag plus the margin at some steps, above it at
    // others (the trim is two-sided), ...
    let (below, above) = steps.iter().filter(|s| s.0).fold((0, 0), |(b, a), s| {
        (
            b + usize::from(s.1 < s.2 + margin - 1e-9),
            a + usize::from(s.1 > s.2 + margin + 1e-9),
        )
    });
    assert!(
        below > arcs / 20 && above > arcs / 20,
        "arc steps below / above the law's drag: {below} / {above} of {arcs}"
    );
    // ... while with the default (1) the coast carries the trim at many steps.
    let steps1 = builder_steps(&[]);
    let coast1: Vec<f64> = steps1.iter().filter(|s| !s.0).map(|s| s.1).collect();
    let off1 = coast1.iter().filter(|d| (*d - margin).abs() > 1e-9).count();
    assert!(
        off1 > coast1.len() / 5,
        "default: {off1} of {} coast steps off the margin",
        coast1.len()
    );
    // The orbit means (3rd orbit, recorded by the world): every agent within 8 % of the
    // swarm's mean (measured −4.6 … +7.1 %), and the mean no longer above the law's
    // (D(0.12) + margin)·k̄·T as with the trim between the arcs (+8.8 % above): within
    // −5 … +3 % of it (measured 1.032 vs 1.070 m/s, −3.6 %: inside the arcs the LQR's
    // trim is two-sided, and its mean over this orbit is slightly negative).
    let (per_sat, predicted) = orbit_drag(&["control.sailing.coast_trim=0"]);
    let mean = per_sat.iter().sum::<f64>() / per_sat.len() as f64;
    eprintln!("coast_trim 0: orbit drag Δv {per_sat:.3?} m/s, mean {mean:.3}, law {predicted:.3}");
    for (k, d) in per_sat.iter().enumerate() {
        assert!(
            (d - mean).abs() < 0.08 * mean,
            "satellite {k}: orbit drag Δv {d:.3} m/s vs swarm mean {mean:.3}: {per_sat:?}"
        );
    }
    assert!(
        mean > 0.95 * predicted && mean < 1.03 * predicted,
        "swarm drag Δv {mean:.3} m/s over the orbit vs the law's D·k̄·T = {predicted:.3}"
    );
}

#[test]
fn phased_altitude_lost_matches_two_drag_dv_over_n() {
    // Point-mass gravity: the osculating semimajor axis is exact; near-circular orbit:
    // Δa = −2Δv_drag/n (Gauss), with the world's recorded drag Δv and n at the mean a.
    let sets: Vec<&str> = PHASED.iter().copied().chain(["sim.duration_h=4"]).collect();
    let s = scenario(SIX, &sets);
    let (sim, cmds, _, _) = run_recording(&s);
    let mu = s.earth.mu;
    let dt = s.sim.step_s;
    let (mut predicted, mut measured) = (0.0, 0.0);
    let n_sat = sim.satellites();
    for k in 0..n_sat {
        let first = cmds.iter().position(|c| c[k].is_some()).unwrap();
        let t_first = first as f64 * dt;
        let s0 = sim
            .truth
            .iter()
            .find(|(t, j, _)| *j == k && (*t - t_first).abs() < 1e-6)
            .unwrap()
            .2;
        let a0 = sma(mu, &s0);
        let a1 = sma(mu, &sim.prop.bodies[k].state);
        let nn = (mu / (0.5 * (a0 + a1)).powi(3)).sqrt();
        predicted -= 2.0 * sim.dv_drag[k] / nn;
        measured += a1 - a0;
    }
    let (predicted, measured) = (predicted / n_sat as f64, measured / n_sat as f64);
    assert!(measured < -2000.0, "drag lowered the orbit: {measured} m");
    assert!(
        ((measured - predicted) / predicted).abs() < 0.02,
        "Δa measured {measured:.0} m vs −2Δv_drag/n {predicted:.0} m"
    );
}

/// Per satellite of [`radial_damp_run`]: (b after the 1st orbit, b at the end, δa after
/// the 1st orbit, δa at the end, recorded lift Δv between the two), m and m/s.
type DampSat = (f64, f64, f64, f64, f64);
/// Per builder's arc step of [`radial_tilt_run`]: (θ flown, θ*(|w_y|), radial force / k,
/// ż error, lateral force / k).
type TiltStep = (f64, f64, f64, f64, f64);

/// In-plane ellipse error size b = |(C2, C3)| (HCW: z − z_c = C2 sin ωt + C3 cos ωt,
/// C2 = ż/ω, C3 = −2ẋ/ω − 3z) and drift δa = 2(ẋ/ω + 2z) of an error state.
fn ellipse_and_drift(p: V3, v: V3, w: f64) -> (f64, f64) {
    let (c2, c3) = (v.z / w, -2.0 * v.x / w - 3.0 * p.z);
    (c2.hypot(c3), 2.0 * (v.x / w + 2.0 * p.z))
}

/// SIX, 6 h, phased law, nobody building (`lift_tol_m` far above every amplitude) and
/// neither the in-plane LQR nor the out-of-plane damping (`y_damping = 0`): every
/// satellite flies the swarm level with all of its lift radial, `radial_damp` on or off. Per satellite: (ellipse
/// error b after the 1st orbit, b at the end, δa after the 1st orbit, δa at the end),
/// the world's recorded lift Δv between the two), every step's (radial force, ż
/// error) of every command with lateral force, and ω.
fn radial_damp_run(on: bool) -> (Vec<DampSat>, Vec<(f64, f64)>, f64) {
    let damp = format!("control.sailing.radial_damp={on}");
    let sets: Vec<&str> = PHASED
        .iter()
        .copied()
        .chain([
            "sim.duration_h=6",
            "control.sailing.lift_tol_m=1e6",
            "control.sailing.inplane=false",
            "control.sailing.y_damping=0",
            damp.as_str(),
        ])
        .collect();
    let s = scenario(SIX, &sets);
    let (n, w) = {
        let probe = Simulation::new(&s).expect("scenario");
        (probe.satellites(), probe.clock.omega0)
    };
    let orbit = (std::f64::consts::TAU / w / s.sim.step_s).round() as u64;
    let (mut first, mut last) = (vec![(0.0, 0.0); n], vec![(0.0, 0.0); n]);
    let mut lift0 = vec![0.0; n];
    let mut pushes = Vec::new();
    let sim = fly(&s, |sim, agents, cmds| {
        for (k, (a, cmd)) in agents.iter().zip(cmds).enumerate() {
            let (Some(cmd), d) = (cmd, a.sailing.last) else {
                continue;
            };
            assert!(!d.lifting, "nobody builds here");
            let eb = ellipse_and_drift(d.error_p, d.error_v, w);
            if sim.step == orbit {
                first[k] = eb;
                lift0[k] = sim.dv_lift[k];
            }
            last[k] = eb;
            if cmd.force.z.abs() > 1e-3 * cmd.k {
                pushes.push((cmd.force.z, d.error_v.z));
            }
        }
    });
    let per_sat = (0..n)
        .map(|k| {
            let lift = sim.dv_lift[k] - lift0[k];
            (first[k].0, last[k].0, first[k].1, last[k].1, lift)
        })
        .collect();
    (per_sat, pushes, w)
}

#[test]
fn radial_damp_shrinks_the_inplane_ellipse_for_free_and_leaves_the_drift() {
    // A radial Δv moves the ellipse phasor's C2 = ż/ω by Δv/ω and does not enter the
    // drift δa = 2(ẋ/ω + 2z) (HCW). With `radial_damp` the radial part of the lift that
    // is flown anyway (the swarm level's θ makes it; only its sign is chosen) points
    // against ż at every step, so the ellipse error b shrinks at the bang-bang rate
    // db/dt = (2/π) a_r/ω: over 5 orbits by (2/π)·Δv_lift/ω with the world's recorded
    // lift Δv (all of it radial here) while b stays well above zero — each satellite
    // within 20 % (measured −18 … +11 %: the errors are taken from the centroid, which
    // the other five's pushes move), their mean within 10 % (measured −6 %).
    // Alternating ±e3 (off) it does not move; the drift is the same either way.
    let (on, pushes, w) = radial_damp_run(true);
    let (off, _, _) = radial_damp_run(false);
    eprintln!("radial_damp on (b0, b1, da0, da1, lift Δv): {on:.3?}");
    eprintln!("radial_damp off (b0, b1, da0, da1, lift Δv): {off:.3?}");
    assert!(
        pushes.len() > 1000,
        "{} steps with radial force",
        pushes.len()
    );
    let along = pushes.iter().filter(|(f, vz)| f * vz > 0.0).count();
    assert_eq!(
        along,
        0,
        "{along} of {} radial pushes along ż",
        pushes.len()
    );
    let (mut checked, mut ratio) = (0, 0.0);
    for (k, (a, b)) in on.iter().zip(&off).enumerate() {
        let predicted = 2.0 / std::f64::consts::PI * a.4 / w;
        assert!(
            predicted > 100.0,
            "satellite {k}: predicted decrement {predicted:.0} m"
        );
        if a.1 > 150.0 {
            checked += 1;
            ratio += (a.0 - a.1) / predicted;
            assert!(
                ((a.0 - a.1) - predicted).abs() < 0.2 * predicted,
                "satellite {k}: ellipse error {:.0} → {:.0} m, (2/π)Δv_lift/ω = {predicted:.0} m",
                a.0,
                a.1
            );
        } else {
            assert!(
                a.0 - a.1 > 0.5 * a.0,
                "satellite {k}: {:.0} → {:.0} m",
                a.0,
                a.1
            );
        }
        assert!(
            (b.1 - b.0).abs() < 10.0,
            "satellite {k}: alternating, the ellipse error {:.0} → {:.0} m",
            b.0,
            b.1
        );
        // Drift: the same with or without (radial pushes do not change δa).
        assert!(
            (a.3 - a.2 - (b.3 - b.2)).abs() < 10.0,
            "satellite {k}: δa change {:.0} m (damped) vs {:.0} m (alternating)",
            a.3 - a.2,
            b.3 - b.2
        );
    }
    assert!(checked >= 4, "{checked} satellites far from b = 0");
    let ratio = ratio / checked as f64;
    assert!(
        (ratio - 1.0).abs() < 0.1,
        "mean decrement / (2/π)Δv_lift/ω = {ratio:.3}"
    );
}

/// SIX, 3 h, phased law with `radial_weight = 0.5`, no margin and no builders' trim
/// (the drag flown is exactly the law's), `radial_tilt` on or off: every building
/// satellite's arc step as (θ flown, θ* of |w_y| alone from the table, the radial
/// force / k, the ż error, lateral force / k), and the swarm's drag Δv over the run.
fn radial_tilt_run(on: bool) -> (Vec<TiltStep>, f64) {
    let tilt = format!("control.sailing.radial_tilt={on}");
    let sets: Vec<&str> = PHASED
        .iter()
        .copied()
        .chain([
            "sim.duration_h=3",
            "control.sailing.margin_drag=0",
            "control.sailing.lifter_trim=0",
            "control.sailing.radial_weight=0.5",
            tilt.as_str(),
        ])
        .collect();
    let s = scenario(SIX, &sets);
    let c = aero::AeroCoeffs {
        epsilon: 0.1,
        eta: 0.1,
    };
    let table = agent::arcs::ArcTable::new(&c);
    let mut out = Vec::new();
    let sim = fly(&s, |sim, agents, cmds| {
        for (a, cmd) in agents.iter().zip(cmds) {
            let (Some(cmd), d) = (cmd, a.sailing.last) else {
                continue;
            };
            if !(d.lifting && d.in_arc) || cmd.k <= 0.0 {
                continue;
            }
            // |w_y| = |ė_y|/(ωA) from the agent's error, with the clock's ω (the
            // tracking phase's differs from it by far less than a table step).
            let w = sim.clock.omega0;
            let wy = (-d.error_v.y / (w * d.amp_y)).abs();
            let star = table.best(wy, d.price).theta;
            let lat = cmd.force.y.hypot(cmd.force.z) / cmd.k;
            out.push((
                cmd.attitude.theta,
                star,
                cmd.force.z / cmd.k,
                d.error_v.z,
                lat,
            ));
        }
    });
    let drag = sim.dv_drag.iter().sum::<f64>();
    (out, drag)
}

#[test]
fn phased_radial_tilt_turns_the_lift_radially_and_keeps_the_laws_drag() {
    // With `radial_tilt` a builder's θ is the law's θ*(|w_y|) — the in-plane weight only
    // turns the lift towards the radial push that shrinks its ellipse error (−sign ż):
    // first order in in-plane control, nothing in drag. Without it the weight enters
    // |w| = hypot(w_y, w_z) and raises θ above θ*(|w_y|), and the drag with it.
    let (on, drag_on) = radial_tilt_run(true);
    let (off, drag_off) = radial_tilt_run(false);
    let (_, drag_none) = {
        // The same run without any radial weight: the law's own drag.
        let sets: Vec<&str> = PHASED
            .iter()
            .copied()
            .chain([
                "sim.duration_h=3",
                "control.sailing.margin_drag=0",
                "control.sailing.lifter_trim=0",
            ])
            .collect();
        let s = scenario(SIX, &sets);
        let (sim, _, _, _) = run_recording(&s);
        ((), sim.dv_drag.iter().sum::<f64>())
    };
    eprintln!(
        "swarm drag Δv: tilt {drag_on:.3}, raise {drag_off:.3}, no radial weight {drag_none:.3} m/s"
    );
    assert!(on.len() > 100, "{} arc steps", on.len());
    // θ within one table step (0.125°) of θ*(|w_y|) at every arc step.
    let off_star = on
        .iter()
        .filter(|s| (s.0 - s.1).abs() > 0.13f64.to_radians())
        .count();
    assert_eq!(
        off_star,
        0,
        "{off_star} of {} arc steps off θ*(|w_y|)",
        on.len()
    );
    // The lift is tilted (a radial part at many steps), and always against ż.
    let tilted: Vec<_> = on.iter().filter(|s| s.2.abs() > 0.05 * s.4).collect();
    assert!(
        tilted.len() > on.len() / 5,
        "{} of {} arc steps tilted",
        tilted.len(),
        on.len()
    );
    let along = tilted.iter().filter(|s| s.2 * s.3 > 0.0).count();
    assert_eq!(
        along,
        0,
        "{along} of {} tilted steps push along ż",
        tilted.len()
    );
    // Without the tilt θ is above θ*(|w_y|) at many steps; with it the swarm's drag is
    // the law's (no radial weight) within 2 %, and below the raised one's.
    let raised = off
        .iter()
        .filter(|s| s.0 > s.1 + 0.13f64.to_radians())
        .count();
    assert!(
        raised > off.len() / 5,
        "raise: {raised} of {} arc steps above θ*(|w_y|)",
        off.len()
    );
    assert!(
        (drag_on - drag_none).abs() < 0.02 * drag_none,
        "tilt: swarm drag Δv {drag_on:.3} vs the law's {drag_none:.3} m/s"
    );
    assert!(
        drag_off > drag_on,
        "raise {drag_off:.3} vs tilt {drag_on:.3} m/s"
    );
}
