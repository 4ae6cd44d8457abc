//! `skywriter host --listen ENDPOINT`: the daemon on another machine. When a run asks
//! it (a Zenoh query on `skywctl/start`), it starts that run's satellites' agents
//! under an iceoryx2 run id of its own (`skyw-<daemon pid>-…`: its files never meet
//! the launcher's, also on one machine), stands in for the world there (publishes the
//! estimates rows it receives) and sends its agents' commands back, all those it finds
//! at once in one message. A run's part ends when its last
//! estimates say END, when the launcher's end of the link goes (its liveliness token),
//! or on SIGTERM; then its agents are ended and every file of it removed.

use crate::events::{Teller, Waiter, Woke};
use crate::procs;
use crate::trace::Trace;
use crate::wire::{self, Dropped, Foreign, Key};
use msgs::ipc::{self, kind, RelState, RunId, StepHeader, PROTOCOL_VERSION};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::{Session, Wait};

/// What the launcher's end sends to start a host's part of a run.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct StartRequest {
    /// [`PROTOCOL_VERSION`] of the requester.
    pub version: u32,
    pub run: String,
    pub host: String,
    pub first: usize,
    pub last: usize,
    /// The resolved scenario (TOML), as the launcher's run directory has it.
    pub scenario: String,
}

/// The daemon's answer to a start request that it refuses for its version.
pub fn version_refusal(theirs: u32) -> String {
    format!(
        "this daemon speaks protocol version {PROTOCOL_VERSION}, the run version {theirs}: run the same skywriter version on both machines"
    )
}

/// Serves runs until SIGTERM/SIGINT. `listen` is a Zenoh endpoint.
pub fn serve(listen: &str, zenoh_config: Option<&Path>) -> Result<(), String> {
    procs::catch_termination();
    ipc::quiet_logs();
    let swept = msgs::files::sweep_stale();
    if swept > 0 {
        eprintln!("skywriter host: removed {swept} stale iceoryx2 files of earlier runs");
    }
    let sess = Arc::new(crate::zconf::listen(listen, zenoh_config)?);
    let q = sess
        .declare_queryable(wire::start_key())
        .wait()
        .map_err(|e| format!("declaring {}: {e}", wire::start_key()))?;
    let hello = format!(
        "ok: skywriter host, protocol version {PROTOCOL_VERSION}, pid {}",
        std::process::id()
    );
    let _hello = sess
        .declare_queryable(wire::hello_key())
        .callback(move |q| {
            let _ = q.reply(q.key_expr().clone(), hello.clone()).wait();
        })
        .wait()
        .map_err(|e| format!("declaring {}: {e}", wire::hello_key()))?;
    eprintln!(
        "skywriter host: listening on {listen} (protocol version {PROTOCOL_VERSION}, pid {})",
        std::process::id()
    );
    let mut runs: Vec<std::thread::JoinHandle<()>> = Vec::new();
    while !procs::stopping() {
        let Ok(Some(query)) = q.recv_timeout(Duration::from_millis(200)) else {
            runs.retain(|h| !h.is_finished());
            continue;
        };
        let bytes = query.payload().map(|p| p.to_bytes().into_owned());
        let req: Result<StartRequest, String> = match bytes {
            None => Err("a start request needs a payload".into()),
            Some(b) => match serde_json::from_slice::<Value>(&b) {
                Err(e) => Err(format!("start request: {e}")),
                Ok(v) => match v.get("version").and_then(Value::as_u64) {
                    Some(x) if x != PROTOCOL_VERSION as u64 => {
                        Err(version_refusal(x.min(u32::MAX as u64) as u32))
                    }
                    None => Err("a start request without a protocol version".into()),
                    _ => serde_json::from_value(v).map_err(|e| format!("start request: {e}")),
                },
            },
        };
        let req = match req {
            Ok(r) => r,
            Err(e) => {
                eprintln!("skywriter host: refused a run: {e}");
                let _ = query.reply_err(e).wait();
                continue;
            }
        };
        eprintln!(
            "skywriter host: run {} asks for satellites {}–{} as {}",
            req.run, req.first, req.last, req.host
        );
        let (tx, rx) = mpsc::channel();
        let s = sess.clone();
        runs.push(std::thread::spawn(move || run_part(s, req, tx)));
        // The answer comes once the agents are connected (or failed to).
        let answer = rx
            .recv_timeout(Duration::from_secs(600))
            .unwrap_or_else(|_| Err("the run's part did not start".into()));
        let _ = match answer {
            Ok(v) => query.reply(query.key_expr().clone(), v.to_string()).wait(),
            Err(e) => query.reply_err(e).wait(),
        };
    }
    eprintln!("skywriter host: ending ({} runs)", runs.len());
    for h in runs {
        let _ = h.join();
    }
    eprintln!("skywriter host: ended; own usage {}", procs::own_usage());
    Ok(())
}

