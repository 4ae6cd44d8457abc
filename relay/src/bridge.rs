//! The launcher's end of a run across machines (`skywriter run … --hosts`): one
//! process on the world's machine that stands in for every remote agent. For each
//! remote satellite k it has the four ports named `agent-k` that the world's start-up
//! gate counts (estimates subscriber and listener, commands publisher and notifier);
//! the launcher names this process's pid for k (`agent K PID`), so the world pins
//! k's commands to the bridge's publisher `agent-k` — nothing in the world or the
//! agents changes (docs/ipc.md, "Who may write").
//!
//! Per step it sends each host only its agents' rows of the estimates sample
//! (`wire::encode_rows`) as soon as the world's wake-up word says the sample is there,
//! and publishes the commands that come back (`wire::decode_commands`: as many as the
//! host's daemon had at once).
//!
//! The publisher `agent-k` exists only while remote agent k runs: it goes when the
//! agent is killed (a fault) or its host is lost, so that the world's dead-node check
//! finds k gone as it finds a dead local agent (no deadline waited for it after a
//! scheduled kill, one after an unannounced death), and a new one is made when the
//! agent is restarted (the launcher names the bridge for k again: the world pins it).
//!
//! With the launcher it speaks lines: on stdout `host NAME ready K:PID,…`, `ready`,
//! `lost NAME` (its liveliness token went: killed, or the link cut), `log NAME LINE`
//! (a line of a remote agent's stderr), `exited K HOW` (remote agent K ended by itself,
//! e.g. `signal 15`), `answer ID TEXT`
//! and at the end `stats JSON`; on stdin `fault ID OP K`, `restart-host ID NAME`,
//! `end`.

use crate::daemon::{publisher, StartRequest};
use crate::events::Teller;
use crate::procs;
use crate::trace::Trace;
use crate::wire::{self, Dropped, Foreign, Key};
use msgs::hosts::Placement;
use msgs::ipc::{self, kind, RunId, PROTOCOL_VERSION};
use msgs::wake::Wake;
use serde_json::{json, Value};
use std::io::BufRead;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::Duration;
use zenoh::{Session, Wait};

/// One host's link.
struct Link {
    name: String,
    first: usize,
    last: usize,
    sess: Session,
    /// Its part of the run is up (false once its token went, until a restart).
    alive: AtomicBool,
    /// Estimates bytes and samples sent to it.
    bytes: AtomicU64,
    samples: AtomicU64,
    /// Commands that came from it (payload bytes, Zenoh samples, commands).
    cmd_in_bytes: AtomicU64,
    cmd_in_samples: AtomicU64,
    cmd_in_commands: AtomicU64,
    /// Samples on its link that were not this run's, by reason.
    dropped: Mutex<Dropped>,
    /// Times its part was lost.
    lost: AtomicU64,
}

/// What a host's commands relay ([`host_in`]) is woken by.
enum In {
    /// A Zenoh sample on the host's link: its key, payload and arrival (ns, for the
    /// trace).
    Sample(String, Vec<u8>, u64),
    /// Make (true) or drop (false) the publisher `agent-k` of remote satellite k; the
    /// answer once done.
    Ports(usize, bool, Option<mpsc::Sender<Result<(), String>>>),
}

/// Asks a host's commands relay to make or drop the publishers of `sats`; waits
/// until it has.
fn ports(
    tx: &mpsc::Sender<In>,
    sats: std::ops::RangeInclusive<usize>,
    up: bool,
) -> Result<(), String> {
    for k in sats {
        let (rtx, rrx) = mpsc::channel();
        tx.send(In::Ports(k, up, Some(rtx)))
            .map_err(|_| "the commands relay has ended".to_string())?;
        rrx.recv_timeout(Duration::from_secs(10))
            .map_err(|_| "the commands relay did not answer".to_string())??;
    }
    Ok(())
}

fn say(line: &str) {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{line}");
    let _ = o.flush();
}

