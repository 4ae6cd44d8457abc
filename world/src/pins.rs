//! Who may command which satellite in the processes mode, and the world's line to its
//! launcher.
//!
//! [`Pins`]: satellite k is commanded only by the publisher named `agent-k` whose node
//! belongs to the process the launcher started for k (or, for a relay that speaks for
//! remote agents, the process the launcher names for them). The launcher tells the
//! world each pid on its stdin (`agent K PID`, also after every restart); a restart
//! unpins the old publisher. Without the launcher's pids (`skywriter-world` started by
//! hand) the first publisher named `agent-k` is pinned (trust on first use). The table
//! is published on `R/pins` (for a relay's bridge and outside tools; the agents read
//! only the estimates).
//!
//! [`LauncherLine`]: a reader thread turns the world's stdin into messages: pids, fault
//! answers (`ok` / `err …`), and the end of the stream (the launcher is gone). The
//! hand controls on the same stream (`pause`, `resume`, `pace X`, `delay K MS`:
//! [`crate::control`]) are carried out on the run's [`Gate`] at once; malformed ones
//! are counted and otherwise ignored.

use crate::control::{Gate, Line};
use msgs::ipc::{self, PublisherInfo};
use msgs::links::ManualLink;
use std::collections::HashMap;
use std::io::BufRead;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::Arc;
use std::time::Duration;

/// The pin table of a run of N satellites.
#[derive(Clone, Debug, Default)]
pub struct Pins {
    /// The process that speaks for each satellite, as the launcher said.
    pub expected: Vec<Option<u32>>,
    /// The pinned publisher of each satellite (and its process).
    pub pinned: Vec<Option<(u128, u32)>>,
    by_id: HashMap<u128, usize>,
    /// Pin by name alone when no pid is known (no launcher).
    pub trust_names: bool,
    /// The other host each satellite's agent runs on (`host K NAME`, index into
    /// `host_names`); None: this machine.
    pub host: Vec<Option<usize>>,
    /// The other hosts named so far, in the order the launcher named them.
    pub host_names: Vec<String>,
    /// The table changed since it was last published.
    pub changed: bool,
}

impl Pins {
    pub fn new(n: usize, trust_names: bool) -> Self {
        Self {
            expected: vec![None; n],
            pinned: vec![None; n],
            by_id: HashMap::new(),
            trust_names,
            host: vec![None; n],
            host_names: Vec::new(),
            changed: true,
        }
    }

    /// The launcher runs satellite `k`'s agent on host `name` (only for the world's
    /// round trips by host; who may command k is still [`Pins::expect`]'s).
    pub fn place(&mut self, k: usize, name: &str) {
        if k >= self.host.len() {
            return;
        }
        let i = match self.host_names.iter().position(|h| h == name) {
            Some(i) => i,
            None => {
                self.host_names.push(name.to_string());
                self.host_names.len() - 1
            }
        };
        self.host[k] = Some(i);
    }

    /// The launcher started process `pid` for satellite `k` (a start or a restart):
    /// the old pin goes, also when the pid is the same — a relay that speaks for a
    /// remote agent (docs/multihost.md) makes a new publisher `agent-k` when that
    /// agent is restarted, and the launcher names the relay again.
    pub fn expect(&mut self, k: usize, pid: u32) {
        if k >= self.expected.len() {
            return;
        }
        self.expected[k] = Some(pid);
        if let Some((id, _)) = self.pinned[k] {
            self.by_id.remove(&id);
            self.pinned[k] = None;
            self.changed = true;
        }
    }

    /// Whether publisher `id` is the one of satellite `k`.
    #[inline]
    pub fn is(&self, k: usize, id: u128) -> bool {
        matches!(self.pinned.get(k), Some(Some((p, _))) if *p == id)
    }

    /// The satellite publisher `id` is pinned to.
    pub fn sat_of(&self, id: u128) -> Option<usize> {
        self.by_id.get(&id).copied()
    }

    pub fn all_pinned(&self) -> bool {
        self.pinned.iter().all(|p| p.is_some())
    }

    /// Satellites with a known process but no pin yet.
    pub fn pending(&self) -> bool {
        self.pinned
            .iter()
            .zip(&self.expected)
            .any(|(p, e)| p.is_none() && (e.is_some() || self.trust_names))
    }

    /// Pins every unpinned satellite whose publisher is among `pubs`: named `agent-k`
    /// and of the expected process. Returns the satellites pinned (in the order met).
    pub fn resolve(&mut self, pubs: &[PublisherInfo]) -> Vec<usize> {
        let mut done = Vec::new();
        for p in pubs {
            let Some(k) = ipc::agent_index(&p.name) else {
                continue;
            };
            if k >= self.pinned.len() || self.pinned[k].is_some() || self.by_id.contains_key(&p.id)
            {
                continue;
            }
            let ok = match self.expected[k] {
                Some(pid) => pid == p.pid,
                None => self.trust_names,
            };
            if ok {
                self.pinned[k] = Some((p.id, p.pid));
                self.by_id.insert(p.id, k);
                self.changed = true;
                done.push(k);
            }
        }
        done
    }

