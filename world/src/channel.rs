//! The world as the channel (docs/links.md): packets in flight for `links.latency_steps`,
//! what reaches each agent at each step, what each satellite has heard so far, the
//! link faults opening and closing, and the per-step link metrics. The decisions of who
//! hears whom are the pure functions of [`crate::links`]; this module only keeps their
//! consequences in step order, so it is deterministic by construction.

use crate::links::{self, blocked_at};
use model::frames::Cartesian;
use msgs::links::{LinkBlock, LinkWindow, Links};
use msgs::{Estimate, Peer};
use serde::Serialize;
use serde_json::{json, Value};
use std::collections::VecDeque;

/// What one receiver sends and gets at one step, computed by the world independently
/// for each receiver ([`crate::Simulation::prepare_estimates`]).
#[derive(Clone, Debug, Default)]
pub struct Outgoing {
    /// The senders it tracks (links of the communication graph), ascending; left empty
    /// when everyone hears everyone ([`Channel::all_hear_all`]: the graph is known).
    pub tracked: Vec<usize>,
    /// The packets sent to it this step that were not lost, ascending by sender: each
    /// the sender's state relative to the receiver, in the receiver's orbital frame, as
    /// measured at this step.
    pub packets: Vec<Peer>,
    /// Packets of tracked senders that broadcast this step (sent), and of those lost.
    pub sent: u64,
    pub lost: u64,
    /// Its own state estimate of this step (None before separation).
    pub own: Option<Cartesian>,
}

/// The link metrics of one control step (steps.csv `links_*` columns).
#[derive(Clone, Debug, Default, Serialize)]
pub struct LinkRecord {
    pub step: u64,
    /// Nodes of the communication graph: separated satellites whose agent commands.
    pub nodes: usize,
    /// Connected components of the graph (an edge wherever one of two satellites
    /// tracks the other) and the size of the largest.
    pub components: usize,
    pub largest: usize,
    /// Mean number of senders a node tracks.
    pub degree_mean: f64,
    /// Mean number of packets that reached a node this step.
    pub heard_mean: f64,
    /// Mean number of peers a node has heard within `control.peer_timeout_s` (what
    /// its controller can use), and the mean age of that information, s.
    pub known_mean: f64,
    pub age_mean_s: f64,
    /// Packets of this step: sent (per receiver), lost, and blocked on arrival by a
    /// link fault opened while they travelled.
    pub sent: u64,
    pub lost: u64,
    pub blocked: u64,
    /// The image of each component on its own (each centred on its own centroid):
    /// the fraction of nodes within half a spacing of their pixel, and the median 3-D
    /// error. Equal to the whole image when there is one component.
    pub groups_in_place_frac: f64,
    pub groups_median_m: f64,
}

/// An edge of the communication graph kept for the report: (a, b) with a < b, and
/// whether each tracks the other.
pub type Edge = (usize, usize, bool);

/// What one receiver has heard: each sender once, ascending, with the step its newest
/// packet was measured at.
pub type Known = Vec<(usize, u64)>;

/// The channel's state across steps.
#[derive(Clone, Debug)]
pub struct Channel {
    pub cfg: Links,
    pub windows: Vec<LinkWindow>,
    step_s: f64,
    /// `control.peer_timeout_s` (0: information never expires).
    timeout_s: f64,
    /// The step whose estimates are in [`Channel::current`].
    pub prepared: Option<u64>,
    /// Which satellites were separated at the prepared step (liveness of the next).
    separated_prev: Vec<bool>,
    /// Packets in flight, by arrival step (front: the next to arrive): (arrival step,
    /// the step they were measured at, one row per receiver).
    in_flight: VecDeque<(u64, u64, Vec<Vec<Peer>>)>,
    /// Agent i's estimate of the prepared step (None before separation).
    pub current: Vec<Option<Estimate>>,
    /// Per receiver: (sender, step its newest delivered state was measured), ascending.
    pub(crate) known: Vec<Known>,
    /// Component label of each node at the prepared step.
    pub labels: Vec<usize>,
    pub records: Vec<LinkRecord>,
    /// Totals over the run.
    pub sent: u64,
    pub lost: u64,
    pub blocked: u64,
    pub delivered: u64,
    /// Whether the graph's edges are kept for the report (imperfect links or link
    /// faults), and the frames kept, every whole hour and the newest step: (t_s, edges
    /// a < b, `mutual` when each tracks the other).
    pub keep_edges: bool,
    pub frames: Vec<(f64, Vec<Edge>)>,
    /// Link faults opened and closed (merged into summary.json's `faults`).
    pub log: Vec<Value>,
}