/// Asks a host's daemon to start its part; the agents' pids.
fn start(link: &Link, run: &RunId, scenario: &str) -> Result<Vec<(usize, u32)>, String> {
    let req = StartRequest {
        version: PROTOCOL_VERSION,
        run: run.as_str().to_string(),
        host: link.name.clone(),
        first: link.first,
        last: link.last,
        scenario: scenario.to_string(),
    };
    let body = serde_json::to_string(&req).map_err(|e| e.to_string())?;
    let replies = link
        .sess
        .get(wire::start_key())
        .payload(body)
        .timeout(Duration::from_secs(120))
        .wait()
        .map_err(|e| format!("{}: start request: {e}", link.name))?;
    match replies.recv() {
        Ok(r) => match r.result() {
            Ok(s) => {
                let v: Value = serde_json::from_slice(&s.payload().to_bytes())
                    .map_err(|e| format!("{}: its answer: {e}", link.name))?;
                let pids = v["pids"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|p| Some((p[0].as_u64()? as usize, p[1].as_u64()? as u32)))
                            .collect()
                    })
                    .unwrap_or_default();
                Ok(pids)
            }
            Err(e) => Err(format!(
                "{} refused the run: {}",
                link.name,
                String::from_utf8_lossy(&e.payload().to_bytes())
            )),
        },
        Err(_) => Err(format!(
            "{}: no daemon answered (is `skywriter host --listen …` running there?)",
            link.name
        )),
    }
}

