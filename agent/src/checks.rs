//! What an agent accepts from the wire (the processes mode): the world's estimates
//! samples, the only messages it reads. A rejected sample is counted, logged
//! (rate-limited) and dropped; it never changes the controller and never ends the
//! agent.
//!
//! An estimates sample is used only when (docs/ipc.md, "What the receivers check"):
//! * it comes from the world's publisher (pinned by the world's pid);
//! * its protocol version and N are this agent's, it has more than N entries, and its
//!   index entry points at a row inside the sample (`ipc::sample_row`);
//! * its step is after the last one used and at most the run's last, and its time is
//!   exactly step · `sim.step_s` (what the world sends);
//! * the agent's row is well formed: entry 0 its own state (or empty, or the end), then
//!   peers with distinct indices < N other than its own, then empty entries;
//! * every number is finite and plausible: |r| within 10⁵ … 10¹⁰ m, |v| ≤ 10⁶ m/s for
//!   its own state; |ρ| ≤ 10¹⁰ m, |ρ̇| ≤ 10⁶ m/s for a peer.

use model::frames::{Cartesian, Relative};
use model::V3;
use msgs::ipc::{self, kind, RelState, StepHeader};
use msgs::{Estimate, Peer};

/// Plausible magnitudes of the states in an estimate.
pub const R_MIN_M: f64 = 1e5;
pub const R_MAX_M: f64 = 1e10;
pub const V_MAX_MPS: f64 = 1e6;

/// Why an estimates sample was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstReject {
    /// Not from the world's publisher.
    Publisher,
    /// Another protocol version.
    Version,
    /// Another N, too few entries, or an index entry that points nowhere.
    Size,
    /// Not after the last step used, beyond the run, or a time that is not the step's.
    Step,
    /// The agent's row is not well formed.
    Row,
    /// A NaN or infinite number.
    NonFinite,
    /// A state of implausible size.
    Range,
}

impl EstReject {
    pub const ALL: [EstReject; 7] = [
        EstReject::Publisher,
        EstReject::Version,
        EstReject::Size,
        EstReject::Step,
        EstReject::Row,
        EstReject::NonFinite,
        EstReject::Range,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            EstReject::Publisher => "publisher",
            EstReject::Version => "version",
            EstReject::Size => "size",
            EstReject::Step => "step",
            EstReject::Row => "row",
            EstReject::NonFinite => "non_finite",
            EstReject::Range => "range",
        }
    }
}

/// What the agent's row of an accepted sample says.
#[derive(Clone, Debug, PartialEq)]
pub enum Row {
    /// An estimate to answer.
    Estimate(Estimate),
    /// No estimate this step (the satellite has not separated yet).
    Nothing,
    /// The run is over for this satellite: exit.
    End,
    /// Its satellite has left the swarm (re-entered or stopped) while the run goes on:
    /// exit.
    Left,
}

/// [`Row`] without the estimate: what [`Inbox::check_into`] found (the estimate, if
/// any, is in the caller's buffer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Got {
    /// An estimate to answer (decoded into the buffer).
    Estimate,
    /// No estimate this step.
    Nothing,
    /// The run is over for this satellite.
    End,
    /// Its satellite has left the swarm.
    Left,
}

/// The checks of one agent.
#[derive(Clone, Debug)]
pub struct Inbox {
    pub sat: usize,
    pub n: usize,
    pub step_s: f64,
    /// The run's number of steps (the end sample carries this step).
    pub n_steps: u64,
    /// The last step used.
    pub last: Option<u64>,
    /// `seen[j] == pass`: peer j has been met in the row being checked (a fresh `pass`
    /// per row, so nothing is cleared or allocated per sample).
    seen: Vec<u64>,
    pass: u64,
}

fn finite3(a: &[f64; 3]) -> bool {
    a.iter().all(|x| x.is_finite())
}

