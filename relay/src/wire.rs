//! What the relay puts on Zenoh (docs/multihost.md, "On the wire"): the key
//! expressions and the payload bytes. Pure functions: no Zenoh, no iceoryx2.
//!
//! Data keys are `skyw/<protocol version>/<run id>/<kind>[/<what>]`:
//!
//! | key | payload | from → to |
//! |---|---|---|
//! | `skyw/5/R/est/HOST` | [`encode_rows`]: the step's header and only HOST's rows | bridge → host |
//! | `skyw/5/R/cmds/HOST` | [`encode_commands`]: HOST's agents' commands that were there when its daemon looked (one or more `CommandMsg`, 128 B each, docs/ipc.md) | host → bridge |
//!
//! Control keys (`skywctl/…`) carry the start request (JSON with its own version
//! field, so that a daemon of another version can answer with a clear refusal), the
//! hand faults and the liveliness tokens of both ends of a run.
//!
//! Every number is little-endian, as on shared memory (docs/ipc.md, "Payloads").

use msgs::ipc::{kind, CommandMsg, RelState, StepHeader, PROTOCOL_VERSION};

/// The root of every data key.
pub const ROOT: &str = "skyw";
/// The root of every control key.
pub const CTL: &str = "skywctl";

/// The key of HOST's estimates rows in run `run`.
pub fn est_key(run: &str, host: &str) -> String {
    format!("{ROOT}/{PROTOCOL_VERSION}/{run}/est/{host}")
}

/// The key of HOST's agents' commands in run `run`.
pub fn cmds_key(run: &str, host: &str) -> String {
    format!("{ROOT}/{PROTOCOL_VERSION}/{run}/cmds/{host}")
}

/// What a relay subscribes to: every data key of every run and version, so that a
/// foreign sample is seen, dropped and counted ([`parse_key`]).
pub const ALL_DATA: &str = "skyw/**";

/// The start request's key (daemon's queryable).
pub fn start_key() -> String {
    format!("{CTL}/start")
}

/// The daemon's "are you there" key (`skywriter check --hosts`).
pub fn hello_key() -> String {
    format!("{CTL}/hello")
}

/// The hand-fault key of `host` in run `run` (daemon's queryable).
pub fn fault_key(run: &str, host: &str) -> String {
    format!("{CTL}/{run}/{host}/fault")
}

/// The key on which `host`'s daemon sends its agents' stderr lines of run `run`, one
/// line a sample (the bridge writes them to the run directory's agents.log).
pub fn log_key(run: &str, host: &str) -> String {
    format!("{CTL}/{run}/{host}/log")
}

/// The key on which `host`'s daemon says that one of its agents of run `run` ended
/// by itself during the run (a signal somebody sent it, a crash): `K HOW`, e.g.
/// `4 signal 15` (the launcher records it as a fault, as for a local agent).
pub fn exit_key(run: &str, host: &str) -> String {
    format!("{CTL}/{run}/{host}/exit")
}

/// `K HOW` of an [`exit_key`] sample, checked: K in `first..=last`, HOW `signal N` or
/// `status N`.
pub fn parse_exit(b: &[u8], first: usize, last: usize) -> Option<(usize, String)> {
    let t = std::str::from_utf8(b).ok()?;
    let f: Vec<&str> = t.split(' ').collect();
    match f.as_slice() {
        [k, how @ ("signal" | "status"), v] if v.parse::<i32>().is_ok() => {
            let k = k
                .parse::<usize>()
                .ok()
                .filter(|k| (first..=last).contains(k))?;
            Some((k, format!("{how} {v}")))
        }
        _ => None,
    }
}

/// At most this many bytes of one log line cross (a longer one is cut).
pub const LOG_LINE_MAX: usize = 2000;

/// One log line as the launcher's side writes it: valid UTF-8 (lossy), no control
/// characters (a tab is a space), at most [`LOG_LINE_MAX`] bytes.
pub fn clean_log_line(b: &[u8]) -> String {
    let t = String::from_utf8_lossy(&b[..b.len().min(LOG_LINE_MAX)]);
    t.chars()
        .map(|c| if c == '\t' { ' ' } else { c })
        .filter(|c| !c.is_control())
        .collect()
}

