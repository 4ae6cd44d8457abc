//! The live page in a real browser (headless Chromium over the DevTools protocol,
//! `it/cdp.rs`): a processes-mode run and an in-process run started as users start
//! them (`skywriter run … --view`), their pages loaded, frames arriving and the step
//! counter advancing, the satellites drawn, a click on satellite 3 and on "kill" with
//! the token killing it (summary.json lists the manual kill) and refused without the
//! token; the replay of the finished run (`skywriter view DIR`) played to its last
//! step; and the command line's answers to bad input.
//!
//! Needs Debian's `chromium` (tools/test.sh installs it when missing); without it the
//! browser tests fail and say how to install it.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::cdp::Browser;
use crate::common::{run_id, tmp_dir, Guard};

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");
/// Six satellites for three simulated hours (180 steps), paced at 5 steps/s (36 s of
/// wall time unless the page changes the pace): the tests pause the run as soon as
/// they have seen it advance, act on it, then let it finish at full speed.
const SIX: [&str; 3] = [
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    "sim.duration_h=3",
    "sim.deadline_ms=3000",
];
/// The satellites' colour on the page ("live": commanding).
const LIVE_RGB: (u8, u8, u8) = (255, 210, 74);
const T: Duration = Duration::from_secs(60);

/// Reads a child's stderr on a thread: the first `view: http…` URL, and every line.
struct Stderr {
    lines: Arc<Mutex<Vec<String>>>,
}

