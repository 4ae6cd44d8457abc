//! The iceoryx2 files of the project's runs (names starting with `skyw`, the file
//! prefix of every run): finding them by run id and removing them once no process of
//! the run is alive — by the launcher after a run, by the world when its launcher was
//! killed, and for runs whose launcher died (`sweep_stale`).

use crate::ipc::{pid_alive, RunId};
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the runs' iceoryx2 keeps its files besides the shared memory (its
/// `global.root-path`, [`crate::ipc::config`]): node and service descriptions, locks,
/// sockets. On the shared-memory file system, not iceoryx2's default `/tmp/iceoryx2`:
/// there (a disk here, ext4) every process of a run created, `fsync`ed and removed its
/// files on the block device — 58 agents took 0.17 s to start against 0.10 s on tmpfs
/// (docs/latency.md, "The run's files in memory, the world's threads apart").
pub const IOX_ROOT: &str = "/dev/shm/iceoryx2";
/// Shared-memory directory.
pub const SHM_ROOT: &str = "/dev/shm";

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = fs::read_dir(dir) else { return };
    for e in rd.flatten() {
        let p = e.path();
        if p == Path::new(IOX_ROOT) {
            // Under /dev/shm, walked on its own.
            continue;
        }
        match e.file_type() {
            Ok(t) if t.is_dir() => {
                walk(&p, out);
                out.push(p);
            }
            Ok(_) => out.push(p),
            Err(_) => {}
        }
    }
}

/// Every file and directory of the project's iceoryx2 runs (names starting with
/// `skyw`) under /dev/shm and [`IOX_ROOT`], with the run id each belongs to.
pub fn project_files() -> Vec<(PathBuf, String)> {
    let mut all = Vec::new();
    walk(Path::new(SHM_ROOT), &mut all);
    walk(Path::new(IOX_ROOT), &mut all);
    all.into_iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?.to_string();
            if !name.starts_with(crate::ipc::FILE_PREFIX_ROOT) {
                return None;
            }
            let id = name.split('_').next()?.to_string();
            Some((p, id))
        })
        .collect()
}

/// The files of run `id` (see [`project_files`]).
pub fn run_files(id: &str) -> Vec<PathBuf> {
    project_files()
        .into_iter()
        .filter(|(_, r)| r == id)
        .map(|(p, _)| p)
        .collect()
}

/// Removes files (and directories); then the node directories
/// (`<IOX_ROOT>/nodes/<node id>/`, one per node, so of the same run) that held them
/// and are empty now.
fn remove(paths: &[PathBuf]) -> usize {
    let mut n = 0;
    let mut parents = Vec::new();
    for p in paths {
        let ok = if p.is_dir() {
            fs::remove_dir_all(p).is_ok()
        } else {
            fs::remove_file(p).is_ok()
        };
        n += ok as usize;
        if let Some(d) = p.parent() {
            if d.parent() == Some(Path::new(IOX_ROOT).join("nodes").as_path()) {
                parents.push(d.to_path_buf());
            }
        }
    }
    parents.sort();
    parents.dedup();
    for d in parents {
        // Fails (and keeps it) unless empty.
        let _ = fs::remove_dir(&d);
    }
    n
}

/// Removes run `id`'s iceoryx2 files. Call only when none of its processes is alive.
pub fn remove_run_files(id: &str) -> usize {
    let n = remove(&run_files(id));
    remove_empty_node_dirs();
    n
}

/// Removes node directories under `<IOX_ROOT>/nodes` that are empty and older than
/// 10 s: what a node killed during its creation leaves (a node being created right now
/// is younger, so concurrent runs are safe).
pub fn remove_empty_node_dirs() {
    let Ok(rd) = fs::read_dir(Path::new(IOX_ROOT).join("nodes")) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        let old = e
            .metadata()
            .ok()
            .filter(|m| m.is_dir())
            .and_then(|m| m.modified().ok())
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > Duration::from_secs(10));
        if old && fs::read_dir(&p).is_ok_and(|mut d| d.next().is_none()) {
            let _ = fs::remove_dir(&p);
        }
    }
}

/// Removes the files of earlier runs whose launcher (pid in the run id) is dead — what
/// a SIGKILLed launcher leaves behind (its children die with it by PDEATHSIG).
pub fn sweep_stale() -> usize {
    let stale: Vec<PathBuf> = project_files()
        .into_iter()
        .filter(|(_, id)| {
            RunId::new(id)
                .ok()
                .and_then(|r| r.launcher_pid())
                .is_some_and(|pid| !pid_alive(pid))
        })
        .map(|(p, _)| p)
        .collect();
    let n = remove(&stale);
    remove_empty_node_dirs();
    n
}
