//! The processes mode: same physics as `--in-process` (byte-identical truth.csv), clean
//! lifecycle (signals, failed children, a killed launcher, parallel runs), no leftovers
//! (no `skywriter-world`/`skywriter-agent` process, no file of the run in /dev/shm or
//! /dev/shm/iceoryx2), an idle agent uses no CPU.
//!
//! Every child process is owned by a [`Guard`] that ends it (and every process of its
//! run) and removes the run's files on drop, also when a test fails. What a run leaves
//! behind is checked before its guard is dropped. Waits are for readiness signals
//! (`pids.json`, a process's files or exit), bounded only by generous hang guards;
//! measured times are printed, not asserted.

use crate::common::{
    assert_no_leftovers, kill, processes_with, run_id, run_id_of, tmp_dir, wait_for, Guard,
};
use launcher::processes::run_files;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const AGENT: &str = env!("CARGO_BIN_EXE_skywriter-agent");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");

/// A generous deadline: a missed command would legitimately change the physics.
const DEADLINE: &str = "sim.deadline_ms=5000";
/// Hang guard of a whole run (not a claim about speed).
const HANG: Duration = Duration::from_secs(900);

/// Starts `skywriter run SCENARIO --out DIR -q --set ...` (processes mode with run id
/// `id` unless `in_process`), stdout and stderr piped.
fn start(out: &Path, set: &[&str], in_process: bool, id: &str, extra: &[&str]) -> Guard {
    let mut c = Command::new(SKYWRITER);
    c.arg("run").arg(SCENARIO).arg("--out").arg(out).arg("-q");
    for s in set {
        c.arg("--set").arg(s);
    }
    if in_process {
        c.arg("--in-process");
    } else {
        c.arg("--run-id").arg(id);
    }
    c.args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    Guard::new(c.spawn().expect("start skywriter"), id)
}

