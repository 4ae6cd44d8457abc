//! `skywriter-relay proxy`: a TCP proxy that delays, and stalls as a lost segment
//! would, what it forwards — a stand-in for a slower or lossy link between two
//! machines where the kernel has no `netem` qdisc (docs/multihost.md, "Benchmarks").
//!
//! Every chunk read from one side (one `read(2)`, at most 64 KiB) is written to the
//! other side `delay` later. **Loss** on a TCP link is never a missing byte: the
//! sender retransmits after its retransmission timeout, and the receiver's kernel
//! holds back everything behind the hole until the retransmission arrives. So a chunk
//! "lost" (with probability `loss`, drawn per chunk from a seeded generator) is held
//! `rto` longer, and every later chunk of that direction waits behind it (in-order
//! delivery, [`due`]). Nothing is ever dropped, reordered or duplicated.
//!
//! Each direction is two threads: a reader blocked in `read(2)` that stamps each
//! chunk's due time, and a writer blocked on the queue that sleeps until the chunk is
//! due. The accept loop blocks in `poll(2)` (a 200 ms timeout only to see the stop).

use std::io::{Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

/// What the proxy does to the link (each direction alike).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spec {
    /// Added one-way delay of every chunk.
    pub delay: Duration,
    /// Probability that a chunk is "lost": held [`Spec::rto`] longer, and everything
    /// behind it too.
    pub loss: f64,
    /// The retransmission timeout a loss costs (Linux's minimum RTO: 200 ms).
    pub rto: Duration,
    /// Seed of the loss draws (connection c, direction d use `seed + 2c + d`).
    pub seed: u64,
}

impl Spec {
    pub fn check(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.loss) {
            return Err(format!("--loss {}: a probability, 0 … 1", self.loss));
        }
        Ok(())
    }
}

/// When a chunk read at `now` is written on: `delay` later, `rto` more when it is
/// lost, and never before the chunk ahead of it (`ahead`: TCP delivers in order).
pub fn due(
    now: Instant,
    ahead: Option<Instant>,
    delay: Duration,
    lost: bool,
    rto: Duration,
) -> Instant {
    let own = now + delay + if lost { rto } else { Duration::ZERO };
    match ahead {
        Some(a) if a > own => a,
        _ => own,
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): a small seeded generator, so that a loss
/// pattern can be repeated.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// True with probability `p` (uniform in [0, 1) from the top 53 bits).
    pub fn chance(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            return false;
        }
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
    }
}

/// What crossed the proxy, both directions (a = the side that connected to the
/// proxy, b = the side the proxy connects to).
#[derive(Debug, Default)]
pub struct Stats {
    pub connections: AtomicU64,
    pub a_to_b_bytes: AtomicU64,
    pub b_to_a_bytes: AtomicU64,
    pub chunks: AtomicU64,
    pub stalls: AtomicU64,
}

impl Stats {
    pub fn line(&self) -> String {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        format!(
            "connections {} bytes a→b {} b→a {} chunks {} stalls {}",
            g(&self.connections),
            g(&self.a_to_b_bytes),
            g(&self.b_to_a_bytes),
            g(&self.chunks),
            g(&self.stalls)
        )
    }
}

/// The proxy's stop condition (checked at least every 200 ms by every thread).
pub type Stop = Arc<dyn Fn() -> bool + Send + Sync>;

