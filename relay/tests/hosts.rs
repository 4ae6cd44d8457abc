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
        "skyw/5/skyw-1-00000000/cmd/0".to_string(),
        format!("skyw/5/{run}/nonsense"),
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
    assert!(
        !Path::new(RELAY).starts_with("/tmp"),
        "{RELAY} is under /tmp, which the daemon's side mounts privately (empty): \
         build the project outside /tmp to run the namespace tests"
    );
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

/// `pids.json` of a run directory once `ok` holds for it (`limit`: a hang guard).
fn wait_pids(dir: &Path, what: &str, ok: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        if let Ok(t) = fs::read_to_string(dir.join("pids.json")) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&t) {
                if ok(&v) {
                    return v;
                }
            }
        }
        assert!(
            t0.elapsed() < HANG,
            "pids.json of {}: never {what}",
            dir.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn stepping(v: &serde_json::Value) -> bool {
    v["stepping"] == true
}

/// `skywriter fault DIR ARGS…`: (success, stdout + stderr).
fn fault_cmd(dir: &Path, args: &[&str]) -> (bool, String) {
    let out = Command::new(skywriter())
        .arg("fault")
        .arg(dir)
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// The daemon's `dropped {…}` counts of run `run`'s part (its end line).
fn part_dropped(d: &mut Proc, run: &str) -> serde_json::Value {
    let end = d.wait_line(
        &format!("run {run} (b): the run is over"),
        Duration::from_secs(60),
    );
    serde_json::from_str(end.split("dropped ").nth(1).unwrap()).unwrap()
}

/// The launcher's pid, from its run id `skyw-<pid>-…`.
fn launcher_pid(run: &str) -> u32 {
    run.split('-').nth(1).unwrap().parse().unwrap()
}

/// Two launchers, one daemon, both runs on it at once (both parts named `b`, so only
/// the run id in the keys tells them apart), of different swarms (6 and 5 pixels):
/// each truth.csv is byte-identical to its own `--in-process` run, each part of the
/// daemon dropped the other run's samples as `run` and nothing else, and nothing of
/// either run is left.
#[test]
fn two_runs_through_one_daemon_at_once_do_not_cross() {
    let t0 = Instant::now();
    let port = free_port();
    let mut d = daemon(port);
    let dir = tmp_dir("two");
    let (da, db) = (dir.join("a"), dir.join("b"));
    fs::create_dir_all(&da).unwrap();
    fs::create_dir_all(&db).unwrap();
    let ha = hosts_file(&da, port, 3, 5);
    let hb = hosts_file(&db, port, 1, 3);
    let set_a = SMALL;
    let set_b = [
        "sim.duration_h=1",
        "image.pixels=[[0,0],[500,0],[0,500],[500,500],[1000,250]]",
        "sim.deadline_ms=5000",
    ];
    for (out, set) in [(da.join("inproc"), &set_a), (db.join("inproc"), &set_b)] {
        assert!(run_cmd(&out, set, &["--in-process"])
            .status()
            .unwrap()
            .success());
    }
    let (ra, rb) = (da.join("hosts"), db.join("hosts"));
    let mut la = Proc::spawn(run_cmd(
        &ra,
        &set_a,
        &["--hosts", ha.to_str().unwrap(), "--pace", "20"],
    ));
    let pa = wait_pids(&ra, "stepping", stepping);
    // Run a waits (paused, its part alive) until b steps too: they overlap for sure.
    assert!(fault_cmd(&ra, &["pause"]).0);
    let mut lb = Proc::spawn(run_cmd(
        &rb,
        &set_b,
        &["--hosts", hb.to_str().unwrap(), "--pace", "20"],
    ));
    let pb = wait_pids(&rb, "stepping", stepping);
    assert!(fault_cmd(&ra, &["resume"]).0);
    for (l, what) in [(&mut la, "a"), (&mut lb, "b")] {
        let st = l.wait(HANG);
        let err = l.text();
        assert!(st.success(), "run {what} failed ({st}): {err}");
    }
    for (base, out) in [(&da, &ra), (&db, &rb)] {
        let s = summary(out);
        assert_eq!(s["missed_commands"], 0, "{}", out.display());
        assert!(
            fs::read(base.join("inproc/truth.csv")).unwrap()
                == fs::read(out.join("truth.csv")).unwrap(),
            "{}: truth.csv differs from its own --in-process run",
            out.display()
        );
        // The launcher's end got nothing foreign but other runs' samples.
        let dr = &s["hosts"]["links"][0]["dropped"];
        assert_eq!(dr["total"], dr["by_reason"]["run"], "{dr}");
    }
    for p in [&pa, &pb] {
        let run = p["run_id"].as_str().unwrap();
        // Each part saw the other run's traffic (the same session, `skyw/**`) and
        // dropped it as another run's; nothing else was dropped.
        let dr = part_dropped(&mut d, run);
        assert!(dr["by_reason"]["run"].as_u64().unwrap() >= 1, "{run}: {dr}");
        assert_eq!(dr["total"], dr["by_reason"]["run"], "{run}: {dr}");
        d.wait_line(
            &format!("run {run} (b) ended; removed"),
            Duration::from_secs(60),
        );
        assert_eq!(
            files_of(launcher_pid(run)),
            Vec::<String>::new(),
            "files of {run} left"
        );
    }
    assert_eq!(files_of(d.pid()), Vec::<String>::new(), "daemon files left");
    assert_eq!(
        children_of(d.pid()),
        Vec::<u32>::new(),
        "daemon agents left"
    );
    let _ = fs::remove_dir_all(&dir);
    eprintln!(
        "two runs through one daemon: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
}

/// `skywriter check SCENARIO --hosts`: where each satellite runs and whether each
/// daemon answers; a dead endpoint is named and makes the exit non-zero.
#[test]
fn check_hosts_says_where_each_satellite_runs_and_who_answers() {
    let port = free_port();
    let _d = daemon(port);
    let dead = free_port();
    let dir = tmp_dir("check");
    let check = |hosts: &Path| {
        let out = Command::new(skywriter())
            .arg("check")
            .arg(SCENARIO)
            .args(["--set", SMALL[1], "--hosts"])
            .arg(hosts)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let good = hosts_file(&dir, port, 3, 5);
    let (ok, out, err) = check(&good);
    assert!(ok, "{out}{err}");
    assert!(out.contains("hosts      3 on this machine (0–2)"), "{out}");
    let line = out
        .lines()
        .find(|l| l.contains(" on b at "))
        .unwrap_or_default();
    assert!(
        line.contains(&format!("3 on b at tcp/127.0.0.1:{port}: satellites 3–5: ok: skywriter host, protocol version {}", msgs::ipc::PROTOCOL_VERSION)),
        "{out}"
    );
    // One answering daemon and one endpoint nobody listens on.
    let both = dir.join("both.toml");
    fs::write(
        &both,
        format!(
            "[[host]]\nname = \"b\"\nconnect = \"tcp/127.0.0.1:{port}\"\nsatellites = [4, 5]\n\
             [[host]]\nname = \"gone\"\nconnect = \"tcp/127.0.0.1:{dead}\"\nsatellites = [1, 2]\n"
        ),
    )
    .unwrap();
    let t = Instant::now();
    let (ok, out, err) = check(&both);
    assert!(!ok, "a dead endpoint must fail the check: {out}{err}");
    assert!(out.contains("hosts      2 on this machine (0, 3)"), "{out}");
    assert!(
        out.contains("2 on b at") && out.contains("satellites 4–5: ok: skywriter host"),
        "{out}"
    );
    let g = out
        .lines()
        .find(|l| l.contains(" on gone at "))
        .unwrap_or_default();
    assert!(
        g.contains(&format!(
            "2 on gone at tcp/127.0.0.1:{dead}: satellites 1–2: NOT ANSWERING"
        )),
        "{out}"
    );
    assert!(err.contains("gone did not answer"), "{err}");
    eprintln!(
        "check --hosts with a dead endpoint: {:.1} s",
        t.elapsed().as_secs_f64()
    );
    let _ = fs::remove_dir_all(&dir);
}

/// A scenario file: the ipm scenario with `set` and `faults`.
fn scenario_file(dir: &Path, set: &[&str], faults: Vec<msgs::scenario::Fault>) -> PathBuf {
    let sets: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let mut s = msgs::Scenario::from_file(Path::new(SCENARIO), &sets).unwrap();
    s.faults = faults;
    let p = dir.join("scenario.toml");
    fs::write(&p, s.to_toml()).unwrap();
    p
}

fn fault(at_h: f64, sat: usize, action: msgs::scenario::FaultAction) -> msgs::scenario::Fault {
    msgs::scenario::Fault {
        at_h,
        sat,
        action,
        duration_h: None,
        delay_ms: None,
        groups: None,
    }
}

fn missed(s: &serde_json::Value) -> Vec<u64> {
    s["missed_by_agent"]
        .as_array()
        .expect("missed_by_agent")
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect()
}

/// Deadlines the world waited in vain for agent k (world.log's `step S: deadline …
/// missed by agents K, …` lines; missed_by_agent also counts the steps of an agent
/// known dead, for which nothing is waited).
fn deadline_misses(out: &Path, k: usize) -> usize {
    deadline_misses_until(out, k, u64::MAX)
}

/// [`deadline_misses`] at steps ≤ `last`.
fn deadline_misses_until(out: &Path, k: usize, last: u64) -> usize {
    let w = fs::read_to_string(out.join("world.log")).unwrap();
    w.lines()
        .filter(|l| {
            // `skywriter-world: step S: deadline …`
            l.split("step ")
                .nth(1)
                .and_then(|r| r.split(':').next())
                .and_then(|x| x.parse::<u64>().ok())
                .is_some_and(|s| s <= last)
        })
        .filter_map(|l| l.split("missed by agents ").nth(1))
        .filter(|r| {
            r.split(" (gone")
                .next()
                .unwrap_or("")
                .split(", ")
                .any(|x| x.trim() == k.to_string())
        })
        .count()
}

/// summary.json's faults with `action`.
fn faults_of<'a>(s: &'a serde_json::Value, action: &str) -> Vec<&'a serde_json::Value> {
    s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["action"] == action)
        .collect()
}

fn run_file(scen: &Path, out: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(skywriter());
    c.arg("run").arg(scen).arg("--out").arg(out).arg("-q");
    c.args(extra);
    c
}

/// Scheduled kills of a remote agent (4, on the daemon) and of a local one (1): the
/// world orders each, expects nothing of it afterwards (the bridge drops its publisher
/// for the remote one, so the world's dead-node check finds it gone at once) and the
/// run is the `--in-process` run of the same faults bit for bit, without one missed
/// command.
#[test]
fn a_scheduled_kill_of_a_remote_agent_is_the_in_process_kill() {
    use msgs::scenario::FaultAction::Kill;
    let t0 = Instant::now();
    let port = free_port();
    let mut d = daemon(port);
    let dir = tmp_dir("kill");
    let hosts = hosts_file(&dir, port, 3, 5);
    let scen = scenario_file(
        &dir,
        &["sim.duration_h=2", SMALL[1], SMALL[2]],
        vec![fault(0.5, 4, Kill), fault(1.0, 1, Kill)],
    );
    let (a, b) = (dir.join("inproc"), dir.join("hosts"));
    assert!(run_file(&scen, &a, &["--in-process"])
        .status()
        .unwrap()
        .success());
    let mut l = Proc::spawn(run_file(&scen, &b, &["--hosts", hosts.to_str().unwrap()]));
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "skywriter run --hosts failed ({st}): {err}");
    let (si, sh) = (summary(&a), summary(&b));
    let kills = faults_of(&sh, "kill");
    assert_eq!(kills.len(), 2, "{}", sh["faults"]);
    for f in &kills {
        assert_eq!(f["result"], "ok", "{f}");
        // Its ports went (the remote one's: the bridge's publisher for it).
        assert!(f["cleaned_after_s"].is_f64(), "{f}");
    }
    assert_eq!(sh["missed_commands"], 0, "no deadline waited for a kill");
    assert_eq!(missed(&sh)[4], 90);
    assert_eq!(missed(&sh), missed(&si));
    assert!(
        fs::read(a.join("truth.csv")).unwrap() == fs::read(b.join("truth.csv")).unwrap(),
        "truth.csv differs from the same kills --in-process"
    );
    let run = wait_pids(&b, "ended", |v| v["running"] == false)["run_id"]
        .as_str()
        .unwrap()
        .to_string();
    d.wait_line(
        &format!("run {run} (b) ended; removed"),
        Duration::from_secs(60),
    );
    assert_eq!(
        children_of(d.pid()),
        Vec::<u32>::new(),
        "daemon agents left"
    );
    assert_eq!(files_of(launcher_pid(&run)), Vec::<String>::new());
    let _ = fs::remove_dir_all(&dir);
    eprintln!("scheduled remote kill: {:.1} s", t0.elapsed().as_secs_f64());
}

