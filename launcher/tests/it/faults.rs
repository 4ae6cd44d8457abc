//! Fault injection in the processes mode: `[[faults]]` kill, stop, delay
//! and restart on a six-satellite swarm (2 simulated hours, 120 steps, 300 ms
//! deadline). Each run must finish (exit 0), list the fault in summary.json `faults`,
//! count missed commands for the faulted agent (and next to none for the others), and
//! leave no `skywriter-world`/`skywriter-agent` process and no file of the run in
//! /dev/shm or /dev/shm/iceoryx2 — also when the test fails ([`Guard`]).
//!
//! Assertions are on facts (counts of steps), with wide margins, not on timings: waits
//! are for readiness signals (`pids.json`, the world's progress lines, a process's
//! exit) bounded only by generous hang guards, and measured times are printed.

use launcher::processes::run_files;
use msgs::scenario::{Fault, FaultAction};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");

use crate::common::{assert_no_leftovers, run_id, tmp_dir, wait_for, Guard};

/// Hang guard of a whole run (not a claim about speed).
const HANG: Duration = Duration::from_secs(900);

/// Six satellites, 2 h, 300 ms deadline, plus `faults`; written to `dir`.
fn scenario(dir: &Path, faults: Vec<Fault>) -> PathBuf {
    scenario_h(dir, faults, 2.0)
}

