//! The run directory of docs/design.md §8: `summary.json`, `truth.csv`, `scenario.toml`,
//! `steps.csv` (per-step records), `image_final.csv` / `image_frames.csv` (the image
//! in the centroid's frame, for the plots), and the log. It lives in `world` because
//! both writers of a run directory use it: the launcher (`--in-process`) and the world
//! process (processes mode).

use crate::metrics::{convergence, image_positions_about, settled_time};
use crate::simulation::LeaveReason;
use crate::Simulation;
use model::frames::Cartesian;
use msgs::Scenario;
use serde_json::{json, Value};
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// A UTC time stamp to the millisecond for directory names: `2020-03-20T00-00-00.123`.
pub fn stamp_now() -> String {
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0);
    let e = model::time::Epoch::from_julian_date(now / 86400.0 + 2440587.5);
    e.to_string()
        .chars()
        .take(23)
        .map(|c| if c == ':' { '-' } else { c })
        .collect()
}

/// A random suffix for directory names (8 hex digits).
pub fn random_suffix() -> String {
    format!("{:08x}", rand::random::<u32>())
}

/// A unique directory name under `runs/`: `<prefix>-<UTC time to the ms>-<8 random hex
/// digits>`, so that two launchers started in the same millisecond still differ (and
/// [`prepare`] creates it atomically, so that a collision is an error, never a shared
/// directory).
pub fn unique_dir(prefix: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{prefix}-{}-{}", stamp_now(), random_suffix()))
}

/// The default run directory: `runs/<scenario name>-<UTC time to the ms>-<random>/`.
pub fn default_dir(s: &Scenario) -> PathBuf {
    unique_dir(&s.name)
}

/// The file that marks a run directory as taken by one launcher (created with
/// `O_EXCL` by [`prepare`]).
pub const CLAIM_FILE: &str = ".skywriter-run";

/// Creates `dir` and claims it for this run, atomically: `create_dir` (not a check
/// followed by a create), then an `O_EXCL` claim file ([`CLAIM_FILE`]), so that of two
/// launchers given the same directory exactly one proceeds. An existing directory is
/// accepted only when it is empty and unclaimed.
pub fn prepare(dir: &Path) -> Result<(), String> {
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        fs::create_dir_all(parent)
            .map_err(|e| format!("{}: cannot create: {e}", parent.display()))?;
    }
    match fs::create_dir(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            if !dir.is_dir() {
                return Err(format!(
                    "{}: exists and is not a directory; choose another --out",
                    dir.display()
                ));
            }
            let empty = fs::read_dir(dir)
                .map(|mut d| d.next().is_none())
                .unwrap_or(false);
            if !empty {
                return Err(format!(
                    "{}: exists and is not empty; choose another --out",
                    dir.display()
                ));
            }
        }
        Err(e) => return Err(format!("{}: cannot create: {e}", dir.display())),
    }
    claim(dir)
}

/// Claims an (empty) run directory with an `O_EXCL` claim file: of two launchers
/// exactly one succeeds.
fn claim(dir: &Path) -> Result<(), String> {
    let claim = dir.join(CLAIM_FILE);
    match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&claim)
    {
        Ok(mut f) => {
            let _ = writeln!(f, "{}", std::process::id());
            Ok(())
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Err(format!(
            "{}: another run has just taken this directory; choose another --out",
            dir.display()
        )),
        Err(e) => Err(format!("{}: cannot create: {e}", claim.display())),
    }
}

/// `NAME.partial` beside `path`: where a file is written before it is renamed.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Writes `path` through `NAME.partial`, renamed to `NAME` only when every byte was
/// written and flushed: a reader (or a full disk) never leaves a truncated file under
/// the final name. On an error the partial file stays, named as what it is.
pub fn write_with(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), String> {
    let tmp = partial_path(path);
    let io = |e: std::io::Error| format!("{}: {e}", tmp.display());
    let f = fs::File::create(&tmp).map_err(io)?;
    let mut w = BufWriter::new(f);
    body(&mut w).map_err(io)?;
    let f = w.into_inner().map_err(|e| io(e.into_error()))?;
    drop(f);
    fs::rename(&tmp, path).map_err(|e| format!("{} → {}: {e}", tmp.display(), path.display()))
}

