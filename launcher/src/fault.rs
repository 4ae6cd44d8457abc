//! `skywriter fault RUN_DIR ACTION SAT`: a fault injected by hand into a running
//! processes-mode run. The launcher of that run listens on the control socket that
//! `RUN_DIR/pids.json` names, carries the action out like a scheduled fault (`kill`:
//! SIGKILL, `stop`/`cont`: SIGSTOP/SIGCONT, `restart`: start the killed agent again)
//! and adds it to the run's `summary.json` `faults` with `"source": "manual"`.
//!
//! The link faults (docs/links.md): `skywriter fault RUN_DIR jam SAT --hours H` (SAT
//! hears nothing and is heard by nobody) and `skywriter fault RUN_DIR partition A B
//! --hours H` (groups A and B, e.g. `0-28` and `29-57`, cannot hear each other), from
//! the next control step for H hours of simulated time. The launcher hands them to the
//! world, whose channel opens the window like a scheduled one
//! (`msgs::links::ManualLink`); summary.json lists it with `"source": "manual"`.
//! Signals sent straight to an agent's pid (also listed there) work too: the launcher
//! records an agent killed that way as a fault instead of failing the run.
//!
//! The same socket takes the run's clock and manual delays, carried out by the world
//! between two steps: `skywriter fault DIR pause`, `resume`, `pace STEPS_PER_S` (0: full
//! speed) and `delay SAT MS` (the agent's commands reach the world MS late; 0 ends it).
//! The live page (`--view`) sends its actions the same way.
//!
//! It waits (by default up to [`DEFAULT_WAIT`]) until the run is stepping, so it can
//! follow `skywriter run … &` at once.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

/// The actions `skywriter fault` accepts on a satellite.
pub const ACTIONS: [&str; 4] = ["kill", "stop", "cont", "restart"];

/// How `skywriter fault` waits by default for the run to be stepping (its start-up
/// takes 1–20 s: every agent process must connect first).
pub const DEFAULT_WAIT: Duration = Duration::from_secs(60);

/// What `pids.json` says of the run, read once.
enum State {
    /// No readable pids.json yet (the run is starting, or DIR is not a run).
    Absent(String),
    /// Started, not stepping yet (agents still connecting).
    Starting,
    /// Stepping: faults can be injected through this control socket.
    Stepping(String),
    /// The run has ended.
    Ended,
}

fn state(pids: &Path) -> State {
    let text = match std::fs::read_to_string(pids) {
        Ok(t) => t,
        Err(e) => return State::Absent(e.to_string()),
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return State::Absent("not valid JSON yet".into());
    };
    match (
        v["running"].as_bool(),
        v["stepping"].as_bool(),
        v["control"].as_str(),
    ) {
        (Some(false), ..) => State::Ended,
        (Some(true), Some(true), Some(c)) => State::Stepping(c.to_string()),
        _ => State::Starting,
    }
}

/// Sends one action to the run's launcher; its answer (`ok`) or the error. Waits up to
/// `wait` for the run to start stepping (`pids.json` written and every agent
/// connected: a fault during start-up would keep the world waiting for that agent), so
/// that `skywriter run … &` followed at once by `skywriter fault …` works.
pub fn fault(dir: &Path, action: &str, sat: usize, wait: Duration) -> Result<String, String> {
    if !ACTIONS.contains(&action) {
        return Err(format!(
            "unknown action {action:?}: one of {}",
            ACTIONS.join(", ")
        ));
    }
    send_line(dir, &format!("{action} {sat}"), wait)
        .map(|_| format!("{action} agent {sat}: ok"))
        .map_err(|e| format!("{action} agent {sat}: {e}"))
}

