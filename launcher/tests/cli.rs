//! The `skywriter` command as a user runs it: bad scenarios get one clear message naming
//! the key and exit code 2, and leave no run directory behind; check prints the summary.

use std::path::PathBuf;
use std::process::Command;

fn sky() -> Command {
    Command::new(env!("CARGO_BIN_EXE_skywriter"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skyw-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn malformed_scenarios_fail_cleanly_naming_the_key() {
    let dir = tmp("bad");
    let cases = [
        (
            "unknown",
            "name = \"x\"\n[satellite]\nmas_kg = 3.0\n",
            "mas_kg",
        ),
        (
            "type",
            "name = \"x\"\n[satellite]\nmass_kg = \"heavy\"\n",
            "mass_kg",
        ),
        (
            "negative",
            "name = \"x\"\n[satellite]\nmass_kg = -18.0\n",
            "satellite.mass_kg",
        ),
        (
            "low",
            "name = \"x\"\n[orbit]\naltitude_km = 90.0\n",
            "orbit.altitude_km",
        ),
        ("glyph", "name = \"x\"\n[image]\ntext = \"И%\"\n", "'%'"),
        (
            "variant",
            "name = \"x\"\n[control]\nlaw = \"sideways\"\n",
            "sideways",
        ),
    ];
    for (name, text, needle) in cases {
        let f = dir.join(format!("{name}.toml"));
        std::fs::write(&f, text).unwrap();
        for args in [vec!["check"], vec!["run", "--in-process", "-q", "--out"]] {
            let out_dir = dir.join(format!("run-{name}"));
            let mut c = sky();
            c.args(&args);
            if args[0] == "run" {
                c.arg(&out_dir);
            }
            let out = c.arg(&f).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{name} {args:?}: {err}");
            assert!(
                err.contains(needle),
                "{name}: message does not name {needle}: {err}"
            );
            assert!(
                err.contains(&format!("{name}.toml")),
                "{name}: message does not name the file: {err}"
            );
            assert!(!err.contains("panicked"), "{err}");
            assert!(!out_dir.exists(), "{name}: a run directory was left behind");
        }
    }
    let out = sky()
        .args(["check", "--set", "orbit.altitude_km=50"])
        .arg(dir.join("glyph.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_prints_what_would_run() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = sky()
        .arg("check")
        .arg(root.join("scenarios/ipm-350km.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(s.contains("satellites 58"), "{s}");
    assert!(s.contains("curvilinear"), "{s}");
    assert!(s.contains("350 km"), "{s}");
}