/// Scheduled stop (15 steps) and kill + restart of remote agents: each carried out on
/// the daemon and recorded; the stopped one misses about its 15 steps, the killed one
/// costs no deadline and the restarted one answers again (as local agents do in
/// launcher/tests/it/faults.rs), the other agents miss next to nothing.
#[test]
fn scheduled_stop_and_restart_of_remote_agents() {
    use msgs::scenario::FaultAction::{Kill, Restart, Stop};
    let t0 = Instant::now();
    let port = free_port();
    let _d = daemon(port);
    let dir = tmp_dir("restart");
    let hosts = hosts_file(&dir, port, 3, 5);
    let mut stop = fault(0.5, 5, Stop);
    stop.duration_h = Some(0.25);
    let scen = scenario_file(
        &dir,
        &["sim.duration_h=2", SMALL[1], "sim.deadline_ms=300"],
        vec![fault(0.5, 4, Kill), fault(1.0, 4, Restart), stop],
    );
    let out = dir.join("hosts");
    let mut l = Proc::spawn(run_file(&scen, &out, &["--hosts", hosts.to_str().unwrap()]));
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "skywriter run --hosts failed ({st}): {err}");
    let s = summary(&out);
    let one = |a: &str| {
        let v = faults_of(&s, a);
        assert_eq!(v.len(), 1, "{a}: {}", s["faults"]);
        v[0].clone()
    };
    let (k, r, sp, c) = (one("kill"), one("restart"), one("stop"), one("cont"));
    for (f, sat, step) in [(&k, 4, 30), (&r, 4, 60), (&sp, 5, 30), (&c, 5, 45)] {
        assert_eq!(
            (f["sat"].as_u64(), f["step"].as_u64()),
            (Some(sat), Some(step)),
            "{f}"
        );
        assert_eq!(f["result"], "ok", "{f}");
    }
    assert!(r["rejoined_after_s"].is_f64(), "{r}");
    let m = missed(&s);
    // Dead for steps 30..60 (a kill alone would miss 90), then answering again;
    // stopped for steps 30..45.
    assert!((30..=40).contains(&m[4]), "{m:?}");
    assert!((14..=25).contains(&m[5]), "{m:?}");
    for (i, x) in m.iter().enumerate() {
        if i != 4 && i != 5 {
            assert!(*x <= 5, "agent {i} missed {x}: {m:?}");
        }
    }
    // The world waited no deadline for the announced kill's 30 dead steps.
    let d4 = deadline_misses(&out, 4);
    assert!(
        d4 + 30 <= m[4] as usize,
        "agent 4: {d4} deadlines waited, {m:?}"
    );
    // The restarted agent's process is a new one on the daemon.
    let p: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("pids.json")).unwrap()).unwrap();
    assert!(p["remote_agents"][4].is_u64(), "{p}");
    let _ = fs::remove_dir_all(&dir);
    eprintln!(
        "scheduled remote stop and restart: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
}