/// The request line of a link fault (`jam SAT`, `partition A B`, with `--hours`),
/// checked for shape; the launcher checks the values.
pub fn link_request(action: &str, args: &[String], hours: Option<f64>) -> Result<String, String> {
    let want = if action == "partition" { 2 } else { 1 };
    if args.len() != want {
        return Err(match action {
            "partition" => format!(
                "partition needs two groups (e.g. `partition 0-28 29-57 --hours 6`), got {}",
                args.len()
            ),
            _ => format!("{action} needs one satellite index, got {}", args.len()),
        });
    }
    match hours {
        Some(h) if h.is_finite() && h > 0.0 => Ok(format!("{action} {} {h}", args.join(" "))),
        Some(h) => Err(format!("--hours {h}: must be a positive number of hours")),
        None => Err(format!(
            "{action} needs --hours H (how long, simulated hours)"
        )),
    }
}

/// `skywriter fault DIR ACTION ARGS…`: a satellite action (`kill|stop|cont|restart
/// SAT`, `delay SAT MS`), a clock action (`pause`, `resume`, `pace STEPS_PER_S`) or a
/// link fault (`jam SAT`, `partition A B`, with `--hours H`).
pub fn command(
    dir: &Path,
    action: &str,
    args: &[String],
    hours: Option<f64>,
    wait: Duration,
) -> Result<String, String> {
    let usage = "expected `kill|stop|cont|restart SAT`, `restart-host NAME`, `delay SAT MS`, `pause`, `resume`, `pace STEPS_PER_S`, `jam SAT --hours H` or `partition A B --hours H`";
    let num = |s: &str, what: &str| -> Result<f64, String> {
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .ok_or_else(|| format!("{action}: {what} {s:?} is not a number ≥ 0"))
    };
    let sat = |s: &str| -> Result<usize, String> {
        s.parse::<usize>()
            .map_err(|_| format!("{action}: satellite {s:?} is not an index"))
    };
    const ALL: [&str; 11] = [
        "restart-host",
        "kill",
        "stop",
        "cont",
        "restart",
        "delay",
        "pause",
        "resume",
        "pace",
        "jam",
        "partition",
    ];
    if !ALL.contains(&action) {
        return Err(format!(
            "unknown action {action:?}: one of {}",
            ALL.join(", ")
        ));
    }
    if hours.is_some() && !matches!(action, "jam" | "partition") {
        return Err(format!("{action} takes no --hours"));
    }
    match (action, args) {
        ("jam" | "partition", _) => {
            let line = link_request(action, args, hours)?;
            let what = format!("{action} {}", args.join(" "));
            send_line(dir, &line, wait)
                .map(|_| format!("{what}: ok"))
                .map_err(|e| format!("{what}: {e}"))
        }
        (a, [k]) if ACTIONS.contains(&a) => fault(dir, a, sat(k)?, wait),
        ("delay", [k, ms]) => {
            let (k, ms) = (sat(k)?, num(ms, "delay (ms)")?);
            send_line(dir, &format!("delay {k} {ms}"), wait)
                .map(|_| {
                    if ms > 0.0 {
                        format!("delay agent {k} by {ms} ms: ok")
                    } else {
                        format!("end the delay of agent {k}: ok")
                    }
                })
                .map_err(|e| format!("delay agent {k}: {e}"))
        }
        // `--hosts`: a daemon that came back gets its agents again (docs/multihost.md).
        ("restart-host", [name]) => send_line(dir, &format!("restart-host {name}"), wait)
            .map(|_| format!("restart-host {name}: ok"))
            .map_err(|e| format!("restart-host {name}: {e}")),
        ("pause" | "resume", []) => send_line(dir, action, wait)
            .map(|_| format!("{action}: ok"))
            .map_err(|e| format!("{action}: {e}")),
        ("pace", [p]) => {
            let p = num(p, "pace (steps per second)")?;
            send_line(dir, &format!("pace {p}"), wait)
                .map(|_| format!("pace {p}: ok"))
                .map_err(|e| format!("pace {p}: {e}"))
        }
        _ => Err(format!("{action} {}: {usage}", args.join(" "))),
    }
}

