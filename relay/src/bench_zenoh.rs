//! `skywriter-relay bench-zenoh`: a bare Zenoh ping-pong on a link, the baseline of the
//! relay's round trips (docs/multihost.md, "Benchmarks"), as `skywriter bench latency`
//! has bare iceoryx2 beside the protocol.
//!
//! The echo side (`--listen ENDPOINT`) answers every ping (key `skywbench/ping`) with
//! `replies` pongs of `pong_bytes` each (key `skywbench/pong`), as a host answers one
//! estimates sample with one 128-byte command per agent. The timing side (`--connect
//! ENDPOINT`) sends `steps` pings of each payload size one after another, each after
//! the last pong of the one before, and records per ping the time to the first and to
//! the last pong (CLOCK_MONOTONIC of the timing side alone: no clocks compared across
//! machines). Sessions, publishers and QoS are the relay's own ([`crate::zconf`],
//! [`crate::daemon::publisher`]: peer mode, reliable, `Block`, `RealTime`, express).
//! Both sides wait on channels fed by Zenoh's callbacks: no polling.

use crate::daemon::publisher;
use serde_json::{json, Value};
use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use zenoh::Wait;

pub const PING: &str = "skywbench/ping";
pub const PONG: &str = "skywbench/pong";

/// What the echo side sends back per ping; set by the timing side in each ping
/// (bytes 8..12: replies, 12..16: pong bytes), so only the timing side is configured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shape {
    pub replies: u32,
    pub pong_bytes: u32,
}

/// A ping: sequence number (u64), replies (u32), pong bytes (u32), zero-filled to
/// `bytes` (at least 16).
pub fn ping(seq: u64, shape: Shape, bytes: usize) -> Vec<u8> {
    let mut b = vec![0u8; bytes.max(16)];
    b[..8].copy_from_slice(&seq.to_le_bytes());
    b[8..12].copy_from_slice(&shape.replies.to_le_bytes());
    b[12..16].copy_from_slice(&shape.pong_bytes.to_le_bytes());
    b
}

/// The sequence number and shape of a ping; None when it is too short or asks for
/// more than 4096 replies or 1 MiB pongs (the echo side's bound on what it sends).
pub fn parse_ping(b: &[u8]) -> Option<(u64, Shape)> {
    if b.len() < 16 {
        return None;
    }
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
    let seq = u64::from_le_bytes(b[..8].try_into().unwrap());
    let shape = Shape {
        replies: u32_at(8),
        pong_bytes: u32_at(12).max(8),
    };
    (shape.replies >= 1 && shape.replies <= 4096 && shape.pong_bytes <= 1 << 20)
        .then_some((seq, shape))
}

/// A pong: the ping's sequence number, zero-filled to `bytes` (at least 8).
pub fn pong(seq: u64, bytes: usize) -> Vec<u8> {
    let mut b = vec![0u8; bytes.max(8)];
    b[..8].copy_from_slice(&seq.to_le_bytes());
    b
}

/// p50, p90, p99, p99.9 and max of `v` (ns → µs), nearest rank; sorts `v`.
pub fn percentiles_us(v: &mut [u64]) -> Value {
    if v.is_empty() {
        return Value::Null;
    }
    v.sort_unstable();
    let at = |q: f64| {
        let r = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[r - 1] as f64 / 1000.0
    };
    json!({"p50": at(0.5), "p90": at(0.9), "p99": at(0.99), "p999": at(0.999),
           "max": at(1.0), "count": v.len()})
}

/// The echo side, until SIGTERM/SIGINT.
pub fn echo(listen: &str, zenoh_config: Option<&Path>) -> Result<(), String> {
    crate::procs::catch_termination();
    let sess = crate::zconf::listen(listen, zenoh_config)?;
    let out = publisher(&sess, PONG.to_string())?;
    let (tx, rx) = mpsc::channel::<Vec<u8>>();
    let _sub = sess
        .declare_subscriber(PING)
        .callback(move |s| {
            let _ = tx.send(s.payload().to_bytes().into_owned());
        })
        .wait()
        .map_err(|e| format!("subscribing {PING}: {e}"))?;
    eprintln!("skywriter-relay bench-zenoh: echoing on {listen}");
    let mut bad = 0u64;
    while !crate::procs::stopping() {
        let b = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(b) => b,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(_) => break,
        };
        let Some((seq, shape)) = parse_ping(&b) else {
            bad += 1;
            continue;
        };
        for _ in 0..shape.replies {
            out.put(pong(seq, shape.pong_bytes as usize))
                .wait()
                .map_err(|e| format!("pong: {e}"))?;
        }
    }
    if bad > 0 {
        eprintln!("skywriter-relay bench-zenoh: {bad} malformed pings dropped");
    }
    let _ = sess.close().wait();
    Ok(())
}