/// Asks the daemon at `connect` whether it is there: its answer line.
pub fn probe(connect: &str, zenoh_config: Option<&Path>) -> Result<String, String> {
    let sess = crate::zconf::connect(connect, zenoh_config)?;
    let r = sess
        .get(wire::hello_key())
        .timeout(Duration::from_secs(5))
        .wait()
        .map_err(|e| e.to_string())?;
    let a = match r.recv() {
        Ok(rep) => match rep.result() {
            Ok(s) => {
                let t = String::from_utf8_lossy(&s.payload().to_bytes()).to_string();
                if t.contains(&format!("protocol version {PROTOCOL_VERSION},")) {
                    Ok(t)
                } else {
                    Err(format!(
                        "{t} (this skywriter speaks version {PROTOCOL_VERSION})"
                    ))
                }
            }
            Err(e) => Err(String::from_utf8_lossy(&e.payload().to_bytes()).to_string()),
        },
        Err(_) => Err("connected, but no skywriter host answered".into()),
    };
    let _ = sess.close().wait();
    a
}

/// What the part's main loop is woken by.
enum Msg {
    /// Its key, payload and arrival (ns, for the trace).
    Sample(String, Vec<u8>, u64),
    Fault(Box<zenoh::query::Query>),
    BridgeGone,
    BridgeSeen,
}

/// One run's part on this host: the iceoryx2 side and its agents (ended when the
/// part is dropped, on every path out of it).
struct Part {
    run: String,
    host: String,
    local: RunId,
    n: usize,
    first: usize,
    last: usize,
    dir: PathBuf,
    agent_exe: PathBuf,
    /// The agent processes (index k − first), None once reaped.
    agents: Vec<Option<Child>>,
    /// Killed on purpose.
    killed: Vec<bool>,
    /// Shared with the commands relay: the publisher id of each of this host's agents
    /// (index k − first), the only one whose commands are sent on.
    pins: Arc<Mutex<Vec<u128>>>,
    /// The session (each agent's stderr lines go to the launcher's side on it).
    sess: Session,
}

impl Drop for Part {
    fn drop(&mut self) {
        self.end_agents();
    }
}

impl Part {
    /// Starts agent k; its stderr lines go to the part's agents.log and, each as it
    /// comes, to the launcher's side (`wire::log_key`), which adds them to the run
    /// directory's agents.log.
    fn start_agent(&self, k: usize) -> Result<Child, String> {
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.dir.join("agents.log"))
            .map_err(|e| format!("agents.log: {e}"))?;
        let mut c = Command::new(&self.agent_exe);
        c.arg("--sat")
            .arg(k.to_string())
            .arg("--run-id")
            .arg(self.local.as_str())
            .arg("--scenario")
            .arg(self.dir.join("scenario.toml"))
            .arg("--world-pid")
            .arg(std::process::id().to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = procs::spawn(&mut c)
            .map_err(|e| format!("cannot start skywriter-agent --sat {k}: {e}"))?;
        if let Some(err) = child.stderr.take() {
            let (sess, key) = (self.sess.clone(), wire::log_key(&self.run, &self.host));
            // Ends at the agent's end (its stderr's end of file).
            std::thread::spawn(move || {
                use std::io::{BufRead, Write};
                for l in std::io::BufReader::new(err)
                    .split(b'\n')
                    .map_while(Result::ok)
                {
                    let _ = log.write_all(&l).and_then(|()| log.write_all(b"\n"));
                    let _ = sess.put(key.as_str(), l).wait();
                }
            });
        }
        Ok(child)
    }