/// Sends one line to the run's control socket: `ok`, or the reason the launcher gave
/// (`err …`), or why it could not be reached.
pub fn send_line(dir: &Path, line: &str, wait: Duration) -> Result<String, String> {
    let pids = dir.join(crate::processes::PIDS_FILE);
    let t0 = Instant::now();
    let mut told = false;
    let control = loop {
        let st = state(&pids);
        match st {
            State::Stepping(c) => break c,
            State::Ended => {
                return Err(format!(
                    "the run in {} is not running (it has ended)",
                    dir.display()
                ))
            }
            _ if t0.elapsed() >= wait => {
                return Err(match st {
                    State::Absent(e) => format!(
                    "{}: {e} after waiting {:.0} s (is {} the directory of a processes-mode run?)",
                    pids.display(),
                    wait.as_secs_f64(),
                    dir.display()
                ),
                    _ => format!(
                        "the run in {} did not start stepping within {:.0} s",
                        dir.display(),
                        wait.as_secs_f64()
                    ),
                })
            }
            _ => {}
        }
        if !told && t0.elapsed() >= Duration::from_millis(500) {
            eprintln!(
                "skywriter fault: waiting for the run in {} to start (at most {:.0} s)",
                dir.display(),
                wait.as_secs_f64()
            );
            told = true;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut s = UnixStream::connect(&control)
        .map_err(|e| format!("{control}: {e} (has the run ended?)"))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| e.to_string())?;
    writeln!(s, "{line}").map_err(|e| format!("{control}: {e}"))?;
    let mut answer = String::new();
    BufReader::new(&s)
        .read_line(&mut answer)
        .map_err(|e| format!("{control}: no answer: {e}"))?;
    let answer = answer.trim().to_string();
    match answer.strip_prefix("err") {
        Some(why) => Err(why.trim().to_string()),
        None if answer == "ok" => Ok(answer),
        None => Err(format!("unexpected answer {answer:?}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::net::UnixListener;

    fn tmp(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!(
            "skywriter-fault-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn it_waits_for_a_run_that_is_starting_then_sends_the_action() {
        // `skywriter run … &` then `skywriter fault …` at once: pids.json appears a
        // little later, first not stepping (agents connecting), then stepping.
        let d = tmp("wait");
        let sock = d.join("control.sock");
        let listener = UnixListener::bind(&sock).unwrap();
        let pids = d.join(crate::processes::PIDS_FILE);
        let (p2, s2) = (pids.clone(), sock.clone());
        let server = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            let c = s2.display().to_string();
            let write = |stepping: bool| {
                let v = serde_json::json!({"running": true, "stepping": stepping, "control": c});
                std::fs::write(&p2, v.to_string()).unwrap();
            };
            write(false);
            std::thread::sleep(Duration::from_millis(300));
            write(true);
            let (mut s, _) = listener.accept().unwrap();
            let mut line = String::new();
            BufReader::new(&s).read_line(&mut line).unwrap();
            writeln!(s, "ok").unwrap();
            line
        });
        let t0 = Instant::now();
        let got = fault(&d, "kill", 3, Duration::from_secs(20)).unwrap();
        assert_eq!(got, "kill agent 3: ok");
        assert!(
            t0.elapsed() >= Duration::from_millis(600),
            "did not wait for stepping"
        );
        assert_eq!(server.join().unwrap(), "kill 3\n");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn it_gives_up_with_a_clear_message() {
        let d = tmp("none");
        let e = fault(&d, "stop", 1, Duration::from_millis(300)).unwrap_err();
        assert!(
            e.contains("pids.json") && e.contains("after waiting"),
            "{e}"
        );
        let pids = d.join(crate::processes::PIDS_FILE);
        std::fs::write(
            &pids,
            r#"{"running": true, "stepping": false, "control": "/x"}"#,
        )
        .unwrap();
        let e = fault(&d, "stop", 1, Duration::from_millis(300)).unwrap_err();
        assert!(e.contains("did not start stepping"), "{e}");
        // An ended run: at once, without waiting.
        std::fs::write(&pids, r#"{"running": false}"#).unwrap();
        let t0 = Instant::now();
        let e = fault(&d, "stop", 1, Duration::from_secs(30)).unwrap_err();
        assert!(
            e.contains("not running") && t0.elapsed() < Duration::from_secs(5),
            "{e}"
        );
        let e = fault(&d, "explode", 1, Duration::from_secs(30)).unwrap_err();
        assert!(e.contains("unknown action"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