/// The state letter of process `pid` (`/proc/PID/stat`: R, S, T, …).
fn proc_state(pid: u64) -> Option<char> {
    let t = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    t.rsplit(')')
        .next()?
        .split_whitespace()
        .next()?
        .chars()
        .next()
}

/// By hand on a remote agent: `skywriter fault DIR stop|cont|kill|restart 4` are
/// carried out on its machine (the process stops, goes on, dies, a new one runs), each
/// recorded in summary.json `faults` with its host; a SIGTERM sent straight to a remote
/// agent's pid is a fault too (recorded with its signal), and that agent's stderr line
/// comes back to the run directory's agents.log.
#[test]
fn faults_by_hand_on_a_remote_agent() {
    let t0 = Instant::now();
    let port = free_port();
    let d = daemon(port);
    let dir = tmp_dir("hand");
    let hosts = hosts_file(&dir, port, 3, 5);
    let out = dir.join("hosts");
    let set = ["sim.duration_h=4", SMALL[1], "sim.deadline_ms=300"];
    let mut l = Proc::spawn(run_cmd(
        &out,
        &set,
        &["--hosts", hosts.to_str().unwrap(), "--pace", "20"],
    ));
    let p = wait_pids(&out, "stepping", stepping);
    let pid4 = p["remote_agents"][4].as_u64().unwrap();
    let ok = |args: &[&str]| {
        let (ok, text) = fault_cmd(&out, args);
        assert!(ok, "skywriter fault {args:?}: {text}");
    };
    ok(&["stop", "4"]);
    assert_eq!(
        proc_state(pid4),
        Some('T'),
        "agent 4 ({pid4}) is not stopped"
    );
    ok(&["cont", "4"]);
    assert_ne!(
        proc_state(pid4),
        Some('T'),
        "agent 4 ({pid4}) still stopped"
    );
    let (ok_r, text) = fault_cmd(&out, &["restart", "4"]);
    assert!(
        !ok_r && text.contains("is running"),
        "restart of a running agent: {text}"
    );
    ok(&["kill", "4"]);
    let t = Instant::now();
    while alive(pid4 as u32) && t.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!alive(pid4 as u32), "agent 4 ({pid4}) survived its kill");
    ok(&["restart", "4"]);
    let p = wait_pids(&out, "agent 4 restarted", |v| {
        v["remote_agents"][4].as_u64().is_some_and(|x| x != pid4)
    });
    let new4 = p["remote_agents"][4].as_u64().unwrap() as u32;
    assert!(
        children_of(d.pid()).contains(&new4),
        "{new4} is not the daemon's"
    );
    // Somebody's SIGTERM to remote agent 5, straight to its pid.
    let pid5 = p["remote_agents"][5].as_u64().unwrap() as u32;
    kill(pid5, libc::SIGTERM);
    wait_pids(&out, "agent 5 gone", |v| v["remote_agents"][5].is_null());
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "skywriter run --hosts failed ({st}): {err}");
    let s = summary(&out);
    // Every request is recorded with its host and result, the refused one too.
    let by_hand: Vec<(String, String)> = s["faults"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["sat"] == 4)
        .map(|f| {
            assert_eq!(
                (&f["host"], &f["source"]),
                (&"b".into(), &"manual".into()),
                "{f}"
            );
            let r = f["result"].as_str().unwrap();
            let r = if r.contains("is running") {
                "refused"
            } else {
                r
            };
            (f["action"].as_str().unwrap().to_string(), r.to_string())
        })
        .collect();
    let want: Vec<(String, String)> = [
        ("stop", "ok"),
        ("cont", "ok"),
        ("restart", "refused"),
        ("kill", "ok"),
        ("restart", "ok"),
    ]
    .iter()
    .map(|(a, r)| (a.to_string(), r.to_string()))
    .collect();
    assert_eq!(by_hand, want, "{}", s["faults"]);
    let f5 = faults_of(&s, "kill")
        .into_iter()
        .find(|f| f["sat"] == 5)
        .cloned();
    let f5 = f5.unwrap_or_else(|| panic!("no fault for agent 5: {}", s["faults"]));
    assert_eq!(
        (&f5["source"], &f5["host"]),
        (&"signal 15".into(), &"b".into()),
        "{f5}"
    );
    // The world found the dead remote agent gone after one deadline (the bridge
    // dropped its publisher), not one per step: it waits for agent 5 at most once.
    // (Agent 4's kill and restart follow each other too fast to say the same of it:
    // its new process may answer before the deadline.)
    let m = missed(&s);
    assert!(m[5] > 20, "agent 5 ended early: {m:?}");
    assert!(
        deadline_misses(&out, 5) <= 1,
        "{}",
        fs::read_to_string(out.join("world.log")).unwrap()
    );
    let world = fs::read_to_string(out.join("world.log")).unwrap();
    assert!(world.contains("gone: 5"), "{world}");
    // Agent 5's last words, from its machine.
    let agents = fs::read_to_string(out.join("agents.log")).unwrap();
    assert!(
        agents.contains("skywriter-agent 5: ended by signal 15"),
        "agents.log:\n{agents}"
    );
    let _ = fs::remove_dir_all(&dir);
    eprintln!(
        "faults by hand on a remote agent: {:.1} s",
        t0.elapsed().as_secs_f64()
    );
}