/// The bridge's liveliness token of run `run` (the daemon ends the run when it goes).
pub fn bridge_token(run: &str) -> String {
    format!("{CTL}/{run}/bridge")
}

/// The liveliness token of `host`'s part of run `run` (the bridge records the host as
/// lost when it goes).
pub fn host_token(run: &str, host: &str) -> String {
    format!("{CTL}/{run}/host/{host}")
}

/// A data key of this run and version.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Key {
    /// Estimates rows for a host.
    Est(String),
    /// Commands of a host's agents.
    Cmds(String),
}

/// Why a sample was not taken: counted per reason by the receiving relay.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Foreign {
    /// Another protocol version.
    Version,
    /// Another run.
    Run,
    /// Not a key of this protocol, or a satellite out of range.
    Key,
    /// The payload's size or contents do not match its key.
    Payload,
}

impl Foreign {
    pub const ALL: [Foreign; 4] = [
        Foreign::Version,
        Foreign::Run,
        Foreign::Key,
        Foreign::Payload,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Foreign::Version => "version",
            Foreign::Run => "run",
            Foreign::Key => "key",
            Foreign::Payload => "payload",
        }
    }
}

/// Parses a data key for run `run` of `n` satellites: the version first, then the run.
pub fn parse_key(key: &str, run: &str) -> Result<Key, Foreign> {
    let mut it = key.split('/');
    if it.next() != Some(ROOT) {
        return Err(Foreign::Key);
    }
    if it.next() != Some(PROTOCOL_VERSION.to_string().as_str()) {
        return Err(Foreign::Version);
    }
    if it.next() != Some(run) {
        return Err(Foreign::Run);
    }
    let k = match (it.next(), it.next(), it.next()) {
        (Some("est"), Some(h), None) if !h.is_empty() => Key::Est(h.to_string()),
        (Some("cmds"), Some(h), None) if !h.is_empty() => Key::Cmds(h.to_string()),
        _ => return Err(Foreign::Key),
    };
    Ok(k)
}

const HEADER: usize = 32;
const ENTRY: usize = 56;
/// Bytes of a command on the wire.
pub const COMMAND: usize = 128;

fn put_header(b: &mut Vec<u8>, h: &StepHeader) {
    b.extend_from_slice(&h.step.to_le_bytes());
    b.extend_from_slice(&h.t.to_le_bytes());
    b.extend_from_slice(&h.t_send_ns.to_le_bytes());
    b.extend_from_slice(&h.n.to_le_bytes());
    b.extend_from_slice(&h.version.to_le_bytes());
}

fn put_entry(b: &mut Vec<u8>, e: &RelState) {
    b.extend_from_slice(&e.sat.to_le_bytes());
    b.extend_from_slice(&e.kind.to_le_bytes());
    for x in e.p.iter().chain(e.v.iter()) {
        b.extend_from_slice(&x.to_le_bytes());
    }
}

fn u32_at(b: &[u8], o: usize) -> u32 {
    u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes"))
}
fn u64_at(b: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"))
}
fn f64_at(b: &[u8], o: usize) -> f64 {
    f64::from_bits(u64_at(b, o))
}

fn header_at(b: &[u8]) -> StepHeader {
    StepHeader {
        step: u64_at(b, 0),
        t: f64_at(b, 8),
        t_send_ns: u64_at(b, 16),
        n: u32_at(b, 24),
        version: u32_at(b, 28),
    }
}

fn entry_at(b: &[u8], o: usize) -> RelState {
    let f = |i: usize| f64_at(b, o + 8 + 8 * i);
    RelState {
        sat: u32_at(b, o),
        kind: u32_at(b, o + 4),
        p: [f(0), f(1), f(2)],
        v: [f(3), f(4), f(5)],
    }
}

