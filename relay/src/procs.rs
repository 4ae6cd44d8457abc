//! Child processes of the relay: finding the agent's executable, starting an agent
//! that the kernel kills when its starter goes, ending children, and the process's
//! own end on SIGTERM/SIGINT (a flag the loops look at).

use serde_json::{json, Value};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

/// SIGTERM and SIGINT set [`stopping`] instead of ending the process at once.
pub fn catch_termination() {
    // SAFETY: the handler only stores into an atomic (async-signal-safe).
    unsafe {
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
    }
}

/// Whether SIGTERM or SIGINT came.
pub fn stopping() -> bool {
    STOP.load(Ordering::SeqCst)
}

pub use msgs::exe::find_exe;

/// Starts `cmd` in a process group of its own, killed by the kernel (SIGKILL) when
/// the thread that starts it ends (PR_SET_PDEATHSIG), as the launcher does.
pub fn spawn(cmd: &mut Command) -> std::io::Result<Child> {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::setpgid(0, 0);
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    cmd.spawn()
}

/// Sends `sig` to process `pid`.
pub fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: plain kill(2).
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// Ends children: SIGCONT and SIGTERM, then SIGKILL after `grace`; reaps all.
pub fn end_all(children: &mut [Child], grace: Duration) {
    for c in children.iter() {
        signal(c.id(), libc::SIGCONT);
        signal(c.id(), libc::SIGTERM);
    }
    let t = Instant::now();
    loop {
        let alive = children
            .iter_mut()
            .map(|c| matches!(c.try_wait(), Ok(None)))
            .filter(|alive| *alive)
            .count();
        if alive == 0 {
            return;
        }
        if t.elapsed() >= grace {
            for c in children.iter_mut() {
                let _ = c.kill();
                let _ = c.wait();
            }
            return;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// This process's peak memory and CPU time so far (getrusage(2), RUSAGE_SELF): the
/// bridge's in summary.json `hosts.bridge`, the daemon's in its last log line.
pub fn own_usage() -> Value {
    // SAFETY: getrusage fills the struct it is given.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut r) } != 0 {
        return Value::Null;
    }
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 / 1e6;
    json!({"max_rss_kib": r.ru_maxrss, "user_s": s(r.ru_utime), "sys_s": s(r.ru_stime),
           "threads": std::fs::read_dir("/proc/self/task").map(|d| d.count()).unwrap_or(0)})
}