/// Writes a whole file through `NAME.partial` ([`write_with`]).
pub fn write_file(path: &Path, text: impl AsRef<[u8]>) -> Result<(), String> {
    write_with(path, |w| w.write_all(text.as_ref()))
}

/// `summary.json` of a run directory (pretty-printed), e.g. again once `wall_s` is known.
pub fn write_summary(dir: &Path, summary: &Value) -> Result<(), String> {
    let pretty = serde_json::to_string_pretty(summary).map_err(|e| e.to_string())?;
    write(&dir.join("summary.json"), &(pretty + "\n"))
}

/// Appends `text` to the file at `path` (created if missing).
pub fn append_file(path: &Path, text: &str) -> Result<(), String> {
    use std::io::Write as _;
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .and_then(|mut f| f.write_all(text.as_bytes()))
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    write_file(path, text)
}

/// A number for summary.json: a JSON number when finite, else the string `"NaN"`,
/// `"inf"` or `"-inf"` (serde_json would write a non-finite f64 as `null`, which in
/// summary.json means "never").
pub fn num(x: f64) -> Value {
    if x.is_finite() {
        json!(x)
    } else if x.is_nan() {
        json!("NaN")
    } else if x > 0.0 {
        json!("inf")
    } else {
        json!("-inf")
    }
}