/// The daemon SIGKILLed mid-run, then started again on the same endpoint: `skywriter
/// fault DIR restart-host b` gives it its agents again, they answer again and the run
/// completes; summary.json records the loss and the restart. The link goes through
/// `skywriter-relay proxy` with 5 ms each way, so that the remote agents always answer
/// well after the local ones: a world that did not wait for them again would read
/// every answer of theirs late, a step after its gather.
#[test]
fn a_lost_host_restarted_by_hand_gets_its_agents_back() {
    let t0 = Instant::now();
    let port = free_port();
    let mut d = daemon(port);
    let dir = tmp_dir("rehost");
    let via = free_port();
    let _proxy = Proc::spawn({
        let mut c = Command::new(RELAY);
        c.args(["proxy", "--delay-ms", "5", "--listen"])
            .arg(format!("127.0.0.1:{via}"))
            .arg("--connect")
            .arg(format!("127.0.0.1:{port}"));
        c
    });
    let t_up = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", via)).is_err() {
        assert!(t_up.elapsed() < HANG, "the proxy never listened on {via}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let hosts = hosts_file(&dir, via, 4, 5);
    let out = dir.join("run");
    let set = ["sim.duration_h=4", SMALL[1], "sim.deadline_ms=300"];
    let mut l = Proc::spawn(run_cmd(
        &out,
        &set,
        &["--hosts", hosts.to_str().unwrap(), "--pace", "20"],
    ));
    let p = wait_pids(&out, "stepping", stepping);
    let old = [
        p["remote_agents"][4].as_u64().unwrap(),
        p["remote_agents"][5].as_u64().unwrap(),
    ];
    kill(d.pid(), libc::SIGKILL);
    let _ = d.wait(Duration::from_secs(30));
    wait_pids(&out, "host b lost", |v| v["remote_agents"][4].is_null());
    let d2 = daemon(port);
    let (ok, text) = fault_cmd(&out, &["restart-host", "b"]);
    assert!(ok, "restart-host b: {text}");
    let p = wait_pids(&out, "b's agents back", |v| v["remote_agents"][4].is_u64());
    let new: Vec<u32> = (4..=5)
        .map(|k| p["remote_agents"][k].as_u64().unwrap() as u32)
        .collect();
    assert!(
        new.iter().all(|x| !old.contains(&(*x as u64))),
        "{old:?} → {new:?}"
    );
    let kids = children_of(d2.pid());
    assert!(
        new.iter().all(|x| kids.contains(x)),
        "{new:?} are not the new daemon's {kids:?}"
    );
    // A second restart of a running host is refused.
    let (ok, text) = fault_cmd(&out, &["restart-host", "b"]);
    assert!(!ok && text.contains("is running its part"), "{text}");
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "the run must complete ({st}): {err}");
    let s = summary(&out);
    let lost = faults_of(&s, "host-lost");
    let back = faults_of(&s, "restart-host");
    assert_eq!((lost.len(), back.len()), (1, 2), "{}", s["faults"]);
    assert_eq!(back[0]["result"], "ok", "{}", back[0]);
    assert!(
        back[1]["result"].as_str().unwrap().contains("is running"),
        "{}",
        back[1]
    );
    // Asked at step tb, done (the host said its agents run) at step td.
    let (tl, tb, td) = (
        lost[0]["step"].as_u64().unwrap(),
        back[0]["step"].as_u64().unwrap(),
        back[0]["done_step"].as_u64().unwrap(),
    );
    assert!(
        tl <= tb && tb <= td && td < 240,
        "lost at {tl}, back at {tb}..{td}"
    );
    // Gone for the world after one deadline (the bridge dropped their publishers),
    // not waited for at every step they were away (a deadline missed later, when the
    // agents are back, is a stall of this loaded machine, not the loss's).
    let world = fs::read_to_string(out.join("world.log")).unwrap();
    for k in [4, 5] {
        assert!(
            deadline_misses_until(&out, k, td) <= 2,
            "agent {k}:\n{world}"
        );
    }
    assert!(world.contains("gone: 4, 5"), "{world}");
    // Without a command from the loss until about the restart (as a local agent's
    // restart, launcher/tests/it/faults.rs: at most 10 steps more), not to the end;
    // each deadline missed after the restart is one step more.
    let m = missed(&s);
    eprintln!(
        "lost at {tl}, restart asked at {tb}, done at {td}; missed by agent {m:?}; round trips {}",
        s["round_trip_by_host_us"]
    );
    let stalls = deadline_misses(&out, 4) - deadline_misses_until(&out, 4, td);
    assert!(
        m[4] <= td - tl + 10 + stalls as u64,
        "lost at {tl}, back at {tb}..{td}, {stalls} later stalls: {m:?}"
    );
    // Waited for again once pinned anew: their answers count, they do not come in
    // after every gather behind the local agents' (late, step after step).
    let late: Vec<u64> = s["late_by_agent"]
        .as_array()
        .expect("late_by_agent")
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(
        late[4] <= 2 && late[5] <= 2,
        "late commands by agent: {late:?}"
    );
    // The link's statistics count the loss.
    assert_eq!(s["hosts"]["links"][0]["lost"], 1, "{}", s["hosts"]);
    drop(d2);
    drop(d);
    let _ = fs::remove_dir_all(&dir);
    eprintln!("lost host restarted: {:.1} s", t0.elapsed().as_secs_f64());
}