    /// The table for `R/pins`.
    pub fn table(&self) -> Vec<ipc::Pin> {
        self.pinned
            .iter()
            .enumerate()
            .map(|(k, p)| match p {
                Some((id, pid)) => ipc::Pin::new(k, *pid, *id),
                None => ipc::Pin::new(k, 0, 0),
            })
            .collect()
    }

    /// The processes the launcher named (for the clean-up after the launcher died).
    pub fn pids(&self) -> Vec<u32> {
        self.expected.iter().flatten().copied().collect()
    }
}

/// A message from the launcher (one line of the world's stdin).
#[derive(Clone, Debug, PartialEq)]
pub enum LauncherLine {
    /// `agent K PID`: process PID speaks for satellite K.
    Agent(usize, u32),
    /// `host K NAME`: satellite K's agent runs on the other host NAME.
    Host(usize, String),
    /// `link jam SAT H` or `link partition A B H`: a link fault by hand.
    Link(ManualLink),
    /// A `link …` line that does not parse (ignored, logged).
    BadLink(String),
    /// `ok` or `err …`: the answer to a fault request.
    Answer(String),
    /// stdin closed: the launcher is gone.
    Closed,
}

/// Parses one line of the world's stdin (`n` satellites).
pub fn parse_line(line: &str, n: usize) -> Option<LauncherLine> {
    let f: Vec<&str> = line.split_whitespace().collect();
    match f.as_slice() {
        ["agent", k, pid] => Some(LauncherLine::Agent(k.parse().ok()?, pid.parse().ok()?)),
        ["host", k, name] => Some(LauncherLine::Host(k.parse().ok()?, name.to_string())),
        ["link", rest @ ..] => Some(match ManualLink::parse(rest, n) {
            Ok(m) => LauncherLine::Link(m),
            Err(e) => LauncherLine::BadLink(format!("{}: {e}", line.trim())),
        }),
        [] => None,
        _ => Some(LauncherLine::Answer(line.trim().to_string())),
    }
}

/// The world's stdin, read on a thread.
pub struct Launcher {
    rx: Receiver<LauncherLine>,
    /// Link faults by hand received and not yet applied (`Ok`), or refused (`Err`).
    pub links: Vec<Result<ManualLink, String>>,
    /// stdin has closed.
    pub closed: bool,
    /// The run's clock and manual delays, driven by the control lines.
    pub gate: Arc<Gate>,
    /// Malformed or out-of-range control lines so far.
    pub bad_control: Arc<AtomicU64>,
}

impl Launcher {
    /// Starts the reader thread on stdin (a run of `n` satellites).
    pub fn stdin(n: usize) -> Launcher {
        let (tx, rx) = channel();
        let gate = Arc::new(Gate::new(n));
        let bad_control = Arc::new(AtomicU64::new(0));
        let (g, bad) = (gate.clone(), bad_control.clone());
        std::thread::spawn(move || {
            let stdin = std::io::stdin();
            for line in stdin.lock().lines() {
                let Ok(line) = line else { break };
                let ok = match crate::control::parse_line(&line) {
                    Ok(Line::Pause) => {
                        g.set_paused(true);
                        true
                    }
                    Ok(Line::Resume) => {
                        g.set_paused(false);
                        true
                    }
                    Ok(Line::Pace(p)) => {
                        g.set_pace(Some(p));
                        true
                    }
                    Ok(Line::Delay(k, ms)) => g.set_delay(k, ms).is_ok(),
                    Ok(Line::Answer(_)) => {
                        if let Some(m) = parse_line(&line, n) {
                            if tx.send(m).is_err() {
                                return;
                            }
                        }
                        true
                    }
                    Err(_) => false,
                };
                if !ok {
                    bad.fetch_add(1, Ordering::Relaxed);
                }
            }
            let _ = tx.send(LauncherLine::Closed);
        });
        Launcher {
            rx,
            closed: false,
            gate,
            bad_control,
            links: Vec::new(),
        }
    }

    /// A launcher that never says anything (no stdin protocol).
    pub fn none(n: usize) -> Launcher {
        let (_tx, rx) = channel();
        Launcher {
            rx,
            closed: false,
            gate: Arc::new(Gate::new(n)),
            bad_control: Arc::new(AtomicU64::new(0)),
            links: Vec::new(),
        }
    }

    /// Applies every pid line waiting; keeps nothing else (answers come only when
    /// asked for, see [`Launcher::answer`]).
    pub fn drain(&mut self, pins: &mut Pins) {
        while let Ok(m) = self.rx.try_recv() {
            self.take(m, pins);
        }
    }

    fn take(&mut self, m: LauncherLine, pins: &mut Pins) -> Option<String> {
        match m {
            LauncherLine::Agent(k, pid) => {
                pins.expect(k, pid);
                None
            }
            LauncherLine::Host(k, name) => {
                pins.place(k, &name);
                None
            }
            LauncherLine::Link(m) => {
                self.links.push(Ok(m));
                None
            }
            LauncherLine::BadLink(e) => {
                self.links.push(Err(e));
                None
            }
            LauncherLine::Answer(a) => Some(a),
            LauncherLine::Closed => {
                self.closed = true;
                None
            }
        }
    }

