//! The benchmarks' delaying, stalling TCP proxy (`skywriter-relay proxy`): a
//! timestamped echo through it takes at least the added delay each way, a "lost"
//! chunk costs the retransmission timeout, and the bytes are counted both ways.

use relay::proxy::{serve, Spec, Stats};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

const RELAY: &str = env!("CARGO_BIN_EXE_skywriter-relay");

/// An echo server on loopback (one thread per connection); its address.
fn echo_server() -> String {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let a = l.local_addr().unwrap().to_string();
    std::thread::spawn(move || {
        for c in l.incoming() {
            let Ok(mut c) = c else { return };
            std::thread::spawn(move || {
                let mut b = [0u8; 4096];
                while let Ok(k) = c.read(&mut b) {
                    if k == 0 || c.write_all(&b[..k]).is_err() {
                        return;
                    }
                }
            });
        }
    });
    a
}

/// `n` pings of 16 bytes (a sequence number and the send time) through `to`, each
/// after the echo of the one before; their round trips.
fn pings(to: &str, n: u64) -> Vec<Duration> {
    let t0 = Instant::now();
    let mut c = loop {
        match TcpStream::connect(to) {
            Ok(c) => break c,
            Err(_) if t0.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(20))
            }
            Err(e) => panic!("connect {to}: {e}"),
        }
    };
    c.set_nodelay(true).unwrap();
    c.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let start = Instant::now();
    (0..n)
        .map(|i| {
            let mut m = [0u8; 16];
            let sent = start.elapsed().as_nanos() as u64;
            m[..8].copy_from_slice(&i.to_le_bytes());
            m[8..].copy_from_slice(&sent.to_le_bytes());
            c.write_all(&m).unwrap();
            let mut r = [0u8; 16];
            c.read_exact(&mut r).unwrap();
            assert_eq!(r, m, "the echo came back changed");
            let back = start.elapsed().as_nanos() as u64;
            let sent = u64::from_le_bytes(r[8..].try_into().unwrap());
            Duration::from_nanos(back - sent)
        })
        .collect()
}

/// The proxy in this process, from a free loopback port to `to`, until the flag.
fn proxy(to: String, spec: Spec) -> (String, Arc<Stats>, Arc<AtomicBool>) {
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let a = l.local_addr().unwrap().to_string();
    let stats = Arc::new(Stats::default());
    let stop = Arc::new(AtomicBool::new(false));
    let (s2, st2) = (stop.clone(), stats.clone());
    std::thread::spawn(move || {
        serve(
            l,
            &to,
            spec,
            st2,
            Arc::new(move || s2.load(Ordering::SeqCst)),
        )
        .unwrap()
    });
    (a, stats, stop)
}

fn spec(delay_ms: u64, loss: f64, rto_ms: u64) -> Spec {
    Spec {
        delay: Duration::from_millis(delay_ms),
        loss,
        rto: Duration::from_millis(rto_ms),
        seed: 1,
    }
}

#[test]
fn each_round_trip_through_the_proxy_takes_at_least_twice_the_delay() {
    let (p, stats, stop) = proxy(echo_server(), spec(15, 0.0, 200));
    let rt = pings(&p, 20);
    stop.store(true, Ordering::SeqCst);
    let min = *rt.iter().min().unwrap();
    assert!(min >= Duration::from_millis(30), "{rt:?}");
    // Both directions counted: 20 pings of 16 bytes each way, no stall.
    assert_eq!(stats.a_to_b_bytes.load(Ordering::SeqCst), 320);
    assert_eq!(stats.b_to_a_bytes.load(Ordering::SeqCst), 320);
    assert_eq!(stats.stalls.load(Ordering::SeqCst), 0);
}

#[test]
fn a_lost_chunk_costs_the_retransmission_timeout() {
    // Every chunk lost: each way the delay and the timeout.
    let (p, stats, stop) = proxy(echo_server(), spec(5, 1.0, 60));
    let rt = pings(&p, 5);
    stop.store(true, Ordering::SeqCst);
    assert!(
        rt.iter().all(|&r| r >= Duration::from_millis(130)),
        "{rt:?}"
    );
    assert_eq!(
        stats.stalls.load(Ordering::SeqCst),
        stats.chunks.load(Ordering::SeqCst)
    );
    assert!(stats.chunks.load(Ordering::SeqCst) >= 10);
    // No delay, no loss: the bare loopback round trip (well below the delays above).
    let (q, _, stop2) = proxy(echo_server(), spec(0, 0.0, 60));
    let fast = pings(&q, 20);
    stop2.store(true, Ordering::SeqCst);
    assert!(
        *fast.iter().min().unwrap() < Duration::from_millis(10),
        "{fast:?}"
    );
}

/// A child ended (SIGTERM, then SIGKILL) on drop, also when the test fails.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            // SAFETY: kill(2) on our own child.
            unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(5) {
                if let Ok(Some(_)) = self.0.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

#[test]
fn the_proxy_command_delays_and_reports_what_crossed() {
    let to = echo_server();
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let listen = format!("127.0.0.1:{port}");
    let mut g = Guard(
        Command::new(RELAY)
            .args(["proxy", "--listen", &listen, "--connect", &to])
            .args(["--delay-ms", "12"])
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let mut err = BufReader::new(g.0.stderr.take().unwrap());
    let mut first = String::new();
    err.read_line(&mut first).unwrap();
    assert!(first.contains("delay 12 ms"), "{first}");
    let rt = pings(&listen, 10);
    assert!(rt.iter().all(|&r| r >= Duration::from_millis(24)), "{rt:?}");
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(g.0.id() as libc::pid_t, libc::SIGTERM) };
    let mut rest = String::new();
    err.read_to_string(&mut rest).unwrap();
    assert!(g.0.wait().unwrap().success(), "{rest}");
    assert!(
        rest.contains("connections 1 bytes a→b 160 b→a 160"),
        "{rest}"
    );
}
