//! Observers from outside: a live processes-mode run, started the
//! way a user starts it (`skywriter run`), watched by the Python example
//! `examples/python/observe_truth.py` (iceoryx2's own Python binding) and listed with
//! iceoryx2's CLI (`iox2 service list`, `iox2 node list`). See docs/ipc.md.
//!
//! Needs python3 with `iceoryx2==0.10.0` and `iox2` 0.10.0; `.ci/run` installs both.
//! Without them the test fails and says how to install them. The Python interpreter is
//! `$SKYWRITER_PYTHON`, else `target/observer-venv/bin/python` (what `.ci/run`
//! creates), else `python3`; `iox2` is `$IOX2`, else `iox2` on PATH, else
//! `~/.cargo/bin/iox2`.
//!
//! Every process is owned by a [`Guard`] that ends it, every process of the run and
//! removes the run's files on drop, also when the test fails.

use launcher::processes::run_files;
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{processes_with, run_id, tmp_dir, Guard};

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");
const OBSERVER: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../examples/python/observe_truth.py"
);

/// Six pixels for 120 simulated hours: 7200 steps, a few seconds flat out — long
/// enough to list the run with `iox2` while it runs, without pacing the physics.
const RUN: [&str; 3] = [
    "sim.duration_h=120",
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    "sim.deadline_ms=5000",
];
/// The scenarios' earth.radius_m and orbit.altitude_km.
const R_EXPECTED_M: f64 = 6.4e6 + 350e3;

const INSTALL: &str = "install them as .ci/run does: \
     `python3 -m venv target/observer-venv && target/observer-venv/bin/python -m pip install iceoryx2==0.10.0` \
     and `cargo install iceoryx2-cli --version 0.10.0 --locked`";

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("SKYWRITER_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(ROOT).join("target/observer-venv/bin/python");
    if venv.is_file() {
        return venv;
    }
    PathBuf::from("python3")
}

/// The Python interpreter, checked to have iceoryx2 0.10.0; panics with how to get it.
fn require_python() -> PathBuf {
    let py = python();
    let out = Command::new(&py)
        .args([
            "-c",
            "import iceoryx2, importlib.metadata as m; print(m.version('iceoryx2'))",
        ])
        .output();
    let version = match &out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        Ok(o) => panic!(
            "{} cannot import iceoryx2 ({}); the observers test needs python3 with iceoryx2==0.10.0 and iox2 0.10.0: {INSTALL}",
            py.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => panic!(
            "cannot run {} ({e}); the observers test needs python3 with iceoryx2==0.10.0 (set SKYWRITER_PYTHON): {INSTALL}",
            py.display()
        ),
    };
    assert_eq!(
        version,
        "0.10.0",
        "{} has iceoryx2 {version}, the run uses 0.10.0: {INSTALL}",
        py.display()
    );
    py
}

/// `iox2` 0.10.0 and the directory of its sub-commands; panics with how to get it.
fn require_iox2() -> (PathBuf, PathBuf) {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("IOX2") {
        candidates.push(PathBuf::from(p));
    }
    if let Some(path) = std::env::var_os("PATH") {
        candidates.extend(std::env::split_paths(&path).map(|d| d.join("iox2")));
    }
    let cargo_home = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cargo")));
    if let Some(c) = cargo_home {
        candidates.push(c.join("bin/iox2"));
    }
    let Some(iox2) = candidates.into_iter().find(|p| p.is_file()) else {
        panic!("iox2 (iceoryx2's CLI) not found (set IOX2 or put it on PATH): {INSTALL}");
    };
    let dir = iox2.parent().unwrap().to_path_buf();
    for sub in ["iox2-service", "iox2-node"] {
        assert!(
            dir.join(sub).is_file(),
            "{} has no {sub} beside it: {INSTALL}",
            iox2.display()
        );
    }
    let out = Command::new(&iox2).arg("--version").output().unwrap();
    let v = String::from_utf8_lossy(&out.stdout);
    assert!(
        v.trim() == "iox2 0.10.0",
        "{} is {:?}, the run uses iceoryx2 0.10.0: {INSTALL}",
        iox2.display(),
        v.trim()
    );
    (iox2, dir)
}

