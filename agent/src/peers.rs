//! What an agent knows of its peers (docs/links.md): the last state heard from each,
//! with the time it was measured. Each step the states heard are stored, a stale one is
//! carried to the present by the Hill–Clohessy–Wiltshire transition matrix (thesis
//! eq. 2–3; [`model::hcw::stm`]) at the agent's own orbital rate, and a peer not heard
//! for longer than `control.peer_timeout_s` is forgotten. The controller's laws then
//! average (eq. 12) and form the centroid over exactly these peers.
//!
//! With everyone heard every step (the thesis's perfect links) every state is fresh
//! (age 0), nothing is propagated, and the peers come out in the order and with the
//! bits they came in, so the controller computes exactly what it did before the
//! channel existed.

use model::frames::{orbital_rate, Relative};
use model::hcw;
use msgs::{Estimate, Peer};
use nalgebra::{Matrix6, Vector6};

/// One peer's newest state: relative to this agent in its orbital frame, measured at
/// simulated time `t_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Heard {
    pub sat: usize,
    pub rel: Relative,
    pub t_s: f64,
}

/// The peers an agent has heard.
#[derive(Clone, Debug, Default)]
pub struct PeerMemory {
    /// Ascending by satellite.
    heard: Vec<Heard>,
    /// Swarm size (satellites ≥ n are ignored).
    n: usize,
    /// Forget a peer whose newest state is older than this, s (0: never).
    timeout_s: f64,
}

impl PeerMemory {
    pub fn new(n: usize, timeout_s: f64) -> Self {
        Self {
            heard: Vec::new(),
            n,
            timeout_s,
        }
    }

    /// The peers held, ascending by satellite.
    pub fn heard(&self) -> &[Heard] {
        &self.heard
    }

    /// Stores the peers of `est` (`own` is this agent), each measured `age_s` before
    /// `est.t`; a newer state replaces an older one, never the reverse.
    pub fn hear(&mut self, est: &Estimate, own: usize, age_s: f64) {
        let t_s = est.t - age_s;
        let n = self.n;
        let incoming = || est.peers.iter().filter(move |p| p.sat != own && p.sat < n);
        let heard = |p: &Peer| Heard {
            sat: p.sat,
            rel: p.rel,
            t_s,
        };
        let newer = |held: &Heard| held.t_s <= t_s;
        // The common case: the same peers as held, in the same (ascending) order — one
        // pass. (A peer held is never `own` nor ≥ n, so a row that matches it passes the
        // filter.) Should the row differ part-way, the entries already stored are stored
        // again by the general path below, with the same result.
        if est.peers.len() == self.heard.len() {
            let mut same = 0;
            for (p, h) in est.peers.iter().zip(self.heard.iter_mut()) {
                if p.sat != h.sat {
                    break;
                }
                if newer(h) {
                    *h = heard(p);
                }
                same += 1;
            }
            if same == self.heard.len() {
                return;
            }
        }
        let ascending = incoming()
            .zip(incoming().skip(1))
            .all(|(a, b)| a.sat < b.sat);
        if !ascending {
            // Any order (even repeats): one at a time.
            for p in incoming() {
                match self.heard.binary_search_by_key(&p.sat, |e| e.sat) {
                    Ok(x) if newer(&self.heard[x]) => self.heard[x] = heard(p),
                    Ok(_) => {}
                    Err(x) => self.heard.insert(x, heard(p)),
                }
            }
            return;
        }
        // Ascending: one linear merge.
        let mut merged = Vec::with_capacity(self.heard.len() + est.peers.len());
        let (mut a, mut b) = (self.heard.iter().peekable(), incoming().peekable());
        loop {
            match (a.peek(), b.peek()) {
                (Some(h), Some(p)) if h.sat == p.sat => {
                    merged.push(if newer(h) { heard(p) } else { **h });
                    a.next();
                    b.next();
                }
                (Some(h), Some(p)) if h.sat < p.sat => {
                    merged.push(**h);
                    a.next();
                }
                (_, Some(p)) => {
                    merged.push(heard(p));
                    b.next();
                }
                (Some(h), None) => {
                    merged.push(**h);
                    a.next();
                }
                (None, None) => break,
            }
        }
        self.heard = merged;
    }

