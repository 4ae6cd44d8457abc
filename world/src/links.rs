//! The link model (`[links]`, docs/links.md) as pure functions: who can hear whom at a
//! control step, given the true positions, the senders' liveness, the reach, the
//! neighbour cap, the broadcast period, the seeded packet loss and the link faults.
//! No state and no I/O: every answer depends only on its arguments (never on the
//! thread or the order it is computed in), so the world computes each receiver
//! independently and gets the same rows on any number of threads and in both modes.
//!
//! The stateful part — packets in flight (latency), what each satellite has heard, the
//! per-step metrics — is [`crate::channel`].

use model::V3;
use msgs::links::{LinkWindow, Links};

/// The senders receiver `i` tracks at this step, ascending: the separated, alive
/// satellites j ≠ i whose true distance |r_j − r_i| ≤ `reach_m` and whose link to i no
/// active window blocks; with `max_neighbors = k > 0` only the k nearest of them (equal
/// distances: the lower index first).
///
/// `pos[j]` is the true ECI position of a separated satellite (None before
/// separation); `alive[j]` whether its agent is commanding.
pub fn tracked(
    i: usize,
    pos: &[Option<V3>],
    alive: &[bool],
    cfg: &Links,
    blocked: impl Fn(usize, usize) -> bool,
) -> Vec<usize> {
    let Some(ri) = pos.get(i).copied().flatten() else {
        return Vec::new();
    };
    let reach = cfg.reach_m();
    let k = cfg.max_neighbors as usize;
    let heard = |j: usize| j != i && alive.get(j).copied().unwrap_or(false) && !blocked(i, j);
    if !reach.is_finite() && k == 0 {
        // Everyone in reach and no cap: no distance is needed.
        let mut all = Vec::with_capacity(pos.len());
        for (j, p) in pos.iter().enumerate() {
            if p.is_some() && heard(j) {
                all.push(j);
            }
        }
        return all;
    }
    let mut near: Vec<(usize, f64)> = Vec::with_capacity(pos.len());
    for (j, p) in pos.iter().enumerate() {
        let Some(p) = p else { continue };
        let d = (p - ri).norm();
        if d <= reach && heard(j) {
            near.push((j, d));
        }
    }
    if k > 0 && near.len() > k {
        // The k nearest, ties by index (a total order: the choice is unique), found in
        // linear time; then ascending by index again.
        near.select_nth_unstable_by(k - 1, |a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        near.truncate(k);
        near.sort_unstable_by_key(|(j, _)| *j);
    }
    near.into_iter().map(|(j, _)| j).collect()
}

/// Whether satellite `j` broadcasts its state at `step`: every `period` steps, at the
/// steps k ≡ j (mod period), so that the broadcasts of a swarm are spread evenly.
pub fn broadcasts(j: usize, step: u64, period: u32) -> bool {
    // Every step: no division (this is asked once per link and step).
    if period <= 1 {
        return true;
    }
    let p = period as u64;
    step % p == j as u64 % p
}

/// splitmix64's output function (Steele, Lea, Flood, "Fast splittable pseudorandom
/// number generators", OOPSLA 2014): a bijection of u64 that mixes every input bit
/// into every output bit.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A uniform number in [0, 1) for one packet, a pure function of (seed, step,
/// receiver, sender): counter-based, so that no draw depends on another.
pub fn uniform(seed: u64, step: u64, receiver: usize, sender: usize) -> f64 {
    let z = mix(mix(mix(mix(seed) ^ step) ^ receiver as u64) ^ sender as u64);
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Whether the packet of `sender` to `receiver` sent at `step` is lost (probability
/// `loss`).
pub fn lost(seed: u64, step: u64, receiver: usize, sender: usize, loss: f64) -> bool {
    loss > 0.0 && uniform(seed, step, receiver, sender) < loss
}

/// Whether some window active at `step` blocks the link between `a` and `b`.
pub fn blocked_at(windows: &[LinkWindow], step: u64, a: usize, b: usize) -> bool {
    windows
        .iter()
        .any(|w| w.active(step) && w.block.blocks(a, b))
}

/// Connected components of the undirected graph on the nodes `nodes[k] = true` with an
/// edge i–j whenever j ∈ `adj[i]` or i ∈ `adj[j]` (either hears the other). Returns
/// the component label of each node (`usize::MAX` for the others), the number of
/// components and the size of the largest.
pub fn components(nodes: &[bool], adj: &[Vec<usize>]) -> (Vec<usize>, usize, usize) {
    if let Some(m) = complete(nodes, adj) {
        // Everyone hears everyone (the thesis's links): one component, found in one
        // pass over the lists instead of a union per edge.
        let label = nodes
            .iter()
            .map(|&x| if x { 0 } else { usize::MAX })
            .collect();
        return (label, usize::from(m > 0), m);
    }
    components_by_union(nodes, adj)
}

/// [`components`] by union–find over every edge (any graph).
fn components_by_union(nodes: &[bool], adj: &[Vec<usize>]) -> (Vec<usize>, usize, usize) {
    let n = nodes.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for (i, list) in adj.iter().enumerate().take(n) {
        if !nodes[i] {
            continue;
        }
        for &j in list {
            if j < n && nodes[j] {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut size: Vec<usize> = Vec::new();
    let mut of_root = vec![usize::MAX; n];
    for k in 0..n {
        if !nodes[k] {
            continue;
        }
        let r = root(&mut parent, k);
        if of_root[r] == usize::MAX {
            of_root[r] = size.len();
            size.push(0);
        }
        label[k] = of_root[r];
        size[of_root[r]] += 1;
    }
    let largest = size.iter().copied().max().unwrap_or(0);
    (label, size.len(), largest)
}

/// `Some(m)` when the graph on the m nodes is complete: every node's list holds every
/// other node once (ascending, as [`tracked`] gives them); `None` otherwise (or when the
/// lists are not in that form: the general path decides).
fn complete(nodes: &[bool], adj: &[Vec<usize>]) -> Option<usize> {
    let m = nodes.iter().filter(|x| **x).count();
    let n = nodes.len();
    for (i, list) in adj.iter().enumerate().take(n) {
        if !nodes[i] {
            continue;
        }
        if list.len() + 1 != m {
            return None;
        }
        let mut prev: Option<usize> = None;
        for &j in list {
            if j >= n || !nodes[j] || j == i || prev.is_some_and(|p| p >= j) {
                return None;
            }
            prev = Some(j);
        }
    }
    (adj.len() >= n || m <= 1).then_some(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use msgs::links::{LinkBlock, LinkModel};

    fn line(n: usize, dx: f64) -> Vec<Option<V3>> {
        (0..n)
            .map(|k| Some(V3::new(7e6 + k as f64 * dx, 0.0, 0.0)))
            .collect()
    }

    fn range(r: f64, k: u32) -> Links {
        Links {
            model: LinkModel::Range,
            range_m: Some(r),
            max_neighbors: k,
            ..Default::default()
        }
    }

    #[test]
    fn range_and_cap_pick_the_nearest_live_peers() {
        let pos = line(8, 1000.0);
        let alive = vec![true; 8];
        let none = |_: usize, _: usize| false;
        // 2.5 km reach around satellite 3: 1, 2, 4, 5.
        assert_eq!(
            tracked(3, &pos, &alive, &range(2500.0, 0), none),
            vec![1, 2, 4, 5]
        );
        // Exactly at the reach counts as within it.
        assert_eq!(
            tracked(0, &pos, &alive, &range(2000.0, 0), none),
            vec![1, 2]
        );
        // k = 3 nearest: 2 and 4 (1 km), then the tie 1 / 5 (2 km) goes to 1.
        assert_eq!(
            tracked(3, &pos, &alive, &range(2500.0, 3), none),
            vec![1, 2, 4]
        );
        // A dead or unseparated sender is never heard; an unseparated receiver hears nothing.
        let mut alive2 = alive.clone();
        alive2[4] = false;
        let mut pos2 = pos.clone();
        pos2[2] = None;
        assert_eq!(
            tracked(3, &pos2, &alive2, &range(2500.0, 0), none),
            vec![1, 5]
        );
        assert!(tracked(2, &pos2, &alive, &range(2500.0, 0), none).is_empty());
        // Model "all": every live peer, at any distance, k cap still applies.
        let all = Links::default();
        assert_eq!(
            tracked(0, &pos, &alive, &all, none),
            (1..8).collect::<Vec<_>>()
        );
        let all3 = Links {
            max_neighbors: 3,
            ..Default::default()
        };
        assert_eq!(tracked(7, &pos, &alive, &all3, none), vec![4, 5, 6]);
    }

    /// The linear-time selection gives exactly the set of a full sort by (distance,
    /// index) cut at k, on random swarms with many equal distances (a coarse grid).
    #[test]
    fn the_k_nearest_equal_a_full_sort_of_distance_then_index() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let none = |_: usize, _: usize| false;
        for case in 0..300 {
            let n = rng.random_range(1..80);
            let pos: Vec<Option<V3>> = (0..n)
                .map(|_| {
                    (rng.random::<f64>() > 0.1).then(|| {
                        let g =
                            |r: &mut rand_chacha::ChaCha8Rng| r.random_range(-4..=4) as f64 * 500.0;
                        V3::new(7e6 + g(&mut rng), g(&mut rng), g(&mut rng))
                    })
                })
                .collect();
            let alive: Vec<bool> = (0..n).map(|_| rng.random::<f64>() > 0.1).collect();
            let k = rng.random_range(0..12u32);
            let cfg = if case % 2 == 0 {
                range(rng.random_range(500.0..6000.0), k)
            } else {
                Links {
                    max_neighbors: k,
                    ..Default::default()
                }
            };
            let i = rng.random_range(0..n);
            let got = tracked(i, &pos, &alive, &cfg, none);
            // Reference: every candidate, sorted by (distance, index), the first k.
            let mut want: Vec<(usize, f64)> = match pos[i] {
                None => Vec::new(),
                Some(ri) => (0..n)
                    .filter(|&j| j != i && alive[j])
                    .filter_map(|j| pos[j].map(|p| (j, (p - ri).norm())))
                    .filter(|(_, d)| *d <= cfg.reach_m())
                    .collect(),
            };
            want.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
            if k > 0 {
                want.truncate(k as usize);
            }
            let mut want: Vec<usize> = want.into_iter().map(|(j, _)| j).collect();
            want.sort_unstable();
            assert_eq!(got, want, "case {case}: n {n}, i {i}, k {k}");
        }
    }

    #[test]
    fn windows_block_both_directions_only_while_open() {
        let w = vec![
            LinkWindow {
                fault: 0,
                from_step: 10,
                to_step: 20,
                block: LinkBlock::Jam(2),
            },
            LinkWindow {
                fault: 1,
                from_step: 15,
                to_step: 16,
                block: LinkBlock::Partition(vec![1, 1, 0, 2]),
            },
        ];
        assert!(!blocked_at(&w, 9, 2, 0));
        assert!(blocked_at(&w, 10, 2, 0) && blocked_at(&w, 19, 0, 2));
        assert!(!blocked_at(&w, 20, 0, 2));
        assert!(blocked_at(&w, 15, 0, 3) && blocked_at(&w, 15, 3, 1));
        assert!(!blocked_at(&w, 15, 0, 1), "same side");
        assert!(!blocked_at(&w, 16, 0, 3));
    }

    #[test]
    fn broadcasts_spread_over_the_period() {
        for step in 0..12u64 {
            let on: Vec<usize> = (0..6).filter(|j| broadcasts(*j, step, 3)).collect();
            assert_eq!(on.len(), 2, "two of six each step");
            assert!(on.iter().all(|j| (*j as u64) % 3 == step % 3));
        }
        assert!((0..5).all(|j| broadcasts(j, 7, 1)));
    }

    #[test]
    fn loss_draws_are_uniform_and_independent_of_order() {
        // Mean 1/2 and variance 1/12 of U(0, 1) within 4σ of their estimators.
        let m = 200_000;
        let xs: Vec<f64> = (0..m)
            .map(|k| uniform(5, k as u64 / 50, k % 50, 7))
            .collect();
        let mean = xs.iter().sum::<f64>() / m as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / m as f64;
        assert!(
            (mean - 0.5).abs() < 4.0 * (1.0f64 / 12.0 / m as f64).sqrt(),
            "{mean}"
        );
        assert!(
            (var - 1.0 / 12.0).abs() < 4.0 * (1.0f64 / 180.0 / m as f64).sqrt(),
            "{var}"
        );
        assert!(xs.iter().all(|x| (0.0..1.0).contains(x)));
        // Neighbouring keys are uncorrelated (lag-1 correlation within 4σ of 0).
        let c = xs
            .windows(2)
            .map(|w| (w[0] - 0.5) * (w[1] - 0.5))
            .sum::<f64>()
            / (m - 1) as f64
            / (1.0 / 12.0);
        assert!(c.abs() < 4.0 / (m as f64).sqrt(), "lag-1 correlation {c}");
        assert!(!lost(5, 1, 2, 3, 0.0) && lost(5, 1, 2, 3, 1.0));
        assert_eq!(uniform(5, 1, 2, 3), uniform(5, 1, 2, 3));
        assert_ne!(
            uniform(5, 1, 2, 3),
            uniform(5, 1, 3, 2),
            "direction matters"
        );
    }

    /// The one-pass answer for a complete graph equals union–find's, and every graph
    /// that is not complete (an edge missing, a list repeating or naming a dead node)
    /// goes to union–find.
    #[test]
    fn complete_graphs_take_the_short_path_with_the_same_answer() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        use rand::{Rng, SeedableRng};
        for case in 0..500 {
            let n = rng.random_range(0..12);
            let nodes: Vec<bool> = (0..n).map(|_| rng.random::<f64>() < 0.8).collect();
            let mut adj: Vec<Vec<usize>> = (0..n)
                .map(|i| (0..n).filter(|&j| j != i && nodes[j]).collect())
                .collect();
            let m = nodes.iter().filter(|x| **x).count();
            assert_eq!(complete(&nodes, &adj), Some(m), "case {case}");
            let live: Vec<usize> = (0..n).filter(|&i| nodes[i]).collect();
            if case % 2 == 1 && m >= 2 {
                // Break completeness one way or another.
                let i = live[rng.random_range(0..m)];
                match case % 6 {
                    1 => {
                        let x = rng.random_range(0..adj[i].len());
                        adj[i].remove(x);
                    }
                    3 if adj[i].len() >= 2 => {
                        let x = adj[i][0];
                        let last = adj[i].len() - 1;
                        adj[i][last] = x;
                    }
                    3 => adj[i].clear(),
                    _ => {
                        if let Some(d) = (0..n).find(|&d| !nodes[d]) {
                            adj[i][0] = d;
                        } else {
                            adj[i].clear();
                        }
                    }
                }
                assert_eq!(complete(&nodes, &adj), None, "case {case}: {adj:?}");
            }
            assert_eq!(
                components(&nodes, &adj),
                components_by_union(&nodes, &adj),
                "case {case}"
            );
        }
    }

    #[test]
    fn components_of_a_split_graph() {
        // 0–1–2 and 3–4 (4 hears 3 only: one direction is enough), 5 alone, 6 not a node.
        let adj = vec![vec![1], vec![2], vec![], vec![], vec![3], vec![], vec![0]];
        let nodes = vec![true, true, true, true, true, true, false];
        let (label, count, largest) = components(&nodes, &adj);
        assert_eq!((count, largest), (3, 3));
        assert_eq!(label[0], label[2]);
        assert_eq!(label[3], label[4]);
        assert_ne!(label[0], label[3]);
        assert_eq!(label[6], usize::MAX);
    }
}
