//! `skywriter fault RUN_DIR ACTION SAT`: a fault injected by hand into a running
//! processes-mode run. The launcher of that run listens on the control socket that
//! `RUN_DIR/pids.json` names, carries the action out like a scheduled fault (`kill`:
//! SIGKILL, `stop`/`cont`: SIGSTOP/SIGCONT, `restart`: start the killed agent again)
//! and adds it to the run's `summary.json` `faults` with `"source": "manual"`.
//! Signals sent straight to an agent's pid (also listed there) work too: the launcher
//! records an agent killed that way as a fault instead of failing the run.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::Duration;

/// The actions `skywriter fault` accepts.
pub const ACTIONS: [&str; 4] = ["kill", "stop", "cont", "restart"];

/// Sends one action to the run's launcher; its answer (`ok`) or the error.
pub fn fault(dir: &Path, action: &str, sat: usize) -> Result<String, String> {
    if !ACTIONS.contains(&action) {
        return Err(format!(
            "unknown action {action:?}: one of {}",
            ACTIONS.join(", ")
        ));
    }
    let pids = dir.join(crate::processes::PIDS_FILE);
    let text = std::fs::read_to_string(&pids).map_err(|e| {
        format!(
            "{}: {e} (is {} the directory of a processes-mode run?)",
            pids.display(),
            dir.display()
        )
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", pids.display()))?;
    let control = match (v["running"].as_bool(), v["control"].as_str()) {
        (Some(true), Some(c)) => c.to_string(),
        _ => return Err(format!("the run in {} is not running", dir.display())),
    };
    let mut s = UnixStream::connect(&control)
        .map_err(|e| format!("{control}: {e} (has the run ended?)"))?;
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .map_err(|e| e.to_string())?;
    writeln!(s, "{action} {sat}").map_err(|e| format!("{control}: {e}"))?;
    let mut answer = String::new();
    BufReader::new(&s)
        .read_line(&mut answer)
        .map_err(|e| format!("{control}: no answer: {e}"))?;
    let answer = answer.trim().to_string();
    match answer.strip_prefix("err") {
        Some(why) => Err(format!("{action} agent {sat}: {}", why.trim())),
        None if answer == "ok" => Ok(format!("{action} agent {sat}: ok")),
        None => Err(format!(
            "{action} agent {sat}: unexpected answer {answer:?}"
        )),
    }
}
