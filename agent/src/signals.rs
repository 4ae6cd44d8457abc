//! The agent's record of the signals that end it: one process-wide atomic word written
//! by its own signal handler, so that the check at the top of every step is one relaxed
//! load (iceoryx2's `SignalHandler::last_signal()` takes a process-wide mutex on every
//! call: on a 2-core machine that check was 3–7 % of the agents' samples, the first
//! memory an agent touched after each wake-up; docs/latency.md).
//!
//! [`install`] first lets iceoryx2 make its signal handler (a singleton made once, on
//! first use, that would otherwise replace this one when iceoryx2 first touches it),
//! then installs [`on_signal`] for the same signals as iceoryx2's handler
//! ([`CAUGHT`]: SIGTERM, SIGINT, SIGQUIT, SIGABRT, SIGUSR1, SIGPROF and SIGVTALRM end
//! the agent; SIGCONT, SIGTSTP, SIGTTIN, SIGTTOU and SIGURG only interrupt a wait),
//! without `SA_RESTART`, so that a blocking wait (`FUTEX_WAIT`) returns `EINTR` and the
//! agent checks at once.
//!
//! Unlike iceoryx2's record, which keeps the last signal of any kind, the first ending
//! signal is kept until it is taken ([`take_ending`]): a SIGCONT that follows a SIGTERM
//! (as a launcher sends to an agent it had stopped) cannot hide it.

use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};
use std::sync::atomic::{AtomicI32, Ordering};

/// The signals caught (those of iceoryx2's `NonFatalFetchableSignal`), and whether each
/// ends the agent (its default action is to terminate).
pub const CAUGHT: [(i32, bool); 12] = [
    (libc::SIGTERM, true),
    (libc::SIGINT, true),
    (libc::SIGQUIT, true),
    (libc::SIGABRT, true),
    (libc::SIGUSR1, true),
    (libc::SIGPROF, true),
    (libc::SIGVTALRM, true),
    (libc::SIGCONT, false),
    (libc::SIGTSTP, false),
    (libc::SIGTTIN, false),
    (libc::SIGTTOU, false),
    (libc::SIGURG, false),
];

/// The first ending signal caught and not yet taken; 0 for none.
static ENDING: AtomicI32 = AtomicI32::new(0);

/// Whether signal `sig` ends the agent.
pub fn is_ending(sig: i32) -> bool {
    CAUGHT.iter().any(|&(s, end)| end && s == sig)
}

/// The signal number of one of iceoryx2's caught signals that should end the agent,
/// None for those that only interrupt a wait.
pub fn ending_signal(s: NonFatalFetchableSignal) -> Option<i32> {
    let sig = s as i32;
    is_ending(sig).then_some(sig)
}

/// The handler: async-signal-safe (one compare-and-swap on a lock-free atomic).
extern "C" fn on_signal(sig: libc::c_int) {
    if is_ending(sig) {
        keep(sig);
    }
}

/// Records ending signal `sig` unless one is already waiting to be taken.
fn keep(sig: i32) {
    let _ = ENDING.compare_exchange(0, sig, Ordering::Relaxed, Ordering::Relaxed);
}

/// Keeps an ending signal iceoryx2's handler caught (its first use makes that handler).
fn keep_iceoryx2s() {
    if let Some(s) = SignalHandler::last_signal().and_then(ending_signal) {
        keep(s);
    }
}

