//! `skywriter host --listen ENDPOINT` and `skywriter check --hosts`: the launcher's
//! doors to the relay (crate `relay`, binary `skywriter-relay`), which has Zenoh in it
//! so that this binary has not (docs/multihost.md).

use std::path::Path;
use std::process::Command;

fn relay_exe() -> Result<std::path::PathBuf, String> {
    crate::processes::find_exe("skywriter-relay").map_err(|e| {
        format!("{e}; it is built apart from the rest: cargo build --release -p relay")
    })
}

/// Becomes `skywriter-relay daemon --listen ENDPOINT` (exec: signals reach it).
pub fn serve(listen: &str, zenoh_config: Option<&Path>) -> Result<(), String> {
    use std::os::unix::process::CommandExt;
    msgs::hosts::check_endpoint(listen).map_err(|e| format!("--listen {e}"))?;
    let mut c = Command::new(relay_exe()?);
    c.arg("daemon").arg("--listen").arg(listen);
    if let Some(z) = zenoh_config {
        c.arg("--zenoh-config").arg(z);
    }
    Err(format!("cannot run skywriter-relay: {}", c.exec()))
}

/// Whether the daemon at `connect` answers: its line (`ok …` or `err …`).
pub fn probe(connect: &str, zenoh_config: Option<&Path>) -> Result<String, String> {
    let mut c = Command::new(relay_exe()?);
    c.arg("probe").arg("--connect").arg(connect);
    if let Some(z) = zenoh_config {
        c.arg("--zenoh-config").arg(z);
    }
    let out = c
        .output()
        .map_err(|e| format!("cannot run skywriter-relay: {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
    if out.status.success() {
        Ok(text)
    } else {
        Err(format!(
            "{text}{}",
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}