/// Runs `iox2 ARGS` in `cwd` (whose `config/iceoryx2.toml` names the run's prefix),
/// with the sub-commands' directory first on PATH; returns stdout.
fn iox2(iox2: &Path, dir: &Path, cwd: &Path, args: &[&str]) -> String {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let mut dirs = vec![dir.to_path_buf()];
    dirs.extend(std::env::split_paths(&path));
    let out = Command::new(iox2)
        .args(args)
        .current_dir(cwd)
        .env("PATH", std::env::join_paths(dirs).unwrap())
        .env("IOX2_LOG_LEVEL", "Error")
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("iox2 {args:?}: {e}"));
    assert!(
        out.status.success(),
        "iox2 {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn wait_for_file_text(p: &Path, needle: &str, t: Duration, what: &str, g: &mut Guard) {
    let t0 = Instant::now();
    loop {
        let s = fs::read_to_string(p).unwrap_or_default();
        if s.contains(needle) {
            return;
        }
        if let Some(st) = g.wait_timeout(Duration::ZERO) {
            panic!("{what} exited ({st}) before printing {needle:?}: {s}");
        }
        assert!(t0.elapsed() < t, "{what}: no {needle:?} within {t:?}: {s}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn parse_csv(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse::<f64>().unwrap()).collect())
        .collect()
}

#[test]
fn python_observer_and_iox2_see_a_live_run() {
    let py = require_python();
    let (iox2_exe, iox2_dir) = require_iox2();
    let d = tmp_dir("observers");
    let id = run_id();
    let out = d.join("run");
    let live = d.join("live.csv");

    // The observer first: it waits for the world's truth services (creating nothing
    // until they exist) and opens them at once, normally before the world's first step
    // (the world waits for its agents, not for observers: not asserted).
    let obs_out = d.join("observer.out");
    let obs_err = d.join("observer.err");
    // It is given the run directory, as the README's recipe does: it waits for the
    // run's pids.json and takes the run id from it.
    let child = Command::new(&py)
        .arg(OBSERVER)
        .arg(&out)
        .args(["--wait", "120", "--timeout", "300"])
        .args(["--every", "500", "--csv"])
        .arg(&live)
        .env("IOX2_LOG_LEVEL", "Error")
        .stdin(Stdio::null())
        .stdout(fs::File::create(&obs_out).unwrap())
        .stderr(fs::File::create(&obs_err).unwrap())
        .spawn()
        .expect("start the Python observer");
    let mut observer = Guard::new(child, &id);
    wait_for_file_text(
        &obs_err,
        "waiting for",
        Duration::from_secs(60),
        "the observer",
        &mut observer,
    );

    let mut c = Command::new(SKYWRITER);
    c.arg("run")
        .arg(SCENARIO)
        .arg("--out")
        .arg(&out)
        .arg("-q")
        .args(["--run-id", &id]);
    for s in RUN {
        c.arg("--set").arg(s);
    }
    c.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut run = Guard::new(c.spawn().expect("start skywriter"), &id);

    // iox2 sees this run's services and nodes once its config names the run's prefix,
    // taken from the run directory's pids.json as in the README's recipe.
    let t0 = Instant::now();
    let listed = loop {
        let p: serde_json::Value = fs::read_to_string(out.join("pids.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or_default();
        if let Some(r) = p["run_id"].as_str() {
            break r.to_string();
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "no run_id in pids.json"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(listed, id, "pids.json names another run");
    let view = d.join("iox2");
    fs::create_dir_all(view.join("config")).unwrap();
    fs::write(
        view.join("config/iceoryx2.toml"),
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"{listed}_\"\n",
            msgs::files::IOX_ROOT
        ),
    )
    .unwrap();
    let services: Vec<String> = ["estimates", "commands", "truth"]
        .iter()
        .flat_map(|s| {
            [
                format!("PublishSubscribe(\"{id}/{s}\")"),
                format!("Event(\"{id}/{s}\")"),
            ]
        })
        .collect();
    let nodes: Vec<String> = ["world", "observer-py"]
        .iter()
        .map(|s| s.to_string())
        .chain((0..6).map(|k| format!("agent-{k}")))
        .map(|n| format!("name: Some(\"{n}\")"))
        .collect();
    let t0 = Instant::now();
    let (service_list, node_list) = loop {
        let s = iox2(&iox2_exe, &iox2_dir, &view, &["service", "list"]);
        let n = iox2(&iox2_exe, &iox2_dir, &view, &["node", "list"]);
        if services.iter().all(|x| s.contains(x)) && nodes.iter().all(|x| n.contains(x)) {
            break (s, n);
        }
        if let Some(st) = run.wait_timeout(Duration::ZERO) {
            panic!("the run ended ({st}) before iox2 listed all of it:\n{s}\n{n}");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "iox2 did not list the run's services and nodes:\n{s}\n{n}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let details = iox2(
        &iox2_exe,
        &iox2_dir,
        &view,
        &["service", "details", &format!("{id}/truth")],
    );
    println!("iox2 service list:\n{service_list}");
    println!(
        "iox2 node list: {} nodes",
        node_list.matches("name: Some(").count()
    );
    for t in [
        "\"skyw::StepHeader\"",
        "\"skyw::TruthState\"",
        "history_size: 1",
    ] {
        assert!(
            details.contains(t),
            "iox2 service details lacks {t}:\n{details}"
        );
    }
    // Without the run's prefix iox2 sees none of it.
    let plain = d.join("plain");
    fs::create_dir_all(&plain).unwrap();
    let s = iox2(&iox2_exe, &iox2_dir, &plain, &["service", "list"]);
    assert!(
        !s.contains(&id),
        "iox2 with the default prefix saw the run: {s}"
    );

    // The observer ends on the world's end event, before the launcher has cleaned up.
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = observer.wait_timeout(Duration::ZERO) {
            break st;
        }
        if let Some(st) = run.wait_timeout(Duration::ZERO) {
            assert!(st.success(), "skywriter run failed ({st})");
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the observer did not exit"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let obs_text = fs::read_to_string(&obs_err).unwrap_or_default();
    let (run_st, _, err) = run.finish(Duration::from_secs(600));
    assert!(run_st.success(), "skywriter run failed ({run_st}): {err}");
    assert!(st.success(), "observer failed ({st}): {obs_text}");
    assert!(
        obs_text.contains("the run ended"),
        "observer did not see the end event: {obs_text}"
    );
    let printed = fs::read_to_string(&obs_out).unwrap();
    assert!(printed.contains("separated"), "observer output: {printed}");

    // What the observer received: whole steps, in order, with plausible states that
    // are exactly the run's truth.csv.
    let rows = parse_csv(&fs::read_to_string(&live).unwrap());
    let mut steps: BTreeMap<u64, Vec<&Vec<f64>>> = BTreeMap::new();
    let mut order = Vec::new();
    for r in &rows {
        assert_eq!(r.len(), 10, "row {r:?}");
        let k = r[0] as u64;
        if order.last() != Some(&k) {
            order.push(k);
        }
        steps.entry(k).or_default().push(r);
    }
    assert!(
        order.windows(2).all(|w| w[0] < w[1]),
        "steps not increasing"
    );
    assert!(steps.len() >= 50, "only {} steps received", steps.len());
    // Simulated time is step · control period, the same in every entry of a step.
    let (&k1, r1) = steps.iter().find(|(k, _)| **k > 0).unwrap();
    let period = r1[0][1] / k1 as f64;
    assert!(period > 0.0);
    for (k, rs) in &steps {
        assert_eq!(rs.len(), 6, "step {k}: {} satellites", rs.len());
        assert!(
            rs.iter().all(|r| r[1] == period * *k as f64),
            "step {k}: t {}",
            rs[0][1]
        );
    }
    let truth = parse_csv(&fs::read_to_string(out.join("truth.csv")).unwrap());
    let mut by_key = BTreeMap::new();
    for r in &truth {
        by_key.insert((r[0].to_bits(), r[1] as u32), &r[2..]);
    }
    let mut compared = 0;
    for r in rows.iter().filter(|r| r[3] == 1.0) {
        let norm = (r[4] * r[4] + r[5] * r[5] + r[6] * r[6]).sqrt();
        assert!(
            (norm - R_EXPECTED_M).abs() < 60e3,
            "step {}: |r| = {norm} m",
            r[0]
        );
        let v = (r[7] * r[7] + r[8] * r[8] + r[9] * r[9]).sqrt();
        assert!((v - 7.69e3).abs() < 60.0, "step {}: |v| = {v} m/s", r[0]);
        let want = by_key
            .get(&(r[1].to_bits(), r[2] as u32))
            .unwrap_or_else(|| panic!("t {} sat {} not in truth.csv", r[1], r[2]));
        assert_eq!(
            &r[4..],
            *want,
            "t {} sat {}: live truth != truth.csv",
            r[1],
            r[2]
        );
        compared += 1;
    }
    assert!(compared >= 6 * 50);
    println!(
        "observer: {} steps ({}..{}), {compared} states equal to truth.csv",
        steps.len(),
        order[0],
        order.last().unwrap()
    );

    // Nothing of the run is left: no process, no iceoryx2 file.
    let t0 = Instant::now();
    while !processes_with(&id).is_empty() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        processes_with(&id),
        Vec::<u32>::new(),
        "processes of {id} left"
    );
    assert_eq!(run_files(&id), Vec::<PathBuf>::new(), "files of {id} left");
    drop(observer);
    let _ = fs::remove_dir_all(&d);
}

/// An observer of a live run written against the project's own IPC module: a node
/// named `name`, a subscriber to `R/truth` (history 1, buffer 2, safe overflow, as
/// docs/ipc.md gives it) and a listener on its event service.
struct Observer {
    sub: msgs::ipc::TruthSubscriber,
    listener: msgs::ipc::IpcListener,
    _svc: (msgs::ipc::TruthService, msgs::ipc::EventService),
    _node: iceoryx2::node::Node<msgs::ipc::Ipc>,
}

type TruthSample =
    iceoryx2::sample::Sample<msgs::ipc::Ipc, [msgs::ipc::TruthState], msgs::ipc::StepHeader>;

impl Observer {
    fn new(id: &str, n: usize, name: &str) -> Observer {
        use msgs::ipc;
        let run = ipc::RunId::new(id).unwrap();
        let cfg = ipc::config(&run, n).unwrap();
        let node = ipc::node(name, &cfg).unwrap();
        let svc = ipc::truth_service(&node, &run, n).unwrap();
        let ev = ipc::event_service(&node, &run, "truth", n).unwrap();
        let sub = ipc::truth_subscriber(&svc).unwrap();
        let listener = ipc::listener(&ev, name).unwrap();
        Observer {
            sub,
            listener,
            _svc: (svc, ev),
            _node: node,
        }
    }

    /// The next sample, if one is there (never blocks).
    fn next(&self) -> Option<TruthSample> {
        self.sub.receive().expect("receive truth")
    }

    /// Blocks on the truth event for at most `t`; true when the world said it ended.
    fn wait(&self, t: Duration) -> bool {
        let mut end = false;
        self.listener
            .timed_wait(|e| end |= e.id.as_value() == msgs::ipc::EV_END, t)
            .expect("wait for truth events");
        end
    }
}

/// Six satellites for `hours`, agent 5 answering 100 ms late every step (within the
/// 5 s deadline: no command is missed, the physics is the in-process one, and a step
/// lasts ≥ 100 ms); written to `dir`.
fn paced_scenario(dir: &Path, hours: f64) -> PathBuf {
    let mut s = msgs::Scenario::from_file(
        Path::new(SCENARIO),
        &[
            format!("sim.duration_h={hours}"),
            "sim.deadline_ms=5000".to_string(),
            "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]".to_string(),
        ],
    )
    .unwrap();
    s.faults = vec![msgs::scenario::Fault {
        at_h: 0.0,
        sat: 5,
        action: msgs::scenario::FaultAction::Delay,
        duration_h: Some(hours + 1.0),
        delay_ms: Some(100.0),
        groups: None,
    }];
    let p = dir.join("paced.toml");
    fs::write(&p, s.to_toml()).unwrap();
    p
}

/// `skywriter run SCEN --out OUT -q --run-id ID [--in-process]`, stdout and stderr piped.
fn start_run(scen: &Path, out: &Path, id: &str, in_process: bool) -> Guard {
    let mut c = Command::new(SKYWRITER);
    c.arg("run").arg(scen).arg("--out").arg(out).arg("-q");
    if in_process {
        c.arg("--in-process");
    } else {
        c.args(["--run-id", id]);
    }
    c.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    Guard::new(c.spawn().expect("start skywriter"), id)
}

/// Waits until the run in `out` is stepping (pids.json), a hang guard of 10 min.
fn wait_stepping(out: &Path, g: &mut Guard) {
    crate::common::wait_for("the run stepping", Duration::from_secs(600), || {
        if let Some(st) = g.try_status() {
            panic!("the run ended ({st}) before it was stepping");
        }
        fs::read_to_string(out.join("pids.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|p| p["stepping"] == true)
    });
}

#[test]
fn a_stalled_observer_never_stalls_the_run() {
    // An observer that takes two samples, keeps them (the most it may borrow) and then
    // reads nothing more: with safe overflow the world overwrites what it does not
    // read; it must never wait for it. If it did, the run would not end (hang guard).
    let d = tmp_dir("stalled-observer");
    let scen = paced_scenario(&d, 1.0);
    let id = run_id();
    let out = d.join("run");
    let mut run = start_run(&scen, &out, &id, false);
    wait_stepping(&out, &mut run);
    let obs = Observer::new(&id, 6, "observer-stalled");
    let mut held = Vec::new();
    while held.len() < 2 {
        assert!(!obs.wait(Duration::from_secs(300)), "the run ended first");
        while let Some(s) = obs.next() {
            if held.len() < 2 {
                held.push(s);
            }
        }
    }
    let first: Vec<u64> = held.iter().map(|s| s.user_header().step).collect();
    let (st, _, err) = run.finish(Duration::from_secs(900));
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["steps"], 60);
    assert_eq!(s["missed_commands"], 0);
    // What it left unread was overwritten by the newest (buffer 2): not a queue of the
    // 60 steps since it stopped.
    drop(held);
    let mut rest = Vec::new();
    while let Some(x) = obs.next() {
        rest.push(x.user_header().step);
    }
    println!("stalled observer: held steps {first:?}, then found {rest:?}");
    assert!(!rest.is_empty() && rest.len() <= 2, "{rest:?}");
    assert!(rest.iter().all(|k| *k >= 58), "{rest:?} after {first:?}");
    drop(obs);
    // And the physics is that of the run without any observer.
    let inproc = d.join("inproc");
    let mut g = start_run(&scen, &inproc, &run_id(), true);
    let (st, _, err) = g.finish(Duration::from_secs(900));
    assert!(st.success(), "{err}");
    assert!(
        fs::read(out.join("truth.csv")).unwrap() == fs::read(inproc.join("truth.csv")).unwrap(),
        "the observed run's truth differs from in-process"
    );
    crate::common::assert_no_leftovers(&id);
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn a_late_observer_gets_the_newest_sample_first() {
    // The truth service keeps a history of one sample: an observer that connects late
    // starts with the newest step published before it connected, then gets every step
    // after it. To know which step that is, the world is held (SIGSTOP) while the late
    // observer connects: the early observer has then seen the newest step X, and
    // nothing newer exists; once the world goes on, the late one must get X first
    // (a service without history would give it X + 1).
    let d = tmp_dir("late-observer");
    let scen = paced_scenario(&d, 2.0);
    let id = run_id();
    let out = d.join("run");
    let mut run = start_run(&scen, &out, &id, false);
    wait_stepping(&out, &mut run);
    let world = fs::read_to_string(out.join("pids.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|p| p["world"].as_u64())
        .expect("the world's pid") as u32;
    let early = Observer::new(&id, 6, "observer-early");
    let mut newest = 0;
    while newest < 30 {
        assert!(!early.wait(Duration::from_secs(300)), "the run ended first");
        while let Some(s) = early.next() {
            newest = newest.max(s.user_header().step);
        }
    }
    crate::common::kill(world, libc::SIGSTOP);
    crate::common::wait_for("the world stopped", Duration::from_secs(60), || {
        fs::read_to_string(format!("/proc/{world}/stat")).is_ok_and(|st| {
            st.rsplit(')')
                .next()
                .is_some_and(|r| r.trim_start().starts_with('T'))
        })
    });
    // Whatever was published before the stop is in the early observer's buffer now.
    while let Some(s) = early.next() {
        newest = newest.max(s.user_header().step);
    }
    let late = Observer::new(&id, 6, "observer-late");
    crate::common::kill(world, libc::SIGCONT);
    let mut got: Vec<u64> = Vec::new();
    while got.len() < 5 {
        assert!(!late.wait(Duration::from_secs(300)), "the run ended first");
        while let Some(s) = late.next() {
            got.push(s.user_header().step);
            assert_eq!(s.payload().len(), 6);
        }
    }
    println!("late observer connected after step {newest}: {got:?}");
    assert_eq!(
        got[0], newest,
        "the first sample is not the newest: {got:?}"
    );
    assert!(
        got.windows(2).all(|w| w[1] == w[0] + 1),
        "not every step after the first: {got:?}"
    );
    drop((early, late));
    let (st, _, err) = run.finish(Duration::from_secs(900));
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    crate::common::assert_no_leftovers(&id);
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn agents_read_nothing_but_their_estimates() {
    // With `control.peer_timeout_s` > 0 (the default, 300 s) every agent once also
    // subscribed to all other agents' commands (their heartbeats) and to the pin table:
    // N − 1 commands drained per agent and step (docs/latency.md, "Without the
    // heartbeats"). Now an agent's row is all it reads: while the run steps, the
    // commands service has one subscriber (the world's), the pins service none, and
    // the estimates service one per agent.
    use iceoryx2::service::port_factory::PortFactory as _;
    use msgs::ipc;
    let d = tmp_dir("agents-read");
    let scen = paced_scenario(&d, 1.0);
    let id = run_id();
    let out = d.join("run");
    let mut run = start_run(&scen, &out, &id, false);
    wait_stepping(&out, &mut run);
    let counts = {
        let r = ipc::RunId::new(&id).unwrap();
        let cfg = ipc::config(&r, 6).unwrap();
        let node = ipc::node("observer-ports", &cfg).unwrap();
        let cmd = ipc::commands_service(&node, &r, 6).unwrap();
        let pins = ipc::pins_service(&node, &r, 6).unwrap();
        let est = ipc::estimates_service(&node, &r, 6).unwrap();
        (
            cmd.dynamic_config().number_of_subscribers(),
            cmd.dynamic_config().number_of_publishers(),
            pins.dynamic_config().number_of_subscribers(),
            est.dynamic_config().number_of_subscribers(),
        )
    };
    let (st, _, err) = run.finish(Duration::from_secs(900));
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    println!(
        "commands: {} subscribers, {} publishers; pins: {} subscribers; estimates: {} subscribers",
        counts.0, counts.1, counts.2, counts.3
    );
    assert_eq!(counts.1, 6, "every agent's commands publisher");
    assert_eq!(counts.0, 1, "commands subscribers: the world's alone");
    assert_eq!(counts.2, 0, "pins subscribers");
    assert_eq!(counts.3, 6, "estimates subscribers: one per agent");
    crate::common::assert_no_leftovers(&id);
    let _ = fs::remove_dir_all(&d);
}

#[test]
fn outside_listeners_are_woken_every_step() {
    // The world and the agents sleep on the run's wake-up words (msgs::wake), and the
    // agents and the world notify the iceoryx2 events only while someone else listens
    // (agent::client's `Outside`, world::server): a listener that attaches to the
    // commands and the estimates events during a run must be woken by every step's
    // commands and estimates from then on.
    use msgs::ipc;
    let d = tmp_dir("outside-listeners");
    let scen = paced_scenario(&d, 1.0);
    let id = run_id();
    let out = d.join("run");
    let mut run = start_run(&scen, &out, &id, false);
    wait_stepping(&out, &mut run);
    let r = ipc::RunId::new(&id).unwrap();
    let cfg = ipc::config(&r, 6).unwrap();
    let node = ipc::node("observer-events", &cfg).unwrap();
    let cmd_ev = ipc::event_service(&node, &r, "commands", 6).unwrap();
    let est_ev = ipc::event_service(&node, &r, "estimates", 6).unwrap();
    let cmd_l = ipc::listener(&cmd_ev, "observer-commands").unwrap();
    let est_l = ipc::listener(&est_ev, "observer-estimates").unwrap();
    // Each step lasts ≥ 100 ms (agent 5's delay): over 1.5 s ≥ 10 steps. A listener
    // is woken at least once per step it hears (wake-ups within a step coalesce).
    let count = |l: &ipc::IpcListener| {
        let t0 = std::time::Instant::now();
        let mut woken = 0;
        while t0.elapsed() < Duration::from_millis(1500) {
            let mut data = false;
            l.timed_wait(
                |e| data |= e.id.as_value() == ipc::EV_DATA,
                Duration::from_millis(300),
            )
            .expect("wait for events");
            if data {
                woken += 1;
            }
        }
        woken
    };
    let (c, e) = (count(&cmd_l), count(&est_l));
    drop((cmd_l, est_l, cmd_ev, est_ev, node));
    let (st, _, err) = run.finish(Duration::from_secs(900));
    assert!(st.success(), "skywriter run failed ({st}): {err}");
    println!("woken in 1.5 s: commands {c}, estimates {e}");
    assert!(c >= 5, "the commands listener was woken {c} times in 1.5 s");
    assert!(
        e >= 5,
        "the estimates listener was woken {e} times in 1.5 s"
    );
    crate::common::assert_no_leftovers(&id);
    let _ = fs::remove_dir_all(&d);
}