/// Runs `openssl ARGS…` in `dir`; panics with its output when it fails.
fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl")
        .current_dir(dir)
        .args(args)
        .output()
        .expect("openssl (the TLS test makes its certificates with it)");
    assert!(
        out.status.success(),
        "openssl {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A test CA and, signed by it, `NAME-cert.pem` / `NAME-key.pem` with common name
/// `cn` (and the names of loopback), in `dir`.
fn certificates(dir: &Path, leaves: &[(&str, &str)]) {
    let ec = [
        "-newkey",
        "ec",
        "-pkeyopt",
        "ec_paramgen_curve:prime256v1",
        "-nodes",
    ];
    let mut a = vec!["req", "-x509"];
    a.extend(ec);
    a.extend([
        "-keyout",
        "ca-key.pem",
        "-out",
        "ca.pem",
        "-days",
        "2",
        "-subj",
        "/CN=skyw-test-ca",
    ]);
    openssl(dir, &a);
    fs::write(
        dir.join("leaf.ext"),
        "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\nkeyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n",
    )
    .unwrap();
    for (name, cn) in leaves {
        let (key, csr, cert, subj) = (
            format!("{name}-key.pem"),
            format!("{name}.csr"),
            format!("{name}-cert.pem"),
            format!("/CN={cn}"),
        );
        let mut a = vec!["req"];
        a.extend(ec);
        a.extend(["-keyout", &key, "-out", &csr, "-subj", &subj]);
        openssl(dir, &a);
        openssl(
            dir,
            &[
                "x509",
                "-req",
                "-in",
                &csr,
                "-CA",
                "ca.pem",
                "-CAkey",
                "ca-key.pem",
                "-CAcreateserial",
                "-out",
                &cert,
                "-days",
                "2",
                "-extfile",
                "leaf.ext",
            ],
        );
    }
}

/// The `tls` block of a Zenoh configuration (docs/multihost.md): listening with
/// `listen` = (cert, key), or connecting with `connect`.
fn tls_config(dir: &Path, listen: Option<&str>, connect: Option<&str>, acl: bool) -> String {
    let p = |f: String| format!("{:?}", dir.join(f).display().to_string());
    let mut tls = vec![
        format!("root_ca_certificate: {}", p("ca.pem".into())),
        "enable_mtls: true".to_string(),
        "verify_name_on_connect: true".to_string(),
    ];
    if let Some(n) = listen {
        tls.push(format!(
            "listen_certificate: {}",
            p(format!("{n}-cert.pem"))
        ));
        tls.push(format!("listen_private_key: {}", p(format!("{n}-key.pem"))));
    }
    if let Some(n) = connect {
        tls.push(format!(
            "connect_certificate: {}",
            p(format!("{n}-cert.pem"))
        ));
        tls.push(format!(
            "connect_private_key: {}",
            p(format!("{n}-key.pem"))
        ));
    }
    let acl = if acl {
        r#",
  access_control: {
    enabled: true,
    default_permission: "deny",
    rules: [{ id: "skyw", permission: "allow", flows: ["ingress", "egress"],
              messages: ["put", "query", "reply", "declare_subscriber", "declare_queryable",
                         "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"],
              key_exprs: ["skyw/**", "skywctl/**"] }],
    subjects: [{ id: "launcher", cert_common_names: ["skywriter-launcher"] }],
    policies: [{ rules: ["skyw"], subjects: ["launcher"] }],
  }"#
    } else {
        ""
    };
    format!(
        "{{\n  transport: {{ link: {{ tls: {{\n    {}\n  }} }} }}{acl}\n}}\n",
        tls.join(",\n    ")
    )
}

/// A daemon with Zenoh's TLS (mutual certificates) and the access-control list of
/// docs/multihost.md on loopback, certificates made for the test; `check --hosts` over
/// TLS answered, and a plain-TCP client, a TLS client without a certificate and one
/// whose certificate has another common name not. Returns the test's directory, the
/// daemon and the good hosts file.
fn tls_daemon_checked(tag: &str) -> (PathBuf, Proc, PathBuf) {
    let dir = tmp_dir(tag);
    certificates(
        &dir,
        &[
            ("host", "localhost"),
            ("launcher", "skywriter-launcher"),
            ("other", "somebody-else"),
        ],
    );
    fs::write(
        dir.join("host.json5"),
        tls_config(&dir, Some("host"), None, true),
    )
    .unwrap();
    fs::write(
        dir.join("launcher.json5"),
        tls_config(&dir, None, Some("launcher"), false),
    )
    .unwrap();
    fs::write(
        dir.join("nocert.json5"),
        tls_config(&dir, None, None, false),
    )
    .unwrap();
    fs::write(
        dir.join("other.json5"),
        tls_config(&dir, None, Some("other"), false),
    )
    .unwrap();
    let port = free_port();
    let mut c = Command::new(RELAY);
    c.arg("daemon")
        .arg("--listen")
        .arg(format!("tls/127.0.0.1:{port}"))
        .arg("--zenoh-config")
        .arg(dir.join("host.json5"));
    let mut d = Proc::spawn(c);
    d.wait_line("listening on", Duration::from_secs(60));
    let hosts = |name: &str, scheme: &str, conf: Option<&str>| {
        let p = dir.join(format!("{name}.toml"));
        let z = conf
            .map(|c| format!("zenoh_config = \"{c}\"\n"))
            .unwrap_or_default();
        let host = if scheme == "tls" {
            "localhost"
        } else {
            "127.0.0.1"
        };
        fs::write(
            &p,
            format!("{z}[[host]]\nname = \"b\"\nconnect = \"{scheme}/{host}:{port}\"\nsatellites = [3, 5]\n"),
        )
        .unwrap();
        p
    };
    let check = |h: &Path| {
        let out = Command::new(skywriter())
            .arg("check")
            .arg(SCENARIO)
            .args(["--set", SMALL[1], "--hosts"])
            .arg(h)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string(),
        )
    };
    let good = hosts("good", "tls", Some("launcher.json5"));
    let (ok, out) = check(&good);
    assert!(
        ok && out.contains("satellites 3–5: ok: skywriter host"),
        "{out}\n{}",
        d.text()
    );
    for (name, scheme, conf) in [
        ("plain", "tcp", None),
        ("nocert", "tls", Some("nocert.json5")),
        ("other", "tls", Some("other.json5")),
    ] {
        let (ok, out) = check(&hosts(name, scheme, conf));
        assert!(
            !ok && out.contains("NOT ANSWERING"),
            "{name}: the daemon answered:\n{out}"
        );
    }
    // A whole run over TLS.
    (dir, d, good)
}