fn pid_list(p: &[(usize, u32)]) -> String {
    p.iter()
        .map(|(k, pid)| format!("{k}:{pid}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Runs the bridge until `end`, stdin's end, or SIGTERM.
pub fn run(
    run_id: &str,
    scenario: &Path,
    hosts: &Path,
    world_pid: Option<u32>,
) -> Result<(), String> {
    procs::catch_termination();
    ipc::quiet_logs();
    let run = RunId::new(run_id)?;
    let s = msgs::Scenario::from_file(scenario, &[]).map_err(|e| e.to_string())?;
    let n = s.satellites().map_err(|e| e.to_string())?;
    let scen_text = std::fs::read_to_string(scenario).map_err(|e| e.to_string())?;
    let place: Placement = msgs::hosts::read(hosts, n)?;
    let mut links = Vec::new();
    for h in &place.hosts {
        let sess = crate::zconf::connect(&h.connect, place.zenoh_config.as_deref())
            .map_err(|e| format!("{}: {e}", h.name))?;
        links.push(Arc::new(Link {
            name: h.name.clone(),
            first: h.first,
            last: h.last,
            sess,
            alive: AtomicBool::new(false),
            bytes: AtomicU64::new(0),
            samples: AtomicU64::new(0),
            cmd_in_bytes: AtomicU64::new(0),
            cmd_in_samples: AtomicU64::new(0),
            cmd_in_commands: AtomicU64::new(0),
            dropped: Mutex::new(Dropped::default()),
            lost: AtomicU64::new(0),
        }));
    }
    let links: Arc<Vec<Arc<Link>>> = Arc::new(links);
    // The remote agents' stderr lines, for the run directory's agents.log.
    let mut logs = Vec::new();
    for l in links.iter() {
        let name = l.name.clone();
        logs.push(
            l.sess
                .declare_subscriber(wire::log_key(run.as_str(), &l.name))
                .callback(move |smp| {
                    let line = wire::clean_log_line(&smp.payload().to_bytes());
                    say(&format!("log {name} {line}"));
                })
                .wait()
                .map_err(|e| format!("{}: log subscriber: {e}", l.name))?,
        );
    }
    let mut tokens = Vec::new();
    for l in links.iter() {
        tokens.push(
            l.sess
                .liveliness()
                .declare_token(wire::bridge_token(run.as_str()))
                .wait()
                .map_err(|e| format!("{}: liveliness token: {e}", l.name))?,
        );
    }
    // Start every host's part (in parallel: each waits for its agents).
    let starts: Vec<_> = links
        .iter()
        .map(|l| {
            let (l, r, t) = (l.clone(), run.clone(), scen_text.clone());
            std::thread::spawn(move || start(&l, &r, &t))
        })
        .collect();
    for (l, h) in links.iter().zip(starts) {
        let pids = h.join().map_err(|_| "internal: start thread")??;
        l.alive.store(true, Ordering::SeqCst);
        say(&format!("host {} ready {}", l.name, pid_list(&pids)));
    }
    let ended = Arc::new(AtomicBool::new(false));
    // Each host's commands relay's channel (Zenoh samples, ports to make or drop).
    let (in_tx, in_rx): (Vec<_>, Vec<_>) = links.iter().map(|_| mpsc::channel::<In>()).unzip();
    let mut watchers = Vec::new();
    for (l, tx) in links.iter().zip(&in_tx) {
        // An agent of the host that ended by itself: gone for the world, as a kill.
        let (name, first, last, tx2) = (l.name.clone(), l.first, l.last, tx.clone());
        watchers.push(
            l.sess
                .declare_subscriber(wire::exit_key(run.as_str(), &l.name))
                .callback(move |smp| {
                    match wire::parse_exit(&smp.payload().to_bytes(), first, last) {
                        Some((k, how)) => {
                            let _ = tx2.send(In::Ports(k, false, None));
                            say(&format!("exited {k} {how}"));
                        }
                        None => {
                            eprintln!("skywriter-relay: {name}: dropped a malformed exit report")
                        }
                    }
                })
                .wait()
                .map_err(|e| format!("{}: exit reports: {e}", l.name))?,
        );
        let (l2, e2, tx) = (l.clone(), ended.clone(), tx.clone());
        watchers.push(
            l.sess
                .liveliness()
                .declare_subscriber(wire::host_token(run.as_str(), &l.name))
                .callback(move |smp| {
                    if smp.kind() == zenoh::sample::SampleKind::Delete
                        && !e2.load(Ordering::SeqCst)
                        && l2.alive.swap(false, Ordering::SeqCst)
                    {
                        l2.lost.fetch_add(1, Ordering::SeqCst);
                        // Its agents are gone for the world too (no answer awaited:
                        // this is Zenoh's callback).
                        for k in l2.first..=l2.last {
                            let _ = tx.send(In::Ports(k, false, None));
                        }
                        say(&format!("lost {}", l2.name));
                    }
                })
                .wait()
                .map_err(|e| format!("{}: liveliness: {e}", l.name))?,
        );
    }

    let stop = Arc::new(AtomicBool::new(false));
    let mut threads = Vec::new();
    // Each host's commands into the world's iceoryx2 (ports ready before `ready`).
    let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
    for (hi, rx) in in_rx.into_iter().enumerate() {
        let (run, links, stop, tx) = (run.clone(), links.clone(), stop.clone(), ready_tx.clone());
        let me = in_tx[hi].clone();
        threads.push(std::thread::spawn(move || {
            if let Err(e) = host_in(&run, n, hi, &links, &stop, &tx, me, rx) {
                let _ = tx.send(Err(e.clone()));
                eprintln!("skywriter-relay: {}: {e}", links[hi].name);
            }
        }));
    }
    {
        let (run, links, stop, tx, ended) = (
            run.clone(),
            links.clone(),
            stop.clone(),
            ready_tx.clone(),
            ended.clone(),
        );
        threads.push(std::thread::spawn(move || {
            if let Err(e) = estimates_out(&run, n, world_pid, &links, &stop, &ended, &tx) {
                let _ = tx.send(Err(e.clone()));
                eprintln!("skywriter-relay: estimates: {e}");
            }
        }));
    }
    let mut want = links.len() + 1;
    drop(ready_tx);
    while want > 0 {
        match ready_rx.recv() {
            Ok(Ok(())) => want -= 1,
            Ok(Err(e)) => return Err(e),
            Err(_) => return Err("internal: a relay thread ended while starting".into()),
        }
    }
    say("ready");

    // The launcher's requests, until `end` or stdin's end (the launcher is gone).
    let (line_tx, line_rx) = mpsc::channel::<String>();
    std::thread::spawn(move || {
        for l in std::io::stdin().lock().lines() {
            match l {
                Ok(l) => {
                    if line_tx.send(l).is_err() {
                        return;
                    }
                }
                Err(_) => return,
            }
        }
    });
    loop {
        if procs::stopping() {
            break;
        }
        let line = match line_rx.recv_timeout(Duration::from_millis(200)) {
            Ok(l) => l,
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(_) => break,
        };
        let f: Vec<&str> = line.split_whitespace().collect();
        match f.as_slice() {
            ["end"] => break,
            ["fault", id, op, k] => {
                let a = match k.parse::<usize>().ok().and_then(|k| {
                    links
                        .iter()
                        .position(|l| (l.first..=l.last).contains(&k))
                        .map(|h| (h, k))
                }) {
                    Some((h, k)) => {
                        let l = &links[h];
                        let a = ask(
                            &l.sess,
                            &wire::fault_key(run.as_str(), &l.name),
                            &format!("{op} {k}"),
                        );
                        // A killed agent's publisher goes, a restarted one's comes.
                        let up = match *op {
                            "kill" => Some(false),
                            "restart" => Some(true),
                            _ => None,
                        };
                        match up {
                            Some(up) if a == "ok" || a.starts_with("ok ") => {
                                match ports(&in_tx[h], k..=k, up) {
                                    Ok(()) => a,
                                    Err(e) => format!("err {op} {k}: {a}, but {e}"),
                                }
                            }
                            _ => a,
                        }
                    }
                    None => format!("err satellite {k} is not on another host"),
                };
                say(&format!("answer {id} {a}"));
            }
            ["restart-host", id, name] => {
                let a = match links.iter().find(|l| l.name == *name) {
                    Some(l) if l.alive.load(Ordering::SeqCst) => {
                        format!("err {name} is running its part of the run")
                    }
                    Some(l) => match reconnected(l)
                        .and_then(|()| start(l, &run, &scen_text))
                        .and_then(|pids| {
                            let h = links.iter().position(|o| o.name == l.name).unwrap_or(0);
                            ports(&in_tx[h], l.first..=l.last, true).map(|()| pids)
                        }) {
                        Ok(pids) => {
                            l.alive.store(true, Ordering::SeqCst);
                            say(&format!("host {} ready {}", l.name, pid_list(&pids)));
                            "ok".to_string()
                        }
                        Err(e) => format!("err {e}"),
                    },
                    None => format!("err no host named {name}"),
                };
                say(&format!("answer {id} {a}"));
            }
            _ => say(&format!("answer 0 err unknown request {line:?}")),
        }
    }
    ended.store(true, Ordering::SeqCst);
    stop.store(true, Ordering::SeqCst);
    for t in threads {
        let _ = t.join();
    }
    let per_host: Vec<Value> = links
        .iter()
        .map(|l| {
            let samples = l.samples.load(Ordering::SeqCst);
            let bytes = l.bytes.load(Ordering::SeqCst);
            let per_step = |b: u64| {
                if samples > 0 {
                    b as f64 / samples as f64
                } else {
                    0.0
                }
            };
            let cmd_in = l.cmd_in_bytes.load(Ordering::SeqCst);
            json!({
                "host": l.name,
                "satellites": [l.first, l.last],
                "estimates_samples": samples,
                "estimates_bytes": bytes,
                "estimates_bytes_per_step": per_step(bytes),
                "commands_in_samples": l.cmd_in_samples.load(Ordering::SeqCst),
                "commands_in_commands": l.cmd_in_commands.load(Ordering::SeqCst),
                "commands_in_bytes": cmd_in,
                "commands_in_bytes_per_step": per_step(cmd_in),
                "lost": l.lost.load(Ordering::SeqCst),
                "dropped": l.dropped.lock().map(|d| d.json()).unwrap_or(Value::Null),
            })
        })
        .collect();
    say(&format!(
        "stats {}",
        json!({ "hosts": per_host, "bridge": procs::own_usage() })
    ));
    drop(watchers);
    drop(logs);
    drop(tokens);
    Ok(())
}

/// Waits (at most [`RECONNECT`]) until the link's session is connected to its
/// daemon again: Zenoh connects to the endpoint again by itself once a daemon listens
/// there (`zconf::connect`'s retry periods).
fn reconnected(l: &Link) -> Result<(), String> {
    let t0 = std::time::Instant::now();
    loop {
        if l.sess.info().peers_zid().wait().next().is_some() {
            return Ok(());
        }
        if t0.elapsed() >= RECONNECT {
            return Err(format!(
                "{}: not connected to a daemon at its endpoint within {:.0} s (is `skywriter host --listen …` running there again?)",
                l.name,
                RECONNECT.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// How long `restart-host` waits for the link to a daemon started again (the answer
/// must reach `skywriter fault` within its 10 s).
const RECONNECT: Duration = Duration::from_secs(5);

/// A query with one text answer (a hand fault on a remote agent).
fn ask(sess: &Session, key: &str, body: &str) -> String {
    let r = match sess
        .get(key)
        .payload(body.to_string())
        .timeout(Duration::from_secs(40))
        .wait()
    {
        Ok(r) => r,
        Err(e) => return format!("err {e}"),
    };
    match r.recv() {
        Ok(rep) => match rep.result() {
            Ok(s) => String::from_utf8_lossy(&s.payload().to_bytes()).to_string(),
            Err(e) => format!("err {}", String::from_utf8_lossy(&e.payload().to_bytes())),
        },
        Err(_) => "err the host did not answer".into(),
    }
}

fn count(l: &Link, f: Foreign, key: &str) {
    if let Ok(mut d) = l.dropped.lock() {
        let c = d.add(f);
        if ipc::worth_logging(c) {
            eprintln!(
                "skywriter-relay: {}: dropped a sample on {key}: {} (the {c}th for this reason)",
                l.name,
                f.as_str()
            );
        }
    }
}

/// Host `hi`'s commands: Zenoh → the world's commands service, through publishers
/// named `agent-k` (one while agent k runs: [`In::Ports`]).
#[allow(clippy::too_many_arguments)]
fn host_in(
    run: &RunId,
    n: usize,
    hi: usize,
    links: &[Arc<Link>],
    stop: &AtomicBool,
    ready: &mpsc::Sender<Result<(), String>>,
    tx: mpsc::Sender<In>,
    rx: mpsc::Receiver<In>,
) -> Result<(), String> {
    let l = &links[hi];
    let cfg = ipc::config(run, n)?;
    let node = ipc::node_with(
        &format!("relay-{}", l.name),
        &cfg,
        iceoryx2::prelude::SignalHandlingMode::Disabled,
    )?;
    let cmd = ipc::commands_service(&node, run, n)?;
    let names: Vec<String> = (l.first..=l.last).map(ipc::agent_name).collect();
    let mut pubs = names
        .iter()
        .map(|p| ipc::commands_publisher(&cmd, p).map(Some))
        .collect::<Result<Vec<_>, _>>()?;
    let tell = Teller::many(&node, run, "commands", n, &names)?;
    let _sub = l
        .sess
        .declare_subscriber(wire::ALL_DATA)
        .callback(move |s| {
            let _ = tx.send(In::Sample(
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().into_owned(),
                ipc::monotonic_ns(),
            ));
        })
        .wait()
        .map_err(|e| format!("subscribing: {e}"))?;
    let mut tr = Trace::new(
        &format!("bridge-cmd-{}", l.name),
        "step,sat,t_world_send,t_agent_recv,t_agent_send,t_cb,t_thread,t_published",
    );
    let _ = ready.send(Ok(()));
    while !stop.load(Ordering::SeqCst) {
        let (key, b, t_cb) = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(In::Sample(key, b, t)) => (key, b, t),
            Ok(In::Ports(k, up, reply)) => {
                let r = match k.checked_sub(l.first).filter(|i| *i < pubs.len()) {
                    Some(i) if up && pubs[i].is_none() => {
                        ipc::commands_publisher(&cmd, &names[i]).map(|p| pubs[i] = Some(p))
                    }
                    Some(i) => {
                        if !up {
                            pubs[i] = None;
                        }
                        Ok(())
                    }
                    None => Err(format!("satellite {k} is not on {}", l.name)),
                };
                if let Some(reply) = reply {
                    let _ = reply.send(r);
                }
                continue;
            }
            Err(mpsc::RecvTimeoutError::Timeout) => continue,
            Err(_) => break,
        };
        match wire::parse_key(&key, run.as_str()) {
            Ok(Key::Cmds(h)) if h == l.name => match wire::decode_commands(&b, l.first, l.last) {
                Ok(cs) => {
                    let t_thread = ipc::monotonic_ns();
                    l.cmd_in_bytes.fetch_add(b.len() as u64, Ordering::Relaxed);
                    l.cmd_in_samples.fetch_add(1, Ordering::Relaxed);
                    l.cmd_in_commands
                        .fetch_add(cs.len() as u64, Ordering::Relaxed);
                    for c in cs {
                        let k = c.sat as usize;
                        // A command of an agent that is gone for the world (killed,
                        // its host lost): a straggler, not sent on.
                        let Some(p) = &pubs[k - l.first] else {
                            continue;
                        };
                        let _ = p.send_copy(c);
                        tell.data()?;
                        if tr.on() {
                            tr.row(&[
                                c.step,
                                k as u64,
                                c.t_world_send_ns,
                                c.t_agent_recv_ns,
                                c.t_agent_send_ns,
                                t_cb,
                                t_thread,
                                ipc::monotonic_ns(),
                            ]);
                        }
                    }
                }
                Err(f) => count(l, f, &key),
            },
            Ok(_) => count(l, Foreign::Key, &key),
            Err(f) => count(l, f, &key),
        }
    }
    Ok(())
}

/// The world's estimates → each host, only its rows.
fn estimates_out(
    run: &RunId,
    n: usize,
    world_pid: Option<u32>,
    links: &[Arc<Link>],
    stop: &AtomicBool,
    ended: &AtomicBool,
    ready: &mpsc::Sender<Result<(), String>>,
) -> Result<(), String> {
    let cfg = ipc::config(run, n)?;
    let node = ipc::node_with(
        "relay-estimates",
        &cfg,
        iceoryx2::prelude::SignalHandlingMode::Disabled,
    )?;
    let est = ipc::estimates_service(&node, run, n)?;
    let names: Vec<String> = links
        .iter()
        .flat_map(|l| (l.first..=l.last).map(ipc::agent_name))
        .collect();
    let subs = names
        .iter()
        .map(|p| ipc::estimates_subscriber(&est, p))
        .collect::<Result<Vec<_>, _>>()?;
    let wake = Wake::open(run)?;
    let pubs = links
        .iter()
        .map(|l| publisher(&l.sess, wire::est_key(run.as_str(), &l.name)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut tr = Trace::new(
        "bridge-est",
        "step,host,t_world_send,t_wake,t_recv,t_encoded,t_put,bytes",
    );
    let _ = ready.send(Ok(()));
    let mut world: Option<u128> = None;
    let mut buf = Vec::new();
    let mut seen = wake.step_seq();
    while !stop.load(Ordering::SeqCst) {
        // Woken with the world's own agents (one FUTEX_WAKE after the send): the word
        // is read before the drain, so a sample sent meanwhile ends the next wait at
        // once. (A timeout or a signal: drain anyway, it costs a look.)
        let _ = wake.wait_step(seen, Duration::from_millis(100));
        seen = wake.step_seq();
        let t_wake = ipc::monotonic_ns();
        while let Some(smp) = subs[0].receive().map_err(|e| format!("estimates: {e:?}"))? {
            if world.is_none() {
                world = match world_pid {
                    Some(pid) => ipc::publisher_of(&est, pid),
                    None => ipc::publishers(&est).first().map(|p| p.id),
                };
            }
            let h = *smp.user_header();
            if Some(smp.header().publisher_id().value()) != world
                || h.version != PROTOCOL_VERSION
                || h.n as usize != n
            {
                continue;
            }
            let t_recv = ipc::monotonic_ns();
            let entries = smp.payload();
            let mut all_end = true;
            for (hi, (l, p)) in links.iter().zip(&pubs).enumerate() {
                if !l.alive.load(Ordering::SeqCst) {
                    continue;
                }
                if wire::encode_rows(&h, entries, l.first, l.last, &mut buf).is_none() {
                    continue;
                }
                let t_encoded = ipc::monotonic_ns();
                all_end &= (l.first..=l.last).all(|k| {
                    ipc::sample_row(entries, n, k)
                        .is_some_and(|r| matches!(r[0].kind, kind::END | kind::LEFT))
                });
                p.put(buf.clone())
                    .wait()
                    .map_err(|e| format!("{}: sending estimates: {e}", l.name))?;
                l.bytes.fetch_add(buf.len() as u64, Ordering::Relaxed);
                l.samples.fetch_add(1, Ordering::Relaxed);
                tr.row(&[
                    h.step,
                    hi as u64,
                    h.t_send_ns,
                    t_wake,
                    t_recv,
                    t_encoded,
                    ipc::monotonic_ns(),
                    buf.len() as u64,
                ]);
            }
            if all_end {
                // The hosts' parts end now: their tokens going is not a loss.
                ended.store(true, Ordering::SeqCst);
            }
        }
        // Every subscriber holds the same sample: the first was read, empty the
        // others (after the sending: not on the way of the step).
        for s in &subs[1..] {
            while s.receive().ok().flatten().is_some() {}
        }
    }
    Ok(())
}
