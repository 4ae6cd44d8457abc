//! The run's wake-up path: one small shared-memory segment with two futex words that
//! every process of a run maps (`/dev/shm/<run id>_wake`, 4 KiB, mode 0600).
//!
//! iceoryx2's default event (`iceoryx2_cal::event::recommended::Ipc`) sends one Unix
//! datagram per listener and notification, so a step cost N `sendto` calls to wake the
//! N agents and N more to wake the world (once per command, 15–25 µs each on the 2-core
//! VM, docs/latency.md). Here the world wakes every agent with one `FUTEX_WAKE` and is
//! woken itself once, by the command that completes the step:
//!
//! * **`step`** (agents wait on it): the world sends the step's estimates sample, then
//!   [`Wake::publish_step`] increments the word and wakes all its waiters with one
//!   `FUTEX_WAKE(INT_MAX)`. An agent reads the word ([`Wake::step_seq`]) *before* it
//!   drains its subscriber and waits with that value ([`Wake::wait_step`]): a sample
//!   sent after the read changes the word, so the kernel returns at once instead of
//!   sleeping (no lost wake-up).
//! * **`arrivals`** (the world waits on it): every command sender increments it after
//!   its `send()` ([`Wake::command_sent`]) and calls `FUTEX_WAKE(1)` only when the new
//!   count reaches **`target`**, which the world sets to "arrivals seen before my last
//!   drain + commands still missing" ([`Wake::expect`]) before it waits
//!   ([`Wake::wait_arrivals`]). So the world sleeps through the step and is woken once,
//!   by the last agent. Extra increments (a late answer, a rejected command, a rogue)
//!   only wake it early; it then drains, finds what is still missing, sets the target
//!   again and sleeps on — a spurious wake-up costs a drain, never a command.
//!
//! The words only say "look now"; what is looked at (the samples) still comes over
//! iceoryx2 and is pinned and checked as before (docs/ipc.md, "Who may write"). A
//! process that writes this file directly can make processes wake early or sleep until
//! their timeouts (the world's deadline, the agents' idle check), as one that writes
//! iceoryx2's own shared memory can do worse: the file belongs to the run's user, and
//! the same user is the boundary.
//!
//! Signals interrupt the waits (iceoryx2's handler is installed without `SA_RESTART`):
//! `FUTEX_WAIT` then returns `EINTR` ([`Woke::Interrupted`]) and the caller checks for
//! a termination request, exactly as it did after `ListenerWaitError::InterruptSignal`;
//! SIGSTOP/SIGCONT only interrupt the wait.
//!
//! A relay that stands in for remote agents (or for the world on a remote host) calls
//! the same three functions: [`Wake::command_sent`] after each command it publishes,
//! [`Wake::publish_step`] after each estimates sample it republishes, and
//! [`Wake::step_seq`] + [`Wake::wait_step`] to sleep until the world's next sample.
//! The file is removed with the run's other files (its name starts with the run's file
//! prefix, [`crate::files`]).

use crate::ipc::RunId;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// Size of the segment, bytes.
pub const SIZE: usize = 4096;
/// The file's name after the run's file prefix.
pub const NAME: &str = "wake";
// One cache line per word: the agents' `step` is read by everyone, `arrivals` written
// by everyone.
const STEP: usize = 0;
const ARRIVALS: usize = 64;
const TARGET: usize = 128;

/// What a wait ended with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Woke {
    /// Woken, or the word had already changed: look now.
    Woken,
    /// The timeout passed.
    TimedOut,
    /// A signal interrupted the wait.
    Interrupted,
}

/// The run's wake-up segment, mapped.
pub struct Wake {
    base: *mut u8,
}

// SAFETY: the segment is only accessed through atomics; the mapping lives as long as
// the value.
unsafe impl Send for Wake {}
unsafe impl Sync for Wake {}

/// `a` has reached `b` on the wrapping u32 counter (within 2³¹).
pub fn reached(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) >= 0
}

fn errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

impl Wake {
    /// The segment's path for run `run`: `/dev/shm/<run id>_wake`.
    pub fn path(run: &RunId) -> PathBuf {
        PathBuf::from(crate::files::SHM_ROOT).join(format!("{}{NAME}", run.file_prefix()))
    }

