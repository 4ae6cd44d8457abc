//! Pinning the world process's threads, one processor each (the processes mode).
//!
//! The world's physics runs on a pool of `--threads` threads, its main thread among
//! them (`server::world_pool`). Left to the scheduler, on two processors shared with
//! the N agents, the pool's worker is woken for each parallel part while both
//! processors run agents, lands beside the main thread, and the parallel part then
//! runs on one processor while the other idles (a scheduler trace of the 40 h «ИПМ»
//! run: one processor idle 14 % of the loop where the two threads shared one, 6.5 %
//! where they did not; docs/latency.md, "The run's files in memory, the world's
//! threads apart"). So the world pins thread i to the i-th allowed processor from
//! the one it starts on: the parallel parts always run on distinct processors, and
//! the agents (never pinned) fill whatever is left. Nothing is pinned when the
//! process may run on fewer processors than it has threads, for one thread, or when
//! [`NO_PIN_VAR`] is set. The results never depend on it (the physics does not
//! depend on the threads).

/// Set (to anything) in the environment of `skywriter run`, the world's threads are
/// left to the scheduler.
pub const NO_PIN_VAR: &str = "SKYWRITER_NO_PIN";

/// The processor for each of `threads` threads: the allowed processors in order from
/// the current one (wrapping), one each; empty (pin nothing) when fewer than
/// `threads` are allowed or `threads` < 2. An unknown current processor starts at the
/// first allowed one.
pub fn plan(allowed: &[usize], current: Option<usize>, threads: usize) -> Vec<usize> {
    if threads < 2 || allowed.len() < threads {
        return Vec::new();
    }
    let at = current
        .and_then(|c| allowed.iter().position(|a| *a == c))
        .unwrap_or(0);
    (0..threads)
        .map(|i| allowed[(at + i) % allowed.len()])
        .collect()
}

/// The processors this thread may run on (`sched_getaffinity`), ascending; empty when
/// it cannot be read.
pub fn allowed() -> Vec<usize> {
    // SAFETY: a zeroed cpu_set_t is valid; the kernel writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|c| libc::CPU_ISSET(*c, &set))
            .collect()
    }
}

/// The processor this thread runs on now (`sched_getcpu`).
pub fn current() -> Option<usize> {
    // SAFETY: no arguments; −1 on failure.
    let c = unsafe { libc::sched_getcpu() };
    usize::try_from(c).ok()
}

/// [`plan`] for this process, or why nothing is pinned ([`NO_PIN_VAR`] set, or too
/// few processors allowed).
pub fn plan_here(threads: usize) -> Result<Vec<usize>, String> {
    if std::env::var_os(NO_PIN_VAR).is_some() {
        return Err(format!("{NO_PIN_VAR} is set"));
    }
    let cpus = plan(&allowed(), current(), threads);
    if cpus.is_empty() {
        return Err("fewer processors allowed than threads".into());
    }
    Ok(cpus)
}

/// Pins the calling thread to processor `cpu` (`sched_setaffinity`).
pub fn pin_current_thread(cpu: usize) -> Result<(), String> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!("processor {cpu}: beyond CPU_SETSIZE"));
    }
    // SAFETY: a zeroed cpu_set_t with one bit set; pid 0 is the calling thread.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if r == 0 {
        Ok(())
    } else {
        Err(format!(
            "pinning a thread to processor {cpu}: {}",
            std::io::Error::last_os_error()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_thread_gets_its_own_processor_from_the_current_one_on() {
        assert_eq!(plan(&[0, 1], Some(1), 2), vec![1, 0]);
        assert_eq!(plan(&[0, 1], Some(0), 2), vec![0, 1]);
        assert_eq!(plan(&[2, 5, 7, 9], Some(7), 3), vec![7, 9, 2]);
        // Not an allowed one (or unknown): from the first.
        assert_eq!(plan(&[2, 5, 7], Some(3), 2), vec![2, 5]);
        assert_eq!(plan(&[2, 5, 7], None, 3), vec![2, 5, 7]);
    }

    #[test]
    fn nothing_is_pinned_for_one_thread_or_too_few_processors() {
        assert!(plan(&[0, 1, 2, 3], Some(0), 1).is_empty());
        assert!(plan(&[0, 1], Some(0), 3).is_empty());
        assert!(plan(&[], None, 2).is_empty());
    }

    #[test]
    fn a_thread_pinned_here_runs_on_that_processor_alone() {
        let all = allowed();
        let Some(&cpu) = all.last() else { return };
        std::thread::spawn(move || {
            pin_current_thread(cpu).unwrap();
            assert_eq!(allowed(), vec![cpu]);
            assert_eq!(current(), Some(cpu));
        })
        .join()
        .unwrap();
        assert!(pin_current_thread(libc::CPU_SETSIZE as usize).is_err());
    }
}