impl Channel {
    pub fn new(
        cfg: &Links,
        windows: Vec<LinkWindow>,
        n: usize,
        step_s: f64,
        timeout_s: f64,
    ) -> Self {
        Self {
            keep_edges: !cfg.is_perfect() || !windows.is_empty(),
            cfg: cfg.clone(),
            windows,
            step_s,
            timeout_s,
            prepared: None,
            separated_prev: vec![false; n],
            in_flight: VecDeque::new(),
            current: vec![None; n],
            known: vec![Vec::new(); n],
            labels: vec![usize::MAX; n],
            records: Vec::new(),
            sent: 0,
            lost: 0,
            blocked: 0,
            delivered: 0,
            frames: Vec::new(),
            log: Vec::new(),
        }
    }

    /// Which separated satellites are alive at `step`: their agent commanded the
    /// previous step (`fresh`), or they were not yet separated then (a newly separated
    /// satellite is heard from its first step), or the previous step was not prepared
    /// (nothing is known: everybody counts as alive).
    pub fn alive(&self, step: u64, separated: &[bool], fresh: &[bool]) -> Vec<bool> {
        let known = step > 0 && self.prepared == Some(step - 1);
        separated
            .iter()
            .enumerate()
            .map(|(k, s)| {
                *s && (!known || !self.separated_prev[k] || fresh.get(k).copied().unwrap_or(false))
            })
            .collect()
    }

    /// Whether every live satellite hears every other one, perfectly, at every step:
    /// the thesis's channel (`[links]` perfect) with no link fault ever added. Then the
    /// communication graph is complete on the live satellites and is not built.
    pub fn all_hear_all(&self) -> bool {
        self.cfg.is_perfect() && self.windows.is_empty()
    }

    /// Whether a link is blocked at `step` by an open window.
    pub fn blocked(&self, step: u64, a: usize, b: usize) -> bool {
        blocked_at(&self.windows, step, a, b)
    }

    /// Adds a link fault (e.g. one injected by hand) from `from_step` on.
    pub fn add_window(&mut self, w: LinkWindow) {
        self.windows.push(w);
        self.keep_edges = true;
    }

    fn log_windows(&mut self, step: u64, t_s: f64) {
        for w in &self.windows {
            let (what, open) = if w.from_step == step {
                ("", true)
            } else if w.to_step == step {
                ("_end", false)
            } else {
                continue;
            };
            let mut j = match &w.block {
                LinkBlock::Jam(k) => json!({"action": format!("jam{what}"), "sat": k}),
                LinkBlock::Partition(side) => {
                    let g = |s: u8| -> Vec<usize> {
                        (0..side.len()).filter(|k| side[*k] == s).collect()
                    };
                    json!({"action": format!("partition{what}"), "groups": [g(1), g(2)]})
                }
            };
            if w.fault == msgs::links::MANUAL {
                j["source"] = json!("manual");
            } else {
                j["fault"] = json!(w.fault);
            }
            j["step"] = json!(step);
            j["at_h"] = json!(t_s / 3600.0);
            j["result"] = json!("ok");
            if open {
                j["duration_h"] = json!((w.to_step - w.from_step) as f64 * self.step_s / 3600.0);
            }
            self.log.push(j);
        }
    }

    /// What receiver i knows after its row of this step (packets measured at step
    /// `measured`): [`merge_newest`], then what is older than the peer timeout goes.
    /// True when it knows exactly this step's row (nothing to expire, age 0).
    pub(crate) fn hear_row(
        &self,
        known: &mut Known,
        row: &[Peer],
        measured: u64,
        step: u64,
    ) -> bool {
        let fresh = merge_newest(known, row, measured) && measured == step;
        if !fresh {
            if let Some(a) = max_age_steps(self.timeout_s, self.step_s) {
                if known.iter().any(|e| step - e.1.min(step) > a) {
                    known.retain(|e| step - e.1.min(step) <= a);
                }
            }
        }
        fresh
    }

