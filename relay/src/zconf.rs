//! The Zenoh sessions of the relay: peer mode, no multicast scouting and no gossip
//! (a run's links are exactly the endpoints it names), optionally on top of a user's
//! Zenoh configuration file (TLS, access control: docs/multihost.md).

use std::path::Path;
use zenoh::{Config, Session, Wait};

fn base(file: Option<&Path>) -> Result<Config, String> {
    let mut c = match file {
        Some(f) => Config::from_file(f).map_err(|e| format!("{}: {e}", f.display()))?,
        None => Config::default(),
    };
    let set = |c: &mut Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| format!("zenoh config {k} = {v}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"")?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // The relay's own wake-ups carry the timing; Zenoh's batching would add to it.
    Ok(c)
}

/// A session that listens on `endpoint` (the daemon of `skywriter host`).
pub fn listen(endpoint: &str, file: Option<&Path>) -> Result<Session, String> {
    msgs::hosts::check_endpoint(endpoint)?;
    let mut c = base(file)?;
    c.insert_json5("listen/endpoints", &format!("[{endpoint:?}]"))
        .map_err(|e| format!("listen endpoint {endpoint}: {e}"))?;
    c.insert_json5("connect/endpoints", "[]")
        .map_err(|e| e.to_string())?;
    zenoh::open(c)
        .wait()
        .map_err(|e| format!("cannot listen on {endpoint}: {e}"))
}

/// A session that connects to `endpoint` only (the launcher's end of one host's link);
/// fails when the host does not answer within Zenoh's connect timeout.
pub fn connect(endpoint: &str, file: Option<&Path>) -> Result<Session, String> {
    msgs::hosts::check_endpoint(endpoint)?;
    let mut c = base(file)?;
    c.insert_json5("connect/endpoints", &format!("[{endpoint:?}]"))
        .map_err(|e| format!("connect endpoint {endpoint}: {e}"))?;
    c.insert_json5("listen/endpoints", "[]")
        .map_err(|e| e.to_string())?;
    // Fail at once (not retry for ever) when the daemon is not there.
    c.insert_json5("connect/timeout_ms", "5000")
        .map_err(|e| e.to_string())?;
    c.insert_json5("connect/exit_on_failure", "true")
        .map_err(|e| e.to_string())?;
    // A link lost is tried again (Zenoh does it by itself) every 0.25 s at first, at
    // most every 1 s (Zenoh's defaults: 1 s, 4 s), so that a daemon started again is
    // connected again within a second (`fault … restart-host`).
    c.insert_json5(
        "connect/retry",
        r#"{"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}"#,
    )
    .map_err(|e| format!("zenoh config connect/retry: {e}"))?;
    zenoh::open(c)
        .wait()
        .map_err(|e| format!("cannot connect to {endpoint}: {e}"))
}