/// Forwards every connection to `listener` to `connect` until `stop()`.
pub fn serve(
    listener: TcpListener,
    connect: &str,
    spec: Spec,
    stats: Arc<Stats>,
    stop: Stop,
) -> Result<(), String> {
    spec.check()?;
    let mut conn = 0u64;
    while !stop() {
        let mut pfd = libc::pollfd {
            fd: listener.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd for the duration of the call.
        let r = unsafe { libc::poll(&mut pfd, 1, 200) };
        if r <= 0 {
            continue;
        }
        let a = match listener.accept() {
            Ok((a, _)) => a,
            Err(_) => continue,
        };
        let b = match TcpStream::connect(connect) {
            Ok(b) => b,
            Err(e) => {
                eprintln!("skywriter-relay proxy: cannot connect to {connect}: {e}");
                continue;
            }
        };
        stats.connections.fetch_add(1, Ordering::Relaxed);
        let _ = a.set_nodelay(true);
        let _ = b.set_nodelay(true);
        for (d, (from, into)) in [
            (a.try_clone(), b.try_clone()),
            (b.try_clone(), a.try_clone()),
        ]
        .into_iter()
        .enumerate()
        {
            let (Ok(from), Ok(into)) = (from, into) else {
                continue;
            };
            let (stats, stop) = (stats.clone(), stop.clone());
            let rng = SplitMix64::new(spec.seed.wrapping_add(2 * conn + d as u64));
            std::thread::spawn(move || pump(from, into, spec, rng, d == 0, stats, stop));
        }
        conn += 1;
    }
    Ok(())
}

/// One direction of one connection.
fn pump(
    mut from: TcpStream,
    into: TcpStream,
    spec: Spec,
    mut rng: SplitMix64,
    a_to_b: bool,
    stats: Arc<Stats>,
    stop: Stop,
) {
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    let s2 = stop.clone();
    let writer = std::thread::spawn(move || {
        let mut into = into;
        while let Ok((at, b)) = rx.recv() {
            let now = Instant::now();
            if at > now {
                std::thread::sleep(at - now);
            }
            if s2() || into.write_all(&b).is_err() {
                break;
            }
        }
        // The reader saw the end (or the proxy stops): pass the end on.
        let _ = into.shutdown(Shutdown::Write);
    });
    let _ = from.set_read_timeout(Some(Duration::from_millis(200)));
    let mut buf = vec![0u8; 1 << 16];
    let mut ahead: Option<Instant> = None;
    while !stop() {
        match from.read(&mut buf) {
            Ok(0) => break,
            Ok(k) => {
                let lost = rng.chance(spec.loss);
                let at = due(Instant::now(), ahead, spec.delay, lost, spec.rto);
                ahead = Some(at);
                stats.chunks.fetch_add(1, Ordering::Relaxed);
                if lost {
                    stats.stalls.fetch_add(1, Ordering::Relaxed);
                }
                let c = if a_to_b {
                    &stats.a_to_b_bytes
                } else {
                    &stats.b_to_a_bytes
                };
                c.fetch_add(k as u64, Ordering::Relaxed);
                if tx.send((at, buf[..k].to_vec())).is_err() {
                    break;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) => {}
            Err(_) => break,
        }
    }
    drop(tx);
    let _ = writer.join();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chunk_is_due_after_the_delay_and_a_loss_adds_the_rto() {
        let t = Instant::now();
        let (d, rto) = (Duration::from_millis(10), Duration::from_millis(200));
        assert_eq!(due(t, None, d, false, rto), t + d);
        assert_eq!(due(t, None, d, true, rto), t + d + rto);
        assert_eq!(due(t, None, Duration::ZERO, false, rto), t);
    }

    #[test]
    fn a_chunk_never_overtakes_the_one_ahead_of_it() {
        let t = Instant::now();
        let (d, rto) = (Duration::from_millis(10), Duration::from_millis(200));
        let lost = due(t, None, d, true, rto);
        // 1 ms later, not lost: it waits for the lost one (head-of-line blocking).
        let next = due(t + Duration::from_millis(1), Some(lost), d, false, rto);
        assert_eq!(next, lost);
        // Long after the stall: its own time again.
        let late = t + Duration::from_secs(1);
        assert_eq!(due(late, Some(lost), d, false, rto), late + d);
    }

    #[test]
    fn losses_come_at_the_asked_rate_and_repeat_with_the_seed() {
        let mut r = SplitMix64::new(7);
        let n = 100_000;
        let k = (0..n).filter(|_| r.chance(0.01)).count();
        // Binomial(1e5, 0.01): mean 1000, σ ≈ 31.5; ±5σ.
        assert!((842..=1158).contains(&k), "{k}");
        let a: Vec<u64> = (0..5).map(|_| SplitMix64::new(3).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        let mut x = SplitMix64::new(3);
        let mut y = SplitMix64::new(4);
        assert_ne!(x.next_u64(), y.next_u64());
        let mut z = SplitMix64::new(1);
        assert!((0..1000).all(|_| !z.chance(0.0)));
        assert!((0..1000).all(|_| z.chance(1.0)));
    }

    #[test]
    fn a_loss_outside_0_1_is_refused() {
        let s = Spec {
            delay: Duration::ZERO,
            loss: 1.5,
            rto: Duration::from_millis(200),
            seed: 0,
        };
        assert!(s.check().is_err());
    }
}