    /// Takes this step's outgoing packets (one [`Outgoing`] per satellite), delivers
    /// what arrives now, and records the metrics; `alive` as from [`Channel::alive`].
    /// Returns the estimates of this step in [`Channel::current`]. With `heard =
    /// Some(fresh)` each receiver's row of this step has already been merged into
    /// `known` on its own task ([`Channel::hear_row`]; only when every row arrives at
    /// the step it is sent, [`Channel::all_hear_all`]); with None it is merged here.
    pub fn step(
        &mut self,
        step: u64,
        t_s: f64,
        separated: &[bool],
        alive: &[bool],
        out: Vec<Outgoing>,
        heard: Option<Vec<bool>>,
    ) {
        let n = separated.len();
        self.log_windows(step, t_s);
        let mut rec = LinkRecord {
            step,
            ..Default::default()
        };
        let mut tracked: Vec<Vec<usize>> = Vec::with_capacity(n);
        let mut sending: Vec<Vec<Peer>> = Vec::with_capacity(n);
        let mut own: Vec<Option<Cartesian>> = Vec::with_capacity(n);
        for o in out {
            rec.sent += o.sent;
            rec.lost += o.lost;
            tracked.push(o.tracked);
            sending.push(o.packets);
            own.push(o.own);
        }
        let arrive = step + self.cfg.latency_steps as u64;
        self.in_flight.push_back((arrive, step, sending));
        let mut arriving: Vec<Vec<Peer>> = vec![Vec::new(); n];
        let mut measured = step;
        while self.in_flight.front().is_some_and(|(a, _, _)| *a <= step) {
            if let Some((a, sent, rows)) = self.in_flight.pop_front() {
                if a == step {
                    arriving = rows;
                    measured = sent;
                }
            }
        }
        // A packet travels only if its link is open when it arrives, too.
        for (i, row) in arriving.iter_mut().enumerate() {
            if self.windows.is_empty() {
                break;
            }
            let before = row.len();
            row.retain(|p| !blocked_at(&self.windows, step, i, p.sat));
            rec.blocked += (before - row.len()) as u64;
        }
        // What each satellite has heard so far. Per receiver: whether everything it
        // knows was measured at this step (it heard again exactly the senders it knew,
        // with no latency): nothing to expire, age 0.
        let fresh = match heard {
            Some(f) => f,
            None => {
                let mut known = std::mem::take(&mut self.known);
                let fresh = arriving
                    .iter()
                    .zip(known.iter_mut())
                    .map(|(row, k)| self.hear_row(k, row, measured, step))
                    .collect();
                self.known = known;
                fresh
            }
        };
        let heard: Vec<usize> = arriving.iter().map(Vec::len).collect();
        self.current = arriving
            .into_iter()
            .enumerate()
            .map(|(i, row)| {
                let o = own.get(i).copied().flatten()?;
                Some(Estimate {
                    step,
                    t: t_s,
                    sat: i,
                    own: o,
                    peers: row,
                })
            })
            .collect();
        // Metrics over the nodes (separated satellites whose agent commands).
        let nodes: Vec<usize> = (0..n).filter(|k| alive[*k]).collect();
        let (labels, count, largest, degrees) = if self.all_hear_all() {
            // The complete graph on the nodes: what `links::components` would find.
            let label = alive
                .iter()
                .map(|&a| if a { 0 } else { usize::MAX })
                .collect();
            let m = nodes.len();
            (label, usize::from(m > 0), m, m * m.saturating_sub(1))
        } else {
            let (l, c, big) = links::components(alive, &tracked);
            (
                l,
                c,
                big,
                nodes.iter().map(|k| tracked[*k].len()).sum::<usize>(),
            )
        };
        let m = nodes.len().max(1) as f64;
        rec.nodes = nodes.len();
        rec.components = count;
        rec.largest = largest;
        rec.degree_mean = degrees as f64 / m;
        rec.heard_mean = nodes.iter().map(|k| heard[*k]).sum::<usize>() as f64 / m;
        // Ages summed in steps (integers, exact), then in seconds.
        let (mut known_n, mut age_steps) = (0usize, 0u64);
        for &k in &nodes {
            known_n += self.known[k].len();
            if fresh[k] {
                continue;
            }
            age_steps += self.known[k]
                .iter()
                .map(|e| step - e.1.min(step))
                .sum::<u64>();
        }
        rec.known_mean = known_n as f64 / m;
        rec.age_mean_s = if known_n > 0 {
            age_steps as f64 * self.step_s / known_n as f64
        } else {
            0.0
        };
        self.sent += rec.sent;
        self.lost += rec.lost;
        self.blocked += rec.blocked;
        self.delivered += heard.iter().map(|h| *h as u64).sum::<u64>();
        if self.keep_edges {
            let mut e: Vec<(usize, usize, bool)> = Vec::new();
            for (i, list) in tracked.iter().enumerate() {
                if !alive[i] {
                    continue;
                }
                for &j in list {
                    if !alive[j] {
                        continue;
                    }
                    let mutual = tracked[j].binary_search(&i).is_ok();
                    if i < j || !mutual {
                        e.push((i.min(j), i.max(j), mutual));
                    }
                }
            }
            e.sort_unstable();
            e.dedup();
            let every = (3600.0 / self.step_s).round().max(1.0) as u64;
            // Whole hours are kept; the newest step replaces a newer-than-the-hour frame.
            let hourly = |t: f64| ((t / self.step_s).round() as u64).is_multiple_of(every);
            if self.frames.last().is_some_and(|f| !hourly(f.0)) {
                self.frames.pop();
            }
            self.frames.push((t_s, e));
        }
        self.labels = labels;
        self.records.push(rec);
        self.separated_prev = separated.to_vec();
        self.prepared = Some(step);
    }