/// The rows `first..=last` of an estimates sample of `n` rows, for one host:
/// the header (32 B), `first` and the row count (u32 each), each row's length in
/// entries (u32), then the rows' entries (56 B each). None when a row cannot be
/// found through the sample's index (the world's sample is trusted, but checked).
pub fn encode_rows(
    h: &StepHeader,
    sample: &[RelState],
    first: usize,
    last: usize,
    out: &mut Vec<u8>,
) -> Option<()> {
    let n = h.n as usize;
    out.clear();
    put_header(out, h);
    out.extend_from_slice(&(first as u32).to_le_bytes());
    out.extend_from_slice(&((last + 1 - first) as u32).to_le_bytes());
    let mut rows = Vec::with_capacity(last + 1 - first);
    for k in first..=last {
        let r = msgs::ipc::sample_row(sample, n, k)?;
        out.extend_from_slice(&(r.len() as u32).to_le_bytes());
        rows.push(r);
    }
    for r in rows {
        for e in r {
            put_entry(out, e);
        }
    }
    Some(())
}

/// Rebuilds a whole estimates sample of `n` rows from a host's rows
/// ([`encode_rows`]), for the agents on that host: the index, then rows
/// `first..=last` as received and a single `EMPTY` entry for every other row (an
/// agent reads only its own row, docs/ipc.md). Checks the sizes against the host's
/// range `first..=last` and `n`, and that entry 0 of each row names its satellite;
/// Err([`Foreign::Payload`]) otherwise (the agents check the values).
pub fn decode_rows(
    b: &[u8],
    n: usize,
    first: usize,
    last: usize,
) -> Result<(StepHeader, Vec<RelState>), Foreign> {
    let bad = Err(Foreign::Payload);
    if b.len() < HEADER + 8 {
        return bad;
    }
    let h = header_at(b);
    if h.version != PROTOCOL_VERSION {
        return Err(Foreign::Version);
    }
    let (f, m) = (u32_at(b, HEADER) as usize, u32_at(b, HEADER + 4) as usize);
    if h.n as usize != n || f != first || last >= n || m != last + 1 - first {
        return bad;
    }
    let lens_at = HEADER + 8;
    if b.len() < lens_at + 4 * m {
        return bad;
    }
    let lens: Vec<usize> = (0..m)
        .map(|i| u32_at(b, lens_at + 4 * i) as usize)
        .collect();
    let total: usize = lens.iter().sum();
    if lens.iter().any(|&l| l == 0 || l > n) || b.len() != lens_at + 4 * m + ENTRY * total {
        return bad;
    }
    let mut out = Vec::with_capacity(n + (n - m) + total);
    out.resize(n, RelState::default());
    let mut at = lens_at + 4 * m;
    for k in 0..n {
        out[k] = RelState {
            sat: out.len() as u32,
            kind: kind::ROW,
            ..Default::default()
        };
        if (first..=last).contains(&k) {
            let l = lens[k - first];
            let row0 = entry_at(b, at);
            if row0.sat as usize != k {
                return bad;
            }
            for j in 0..l {
                out.push(entry_at(b, at + ENTRY * j));
            }
            at += ENTRY * l;
        } else {
            out.push(RelState {
                sat: k as u32,
                kind: kind::EMPTY,
                ..Default::default()
            });
        }
    }
    Ok((h, out))
}

