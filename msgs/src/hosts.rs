//! `skywriter run … --hosts HOSTS.toml`: which satellites run on which other machine
//! (docs/multihost.md). Pure parsing and checking; the relay (crate `relay`) carries
//! the run to the hosts, the launcher only reads the placement.
//!
//! ```toml
//! [[host]]
//! name = "b"                      # optional: host-1, host-2, … in file order
//! connect = "tcp/192.0.2.7:7447"  # the Zenoh endpoint its `skywriter host --listen` gives
//! satellites = [29, 57]           # first and last, inclusive
//! ```
//!
//! and optionally, before the first `[[host]]`, `zenoh_config = "FILE"` (JSON5) for
//! the launcher's end of the links (TLS, access control).
//!
//! Satellites not listed run on the launcher's machine as without `--hosts`.

use serde::Deserialize;
use std::path::Path;

/// One `[[host]]` entry, checked.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Host {
    pub name: String,
    /// A Zenoh endpoint `tcp/ADDR:PORT` or `tls/ADDR:PORT`.
    pub connect: String,
    /// First and last satellite, inclusive.
    pub first: usize,
    pub last: usize,
}

impl Host {
    /// Whether satellite `k` runs on this host.
    pub fn has(&self, k: usize) -> bool {
        (self.first..=self.last).contains(&k)
    }

    /// The satellites of this host, ascending.
    pub fn sats(&self) -> std::ops::RangeInclusive<usize> {
        self.first..=self.last
    }
}

/// The placement of a run: the hosts and, for every satellite, its host (None: local).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Placement {
    pub hosts: Vec<Host>,
    /// `zenoh_config`: a Zenoh configuration file (JSON5) for the launcher's end of
    /// the links, e.g. with TLS and access control (docs/multihost.md); relative to
    /// the hosts file.
    pub zenoh_config: Option<std::path::PathBuf>,
    /// `where_[k]`: index into `hosts` of satellite k's host, None when local.
    pub where_: Vec<Option<usize>>,
}

impl Placement {
    /// Satellite k's host name, `"local"` for the launcher's machine.
    pub fn host_name(&self, k: usize) -> &str {
        match self.where_.get(k).copied().flatten() {
            Some(h) => &self.hosts[h].name,
            None => LOCAL,
        }
    }

    /// Whether satellite k runs on another host.
    pub fn remote(&self, k: usize) -> bool {
        self.where_.get(k).copied().flatten().is_some()
    }

    /// The satellites run on the launcher's machine.
    pub fn local_sats(&self) -> Vec<usize> {
        (0..self.where_.len())
            .filter(|&k| !self.remote(k))
            .collect()
    }
}

/// The name of the launcher's machine in `pids.json` and `check --hosts`.
pub const LOCAL: &str = "local";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    zenoh_config: Option<String>,
    #[serde(default)]
    host: Vec<RawHost>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHost {
    name: Option<String>,
    connect: String,
    satellites: [i64; 2],
}

/// Checks an endpoint: `tcp/` or `tls/`, then `HOST:PORT` with a port 1–65535.
pub fn check_endpoint(e: &str) -> Result<(), String> {
    let rest = e
        .strip_prefix("tcp/")
        .or_else(|| e.strip_prefix("tls/"))
        .ok_or_else(|| format!("{e:?}: an endpoint is tcp/ADDR:PORT or tls/ADDR:PORT"))?;
    let (addr, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| format!("{e:?}: no :PORT"))?;
    if addr.is_empty() {
        return Err(format!("{e:?}: no address before :PORT"));
    }
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(format!("{e:?}: port {port:?} is not 1–65535")),
    }
}

/// Reads and checks a hosts file for a run of `n` satellites.
pub fn read(path: &Path, n: usize) -> Result<Placement, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut p = parse(&text, n).map_err(|e| format!("{}: {e}", path.display()))?;
    if let Some(z) = &mut p.zenoh_config {
        if z.is_relative() {
            *z = path.parent().unwrap_or(Path::new(".")).join(&*z);
        }
        if !z.is_file() {
            return Err(format!(
                "{}: zenoh_config {}: no such file",
                path.display(),
                z.display()
            ));
        }
    }
    Ok(p)
}