    /// The `links` object of summary.json.
    pub fn summary(&self) -> Value {
        let r = &self.records;
        let last = r.last().cloned().unwrap_or_default();
        let mean =
            |f: &dyn Fn(&LinkRecord) -> f64| r.iter().map(f).sum::<f64>() / r.len().max(1) as f64;
        json!({
            "model": format!("{:?}", self.cfg.model).to_lowercase(),
            "range_m": self.cfg.range_m,
            "max_neighbors": self.cfg.max_neighbors,
            "loss": self.cfg.loss,
            "latency_steps": self.cfg.latency_steps,
            "period_steps": self.cfg.period_steps,
            "perfect": self.cfg.is_perfect(),
            "final_components": last.components,
            "final_largest": last.largest,
            "components_max": r.iter().map(|x| x.components).max().unwrap_or(0),
            "mean_components": mean(&|x| x.components as f64),
            "mean_neighbors": mean(&|x| x.known_mean),
            "mean_heard": mean(&|x| x.heard_mean),
            "mean_degree": mean(&|x| x.degree_mean),
            "mean_age_s": mean(&|x| x.age_mean_s),
            "packets_sent": self.sent,
            "packets_lost": self.lost,
            "packets_blocked": self.blocked,
            "packets_delivered": self.delivered,
            "loss_rate": if self.sent > 0 { self.lost as f64 / self.sent as f64 } else { 0.0 },
            "final_groups_in_place_frac": last.groups_in_place_frac,
            "final_groups_median_m": last.groups_median_m,
        })
    }
}

/// The largest age in steps a, with a · `step_s` ≤ `timeout_s`, that information may
/// reach and still count (`None`: it never expires, `timeout_s` ≤ 0). An integer, so
/// the per-entry test is one comparison; exactly the test a · step_s ≤ timeout_s in
/// floating point (a ↦ a · step_s is monotone).
fn max_age_steps(timeout_s: f64, step_s: f64) -> Option<u64> {
    if timeout_s <= 0.0 || step_s <= 0.0 {
        return None;
    }
    let mut a = (timeout_s / step_s).floor().max(0.0) as u64;
    while a > 0 && a as f64 * step_s > timeout_s {
        a -= 1;
    }
    while ((a + 1) as f64) * step_s <= timeout_s {
        a += 1;
    }
    Some(a)
}