impl Stderr {
    fn follow(child: &mut Child) -> Stderr {
        let lines = Arc::new(Mutex::new(Vec::new()));
        let l2 = lines.clone();
        let err = child.stderr.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines() {
                let Ok(line) = line else { break };
                l2.lock().unwrap().push(line);
            }
        });
        Stderr { lines }
    }

    fn url(&self) -> String {
        let t0 = Instant::now();
        loop {
            if let Some(u) = self.lines.lock().unwrap().iter().find_map(|l| {
                l.strip_prefix("view: ")
                    .and_then(|r| r.split_whitespace().next())
                    .filter(|u| u.starts_with("http://"))
                    .map(|u| u.to_string())
            }) {
                return u;
            }
            assert!(
                t0.elapsed() < T,
                "no URL printed; stderr: {:?}",
                self.lines.lock().unwrap()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn text(&self) -> String {
        self.lines.lock().unwrap().join("\n")
    }
}

fn run_cmd(out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(SKYWRITER);
    c.arg("run").arg(SCENARIO).arg("--out").arg(out).arg("-q");
    for s in SIX {
        c.arg("--set").arg(s);
    }
    c.args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Waits (up to the hang guard) until the sky canvas has at least `min` pixels of the
/// live satellites' colour, and returns their count. The canvas is drawn on the
/// browser's next animation frame, after the step counter has moved: under load that
/// can be later than the counter, so a single look could miss it.
async fn wait_live_pixels(b: &mut Browser, min: u64) -> u64 {
    let (r, g, bl) = LIVE_RGB;
    b.wait_for(
        &format!(
            "(() => {{ const c = document.getElementById('sky'); \
             const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0; \
             for (let i = 0; i < d.length; i += 4) if (d[i] === {r} && d[i+1] === {g} && d[i+2] === {bl}) n++; \
             return n >= {min} ? n : 0; }})()"
        ),
        T,
    )
    .await
    .as_u64()
    .unwrap()
}

/// Loads the page; waits for frames and for the step counter to move on.
async fn watch_it_advance(b: &mut Browser, url: &str) {
    b.goto(url).await;
    b.wait_for("skyw.meta && skyw.frames >= 1 && skyw.frame.step > 0", T)
        .await;
    let s1 = b.eval("skyw.frame.step").await.as_u64().unwrap();
    b.wait_for(
        &format!(
            "skyw.frame.step > {s1} && Number(document.getElementById('step').textContent) > {s1}"
        ),
        T,
    )
    .await;
}

/// Selects satellite `k` by clicking where it is drawn; returns its state.
async fn click_satellite(b: &mut Browser, k: usize) -> String {
    let xy = b.wait_for(&format!("skyw.satXY({k})"), T).await;
    b.click(xy["x"].as_f64().unwrap(), xy["y"].as_f64().unwrap())
        .await;
    b.wait_for(&format!("skyw.selected === {k}"), Duration::from_secs(10))
        .await;
    xy["state"].as_str().unwrap_or("").to_string()
}

/// POSTs an action from the page with the given token (the page's own `fetch`).
async fn post(b: &mut Browser, token: &str, body: &str) -> u64 {
    b.eval(&format!(
        "fetch('api/action', {{method: 'POST', headers: {{'Content-Type': 'application/json', 'X-Skywriter-Token': {t}}}, body: {body:?}}}).then(r => r.status)",
        t = serde_json::to_string(token).unwrap()
    ))
    .await
    .as_u64()
    .unwrap()
}

fn token_of(url: &str) -> String {
    url.split("token=").nth(1).unwrap().to_string()
}

fn without_token(url: &str) -> String {
    url.split('?').next().unwrap().to_string()
}

fn manual_kills(s: &Value) -> Vec<u64> {
    s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == "kill" && f["source"] == "manual" && f["result"] == "ok")
        .map(|f| f["sat"].as_u64().unwrap())
        .collect()
}

/// Pauses the run with the page's button.
async fn pause(b: &mut Browser) {
    b.click_on("#pause").await;
    b.wait_for("skyw.status.paused === true", T).await;
    // The step under way when the pause came finishes; then the clock stands.
    tokio::time::sleep(Duration::from_millis(700)).await;
}

/// Kills satellite 3 through the page (paused, so that the run is still going),
/// checks the refusals without and with a wrong token on a second page, then lets the
/// run finish at full speed.
async fn kill_three(b: &mut Browser, url: &str) {
    let step = b.eval("skyw.frame.step").await;
    assert_eq!(click_satellite(b, 3).await, "live");
    b.click_on("#satactions button[data-op=kill]").await;
    b.wait_for("skyw.lastAction && skyw.lastAction.status", T)
        .await;
    let last = b.eval("skyw.lastAction").await;
    assert_eq!(last["status"], 200, "{last}");
    b.wait_for(
        "skyw.faults.some(f => f.action === 'kill' && f.sat === 3 && f.source === 'manual')",
        T,
    )
    .await;
    b.wait_for("skyw.satXY(3).state === 'killed'", T).await;
    // The live satellites (at most the five others) are drawn about their own centroid
    // set on their pixels': their mean position − pixel is nil (without the shift it is
    // the killed one's error over five, hundreds of metres this early).
    let d = b
        .wait_for(
            "skyw.drawnLive().live >= 1 && skyw.drawnLive().live <= 5 && skyw.drawnLive()",
            T,
        )
        .await;
    assert!(d["offset_m"].as_f64().unwrap() < 1e-6, "{d}");
    // Paused: no step went by.
    assert_eq!(b.eval("skyw.frame.step").await, step);
    let errors = b.errors();
    assert!(errors.is_empty(), "the page logged errors: {errors:?}");

    // A page opened without the token: the same click is refused.
    b.new_page(1400, 1000).await;
    b.goto(&without_token(url)).await;
    b.wait_for("skyw.meta && skyw.frame", T).await;
    assert!(!b
        .eval("document.getElementById('tokennote').hidden")
        .await
        .as_bool()
        .unwrap());
    click_satellite(b, 4).await;
    b.click_on("#satactions button[data-op=kill]").await;
    b.wait_for("skyw.lastAction && skyw.lastAction.status", T)
        .await;
    assert_eq!(b.eval("skyw.lastAction.status").await, 401);
    let msg = b.eval("document.getElementById('msg').textContent").await;
    assert!(msg.as_str().unwrap().contains("refused"), "{msg}");
    assert_eq!(
        post(b, "not-the-token", r#"{"op":"kill","sat":4}"#).await,
        403
    );
    // With the token (as a script would), full speed and resume.
    let tok = token_of(url);
    assert_eq!(post(b, &tok, r#"{"op":"pace","pace":0}"#).await, 200);
    assert_eq!(post(b, &tok, r#"{"op":"resume"}"#).await, 200);
    b.wait_for("skyw.status.paused === false", T).await;
    b.drain().await;
    // Errors: the refused actions above are answers the page shows, not errors; the
    // browser logs a failed request (401/403) as one, so count only the others.
    let errors: Vec<String> = b
        .errors()
        .into_iter()
        .filter(|e| !e.contains("401") && !e.contains("403"))
        .collect();
    assert!(errors.is_empty(), "the page logged errors: {errors:?}");
}

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn live_page_of_a_processes_run_then_its_replay() {
    let d = tmp_dir("view-proc");
    let out = d.join("out");
    let id = run_id();
    let mut child = run_cmd(&out, &["--view", "--pace", "5", "--run-id", &id])
        .spawn()
        .unwrap();
    let err = Stderr::follow(&mut child);
    let mut g = Guard::new(child, &id);
    let url = err.url();
    assert!(url.starts_with("http://127.0.0.1:"), "{url}");
    rt().block_on(async {
        let mut b = Browser::launch("proc", 1400, 1000).await;
        watch_it_advance(&mut b, &url).await;
        let errors = b.errors();
        assert!(errors.is_empty(), "the page logged errors: {errors:?}");
        // Six satellites drawn, each at least a 30-pixel disc.
        let px = wait_live_pixels(&mut b, 6 * 30).await;
        println!("{px} pixels of the satellites' colour on the sky");
        assert_eq!(b.eval("skyw.meta.mode").await, "processes");
        // Processes mode: the round trips are shown.
        b.wait_for("skyw.latency && skyw.latency.count > 0", T)
            .await;
        pause(&mut b).await;
        kill_three(&mut b, &url).await;
    });
    let st = g
        .wait_timeout(Duration::from_secs(180))
        .expect("the run ends");
    assert!(st.success(), "skywriter run failed ({st}): {}", err.text());
    drop(g);
    let s = summary(&out);
    assert_eq!(manual_kills(&s), vec![3], "{}", s["faults"]);
    assert_eq!(s["steps"], 180);

    // The replay of the finished run, played to its last step.
    let mut v = Command::new(SKYWRITER)
        .arg("view")
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let verr = Stderr::follow(&mut v);
    let vurl = verr.url();
    let _kill = KillOnDrop(v);
    rt().block_on(async {
        let mut b = Browser::launch("replay", 1400, 1000).await;
        b.goto(&vurl).await;
        b.wait_for("skyw.replay && skyw.frame", T).await;
        assert_eq!(b.eval("skyw.replay.frames.length").await, 181);
        wait_live_pixels(&mut b, 1).await;
        b.eval("document.getElementById('rspeed').value = '300'")
            .await;
        b.click_on("#play").await;
        b.wait_for("skyw.frame.step === 180 && !skyw.playing", T)
            .await;
        // The page shows it (drawn at the next animation frame).
        b.wait_for("document.getElementById('step').textContent === '180'", T)
            .await;
        // The kill is on the time axis and satellite 3 is drawn killed at the end.
        assert_eq!(b.eval("skyw.satXY(3).state").await, "killed");
        // Downloads: the run's files are listed and served.
        b.wait_for("document.querySelectorAll('#files a').length >= 5", T)
            .await;
        let got = b
            .eval("fetch('files/summary.json').then(r => r.json()).then(j => j.steps)")
            .await;
        assert_eq!(got, 180);
        let errors = b.errors();
        assert!(
            errors.is_empty(),
            "the replay page logged errors: {errors:?}"
        );
    });
    let _ = std::fs::remove_dir_all(&d);
}

struct KillOnDrop(Child);
impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn live_page_of_an_in_process_run() {
    let d = tmp_dir("view-inproc");
    let out = d.join("out");
    let mut child = run_cmd(
        &out,
        &["--in-process", "--view", "127.0.0.1:0", "--pace", "5"],
    )
    .spawn()
    .unwrap();
    let err = Stderr::follow(&mut child);
    let child = KillOnDrop(child);
    let url = err.url();
    rt().block_on(async {
        let mut b = Browser::launch("inproc", 1400, 1000).await;
        watch_it_advance(&mut b, &url).await;
        assert_eq!(b.eval("skyw.meta.mode").await, "in-process");
        wait_live_pixels(&mut b, 6 * 30).await;
        pause(&mut b).await;
        // A delay of satellite 2 by hand (past the 3000 ms deadline) before the kill
        // of 3.
        click_satellite(&mut b, 2).await;
        b.eval("document.getElementById('delayms').value = '4000'")
            .await;
        b.click_on("#satactions button[data-op=delay]").await;
        b.wait_for("skyw.satXY(2) && skyw.satXY(2).state === 'delayed'", T)
            .await;
        kill_three(&mut b, &url).await;
    });
    let mut child = child;
    let t0 = Instant::now();
    let st = loop {
        if let Some(st) = child.0.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the run did not end"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(st.success(), "skywriter run failed ({st}): {}", err.text());
    let s = summary(&out);
    assert_eq!(manual_kills(&s), vec![3], "{}", s["faults"]);
    let delay: Vec<&Value> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == "delay" && f["sat"] == 2 && f["source"] == "manual")
        .collect();
    assert_eq!(delay.len(), 1, "{}", s["faults"]);
    assert_eq!(delay[0]["delay_ms"], 4000.0);
    // Delayed past the deadline, its answers are late from then on (as in the
    // processes mode; a delay within the deadline is on time).
    assert!(
        s["late_by_agent"][2].as_u64().unwrap() > 0,
        "{}",
        s["late_by_agent"]
    );
    let _ = std::fs::remove_dir_all(&d);
}

fn fails(args: &[&str], want: &str) -> String {
    let o = Command::new(SKYWRITER).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: expected {want:?} in {err:?}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn bad_input_to_view_and_to_run_view_gets_a_clear_message() {
    let d = tmp_dir("view-bad");
    let s = |p: &PathBuf| p.display().to_string();
    fails(&["view", &s(&d.join("nope"))], "no such directory");
    fails(&["view", &s(&d)], "not a run directory");
    let half = d.join("half");
    std::fs::create_dir_all(&half).unwrap();
    std::fs::write(half.join("scenario.toml"), "name = \"x\"\n").unwrap();
    fails(&["view", &s(&half)], "not finished");
    fails(&["view", &s(&half), "--addr", "nowhere"], "--addr");
    // A port in use: refused before the run directory is made.
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().to_string();
    let out = d.join("out");
    fails(
        &[
            "run",
            SCENARIO,
            "--in-process",
            "--out",
            &s(&out),
            "--view",
            &port,
        ],
        "in use",
    );
    assert!(
        !out.exists(),
        "no run directory for a run that did not start"
    );
    fails(
        &[
            "run",
            SCENARIO,
            "--in-process",
            "--out",
            &s(&out),
            "--view",
            "here:there",
        ],
        "expected ADDR:PORT",
    );
    fails(
        &[
            "run",
            SCENARIO,
            "--in-process",
            "--out",
            &s(&out),
            "--pace=-3",
        ],
        "--pace",
    );
    fails(&["fault", &s(&d), "delay", "3"], "expected");
    fails(&["fault", &s(&d), "pace", "fast"], "not a number");
    fails(&["fault", &s(&d), "pause"], "pids.json");
    let _ = std::fs::remove_dir_all(&d);
}

fn pids_json(dir: &Path) -> Value {
    std::fs::read_to_string(dir.join("pids.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// `skywriter fault DIR ARGS…`: (success, output).
fn fault(dir: &Path, args: &[&str]) -> (bool, String) {
    let o = Command::new(SKYWRITER)
        .arg("fault")
        .arg(dir)
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

fn wait_stepping(dir: &Path) {
    let t0 = Instant::now();
    while pids_json(dir)["stepping"] != true {
        assert!(t0.elapsed() < T, "the run did not start stepping");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn pause_pace_and_short_delays_by_hand_leave_the_trajectories_alone() {
    let d = tmp_dir("view-clock");
    // The reference: in-process, no hands on it.
    let a = d.join("a");
    let st = run_cmd(&a, &["--in-process"]).status().unwrap();
    assert!(st.success());
    // The same as processes, paced, paused, and with agent 2's commands held 250 ms
    // (inside the 3 s deadline) for a while.
    let b = d.join("b");
    let id = run_id();
    let mut g = Guard::new(
        run_cmd(&b, &["--pace", "30", "--run-id", &id])
            .spawn()
            .unwrap(),
        &id,
    );
    wait_stepping(&b);
    let (ok, m) = fault(&b, &["pause"]);
    assert!(ok, "{m}");
    std::thread::sleep(Duration::from_millis(1200));
    let (ok, m) = fault(&b, &["delay", "2", "250"]);
    assert!(ok && m.contains("250 ms"), "{m}");
    let (ok, m) = fault(&b, &["resume"]);
    assert!(ok, "{m}");
    std::thread::sleep(Duration::from_millis(800));
    assert!(fault(&b, &["delay", "2", "0"]).0);
    let (ok, m) = fault(&b, &["delay", "9", "100"]);
    assert!(!ok && m.contains("bad satellite"), "{m}");
    assert!(fault(&b, &["pace", "0"]).0);
    let st = g
        .wait_timeout(Duration::from_secs(120))
        .expect("the run ends");
    assert!(st.success());
    drop(g);
    let ta = std::fs::read(a.join("truth.csv")).unwrap();
    let tb = std::fs::read(b.join("truth.csv")).unwrap();
    assert!(
        ta == tb,
        "truth.csv differs between the plain and the handled run"
    );
    let s = summary(&b);
    assert!(
        s["paused_s"].as_f64().unwrap() >= 1.0,
        "paused_s {}",
        s["paused_s"]
    );
    assert_eq!(s["late_commands"], 0);
    assert_eq!(s["missed_commands"], 0);
    // The held commands' round trips include the 250 ms.
    assert!(
        s["latency_us"]["max"].as_f64().unwrap() >= 250e3,
        "{}",
        s["latency_us"]
    );
    let hand: Vec<(String, u64)> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["source"] == "manual")
        .map(|f| {
            (
                f["action"].as_str().unwrap().to_string(),
                f["sat"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(hand, vec![("delay".into(), 2), ("delay_end".into(), 2)]);

    // A delay past the deadline: agent 2's answers come too late and are not used.
    let c = d.join("c");
    let id = run_id();
    let mut g = Guard::new(
        run_cmd(
            &c,
            &[
                "--pace",
                "30",
                "--run-id",
                &id,
                "--set",
                "sim.deadline_ms=300",
            ],
        )
        .spawn()
        .unwrap(),
        &id,
    );
    wait_stepping(&c);
    assert!(fault(&c, &["delay", "2", "600"]).0);
    std::thread::sleep(Duration::from_millis(1500));
    assert!(fault(&c, &["delay", "2", "0"]).0);
    assert!(fault(&c, &["pace", "0"]).0);
    let st = g
        .wait_timeout(Duration::from_secs(120))
        .expect("the run ends");
    assert!(st.success());
    drop(g);
    let s = summary(&c);
    let late = s["late_by_agent"][2].as_u64().unwrap();
    let missed = s["missed_by_agent"][2].as_u64().unwrap();
    assert!(late >= 2 && missed >= 2, "late {late}, missed {missed}");
    for k in [0, 1, 3, 4, 5] {
        assert_eq!(s["late_by_agent"][k], 0, "agent {k}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The pictures of docs/view.md and the README: the live page of the faults scenario
/// (processes mode) at 19.3 h, the inscription forming, with a satellite stopped by
/// hand and one selected, and its replay at 32 h. `SKYWRITER_VIEW_SHOTS=docs/img cargo
/// test -p launcher --test it docs_screenshots -- --ignored`.
#[test]
#[ignore]
fn docs_screenshots() {
    let Some(shots) = std::env::var_os("SKYWRITER_VIEW_SHOTS").map(PathBuf::from) else {
        return;
    };
    let shots = if shots.is_absolute() {
        shots
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(shots)
    };
    let d = tmp_dir("view-shots");
    let out = d.join("out");
    let id = run_id();
    let scen = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/ipm-350km-faults.toml"
    );
    let mut child = Command::new(SKYWRITER)
        .args([
            "run", scen, "-q", "--view", "--pace", "40", "--run-id", &id, "--out",
        ])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let err = Stderr::follow(&mut child);
    let mut g = Guard::new(child, &id);
    let url = err.url();
    let tok = token_of(&url);
    rt().block_on(async {
        let mut b = Browser::launch("shots", 1400, 1000).await;
        b.goto(&url).await;
        b.wait_for(
            "skyw.frame && skyw.frame.step >= 1110",
            Duration::from_secs(300),
        )
        .await;
        click_satellite(&mut b, 44).await;
        b.click_on("#satactions button[data-op=stop]").await;
        b.wait_for("skyw.frame.step >= 1160", Duration::from_secs(60))
            .await;
        assert_eq!(post(&mut b, &tok, r#"{"op":"pause"}"#).await, 200);
        tokio::time::sleep(Duration::from_millis(800)).await;
        click_satellite(&mut b, 31).await;
        b.eval("window.scrollTo(0, 0)").await;
        tokio::time::sleep(Duration::from_millis(300)).await;
        // No menu shows blank: the pace menu holds the run's pace (40, not one of its
        // entries).
        assert_eq!(b.eval("document.getElementById('pace').value").await, "40");
        b.screenshot(&shots.join("view_live.png")).await;
        assert_eq!(post(&mut b, &tok, r#"{"op":"cont","sat":44}"#).await, 200);
        assert_eq!(post(&mut b, &tok, r#"{"op":"pace","pace":0}"#).await, 200);
        assert_eq!(post(&mut b, &tok, r#"{"op":"resume"}"#).await, 200);
    });
    let st = g
        .wait_timeout(Duration::from_secs(600))
        .expect("the run ends");
    assert!(st.success(), "{}", err.text());
    drop(g);
    let mut v = Command::new(SKYWRITER)
        .arg("view")
        .arg(&out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let verr = Stderr::follow(&mut v);
    let vurl = verr.url();
    let _k = KillOnDrop(v);
    rt().block_on(async {
        let mut b = Browser::launch("shots-replay", 1400, 1000).await;
        b.goto(&vurl).await;
        b.wait_for("skyw.replay && skyw.frame", T).await;
        b.eval("(() => { const s = document.getElementById('slider'); s.value = String(Math.round(s.max * 0.8)); s.dispatchEvent(new Event('input')); })()")
            .await;
        b.wait_for("skyw.ri > 100 && skyw.frame.step > 1000", T).await;
        tokio::time::sleep(Duration::from_millis(500)).await;
        assert_eq!(b.eval("document.getElementById('rspeed').value").await, "100");
        b.screenshot(&shots.join("view_replay.png")).await;
    });
    let _ = std::fs::remove_dir_all(&d);
}
