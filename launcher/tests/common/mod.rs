//! Helpers shared by the process tests: unique run ids and temporary directories,
//! finding a run's processes, and a [`Guard`] that ends every process of a run and
//! removes its files on drop — also when a test fails.
#![allow(dead_code)]

use launcher::processes::remove_run_files;
use std::fs;
use std::path::PathBuf;
use std::process::{Child, ExitStatus};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

pub static SEQ: AtomicUsize = AtomicUsize::new(0);

pub fn run_id() -> String {
    format!(
        "skyw-{}-t{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::SeqCst)
    )
}

pub fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "skywriter-test-{}-{tag}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

/// pids of live processes whose command line contains `needle`.
pub fn processes_with(needle: &str) -> Vec<u32> {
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

pub fn kill(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) on a pid of this test's run.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Owns the launcher of one run; on drop ends it and every process of the run (a
/// stopped agent is continued first) and removes the run's files.
pub struct Guard {
    pub child: Option<Child>,
    pub run_id: String,
}

impl Guard {
    pub fn new(child: Child, run_id: &str) -> Guard {
        Guard {
            child: Some(child),
            run_id: run_id.to_string(),
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// Waits for the child at most `t`; None on timeout.
    pub fn wait_timeout(&mut self, t: Duration) -> Option<ExitStatus> {
        let c = self.child.as_mut()?;
        let t0 = Instant::now();
        loop {
            if let Ok(Some(st)) = c.try_wait() {
                return Some(st);
            }
            if t0.elapsed() > t {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the child and returns (status, stdout, stderr).
    pub fn finish(mut self, t: Duration) -> (ExitStatus, String, String) {
        let st = self
            .wait_timeout(t)
            .unwrap_or_else(|| panic!("the run did not end within {t:?}"));
        let mut c = self.child.take().unwrap();
        let mut out = String::new();
        let mut err = String::new();
        use std::io::Read;
        if let Some(mut o) = c.stdout.take() {
            let _ = o.read_to_string(&mut out);
        }
        if let Some(mut e) = c.stderr.take() {
            let _ = e.read_to_string(&mut err);
        }
        // Already reaped by try_wait; returns the same status.
        let _ = c.wait();
        (st, out, err)
    }
}

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            if let Ok(None) = c.try_wait() {
                kill(c.id(), libc::SIGTERM);
                let t0 = Instant::now();
                while t0.elapsed() < Duration::from_secs(5) {
                    if let Ok(Some(_)) = c.try_wait() {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(20));
                }
                let _ = c.kill();
                let _ = c.wait();
            }
        }
        for pid in processes_with(&self.run_id) {
            kill(pid, libc::SIGCONT);
            kill(pid, libc::SIGKILL);
        }
        std::thread::sleep(Duration::from_millis(50));
        remove_run_files(&self.run_id);
    }
}