/// The timing side's settings.
#[derive(Clone, Debug)]
pub struct Timing {
    pub payloads: Vec<usize>,
    pub steps: usize,
    pub warmup: usize,
    pub shape: Shape,
}

/// Runs the ping-pong for every payload; one JSON object per payload.
pub fn time(connect: &str, zenoh_config: Option<&Path>, t: &Timing) -> Result<Value, String> {
    let sess = crate::zconf::connect(connect, zenoh_config)?;
    let out = publisher(&sess, PING.to_string())?;
    let (tx, rx) = mpsc::channel::<(Instant, u64)>();
    let _sub = sess
        .declare_subscriber(PONG)
        .callback(move |s| {
            let t = Instant::now();
            let b = s.payload().to_bytes();
            if b.len() >= 8 {
                let _ = tx.send((t, u64::from_le_bytes(b[..8].try_into().unwrap())));
            }
        })
        .wait()
        .map_err(|e| format!("subscribing {PONG}: {e}"))?;
    // The echo side's subscriber must be known before the first ping counts: ping
    // until it answers.
    let mut seq = 0u64;
    let t0 = Instant::now();
    loop {
        seq += 1;
        out.put(ping(
            seq,
            Shape {
                replies: 1,
                pong_bytes: 8,
            },
            16,
        ))
        .wait()
        .map_err(|e| format!("ping: {e}"))?;
        match rx.recv_timeout(Duration::from_millis(200)) {
            Ok((_, s)) if s == seq => break,
            _ if t0.elapsed() > Duration::from_secs(30) => {
                return Err(format!("no echo side answered on {connect} within 30 s"))
            }
            _ => {}
        }
    }
    while rx.recv_timeout(Duration::from_millis(100)).is_ok() {}
    let mut series = Vec::new();
    for &bytes in &t.payloads {
        let (mut first, mut last) = (Vec::new(), Vec::new());
        for i in 0..t.warmup + t.steps {
            seq += 1;
            let b = ping(seq, t.shape, bytes);
            let sent = Instant::now();
            out.put(b).wait().map_err(|e| format!("ping: {e}"))?;
            let mut got = 0u32;
            let mut t_first = sent;
            while got < t.shape.replies {
                let (at, s) = rx
                    .recv_timeout(Duration::from_secs(10))
                    .map_err(|_| format!("ping {seq} ({bytes} B): no pong {got} within 10 s"))?;
                if s != seq {
                    continue; // a late pong of an earlier ping: cannot happen in order
                }
                if got == 0 {
                    t_first = at;
                }
                got += 1;
                if got == t.shape.replies && i >= t.warmup {
                    first.push((t_first - sent).as_nanos() as u64);
                    last.push((at - sent).as_nanos() as u64);
                }
            }
        }
        let (f, l) = (percentiles_us(&mut first), percentiles_us(&mut last));
        println!(
            "zenoh ping {bytes} B, {} × {} B back: first pong µs {f}, last pong µs {l}",
            t.shape.replies, t.shape.pong_bytes
        );
        series.push(json!({"ping_bytes": bytes, "replies": t.shape.replies,
            "pong_bytes": t.shape.pong_bytes, "first_us": f, "last_us": l}));
    }
    let _ = sess.close().wait();
    Ok(json!({"connect": connect, "steps": t.steps, "warmup": t.warmup, "series": series}))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pings_and_pongs_carry_their_sequence_and_shape() {
        let s = Shape {
            replies: 29,
            pong_bytes: 128,
        };
        let p = ping(77, s, 1652);
        assert_eq!(p.len(), 1652);
        assert_eq!(parse_ping(&p), Some((77, s)));
        assert_eq!(ping(1, s, 3).len(), 16);
        assert_eq!(parse_ping(&p[..15]), None);
        let mut huge = p.clone();
        huge[8..12].copy_from_slice(&5000u32.to_le_bytes());
        assert_eq!(parse_ping(&huge), None);
        let q = pong(77, 128);
        assert_eq!((q.len(), &q[..8]), (128, &77u64.to_le_bytes()[..]));
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let mut v: Vec<u64> = (1..=1000).rev().map(|x| x * 1000).collect();
        let p = percentiles_us(&mut v);
        assert_eq!(p["p50"], 500.0);
        assert_eq!(p["p99"], 990.0);
        assert_eq!(p["p999"], 999.0);
        assert_eq!(p["max"], 1000.0);
        assert_eq!(p["count"], 1000);
        assert_eq!(percentiles_us(&mut []), Value::Null);
    }
}
