//! Trust nothing on the wire: a buggy or hostile process of the same user cannot steer,
//! poison or stall a processes-mode run (docs/ipc.md, "Who may write" and "What the
//! receivers check").
//!
//! Every attack runs against a live `skywriter run` of six satellites, by the rogue
//! client `launcher/tests/rogue.py` (iceoryx2's own Python binding, as
//! `tools/test.sh` installs it) or by the agent's test hook `--bad-commands` (a buggy
//! agent whose commands come from the pinned publisher). Each asserts that truth.csv is
//! byte-identical to the clean `--in-process` run, that the rejections are counted by
//! reason, and that no process exited. Then: kill -9 of the launcher leaves nothing
//! within 2 s, a silent control-socket client delays nothing, and an agent ended by
//! anyone's SIGTERM is a recorded fault that can be restarted.
//!
//! The helpers are this file's own ([`Run`] owns every process of a run and removes
//! its files on drop, also when a test fails).

use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");
const ROGUE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/rogue.py");

/// Six pixels, a generous deadline for a loaded machine.
const BASE: [&str; 2] = [
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    "sim.deadline_ms=3000",
];

static SEQ: AtomicUsize = AtomicUsize::new(0);

fn run_id() -> String {
    format!(
        "skyw-{}-r{:02}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::SeqCst)
    )
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "skywriter-rogue-{}-{tag}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SKYWRITER_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(ROOT).join("target/observer-venv/bin/python");
    assert!(
        venv.is_file(),
        "the rogue client needs iceoryx2's Python binding: run tools/test.sh once (it creates target/observer-venv), or set SKYWRITER_PYTHON"
    );
    venv
}

/// pids of live processes whose command line contains `needle`.
fn processes_with(needle: &str) -> Vec<u32> {
    let me = std::process::id();
    let mut v = Vec::new();
    for e in fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(cmd) = fs::read(format!("/proc/{pid}/cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if cmd.contains(needle) && launcher::processes::pid_alive(pid) {
            v.push(pid);
        }
    }
    v
}

fn kill(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) on a pid of this test's run.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Owns a launcher and a rogue of one run; on drop ends every process of the run and
/// removes its files.
struct Run {
    id: String,
    out: PathBuf,
    launcher: Option<Child>,
    rogue: Option<Child>,
}