fn norm3(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn v3(a: &[f64; 3]) -> V3 {
    V3::new(a[0], a[1], a[2])
}

impl Inbox {
    pub fn new(sat: usize, n: usize, step_s: f64, n_steps: u64) -> Self {
        Self {
            sat,
            n,
            step_s,
            n_steps,
            last: None,
            seen: vec![0; n],
            pass: 0,
        }
    }

    /// Checks a sample (header, number of entries, the agent's row); on success the
    /// step counts as used. Allocates the estimate ([`Inbox::check_into`] does not).
    pub fn check(
        &mut self,
        h: &StepHeader,
        entries: usize,
        row: Option<&[RelState]>,
    ) -> Result<Row, EstReject> {
        let mut est = Estimate {
            step: 0,
            t: 0.0,
            sat: self.sat,
            own: Cartesian::new(V3::zeros(), V3::zeros()),
            peers: Vec::new(),
        };
        Ok(match self.check_into(h, entries, row, &mut est)? {
            Got::Estimate => Row::Estimate(est),
            Got::Nothing => Row::Nothing,
            Got::End => Row::End,
            Got::Left => Row::Left,
        })
    }

    /// [`Inbox::check`], decoding an accepted estimate into `est` (its peer list reused:
    /// no allocation once it has grown to the row's size). On `Err` `est` holds
    /// nothing meaningful.
    pub fn check_into(
        &mut self,
        h: &StepHeader,
        entries: usize,
        row: Option<&[RelState]>,
        est: &mut Estimate,
    ) -> Result<Got, EstReject> {
        if h.version != ipc::PROTOCOL_VERSION {
            return Err(EstReject::Version);
        }
        let n = self.n;
        if h.n as usize != n || entries <= n || entries > ipc::max_sample_len(n, n) {
            return Err(EstReject::Size);
        }
        let after_last = self.last.is_none_or(|l| h.step > l);
        if !after_last || h.step > self.n_steps || h.t != h.step as f64 * self.step_s {
            return Err(EstReject::Step);
        }
        let row = row.ok_or(EstReject::Size)?;
        let r = self.row_into(h, row, est)?;
        self.last = Some(h.step);
        Ok(r)
    }

    /// The row's checks and its decoding in one pass over its entries (it lies in
    /// shared memory the world has just written: each cache line is fetched once).
    /// The verdicts are those of the checks in turn: a malformed row is `Row` even
    /// when it also holds a NaN; a NaN is `NonFinite` even beside an implausible
    /// magnitude.
    fn row_into(
        &mut self,
        h: &StepHeader,
        row: &[RelState],
        est: &mut Estimate,
    ) -> Result<Got, EstReject> {
        let Some(e0) = row.first() else {
            return Err(EstReject::Size);
        };
        if e0.sat as usize != self.sat {
            return Err(EstReject::Row);
        }
        let rest = &row[1..];
        let all_empty = |r: &[RelState]| r.iter().all(|e| e.kind == kind::EMPTY);
        match e0.kind {
            kind::END if all_empty(rest) => return Ok(Got::End),
            kind::LEFT if all_empty(rest) => return Ok(Got::Left),
            kind::EMPTY if all_empty(rest) => return Ok(Got::Nothing),
            kind::OWN => {}
            _ => return Err(EstReject::Row),
        }
        let mut finite = finite3(&e0.p) && finite3(&e0.v);
        let r = norm3(&e0.p);
        let mut plausible = (R_MIN_M..=R_MAX_M).contains(&r) && norm3(&e0.v) <= V_MAX_MPS;
        self.pass = self.pass.wrapping_add(1);
        let pass = self.pass;
        est.step = h.step;
        est.t = h.t;
        est.sat = e0.sat as usize;
        est.own = Cartesian::new(v3(&e0.p), v3(&e0.v));
        est.peers.clear();
        let mut peers = 0;
        for e in rest {
            if e.kind != kind::PEER {
                break;
            }
            let j = e.sat as usize;
            if j >= self.n || j == self.sat || self.seen[j] == pass {
                return Err(EstReject::Row);
            }
            self.seen[j] = pass;
            peers += 1;
            let ok = finite3(&e.p) && finite3(&e.v);
            finite &= ok;
            plausible &= norm3(&e.p) <= R_MAX_M && norm3(&e.v) <= V_MAX_MPS;
            est.peers.push(Peer {
                sat: j,
                rel: Relative {
                    p: v3(&e.p),
                    v: v3(&e.v),
                },
            });
        }
        if !all_empty(&rest[peers..]) {
            return Err(EstReject::Row);
        }
        if !finite {
            return Err(EstReject::NonFinite);
        }
        if !plausible {
            return Err(EstReject::Range);
        }
        Ok(Got::Estimate)
    }
}

/// Log the `count`-th rejection of a kind? ([`msgs::ipc::worth_logging`].)
pub use msgs::ipc::worth_logging;

#[cfg(test)]
mod tests {
    use super::*;
    use model::frames::{Cartesian, Relative};
    use model::V3;

    fn header(step: u64) -> StepHeader {
        StepHeader {
            step,
            t: step as f64 * 60.0,
            t_send_ns: 0,
            n: 3,
            version: ipc::PROTOCOL_VERSION,
        }
    }

    fn row_of(sat: usize, peers: &[usize]) -> Vec<RelState> {
        let est = Estimate {
            step: 0,
            t: 0.0,
            sat,
            own: Cartesian::new(V3::new(6.75e6, 1.0, 2.0), V3::new(0.0, 7.7e3, 0.0)),
            peers: peers
                .iter()
                .map(|j| Peer {
                    sat: *j,
                    rel: Relative {
                        p: V3::new(100.0 * *j as f64, 0.0, 0.0),
                        v: V3::new(0.0, 0.1, 0.0),
                    },
                })
                .collect(),
        };
        let mut row = vec![RelState::default(); 3];
        ipc::encode_row(Some(&est), sat, &mut row);
        row
    }

    /// Every corruption of a sample the tests try, with the reason it must be dropped
    /// for (the header and row are those of agent 1 at step 5, after step 4).
    #[allow(clippy::type_complexity)]
    pub fn corruptions() -> Vec<(
        &'static str,
        Box<dyn Fn(&mut StepHeader, &mut Vec<RelState>, &mut usize)>,
        EstReject,
    )> {
        vec![
            (
                "version 1",
                Box::new(|h, _, _| h.version = 1),
                EstReject::Version,
            ),
            (
                "version 99",
                Box::new(|h, _, _| h.version = 99),
                EstReject::Version,
            ),
            ("n 59", Box::new(|h, _, _| h.n = 59), EstReject::Size),
            ("n 0", Box::new(|h, _, _| h.n = 0), EstReject::Size),
            (
                "3 entries (the index alone)",
                Box::new(|_, _, len| *len = 3),
                EstReject::Size,
            ),
            (
                "13 entries (more than N + N²)",
                Box::new(|_, _, len| *len = 13),
                EstReject::Size,
            ),
            (
                "step 2^63",
                Box::new(|h, _, _| {
                    h.step = 1 << 63;
                    h.t = h.step as f64 * 60.0;
                }),
                EstReject::Step,
            ),
            (
                "step 2^64 - 1",
                Box::new(|h, _, _| {
                    h.step = u64::MAX;
                    h.t = h.step as f64 * 60.0;
                }),
                EstReject::Step,
            ),
            (
                "step again",
                Box::new(|h, _, _| {
                    h.step = 4;
                    h.t = 240.0;
                }),
                EstReject::Step,
            ),
            ("time off", Box::new(|h, _, _| h.t += 1.0), EstReject::Step),
            (
                "time NaN",
                Box::new(|h, _, _| h.t = f64::NAN),
                EstReject::Step,
            ),
            (
                "own sat other",
                Box::new(|_, r, _| r[0].sat = 0),
                EstReject::Row,
            ),
            ("kind 7", Box::new(|_, r, _| r[0].kind = 7), EstReject::Row),
            (
                "peer is me",
                Box::new(|_, r, _| r[1].sat = 1),
                EstReject::Row,
            ),
            (
                "peer 3 of 3",
                Box::new(|_, r, _| r[1].sat = 3),
                EstReject::Row,
            ),
            (
                "peer twice",
                Box::new(|_, r, _| r[2].sat = r[1].sat),
                EstReject::Row,
            ),
            (
                "peer after empty",
                Box::new(|_, r, _| r[1].kind = kind::EMPTY),
                EstReject::Row,
            ),
            (
                "own r NaN",
                Box::new(|_, r, _| r[0].p[0] = f64::NAN),
                EstReject::NonFinite,
            ),
            (
                "own v inf",
                Box::new(|_, r, _| r[0].v[1] = f64::INFINITY),
                EstReject::NonFinite,
            ),
            (
                "peer p NaN",
                Box::new(|_, r, _| r[2].p[2] = f64::NAN),
                EstReject::NonFinite,
            ),
            (
                "own r 1e300",
                Box::new(|_, r, _| r[0].p[0] = 1e300),
                EstReject::Range,
            ),
            (
                "own r 0",
                Box::new(|_, r, _| r[0].p = [0.0; 3]),
                EstReject::Range,
            ),
            (
                "own v 1e9",
                Box::new(|_, r, _| r[0].v[0] = 1e9),
                EstReject::Range,
            ),
            (
                "peer p 1e300",
                Box::new(|_, r, _| r[1].p[1] = 1e300),
                EstReject::Range,
            ),
        ]
    }

    #[test]
    fn a_good_sample_passes_and_every_corruption_is_dropped_for_its_reason() {
        let good = row_of(1, &[0, 2]);
        let mut ib = Inbox::new(1, 3, 60.0, 2400);
        ib.last = Some(4);
        let r = ib.clone().check(&header(5), 9, Some(&good)).unwrap();
        assert!(matches!(r, Row::Estimate(e) if e.peers.len() == 2 && e.sat == 1));
        let list = corruptions();
        assert!(list.len() >= 20);
        for (what, f, why) in list {
            let (mut h, mut row, mut len) = (header(5), good.clone(), 9usize);
            f(&mut h, &mut row, &mut len);
            let mut b = ib.clone();
            assert_eq!(b.check(&h, len, Some(&row)), Err(why), "{what}");
            // A dropped sample does not count as used: the genuine one still passes.
            assert!(b.check(&header(5), 9, Some(&good)).is_ok(), "{what}");
        }
    }

    #[test]
    fn the_reused_buffer_holds_exactly_the_rows_estimate() {
        // A row of two peers, then one of one peer, into the same buffer: the second
        // decodes to exactly what `decode_row` reads (no peer left over), and a row
        // rejected half-way leaves the next good row unaffected.
        let mut ib = Inbox::new(1, 3, 60.0, 2400);
        let mut est = Estimate {
            step: 0,
            t: 0.0,
            sat: 1,
            own: Cartesian::new(V3::zeros(), V3::zeros()),
            peers: Vec::new(),
        };
        let two = row_of(1, &[0, 2]);
        assert_eq!(
            ib.check_into(&header(1), 9, Some(&two), &mut est),
            Ok(Got::Estimate)
        );
        assert_eq!(Some(&est), ipc::decode_row(&header(1), &two).as_ref());
        let mut twice = two.clone();
        twice[2].sat = twice[1].sat;
        assert_eq!(
            ib.check_into(&header(2), 9, Some(&twice), &mut est),
            Err(EstReject::Row)
        );
        let one = row_of(1, &[2]);
        assert_eq!(
            ib.check_into(&header(2), 9, Some(&one), &mut est),
            Ok(Got::Estimate)
        );
        assert_eq!(Some(&est), ipc::decode_row(&header(2), &one).as_ref());
        assert_eq!(est.peers.len(), 1);
        // Peer 2 was met in the rows before: a new row may carry it again.
        assert_eq!(
            ib.check_into(&header(3), 9, Some(&two), &mut est),
            Ok(Got::Estimate)
        );
        assert_eq!(Some(&est), ipc::decode_row(&header(3), &two).as_ref());
    }

    #[test]
    fn rows_without_an_estimate() {
        let mut ib = Inbox::new(1, 3, 60.0, 2400);
        let mut row = vec![RelState::default(); 3];
        ipc::encode_row(None, 1, &mut row);
        assert_eq!(ib.check(&header(0), 9, Some(&row)), Ok(Row::Nothing));
        ipc::encode_end(1, &mut row);
        assert_eq!(ib.check(&header(2400), 9, Some(&row)), Ok(Row::End));
        // Nothing after the last step.
        assert_eq!(ib.check(&header(2401), 9, Some(&row)), Err(EstReject::Step));
    }
}
