//! `skywriter bench latency` (issue #6): a short run writes latency.json (every
//! series with its percentiles) and latency.png, and leaves no process of its own and
//! no iceoryx2 file of its runs behind.

use std::fs;
use std::process::Command;
use std::time::{Duration, Instant};

const SKYWRITER: &str = env!("CARGO_BIN_EXE_skywriter");

/// Live processes that are children (or grandchildren) of `pid`.
fn descendants(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    for e in fs::read_dir("/proc").unwrap().flatten() {
        let Ok(p) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(st) = fs::read_to_string(format!("/proc/{p}/stat")) else {
            continue;
        };
        let rest = st.rsplit(')').next().unwrap_or("");
        let f: Vec<&str> = rest.split_whitespace().collect();
        if f.len() > 2 && f[1].parse::<u32>().ok() == Some(pid) && f[0] != "Z" {
            out.push(p);
        }
    }
    out
}

#[test]
fn bench_latency_writes_json_and_png_and_cleans_up() {
    let out = std::env::temp_dir().join(format!("skyw-latency-test-{}", std::process::id()));
    let _ = fs::remove_dir_all(&out);
    let t0 = Instant::now();
    let mut child = Command::new(SKYWRITER)
        .args(["bench", "latency", "--agents", "2", "--steps", "200"])
        .args(["--warmup", "20", "--out"])
        .arg(&out)
        .env("IOX2_LOG_LEVEL", "Error")
        .spawn()
        .unwrap();
    let launcher = child.id();
    let mut seen_children = false;
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        seen_children |= !descendants(launcher).is_empty();
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "bench latency took > 20 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(status.success(), "{status}");
    assert!(seen_children, "no child process was ever seen");
    let js: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("latency.json")).unwrap()).unwrap();
    let series = js["series"].as_array().unwrap();
    let kinds: Vec<&str> = series.iter().map(|s| s["kind"].as_str().unwrap()).collect();
    for k in ["protocol", "iox-event", "iox-poll", "uds"] {
        assert!(kinds.contains(&k), "no {k} series in {kinds:?}");
    }
    let proto = series.iter().find(|s| s["kind"] == "protocol").unwrap();
    assert_eq!(proto["agents"], 2);
    for h in ["world_to_agent", "agent_to_world", "round_trip"] {
        let l = &proto["latency"][h];
        assert_eq!(l["count"], 400, "{h}: {l}");
        for q in ["p50", "p90", "p99", "p999", "max"] {
            assert!(l[q].as_f64().unwrap() > 0.0, "{h} {q}: {l}");
        }
    }
    let png = fs::read(out.join("latency.png")).unwrap();
    assert!(png.len() > 1000 && png.starts_with(b"\x89PNG"));
    // No process of the run and no iceoryx2 file of it (run ids carry the launcher pid).
    assert!(descendants(launcher).is_empty());
    let prefix = format!("skyw-{launcher}-");
    let left: Vec<_> = launcher::processes::project_files()
        .into_iter()
        .filter(|(_, id)| id.starts_with(&prefix))
        .collect();
    assert!(left.is_empty(), "files left: {left:?}");
    let socks: Vec<_> = fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .collect();
    assert!(socks.is_empty(), "sockets left: {socks:?}");
    let _ = fs::remove_dir_all(&out);
}