/// TLS with access control: who the daemon answers (see [`tls_daemon_checked`]).
#[test]
fn over_tls_the_daemon_answers_only_the_clients_the_access_list_names() {
    let (dir, d, _) = tls_daemon_checked("tls-check");
    drop(d);
    let _ = fs::remove_dir_all(&dir);
}

/// A whole run over TLS is byte-identical to `--in-process`. Ignored in the suite: in
/// 2 of 5 full runs of this file (tests in parallel, 2 cores) the TLS link between the
/// bridge and the daemon was lost a few steps into the run (both ends saw the other's
/// liveliness token go at the same step; summary `host-lost`, source `link`), not yet
/// explained (docs/multihost.md, Tests). Run it with `cargo test -p relay --test hosts
/// -- --ignored a_whole_run_over_tls`.
#[test]
#[ignore = "TLS link lost mid-run in 2 of 5 suite runs, not yet explained (docs/multihost.md)"]
fn a_whole_run_over_tls_is_byte_identical_to_in_process() {
    let t0 = Instant::now();
    let (dir, mut d, good) = tls_daemon_checked("tls");
    let (a, b) = (dir.join("inproc"), dir.join("run"));
    assert!(run_cmd(&a, &SMALL, &["--in-process"])
        .status()
        .unwrap()
        .success());
    let mut l = Proc::spawn(run_cmd(&b, &SMALL, &["--hosts", good.to_str().unwrap()]));
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "the run over TLS failed ({st}): {err}");
    let sb = summary(&b);
    assert_eq!(
        sb["missed_commands"],
        0,
        "{}\nthe daemon said:\n{}",
        sb["faults"],
        d.text()
    );
    assert!(
        fs::read(a.join("truth.csv")).unwrap() == fs::read(b.join("truth.csv")).unwrap(),
        "truth.csv over TLS differs from --in-process"
    );
    drop(d);
    let _ = fs::remove_dir_all(&dir);
    eprintln!("TLS: {:.1} s", t0.elapsed().as_secs_f64());
}