    /// Ends every agent still running (SIGTERM, then SIGKILL) and reaps it.
    fn end_agents(&mut self) {
        let mut left: Vec<Child> = self.agents.iter_mut().filter_map(Option::take).collect();
        procs::end_all(&mut left, GRACE);
    }

    fn pids(&self) -> Vec<(usize, u32)> {
        self.agents
            .iter()
            .enumerate()
            .filter_map(|(i, c)| c.as_ref().map(|c| (self.first + i, c.id())))
            .collect()
    }
}

fn run_part(sess: Arc<Session>, req: StartRequest, answer: mpsc::Sender<Result<Value, String>>) {
    let local = RunId::fresh();
    let dir = std::env::temp_dir().join(format!("{}.host", local.as_str()));
    let r = part(&sess, &req, local.clone(), &dir, &answer);
    if let Err(e) = &r {
        eprintln!("skywriter host: run {} ({}): {e}", req.run, req.host);
        let _ = answer.send(Err(e.clone()));
    }
    // Whatever happened: nothing of the part outlives it.
    let removed = msgs::files::remove_run_files(local.as_str());
    let log = std::fs::read_to_string(dir.join("agents.log")).unwrap_or_default();
    for l in log.lines() {
        eprintln!("  {l}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!(
        "skywriter host: run {} ({}) ended; removed {removed} files of {}",
        req.run,
        req.host,
        local.as_str()
    );
}

fn part(
    sess: &Session,
    req: &StartRequest,
    local: RunId,
    dir: &Path,
    answer: &mpsc::Sender<Result<Value, String>>,
) -> Result<(), String> {
    RunId::new(&req.run).map_err(|e| format!("start request: {e}"))?;
    if req.host.is_empty() || req.host.contains(['/', '*', '?', '#', '$']) {
        return Err(format!("start request: host name {:?}", req.host));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let scen = dir.join("scenario.toml");
    std::fs::write(&scen, &req.scenario).map_err(|e| format!("{}: {e}", scen.display()))?;
    let s =
        msgs::Scenario::from_file(&scen, &[]).map_err(|e| format!("the run's scenario: {e}"))?;
    let n = s.satellites().map_err(|e| e.to_string())?;
    if req.first > req.last || req.last >= n {
        return Err(format!(
            "satellites {}–{} are not in the run's 0–{}",
            req.first,
            req.last,
            n.saturating_sub(1)
        ));
    }
    let m = req.last + 1 - req.first;
    let mut p = Part {
        run: req.run.clone(),
        host: req.host.clone(),
        local: local.clone(),
        n,
        first: req.first,
        last: req.last,
        dir: dir.to_path_buf(),
        agent_exe: procs::find_exe("skywriter-agent")?,
        agents: Vec::new(),
        killed: vec![false; m],
        pins: Arc::new(Mutex::new(vec![0; m])),
        sess: sess.clone(),
    };

    // The stand-in for the world: its services and publishers first (the agents pin
    // the estimates publisher of this process).
    let cfg = ipc::config(&local, n)?;
    let node = ipc::node_with(
        "world",
        &cfg,
        iceoryx2::prelude::SignalHandlingMode::Disabled,
    )?;
    let est = ipc::estimates_service(&node, &local, n)?;
    let cmd = ipc::commands_service(&node, &local, n)?;
    let (est_ev, cmd_ev) = crate::events::services(&node, &local, n)?;
    let est_pub = ipc::estimates_publisher(&est, ipc::max_sample_len(n, s.links.max_peers(n)))?;
    let est_tell = Teller::new(&node, &local, "estimates", n, "world")?;
    for k in p.first..=p.last {
        let c = p.start_agent(k)?;
        p.agents.push(Some(c));
    }
    let expected: Vec<Option<u32>> = (0..n)
        .map(|k| {
            (p.first..=p.last)
                .contains(&k)
                .then(|| p.agents[k - p.first].as_ref().map(|c| c.id()))
                .flatten()
        })
        .collect();
    let timeout = Duration::from_secs_f64(30.0 + n as f64 / 10.0);
    let t0 = Instant::now();
    let my_pins = loop {
        let ok = world::server::fully_connected_by(&est, &est_ev, &cmd, &cmd_ev, &expected);
        let pubs = ipc::publishers(&cmd);
        let pins: Vec<Option<u128>> = (p.first..=p.last)
            .map(|k| {
                pubs.iter()
                    .find(|x| x.name == ipc::agent_name(k) && Some(x.pid) == expected[k])
                    .map(|x| x.id)
            })
            .collect();
        if (p.first..=p.last).all(|k| ok[k]) && pins.iter().all(Option::is_some) {
            break pins
                .into_iter()
                .map(|x| x.unwrap_or(0))
                .collect::<Vec<u128>>();
        }
        if procs::stopping() {
            return Err("terminated while the agents started".into());
        }
        for (i, c) in p.agents.iter_mut().enumerate() {
            if let Some(Ok(Some(st))) = c.as_mut().map(|c| c.try_wait()) {
                return Err(format!(
                    "skywriter-agent --sat {} ended while starting ({st}): {}",
                    p.first + i,
                    last_lines(&p.dir.join("agents.log"))
                ));
            }
        }
        if t0.elapsed() > timeout {
            return Err(format!(
                "the agents did not connect within {:.0} s",
                timeout.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    *p.pins.lock().map_err(|_| "pins lock")? = my_pins;

    // Zenoh: samples of the run (and any other, counted), hand faults, the bridge's
    // liveliness; all into one channel.
    let (tx, rx) = mpsc::channel::<Msg>();
    let t1 = tx.clone();
    let _sub = sess
        .declare_subscriber(wire::ALL_DATA)
        .callback(move |s| {
            let _ = t1.send(Msg::Sample(
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().into_owned(),
                ipc::monotonic_ns(),
            ));
        })
        .wait()
        .map_err(|e| format!("subscribing: {e}"))?;
    let t2 = tx.clone();
    let _faults = sess
        .declare_queryable(wire::fault_key(&p.run, &p.host))
        .callback(move |q| {
            let _ = t2.send(Msg::Fault(Box::new(q)));
        })
        .wait()
        .map_err(|e| format!("fault queryable: {e}"))?;
    let t3 = tx.clone();
    let _bridge = sess
        .liveliness()
        .declare_subscriber(wire::bridge_token(&p.run))
        .history(true)
        .callback(move |s| {
            let _ = t3.send(if s.kind() == zenoh::sample::SampleKind::Delete {
                Msg::BridgeGone
            } else {
                Msg::BridgeSeen
            });
        })
        .wait()
        .map_err(|e| format!("liveliness: {e}"))?;
    let _token = sess
        .liveliness()
        .declare_token(wire::host_token(&p.run, &p.host))
        .wait()
        .map_err(|e| format!("liveliness token: {e}"))?;

    // Our agents' commands to Zenoh: a thread of its own, blocked on the commands event.
    let stop = Arc::new(AtomicBool::new(false));
    let sender = {
        let stop = stop.clone();
        let (run, local, first) = (p.run.clone(), local.clone(), p.first);
        let pins = p.pins.clone();
        let publ = publisher(sess, wire::cmds_key(&run, &p.host))?;
        let (rtx, rrx) = mpsc::channel();
        let tr = Trace::new(
            &format!("{}-cmd", p.host),
            "step,sat,t_world_send,t_agent_recv,t_agent_send,t_wake,t_recv,t_put",
        );
        let h =
            std::thread::spawn(move || commands_out(&local, n, first, pins, publ, stop, rtx, tr));
        // Its subscriber must exist before the first estimates reach the agents: a
        // command sent before it would be lost (iceoryx2 keeps no history of it).
        rrx.recv_timeout(Duration::from_secs(30))
            .map_err(|_| "the commands relay did not start".to_string())??;
        h
    };
    let pids = p.pids();
    let _ = answer.send(Ok(json!({
        "pids": pids,
        "local_run": local.as_str(),
        "pid": std::process::id(),
    })));
    eprintln!(
        "skywriter host: run {} ({}): {m} agents connected as {} in {:.2} s",
        p.run,
        p.host,
        local.as_str(),
        t0.elapsed().as_secs_f64()
    );

    let mut dropped = Dropped::default();
    let mut ended = false;
    let mut bridge_seen = false;
    let mut bridge_gone = false;
    let mut t_gone: Option<Instant> = None;
    let t_loop = Instant::now();
    let mut relayed = 0u64;
    let mut tr = Trace::new(
        &format!("{}-est", p.host),
        "step,t_world_send,t_cb,t_loop,t_decoded,t_published",
    );
    let why = loop {
        if procs::stopping() {
            break "SIGTERM".to_string();
        }
        let msg = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(m) => Some(m),
            Err(mpsc::RecvTimeoutError::Timeout) => None,
            Err(_) => break "internal: channel closed".into(),
        };
        let t_got = ipc::monotonic_ns();
        match msg {
            Some(Msg::Sample(key, b, t_cb)) => match wire::parse_key(&key, &p.run) {
                Ok(Key::Est(h)) if h == p.host => match wire::decode_rows(&b, n, p.first, p.last) {
                    Ok((hd, rows)) => {
                        let t_decoded = ipc::monotonic_ns();
                        let end = (p.first..=p.last).all(|k| {
                            ipc::sample_row(&rows, n, k)
                                .is_some_and(|r| matches!(r[0].kind, kind::END | kind::LEFT))
                        });
                        publish_estimates(&est_pub, &hd, &rows)?;
                        est_tell.data()?;
                        relayed += 1;
                        tr.row(&[
                            hd.step,
                            hd.t_send_ns,
                            t_cb,
                            t_got,
                            t_decoded,
                            ipc::monotonic_ns(),
                        ]);
                        ended |= end;
                    }
                    Err(f) => count(&mut dropped, f, &key),
                },
                // Another host's rows, or commands (which only the bridge takes).
                Ok(Key::Est(_) | Key::Cmds(_)) => count(&mut dropped, Foreign::Key, &key),
                Err(f) => count(&mut dropped, f, &key),
            },
            Some(Msg::Fault(q)) => {
                let line = q
                    .payload()
                    .map(|b| String::from_utf8_lossy(&b.to_bytes()).to_string())
                    .unwrap_or_default();
                let a = fault(&mut p, &line, &est, &est_ev, &cmd, &cmd_ev);
                eprintln!("skywriter host: run {} ({}): {line}: {a}", p.run, p.host);
                let _ = q.reply(q.key_expr().clone(), a).wait();
            }
            // After the END rows the launcher may go before the agents have seen them:
            // its going then ends nothing early (the agents end by themselves).
            Some(Msg::BridgeGone) if !ended => {
                break "the launcher's end of the link is gone".into()
            }
            Some(Msg::BridgeGone) => bridge_gone = true,
            Some(Msg::BridgeSeen) => bridge_seen = true,
            None => {}
        }
        if !bridge_seen && t_loop.elapsed() > Duration::from_secs(10) {
            break "the launcher's end of the link never showed up".into();
        }
        // Reap agents that ended; the part ends when all have (after the END rows, or
        // all killed by hand). One that ended by itself during the run (somebody's
        // signal, a crash) is a fault like a kill: the launcher's side is told (it
        // records it; the agent can be restarted).
        for (i, c) in p.agents.iter_mut().enumerate() {
            if let Some(Ok(Some(st))) = c.as_mut().map(|c| c.try_wait()) {
                *c = None;
                if !ended && !p.killed[i] {
                    use std::os::unix::process::ExitStatusExt;
                    let how = match (st.signal(), st.code()) {
                        (Some(sig), _) => format!("signal {sig}"),
                        (None, Some(code)) => format!("status {code}"),
                        (None, None) => "status -1".to_string(),
                    };
                    p.killed[i] = true;
                    let k = p.first + i;
                    eprintln!(
                        "skywriter host: run {} ({}): agent {k} ended by itself ({how})",
                        p.run, p.host
                    );
                    let _ = sess
                        .put(wire::exit_key(&p.run, &p.host), format!("{k} {how}"))
                        .wait();
                }
            }
        }
        let running = p.agents.iter().filter(|c| c.is_some()).count();
        if bridge_gone && running > 0 && t_gone.get_or_insert_with(Instant::now).elapsed() > GRACE {
            break "the run is over (agents ended by the daemon)".into();
        }
        if running == 0 && (ended || p.killed.iter().all(|k| !k)) {
            break if ended {
                "the run is over".into()
            } else {
                "every agent has ended".into()
            };
        }
    };
    stop.store(true, Ordering::SeqCst);
    p.end_agents();
    let _ = sender.join();
    eprintln!(
        "skywriter host: run {} ({}): {why}; {relayed} estimates relayed; dropped {}",
        p.run,
        p.host,
        dropped.json()
    );
    let _ = std::fs::write(p.dir.join("dropped.json"), dropped.json().to_string());
    Ok(())
}

/// Grace between SIGTERM and SIGKILL for the agents.
const GRACE: Duration = Duration::from_secs(2);

fn last_lines(p: &Path) -> String {
    let t = std::fs::read_to_string(p).unwrap_or_default();
    let v: Vec<&str> = t.lines().collect();
    v[v.len().saturating_sub(4)..].join("; ")
}

fn count(d: &mut Dropped, f: Foreign, key: &str) {
    let c = d.add(f);
    if ipc::worth_logging(c) {
        eprintln!(
            "skywriter host: dropped a sample on {key}: {} (the {c}th for this reason)",
            f.as_str()
        );
    }
}

/// A Zenoh publisher for the step's traffic: reliable (blocks rather than drops),
/// express (sent at once, not batched), to the other end only (the session's own
/// `skyw/**` subscriber does not get a copy of every put to throw away).
pub fn publisher(sess: &Session, key: String) -> Result<zenoh::pubsub::Publisher<'static>, String> {
    use zenoh::qos::{CongestionControl, Priority};
    sess.declare_publisher(key.clone())
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .allowed_destination(zenoh::sample::Locality::Remote)
        .wait()
        .map_err(|e| format!("publisher {key}: {e}"))
}

fn publish_estimates(
    p: &ipc::EstimatesPublisher,
    h: &StepHeader,
    rows: &[RelState],
) -> Result<(), String> {
    let smp = p
        .loan_slice_uninit(rows.len())
        .map_err(|e| format!("step {}: cannot loan an estimates sample: {e:?}", h.step))?;
    let mut smp = smp.write_from_fn(|j| rows[j]);
    *smp.user_header_mut() = *h;
    smp.send()
        .map_err(|e| format!("step {}: sending the estimates: {e:?}", h.step))?;
    Ok(())
}

/// The host's agents' commands (from their pinned publishers only) to Zenoh: woken by
/// an agent's notification, it sends every command there is by then in one message
/// (`wire::encode_commands`), so that the agents that answered while it was sending
/// go together next time: one Zenoh put per wake-up, not per agent.
#[allow(clippy::too_many_arguments)]
fn commands_out(
    local: &RunId,
    n: usize,
    first: usize,
    pins: Arc<Mutex<Vec<u128>>>,
    publ: zenoh::pubsub::Publisher<'static>,
    stop: Arc<AtomicBool>,
    ready: mpsc::Sender<Result<(), String>>,
    mut tr: Trace,
) {
    let r = (|| -> Result<(), String> {
        let cfg = ipc::config(local, n)?;
        let node = ipc::node_with(
            "relay-commands",
            &cfg,
            iceoryx2::prelude::SignalHandlingMode::Disabled,
        )?;
        let cmd = ipc::commands_service(&node, local, n)?;
        let waiter = Waiter::new(&node, local, "commands", n, "relay")?;
        let sub = ipc::commands_subscriber(&cmd)?;
        let _ = ready.send(Ok(()));
        let mut other = 0u64;
        let (mut batch, mut got, mut buf) = (Vec::new(), Vec::new(), Vec::new());
        while !stop.load(Ordering::SeqCst) {
            if waiter.wait(Duration::from_millis(100))? == Woke::Signal {
                continue;
            }
            let t_wake = ipc::monotonic_ns();
            batch.clear();
            got.clear();
            while let Some(smp) = sub.receive().map_err(|e| format!("commands: {e:?}"))? {
                let id = smp.header().publisher_id().value();
                let k = smp.payload().sat as usize;
                let pinned = k
                    .checked_sub(first)
                    .filter(|i| pins.lock().ok().and_then(|p| p.get(*i).copied()) == Some(id));
                match pinned {
                    Some(_) => {
                        batch.push(*smp.payload());
                        got.push(ipc::monotonic_ns());
                    }
                    // A process that is not one of its agents: never sent on.
                    None => other += 1,
                }
            }
            if batch.is_empty() {
                continue;
            }
            wire::encode_commands(&batch, &mut buf);
            publ.put(buf.clone())
                .wait()
                .map_err(|e| format!("sending commands: {e}"))?;
            if tr.on() {
                let t_put = ipc::monotonic_ns();
                for (c, t_recv) in batch.iter().zip(&got) {
                    tr.row(&[
                        c.step,
                        c.sat as u64,
                        c.t_world_send_ns,
                        c.t_agent_recv_ns,
                        c.t_agent_send_ns,
                        t_wake,
                        *t_recv,
                        t_put,
                    ]);
                }
            }
        }
        let _ = other;
        Ok(())
    })();
    if let Err(e) = r {
        let _ = ready.send(Err(e.clone()));
        eprintln!("skywriter host: commands relay: {e}");
    }
}

/// A hand fault on one of this part's agents: `kill|stop|cont|restart K`.
fn fault(
    p: &mut Part,
    line: &str,
    est: &ipc::EstimatesService,
    est_ev: &ipc::EventService,
    cmd: &ipc::CommandsService,
    cmd_ev: &ipc::EventService,
) -> String {
    let f: Vec<&str> = line.split_whitespace().collect();
    let (op, k) = match f.as_slice() {
        [op, k] => match k.parse::<usize>() {
            Ok(k) if (p.first..=p.last).contains(&k) => (*op, k),
            _ => return format!("err satellite {k} is not on this host"),
        },
        _ => return format!("err expected `OP SAT`, got {line:?}"),
    };
    let i = k - p.first;
    let pid = p.agents[i].as_ref().map(|c| c.id());
    match (op, pid) {
        ("kill", Some(pid)) if !p.killed[i] => {
            p.killed[i] = true;
            procs::signal(pid, libc::SIGKILL);
            "ok".into()
        }
        ("stop", Some(pid)) if !p.killed[i] => {
            procs::signal(pid, libc::SIGSTOP);
            "ok".into()
        }
        ("cont", Some(pid)) if !p.killed[i] => {
            procs::signal(pid, libc::SIGCONT);
            "ok".into()
        }
        ("kill" | "stop" | "cont", _) => format!("err agent {k} is not running"),
        ("restart", _) if !p.killed[i] => {
            format!("err agent {k} is running (restart needs a kill first)")
        }
        ("restart", _) => {
            if let Some(mut c) = p.agents[i].take() {
                let _ = c.wait();
            }
            match p.start_agent(k) {
                Ok(c) => {
                    let pid = c.id();
                    p.agents[i] = Some(c);
                    p.killed[i] = false;
                    // Answer once the new agent has its ports (as the world's gate).
                    let mut expected = vec![None; p.n];
                    expected[k] = Some(pid);
                    let t = Instant::now();
                    while t.elapsed() < Duration::from_secs(30) {
                        let id = ipc::publishers(cmd)
                            .into_iter()
                            .find(|x| x.name == ipc::agent_name(k) && x.pid == pid)
                            .map(|x| x.id);
                        if let (true, Some(id)) = (
                            world::server::fully_connected_by(est, est_ev, cmd, cmd_ev, &expected)
                                [k],
                            id,
                        ) {
                            if let Ok(mut v) = p.pins.lock() {
                                v[i] = id;
                            }
                            return format!("ok {pid}");
                        }
                        std::thread::sleep(Duration::from_millis(10));
                    }
                    format!("err agent {k} did not connect within 30 s")
                }
                Err(e) => format!("err {e}"),
            }
        }
        _ => format!("err unknown fault {op}"),
    }
}