    /// Forgets the peers older than the timeout at `t_s`.
    pub fn expire(&mut self, t_s: f64) {
        if self.timeout_s > 0.0 {
            let limit = self.timeout_s;
            self.heard.retain(|h| t_s - h.t_s <= limit);
        }
    }

    /// Whether [`PeerMemory::estimate`] of `est` is `est` itself: the peers held are
    /// exactly those of `est`, in its order, each heard at `est.t` (so from `est`: a
    /// state of the same time replaces the one held).
    pub fn is_exactly(&self, est: &Estimate) -> bool {
        self.heard.len() == est.peers.len()
            && self
                .heard
                .iter()
                .zip(&est.peers)
                .all(|(h, p)| h.sat == p.sat && h.t_s == est.t)
    }

    /// `est` with its peers replaced by every peer held, each carried to `est.t`:
    /// x(t) = Φ(ω, t − t_heard) x(t_heard), ω the orbital rate of `est.own`.
    pub fn estimate(&self, est: &Estimate) -> Estimate {
        let omega = orbital_rate(&est.own);
        let mut cache: Vec<(f64, Matrix6<f64>)> = Vec::new();
        let peers = self
            .heard
            .iter()
            .map(|h| {
                let age = est.t - h.t_s;
                if age == 0.0 {
                    return Peer {
                        sat: h.sat,
                        rel: h.rel,
                    };
                }
                let phi = match cache.iter().find(|c| c.0 == age) {
                    Some(c) => c.1,
                    None => {
                        let m = hcw::stm(omega, age);
                        cache.push((age, m));
                        m
                    }
                };
                let x: Vector6<f64> = phi * h.rel.to_vec6();
                Peer {
                    sat: h.sat,
                    rel: Relative::from_vec6(&x),
                }
            })
            .collect();
        Estimate {
            step: est.step,
            t: est.t,
            sat: est.sat,
            own: est.own,
            peers,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::frames::Cartesian;
    use model::V3;

    fn est(t: f64, peers: &[(usize, f64)]) -> Estimate {
        // A circular orbit of radius 6 750 km in the x–y plane (ω from μ = 3.986e14).
        let r: f64 = 6.75e6;
        let v = (3.986e14 / r).sqrt();
        Estimate {
            step: (t / 60.0) as u64,
            t,
            sat: 0,
            own: Cartesian::new(V3::new(r, 0.0, 0.0), V3::new(0.0, v, 0.0)),
            peers: peers
                .iter()
                .map(|&(sat, x)| Peer {
                    sat,
                    rel: Relative {
                        p: V3::new(x, 100.0, -50.0),
                        v: V3::new(0.1, -0.2, 0.05),
                    },
                })
                .collect(),
        }
    }

    #[test]
    fn fresh_states_come_out_bit_for_bit_in_order() {
        let mut m = PeerMemory::new(5, 300.0);
        let e = est(600.0, &[(3, 700.0), (1, -1400.0), (0, 9.0), (7, 1.0)]);
        m.hear(&e, 0, 0.0);
        let out = m.estimate(&e);
        // Own satellite and satellites beyond the swarm are ignored; ascending order.
        assert_eq!(out.peers.len(), 2);
        assert_eq!(out.peers[0], e.peers[1]);
        assert_eq!(out.peers[1], e.peers[0]);
    }

    #[test]
    fn a_stale_state_is_carried_by_the_hcw_closed_form() {
        let mut m = PeerMemory::new(3, 300.0);
        let e0 = est(600.0, &[(1, 700.0)]);
        // Heard with an age of 120 s: measured at t = 480 s.
        m.hear(&e0, 0, 120.0);
        let now = est(660.0, &[]);
        let out = m.estimate(&now);
        let omega = orbital_rate(&now.own);
        // Reference: the closed-form solution (eq. 2 with constants of eq. 3) over 180 s.
        let x = hcw::propagate(&e0.peers[0].rel.to_vec6(), omega, 180.0);
        let got = out.peers[0].rel.to_vec6();
        assert!((got - x).norm() < 1e-9 * x.norm(), "{got} vs {x}");
        assert!((got - e0.peers[0].rel.to_vec6()).norm() > 1.0, "moved");
    }

    #[test]
    fn silent_peers_are_forgotten_after_the_timeout_and_newer_states_win() {
        let mut m = PeerMemory::new(4, 300.0);
        m.hear(&est(0.0, &[(1, 1.0), (2, 2.0)]), 0, 0.0);
        m.hear(&est(240.0, &[(2, 3.0)]), 0, 0.0);
        m.expire(300.0);
        assert_eq!(m.heard().len(), 2, "300 s old is still within the timeout");
        m.expire(360.0);
        assert_eq!(m.heard().iter().map(|h| h.sat).collect::<Vec<_>>(), vec![2]);
        // An older state arriving late never replaces a newer one.
        m.hear(&est(400.0, &[(2, 5.0)]), 0, 300.0);
        assert_eq!(m.heard()[0].t_s, 240.0);
        assert_eq!(m.heard()[0].rel.p.x, 3.0);
        let mut never = PeerMemory::new(4, 0.0);
        never.hear(&est(0.0, &[(1, 1.0)]), 0, 0.0);
        never.expire(1e9);
        assert_eq!(never.heard().len(), 1, "timeout 0: never forgotten");
    }

    /// Hearing equals storing each peer by binary search (the definition: each peer
    /// once, ascending, its newest state), for rows of the same peers (the fast path),
    /// ascending rows (the merge) and rows in any order with repeats, old and new.
    #[test]
    fn hearing_keeps_each_peers_newest_state_whatever_the_row() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut exact = 0;
        for case in 0..300 {
            let (own, n) = (rng.random_range(0..12), 12);
            let mut m = PeerMemory::new(n, 0.0);
            let mut reference: Vec<Heard> = Vec::new();
            let same: Vec<bool> = (0..14).map(|_| rng.random::<f64>() < 0.7).collect();
            for round in 0..6 {
                let mut sats: Vec<usize> = (0..14)
                    .filter(|s| match case % 3 {
                        0 => same[*s],
                        _ => rng.random::<f64>() < 0.6,
                    })
                    .collect();
                if case % 3 == 2 && !sats.is_empty() {
                    let m = sats.len();
                    for x in 0..m {
                        sats.swap(x, rng.random_range(0..m));
                    }
                    sats.push(sats[0]);
                }
                let t = 60.0 * round as f64;
                let age = if rng.random::<f64>() < 0.3 { 90.0 } else { 0.0 };
                let e = est(
                    t,
                    &sats
                        .iter()
                        .map(|s| (*s, rng.random::<f64>()))
                        .collect::<Vec<_>>(),
                );
                m.hear(&e, own, age);
                for p in e.peers.iter().filter(|p| p.sat != own && p.sat < n) {
                    let h = Heard {
                        sat: p.sat,
                        rel: p.rel,
                        t_s: t - age,
                    };
                    match reference.binary_search_by_key(&p.sat, |x| x.sat) {
                        Ok(x) if reference[x].t_s <= h.t_s => reference[x] = h,
                        Ok(_) => {}
                        Err(x) => reference.insert(x, h),
                    }
                }
                assert_eq!(m.heard(), &reference[..], "case {case}, round {round}");
                // The controller's shortcut: `est` itself only when that is the estimate.
                if m.is_exactly(&e) {
                    assert_eq!(m.estimate(&e), e, "case {case}, round {round}");
                    exact += 1;
                }
            }
        }
        assert!(exact >= 10, "the shortcut was taken {exact} times");
    }
}