impl Run {
    fn wait(c: &mut Child, t: Duration) -> Option<std::process::ExitStatus> {
        let t0 = Instant::now();
        loop {
            if let Ok(Some(st)) = c.try_wait() {
                return Some(st);
            }
            if t0.elapsed() > t {
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits for the launcher: (status, stderr).
    fn finish(&mut self, t: Duration) -> (std::process::ExitStatus, String) {
        let c = self.launcher.as_mut().unwrap();
        let st = Self::wait(c, t).unwrap_or_else(|| panic!("the run did not end within {t:?}"));
        let mut err = String::new();
        use std::io::Read;
        if let Some(mut e) = c.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        (st, err)
    }

    /// Waits for the rogue and returns its JSON line.
    fn rogue_report(&mut self) -> Value {
        let c = self.rogue.as_mut().expect("a rogue");
        let st = Self::wait(c, Duration::from_secs(60)).expect("the rogue ends with the run");
        let mut out = String::new();
        let mut err = String::new();
        use std::io::Read;
        let _ = c.stdout.take().unwrap().read_to_string(&mut out);
        let _ = c.stderr.take().unwrap().read_to_string(&mut err);
        assert!(st.success(), "rogue failed ({st}): {err}");
        serde_json::from_str(out.trim().lines().last().unwrap_or(""))
            .unwrap_or_else(|e| panic!("rogue output {out:?}: {e}; {err}"))
    }

    fn summary(&self) -> Value {
        let p = self.out.join("summary.json");
        serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap()
    }
}

impl Drop for Run {
    fn drop(&mut self) {
        for c in [self.rogue.as_mut(), self.launcher.as_mut()]
            .into_iter()
            .flatten()
        {
            if let Ok(None) = c.try_wait() {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
        for pid in processes_with(&self.id) {
            kill(pid, libc::SIGCONT);
            kill(pid, libc::SIGKILL);
        }
        std::thread::sleep(Duration::from_millis(50));
        launcher::processes::remove_run_files(&self.id);
    }
}

fn sets(extra: &[&str]) -> Vec<String> {
    BASE.iter().chain(extra).map(|s| s.to_string()).collect()
}

/// Starts the rogue (it waits for the run's services), then the launcher.
fn start(tag: &str, extra: &[&str], rogue: Option<(&str, usize)>, flags: &[&str]) -> Run {
    let d = tmp_dir(tag);
    let id = run_id();
    let rogue = rogue.map(|(mode, victim)| {
        Command::new(python())
            .arg(ROGUE)
            .args([
                "--run-id",
                &id,
                "--mode",
                mode,
                "--victim",
                &victim.to_string(),
            ])
            .env("IOX2_LOG_LEVEL", "Fatal")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start the rogue client")
    });
    let out = d.join("run");
    let mut c = Command::new(SKYWRITER);
    c.arg("run").arg(SCENARIO).arg("--out").arg(&out).arg("-q");
    c.args(["--run-id", &id]).args(flags);
    for s in sets(extra) {
        c.arg("--set").arg(s);
    }
    let launcher = c
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start skywriter");
    Run {
        id,
        out,
        launcher: Some(launcher),
        rogue,
    }
}

/// truth.csv of the clean in-process run of the same scenario.
fn clean_truth(tag: &str, extra: &[&str]) -> Vec<u8> {
    let out = tmp_dir(tag).join("clean");
    let mut c = Command::new(SKYWRITER);
    c.arg("run")
        .arg(SCENARIO)
        .arg("--in-process")
        .arg("--out")
        .arg(&out)
        .arg("-q");
    for s in sets(extra) {
        c.arg("--set").arg(s);
    }
    let o = c.output().unwrap();
    assert!(
        o.status.success(),
        "in-process run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    fs::read(out.join("truth.csv")).unwrap()
}

/// The run succeeded, no agent failed or was ended, and its files are gone.
fn assert_clean_end(r: &mut Run, st: std::process::ExitStatus, err: &str) {
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    let agents = fs::read_to_string(r.out.join("agents.log")).unwrap_or_default();
    assert!(
        !agents.contains("error") && !agents.contains("ended by signal"),
        "an agent failed: {agents}"
    );
    let t0 = Instant::now();
    while !processes_with(&r.id).is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(processes_with(&r.id), Vec::<u32>::new());
}

fn reason(s: &Value, why: &str) -> u64 {
    s["rejected_commands"]["by_reason"][why]
        .as_u64()
        .unwrap_or_else(|| {
            panic!(
                "no rejected_commands.by_reason.{why}: {}",
                s["rejected_commands"]
            )
        })
}

/// The rogue's victim answers 30 ms late for the whole run (far inside the deadline:
/// the physics is that of the clean run), so that the rogue's forgeries arrive first.
const SLOW_VICTIM: &str =
    "faults=[{at_h=0.0, sat=0, action=\"delay\", duration_h=10.0, delay_ms=30.0}]";

#[test]
fn forged_commands_for_another_satellite_are_rejected() {
    let extra = ["sim.duration_h=2"];
    let clean = clean_truth("forge", &extra);
    let mut r = start("forge", &[extra[0], SLOW_VICTIM], Some(("forge", 0)), &[]);
    let (st, err) = r.finish(Duration::from_secs(300));
    let rogue = r.rogue_report();
    assert_clean_end(&mut r, st, &err);
    let s = r.summary();
    let truth = fs::read(r.out.join("truth.csv")).unwrap();
    assert!(truth == clean, "a forged command moved the physics");
    let sent = rogue["sent"].as_u64().unwrap();
    let steps = s["steps"].as_u64().unwrap();
    assert!(
        sent >= steps / 2,
        "the rogue attacked only {sent} of {steps} steps: {rogue}"
    );
    // Every forgery the world received is rejected as not from the pinned publisher
    // (the ones sent after the world's last gather are never received).
    let rej = reason(&s, "publisher");
    assert!(
        rej + 2 >= sent && rej <= sent,
        "rejected {rej} of {sent}: {}",
        s["rejected_commands"]
    );
    assert_eq!(s["rejected_commands"]["total"].as_u64(), Some(rej));
    assert_eq!(s["rejected_commands"]["by_sat"][0].as_u64(), Some(rej));
    // The genuine answers are neither late nor missing.
    assert_eq!(s["late_by_agent"][0], 0, "{}", s["late_by_agent"]);
    assert_eq!(s["missed_commands"], 0);
    let log = fs::read_to_string(r.out.join("world.log")).unwrap();
    let lines = log
        .matches("rejected a command for sat 0: publisher")
        .count();
    assert!(
        (1..=14).contains(&lines),
        "{lines} log lines (rate-limited)"
    );
    println!("forge: {sent} forgeries on {steps} steps, {rej} rejected, {lines} log lines");
}

#[test]
fn bad_values_ids_and_steps_from_a_rogue_are_rejected() {
    let extra = ["sim.duration_h=2"];
    let clean = clean_truth("values", &extra);
    let mut r = start("values", &[extra[0], SLOW_VICTIM], Some(("values", 0)), &[]);
    let (st, err) = r.finish(Duration::from_secs(300));
    let rogue = r.rogue_report();
    assert_clean_end(&mut r, st, &err);
    let s = r.summary();
    assert!(
        fs::read(r.out.join("truth.csv")).unwrap() == clean,
        "the physics moved"
    );
    let sent = rogue["sent"].as_u64().unwrap();
    let kinds = rogue["kinds"].as_u64().unwrap();
    assert_eq!(kinds, 13);
    let total = s["rejected_commands"]["total"].as_u64().unwrap();
    // Satellite indices out of range are rejected for that; all the rest come from a
    // publisher that is not satellite 0's.
    let (sat, publ) = (reason(&s, "sat"), reason(&s, "publisher"));
    assert_eq!(sat + publ, total, "{}", s["rejected_commands"]);
    assert!(sat > 0 && publ > 0);
    // Two a step: all received but those of the last step or two.
    assert!(
        total + 4 >= sent && total <= sent,
        "rejected {total} of {sent}"
    );
    assert_eq!(s["missed_commands"], 0);
    println!("values: {sent} bad commands ({kinds} kinds), {total} rejected");
}

#[test]
fn a_buggy_agents_bad_values_are_rejected_and_its_good_commands_taken() {
    // Agent 2 sends, before each of its commands, a corrupted copy from its own (pinned)
    // publisher: 20 kinds in turn (agent::client::bad_command), so the value checks are
    // what rejects them; then the genuine command, which the world takes.
    for actuation in ["force", "attitude"] {
        let a = format!("control.actuation={actuation}");
        let extra = ["sim.duration_h=2", a.as_str()];
        let clean = clean_truth("buggy", &extra);
        let mut r = start("buggy", &extra, None, &["--bad-commands", "2"]);
        let (st, err) = r.finish(Duration::from_secs(300));
        assert_clean_end(&mut r, st, &err);
        let s = r.summary();
        assert!(
            fs::read(r.out.join("truth.csv")).unwrap() == clean,
            "{actuation}: a corrupted command moved the physics"
        );
        // Agent 2 answers steps 1 … n−1 (it separates at 40 s); step s sends kind
        // s % 20.
        let n_steps = s["steps"].as_u64().unwrap();
        let mut want = std::collections::BTreeMap::<&str, u64>::new();
        for step in 1..n_steps {
            let why = match step % 20 {
                0 | 1 | 3 | 4 | 7 | 10 | 13 => "non_finite",
                2 => "force",
                5 | 6 | 8 => "attitude",
                9 | 11 | 12 => "authority",
                14 => "averaged",
                15 | 16 => "step",
                17 => "sat",
                18 => "publisher",
                _ => "duplicate",
            };
            *want.entry(why).or_default() += 1;
        }
        for (why, n) in &want {
            let got = reason(&s, why);
            if *why == "duplicate" {
                // A duplicate that reaches the world after its step ended is late.
                let late = s["late_by_agent"][2].as_u64().unwrap();
                assert_eq!(
                    got + late,
                    *n,
                    "{actuation}: duplicates {got} + late {late}"
                );
            } else {
                assert_eq!(got, *n, "{actuation}: {why}: {}", s["rejected_commands"]);
            }
        }
        assert_eq!(s["missed_commands"], 0, "{actuation}");
        println!(
            "buggy agent ({actuation}): {} rejected {}",
            s["rejected_commands"]["total"], s["rejected_commands"]["by_reason"]
        );
    }
}

#[test]
fn no_other_process_can_publish_estimates_and_a_spoofed_end_changes_nothing() {
    let extra = ["sim.duration_h=2"];
    let clean = clean_truth("estimates", &extra);
    // The rogue slows nobody: it attaches while the agents start, usually before step
    // 0; a late one still spoofs the end event on most steps of the run.
    let mut r = start(
        "estimates",
        &[extra[0], SLOW_VICTIM],
        Some(("estimates", 0)),
        &[],
    );
    let (st, err) = r.finish(Duration::from_secs(300));
    let rogue = r.rogue_report();
    assert_clean_end(&mut r, st, &err);
    let s = r.summary();
    assert_eq!(rogue["accepted"], serde_json::json!([]), "{rogue}");
    let refused: Vec<String> = rogue["refused"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap().split(':').next().unwrap().to_string())
        .collect();
    assert_eq!(refused, ["estimates", "truth", "pins"], "{rogue}");
    assert!(rogue["sent"].as_u64().unwrap() > 0, "{rogue}");
    assert!(fs::read(r.out.join("truth.csv")).unwrap() == clean);
    // Every agent answered every step: none left on the spoofed end events.
    assert_eq!(s["missed_commands"], 0, "{}", s["missed_by_agent"]);
    assert_eq!(s["steps"].as_u64(), Some(120));
}

#[test]
fn a_killed_agents_spoofed_commands_are_ignored() {
    // Agent 3 is killed at 1 h; its peers stop hearing it (the world's channel carries
    // a satellite only while its agent commands) and forget it after
    // control.peer_timeout_s = 600 s. The rogue keeps sending commands for satellite 3
    // with step 2^64 − 1 and the current step from a publisher named agent-3: the
    // world drops them (not the pinned publisher), and no agent reads commands.
    let extra = [
        "sim.duration_h=2",
        "control.peer_timeout_s=600",
        "faults=[{at_h=1.0, sat=3, action=\"kill\"}]",
    ];
    let clean = clean_truth("dead", &extra);
    // Paced (the physics does not see it): without heartbeats the 120 steps take a
    // fraction of a second, and under load the rogue's Python could attach after them.
    let mut r = start("dead", &extra, Some(("dead", 3)), &["--pace", "40"]);
    let (st, err) = r.finish(Duration::from_secs(300));
    let rogue = r.rogue_report();
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    let s = r.summary();
    assert!(
        fs::read(r.out.join("truth.csv")).unwrap() == clean,
        "the spoofed commands moved the physics or kept the dead agent in its peers' averaging"
    );
    let sent = rogue["sent"].as_u64().unwrap();
    assert!(sent > 0);
    assert!(reason(&s, "publisher") > 0, "{}", s["rejected_commands"]);
    println!(
        "dead: {sent} spoofs, the world rejected {} as not pinned",
        reason(&s, "publisher")
    );
}

fn pids(dir: &Path) -> Value {
    fs::read_to_string(dir.join("pids.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

fn wait_pids(dir: &Path, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let p = pids(dir);
        if ok(&p) {
            return p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{what}: pids.json is {p}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn kill_9_of_the_launcher_leaves_nothing() {
    let mut r = start(
        "kill9",
        &["sim.duration_h=1000", "sim.step_s=600"],
        None,
        &[],
    );
    let p = wait_pids(&r.out, "stepping", |p| p["stepping"] == true);
    let mut pids: Vec<u32> = p["agents"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|x| x.as_u64().map(|x| x as u32))
        .collect();
    pids.push(p["world"].as_u64().unwrap() as u32);
    assert_eq!(pids.len(), 7);
    assert!(!launcher::processes::run_files(&r.id).is_empty());
    let launcher = r.launcher.as_mut().unwrap();
    let t0 = Instant::now();
    kill(launcher.id(), libc::SIGKILL);
    let _ = launcher.wait();
    let left = || {
        let procs: Vec<u32> = pids
            .iter()
            .copied()
            .filter(|p| launcher::processes::pid_alive(*p))
            .collect();
        (
            procs,
            launcher::processes::run_files(&r.id),
            pids_running(&r.out),
        )
    };
    // Measured, not asserted (the machine may be loaded): ≈ 0.1–0.5 s on 2 cores; the
    // bound is a hang guard.
    let mut state = left();
    while (!state.0.is_empty() || !state.1.is_empty() || state.2)
        && t0.elapsed() < Duration::from_secs(60)
    {
        std::thread::sleep(Duration::from_millis(10));
        state = left();
    }
    let took = t0.elapsed();
    println!("after kill -9 of the launcher, nothing left in {took:?}");
    assert_eq!(state.0, Vec::<u32>::new(), "processes alive after {took:?}");
    assert_eq!(
        state.1,
        Vec::<PathBuf>::new(),
        "iceoryx2 files left after {took:?}"
    );
    assert!(
        !state.2,
        "pids.json still says running after {took:?}: {}",
        self::pids(&r.out)
    );
    let p = self::pids(&r.out);
    assert!(
        p["ended"]
            .as_str()
            .unwrap_or("")
            .contains("launcher was killed"),
        "{p}"
    );
    println!("kill -9 of the launcher: nothing left after {took:?}");
}

fn pids_running(dir: &Path) -> bool {
    pids(dir)["running"] != false
}

#[test]
fn a_silent_control_client_never_delays_the_run_or_its_faults() {
    // Kills at steps 30, 60 and 90 of 180 (1 ms or so each); meanwhile a client
    // connects to the control socket every 50 ms and never says a word.
    let mut r = start(
        "silent",
        &[
            "sim.duration_h=6",
            "sim.step_s=120",
            // Paces the run at ≈ 20 ms per step: 3.6 s in all.
            "faults=[{at_h=0.0, sat=5, action=\"delay\", duration_h=10.0, delay_ms=20.0}, {at_h=1.0, sat=1, action=\"kill\"}, {at_h=2.0, sat=2, action=\"kill\"}, {at_h=3.0, sat=4, action=\"kill\"}]",
        ],
        None,
        &[],
    );
    let p = wait_pids(&r.out, "control socket", |p| p["control"].is_string());
    let sock = PathBuf::from(p["control"].as_str().unwrap());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let st2 = stop.clone();
    let silent = std::thread::spawn(move || {
        let mut held = Vec::new();
        while !st2.load(Ordering::SeqCst) {
            if let Ok(c) = std::os::unix::net::UnixStream::connect(&sock) {
                held.push(c);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        held.len()
    });
    // A request by hand while the silent clients hang on: answered at once.
    wait_pids(&r.out, "stepping", |p| p["stepping"] == true);
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    let o = Command::new(SKYWRITER)
        .args(["fault"])
        .arg(&r.out)
        .args(["stop", "3"])
        .output()
        .unwrap();
    let by_hand = t0.elapsed();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = Command::new(SKYWRITER)
        .args(["fault"])
        .arg(&r.out)
        .args(["cont", "3"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (st, err) = r.finish(Duration::from_secs(300));
    stop.store(true, Ordering::SeqCst);
    let connected = silent.join().unwrap();
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    assert!(connected >= 10, "only {connected} silent clients");
    let s = r.summary();
    let kills: Vec<f64> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == "kill" && f["source"].is_null())
        .map(|f| f["wall_s"].as_f64().unwrap())
        .collect();
    assert_eq!(kills.len(), 3, "{}", s["faults"]);
    // 30 steps of ≈ 20 ms between kills; a client served inline (2 s read timeout)
    // would hold each kill's answer for seconds.
    for w in kills.windows(2) {
        assert!(
            w[1] - w[0] < 1.6,
            "kills {:.2} s apart: {kills:?}",
            w[1] - w[0]
        );
    }
    assert!(
        by_hand < Duration::from_secs(1),
        "a request by hand took {by_hand:?}"
    );
    println!(
        "silent clients: {connected}; kills at {kills:?} s; a request by hand took {by_hand:?}"
    );
}

#[test]
fn an_agent_ended_by_anyones_sigterm_is_a_recorded_fault_and_can_be_restarted() {
    let mut r = start(
        "sigterm",
        &[
            "sim.duration_h=6",
            "faults=[{at_h=0.0, sat=5, action=\"delay\", duration_h=10.0, delay_ms=20.0}]",
        ],
        None,
        &[],
    );
    let p = wait_pids(&r.out, "stepping", |p| p["stepping"] == true);
    let pid2 = p["agents"][2].as_u64().unwrap() as u32;
    kill(pid2, libc::SIGTERM);
    wait_pids(&r.out, "agent 2 ended", |p| p["agents"][2].is_null());
    let o = Command::new(SKYWRITER)
        .args(["fault"])
        .arg(&r.out)
        .args(["restart", "2"])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "restart: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let p = wait_pids(&r.out, "agent 2 restarted", |p| p["agents"][2].is_u64());
    assert_ne!(p["agents"][2].as_u64(), Some(pid2 as u64));
    let (st, err) = r.finish(Duration::from_secs(300));
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    let s = r.summary();
    let by_hand: Vec<(String, String)> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["sat"] == 2)
        .map(|f| {
            (
                f["action"].as_str().unwrap().to_string(),
                f["source"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    assert_eq!(
        by_hand,
        [
            ("kill".into(), "signal 15".into()),
            ("restart".into(), "manual".into())
        ],
        "{}",
        s["faults"]
    );
    // The restarted agent was pinned anew: it commanded again to the end.
    let missed = s["missed_by_agent"][2].as_u64().unwrap();
    let steps = s["steps"].as_u64().unwrap();
    assert!(missed < steps / 2, "agent 2 missed {missed} of {steps}");
    let agents = fs::read_to_string(r.out.join("agents.log")).unwrap();
    assert!(
        agents.contains("skywriter-agent 2: ended by signal 15"),
        "{agents}"
    );
}