/// A command's 128 bytes (docs/ipc.md, `CommandMsg`).
pub fn encode_command(c: &CommandMsg) -> [u8; COMMAND] {
    let mut b = Vec::with_capacity(COMMAND);
    b.extend_from_slice(&c.step.to_le_bytes());
    b.extend_from_slice(&c.sat.to_le_bytes());
    b.extend_from_slice(&c.averaged.to_le_bytes());
    for x in c.force {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.extend_from_slice(&c.theta.to_le_bytes());
    b.extend_from_slice(&c.phi.to_le_bytes());
    for x in c.u {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.extend_from_slice(&c.k.to_le_bytes());
    b.extend_from_slice(&c.t_world_send_ns.to_le_bytes());
    b.extend_from_slice(&c.t_agent_recv_ns.to_le_bytes());
    b.extend_from_slice(&c.t_agent_send_ns.to_le_bytes());
    for x in [
        c.rejected_estimates,
        c.rejected_heartbeats,
        c.show_site,
        c.reserved,
    ] {
        b.extend_from_slice(&x.to_le_bytes());
    }
    b.try_into().expect("128 bytes")
}

/// A command back from its bytes, for satellite `k` (the key's): Err when the size is
/// not 128 or the command names another satellite.
pub fn decode_command(b: &[u8], k: usize) -> Result<CommandMsg, Foreign> {
    if b.len() != COMMAND {
        return Err(Foreign::Payload);
    }
    let v3 = |o: usize| [f64_at(b, o), f64_at(b, o + 8), f64_at(b, o + 16)];
    let c = CommandMsg {
        step: u64_at(b, 0),
        sat: u32_at(b, 8),
        averaged: u32_at(b, 12),
        force: v3(16),
        theta: f64_at(b, 40),
        phi: f64_at(b, 48),
        u: v3(56),
        k: f64_at(b, 80),
        t_world_send_ns: u64_at(b, 88),
        t_agent_recv_ns: u64_at(b, 96),
        t_agent_send_ns: u64_at(b, 104),
        rejected_estimates: u32_at(b, 112),
        rejected_heartbeats: u32_at(b, 116),
        show_site: u32_at(b, 120),
        reserved: u32_at(b, 124),
    };
    if c.sat as usize != k {
        return Err(Foreign::Payload);
    }
    Ok(c)
}

/// Commands of one host, as many as its daemon found at once: their count (u32), then
/// each command's 128 bytes ([`encode_command`]).
pub fn encode_commands(cs: &[CommandMsg], out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&(cs.len() as u32).to_le_bytes());
    for c in cs {
        out.extend_from_slice(&encode_command(c));
    }
}

/// The commands of an [`encode_commands`] payload from the host that runs satellites
/// `first..=last`: Err([`Foreign::Payload`]) when the size does not match the count,
/// the count is 0, or a command names a satellite outside the range (the world checks
/// the values).
pub fn decode_commands(b: &[u8], first: usize, last: usize) -> Result<Vec<CommandMsg>, Foreign> {
    if b.len() < 4 {
        return Err(Foreign::Payload);
    }
    let m = u32_at(b, 0) as usize;
    if m == 0 || m.checked_mul(COMMAND) != Some(b.len() - 4) {
        return Err(Foreign::Payload);
    }
    b[4..]
        .chunks_exact(COMMAND)
        .map(|c| {
            let k = u32_at(c, 8) as usize;
            if (first..=last).contains(&k) {
                decode_command(c, k)
            } else {
                Err(Foreign::Payload)
            }
        })
        .collect()
}

/// Counters of what a relay dropped, by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Dropped(pub [u64; 4]);

impl Dropped {
    pub fn add(&mut self, f: Foreign) -> u64 {
        let i = Foreign::ALL.iter().position(|x| *x == f).unwrap_or(0);
        self.0[i] += 1;
        self.0[i]
    }
    pub fn total(&self) -> u64 {
        self.0.iter().sum()
    }
    /// `{"total": …, "by_reason": {"version": …, "run": …, "key": …, "payload": …}}`.
    pub fn json(&self) -> serde_json::Value {
        let mut by = serde_json::Map::new();
        for (i, f) in Foreign::ALL.iter().enumerate() {
            by.insert(f.as_str().into(), self.0[i].into());
        }
        serde_json::json!({"total": self.total(), "by_reason": by})
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exit_report_names_one_of_the_hosts_satellites() {
        assert_eq!(
            parse_exit(b"4 signal 15", 3, 5),
            Some((4, "signal 15".into()))
        );
        assert_eq!(
            parse_exit(b"5 status 3", 3, 5),
            Some((5, "status 3".into()))
        );
        for bad in [
            &b"2 signal 15"[..],
            b"6 signal 9",
            b"4 signal x",
            b"4 boom 1",
            b"4 signal 9 x",
            b"\xff",
        ] {
            assert_eq!(parse_exit(bad, 3, 5), None, "{bad:?}");
        }
    }

    #[test]
    fn a_log_line_arrives_as_one_printable_line() {
        assert_eq!(
            clean_log_line(b"skywriter-agent 4: ended by signal 15"),
            "skywriter-agent 4: ended by signal 15"
        );
        // Another line smuggled in, terminal escapes, a tab, invalid UTF-8.
        assert_eq!(
            clean_log_line(b"a\nlost b\x1b[2J\tc\xff"),
            "alost b[2J c\u{fffd}"
        );
        assert_eq!(clean_log_line(&[b'x'; 5000]).len(), LOG_LINE_MAX);
    }
    use msgs::ipc::{encode_sample, sample_len, RowOut};
    use msgs::types::Estimate;
    use msgs::Peer;

    fn est(sat: usize, peers: &[usize]) -> Estimate {
        use model::frames::{Cartesian, Relative};
        use model::V3;
        Estimate {
            step: 9,
            t: 540.0,
            sat,
            own: Cartesian::new(
                V3::new(6.7e6, sat as f64, 0.1 + 0.2),
                V3::new(-0.0, 7.7e3, 1e-300),
            ),
            peers: peers
                .iter()
                .map(|&j| Peer {
                    sat: j,
                    rel: Relative {
                        p: V3::new(j as f64, -1.0 / 3.0, 2.0),
                        v: V3::new(1e-3, 0.0, f64::MIN_POSITIVE),
                    },
                })
                .collect(),
        }
    }

    fn header(n: usize) -> StepHeader {
        StepHeader {
            step: 9,
            t: 540.0,
            t_send_ns: 123_456_789,
            n: n as u32,
            version: PROTOCOL_VERSION,
        }
    }

    /// A host's rows survive the wire bit for bit and land in a sample the agents'
    /// own reader (`msgs::ipc::sample_row`) reads as the world's.
    #[test]
    fn a_hosts_rows_cross_the_wire_bit_for_bit() {
        let es = [est(0, &[1, 3]), est(1, &[]), est(3, &[0, 1, 2])];
        let rows = [
            RowOut::Estimate(&es[0]),
            RowOut::Estimate(&es[1]),
            RowOut::Nothing(2),
            RowOut::Estimate(&es[2]),
        ];
        let mut sample = vec![RelState::default(); sample_len(&rows)];
        encode_sample(&rows, |j, e| sample[j] = e);
        let h = header(4);
        let mut b = Vec::new();
        encode_rows(&h, &sample, 1, 3, &mut b).unwrap();
        // Only rows 1..=3 travel: 1 + 1 + 4 entries, not the 4 + 9 of the sample.
        assert_eq!(b.len(), 32 + 8 + 3 * 4 + 6 * 56);
        let (h2, back) = decode_rows(&b, 4, 1, 3).unwrap();
        assert_eq!(h2, h);
        for k in 1..=3 {
            let a = msgs::ipc::sample_row(&sample, 4, k).unwrap();
            let c = msgs::ipc::sample_row(&back, 4, k).unwrap();
            assert_eq!(a.len(), c.len());
            for (x, y) in a.iter().zip(c) {
                assert_eq!((x.sat, x.kind), (y.sat, y.kind));
                for (p, q) in x.p.iter().chain(&x.v).zip(y.p.iter().chain(&y.v)) {
                    assert_eq!(p.to_bits(), q.to_bits());
                }
            }
        }
        // Row 0 is not this host's: an empty placeholder naming its satellite.
        let r0 = msgs::ipc::sample_row(&back, 4, 0).unwrap();
        assert_eq!((r0.len(), r0[0].sat, r0[0].kind), (1, 0, kind::EMPTY));
        // Another range, size or version is refused.
        assert_eq!(decode_rows(&b, 4, 0, 3).unwrap_err(), Foreign::Payload);
        assert_eq!(decode_rows(&b, 5, 1, 3).unwrap_err(), Foreign::Payload);
        assert_eq!(
            decode_rows(&b[..b.len() - 1], 4, 1, 3).unwrap_err(),
            Foreign::Payload
        );
        let mut v = b.clone();
        v[28] = 3;
        assert_eq!(decode_rows(&v, 4, 1, 3).unwrap_err(), Foreign::Version);
        let mut v = b.clone();
        v[32 + 8 + 12] = 2; // row 1's entry 0 claims satellite 2
        assert_eq!(decode_rows(&v, 4, 1, 3).unwrap_err(), Foreign::Payload);
    }

    #[test]
    fn commands_cross_the_wire_bit_for_bit() {
        let c = CommandMsg {
            step: 17,
            sat: 5,
            averaged: 57,
            force: [1e-7, -0.0, 0.1 + 0.2],
            theta: 0.907,
            phi: -1.0,
            u: [f64::MIN_POSITIVE, 2.0, 3.0],
            k: 1.19e-5,
            t_world_send_ns: 1,
            t_agent_recv_ns: 2,
            t_agent_send_ns: u64::MAX,
            rejected_estimates: 7,
            rejected_heartbeats: 8,
            show_site: 4,
            reserved: 0,
        };
        let b = encode_command(&c);
        let d = decode_command(&b, 5).unwrap();
        assert_eq!(d, c);
        assert_eq!(d.force[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(decode_command(&b, 4).unwrap_err(), Foreign::Payload);
        assert_eq!(decode_command(&b[..127], 5).unwrap_err(), Foreign::Payload);
    }

    /// A host's commands travel together and come back bit for bit; a batch whose
    /// size does not match its count, an empty one, or one with a command of a
    /// satellite outside the host's range is refused whole.
    #[test]
    fn a_hosts_commands_cross_together_and_only_its_own() {
        let c = |sat: u32, step: u64| CommandMsg {
            step,
            sat,
            force: [1e-7 * sat as f64, -0.0, 0.1 + 0.2],
            t_agent_send_ns: u64::MAX - sat as u64,
            ..Default::default()
        };
        let cs = [c(3, 9), c(5, 9), c(3, 8)];
        let mut b = Vec::new();
        encode_commands(&cs, &mut b);
        assert_eq!(b.len(), 4 + 3 * COMMAND);
        assert_eq!(decode_commands(&b, 3, 5).unwrap(), cs.to_vec());
        // Satellite 5 is not on a host of 3–4, 3 not on one of 4–5.
        assert_eq!(decode_commands(&b, 3, 4).unwrap_err(), Foreign::Payload);
        assert_eq!(decode_commands(&b, 4, 5).unwrap_err(), Foreign::Payload);
        assert_eq!(
            decode_commands(&b[..b.len() - 1], 3, 5).unwrap_err(),
            Foreign::Payload
        );
        let mut v = b.clone();
        v[0] = 2; // claims 2, carries 3
        assert_eq!(decode_commands(&v, 3, 5).unwrap_err(), Foreign::Payload);
        encode_commands(&[], &mut v);
        assert_eq!(v, [0, 0, 0, 0]);
        assert_eq!(decode_commands(&v, 3, 5).unwrap_err(), Foreign::Payload);
        assert_eq!(
            decode_commands(&[1, 0], 3, 5).unwrap_err(),
            Foreign::Payload
        );
    }

    #[test]
    fn keys_of_another_run_or_version_are_told_apart() {
        let r = "skyw-1-0000abcd";
        assert_eq!(parse_key(&est_key(r, "b"), r), Ok(Key::Est("b".into())));
        assert_eq!(parse_key(&cmds_key(r, "b"), r), Ok(Key::Cmds("b".into())));
        assert_eq!(
            parse_key(&cmds_key("skyw-2-0000abcd", "b"), r),
            Err(Foreign::Run)
        );
        let old = format!("skyw/3/{r}/cmds/b");
        assert_eq!(parse_key(&old, r), Err(Foreign::Version));
        assert_eq!(
            parse_key(&format!("skyw/{PROTOCOL_VERSION}/{r}/cmds"), r),
            Err(Foreign::Key)
        );
        assert_eq!(
            parse_key(&format!("skyw/{PROTOCOL_VERSION}/{r}/cmd/1"), r),
            Err(Foreign::Key)
        );
        assert_eq!(
            parse_key(&format!("skyw/{PROTOCOL_VERSION}/{r}/x"), r),
            Err(Foreign::Key)
        );
        let mut d = Dropped::default();
        d.add(Foreign::Run);
        d.add(Foreign::Run);
        assert_eq!(d.json()["by_reason"]["run"], 2);
    }
}