    /// Maps the segment of run `run`, creating it (zero-filled) when it is not there
    /// yet: the world, its agents and a relay may start in any order.
    pub fn open(run: &RunId) -> Result<Wake, String> {
        let name = format!("/{}{NAME}", run.file_prefix());
        let what = || format!("wake-up segment {}", Wake::path(run).display());
        let cname = std::ffi::CString::new(name).map_err(|e| format!("{}: {e}", what()))?;
        // SAFETY: plain POSIX calls on a valid C string; every result is checked.
        unsafe {
            let fd = libc::shm_open(
                cname.as_ptr(),
                libc::O_RDWR | libc::O_CREAT | libc::O_NOFOLLOW | libc::O_CLOEXEC,
                0o600,
            );
            if fd < 0 {
                return Err(format!(
                    "{}: shm_open: {}",
                    what(),
                    std::io::Error::last_os_error()
                ));
            }
            let fail = |call: &str| {
                let e = std::io::Error::last_os_error();
                libc::close(fd);
                Err(format!("{}: {call}: {e}", what()))
            };
            let mut st: libc::stat = std::mem::zeroed();
            if libc::fstat(fd, &mut st) != 0 {
                return fail("fstat");
            }
            if st.st_uid != libc::geteuid() {
                libc::close(fd);
                return Err(format!(
                    "{}: owned by uid {}, not by this user",
                    what(),
                    st.st_uid
                ));
            }
            // Only ever grown: a second opener with the same size changes nothing.
            if (st.st_size as usize) < SIZE && libc::ftruncate(fd, SIZE as libc::off_t) != 0 {
                return fail("ftruncate");
            }
            let p = libc::mmap(
                std::ptr::null_mut(),
                SIZE,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                fd,
                0,
            );
            if p == libc::MAP_FAILED {
                return fail("mmap");
            }
            libc::close(fd);
            Ok(Wake { base: p as *mut u8 })
        }
    }

    fn word(&self, off: usize) -> &AtomicU32 {
        // SAFETY: `off` + 4 ≤ SIZE, 4-aligned in a page-aligned mapping that lives as
        // long as `self`; shared memory is only touched through atomics.
        unsafe { &*(self.base.add(off) as *const AtomicU32) }
    }

    /// The agents' word now (read before draining, then passed to [`Wake::wait_step`]).
    pub fn step_seq(&self) -> u32 {
        self.word(STEP).load(Ordering::SeqCst)
    }

    /// After sending a sample the agents wait for: bump `step` and wake every waiter
    /// with one system call. Returns how many were woken.
    pub fn publish_step(&self) -> usize {
        self.word(STEP).fetch_add(1, Ordering::SeqCst);
        futex_wake(self.word(STEP), i32::MAX)
    }

    /// Sleeps while `step` is still `seen`, for at most `timeout`.
    pub fn wait_step(&self, seen: u32, timeout: Duration) -> Woke {
        futex_wait(self.word(STEP), seen, timeout)
    }

    /// The world's word now (read before draining the commands, then passed to
    /// [`Wake::expect`] and [`Wake::wait_arrivals`]).
    pub fn arrivals(&self) -> u32 {
        self.word(ARRIVALS).load(Ordering::SeqCst)
    }

    /// The world expects `missing` more commands after the `seen` arrivals it has
    /// drained: the sender whose increment reaches `seen + missing` wakes it.
    pub fn expect(&self, seen: u32, missing: u32) {
        self.word(TARGET)
            .store(seen.wrapping_add(missing.max(1)), Ordering::SeqCst);
    }

    /// After sending a command (an agent, or a relay for a remote agent): count it and,
    /// when it completes what the world waits for, wake the world. Returns whether it
    /// woke (called `FUTEX_WAKE`).
    pub fn command_sent(&self) -> bool {
        let v = self
            .word(ARRIVALS)
            .fetch_add(1, Ordering::SeqCst)
            .wrapping_add(1);
        if reached(v, self.word(TARGET).load(Ordering::SeqCst)) {
            futex_wake(self.word(ARRIVALS), 1);
            true
        } else {
            false
        }
    }

    /// Sleeps while `arrivals` is still `seen`, for at most `timeout`.
    pub fn wait_arrivals(&self, seen: u32, timeout: Duration) -> Woke {
        futex_wait(self.word(ARRIVALS), seen, timeout)
    }
}