/// The JSON paths of the non-finite numbers ([`num`]'s strings) in a summary.
pub fn non_finite(v: &Value) -> Vec<String> {
    fn walk(v: &Value, path: String, out: &mut Vec<String>) {
        match v {
            Value::String(s) if matches!(s.as_str(), "NaN" | "inf" | "-inf") => out.push(path),
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(x, format!("{path}[{i}]"), out);
                }
            }
            Value::Object(o) => {
                for (k, x) in o {
                    let p = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    walk(x, p, out);
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, String::new(), &mut out);
    out
}

fn arr(v: &[f64]) -> String {
    v.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// Mean of the records' mean altitude over the first and the last orbit, km.
fn altitudes(sim: &Simulation) -> (f64, f64) {
    let period = std::f64::consts::TAU / sim.clock.omega0;
    let r = &sim.records;
    let t_end = r.last().map(|x| x.t_s).unwrap_or(0.0);
    let mean = |f: &dyn Fn(f64) -> bool| {
        let v: Vec<f64> = r
            .iter()
            .filter(|x| f(x.t_s) && x.alt_mean_km.is_finite())
            .map(|x| x.alt_mean_km)
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    (mean(&|t| t <= period), mean(&|t| t >= t_end - period))
}

/// {"mean", "max"} of per-satellite values (the Δv keys).
fn stats(v: &[f64]) -> Value {
    let n = v.len().max(1) as f64;
    json!({
        "mean": num(v.iter().sum::<f64>() / n),
        "max": num(v.iter().cloned().fold(0.0, f64::max)),
    })
}

/// The orbital period of the convergence window: the carrier's initial circular
/// orbit, 2π/ω0, in hours (the orbit decays ≈ 1 % in period over a 40 h run).
pub fn convergence_window_h(sim: &Simulation) -> f64 {
    std::f64::consts::TAU / sim.clock.omega0 / 3600.0
}

/// The summary of a finished run (the keys of docs/design.md, User-facing contract,
/// and more).
///
/// Headline times (docs/design.md, Image metrics) count only steps at which the
/// deployment is complete (every satellite separated or left): `converged_h` — after
/// it the median 3-D error averaged over one orbit stays below 500 m; its
/// instantaneous form `converged_strict_h`; `image_formed_h` — after it ≥ 90 % of the
/// pixels stay in place. `live_*` are the same for the live swarm's image.
pub fn summary(
    sim: &Simulation,
    mode: &str,
    wall_s: f64,
    latency: Value,
    missed: u64,
    faults: Value,
) -> Value {
    let r = &sim.records;
    let n = sim.satellites();
    let times: Vec<f64> = r.iter().map(|x| x.t_s / 3600.0).collect();
    let all = |i: usize| r[i].separated + r[i].left == n;
    let window_h = convergence_window_h(sim);
    let median = |live: bool| -> Vec<f64> {
        (0..r.len())
            .map(|i| {
                let m = if live { &r[i].image_live } else { &r[i].image };
                // Steps before the deployment is complete, or with no satellite in the
                // image, do not count.
                if all(i) && m.n > 0 {
                    m.median_m
                } else {
                    f64::NAN
                }
            })
            .collect()
    };
    let conv = convergence(&times, &median(false), window_h);
    let formed = settled_time(&times, |i| all(i) && r[i].image.in_place_frac >= 0.9);
    // The same times for the image of the live satellites alone.
    let live_conv = convergence(&times, &median(true), window_h);
    let live_formed = settled_time(&times, |i| all(i) && r[i].image_live.in_place_frac >= 0.9);
    // The final image: of the last record that has satellites (the last one has none
    // when every satellite left the swarm).
    let last = r.iter().rev().find(|x| x.image.n > 0).or(r.last()).cloned();
    let (alt0, alt1) = altitudes(sim);
    let fin = last.as_ref().map(|l| l.image.clone()).unwrap_or_default();
    let departures: Vec<Value> = sim
        .departures
        .iter()
        .map(|d| {
            json!({
                "sat": d.sat,
                "t_h": d.t_s / 3600.0,
                "step": d.step,
                "reason": d.reason.as_str(),
                "altitude_km": d.altitude_km,
            })
        })
        .collect();
    let reentries: Vec<Value> = sim
        .departures
        .iter()
        .filter(|d| d.reason == LeaveReason::Reentry)
        .map(|d| json!({"sat": d.sat, "t_h": d.t_s / 3600.0}))
        .collect();
    let mut v = json!({
        "scenario": sim.scenario.name,
        "mode": mode,
        "satellites": n,
        "sim_hours": r.last().map(|l| l.t_s / 3600.0).unwrap_or(0.0),
        "wall_s": num(wall_s),
        "converged_h": conv.averaged,
        "image_formed_h": formed,
        "final_rms_m": num(fin.rms_m),
        "final_max_m": num(fin.max_m),
        "final_median_m": num(fin.median_m),
        "final_in_place_frac": num(fin.in_place_frac),
        "final_plane_rms_m": num(fin.plane_rms_m),
        "final_plane_max_m": num(fin.plane_max_m),
        "final_plane_p90_m": num(fin.plane_p90_m),
        "live_image_formed_h": live_formed,
        "final_live": last.as_ref().map(|l| json!({
            "satellites": l.live,
            "median_m": num(l.image_live.median_m),
            "rms_m": num(l.image_live.rms_m),
            "max_m": num(l.image_live.max_m),
            "plane_p90_m": num(l.image_live.plane_p90_m),
            "in_place_frac": num(l.image_live.in_place_frac),
        })),
        "altitude_start_km": num(alt0),
        "altitude_end_km": num(alt1),
        "altitude_min_km": num(r.iter().map(|x| x.alt_min_km).fold(f64::INFINITY, f64::min)),
        "reentry_h": sim.reentry.map(|(t, _)| t / 3600.0),
        "reentry_sat": sim.reentry.map(|(_, k)| k),
        "steps": sim.step,
        "missed_commands": missed,
        "rejected_commands": sim.rejected.to_json(),
        "latency_us": latency,
        "faults": faults,
        "spacing_m": sim.scenario.image.spacing_m,
        // Measured aerodynamic Δv per satellite (Simulation::dv_drag/dv_lift).
        "dv_drag_mps": stats(&sim.dv_drag),
        "dv_lift_mps": stats(&sim.dv_lift),
        "launch_plan": {
            "plan": format!("{:?}", sim.scenario.launch.plan).to_lowercase(),
            "max_mps": sim.scenario.launch.plan_max_mps,
            "seed_mps": stats(&sim.launch_seeds.iter().map(|v| v.norm()).collect::<Vec<_>>()),
            "clipped": sim.launch_clipped.iter().filter(|c| **c).count(),
        },
        "control_law": format!("{:?}", sim.scenario.control.law).to_lowercase(),
        "actuation": format!("{:?}", sim.scenario.control.actuation).to_lowercase(),
    });
    // More keys (one json! of them all is past serde_json's macro recursion limit).
    if let Value::Object(o) = &mut v {
        for (k, x) in [
            ("converged_strict_h", json!(conv.strict)),
            ("convergence_window_h", json!(window_h)),
            ("final_t_h", json!(last.as_ref().map(|l| l.t_s / 3600.0))),
            ("final_in_swarm", json!(r.last().map(|l| l.separated))),
            ("live_converged_h", json!(live_conv.averaged)),
            ("live_converged_strict_h", json!(live_conv.strict)),
            ("reentries", json!(reentries)),
            ("left_swarm", json!(departures)),
            ("stop_on_reentry", json!(sim.scenario.sim.stop_on_reentry)),
        ] {
            o.insert(k.into(), x);
        }
    }
    if let Some(show) = crate::show::summary(sim) {
        v["show"] = show;
    }
    v["links"] = sim.links.summary();
    with_link_faults(v, &sim.links.log)
}

/// `faults` of a summary with the channel's link faults (opened and closed) merged
/// in, ordered by step (stable: the agents' operations first within a step).
fn with_link_faults(mut summary: Value, link_log: &[Value]) -> Value {
    if link_log.is_empty() {
        return summary;
    }
    if let Some(Value::Array(list)) = summary.get_mut("faults") {
        list.extend(link_log.iter().cloned());
        list.sort_by_key(|f| f["step"].as_u64().unwrap_or(u64::MAX));
    } else if let Value::Object(o) = &mut summary {
        o.insert("faults".into(), Value::Array(link_log.to_vec()));
    }
    summary
}

/// Writes `truth.csv`: t_s,sat,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps, one row per separated
/// satellite per control step, shortest round-trip decimal form.
pub fn write_truth(path: &Path, truth: &[(f64, usize, Cartesian)]) -> Result<(), String> {
    use rayon::prelude::*;
    use std::fmt::Write as _;
    // Formatting the numbers is nearly all of the cost (≈ 0.14 s for the 139 200 rows
    // of the 40 h «ИПМ» run): blocks of rows are formatted on the current rayon pool's
    // threads, then written in order, so the bytes are those of one sequential pass.
    let blocks: Vec<String> = truth
        .par_chunks(TRUTH_BLOCK)
        .map(|rows| {
            let mut out = String::with_capacity(rows.len() * 128);
            for (t, k, s) in rows {
                let _ = writeln!(
                    out,
                    "{t},{k},{},{},{},{},{},{}",
                    s.r.x, s.r.y, s.r.z, s.v.x, s.v.y, s.v.z
                );
            }
            out
        })
        .collect();
    write_with(path, |w| {
        writeln!(w, "t_s,sat,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps")?;
        for b in &blocks {
            w.write_all(b.as_bytes())?;
        }
        Ok(())
    })
}

/// Rows of truth.csv formatted as one block by [`write_truth`].
const TRUTH_BLOCK: usize = 4096;

fn write_steps(path: &Path, sim: &Simulation) -> Result<(), String> {
    let mut out = String::from(
        "step,t_s,separated,n,plane_rms_m,plane_max_m,plane_p90_m,rms_m,max_m,median_m,in_place_frac,phase,\
         pair_ex_m,pair_ey_m,pair_ez_m,u1x,u1y,u1z,fw1x,fw1y,fw1z,fa1x,fa1y,fa1z,k1,alt_mean_km,alt_min_km,alt_max_km,rho1,\
         live,live_median_m,live_plane_p90_m,live_in_place_frac,left,live_rms_m,live_max_m,live_plane_rms_m,\
         links_nodes,links_components,links_largest,links_degree_mean,links_heard_mean,links_known_mean,\
         links_age_mean_s,links_sent,links_lost,links_blocked,links_groups_in_place_frac,links_groups_median_m\n",
    );
    let links = &sim.links.records;
    for (i, r) in sim.records.iter().enumerate() {
        // The channel's record of the same step (the same index in a normal run).
        let l = links
            .get(i)
            .filter(|l| l.step == r.step)
            .or_else(|| links.iter().find(|l| l.step == r.step));
        let link_cells = match l {
            Some(l) => arr(&[
                l.nodes as f64,
                l.components as f64,
                l.largest as f64,
                l.degree_mean,
                l.heard_mean,
                l.known_mean,
                l.age_mean_s,
                l.sent as f64,
                l.lost as f64,
                l.blocked as f64,
                l.groups_in_place_frac,
                l.groups_median_m,
            ]),
            None => [""; 12].join(","),
        };
        let m = &r.image;
        let head = [r.step as f64, r.t_s, r.separated as f64, m.n as f64];
        let image = [
            m.plane_rms_m,
            m.plane_max_m,
            m.plane_p90_m,
            m.rms_m,
            m.max_m,
            m.median_m,
            m.in_place_frac,
            m.phase,
        ];
        let tail = [r.k1, r.alt_mean_km, r.alt_min_km, r.alt_max_km, r.rho1];
        let fields = [
            arr(&head),
            arr(&image),
            arr(&r.pair_error_m),
            arr(&r.u1),
            arr(&r.f_wanted1),
            arr(&r.f_applied1),
            arr(&tail),
            arr(&[
                r.live as f64,
                r.image_live.median_m,
                r.image_live.plane_p90_m,
                r.image_live.in_place_frac,
                r.left as f64,
                r.image_live.rms_m,
                r.image_live.max_m,
                r.image_live.plane_rms_m,
            ]),
            link_cells,
        ];
        out += &fields.join(",");
        out.push('\n');
    }
    write(path, &out)
}

/// Image positions at a set of times: rows `t_s,sat,x_m,y_m,z_m,dx_m,dy_m,dz_m,live,
/// psi_rad` (actual, desired, whether the satellite is live at that step, and the
/// reference phase ψ), in the orbital frame of the live satellites' centroid and
/// centred on them (on all when none is live), so that dead satellites far away do not
/// move the image of the live swarm. Rotating (x, y) by −ψ about z gives the image in
/// the frame of phase 0, where the text reads upright from the ground.
fn image_rows(sim: &Simulation, times: &[f64], with_t: bool) -> String {
    let mut out = String::from(if with_t {
        "t_s,sat,x_m,y_m,z_m,dx_m,dy_m,dz_m,live,psi_rad\n"
    } else {
        "sat,x_m,y_m,z_m,dx_m,dy_m,dz_m,live,psi_rad\n"
    });
    // The truth is recorded step by step, so its times never decrease: each time's rows
    // are then one range, found by bisection (for any other order, a scan of the whole
    // truth per time: 241 × 139 200 rows for the frames of a 40 h run).
    let sorted = sim.truth.windows(2).all(|w| w[0].0 <= w[1].0);
    for &t in times {
        let states: Vec<(usize, Cartesian)> = rows_at(&sim.truth, t, sorted)
            .map(|(_, k, s)| (*k, *s))
            .collect();
        if states.is_empty() {
            continue;
        }
        let i = sim.records.partition_point(|r| r.t_s < t);
        let not_live: &[usize] = match sim.records.get(i) {
            Some(r) if r.t_s == t => &r.not_live,
            _ => &[],
        };
        let live: Vec<bool> = states.iter().map(|(k, _)| !not_live.contains(k)).collect();
        let (act, des, psi) = image_positions_about(&states, &live, &sim.pixels, &sim.clock, t);
        for ((((k, _), a), d), l) in states.iter().zip(&act).zip(&des).zip(&live) {
            if with_t {
                out += &format!("{t},");
            }
            out += &format!(
                "{k},{},{},{},{},{},{},{},{psi}\n",
                a.x, a.y, a.z, d.x, d.y, d.z, *l as u8
            );
        }
    }
    out
}

/// The rows of `truth` at time `t`, in their order: by bisection when `sorted` (the
/// times never decrease), else by a scan of all of them.
fn rows_at(
    truth: &[(f64, usize, Cartesian)],
    t: f64,
    sorted: bool,
) -> impl Iterator<Item = &(f64, usize, Cartesian)> {
    let rows = if sorted {
        let a = truth.partition_point(|r| r.0 < t);
        let b = a + truth[a..].partition_point(|r| r.0 <= t);
        &truth[a..b]
    } else {
        truth
    };
    rows.iter().filter(move |r| r.0 == t)
}

/// The communication graph every whole hour and at the last step: rows
/// `t_s,a,b,mutual` (a < b; mutual = 1 when each tracks the other, 0 when one does).
fn edge_rows(sim: &Simulation) -> String {
    let mut out = String::from("t_s,a,b,mutual\n");
    for (t, edges) in &sim.links.frames {
        for (a, b, m) in edges {
            out += &format!("{t},{a},{b},{}\n", u8::from(*m));
        }
    }
    out
}

/// Writes the whole run directory (plots are drawn by `report`).
pub fn write_all(dir: &Path, sim: &Simulation, summary: &Value, log: &str) -> Result<(), String> {
    write(&dir.join("scenario.toml"), &sim.scenario.to_toml())?;
    // truth.csv (itself written in parallel blocks) beside the other tables, on the
    // current rayon pool.
    let (truth, rest) = rayon::join(
        || write_truth(&dir.join("truth.csv"), &sim.truth),
        || write_tables(dir, sim),
    );
    truth?;
    rest?;
    write_summary(dir, summary)?;
    let bad = non_finite(summary);
    if bad.is_empty() {
        write(&dir.join("run.log"), log)
    } else {
        let line = format!(
            "warning: summary.json has values that are not numbers (written as strings, never as null): {}\n",
            bad.join(", ")
        );
        eprint!("{line}");
        write(&dir.join("run.log"), &format!("{log}{line}"))
    }
}

/// The run directory's tables other than truth.csv (steps, images, show, links).
fn write_tables(dir: &Path, sim: &Simulation) -> Result<(), String> {
    write_steps(&dir.join("steps.csv"), sim)?;
    let t_last = sim.records.last().map(|r| r.t_s).unwrap_or(0.0);
    write(
        &dir.join("image_final.csv"),
        &image_rows(sim, &[t_last], false),
    )?;
    let every = (600.0 / sim.step_s).round().max(1.0) as usize;
    let frames: Vec<f64> = sim
        .records
        .iter()
        .step_by(every)
        .map(|r| r.t_s)
        .chain([t_last])
        .collect();
    write(
        &dir.join("image_frames.csv"),
        &image_rows(sim, &frames, true),
    )?;
    crate::show::write_files(dir, sim)?;
    if sim.links.keep_edges {
        write(&dir.join("links_edges.csv"), &edge_rows(sim))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Barrier};

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "skywriter-rundir-{}-{tag}-{}",
            std::process::id(),
            random_suffix()
        ));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn default_dirs_differ_within_one_millisecond() {
        let s = Scenario::from_toml_str("name = \"t\"\n", "t", &[]).unwrap();
        let a = default_dir(&s);
        let b = default_dir(&s);
        assert_ne!(a, b);
        let name = a.file_name().unwrap().to_string_lossy().to_string();
        // t-2026-01-02T03-04-05.678-0123abcd
        assert!(
            name.starts_with("t-") && name.len() == 2 + 23 + 1 + 8,
            "{name}"
        );
        assert!(!name.contains(':'), "{name}");
    }

    #[test]
    fn of_two_launchers_on_one_directory_exactly_one_proceeds() {
        for round in 0..20 {
            let d = tmp(&format!("race{round}"));
            // Every other round the directory exists (empty) beforehand.
            if round % 2 == 1 {
                fs::create_dir_all(&d).unwrap();
            }
            let gate = Arc::new(Barrier::new(2));
            let ts: Vec<_> = (0..2)
                .map(|_| {
                    let (d, gate) = (d.clone(), gate.clone());
                    std::thread::spawn(move || {
                        gate.wait();
                        prepare(&d)
                    })
                })
                .collect();
            let oks = ts
                .into_iter()
                .map(|t| t.join().unwrap())
                .filter(|r| r.is_ok())
                .count();
            assert_eq!(
                oks,
                1,
                "round {round}: {oks} launchers took {}",
                d.display()
            );
            // And a third, later one is refused too.
            assert!(prepare(&d).is_err());
            fs::remove_dir_all(&d).unwrap();
        }
    }

    #[test]
    fn a_directory_is_claimed_once() {
        let d = tmp("claim");
        fs::create_dir_all(&d).unwrap();
        // Two launchers that both found it empty: the second claim fails.
        claim(&d).unwrap();
        let e = claim(&d).unwrap_err();
        assert!(e.contains("another run"), "{e}");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_full_disk_leaves_no_complete_looking_file() {
        if !Path::new("/dev/full").exists() {
            return;
        }
        let d = tmp("full");
        fs::create_dir_all(&d).unwrap();
        let path = d.join("truth.csv");
        // NAME.partial is the disk that is full: every write fails with ENOSPC.
        std::os::unix::fs::symlink("/dev/full", partial_path(&path)).unwrap();
        let rows: Vec<(f64, usize, Cartesian)> = (0..20_000)
            .map(|k| {
                (
                    k as f64,
                    0,
                    Cartesian::new(V3n::new(7e6, 0.0, 0.0), V3n::zeros()),
                )
            })
            .collect();
        let e = write_truth(&path, &rows).unwrap_err();
        assert!(e.contains("No space left"), "{e}");
        assert!(!path.exists(), "truth.csv exists after a failed write");
        // Without the full disk the same rows arrive whole, and no partial file stays.
        fs::remove_file(partial_path(&path)).unwrap();
        write_truth(&path, &rows).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert_eq!(text.lines().count(), 20_001);
        assert!(!partial_path(&path).exists());
        fs::remove_dir_all(&d).unwrap();
    }

    use model::V3 as V3n;

    fn row(t: f64, k: usize, x: f64) -> (f64, usize, Cartesian) {
        let r = V3n::new(7e6 + x, -x / 3.0, 1e-3 * x);
        (t, k, Cartesian::new(r, V3n::new(x.sin(), 7.5e3, -0.1 * x)))
    }

    #[test]
    fn truth_csv_holds_every_row_in_order_across_the_parallel_blocks() {
        let d = tmp("truth-blocks");
        fs::create_dir_all(&d).unwrap();
        let path = d.join("truth.csv");
        // Several blocks of TRUTH_BLOCK rows and a partial one, all rows distinct.
        let rows: Vec<_> = (0..3 * TRUTH_BLOCK + 17)
            .map(|i| row((i / 7) as f64 * 60.0, i % 7, i as f64 * 0.37))
            .collect();
        write_truth(&path, &rows).unwrap();
        let mut want = String::from("t_s,sat,x_m,y_m,z_m,vx_mps,vy_mps,vz_mps\n");
        for (t, k, s) in &rows {
            want += &format!(
                "{t},{k},{},{},{},{},{},{}\n",
                s.r.x, s.r.y, s.r.z, s.v.x, s.v.y, s.v.z
            );
        }
        assert!(
            fs::read_to_string(&path).unwrap() == want,
            "truth.csv differs"
        );
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn the_rows_at_a_time_are_found_alike_by_bisection_and_by_a_scan() {
        // Recorded step by step: several rows per time, times never decreasing.
        let rows: Vec<_> = (0..200)
            .map(|i| row((i / 5) as f64 * 30.0, (i * 3) % 5, i as f64))
            .collect();
        let scan = |t: f64| -> Vec<_> { rows.iter().filter(|r| r.0 == t).collect() };
        for t in [0.0, 30.0, 600.0, 1170.0, 15.0, -1.0, 1e9] {
            let got: Vec<_> = rows_at(&rows, t, true).collect();
            assert_eq!(got, scan(t), "t = {t}");
            assert_eq!(rows_at(&rows, t, false).collect::<Vec<_>>(), scan(t));
        }
        assert_eq!(rows_at(&rows, 600.0, true).count(), 5);
        // Another order: the scan.
        let mut shuffled = rows.clone();
        shuffled.reverse();
        let got: Vec<_> = rows_at(&shuffled, 600.0, false).collect();
        assert_eq!(got.len(), 5);
        assert!(got.iter().all(|r| r.0 == 600.0));
    }

    #[test]
    fn non_finite_numbers_are_strings_never_null() {
        assert_eq!(num(1.5), json!(1.5));
        assert_eq!(num(f64::NAN), json!("NaN"));
        assert_eq!(num(f64::INFINITY), json!("inf"));
        assert_eq!(num(f64::NEG_INFINITY), json!("-inf"));
        let s = Scenario::from_toml_str(
            "name = \"t\"\n",
            "t",
            &[
                "image.pixels=[[0,0],[700,0]]".into(),
                "sim.duration_h=0.05".into(),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(&s).unwrap();
        while !sim.done() {
            sim.step_with(&[None, None]);
        }
        sim.finish();
        sim.records.last_mut().unwrap().image.median_m = f64::NAN;
        sim.dv_drag[1] = f64::INFINITY;
        let v = summary(&sim, "in-process", 1.0, Value::Null, 0, json!([]));
        assert_eq!(v["final_median_m"], json!("NaN"));
        assert_eq!(v["converged_h"], Value::Null, "null keeps meaning never");
        assert_eq!(
            non_finite(&v),
            vec!["dv_drag_mps.max", "dv_drag_mps.mean", "final_median_m"]
        );
        let d = tmp("nan");
        prepare(&d).unwrap();
        write_all(&d, &sim, &v, "log\n").unwrap();
        let text = fs::read_to_string(d.join("summary.json")).unwrap();
        assert!(text.contains("\"final_median_m\": \"NaN\""), "{text}");
        let log = fs::read_to_string(d.join("run.log")).unwrap();
        assert!(
            log.contains("not numbers") && log.contains("final_median_m"),
            "{log}"
        );
        let left: Vec<_> = fs::read_dir(&d)
            .unwrap()
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
            .collect();
        assert!(left.is_empty());
        fs::remove_dir_all(&d).unwrap();
    }
}

#[cfg(test)]
mod steps_csv {
    use super::*;
    use model::aero::Attitude;
    use msgs::Command;

    #[test]
    fn a_clean_run_has_no_nan_in_steps_csv() {
        // Satellite 0 alone at step 0: its agent plans nothing (k = 0, no force), as
        // every law does without peers; 0 · k_true / 0 was NaN in fa1x…fa1z.
        let s = Scenario::from_toml_str(
            "name = \"t\"\n",
            "t",
            &[
                "image.pixels=[[0,0],[700,0]]".into(),
                "sim.duration_h=0.1".into(),
            ],
        )
        .unwrap();
        let mut sim = Simulation::new(&s).unwrap();
        while !sim.done() {
            let cmds: Vec<Option<Command>> = (0..2)
                .map(|k| {
                    sim.prop.bodies[k].separated.then(|| Command {
                        step: sim.step,
                        sat: k,
                        attitude: Attitude::EDGE_ON,
                        ..Default::default()
                    })
                })
                .collect();
            sim.step_with(&cmds);
        }
        sim.finish();
        assert_eq!(sim.rejected.total(), 0);
        let d = std::env::temp_dir().join(format!("skywriter-steps-{}", random_suffix()));
        prepare(&d).unwrap();
        write_steps(&d.join("steps.csv"), &sim).unwrap();
        let text = fs::read_to_string(d.join("steps.csv")).unwrap();
        let bad: Vec<&str> = text.lines().filter(|l| l.contains("NaN")).collect();
        assert!(bad.is_empty(), "{bad:?}");
        assert!(text.lines().count() > 5);
        fs::remove_dir_all(&d).unwrap();
    }
}
