//! Skywriter across machines over loopback: a `skywriter host` daemon (with its own
//! iceoryx2 prefix) runs some satellites' agents, the launcher the rest. Same physics
//! as `--in-process` (byte-identical truth.csv), foreign samples dropped and counted,
//! a daemon refusing another protocol version, a host killed mid-run recorded in
//! summary.json, and nothing left on either side.
//!
//! Needs the launcher's binaries beside `skywriter-relay` (as `cargo test --workspace`
//! builds them; alone: `cargo build --profile test -p launcher`). Every child is owned
//! by a guard that ends it and removes its run's files on drop, also when a test fails.

use msgs::files::{project_files, remove_run_files};
use std::fs;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const RELAY: &str = env!("CARGO_BIN_EXE_skywriter-relay");
const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");
/// Hang guard of a whole run (not a claim about speed).
const HANG: Duration = Duration::from_secs(600);
static SEQ: AtomicUsize = AtomicUsize::new(0);

fn skywriter() -> PathBuf {
    let p = Path::new(RELAY).with_file_name("skywriter");
    assert!(
        p.is_file() && p.with_file_name("skywriter-agent").is_file(),
        "{} (and skywriter-agent beside it) missing: cargo build --profile test -p launcher",
        p.display()
    );
    p
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "skyw-hosts-test-{}-{tag}-{}",
        std::process::id(),
        SEQ.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn kill(pid: u32, sig: libc::c_int) {
    // SAFETY: kill(2) on a process of this test.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

fn alive(pid: u32) -> bool {
    msgs::ipc::pid_alive(pid)
}

/// Every iceoryx2 run id with files now whose launcher (or daemon) is `pid`.
fn files_of(pid: u32) -> Vec<String> {
    let p = format!("skyw-{pid}-");
    let mut v: Vec<String> = project_files()
        .into_iter()
        .map(|(_, id)| id)
        .filter(|id| id.starts_with(&p))
        .collect();
    v.sort();
    v.dedup();
    v
}

/// Live processes whose parent is `pid`.
fn children_of(pid: u32) -> Vec<u32> {
    let mut v = Vec::new();
    for e in fs::read_dir("/proc").unwrap().flatten() {
        let Ok(c) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = fs::read_to_string(format!("/proc/{c}/stat")) else {
            continue;
        };
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|t| t.split_whitespace().nth(1))
            .and_then(|x| x.parse::<u32>().ok());
        if ppid == Some(pid) && alive(c) {
            v.push(c);
        }
    }
    v
}

/// A child process whose stderr lines are collected; on drop: SIGTERM, SIGKILL after
/// 5 s, its children killed, the files of its runs removed.
struct Proc {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Proc {
    fn spawn(mut c: Command) -> Proc {
        c.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        let mut child = c.spawn().expect("spawn");
        let err = child.stderr.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    return;
                }
            }
        });
        Proc {
            child,
            lines: rx,
            seen: Vec::new(),
        }
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for a stderr line containing `what` (`limit`: a hang guard).
    fn wait_line(&mut self, what: &str, limit: Duration) -> String {
        let t0 = Instant::now();
        if let Some(l) = self.seen.iter().find(|l| l.contains(what)) {
            return l.clone();
        }
        loop {
            let left = limit.saturating_sub(t0.elapsed());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    self.seen.push(l.clone());
                    if l.contains(what) {
                        return l;
                    }
                }
                Err(_) => panic!(
                    "no line with {what:?} within {limit:?}; got:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    fn text(&mut self) -> String {
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(200)) {
            self.seen.push(l);
        }
        self.seen.join("\n")
    }

    fn wait(&mut self, limit: Duration) -> std::process::ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Ok(Some(st)) = self.child.try_wait() {
                return st;
            }
            assert!(t0.elapsed() < limit, "did not end within {limit:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let pid = self.pid();
        let kids = children_of(pid);
        if let Ok(None) = self.child.try_wait() {
            kill(pid, libc::SIGTERM);
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(5) {
                if let Ok(Some(_)) = self.child.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
        for k in kids {
            kill(k, libc::SIGKILL);
        }
        std::thread::sleep(Duration::from_millis(50));
        for id in files_of(pid) {
            remove_run_files(&id);
        }
    }
}

/// A free TCP port on loopback (bound, then released for the daemon).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A daemon listening on loopback; waits until it says so.
fn daemon(port: u16) -> Proc {
    let mut c = Command::new(RELAY);
    c.arg("daemon")
        .arg("--listen")
        .arg(format!("tcp/127.0.0.1:{port}"));
    let mut d = Proc::spawn(c);
    d.wait_line("listening on", Duration::from_secs(60));
    d
}

fn hosts_file(dir: &Path, port: u16, first: usize, last: usize) -> PathBuf {
    let p = dir.join("hosts.toml");
    fs::write(
        &p,
        format!(
            "[[host]]\nname = \"b\"\nconnect = \"tcp/127.0.0.1:{port}\"\nsatellites = [{first}, {last}]\n"
        ),
    )
    .unwrap();
    p
}

/// Six pixels, one hour: 60 steps; a generous deadline (a missed command would
/// legitimately change the physics).
const SMALL: [&str; 3] = [
    "sim.duration_h=1",
    "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
    "sim.deadline_ms=5000",
];

fn run_cmd(out: &Path, set: &[&str], extra: &[&str]) -> Command {
    let mut c = Command::new(skywriter());
    c.arg("run").arg(SCENARIO).arg("--out").arg(out).arg("-q");
    for s in set {
        c.arg("--set").arg(s);
    }
    c.args(extra);
    c
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Three of six satellites on a daemon over loopback: truth.csv byte-identical to
/// `--in-process`; each host gets only its rows; foreign samples put on the daemon's
/// link during the run are dropped and counted; nothing of the run is left on either
/// side, and the daemon serves on.
#[test]
fn a_run_over_loopback_is_byte_identical_to_in_process() {
    let port = free_port();
    let mut d = daemon(port);
    let dir = tmp_dir("ident");
    let hosts = hosts_file(&dir, port, 3, 5);
    let (a, b) = (dir.join("inproc"), dir.join("hosts"));
    let st = run_cmd(&a, &SMALL, &["--in-process"]).status().unwrap();
    assert!(st.success());

    let mut l = Proc::spawn(run_cmd(&b, &SMALL, &["--hosts", hosts.to_str().unwrap()]));
    // While it runs: samples of another run and another version, on this run's link.
    d.wait_line("agents connected as", HANG);
    let pids: serde_json::Value = loop {
        if let Ok(t) = fs::read_to_string(b.join("pids.json")) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&t) {
                if v["run_id"].is_string() {
                    break v;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let run = pids["run_id"].as_str().unwrap().to_string();
    let z = relay::zconf::connect(&format!("tcp/127.0.0.1:{port}"), None).unwrap();
    use zenoh::Wait;
    for key in [
        format!("skyw/3/{run}/cmd/0"),
        "skyw/4/skyw-1-00000000/cmd/0".to_string(),
        format!("skyw/4/{run}/nonsense"),
    ] {
        z.put(key, vec![0u8; 128]).wait().unwrap();
    }
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "skywriter run --hosts failed ({st}): {err}");
    let _ = z.close().wait();

    let ta = fs::read(a.join("truth.csv")).unwrap();
    let tb = fs::read(b.join("truth.csv")).unwrap();
    assert!(ta.len() > 100);
    let s = summary(&b);
    assert!(
        ta == tb,
        "truth.csv differs between --in-process and --hosts (missed commands: {})",
        s["missed_commands"]
    );
    assert_eq!(s["missed_commands"], 0);
    // pids.json names each agent's host; remote agents have no local pid.
    let p: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(b.join("pids.json")).unwrap()).unwrap();
    let names: Vec<&str> = p["agent_hosts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(names, ["local", "local", "local", "b", "b", "b"]);
    // Only the host's three rows crossed: 32 + 8 + 3·4 bytes of framing and at most
    // 3·(1 + 5) entries, not the whole sample (6 + 6·6 entries).
    let link = &s["hosts"]["links"][0];
    let per_step = link["estimates_bytes_per_step"].as_f64().unwrap();
    assert!(
        per_step > 52.0 && per_step <= (52 + 18 * 56) as f64,
        "{link}"
    );
    assert!(link["estimates_samples"].as_u64().unwrap() >= 60, "{link}");
    // The daemon's part ended by itself and removed its files; it counted the strays.
    let end = d.wait_line(
        &format!("run {run} (b): the run is over"),
        Duration::from_secs(60),
    );
    let dropped: serde_json::Value =
        serde_json::from_str(end.split("dropped ").nth(1).unwrap()).unwrap();
    assert!(
        dropped["by_reason"]["version"].as_u64().unwrap() >= 1,
        "{end}"
    );
    assert!(dropped["by_reason"]["run"].as_u64().unwrap() >= 1, "{end}");
    assert!(dropped["by_reason"]["key"].as_u64().unwrap() >= 1, "{end}");
    d.wait_line(
        &format!("run {run} (b) ended; removed"),
        Duration::from_secs(60),
    );
    assert_eq!(files_of(d.pid()), Vec::<String>::new(), "daemon files left");
    assert_eq!(
        children_of(d.pid()),
        Vec::<u32>::new(),
        "daemon agents left"
    );
    let lp = run.split('-').nth(1).unwrap().parse::<u32>().unwrap();
    assert_eq!(files_of(lp), Vec::<String>::new(), "launcher files left");
    assert!(alive(d.pid()), "the daemon serves on");
    // SIGTERM ends the daemon cleanly.
    kill(d.pid(), libc::SIGTERM);
    assert!(d.wait(Duration::from_secs(30)).success());
    let _ = fs::remove_dir_all(&dir);
}

/// A start request of another protocol version gets a clear refusal.
#[test]
fn a_daemon_refuses_a_run_of_another_protocol_version() {
    use zenoh::Wait;
    let port = free_port();
    let _d = daemon(port);
    let z = relay::zconf::connect(&format!("tcp/127.0.0.1:{port}"), None).unwrap();
    let req = serde_json::json!({"version": 3, "run": "skyw-1-00000000", "host": "b",
        "first": 0, "last": 0, "scenario": ""});
    let r = z
        .get(relay::wire::start_key())
        .payload(req.to_string())
        .timeout(Duration::from_secs(30))
        .wait()
        .unwrap();
    let rep = r.recv().expect("an answer");
    let e = rep.result().expect_err("a refusal");
    let text = String::from_utf8_lossy(&e.payload().to_bytes()).to_string();
    assert!(
        text.contains(&format!(
            "speaks protocol version {}",
            msgs::ipc::PROTOCOL_VERSION
        )) && text.contains("the run version 3"),
        "{text}"
    );
    let _ = z.close().wait();
}

/// The daemon killed (-9) mid-run: the run completes, summary.json `faults` records
/// the lost host with its time, the daemon's agents die with it, and a daemon started
/// again removes the files the killed one left.
#[test]
fn a_host_killed_mid_run_is_recorded_and_the_run_completes() {
    let port = free_port();
    let mut d = daemon(port);
    let dir = tmp_dir("lost");
    let hosts = hosts_file(&dir, port, 4, 5);
    let out = dir.join("run");
    // 3 h (180 steps) at most 40 steps per second: the kill lands mid-run; each later
    // step then waits the deadline for the lost agents.
    let set = [
        "sim.duration_h=3",
        "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
        "sim.deadline_ms=100",
    ];
    let mut l = Proc::spawn(run_cmd(
        &out,
        &set,
        &["--hosts", hosts.to_str().unwrap(), "--pace", "40"],
    ));
    d.wait_line("agents connected as", HANG);
    std::thread::sleep(Duration::from_secs(2));
    let agents = children_of(d.pid());
    assert_eq!(agents.len(), 2, "the daemon's two agents");
    let old = d.pid();
    kill(old, libc::SIGKILL);
    let _ = d.wait(Duration::from_secs(30));
    let st = l.wait(HANG);
    let err = l.text();
    assert!(
        st.success(),
        "the run must complete without its host ({st}): {err}"
    );
    let s = summary(&out);
    let lost: Vec<&serde_json::Value> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == "host-lost")
        .collect();
    assert_eq!(lost.len(), 1, "{}", s["faults"]);
    assert_eq!(lost[0]["host"], "b");
    let at_h = lost[0]["at_h"].as_f64().unwrap();
    assert!(at_h > 0.0 && at_h < 3.0, "{}", lost[0]);
    assert!(s["missed_commands"].as_u64().unwrap() > 0);
    // Its agents died with it (PDEATHSIG).
    let t0 = Instant::now();
    while agents.iter().any(|&a| alive(a)) && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        agents.iter().all(|&a| !alive(a)),
        "agents of the killed daemon left"
    );
    // A new daemon removes the files the killed one left.
    let had = files_of(old);
    let d2 = daemon(free_port());
    assert_eq!(
        files_of(old),
        Vec::<String>::new(),
        "left by {old}: {had:?}"
    );
    drop(d2);
    drop(d);
    let _ = fs::remove_dir_all(&dir);
}

/// Two "hosts" in network namespaces of their own (`skyw…a`, `skyw…b`, joined by a veth
/// pair), the daemon's side with private /dev/shm and /tmp (`unshare --mount`), so that
/// nothing but the TCP link can carry data between them. Removed on drop, also when a
/// test fails.
struct Netns {
    a: String,
    b: String,
    /// Addresses of a and b on the veth pair.
    ip_a: String,
    ip_b: String,
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

impl Netns {
    /// Err when this machine cannot create them (not root, no `ip`).
    fn new() -> Result<Netns, String> {
        let i = SEQ.fetch_add(1, Ordering::SeqCst);
        let tag = format!("{}{}", std::process::id() % 100_000, i % 100);
        let n = Netns {
            a: format!("skyw{tag}a"),
            b: format!("skyw{tag}b"),
            ip_a: format!("10.213.{}.1", i % 250),
            ip_b: format!("10.213.{}.2", i % 250),
        };
        ip(&["netns", "add", &n.a])?;
        ip(&["netns", "add", &n.b])?;
        ip(&["link", "add", &n.a, "type", "veth", "peer", "name", &n.b])?;
        for (ns, addr) in [(&n.a, &n.ip_a), (&n.b, &n.ip_b)] {
            ip(&["link", "set", ns, "netns", ns])?;
            ip(&["-n", ns, "addr", "add", &format!("{addr}/24"), "dev", ns])?;
            ip(&["-n", ns, "link", "set", "dev", ns, "up"])?;
            ip(&["-n", ns, "link", "set", "dev", "lo", "up"])?;
        }
        Ok(n)
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it (and so the pair).
        let _ = ip(&["netns", "del", &self.a]);
        let _ = ip(&["netns", "del", &self.b]);
    }
}

/// The namespaces, or (outside CI) None after saying why; in CI a machine that cannot
/// create them fails the test rather than passing silently.
fn netns_or_skip(test: &str) -> Option<Netns> {
    match Netns::new() {
        Ok(n) => Some(n),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("{test}: cannot create network namespaces in CI: {e}")
        }
        Err(e) => {
            eprintln!("{test}: SKIPPED, cannot create network namespaces here: {e}");
            None
        }
    }
}

/// A TCP proxy in namespace `ns` from `listen` to `to`: every chunk is held `delay`
/// before it goes on; `cut` makes it stop forwarding (silently, the connections stay
/// open: a link cut somewhere on the way). The kernel here has no netem qdisc.
struct Proxy {
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Proxy {
    fn start(ns: &str, listen: String, to: String, delay: Duration) -> Proxy {
        use std::sync::atomic::AtomicBool;
        use std::sync::Arc;
        let cut = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let (c2, s2) = (cut.clone(), stop.clone());
        let path = format!("/run/netns/{ns}");
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            // This thread (and the sockets it makes) joins the namespace.
            let f = fs::File::open(&path).expect("namespace file");
            use std::os::fd::AsRawFd;
            // SAFETY: setns(2) on a valid namespace fd, for this thread only.
            let r = unsafe { libc::setns(f.as_raw_fd(), libc::CLONE_NEWNET) };
            assert_eq!(r, 0, "setns {path}");
            let l = std::net::TcpListener::bind(&listen).expect("proxy bind");
            l.set_nonblocking(true).unwrap();
            tx.send(()).unwrap();
            while !s2.load(Ordering::SeqCst) {
                match l.accept() {
                    Ok((a, _)) => {
                        let b = std::net::TcpStream::connect(&to).expect("proxy connect");
                        a.set_nodelay(true).unwrap();
                        b.set_nodelay(true).unwrap();
                        for (from, into) in
                            [(a.try_clone().unwrap(), b.try_clone().unwrap()), (b, a)]
                        {
                            let (c3, s3) = (c2.clone(), s2.clone());
                            std::thread::spawn(move || pump(from, into, delay, c3, s3));
                        }
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
        });
        rx.recv_timeout(Duration::from_secs(10)).expect("proxy up");
        Proxy { cut, stop }
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

fn pump(
    mut from: std::net::TcpStream,
    into: std::net::TcpStream,
    delay: Duration,
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) {
    use std::io::{Read, Write};
    let (tx, rx) = mpsc::channel::<(Instant, Vec<u8>)>();
    let s2 = stop.clone();
    std::thread::spawn(move || {
        let mut into = into;
        while let Ok((due, b)) = rx.recv() {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            if s2.load(Ordering::SeqCst) || into.write_all(&b).is_err() {
                return;
            }
        }
    });
    let mut buf = vec![0u8; 1 << 16];
    from.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    while !stop.load(Ordering::SeqCst) {
        match from.read(&mut buf) {
            Ok(0) => return,
            Ok(k) => {
                if !cut.load(Ordering::SeqCst)
                    && tx
                        .send((Instant::now() + delay, buf[..k].to_vec()))
                        .is_err()
                {
                    return;
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return,
        }
    }
}

/// The daemon in namespace b with private /dev/shm and /tmp.
fn daemon_in(n: &Netns, port: u16) -> Proc {
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &n.b, "unshare", "--mount", "sh", "-c"])
        .arg(format!(
            "mount -t tmpfs skyw-shm /dev/shm && mount -t tmpfs skyw-tmp /tmp && exec {RELAY} daemon --listen tcp/{}:{port}",
            n.ip_b
        ));
    let mut d = Proc::spawn(c);
    d.wait_line("listening on", Duration::from_secs(60));
    d
}

/// World and half the agents in namespace a, a daemon with the other half in b behind
/// a proxy adding 1 ms each way: truth.csv byte-identical to `--in-process`.
#[test]
fn over_network_namespaces_with_delay_truth_is_byte_identical() {
    let Some(n) = netns_or_skip("over_network_namespaces_with_delay_truth_is_byte_identical")
    else {
        return;
    };
    let port = 7447;
    let d = daemon_in(&n, port);
    let _p = Proxy::start(
        &n.a,
        format!("{}:7448", n.ip_a),
        format!("{}:{port}", n.ip_b),
        Duration::from_millis(1),
    );
    let dir = tmp_dir("netns");
    let hosts = dir.join("hosts.toml");
    fs::write(
        &hosts,
        format!(
            "[[host]]\nname = \"b\"\nconnect = \"tcp/{}:7448\"\nsatellites = [3, 5]\n",
            n.ip_a
        ),
    )
    .unwrap();
    let (a, b) = (dir.join("inproc"), dir.join("hosts"));
    assert!(run_cmd(&a, &SMALL, &["--in-process"])
        .status()
        .unwrap()
        .success());
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &n.a]).arg(skywriter());
    c.args(run_cmd(&b, &SMALL, &["--hosts", hosts.to_str().unwrap()]).get_args());
    let mut l = Proc::spawn(c);
    let st = l.wait(HANG);
    let err = l.text();
    assert!(
        st.success(),
        "the run across namespaces failed ({st}): {err}"
    );
    let s = summary(&b);
    assert_eq!(s["missed_commands"], 0);
    assert!(
        fs::read(a.join("truth.csv")).unwrap() == fs::read(b.join("truth.csv")).unwrap(),
        "truth.csv differs across namespaces"
    );
    drop(d);
    let _ = fs::remove_dir_all(&dir);
}

/// The link cut mid-run (the proxy stops forwarding, connections stay open): after
/// Zenoh's lease the host is recorded as lost, the run completes, and the daemon's
/// side ends its part by itself (the launcher's token gone) and removes its files.
#[test]
fn a_link_cut_mid_run_is_recorded_and_both_sides_clean_up() {
    let Some(n) = netns_or_skip("a_link_cut_mid_run_is_recorded_and_both_sides_clean_up") else {
        return;
    };
    let port = 7447;
    let mut d = daemon_in(&n, port);
    let p = Proxy::start(
        &n.a,
        format!("{}:7448", n.ip_a),
        format!("{}:{port}", n.ip_b),
        Duration::ZERO,
    );
    let dir = tmp_dir("cut");
    let hosts = dir.join("hosts.toml");
    fs::write(
        &hosts,
        format!(
            "[[host]]\nname = \"b\"\nconnect = \"tcp/{}:7448\"\nsatellites = [4, 5]\n",
            n.ip_a
        ),
    )
    .unwrap();
    let out = dir.join("run");
    // 4 h (240 steps): the cut lands near step 40; Zenoh's lease (10 s) then tells
    // both ends, while every step waits the deadline for the cut-off agents.
    let set = [
        "sim.duration_h=4",
        "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]",
        "sim.deadline_ms=100",
    ];
    let mut c = Command::new("ip");
    c.args(["netns", "exec", &n.a]).arg(skywriter());
    c.args(
        run_cmd(
            &out,
            &set,
            &["--hosts", hosts.to_str().unwrap(), "--pace", "20"],
        )
        .get_args(),
    );
    let mut l = Proc::spawn(c);
    d.wait_line("agents connected as", HANG);
    std::thread::sleep(Duration::from_secs(2));
    p.cut.store(true, Ordering::SeqCst);
    let st = l.wait(HANG);
    let err = l.text();
    assert!(
        st.success(),
        "the run must complete without its host ({st}): {err}"
    );
    let s = summary(&out);
    let lost = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == "host-lost")
        .count();
    assert_eq!(lost, 1, "{}", s["faults"]);
    d.wait_line("ended; removed", Duration::from_secs(120));
    assert!(children_of(d.pid()).is_empty(), "the daemon's agents left");
    drop(d);
    let _ = fs::remove_dir_all(&dir);
}
