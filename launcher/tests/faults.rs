//! Fault injection in the processes mode (issue #5): `[[faults]]` kill, stop, delay
//! and restart on a six-satellite swarm (2 simulated hours, 120 steps, 300 ms
//! deadline). Each run must finish (exit 0), list the fault in summary.json `faults`,
//! count missed commands for the faulted agent (and next to none for the others), and
//! leave no `skywriter-world`/`skywriter-agent` process and no file of the run in
//! /dev/shm or /tmp/iceoryx2 — also when the test fails ([`Guard`]).
//!
//! Assertions are on facts (counts of steps), with wide margins, not on timings.

use launcher::processes::run_files;
use msgs::scenario::{Fault, FaultAction};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");

mod common;
use common::{processes_with, run_id, tmp_dir, Guard};

/// Six satellites, 2 h, 300 ms deadline, plus `faults`; written to `dir`.
fn scenario(dir: &Path, faults: Vec<Fault>) -> PathBuf {
    let mut s = msgs::Scenario::from_file(
        Path::new(SCENARIO),
        &[
            "sim.duration_h=2".to_string(),
            "sim.deadline_ms=300".to_string(),
            "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]".to_string(),
        ],
    )
    .unwrap();
    s.faults = faults;
    let p = dir.join("faults.toml");
    fs::write(&p, s.to_toml()).unwrap();
    p
}

fn fault(at_h: f64, sat: usize, action: FaultAction) -> Fault {
    Fault {
        at_h,
        sat,
        action,
        duration_h: None,
        delay_ms: None,
    }
}

/// Runs the scenario with `faults` in the processes mode; returns summary.json after
/// checking exit 0 and no leftovers.
fn run(tag: &str, faults: Vec<Fault>) -> Value {
    let d = tmp_dir(tag);
    let scen = scenario(&d, faults);
    let out = d.join("out");
    let id = run_id();
    let child = Command::new(SKYWRITER)
        .arg("run")
        .arg(&scen)
        .arg("--out")
        .arg(&out)
        .arg("-q")
        .arg("--run-id")
        .arg(&id)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start skywriter");
    let mut g = Guard {
        child: Some(child),
        run_id: id.clone(),
    };
    let c = g.child.as_mut().unwrap();
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = c.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(180),
            "{tag}: the run did not end within 180 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut err = String::new();
    use std::io::Read;
    let _ = c.stderr.take().unwrap().read_to_string(&mut err);
    assert!(st.success(), "{tag}: skywriter run failed ({st}): {err}");
    // No process and no file of the run is left.
    let t0 = Instant::now();
    while !processes_with(&id).is_empty() && t0.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        processes_with(&id),
        Vec::<u32>::new(),
        "{tag}: processes left"
    );
    assert_eq!(run_files(&id), Vec::<PathBuf>::new(), "{tag}: files left");
    drop(g);
    let s: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let _ = fs::remove_dir_all(&d);
    assert_eq!(s["steps"], 120, "{tag}");
    s
}

fn missed(s: &Value) -> Vec<u64> {
    s["missed_by_agent"]
        .as_array()
        .expect("missed_by_agent")
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect()
}

/// The summary's faults with `action`, as (sat, step, result).
fn injected(s: &Value, action: &str) -> Vec<(u64, u64, String)> {
    s["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .filter(|f| f["action"] == action)
        .map(|f| {
            assert!(f["at_h"].is_f64() && f["wall_s"].is_f64(), "{f}");
            (
                f["sat"].as_u64().unwrap(),
                f["step"].as_u64().unwrap(),
                f["result"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// The other agents missed (next to) nothing.
fn others_quiet(m: &[u64], faulted: usize, tag: &str) {
    for (k, &x) in m.iter().enumerate() {
        if k != faulted {
            assert!(x <= 5, "{tag}: agent {k} missed {x} commands: {m:?}");
        }
    }
}

#[test]
fn kill_removes_the_agent_and_the_run_goes_on() {
    let s = run("kill", vec![fault(0.5, 2, FaultAction::Kill)]);
    assert_eq!(injected(&s, "kill"), vec![(2, 30, "ok".to_string())]);
    // The world's dead-node cleanup removed the killed agent's ports.
    assert!(
        s["faults"][0]["cleaned_after_s"].is_f64(),
        "{}",
        s["faults"]
    );
    let m = missed(&s);
    // Dead from step 30 to the end: 90 steps without a command.
    assert_eq!(m[2], 90, "{m:?}");
    others_quiet(&m, 2, "kill");
}

#[test]
fn stop_freezes_the_agent_for_its_duration() {
    let mut f = fault(0.5, 1, FaultAction::Stop);
    f.duration_h = Some(0.25);
    let s = run("stop", vec![f]);
    assert_eq!(injected(&s, "stop"), vec![(1, 30, "ok".to_string())]);
    assert_eq!(injected(&s, "cont"), vec![(1, 45, "ok".to_string())]);
    let m = missed(&s);
    // Stopped for steps 30..45; after SIGCONT it answers again.
    assert!((14..=25).contains(&m[1]), "{m:?}");
    others_quiet(&m, 1, "stop");
}

#[test]
fn delay_makes_the_agent_answer_late() {
    let mut f = fault(0.5, 3, FaultAction::Delay);
    f.duration_h = Some(0.25);
    f.delay_ms = Some(900.0);
    let s = run("delay", vec![f]);
    assert_eq!(injected(&s, "delay"), vec![(3, 30, "ok".to_string())]);
    assert_eq!(injected(&s, "delay_end"), vec![(3, 45, "ok".to_string())]);
    let m = missed(&s);
    // 900 ms late against a 300 ms deadline for steps 30..45: none of them in time.
    assert!((15..=25).contains(&m[3]), "{m:?}");
    others_quiet(&m, 3, "delay");
    let late = s["late_by_agent"].as_array().unwrap();
    assert!(late[3].as_u64().unwrap() > 0, "{late:?}");
}

#[test]
fn a_killed_agent_restarts_and_rejoins() {
    let s = run(
        "restart",
        vec![
            fault(0.5, 4, FaultAction::Kill),
            fault(1.0, 4, FaultAction::Restart),
        ],
    );
    assert_eq!(injected(&s, "kill"), vec![(4, 30, "ok".to_string())]);
    assert_eq!(injected(&s, "restart"), vec![(4, 60, "ok".to_string())]);
    let r = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["action"] == "restart")
        .unwrap();
    assert!(r["rejoined_after_s"].is_f64(), "{r}");
    let m = missed(&s);
    // Dead for steps 30..60, then answering again (a kill alone would miss 90).
    assert!((30..=40).contains(&m[4]), "{m:?}");
    others_quiet(&m, 4, "restart");
}