    /// Waits up to `tick` for the answer to a fault request, applying pid lines that
    /// come first. Ok(None): not yet; Err: the launcher is gone.
    pub fn answer(&mut self, pins: &mut Pins, tick: Duration) -> Result<Option<String>, String> {
        if self.closed {
            return Err("the launcher closed the fault channel".into());
        }
        match self.rx.recv_timeout(tick) {
            Ok(m) => {
                let a = self.take(m, pins);
                if self.closed {
                    return Err("the launcher closed the fault channel".into());
                }
                Ok(a)
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                self.closed = true;
                Err("the launcher closed the fault channel".into())
            }
        }
    }
}

/// The world's parent process now (the launcher, unless it died: then another).
pub fn parent_pid() -> u32 {
    // SAFETY: getppid has no preconditions.
    unsafe { libc::getppid() as u32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(name: &str, id: u128, pid: u32) -> PublisherInfo {
        PublisherInfo {
            name: name.into(),
            id,
            pid,
        }
    }

    #[test]
    fn only_the_process_the_launcher_named_is_pinned() {
        let mut p = Pins::new(3, false);
        p.expect(0, 100);
        p.expect(1, 101);
        // A rogue with the right name but another pid, and a publisher of another
        // name in the genuine process, are not pinned.
        let pubs = [
            info("agent-0", 7, 999),
            info("observer", 8, 100),
            info("agent-0", 9, 100),
            info("agent-1", 10, 101),
            info("agent-2", 11, 102),
        ];
        assert_eq!(p.resolve(&pubs), vec![0, 1]);
        assert!(p.is(0, 9) && !p.is(0, 7) && p.is(1, 10));
        assert!(!p.all_pinned() && !p.pending());
        assert_eq!(p.sat_of(10), Some(1));
        // Satellite 2's process becomes known: pinned on the next resolve.
        p.expect(2, 102);
        assert!(p.pending());
        assert_eq!(p.resolve(&pubs), vec![2]);
        assert!(p.all_pinned());
        // A restart of 1 unpins its old publisher until the new one appears.
        p.changed = false;
        p.expect(1, 201);
        assert!(p.changed && !p.is(1, 10) && p.sat_of(10).is_none());
        assert_eq!(p.resolve(&pubs), Vec::<usize>::new());
        assert_eq!(p.resolve(&[info("agent-1", 12, 201)]), vec![1]);
        assert!(p.is(1, 12));
        let t = p.table();
        assert_eq!((t[1].pid, t[1].id()), (201, 12));
        // The same pid said again (a relay's new publisher for a restarted remote
        // agent): unpinned, then pinned to that process's publisher of the name.
        p.expect(1, 201);
        assert!(!p.is(1, 12) && p.pending());
        assert_eq!(p.resolve(&[info("agent-1", 13, 201)]), vec![1]);
        assert!(p.is(1, 13) && p.sat_of(12).is_none());
    }

    #[test]
    fn without_a_launcher_the_first_publisher_of_the_name_is_pinned() {
        let mut p = Pins::new(2, true);
        assert!(p.pending());
        p.resolve(&[info("agent-1", 5, 1), info("agent-1", 6, 2)]);
        assert!(p.is(1, 5) && !p.is(1, 6));
    }

    #[test]
    fn hosts_are_numbered_in_the_order_they_are_named() {
        let mut p = Pins::new(4, false);
        p.place(2, "b");
        p.place(0, "c");
        p.place(3, "b");
        p.place(9, "d"); // out of range: ignored
        assert_eq!(p.host, [Some(1), None, Some(0), Some(0)]);
        assert_eq!(p.host_names, ["b", "c"]);
    }

    #[test]
    fn launcher_lines() {
        assert_eq!(
            parse_line("agent 3 4567", 10),
            Some(LauncherLine::Agent(3, 4567))
        );
        assert_eq!(
            parse_line("ok", 10),
            Some(LauncherLine::Answer("ok".into()))
        );
        assert_eq!(
            parse_line("err agent 3 is not running", 10),
            Some(LauncherLine::Answer("err agent 3 is not running".into()))
        );
        assert_eq!(parse_line("  ", 10), None);
        assert_eq!(parse_line("agent x 1", 10), None);
        assert_eq!(
            parse_line("host 7 lab-2", 10),
            Some(LauncherLine::Host(7, "lab-2".into()))
        );
        assert_eq!(parse_line("host x b", 10), None);
        assert_eq!(
            parse_line("link jam 3 1.5", 10),
            Some(LauncherLine::Link(ManualLink::Jam { sat: 3, hours: 1.5 }))
        );
        assert!(matches!(
            parse_line("link jam 30 1", 10),
            Some(LauncherLine::BadLink(_))
        ));
    }
}