/// Installs the handler for every signal of [`CAUGHT`] (idempotent). A signal that
/// iceoryx2's handler caught before is kept too.
pub fn install() -> Result<(), String> {
    // iceoryx2's singleton first (made on this first use); what it caught is kept.
    keep_iceoryx2s();
    for &(sig, _) in &CAUGHT {
        // SAFETY: a zeroed sigaction with an empty mask, no flags (no SA_RESTART, no
        // SA_SIGINFO) and a handler that only touches an atomic.
        let r = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = 0;
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if r != 0 {
            return Err(format!(
                "sigaction({sig}): {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    // One caught by iceoryx2's handler between its first use and ours.
    keep_iceoryx2s();
    Ok(())
}

/// The ending signal caught since the last call, if any: one relaxed load when there is
/// none.
pub fn take_ending() -> Option<i32> {
    if ENDING.load(Ordering::Relaxed) == 0 {
        return None;
    }
    match ENDING.swap(0, Ordering::Relaxed) {
        0 => None,
        s => Some(s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::wake::{futex_wait, Woke};
    use std::sync::atomic::AtomicU32;
    use std::time::{Duration, Instant};

    /// One test for the process-wide handler (the tests of a crate share the process).
    #[test]
    fn ending_signals_are_kept_until_taken_and_every_caught_signal_interrupts_a_wait() {
        install().unwrap();
        assert_eq!(take_ending(), None);
        // SAFETY: raise() delivers to this thread, the handler runs before it returns.
        unsafe { libc::raise(libc::SIGTERM) };
        // A SIGCONT after it (a stopped agent is continued, then terminated, or the
        // other way round) does not hide it.
        unsafe { libc::raise(libc::SIGCONT) };
        assert_eq!(take_ending(), Some(libc::SIGTERM));
        assert_eq!(take_ending(), None, "taken once");
        unsafe { libc::raise(libc::SIGCONT) };
        assert_eq!(take_ending(), None, "SIGCONT only interrupts");
        unsafe { libc::raise(libc::SIGINT) };
        assert_eq!(take_ending(), Some(libc::SIGINT));
        // Installing again (idempotent) keeps the handler.
        install().unwrap();
        unsafe { libc::raise(libc::SIGUSR1) };
        assert_eq!(take_ending(), Some(libc::SIGUSR1));

        // A caught signal to a thread in FUTEX_WAIT ends the wait (EINTR: a timed
        // futex wait is not restarted after a handler ran).
        for sig in [libc::SIGCONT, libc::SIGTERM] {
            let word = std::sync::Arc::new(AtomicU32::new(0));
            let w = word.clone();
            let (tx, rx) = std::sync::mpsc::channel();
            let h = std::thread::spawn(move || {
                // SAFETY: pthread_self of this thread.
                tx.send(unsafe { libc::pthread_self() }).unwrap();
                let t = Instant::now();
                (futex_wait(&w, 0, Duration::from_secs(20)), t.elapsed())
            });
            let th = rx.recv().unwrap();
            // Until the thread is in the wait (it cannot be observed; retried below).
            let t0 = Instant::now();
            loop {
                std::thread::sleep(Duration::from_millis(50));
                // SAFETY: the thread is alive until joined below.
                unsafe { libc::pthread_kill(th, sig) };
                if h.is_finished() || t0.elapsed() > Duration::from_secs(10) {
                    break;
                }
            }
            let (woke, took) = h.join().unwrap();
            assert_eq!(woke, Woke::Interrupted, "signal {sig}");
            assert!(took < Duration::from_secs(15), "signal {sig}: {took:?}");
        }
        assert_eq!(take_ending(), Some(libc::SIGTERM));
    }

    #[test]
    fn the_list_is_iceoryx2s() {
        use NonFatalFetchableSignal as S;
        let ours: Vec<i32> = CAUGHT.iter().map(|c| c.0).collect();
        for (s, end) in [
            (S::Terminate, true),
            (S::Interrupt, true),
            (S::TerminalQuit, true),
            (S::Abort, true),
            (S::UserDefined1, true),
            (S::ProfilingTimerExpired, true),
            (S::VirtualTimerExpired, true),
            (S::Continue, false),
            (S::TerminalStop, false),
            (S::BackgroundProcessReadAttempt, false),
            (S::BackgroundProcessWriteAttempt, false),
            (S::UrgentDataAvailableAtSocket, false),
        ] {
            assert!(ours.contains(&(s as i32)), "{s:?}");
            assert_eq!(ending_signal(s).is_some(), end, "{s:?}");
        }
    }
}