/// `--hosts` where it does not apply says so: `sweep` (in-process variants) and `run
/// --in-process`; with the live page (`--view`) a run over hosts works, and the page
/// is served while it runs.
#[test]
fn hosts_with_sweep_in_process_and_view() {
    let dir = tmp_dir("combos");
    let hosts = hosts_file(&dir, free_port(), 3, 5);
    let out = Command::new(skywriter())
        .arg("sweep")
        .arg(SCENARIO)
        .args(["-q", "--param", "sim.duration_h=0.1,0.2", "--hosts"])
        .arg(&hosts)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("a sweep runs every variant in-process"),
        "{err}"
    );
    let out = run_cmd(
        &dir.join("x"),
        &SMALL,
        &["--in-process", "--hosts", hosts.to_str().unwrap()],
    )
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--in-process") && err.contains("--hosts"),
        "{err}"
    );

    let port = free_port();
    let _d = daemon(port);
    let hosts = hosts_file(&dir, port, 3, 5);
    let (a, b) = (dir.join("inproc"), dir.join("view"));
    assert!(run_cmd(&a, &SMALL, &["--in-process"])
        .status()
        .unwrap()
        .success());
    let mut l = Proc::spawn(run_cmd(
        &b,
        &SMALL,
        &[
            "--hosts",
            hosts.to_str().unwrap(),
            "--view",
            "127.0.0.1:0",
            "--pace",
            "20",
        ],
    ));
    let url = l.wait_line("view: http://", Duration::from_secs(60));
    let addr = url
        .split("http://")
        .nth(1)
        .and_then(|r| r.split('/').next())
        .unwrap()
        .to_string();
    wait_pids(&b, "stepping", stepping);
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(&addr).unwrap();
    write!(
        s,
        "GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut page = String::new();
    let _ = s.read_to_string(&mut page);
    assert!(
        page.starts_with("HTTP/1.1 200"),
        "{}",
        &page[..page.len().min(300)]
    );
    let st = l.wait(HANG);
    let err = l.text();
    assert!(st.success(), "run --hosts --view failed ({st}): {err}");
    assert_eq!(summary(&b)["missed_commands"], 0);
    assert!(
        fs::read(a.join("truth.csv")).unwrap() == fs::read(b.join("truth.csv")).unwrap(),
        "truth.csv with --view differs from --in-process"
    );
    let _ = fs::remove_dir_all(&dir);
}
