//! Timestamps of the relay's path, to see where a step's time goes (docs/multihost.md,
//! "Where the time goes"). Off unless the environment names a file prefix:
//!
//! ```sh
//! SKYWRITER_RELAY_TRACE=/path/prefix skywriter host --listen …   # and the same for `run`
//! ```
//!
//! Each traced thread then keeps one row per sample it handles and writes them when
//! it ends, as CSV: `PREFIX.<name>.csv` (the bridge's `bridge-est` and `bridge-cmd`,
//! a daemon's `HOST-est` and `HOST-cmd`). Every stamp is `CLOCK_MONOTONIC` in ns
//! ([`msgs::ipc::monotonic_ns`]), the clock of the world's `t_send_ns` and the
//! agents' `t_agent_recv_ns` / `t_agent_send_ns` too: on one machine (network
//! namespaces share it) the stamps of every process compare; across machines only
//! those taken on one machine do. Off, a trace costs one branch per sample.

use std::io::Write;
use std::path::PathBuf;

/// The environment variable that turns tracing on: a path prefix.
pub const ENV: &str = "SKYWRITER_RELAY_TRACE";

/// One traced thread's rows (ns stamps and counts, in the order of `header`).
pub struct Trace {
    path: Option<PathBuf>,
    header: &'static str,
    rows: Vec<Vec<u64>>,
}

impl Trace {
    /// A trace named `name` (part of the file name) with CSV columns `header`; off
    /// (records nothing) unless [`ENV`] is set.
    pub fn new(name: &str, header: &'static str) -> Trace {
        let path = std::env::var_os(ENV)
            .filter(|p| !p.is_empty())
            .map(|p| PathBuf::from(format!("{}.{name}.csv", p.to_string_lossy())));
        Trace {
            path,
            header,
            rows: Vec::new(),
        }
    }

    /// Whether rows are kept.
    pub fn on(&self) -> bool {
        self.path.is_some()
    }

    /// Keeps one row (when on).
    pub fn row(&mut self, r: &[u64]) {
        if self.on() {
            self.rows.push(r.to_vec());
        }
    }

    /// The CSV text: the header, then one line per row.
    pub fn csv(&self) -> String {
        let mut s = String::with_capacity(self.rows.len() * 64 + self.header.len() + 1);
        s.push_str(self.header);
        s.push('\n');
        for r in &self.rows {
            let line: Vec<String> = r.iter().map(u64::to_string).collect();
            s.push_str(&line.join(","));
            s.push('\n');
        }
        s
    }
}

impl Drop for Trace {
    fn drop(&mut self) {
        if let Some(p) = &self.path {
            let r = std::fs::File::create(p).and_then(|mut f| f.write_all(self.csv().as_bytes()));
            if let Err(e) = r {
                eprintln!("skywriter-relay: trace {}: {e}", p.display());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_kept_only_when_on_and_written_in_order() {
        let mut off = Trace {
            path: None,
            header: "a,b",
            rows: Vec::new(),
        };
        off.row(&[1, 2]);
        assert_eq!(off.csv(), "a,b\n");
        let dir = std::env::temp_dir().join(format!("skyw-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.x.csv");
        {
            let mut on = Trace {
                path: Some(p.clone()),
                header: "step,t",
                rows: Vec::new(),
            };
            on.row(&[7, 100]);
            on.row(&[8, 250]);
        }
        let text = std::fs::read_to_string(&p).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(text, "step,t\n7,100\n8,250\n");
    }
}