/// Runs to the end; panics with the stderr on failure; checks that nothing of a
/// processes-mode run is left (before the guard's own cleanup).
fn run_ok(out: &Path, set: &[&str], in_process: bool) -> serde_json::Value {
    let id = run_id();
    let mut g = start(out, set, in_process, &id, &[]);
    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    if !in_process {
        assert_no_leftovers(&id);
    }
    drop(g);
    let text = fs::read_to_string(out.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Six pixels, one hour: 60 steps.
const SMALL: [&str; 3] = [
    "sim.duration_h=1",
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    DEADLINE,
];

fn compare(set: &[&str], tag: &str) -> serde_json::Value {
    let d = tmp_dir(tag);
    let (a, b) = (d.join("inproc"), d.join("proc"));
    run_ok(&a, set, true);
    let s = run_ok(&b, set, false);
    let ta = fs::read(a.join("truth.csv")).unwrap();
    let tb = fs::read(b.join("truth.csv")).unwrap();
    assert!(ta.len() > 100);
    assert!(
        ta == tb,
        "{tag}: truth.csv differs between --in-process and processes (missed commands: {})",
        s["missed_commands"]
    );
    let _ = fs::remove_dir_all(&d);
    s
}

#[test]
fn small_run_is_byte_identical_to_in_process() {
    let s = compare(&SMALL, "small");
    assert_eq!(s["mode"], "processes");
    assert_eq!(s["satellites"], 6);
    assert_eq!(s["missed_commands"], 0);
    for k in ["p50", "p90", "p99", "p999", "max"] {
        assert!(
            s["latency_us"][k].as_f64().is_some_and(|v| v > 0.0),
            "latency_us.{k}: {}",
            s["latency_us"]
        );
    }
}

/// Six satellites at 130 km in a dense exponential atmosphere with a bus that always
/// faces the flow, launched with 5 m/s errors: they re-enter one after another from
/// step 28 (0.47 h) to step 41.
const FALLING: [&str; 10] = [
    "orbit.altitude_km=130",
    "sim.duration_h=12",
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    "atmosphere.model=exponential",
    "atmosphere.rho0_kgm3=2e-10",
    "atmosphere.h0_km=130",
    "atmosphere.scale_km=10",
    "satellite.body_area_m2=1",
    "launch.speed_sigma_mps=5",
    DEADLINE,
];

#[test]
fn a_reentered_satellites_agent_ends_cleanly_and_the_run_goes_on() {
    let d = tmp_dir("reentry");
    let (a, b) = (d.join("inproc"), d.join("proc"));
    run_ok(&a, &FALLING, true);
    let s = run_ok(&b, &FALLING, false);
    // Byte-identical: re-entries change nothing between the modes.
    let ta = fs::read(a.join("truth.csv")).unwrap();
    assert!(ta.len() > 100 && ta == fs::read(b.join("truth.csv")).unwrap());
    // Each left the swarm in turn; the run went on after the first and ended when
    // none was left, before its 12 h.
    let left = s["left_swarm"].as_array().unwrap();
    assert_eq!(left.len(), 6, "{left:?}");
    assert!(left.iter().all(|l| l["reason"] == "reentry"));
    let first = left[0]["step"].as_u64().unwrap();
    assert!(s["steps"].as_u64().unwrap() > first + 5, "{s}");
    assert!(s["sim_hours"].as_f64().unwrap() < 12.0);
    assert_eq!(s["reentries"].as_array().unwrap().len(), 6);
    assert_eq!(s["reentry_h"], left[0]["t_h"]);
    // Nobody waited for the agents of satellites that had left: no missed deadline.
    assert_eq!(s["missed_commands"], 0, "{s}");
    // Every agent still running when its satellite left was told so and ended cleanly
    // (the last one may end on the world's end event instead).
    let agents = fs::read_to_string(b.join("agents.log")).unwrap();
    let told = agents.matches("its satellite left the swarm").count();
    assert!(told >= 5, "{told} agents told; agents.log:\n{agents}");
    let run_log = fs::read_to_string(b.join("run.log")).unwrap();
    assert_eq!(
        run_log.matches("it leaves the swarm").count(),
        6,
        "{run_log}"
    );
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn ipm_350km_two_hours_is_byte_identical_to_in_process() {
    let s = compare(&["sim.duration_h=2", DEADLINE], "ipm2h");
    assert_eq!(s["satellites"], 58);
    assert_eq!(s["missed_commands"], 0);
    assert_eq!(s["steps"], 120);
}

/// The show flown (`[show]`, `mode = "fly"`): each agent decides alone to turn its sail
/// to a dark site under the swarm's first evening pass (49.3° N, 66.4° W at ≈ 25–30
/// min), and the world applies the real aerodynamic force of that attitude even with
/// `control.actuation = "force"`: truth.csv byte-identical to in-process, the show
/// really flown and seen.
#[test]
fn show_flown_is_byte_identical_to_in_process() {
    let set = [
        "sim.duration_h=0.75",
        "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
        DEADLINE,
        "show.mode=fly",
        "show.min_elevation_deg=10",
        "show.sites=[{name=\"Quebec\",lat_deg=49.3,lon_deg=-66.4}]",
    ];
    let s = compare(&set, "show");
    assert_eq!(s["missed_commands"], 0);
    let p = &s["show"]["passes"][0];
    assert_eq!(p["site"], "Quebec", "{}", s["show"]);
    // Flown while the swarm is sunlit (it enters the Earth's shadow half-way), every
    // pixel seen for ≥ 150 s of it.
    assert!(p["flown_frac"].as_f64().unwrap() > 0.3, "{p}");
    assert_eq!(p["pixels_visible"], 6, "{p}");
    for px in p["pixels"].as_array().unwrap() {
        assert!(px["visible_s"].as_f64().unwrap() >= 150.0, "{px}");
    }
    assert!(p["cost"]["dv_drag_mps_mean"].as_f64().unwrap() > 0.0, "{p}");
    assert_eq!(s["show"]["rejected_flags"], 0);
}

/// `[links]` with every imperfection (range, k nearest, loss, latency, period) and
/// both scheduled link faults: the world's channel is the same code in both modes, so
/// truth.csv and the link metrics must be identical; the estimates samples carry only
/// what each agent hears.
#[test]
fn links_and_link_faults_are_byte_identical_to_in_process() {
    let set = [
        "sim.duration_h=2",
        DEADLINE,
        "links.model=\"range\"",
        "links.range_m=1500",
        "links.max_neighbors=4",
        "links.loss=0.2",
        "links.latency_steps=1",
        "links.period_steps=2",
        "faults=[{at_h=0.5, action=\"jam\", sat=3, duration_h=0.25}, {at_h=1.0, action=\"partition\", groups=[[0,1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17,18,19,20,21,22,23,24,25,26,27,28]], duration_h=0.5}]",
    ];
    let d = tmp_dir("links");
    let (a, b) = (d.join("inproc"), d.join("proc"));
    let sa = run_ok(&a, &set, true);
    let sb = run_ok(&b, &set, false);
    let ta = fs::read(a.join("truth.csv")).unwrap();
    let tb = fs::read(b.join("truth.csv")).unwrap();
    assert!(ta.len() > 100);
    assert!(
        ta == tb,
        "truth.csv differs (missed commands: {})",
        sb["missed_commands"]
    );
    assert_eq!(sb["missed_commands"], 0);
    // The channel's metrics and its log of the link faults, identical.
    assert_eq!(sa["links"], sb["links"]);
    let link_faults = |s: &serde_json::Value| -> Vec<(String, u64)> {
        s["faults"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                (
                    f["action"].as_str().unwrap().to_string(),
                    f["step"].as_u64().unwrap(),
                )
            })
            .collect()
    };
    let want: Vec<(String, u64)> = [
        ("jam", 30),
        ("jam_end", 45),
        ("partition", 60),
        ("partition_end", 90),
    ]
    .iter()
    .map(|(a, k)| (a.to_string(), *k))
    .collect();
    assert_eq!(link_faults(&sa), want);
    assert_eq!(link_faults(&sb), want);
    let cols = |dir: &Path| -> Vec<String> {
        let t = fs::read_to_string(dir.join("steps.csv")).unwrap();
        let mut lines = t.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let pick: Vec<usize> = (0..head.len())
            .filter(|i| head[*i].starts_with("links_"))
            .collect();
        assert!(pick.len() >= 10, "{head:?}");
        lines
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                pick.iter().map(|i| f[*i]).collect::<Vec<_>>().join(",")
            })
            .collect()
    };
    assert_eq!(cols(&a), cols(&b));
    assert!(sb["links"]["packets_lost"].as_u64().unwrap() > 0);
    // Sparse rows: at most N·(k + 2) entries of 56 bytes (+ the 32-byte header), far
    // below the N·(N + 1) of everyone hearing everyone.
    let n = 58.0;
    let e = &sb["estimates_sample"];
    let max = e["max_bytes"].as_f64().unwrap();
    let cap = e["slice_capacity_bytes"].as_f64().unwrap();
    assert_eq!(cap, 56.0 * n * (4.0 + 2.0) + 32.0, "{e}");
    assert!(max <= cap && e["mean_bytes"].as_f64().unwrap() < max, "{e}");
    assert!(max < 56.0 * n * (n + 1.0) / 5.0, "{e}");
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn run_directory_has_latency_files() {
    let d = tmp_dir("files");
    run_ok(&d, &SMALL, false);
    let lj: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(d.join("latency.json")).unwrap()).unwrap();
    for h in [
        "world_to_agent",
        "agent_compute",
        "agent_to_world",
        "round_trip",
    ] {
        // Satellites separate 20 s apart: a few fewer than 6 · 60.
        assert!(lj[h]["count"].as_u64().unwrap() >= 6 * 55, "{h}: {}", lj[h]);
    }
    let csv = fs::read_to_string(d.join("latency.csv")).unwrap();
    assert!(csv.starts_with("histogram,upper_us,count\n"));
    let rt: u64 = csv
        .lines()
        .filter(|l| l.starts_with("round_trip,"))
        .map(|l| l.rsplit(',').next().unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(rt, lj["round_trip"]["count"].as_u64().unwrap());
    for f in [
        "truth.csv",
        "steps.csv",
        "scenario.toml",
        "run.log",
        "world.log",
        "agents.log",
    ] {
        assert!(d.join(f).is_file(), "{f} missing");
    }
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn two_runs_at_the_same_time_do_not_interfere() {
    // Different swarms (6 and 8 satellites), each compared with its own in-process run.
    let d = tmp_dir("parallel");
    let eight = [
        "sim.duration_h=1",
        "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700],[2100,0],[2100,700]]",
        DEADLINE,
    ];
    let (id_a, id_b) = (run_id(), run_id());
    let mut ga = start(&d.join("a"), &SMALL, false, &id_a, &[]);
    let mut gb = start(&d.join("b"), &eight, false, &id_b, &[]);
    let (sa, _, ea) = ga.finish(HANG);
    let (sb, _, eb) = gb.finish(HANG);
    assert!(sa.success(), "run a: {ea}");
    assert!(sb.success(), "run b: {eb}");
    assert_no_leftovers(&id_a);
    assert_no_leftovers(&id_b);
    drop((ga, gb));
    run_ok(&d.join("a-in"), &SMALL, true);
    run_ok(&d.join("b-in"), &eight, true);
    for r in ["a", "b"] {
        let p = fs::read(d.join(r).join("truth.csv")).unwrap();
        let i = fs::read(d.join(format!("{r}-in")).join("truth.csv")).unwrap();
        assert!(p == i, "run {r}: truth differs from in-process");
    }
    let _ = fs::remove_dir_all(&d);
}

/// The run directory's pids.json (Null while it is missing or half-written).
fn pids(dir: &Path) -> serde_json::Value {
    fs::read_to_string(dir.join("pids.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// Waits until the launcher says the run is stepping (every agent connected, in
/// `pids.json`); returns it.
fn wait_stepping(dir: &Path, g: &mut Guard) -> serde_json::Value {
    let t = wait_for(
        "the run stepping (pids.json)",
        Duration::from_secs(600),
        || {
            if let Some(st) = g.try_status() {
                panic!("the launcher ended ({st}) before the run was stepping");
            }
            pids(dir)["stepping"] == true
        },
    );
    println!("stepping {:.2} s after the start", t.as_secs_f64());
    pids(dir)
}

#[test]
fn sigterm_to_the_launcher_ends_every_child_and_removes_shared_memory() {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        let d = tmp_dir("sigterm");
        let id = run_id();
        let mut g = start(&d, &["sim.duration_h=40"], false, &id, &[]);
        let p = wait_stepping(&d, &mut g);
        // The launcher, the world and 58 agents carry the run id.
        assert_eq!(processes_with(&id).len(), 60, "{p}");
        assert!(!run_files(&id).is_empty());
        kill(g.pid(), sig);
        let (st, _, err) = g.finish(HANG);
        assert!(!st.success());
        assert!(err.contains("interrupted by SIG"), "stderr: {err}");
        assert_no_leftovers(&id);
        drop(g);
        let _ = fs::remove_dir_all(&d);
    }
}

#[test]
fn a_failed_agent_fails_the_run_with_a_clear_message() {
    let d = tmp_dir("fail");
    let id = run_id();
    let mut g = start(&d, &SMALL, false, &id, &["--agent-exit", "2:5"]);
    let (st, _, err) = g.finish(HANG);
    assert!(!st.success());
    assert!(
        err.contains("skywriter-agent --sat 2") && err.contains("exit status 3"),
        "stderr: {err}"
    );
    assert_no_leftovers(&id);
    drop(g);
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_killed_launcher_leaves_no_child_and_the_next_launcher_removes_its_files() {
    let d = tmp_dir("kill9");
    // A launcher with a run id of its own (`skyw-<its pid>-<hex>`), as a user starts
    // it: from the id the next launcher can tell that this one is dead.
    let mut c = Command::new(SKYWRITER);
    c.arg("run").arg(SCENARIO).arg("--out").arg(d.join("first"));
    c.args(["-q", "--set", "sim.duration_h=40", "--set", DEADLINE])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut g = Guard::launcher(c.spawn().expect("start skywriter"));
    let p = wait_stepping(&d.join("first"), &mut g);
    let world = p["world"].as_u64().expect("world pid") as u32;
    let id = run_id_of(world).expect("the world's --run-id");
    assert!(id.starts_with(&format!("skyw-{}-", g.pid())), "{id}");
    assert_eq!(processes_with(&id).len(), 59, "world and 58 agents");
    // The world killed at the same time (a world that outlives its launcher removes
    // the run's files itself: rogue::kill_9_of_the_launcher_leaves_nothing).
    kill(world, libc::SIGKILL);
    kill(g.pid(), libc::SIGKILL);
    g.wait_timeout(HANG).expect("the launcher is reaped");
    let t = wait_for(
        "children of the SIGKILLed launcher gone",
        Duration::from_secs(120),
        || processes_with(&id).is_empty(),
    );
    println!(
        "children gone {:.3} s after the launcher was reaped",
        t.as_secs_f64()
    );
    // Nobody could remove its files (the world died by SIGKILL too).
    let left = run_files(&id);
    assert!(!left.is_empty(), "a SIGKILLed launcher's files: none left?");
    // The next launcher (a short run of its own) removes them at its start.
    let next = run_id();
    let mut g2 = start(&d.join("next"), &SMALL, false, &next, &[]);
    let (st, _, err) = g2.finish(HANG);
    assert!(st.success(), "the next run failed ({st}): {err}");
    assert_eq!(
        run_files(&id),
        Vec::<PathBuf>::new(),
        "the next launcher left {} files of the dead launcher",
        left.len()
    );
    assert_no_leftovers(&next);
    drop((g, g2));
    let _ = fs::remove_dir_all(&d);
}

fn cpu_ticks(pid: u32) -> u64 {
    let s = fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    let f: Vec<&str> = s.rsplit(')').next().unwrap().split_whitespace().collect();
    // Fields after the comm: state is [0]; utime [11], stime [12].
    f[11].parse::<u64>().unwrap() + f[12].parse::<u64>().unwrap()
}

/// The resolved scenario of `SCENARIO`, written into `d`, for an agent started by hand.
fn resolved_scenario(d: &Path) -> PathBuf {
    let scen = d.join("scenario.toml");
    let s = msgs::Scenario::from_file(Path::new(SCENARIO), &[]).unwrap();
    fs::write(&scen, s.to_toml()).unwrap();
    scen
}

/// Waits until an agent started by hand has created its ports: its node and the three
/// services it opens (`estimates`, `commands` pub/sub and event) are in the run's
/// files, and it waits for the world.
fn wait_agent_ready(id: &str, g: &mut Guard) {
    let t = wait_for("the agent's ports", Duration::from_secs(120), || {
        if let Some(st) = g.try_status() {
            panic!("the agent ended ({st}) before it was ready");
        }
        let f = run_files(id);
        let ends = |e: &str| {
            f.iter()
                .filter(|p| p.to_string_lossy().ends_with(e))
                .count()
        };
        ends("node.details") == 1 && ends(".service") >= 3
    });
    println!("agent ready {:.2} s after its start", t.as_secs_f64());
}

/// What an agent that ended on its own leaves: only iceoryx2's management segment of
/// the run's prefix (`…_node.0_10_0.global_mgmt`, shared by every node of the run; the
/// launcher removes it with the rest at the end of a run) and the run's wake-up
/// segment (`R_wake`, likewise). Its node, ports and services
/// are gone.
fn assert_agent_cleaned_up(id: &str) {
    let left: Vec<PathBuf> = run_files(id)
        .into_iter()
        .filter(|p| !p.to_string_lossy().ends_with(".global_mgmt"))
        // The run's wake-up segment (msgs::wake), shared by every process of the run
        // like the management segment and removed with it.
        .filter(|p| !p.to_string_lossy().ends_with("_wake"))
        .collect();
    assert_eq!(
        left,
        Vec::<PathBuf>::new(),
        "the agent left files of its own"
    );
    assert_eq!(processes_with(id), Vec::<u32>::new());
}

#[test]
fn an_idle_agent_uses_no_cpu_and_exits_when_the_world_is_gone() {
    let d = tmp_dir("idle");
    let scen = resolved_scenario(&d);
    let id = run_id();
    // A stand-in for the world: the agent watches its pid. Guarded like every child.
    let mut fake_world = Guard::new(Command::new("sleep").arg("600").spawn().unwrap(), &id);
    let child = Command::new(AGENT)
        .args(["--sat", "3", "--run-id", &id, "--scenario"])
        .arg(&scen)
        .args(["--world-pid", &fake_world.pid().to_string()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut g = Guard::new(child, &id);
    wait_agent_ready(&id, &mut g);
    let t1 = cpu_ticks(g.pid());
    std::thread::sleep(Duration::from_secs(2));
    let t2 = cpu_ticks(g.pid());
    // 100 ticks/s: a busy loop would burn ~200 ticks here (CPU used, not wall time).
    assert!(t2 - t1 <= 2, "idle agent used {} ticks in 2 s", t2 - t1);
    kill(fake_world.pid(), libc::SIGKILL);
    fake_world
        .wait_timeout(HANG)
        .expect("the stand-in world is reaped");
    let t = wait_for(
        "the agent exits after the world is gone",
        Duration::from_secs(120),
        || g.try_status().is_some(),
    );
    // The agent checks the world's pid every 0.5 s (msgs::ipc::AGENT_IDLE_CHECK).
    println!("agent exited {:.2} s after the world", t.as_secs_f64());
    let (st, _, err) = g.finish(HANG);
    assert!(st.success(), "agent status {st}: {err}");
    assert!(err.contains("the world is gone"), "{err}");
    assert_agent_cleaned_up(&id);
    drop((g, fake_world));
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn an_agent_ends_on_sigterm() {
    let d = tmp_dir("agent-term");
    let scen = resolved_scenario(&d);
    let id = run_id();
    let child = Command::new(AGENT)
        .args(["--sat", "0", "--run-id", &id, "--scenario"])
        .arg(&scen)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut g = Guard::new(child, &id);
    wait_agent_ready(&id, &mut g);
    kill(g.pid(), libc::SIGTERM);
    let t = wait_for(
        "the agent ends on SIGTERM",
        Duration::from_secs(120),
        || g.try_status().is_some(),
    );
    println!("agent ended {:.3} s after SIGTERM", t.as_secs_f64());
    let (st, _, err) = g.finish(HANG);
    // It leaves cleanly, then ends by the signal again: a launcher sees who ended it.
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(st.signal(), Some(libc::SIGTERM), "agent status {st}: {err}");
    assert_agent_cleaned_up(&id);
    drop(g);
    let _ = fs::remove_dir_all(&d);
}

/// Runs an agent of run `id` to its end under a guard (`HANG` is a hang guard) and
/// checks that it left nothing (before the guard's cleanup): (exit code, stderr).
fn agent_output(mut cmd: Command, id: &str) -> (Option<i32>, String) {
    cmd.stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let mut g = Guard::new(cmd.spawn().unwrap(), id);
    let (st, _, err) = g.finish(HANG);
    assert_no_leftovers(id);
    drop(g);
    (st.code(), err)
}

#[test]
fn bad_agent_arguments_fail_cleanly() {
    let d = tmp_dir("bad");
    let scen = resolved_scenario(&d);
    let id = run_id();
    let mut c = Command::new(AGENT);
    c.args(["--sat", "999", "--run-id", &id, "--scenario"])
        .arg(&scen);
    let (code, err) = agent_output(c, &id);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--sat 999"), "{err}");
    let mut c = Command::new(AGENT);
    c.args(["--sat", "0", "--run-id", "not-ours", "--scenario"])
        .arg(&scen);
    let (code, err) = agent_output(c, "not-ours");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("run id"), "{err}");
    let _ = fs::remove_dir_all(&d);
}

/// The processors each thread of process `pid` may run on (`Cpus_allowed_list` of
/// /proc/PID/task/TID/status), by thread id.
fn thread_cpus(pid: u32) -> Vec<(u32, String)> {
    let mut v = Vec::new();
    for e in fs::read_dir(format!("/proc/{pid}/task")).unwrap().flatten() {
        let Ok(tid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(st) = fs::read_to_string(e.path().join("status")) else {
            continue;
        };
        if let Some(l) = st.lines().find(|l| l.starts_with("Cpus_allowed_list:")) {
            v.push((tid, l["Cpus_allowed_list:".len()..].trim().to_string()));
        }
    }
    v.sort();
    v
}

/// The world's `--threads` (its command line).
fn world_threads(pid: u32) -> usize {
    let cmd = fs::read(format!("/proc/{pid}/cmdline")).unwrap();
    let args: Vec<String> = cmd
        .split(|b| *b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let i = args
        .iter()
        .position(|a| a == "--threads")
        .expect("--threads");
    args[i + 1].parse().unwrap()
}

/// world::affinity: each of the world's pool threads (its main thread among them) on
/// a processor of its own while the run steps; with SKYWRITER_NO_PIN set, none. The
/// world's log says which.
#[test]
fn the_worlds_threads_run_on_a_processor_each_unless_told_not_to() {
    for unpinned in [false, true] {
        let d = tmp_dir(if unpinned { "nopin" } else { "pin" });
        let id = run_id();
        let mut c = Command::new(SKYWRITER);
        c.arg("run").arg(SCENARIO).arg("--out").arg(&d).arg("-q");
        c.args(["--set", "sim.duration_h=40", "--run-id", &id]);
        if unpinned {
            c.env("SKYWRITER_NO_PIN", "1");
        } else {
            c.env_remove("SKYWRITER_NO_PIN");
        }
        c.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let mut g = Guard::new(c.spawn().expect("start skywriter"), &id);
        let p = wait_stepping(&d, &mut g);
        let world = p["world"].as_u64().expect("world pid") as u32;
        let threads = world_threads(world);
        let all = thread_cpus(g.pid())[0].1.clone();
        let cpus = thread_cpus(world);
        let (st, _, err) = g.finish(HANG);
        assert!(st.success(), "skywriter run failed ({st}): {err}");
        assert_no_leftovers(&id);
        drop(g);
        let log = fs::read_to_string(d.join("world.log")).unwrap_or_default();
        println!("--threads {threads}, launcher on {all}: {cpus:?}");
        let single: Vec<&String> = cpus
            .iter()
            .map(|(_, c)| c)
            .filter(|c| c.parse::<usize>().is_ok())
            .collect();
        // How many processors the run may use (the launcher's list, e.g. "0-1").
        let allowed: usize = all
            .split(',')
            .map(|r| match r.split_once('-') {
                Some((a, b)) => b.parse::<usize>().unwrap() - a.parse::<usize>().unwrap() + 1,
                None => 1,
            })
            .sum();
        if unpinned || threads < 2 || allowed < threads {
            assert!(single.is_empty() || allowed == 1, "{cpus:?}");
            assert!(log.contains("not pinned"), "world.log: {log}");
        } else {
            let main = &cpus.iter().find(|(t, _)| *t == world).unwrap().1;
            assert!(main.parse::<usize>().is_ok(), "main thread on {main}");
            let mut distinct = single.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(single.len(), threads, "{cpus:?}");
            assert_eq!(distinct.len(), threads, "{cpus:?}");
            assert!(log.contains("pinned to processors"), "world.log: {log}");
        }
        let _ = fs::remove_dir_all(&d);
    }
}