impl Drop for Wake {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `open`, unmapped once.
        unsafe {
            libc::munmap(self.base as *mut libc::c_void, SIZE);
        }
    }
}

/// `FUTEX_WAIT` (shared, not private: the word is in a shared mapping) on `w` while it
/// holds `seen`, for at most `timeout`.
pub fn futex_wait(w: &AtomicU32, seen: u32, timeout: Duration) -> Woke {
    let ts = libc::timespec {
        tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: `w` is a valid, aligned u32 for the duration of the call.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            w.as_ptr(),
            libc::FUTEX_WAIT,
            seen,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            0u32,
        )
    };
    if r == 0 {
        return Woke::Woken;
    }
    match errno() {
        libc::ETIMEDOUT => Woke::TimedOut,
        libc::EINTR => Woke::Interrupted,
        // EAGAIN: the word was no longer `seen`.
        _ => Woke::Woken,
    }
}

/// `FUTEX_WAKE` of at most `n` waiters on `w`; how many were woken.
pub fn futex_wake(w: &AtomicU32, n: i32) -> usize {
    // SAFETY: `w` is a valid, aligned u32 for the duration of the call.
    let r = unsafe {
        libc::syscall(
            libc::SYS_futex,
            w.as_ptr(),
            libc::FUTEX_WAKE,
            n,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0u32,
        )
    };
    r.max(0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::time::Instant;

    fn run(tag: &str) -> RunId {
        RunId::new(&format!("skyw-wake{tag}-{}", std::process::id())).unwrap()
    }

    #[test]
    fn wrapping_counter() {
        assert!(reached(5, 5) && reached(6, 5) && !reached(4, 5));
        assert!(reached(1, u32::MAX) && !reached(u32::MAX, 1));
    }

    #[test]
    fn step_wakes_every_waiter_once_and_none_is_lost() {
        let r = run("a");
        let w = Arc::new(Wake::open(&r).unwrap());
        assert!(Wake::path(&r).exists());
        // A wait on a stale value returns at once; one on the current value times out.
        let s = w.step_seq();
        assert_eq!(
            w.wait_step(s.wrapping_sub(1), Duration::from_secs(5)),
            Woke::Woken
        );
        let t = Instant::now();
        assert_eq!(w.wait_step(s, Duration::from_millis(30)), Woke::TimedOut);
        assert!(t.elapsed() >= Duration::from_millis(25));
        // Four waiters, 200 steps: each sees every step (no lost wake-up), by blocking.
        let steps = 200u32;
        let hs: Vec<_> = (0..4)
            .map(|_| {
                let w = w.clone();
                std::thread::spawn(move || {
                    let mut seen = s;
                    let mut got = 0;
                    while got < steps {
                        let now = w.step_seq();
                        if now != seen {
                            got += now.wrapping_sub(seen);
                            seen = now;
                            w.command_sent();
                            continue;
                        }
                        assert_ne!(w.wait_step(seen, Duration::from_secs(5)), Woke::TimedOut);
                    }
                })
            })
            .collect();
        // The world side: one publish per step, then wait for the four arrivals.
        for _ in 0..steps {
            let a = w.arrivals();
            w.expect(a, 4);
            w.publish_step();
            loop {
                let now = w.arrivals();
                if reached(now, a.wrapping_add(4)) {
                    break;
                }
                // The last of the four wakes us: never the 5 s timeout.
                assert_ne!(w.wait_arrivals(now, Duration::from_secs(5)), Woke::TimedOut);
            }
        }
        for h in hs {
            h.join().unwrap();
        }
        drop(w);
        std::fs::remove_file(Wake::path(&r)).unwrap();
    }

    #[test]
    fn only_the_completing_command_wakes_the_world() {
        let r = run("b");
        let w = Wake::open(&r).unwrap();
        let w2 = Wake::open(&r).unwrap(); // A second mapping of the same file.
        let a = w.arrivals();
        w.expect(a, 3);
        assert!(!w2.command_sent());
        assert!(!w2.command_sent());
        assert!(w2.command_sent());
        assert_eq!(w.arrivals(), a.wrapping_add(3));
        drop((w, w2));
        std::fs::remove_file(Wake::path(&r)).unwrap();
    }
}
