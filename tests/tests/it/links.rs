//! Inter-satellite links (`[links]`, docs/links.md) on the cores: protocol-level facts
//! of the channel the world applies when it writes each agent's estimate, and what the
//! agents do with what they hear. Short runs of the thesis's «ИПМ» swarm (58
//! satellites) through the same in-process driver users run.

use agent::Controller;
use launcher::inprocess;
use model::frames::{relative_in_frame, Cartesian, OrbitalFrame};
use msgs::{Command, Estimate, Scenario};
use std::collections::BTreeSet;
use std::path::Path;
use world::Simulation;

fn ipm(sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_file(
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/ipm-350km.toml"
        )),
        &sets,
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a scenario step by step as the in-process driver does (every agent hears every
/// command), calling `look` after the channel has prepared each step's estimates, with
/// the agents at hand (a test may drop one: a kill, or put a new one: a restart).
fn drive(
    s: &Scenario,
    threads: usize,
    mut look: impl FnMut(&Simulation, &mut Vec<Option<Controller>>),
) -> Simulation {
    let mut sim = Simulation::new(s).expect("scenario");
    sim.threads = threads;
    let n = sim.satellites();
    let mut agents: Vec<Option<Controller>> = (0..n)
        .map(|k| Some(Controller::from_scenario(s, k, sim.pixels.clone())))
        .collect();
    while !sim.done() {
        sim.prepare_estimates();
        look(&sim, &mut agents);
        let cmds = inprocess::step_commands(&mut sim, &mut agents, &vec![true; n]);
        sim.step_with(&cmds);
    }
    sim.finish();
    sim
}

fn rows(sim: &Simulation) -> Vec<Option<Estimate>> {
    (0..sim.satellites()).map(|i| sim.estimate_of(i)).collect()
}

fn senders(e: &Estimate) -> Vec<usize> {
    e.peers.iter().map(|p| p.sat).collect()
}

fn dist(sim: &Simulation, i: usize, j: usize) -> f64 {
    (sim.prop.bodies[i].state.r - sim.prop.bodies[j].state.r).norm()
}

/// FNV-1a, 64 bits (the fixture's hash of truth.csv).
fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The in-process agents get each estimate on the task that makes it when the channel
/// is perfect (`Simulation::with_estimates`); the world process prepares the whole step
/// first and publishes `estimate_ref`. Both must hand over the same estimates, step
/// after step — with navigation noise, a satellite whose agent dies (it stops being
/// heard) and on two threads — and so give the same commands, link records and truth.
#[test]
fn estimates_made_where_they_are_used_are_the_prepared_ones() {
    let s = ipm(&[
        "sim.duration_h=3",
        "navigation.position_sigma_m=5",
        "navigation.velocity_sigma_mps=0.005",
    ]);
    assert!(s.links.is_perfect());
    let new = |s: &Scenario| {
        let mut sim = Simulation::new(s).expect("scenario");
        sim.threads = 2;
        let agents: Vec<Option<Controller>> = (0..sim.satellites())
            .map(|k| Some(Controller::from_scenario(s, k, sim.pixels.clone())))
            .collect();
        (sim, agents)
    };
    let (mut a, mut agents_a) = new(&s);
    let (mut b, mut agents_b) = new(&s);
    let n = a.satellites();
    let mut fused = 0;
    while !a.done() {
        if a.step == 40 {
            // Agent 7 dies: from the next step nobody hears it.
            agents_a[7] = None;
            agents_b[7] = None;
        }
        // a: each estimate made and used on one task (nothing prepared yet at this step).
        assert_ne!(a.links.prepared, Some(a.step));
        let got = a.with_estimates(&mut agents_a, |_, ag, e| {
            Some((e.clone(), ag.as_mut().map(|g| g.command(e))))
        });
        assert_eq!(a.links.prepared, Some(a.step));
        fused += got.iter().flatten().count();
        let (seen, cmds_a): (Vec<Option<Estimate>>, Vec<Option<Command>>) = got
            .into_iter()
            .map(|r| match r {
                Some((e, c)) => (Some(e), c),
                None => (None, None),
            })
            .unzip();
        // What the channel keeps is what it handed over.
        for (i, e) in seen.iter().enumerate() {
            assert_eq!(e.as_ref(), a.estimate_ref(i), "step {} sat {i}", a.step);
        }
        // b: prepared first, then read.
        b.prepare_estimates();
        let prepared: Vec<Option<Estimate>> = (0..n).map(|i| b.estimate_of(i)).collect();
        assert_eq!(seen, prepared, "step {}", a.step);
        let cmds_b: Vec<Option<Command>> = agents_b
            .iter_mut()
            .enumerate()
            .map(|(i, ag)| Some(ag.as_mut()?.command(b.estimate_ref(i)?)))
            .collect();
        assert_eq!(cmds_a, cmds_b, "step {}", a.step);
        a.step_with(&cmds_a);
        b.step_with(&cmds_b);
    }
    a.finish();
    b.finish();
    assert!(fused > 0);
    let last = |sim: &Simulation| {
        let r = sim.links.records.last().unwrap();
        (
            r.components,
            r.largest,
            r.heard_mean,
            r.known_mean,
            r.age_mean_s,
        )
    };
    // Agent 7 unheard since step 41: 57 of 58 heard, the last one remembered until its
    // peer timeout.
    assert_eq!(last(&a), last(&b));
    assert_eq!(last(&a).1, 57);
    assert_eq!(a.links.records.len(), b.links.records.len());
    assert!(a.truth == b.truth, "truth differs");
}

#[test]
fn perfect_links_reproduce_the_truth_of_the_build_before_links() {
    // tests/fixtures/links_main_truth.json: truth.csv of the same runs by the binary
    // built before the link model existed (tools/fixtures/gen_links_main_truth.sh).
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fixtures/links_main_truth.json"
    ))
    .unwrap();
    let fx: serde_json::Value = serde_json::from_str(&text).unwrap();
    let variants = fx["variants"].as_array().unwrap();
    assert_eq!(variants.len(), 5);
    let dir = std::env::temp_dir().join(format!("skyw-links-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for v in variants {
        let name = v["name"].as_str().unwrap();
        let sets: Vec<&str> = v["set"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap())
            .collect();
        let s = ipm(&sets);
        assert!(s.links.is_perfect());
        let sim = inprocess::run(&s, 2, &mut |_, _, _| {}).expect("run");
        let path = dir.join(format!("{name}.csv"));
        world::rundir::write_truth(&path, &sim.truth).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let rows = bytes.iter().filter(|b| **b == b'\n').count() - 1;
        assert_eq!(rows as u64, v["rows"].as_u64().unwrap(), "{name}: rows");
        assert_eq!(
            format!("{:016x}", fnv1a64(&bytes)),
            v["fnv1a64"].as_str().unwrap(),
            "{name}: truth.csv differs from the build before links"
        );
        // Every agent heard all separated peers, every step.
        let last = sim.links.records.last().unwrap();
        assert_eq!((last.components, last.largest), (1, 58), "{name}");
        assert_eq!(last.heard_mean, 57.0, "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn out_of_range_peers_never_appear_in_a_row_and_the_k_nearest_always_do() {
    for k in [0usize, 5] {
        let s = ipm(&[
            "sim.duration_h=2",
            "links.model=range",
            "links.range_m=2000",
            &format!("links.max_neighbors={k}"),
        ]);
        let (mut within, mut beyond) = (0u64, 0u64);
        drive(&s, 2, |sim, _| {
            let sep = sim.separated();
            for (i, row) in rows(sim).iter().enumerate() {
                let Some(row) = row else {
                    assert!(!sim.prop.bodies[i].separated);
                    continue;
                };
                let mut cand: Vec<usize> = sep
                    .iter()
                    .copied()
                    .filter(|j| *j != i && dist(sim, i, *j) <= 2000.0)
                    .collect();
                within += cand.len() as u64;
                beyond += (sep.len() - 1 - cand.len()) as u64;
                if k > 0 && cand.len() > k {
                    cand.sort_by(|a, b| dist(sim, i, *a).total_cmp(&dist(sim, i, *b)));
                    cand.truncate(k);
                    cand.sort();
                }
                assert_eq!(senders(row), cand, "step {} row {i}", sim.step);
                for p in &row.peers {
                    assert!(dist(sim, i, p.sat) <= 2000.0);
                }
            }
        });
        // Not vacuous: many pairs on both sides of the reach.
        assert!(
            within > 10_000 && beyond > 10_000,
            "{within} within, {beyond} beyond"
        );
    }
}

#[test]
fn the_measured_loss_rate_is_within_three_sigma_of_links_loss() {
    for p in [0.05, 0.3, 0.7] {
        let s = ipm(&["sim.duration_h=2", &format!("links.loss={p}")]);
        let mut lost_rows = 0u64;
        let sim = drive(&s, 2, |sim, _| {
            let sep = sim.separated().len();
            for row in rows(sim).iter().flatten() {
                lost_rows += (sep - 1 - row.peers.len()) as u64;
            }
        });
        let (sent, lost) = (sim.links.sent, sim.links.lost);
        let rate = lost as f64 / sent as f64;
        let sigma = (p * (1.0 - p) / sent as f64).sqrt();
        assert!(sent > 300_000, "{sent} packets");
        assert!(
            (rate - p).abs() < 3.0 * sigma,
            "loss {p}: measured {rate:.5} over {sent} packets (3σ = {:.5})",
            3.0 * sigma
        );
        // The counter is what the rows lack (the final step is prepared but not driven).
        let fin = sim.links.records.last().unwrap();
        assert_eq!(lost_rows, lost - fin.lost);
    }
}

#[test]
fn a_partition_yields_two_components_for_exactly_its_window() {
    let s = ipm(&[
        "sim.duration_h=2",
        "faults=[{at_h = 1.0, action = \"partition\", duration_h = 0.5, groups = [[0,1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20,21,22,23,24,25,26,27,28]]}]",
    ]);
    let sim = drive(&s, 2, |sim, _| {
        let open = (60..90).contains(&sim.step);
        let all = sim.separated().len() == 58;
        for (i, row) in rows(sim).iter().enumerate() {
            let Some(row) = row else { continue };
            let crossing = row.peers.iter().any(|p| (p.sat < 29) != (i < 29));
            if open {
                assert!(!crossing, "step {} row {i} crosses the partition", sim.step);
                assert_eq!(row.peers.len(), 28, "two groups of 29");
            } else if all {
                assert_eq!(row.peers.len(), 57, "step {}: everybody heard", sim.step);
            }
        }
    });
    for r in &sim.links.records {
        let open = (60..90).contains(&r.step);
        assert_eq!(r.components, if open { 2 } else { 1 }, "step {}", r.step);
        if open {
            assert_eq!(r.largest, 29);
        }
    }
    let log: Vec<(&str, u64)> = sim
        .links
        .log
        .iter()
        .map(|f| (f["action"].as_str().unwrap(), f["step"].as_u64().unwrap()))
        .collect();
    assert_eq!(log, vec![("partition", 60), ("partition_end", 90)]);
}

#[test]
fn a_jammed_satellite_hears_nothing_and_is_heard_by_nobody() {
    // With a latency of 2 steps, packets in flight when the jam begins are lost too,
    // and the last ones sent during the jam arrive (empty) two steps after it.
    let s = ipm(&[
        "sim.duration_h=2",
        "links.latency_steps=2",
        "faults=[{at_h = 1.0, sat = 7, action = \"jam\", duration_h = 0.5}]",
    ]);
    let mut heard_before = 0;
    let sim = drive(&s, 2, |sim, _| {
        let r = rows(sim);
        let seven = r[7].as_ref().map(|e| e.peers.len()).unwrap_or(0);
        let in_others = r
            .iter()
            .flatten()
            .filter(|e| e.sat != 7 && e.peers.iter().any(|p| p.sat == 7))
            .count();
        if (60..92).contains(&sim.step) {
            assert_eq!(seven, 0, "step {}: the jammed row has peers", sim.step);
            assert_eq!(in_others, 0, "step {}: heard by {in_others}", sim.step);
        } else if sim.step >= 10 {
            assert!(seven > 0 && in_others > 0, "step {}", sim.step);
            heard_before += 1;
        }
    });
    assert!(heard_before > 60);
    for r in &sim.links.records {
        let open = (60..90).contains(&r.step);
        assert_eq!(r.components, if open { 2 } else { 1 }, "step {}", r.step);
    }
    assert!(
        sim.links.blocked > 0,
        "packets in flight at the jam's start are blocked"
    );
}

#[test]
fn a_row_carries_the_states_measured_latency_steps_before() {
    let s = ipm(&["sim.duration_h=1", "links.latency_steps=3"]);
    let mut checked = 0;
    drive(&s, 1, |sim, _| {
        let k = sim.step;
        let at = |step: u64, sat: usize| -> Option<Cartesian> {
            sim.truth
                .iter()
                .find(|(t, s, _)| *t == step as f64 * 60.0 && *s == sat)
                .map(|x| x.2)
        };
        for row in rows(sim).iter().flatten() {
            if k < 3 {
                assert!(row.peers.is_empty(), "nothing has arrived at step {k}");
                continue;
            }
            let Some(si) = at(k - 3, row.sat) else {
                assert!(row.peers.is_empty());
                continue;
            };
            let f = OrbitalFrame::from_state(&si);
            for p in &row.peers {
                let sj = at(k - 3, p.sat).expect("sender separated at the send step");
                assert_eq!(p.rel, relative_in_frame(&f, &si, &sj), "step {k}");
                checked += 1;
            }
        }
    });
    assert!(checked > 50_000, "{checked}");
}

#[test]
fn broadcasts_are_spread_over_the_period() {
    let s = ipm(&[
        "sim.duration_h=1",
        "links.period_steps=4",
        "control.peer_timeout_s=300",
    ]);
    drive(&s, 2, |sim, _| {
        let sep = sim.separated();
        for row in rows(sim).iter().flatten() {
            let want: Vec<usize> = sep
                .iter()
                .copied()
                .filter(|j| *j != row.sat && *j as u64 % 4 == sim.step % 4)
                .collect();
            assert_eq!(senders(row), want, "step {}", sim.step);
        }
    });
}

#[test]
fn an_agent_that_stops_commanding_stops_being_heard() {
    // Agent 3 dies at step 30 (no command from step 30 on) and is restarted at step 50.
    let s = ipm(&["sim.duration_h=1.2"]);
    let base = s.clone();
    let mut seen = Vec::new();
    drive(&s, 2, |sim, agents| {
        if sim.step == 30 {
            agents[3] = None;
        }
        if sim.step == 50 {
            agents[3] = Some(Controller::from_scenario(&base, 3, sim.pixels.clone()));
        }
        let r = rows(sim);
        let hearers = r
            .iter()
            .flatten()
            .filter(|e| e.peers.iter().any(|p| p.sat == 3))
            .count();
        if sim.prop.bodies[3].separated {
            seen.push((sim.step, hearers, sim.separated().len()));
        }
    });
    assert!(seen.len() > 60);
    for (step, hearers, sep) in seen {
        if step <= 30 || step >= 51 {
            assert_eq!(hearers, sep - 1, "step {step}: heard by every other");
        } else {
            assert_eq!(hearers, 0, "step {step}: a silent agent is heard");
        }
    }
}

#[test]
fn the_channel_does_not_depend_on_the_thread_count() {
    let s = ipm(&[
        "sim.duration_h=2",
        "links.model=range",
        "links.range_m=3000",
        "links.max_neighbors=8",
        "links.loss=0.2",
        "links.latency_steps=1",
        "links.period_steps=2",
        "navigation.position_sigma_m=10",
        "faults=[{at_h = 0.8, sat = 4, action = \"jam\", duration_h = 0.3}, {at_h = 1.2, action = \"partition\", duration_h = 0.3, groups = [[0,1,2,3,4,5,6,7,8,9]]}]",
    ]);
    let one = inprocess::run(&s, 1, &mut |_, _, _| {}).unwrap();
    let two = inprocess::run(&s, 2, &mut |_, _, _| {}).unwrap();
    assert_eq!(one.truth.len(), two.truth.len());
    assert!(one
        .truth
        .iter()
        .zip(&two.truth)
        .all(|(a, b)| a.0 == b.0 && a.1 == b.1 && a.2.r == b.2.r && a.2.v == b.2.v));
    let json = |sim: &Simulation| serde_json::to_string(&sim.links.records).unwrap();
    assert_eq!(json(&one), json(&two));
    assert!(one.links.lost > 0 && one.links.blocked > 0);
}

#[test]
fn range_links_that_reach_everybody_change_nothing_for_any_law() {
    for law in ["curvilinear", "cartesian", "sailing"] {
        let sets = ["sim.duration_h=1", &format!("control.law={law}")];
        let all = inprocess::run(&ipm(&sets), 2, &mut |_, _, _| {}).unwrap();
        let mut wide_sets = sets.to_vec();
        wide_sets.extend(["links.model=range", "links.range_m=1e6"]);
        let wide = inprocess::run(&ipm(&wide_sets), 2, &mut |_, _, _| {}).unwrap();
        assert!(
            all.truth
                .iter()
                .zip(&wide.truth)
                .all(|(a, b)| a.2.r == b.2.r && a.2.v == b.2.v),
            "{law}"
        );
    }
}

#[test]
fn stale_states_are_carried_to_the_present_by_hcw() {
    // Latency 2 steps (120 s): what the agents use, after the HCW propagation of their
    // peer memory, against the true relative state now and against the stale state
    // as it arrived. Measured: 2.4 m mean error propagated, 243 m stale (relative
    // velocities of metres per second; what HCW cannot know is mostly the peers' own
    // control, up to ~4e-4 m/s² in force mode, ½·a·t² ≈ 3 m over 120 s).
    let s = ipm(&["sim.duration_h=1.5", "links.latency_steps=2"]);
    let (mut err_prop, mut err_stale, mut n) = (0.0, 0.0, 0u64);
    drive(&s, 2, |sim, agents| {
        if sim.step < 40 {
            return;
        }
        for (i, a) in agents.iter().enumerate() {
            let (Some(a), Some(row)) = (a, sim.estimate_of(i)) else {
                continue;
            };
            let mut m = a.memory.clone();
            m.hear(&row, i, 120.0);
            let now = m.estimate(&row);
            let si = sim.prop.bodies[i].state;
            let f = OrbitalFrame::from_state(&si);
            for (p, stale) in now.peers.iter().zip(row.peers.iter()) {
                assert_eq!(p.sat, stale.sat);
                let truth = relative_in_frame(&f, &si, &sim.prop.bodies[p.sat].state);
                err_prop += (p.rel.p - truth.p).norm();
                err_stale += (stale.rel.p - truth.p).norm();
                n += 1;
            }
        }
    });
    let (ep, es) = (err_prop / n as f64, err_stale / n as f64);
    assert!(n > 50_000);
    assert!(ep < 0.1 * es, "propagated {ep:.2} m, stale {es:.2} m");
    assert!(ep < 10.0, "propagated {ep:.2} m");
}

#[test]
fn agents_average_over_the_peers_they_have_heard() {
    // A 1 km reach: each agent's eq. (12) runs over the peers in its memory (heard
    // within control.peer_timeout_s), which is more than this step's row (peers that
    // just left the reach) and far less than the swarm.
    let s = ipm(&[
        "sim.duration_h=1",
        "links.model=range",
        "links.range_m=1000",
    ]);
    let (mut checked, mut more_than_row) = (0, 0);
    drive(&s, 2, |sim, agents| {
        if sim.step < 30 {
            return;
        }
        for (i, a) in agents.iter().enumerate() {
            let (Some(a), Some(row)) = (a.as_ref(), sim.estimate_of(i)) else {
                continue;
            };
            // A copy: the driver gives the real agent this step's estimate.
            let mut a = a.clone();
            let c: Command = a.command(&row);
            let known = a.memory.estimate(&row);
            let ids: BTreeSet<usize> = known.peers.iter().map(|p| p.sat).collect();
            assert!(row.peers.iter().all(|p| ids.contains(&p.sat)));
            if known.peers.is_empty() {
                continue;
            }
            // Eq. (12): the pairs beyond the threshold, or all when none is.
            let far = a
                .pair_errors(&known)
                .iter()
                .filter(|e| e.error.p.norm() > s.control.threshold_m)
                .count();
            let want = if far > 0 { far } else { known.peers.len() };
            assert_eq!(c.averaged as usize, want, "agent {i} step {}", sim.step);
            assert!(ids.len() < 57);
            checked += 1;
            if ids.len() > row.peers.len() {
                more_than_row += 1;
            }
        }
    });
    assert!(
        checked > 1000 && more_than_row > 100,
        "{checked} {more_than_row}"
    );
}