/// [`scenario`] over `hours`.
fn scenario_h(dir: &Path, faults: Vec<Fault>, hours: f64) -> PathBuf {
    let mut s = msgs::Scenario::from_file(
        Path::new(SCENARIO),
        &[
            format!("sim.duration_h={hours}"),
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
        groups: None,
    }
}

/// Starts `skywriter run SCEN --out OUT -q --run-id ID` (processes mode), stderr piped.
fn start(scen: &Path, out: &Path, id: &str) -> Guard {
    let child = Command::new(SKYWRITER)
        .arg("run")
        .arg(scen)
        .arg("--out")
        .arg(out)
        .arg("-q")
        .arg("--run-id")
        .arg(id)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start skywriter");
    Guard::new(child, id)
}

/// Mean over the second hour (t ≥ 1 h) of the live image's median error, m, from a
/// run directory's steps.csv. The median oscillates within each orbit (91 min), so one
/// step's value says little; its mean over most of an orbit is the trend.
fn live_trend_m(out: &Path) -> f64 {
    let text = fs::read_to_string(out.join("steps.csv")).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (t, m) = (col("t_s"), col("live_median_m"));
    let v: Vec<f64> = lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|r| r[t].parse::<f64>().unwrap() >= 3600.0)
        .map(|r| r[m].parse::<f64>().unwrap())
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Runs the scenario with `faults` in the processes mode; returns summary.json (with
/// the live error trend of [`live_trend_m`] added as `live_trend_m`) after checking
/// exit 0 and no leftovers.
fn run(tag: &str, faults: Vec<Fault>) -> Value {
    let d = tmp_dir(tag);
    let scen = scenario(&d, faults);
    let out = d.join("out");
    let id = run_id();
    let mut g = start(&scen, &out, &id);
    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "{tag}: skywriter run failed ({st}): {err}");
    // No process and no file of the run is left (checked before the guard's cleanup).
    assert_no_leftovers(&id);
    drop(g);
    let mut s: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    s["live_trend_m"] = live_trend_m(&out).into();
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

/// The other agents missed (next to) nothing: their step rate is unaffected.
fn others_quiet(m: &[u64], faulted: usize, tag: &str) {
    for (k, &x) in m.iter().enumerate() {
        if k != faulted {
            assert!(x <= 5, "{tag}: agent {k} missed {x} commands: {m:?}");
        }
    }
}

/// The live error trend ([`live_trend_m`]) of [`scenario`] without faults and with
/// `control.law = "off"`, in-process (which equals the processes mode without faults
/// bit for bit), m. Measured: 484 m and 838 m.
fn references_m() -> (f64, f64) {
    static B: std::sync::OnceLock<(f64, f64)> = std::sync::OnceLock::new();
    *B.get_or_init(|| {
        let d = tmp_dir("baseline");
        let trend = |sets: &[String]| {
            let s = msgs::Scenario::from_file(&scenario(&d, vec![]), sets).unwrap();
            let sim = launcher::inprocess::run(&s, 1, &mut |_, _, _| {}).unwrap();
            let v: Vec<f64> = sim
                .records
                .iter()
                .filter(|r| r.t_s >= 3600.0)
                .map(|r| r.image_live.median_m)
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        let r = (trend(&[]), trend(&["control.law=off".to_string()]));
        let _ = fs::remove_dir_all(&d);
        r
    })
}

/// The image of the live satellites keeps converging as in the same run without
/// faults: its error trend over the second hour is within a quarter of what control
/// buys (the gap to the uncontrolled run) of the fault-free trend. Measured in-process:
/// fault-free 484 m, uncontrolled 838 m, so the bound is 572 m; kill 399 m (five
/// satellites left), stop 481 m, delay 483 m, restart 514 m.
fn trend_unaffected(s: &Value, tag: &str) {
    let live = s["live_trend_m"].as_f64().expect("live_trend_m");
    let (base, off) = references_m();
    assert!(
        off > base + 200.0,
        "control must matter here: {base:.0} vs {off:.0} m"
    );
    let bound = base + 0.25 * (off - base);
    println!("{tag}: live trend {live:.0} m (fault-free {base:.0} m, uncontrolled {off:.0} m, bound {bound:.0} m)");
    assert!(
        live <= bound,
        "{tag}: live image median {live:.0} m over the second hour; {base:.0} m without the fault, {off:.0} m without control"
    );
    assert!(
        s["final_live"]["median_m"].as_f64().is_some(),
        "{tag}: final_live"
    );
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
    trend_unaffected(&s, "kill");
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
    trend_unaffected(&s, "stop");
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
    trend_unaffected(&s, "delay");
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
    trend_unaffected(&s, "restart");
}

#[test]
fn kills_agree_across_modes_and_each_costs_no_deadline() {
    // Agents 2 and 4 killed at 0.5 h and 1 h. The world orders each kill and expects
    // nothing from that agent afterwards (no deadline waited in vain); a dead satellite
    // holds its last command in both modes, and the other agents leave it out after
    // the same 300 s: the processes run is the in-process run bit for bit, and neither
    // counts a missed command.
    let d = tmp_dir("kill-modes");
    let scen = scenario(
        &d,
        vec![
            fault(0.5, 2, FaultAction::Kill),
            fault(1.0, 4, FaultAction::Kill),
        ],
    );
    let (proc_out, inproc_out) = (d.join("proc"), d.join("inproc"));
    let id = run_id();
    let mut g = start(&scen, &proc_out, &id);
    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "processes: {err}");
    assert_no_leftovers(&id);
    drop(g);
    let c = Command::new(SKYWRITER)
        .arg("run")
        .arg(&scen)
        .args(["--in-process", "-q", "--out"])
        .arg(&inproc_out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut gi = Guard::new(c, &run_id());
    let (st, _, err) = gi.finish(HANG);
    assert!(st.success(), "in-process: {err}");
    let summary = |dir: &Path| -> Value {
        serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    let (p, i) = (summary(&proc_out), summary(&inproc_out));
    for s in [&p, &i] {
        assert_eq!(
            s["missed_commands"], 0,
            "no deadline waited for a kill: {s}"
        );
        assert_eq!(missed(s)[2], 90, "{s}");
        assert_eq!(missed(s)[4], 60, "{s}");
    }
    assert_eq!(missed(&p), missed(&i));
    assert_eq!(p["final_live"], i["final_live"]);
    assert!(
        fs::read(proc_out.join("truth.csv")).unwrap()
            == fs::read(inproc_out.join("truth.csv")).unwrap(),
        "truth.csv differs between the modes"
    );
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn an_unannounced_death_costs_one_missed_deadline() {
    // Agent 2 SIGKILLed by hand (the world is not told): the world waits for it once,
    // until the deadline, then cleans up the dead node and expects it no more. Agent 5
    // answers 100 ms late to pace the run; the 2 s deadline leaves room for a loaded
    // machine, so the only miss is the dead agent's.
    let mut pace = fault(0.0, 5, FaultAction::Delay);
    pace.duration_h = Some(4.0);
    pace.delay_ms = Some(100.0);
    let d = tmp_dir("unannounced");
    let mut s = msgs::Scenario::from_file(&scenario_h(&d, vec![pace], 3.0), &[]).unwrap();
    s.sim.deadline_ms = 2000.0;
    let scen = d.join("unannounced.toml");
    fs::write(&scen, s.to_toml()).unwrap();
    let out = d.join("out");
    let id = run_id();
    let mut g = start(&scen, &out, &id);
    let p = wait_pids(&out, "stepping", |p| p["stepping"] == true);
    let pid2 = p["agents"][2].as_u64().expect("agent 2 listed") as u32;
    crate::common::kill(pid2, libc::SIGKILL);
    wait_pids(&out, "agent 2 reaped", |p| p["agents"][2].is_null());
    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    assert_no_leftovers(&id);
    drop(g);
    let s: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let m = missed(&s);
    assert!(m[2] > 10, "dead to the end: {m:?}");
    others_quiet(&m, 2, "unannounced");
    assert_eq!(
        s["missed_commands"], 1,
        "one deadline waited in vain for the dead agent: {m:?}"
    );
    let _ = fs::remove_dir_all(&d);
}

/// `skywriter fault DIR ACTION SAT`: (status, stdout + stderr).
fn fault_cmd(dir: &Path, action: &str, sat: usize) -> (bool, String) {
    let o = Command::new(SKYWRITER)
        .arg("fault")
        .arg(dir)
        .arg(action)
        .arg(sat.to_string())
        .output()
        .expect("run skywriter fault");
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

fn pids(dir: &Path) -> Value {
    fs::read_to_string(dir.join("pids.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// Waits until `ok(pids.json)` holds (a readiness signal; 5 min is a hang guard).
fn wait_pids(dir: &Path, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
    let mut last = Value::Null;
    let t = wait_for(what, Duration::from_secs(300), || {
        last = pids(dir);
        ok(&last)
    });
    println!("{what}: {:.2} s", t.as_secs_f64());
    last
}

#[test]
fn faults_by_hand_with_skywriter_fault_and_with_signals_to_the_listed_pids() {
    // Agent 5 answers 100 ms late (well inside the 300 ms deadline) for the whole run:
    // it paces the world at < 10 steps/s, so the 6 h run lasts ≥ 36 s of wall time,
    // time to act on it by hand.
    let mut pace = fault(0.0, 5, FaultAction::Delay);
    pace.duration_h = Some(7.0);
    pace.delay_ms = Some(100.0);
    let d = tmp_dir("manual");
    let scen = scenario_h(&d, vec![pace], 6.0);
    let out = d.join("out");
    let id = run_id();
    let mut g = start(&scen, &out, &id);
    // As the README does it: `skywriter fault` at once after `skywriter run … &`. It
    // waits for pids.json and for the run to be stepping, then acts (here: a restart of
    // a running agent, refused with the reason and a non-zero exit).
    let (ok, msg) = fault_cmd(&out, "restart", 3);
    assert!(!ok && msg.contains("is running"), "{msg}");

    let p = wait_pids(&out, "stepping", |p| p["stepping"] == true);
    let agent = |p: &Value, k: usize| p["agents"][k].as_u64().map(|x| x as u32);
    let pid2 = agent(&p, 2).expect("agent 2 listed");
    assert_eq!(p["launcher"].as_u64(), Some(g.pid() as u64));
    assert!(p["world"].as_u64().is_some());

    // kill, then restart, through the control socket.
    let (ok, msg) = fault_cmd(&out, "kill", 2);
    assert!(ok, "{msg}");
    assert!(msg.contains("kill agent 2: ok"), "{msg}");
    wait_pids(&out, "agent 2 reaped", |p| p["agents"][2].is_null());
    assert!(
        !launcher::processes::pid_alive(pid2),
        "agent 2 (pid {pid2}) still alive"
    );
    let (ok, msg) = fault_cmd(&out, "restart", 2);
    assert!(ok, "{msg}");
    let p = wait_pids(&out, "agent 2 restarted", |p| p["agents"][2].is_u64());
    assert_ne!(agent(&p, 2), Some(pid2));
    // Refused, with the reason and a non-zero exit.
    let (ok, msg) = fault_cmd(&out, "kill", 9);
    assert!(!ok && msg.contains("bad satellite"), "{msg}");
    let (ok, msg) = fault_cmd(&out, "explode", 1);
    assert!(!ok && msg.contains("unknown action"), "{msg}");
    // stop and cont.
    assert!(fault_cmd(&out, "stop", 1).0);
    std::thread::sleep(Duration::from_millis(1500));
    assert!(fault_cmd(&out, "cont", 1).0);
    // A plain SIGKILL to a listed pid: a fault, not a failure of the run.
    let pid4 = agent(&pids(&out), 4).expect("agent 4 listed");
    crate::common::kill(pid4, libc::SIGKILL);
    wait_pids(&out, "agent 4 reaped", |p| p["agents"][4].is_null());

    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    assert_no_leftovers(&id);
    drop(g);

    let p = pids(&out);
    assert_eq!(p["running"], false, "{p}");
    assert!(!out.join("control.sock").exists());
    let (ok, msg) = fault_cmd(&out, "kill", 1);
    assert!(!ok && msg.contains("not running"), "{msg}");

    let s: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let manual: Vec<(String, u64, String)> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["source"].is_string() && f["result"] == "ok")
        .map(|f| {
            assert!(f["at_h"].is_f64() && f["step"].is_u64(), "{f}");
            (
                f["action"].as_str().unwrap().to_string(),
                f["sat"].as_u64().unwrap(),
                f["source"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let m = |a: &str, k: u64, src: &str| (a.to_string(), k, src.to_string());
    assert_eq!(
        manual,
        vec![
            m("kill", 2, "manual"),
            m("restart", 2, "manual"),
            m("stop", 1, "manual"),
            m("cont", 1, "manual"),
            m("kill", 4, "signal 9"),
        ],
        "{}",
        s["faults"]
    );
    // The refused restart is recorded with its reason.
    assert!(
        s["faults"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f["action"] == "restart"
                && f["sat"] == 3
                && f["result"].as_str().unwrap().starts_with("err")),
        "{}",
        s["faults"]
    );
    let missed = missed(&s);
    assert!(missed[4] > 10, "agent 4 dead to the end: {missed:?}");
    assert!(missed[0] <= 5, "agent 0 untouched: {missed:?}");
    let _ = fs::remove_dir_all(&d);
}

/// `skywriter fault DIR ARGS…`: (status, stdout + stderr).
fn fault_args(dir: &Path, args: &[&str]) -> (bool, String) {
    let o = Command::new(SKYWRITER)
        .arg("fault")
        .arg(dir)
        .args(args)
        .output()
        .expect("run skywriter fault");
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

/// The link columns of steps.csv: (step, components, largest) per row.
fn components(out: &Path) -> Vec<(u64, u64, u64)> {
    let t = fs::read_to_string(out.join("steps.csv")).unwrap();
    let mut lines = t.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (s, c, l) = (col("step"), col("links_components"), col("links_largest"));
    lines
        .map(|x| {
            let f: Vec<&str> = x.split(',').collect();
            (
                f[s].parse().unwrap(),
                f[c].parse().unwrap(),
                f[l].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn link_faults_by_hand_jam_and_partition() {
    // Paced as in the test above (agent 5 answers 100 ms late): 3 h, ≥ 18 s of wall.
    let mut pace = fault(0.0, 5, FaultAction::Delay);
    pace.duration_h = Some(4.0);
    pace.delay_ms = Some(100.0);
    let d = tmp_dir("manual-links");
    let scen = scenario_h(&d, vec![pace], 3.0);
    let out = d.join("out");
    let id = run_id();
    let mut g = start(&scen, &out, &id);
    wait_pids(&out, "stepping", |p| p["stepping"] == true);
    // Refused with the reason and a non-zero exit.
    for (args, why) in [
        (vec!["jam", "6", "--hours", "1"], "satellites 0..5"),
        (vec!["jam", "1"], "needs --hours"),
        (
            vec!["partition", "0-2", "2-5", "--hours", "1"],
            "given twice",
        ),
        (vec!["partition", "0-2", "--hours", "1"], "two groups"),
        (vec!["kill", "1", "--hours", "1"], "no --hours"),
    ] {
        let (ok, msg) = fault_args(&out, &args);
        assert!(!ok && msg.contains(why), "{args:?}: {msg}");
    }
    let (ok, msg) = fault_args(&out, &["jam", "1", "--hours", "0.25"]);
    assert!(ok && msg.contains("jam 1: ok"), "{msg}");
    std::thread::sleep(Duration::from_millis(2500));
    let (ok, msg) = fault_args(&out, &["partition", "0-2", "3-5", "--hours", "0.5"]);
    assert!(ok, "{msg}");
    let st = g
        .wait_timeout(Duration::from_secs(240))
        .expect("the run ends");
    assert!(st.success(), "skywriter run failed ({st})");
    drop(g);
    assert_eq!(run_files(&id), Vec::<PathBuf>::new(), "files left");

    let s: Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let list = s["faults"].as_array().unwrap();
    let at = |action: &str| -> u64 {
        let f = list
            .iter()
            .find(|f| f["action"] == action && f["source"] == "manual")
            .unwrap_or_else(|| panic!("no manual {action} in {list:?}"));
        f["step"].as_u64().unwrap()
    };
    let (j0, j1, p0, p1) = (
        at("jam"),
        at("jam_end"),
        at("partition"),
        at("partition_end"),
    );
    // 0.25 h and 0.5 h of 60 s steps, from the step the world got them.
    assert_eq!((j1 - j0, p1 - p0), (15, 30), "{list:?}");
    let c = components(&out);
    // Six satellites, all separated after 100 s: one component except in the windows.
    for &(step, comps, largest) in c.iter().filter(|r| r.0 >= 5) {
        let (jam, part) = ((j0..j1).contains(&step), (p0..p1).contains(&step));
        let (want_c, want_l) = match (jam, part) {
            // {1} alone, {0, 2} and {3, 4, 5}.
            (true, true) => (3, 3),
            (true, false) => (2, 5),
            (false, true) => (2, 3),
            (false, false) => (1, 6),
        };
        assert_eq!((comps, largest), (want_c, want_l), "step {step}: {c:?}");
    }
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn agents_exit_on_their_own_when_the_world_is_killed() {
    // World and three agents started by hand (no launcher to clean up after them):
    // agent 0 watches the world's pid (as the launcher starts it), agents 1 and 2 only
    // iceoryx2's node state. Agent 2 answers 100 ms late so the run lasts.
    const WORLD: &str = env!("CARGO_BIN_EXE_skywriter-world");
    const AGENT: &str = env!("CARGO_BIN_EXE_skywriter-agent");
    let d = tmp_dir("world-killed");
    let mut pace = fault(0.0, 2, FaultAction::Delay);
    pace.duration_h = Some(100.0);
    pace.delay_ms = Some(100.0);
    let mut s = msgs::Scenario::from_file(
        &scenario_h(&d, vec![pace], 50.0),
        &["image.pixels=[[0,0],[700,0],[0,700]]".to_string()],
    )
    .unwrap();
    s.sim.deadline_ms = 1000.0;
    let scen = d.join("three.toml");
    fs::write(&scen, s.to_toml()).unwrap();
    let id = run_id();
    let out = d.join("out");
    fs::create_dir_all(&out).unwrap();
    // The world's progress lines are the readiness signal: it steps once every agent
    // has connected and answered.
    let progress = d.join("world.stdout");
    let world = Command::new(WORLD)
        .args(["--run-id", &id, "--progress", "--scenario"])
        .arg(&scen)
        .arg("--out")
        .arg(&out)
        .stdout(fs::File::create(&progress).unwrap())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the world");
    let world_pid = world.id();
    let mut gw = Guard::new(world, &id);
    let mut agents: Vec<Guard> = (0..3)
        .map(|k| {
            let mut c = Command::new(AGENT);
            c.args(["--sat", &k.to_string(), "--run-id", &id, "--scenario"])
                .arg(&scen)
                .stdout(Stdio::null())
                .stderr(Stdio::null());
            if k == 0 {
                c.args(["--world-pid", &world_pid.to_string()]);
            }
            Guard::new(c.spawn().expect("start an agent"), &id)
        })
        .collect();
    // Stepping: ten steps done, every agent answering (agent 2 paces them).
    let t = wait_for("the world's 10th step", Duration::from_secs(300), || {
        let text = fs::read_to_string(&progress).unwrap_or_default();
        text.lines().any(|l| {
            l.strip_prefix("progress ")
                .and_then(|r| r.split(' ').next())
                .and_then(|k| k.parse::<u64>().ok())
                .is_some_and(|k| k >= 10)
        })
    });
    println!("world at step 10 after {:.2} s", t.as_secs_f64());
    for (k, a) in agents.iter_mut().enumerate() {
        assert!(
            a.try_status().is_none(),
            "agent {k} ended before the world was killed"
        );
    }
    crate::common::kill(world_pid, libc::SIGKILL);
    gw.wait_timeout(HANG).expect("the world is reaped");
    let t0 = std::time::Instant::now();
    for (k, a) in agents.iter_mut().enumerate() {
        // Each checks every 0.5 s (msgs::ipc::AGENT_IDLE_CHECK); 2 min is a hang guard.
        let st = a
            .wait_timeout(Duration::from_secs(120))
            .unwrap_or_else(|| panic!("agent {k} still running 2 min after the world died"));
        println!(
            "agent {k} exited by {:.2} s after the world died",
            t0.elapsed().as_secs_f64()
        );
        assert!(st.success(), "agent {k}: {st}");
    }
    // No process of the run is left. The SIGKILLed world's files stay (nobody can
    // remove them but the next launcher's sweep, or the guards here); the agents that
    // ended on their own removed their nodes: no agent's node directory is left.
    assert_eq!(crate::common::processes_with(&id), Vec::<u32>::new());
    let nodes: Vec<PathBuf> = run_files(&id)
        .into_iter()
        .filter(|p| p.to_string_lossy().ends_with("node.details"))
        .collect();
    assert_eq!(nodes.len(), 1, "only the world's node is left: {nodes:?}");
    drop(agents);
    drop(gw);
    let _ = fs::remove_dir_all(&d);
}