/// Parses and checks a hosts file's text for a run of `n` satellites: every key known,
/// every endpoint well-formed, names distinct (letters, digits, `-`, `_`), satellite
/// ranges inside 0..n and disjoint.
pub fn parse(text: &str, n: usize) -> Result<Placement, String> {
    let f: File = toml::from_str(text).map_err(|e| e.to_string())?;
    if f.host.is_empty() {
        return Err("no [[host]] entry".into());
    }
    let mut hosts = Vec::new();
    let mut where_ = vec![None; n];
    for (i, h) in f.host.into_iter().enumerate() {
        let name = h.name.unwrap_or_else(|| format!("host-{}", i + 1));
        let key = format!("host[{i}]");
        if name.is_empty()
            || name.len() > 32
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(format!(
                "{key}.name {name:?}: 1–32 letters, digits, '-' or '_'"
            ));
        }
        if name == LOCAL || hosts.iter().any(|x: &Host| x.name == name) {
            return Err(format!("{key}.name {name:?}: already taken"));
        }
        check_endpoint(&h.connect).map_err(|e| format!("{key}.connect: {e}"))?;
        let [a, b] = h.satellites;
        if a < 0 || b < a || b as usize >= n {
            return Err(format!(
                "{key}.satellites [{a}, {b}]: must be [first, last] with 0 ≤ first ≤ last < {n} (the run's satellites)"
            ));
        }
        let (a, b) = (a as usize, b as usize);
        for (k, w) in where_.iter_mut().enumerate().take(b + 1).skip(a) {
            if let Some(o) = *w {
                let other: &Host = &hosts[o];
                return Err(format!(
                    "{key}.satellites [{a}, {b}]: satellite {k} is already on {}",
                    other.name
                ));
            }
            *w = Some(i);
        }
        hosts.push(Host {
            name,
            connect: h.connect,
            first: a,
            last: b,
        });
    }
    Ok(Placement {
        hosts,
        where_,
        zenoh_config: f.zenoh_config.map(std::path::PathBuf::from),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_placement_names_every_satellites_host() {
        let p = parse(
            "[[host]]\nconnect = \"tcp/10.0.0.2:7447\"\nsatellites = [2, 3]\n\
             [[host]]\nname = \"lab\"\nconnect = \"tls/lab.example:7448\"\nsatellites = [5, 5]\n",
            6,
        )
        .unwrap();
        let names: Vec<&str> = (0..6).map(|k| p.host_name(k)).collect();
        assert_eq!(
            names,
            ["local", "local", "host-1", "host-1", "local", "lab"]
        );
        assert_eq!(p.local_sats(), [0, 1, 4]);
        assert!(p.hosts[1].has(5) && !p.hosts[0].has(4));
    }

    #[test]
    fn bad_files_name_the_key_and_the_problem() {
        let cases = [
            ("", "no [[host]]"),
            (
                "[[host]]\nconnect = \"udp/1.2.3.4:1\"\nsatellites = [0, 1]\n",
                "host[0].connect",
            ),
            (
                "[[host]]\nconnect = \"tcp/1.2.3.4:0\"\nsatellites = [0, 1]\n",
                "port",
            ),
            (
                "[[host]]\nconnect = \"tcp/1.2.3.4:9\"\nsatellites = [3, 6]\n",
                "host[0].satellites [3, 6]",
            ),
            (
                "[[host]]\nconnect = \"tcp/1.2.3.4:9\"\nsatellites = [2, 1]\n",
                "host[0].satellites",
            ),
            (
                "[[host]]\nconnect = \"tcp/a:9\"\nsatellites = [0, 2]\n\
                 [[host]]\nconnect = \"tcp/b:9\"\nsatellites = [2, 3]\n",
                "satellite 2 is already on host-1",
            ),
            (
                "[[host]]\nname = \"local\"\nconnect = \"tcp/a:9\"\nsatellites = [0, 0]\n",
                "already taken",
            ),
            (
                "[[host]]\nconnect = \"tcp/a:9\"\nsatellites = [0, 0]\nport = 3\n",
                "unknown field",
            ),
        ];
        for (text, want) in cases {
            let e = parse(text, 6).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
