//! Finding the project's sibling executables (`skywriter-world`, `skywriter-agent`,
//! `skywriter-relay`): the launcher and a host daemon start them the same way.

use std::path::PathBuf;

/// A sibling executable: next to the current executable (or its parent, for test
/// binaries in target/<profile>/deps), else on PATH.
pub fn find_exe(name: &str) -> Result<PathBuf, String> {
    if let Ok(me) = std::env::current_exe() {
        for dir in me.ancestors().skip(1).take(2) {
            let p = dir.join(name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    if let Some(path) = std::env::var_os("PATH") {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(name);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(format!(
        "cannot find {name}: it is neither next to {} nor on PATH (build it: cargo build --release -p launcher)",
        std::env::current_exe()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|_| "this executable".into())
    ))
}