/// Merges the packets of `row`, all measured at step `sent`, into `known` (ascending by
/// sender): each sender's newest measurement step is kept. Linear in both lengths when
/// `row` is ascending (as the world builds it); any order is still merged correctly.
/// Returns true when `row` held exactly the senders known (then every entry is now at
/// step ≥ `sent`).
fn merge_newest(known: &mut Known, row: &[Peer], sent: u64) -> bool {
    // The common case first, in one pass: the same senders as before (then `row` is
    // ascending, as `known` is). The entries of a matching prefix are brought to `sent`
    // on the way, as either merge below would do for them.
    if known.len() == row.len() {
        let mut same = true;
        for (k, p) in known.iter_mut().zip(row) {
            if k.0 != p.sat {
                same = false;
                break;
            }
            k.1 = k.1.max(sent);
        }
        if same {
            return true;
        }
    }
    let ascending = row.windows(2).all(|w| w[0].sat < w[1].sat);
    if !ascending {
        for p in row {
            match known.binary_search_by_key(&p.sat, |e| e.0) {
                Ok(x) => known[x].1 = known[x].1.max(sent),
                Err(x) => known.insert(x, (p.sat, sent)),
            }
        }
        return false;
    }
    let mut merged = Vec::with_capacity(known.len() + row.len());
    let (mut a, mut b) = (known.iter().peekable(), row.iter().peekable());
    loop {
        match (a.peek(), b.peek()) {
            (Some(k), Some(p)) if k.0 == p.sat => {
                merged.push((k.0, k.1.max(sent)));
                a.next();
                b.next();
            }
            (Some(k), Some(p)) if k.0 < p.sat => {
                merged.push(**k);
                a.next();
            }
            (_, Some(p)) => {
                merged.push((p.sat, sent));
                b.next();
            }
            (Some(k), None) => {
                merged.push(**k);
                a.next();
            }
            (None, None) => break,
        }
    }
    *known = merged;
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use model::frames::Relative;
    use rand::{Rng, SeedableRng};

    /// The integer age limit is exactly the floating-point test it replaces.
    #[test]
    fn the_age_limit_in_steps_is_the_test_in_seconds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let dt: f64 = [60.0, 0.1, 1.0 / 3.0, 7.7][rng.random_range(0..4)];
            let t: f64 = match rng.random_range(0..3) {
                0 => rng.random_range(1..40) as f64 * dt,
                1 => rng.random::<f64>() * 3000.0,
                _ => 0.0,
            };
            let limit = max_age_steps(t, dt);
            assert_eq!(limit.is_none(), t <= 0.0);
            for a in 0..200u64 {
                let counts = a as f64 * dt <= t;
                assert_eq!(
                    limit.is_some_and(|m| a <= m),
                    counts && t > 0.0,
                    "t {t} dt {dt} a {a}"
                );
            }
        }
    }

    /// The merge equals inserting each packet by binary search (the definition: each
    /// sender once, ascending, with its newest measurement step), for ascending rows,
    /// rows of the same senders, and rows in any order.
    #[test]
    fn merging_a_row_keeps_each_senders_newest_step() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let rel = Relative {
            p: model::V3::zeros(),
            v: model::V3::zeros(),
        };
        for case in 0..400 {
            let mut known: Vec<(usize, u64)> = Vec::new();
            let mut reference: Vec<(usize, u64)> = Vec::new();
            // A third of the cases hear the same senders every time (the fast path).
            let same: Vec<bool> = (0..20).map(|_| rng.random::<f64>() < 0.6).collect();
            for _ in 0..6 {
                // One row's packets are measured at one step; rows may come late.
                let sent = rng.random_range(0..50);
                let mut row: Vec<Peer> = Vec::new();
                for (sat, &always) in same.iter().enumerate() {
                    let draw = rng.random::<f64>() < 0.6;
                    if (case % 3 == 1 && always) || (case % 3 != 1 && draw) {
                        row.push(Peer { sat, rel });
                    }
                }
                if case % 3 == 0 {
                    // Any order (an unsorted row takes the general path).
                    let m = row.len();
                    for x in 0..m {
                        row.swap(x, rng.random_range(0..m));
                    }
                }
                let before: Vec<usize> = known.iter().map(|e| e.0).collect();
                let same = merge_newest(&mut known, &row, sent);
                for p in &row {
                    match reference.binary_search_by_key(&p.sat, |e| e.0) {
                        Ok(x) => reference[x].1 = reference[x].1.max(sent),
                        Err(x) => reference.insert(x, (p.sat, sent)),
                    }
                }
                assert_eq!(known, reference, "case {case}");
                // "The same senders": only when the row named exactly those known, and
                // then every entry is at least as new as the row.
                let named: Vec<usize> = row.iter().map(|p| p.sat).collect();
                if same {
                    assert_eq!(named, before, "case {case}");
                    assert!(known.iter().all(|e| e.1 >= sent), "case {case}");
                }
            }
        }
    }
}
