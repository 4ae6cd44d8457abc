//! `skywriter run SCENARIO [--in-process] [--out DIR] [--set KEY=VALUE]...`

use crate::{inprocess, processes, rundir};
use msgs::Scenario;
use serde_json::Value;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `skywriter run`.
pub struct RunArgs {
    pub scenario: PathBuf,
    pub in_process: bool,
    pub out: Option<PathBuf>,
    pub set: Vec<String>,
    pub quiet: bool,
    /// Serve a live page at this address (`--view`).
    pub view: Option<std::net::SocketAddr>,
    /// Keep serving the finished run until Ctrl-C (`--view-keep`).
    pub view_keep: bool,
    /// At most so many steps per wall second (`--pace`).
    pub pace: Option<f64>,
    /// Processes mode only: options for tests (run id, failure injection).
    pub proc: processes::ProcOptions,
}

/// What the progress line says about the image at one step: the live swarm's fraction
/// of pixels in place and, when some satellite in the swarm is not live, that of all
/// (docs/design.md, Image metrics: headlines describe the live swarm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Headline {
    /// Fraction of pixels in place, all satellites in the swarm.
    pub in_place_all: f64,
    /// The same for the live satellites (those whose agent answered the step).
    pub in_place_live: f64,
    pub live: usize,
    /// Satellites in the swarm (separated, not left).
    pub in_swarm: usize,
    /// Satellites of the scenario.
    pub satellites: usize,
}

impl Headline {
    /// Every satellite live: one figure (the world's old progress line).
    pub fn all(in_place: f64) -> Self {
        Headline {
            in_place_all: in_place,
            in_place_live: in_place,
            live: 0,
            in_swarm: 0,
            satellites: 0,
        }
    }

    /// The headline of a step record.
    pub fn of(r: &world::simulation::StepRecord, satellites: usize) -> Self {
        Headline {
            in_place_all: r.image.in_place_frac,
            in_place_live: r.image_live.in_place_frac,
            live: r.live,
            in_swarm: r.separated,
            satellites,
        }
    }

    /// The world's progress line: `progress DONE TOTAL ALL LIVE_FRAC LIVE IN_SWARM N`.
    pub fn parse(f: &[&str]) -> Option<Self> {
        match f {
            [frac] => frac.parse().ok().map(Headline::all),
            [all, live_frac, live, in_swarm, n] => Some(Headline {
                in_place_all: all.parse().ok()?,
                in_place_live: live_frac.parse().ok()?,
                live: live.parse().ok()?,
                in_swarm: in_swarm.parse().ok()?,
                satellites: n.parse().ok()?,
            }),
            _ => None,
        }
    }

    /// Whether some satellite of the scenario is not live (dead, frozen, late, left).
    pub fn degraded(&self) -> bool {
        self.live < self.satellites
    }

    /// `in place 56.0%`, and when some satellite is not live
    /// `in place 56.0% (57 of 58 live; all 58 in the swarm: 0.0%)`.
    pub fn text(&self) -> String {
        let mut s = format!("in place {:>5.1}%", 100.0 * self.in_place_live);
        if self.degraded() {
            s += &format!(" ({} of {} live", self.live, self.satellites);
            if self.in_swarm > self.live {
                s += &format!(
                    "; all {} in the swarm: {:.1}%",
                    self.in_swarm,
                    100.0 * self.in_place_all
                );
            }
            s.push(')');
        }
        s
    }
}

/// Progress printing: on a terminal one updating line, otherwise a plain line every 5 %.
/// The line at `done` steps describes the state at `done · step_s` (the record made
/// after `done` steps), so its last one agrees with the done line.
pub struct Progress {
    start: Instant,
    tty: bool,
    quiet: bool,
    last_pct: i64,
    pub log: String,
    step_s: f64,
    /// A terminal line is showing (to be ended before the next plain line).
    open: Option<String>,
    /// The step of the last plain progress line.
    printed: Option<u64>,
}

impl Progress {
    pub fn new(quiet: bool, step_s: f64) -> Self {
        Self {
            start: Instant::now(),
            tty: std::io::stderr().is_terminal(),
            quiet,
            last_pct: -1,
            log: String::new(),
            step_s,
            open: None,
            printed: None,
        }
    }

    pub fn line(&mut self, s: &str) {
        self.log.push_str(s);
        self.log.push('\n');
        if !self.quiet {
            if self.open.is_some() {
                eprint!("\r\x1b[2K");
            }
            eprintln!("{s}");
            if let Some(m) = &self.open {
                eprint!("{m}");
            }
        }
    }

    /// The progress line after `done` of `total` steps.
    pub fn format(&self, done: u64, total: u64, h: &Headline) -> String {
        let pct = 100 * done / total.max(1);
        let el = self.start.elapsed().as_secs_f64();
        format!(
            "[{:>5.1}/{:.1} h] {:>3}%  {:>7.0} steps/s  {}",
            done as f64 * self.step_s / 3600.0,
            total as f64 * self.step_s / 3600.0,
            pct,
            done as f64 / el.max(1e-9),
            h.text()
        )
    }

    pub fn update(&mut self, done: u64, total: u64, h: &Headline) {
        let pct = (100 * done / total.max(1)) as i64;
        if self.tty && !self.quiet {
            let msg = self.format(done, total, h);
            if done == total {
                eprintln!("\r\x1b[2K{msg}");
                self.log.push_str(&msg);
                self.log.push('\n');
                self.open = None;
                self.printed = Some(done);
            } else if pct != self.last_pct {
                eprint!("\r\x1b[2K{msg}");
                self.open = Some(msg);
            }
        } else if pct / 5 != self.last_pct / 5 || done == total {
            let msg = self.format(done, total, h);
            self.line(&msg);
            self.printed = Some(done);
        }
        self.last_pct = pct;
    }

    /// The last progress line (`done` may be short of `total` when the run ended early):
    /// ends the terminal line and logs it.
    pub fn finish(&mut self, done: u64, total: u64, h: &Headline) {
        let msg = self.format(done, total, h);
        if self.open.take().is_some() {
            eprintln!("\r\x1b[2K{msg}");
            self.log.push_str(&msg);
            self.log.push('\n');
            self.printed = Some(done);
        } else if self.printed != Some(done) {
            self.line(&msg);
            self.printed = Some(done);
        }
    }
}

pub fn threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .min(8)
}

/// Runs a scenario and writes its run directory; returns the directory. With `--view`
/// the live page is served while it runs (and after it, with `--view-keep`).
pub fn run(a: &RunArgs) -> Result<PathBuf, String> {
    let s = Scenario::from_file(&a.scenario, &a.set).map_err(|e| e.to_string())?;
    if !a.in_process {
        // Before the directory exists: a refused run leaves nothing.
        processes::check(&s)?;
    }
    let n = s.satellites().map_err(|e| e.to_string())?;
    let dir = a.out.clone().unwrap_or_else(|| rundir::default_dir(&s));
    // The page first: a port in use fails before the run directory is made.
    let page = match a.view {
        Some(b) => Some(
            crate::page::Page::start(b, &s, &dir, a.in_process, a.pace)
                .map_err(|e| format!("--view: {e}"))?,
        ),
        None => None,
    };
    rundir::prepare(&dir)?;
    if let Some(page) = &page {
        crate::page::announce(&page.server, &format!("live page of {}", s.name));
    }
    let result = run_in(a, &s, n, &dir, page.as_ref());
    if let Some(page) = page {
        page.finish(&result);
        if a.view_keep && result.is_ok() {
            eprintln!("view: the run has ended; serving it as a replay until Ctrl-C");
            page.keep()?;
        }
    }
    result
}

fn run_in(
    a: &RunArgs,
    s: &Scenario,
    n: usize,
    dir: &Path,
    page: Option<&crate::page::Page>,
) -> Result<PathBuf, String> {
    let dir = dir.to_path_buf();
    let s = s.clone();
    let mut p = Progress::new(a.quiet, s.sim.step_s);
    if !a.in_process {
        p.line(&format!(
            "skywriter: {} — {n} satellites, {} h, processes (world + {n} agents over iceoryx2, deadline {} ms) → {}",
            s.name,
            s.sim.duration_h,
            s.sim.deadline_ms,
            dir.display()
        ));
        let mut opts = a.proc.clone();
        opts.page = page.map(|pg| pg.proc_hook());
        opts.pace = a.pace;
        let r = processes::run(&s, &dir, &mut p, &opts)?;
        let summary = r.summary;
        let wall = summary["wall_s"].as_f64().unwrap_or(f64::NAN);
        let lat = &summary["latency_us"];
        p.line(&done_line(
            &summary,
            wall,
            &format!(
                "; round trip p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs; {} missed commands",
                lat["p50"].as_f64().unwrap_or(f64::NAN),
                lat["p99"].as_f64().unwrap_or(f64::NAN),
                lat["max"].as_f64().unwrap_or(f64::NAN),
                summary["missed_commands"].as_u64().unwrap_or(0),
            ),
        ));
        // run.log: the launcher's lines around the world's own log.
        let log_path = dir.join("run.log");
        let world_log = std::fs::read_to_string(&log_path).unwrap_or_default();
        rundir::write_file(&log_path, format!("{}{world_log}", p.log))?;
        report(&dir)?;
        return Ok(dir);
    }
    p.line(&format!(
        "skywriter: {} — {n} satellites, {} h, in-process on {} threads → {}",
        s.name,
        s.sim.duration_h,
        threads(),
        dir.display()
    ));
    let t0 = Instant::now();
    let (sim, info) = {
        let mut told = 0;
        let mut cb = |sim: &world::Simulation| {
            for d in &sim.departures[told..] {
                p.line(&departure_line(d));
            }
            told = sim.departures.len();
            if let Some(r) = sim.records.last() {
                p.update(sim.step, sim.n_steps, &Headline::of(r, sim.satellites()));
            }
        };
        let mut page_hooks = page.map(|pg| pg.hooks());
        let mut pace_hooks = match (page, a.pace) {
            (None, Some(pace)) => Some(crate::page::PaceHooks::new(n, pace)),
            _ => None,
        };
        let hooks: Option<&mut dyn inprocess::Hooks> = match (&mut page_hooks, &mut pace_hooks) {
            (Some(h), _) => Some(h),
            (None, Some(h)) => Some(h),
            _ => None,
        };
        inprocess::run_hooked(&s, threads(), &mut cb, hooks)?
    };
    if let Some(r) = sim.records.last() {
        p.finish(sim.step, sim.n_steps, &Headline::of(r, sim.satellites()));
    }
    // `loop_s`: the run itself; `wall_s` (set below, once the run directory's tables are
    // written) spans what the processes mode's does: the run and its tables.
    let loop_s = t0.elapsed().as_secs_f64();
    let mut summary = rundir::summary(
        &sim,
        "in-process",
        loop_s,
        Value::Null,
        0,
        Value::Array(vec![]),
    );
    summary["loop_s"] = serde_json::json!(loop_s);
    info.add_to_summary(&mut summary);
    let late = info.faults.not_reached();
    if late > 0 {
        p.line(&format!(
            "{late} scheduled fault operation(s) after the end of the run, not injected"
        ));
    }
    for f in &info.faults.log {
        p.line(&format!(
            "step {} ({:.3} h): fault {} sat {}: {}",
            f["step"],
            f["at_h"].as_f64().unwrap_or(f64::NAN),
            f["action"].as_str().unwrap_or("?"),
            f["sat"],
            f["result"].as_str().unwrap_or("?")
        ));
    }
    rundir::write_all(&dir, &sim, &summary, &p.log)?;
    let wall = t0.elapsed().as_secs_f64();
    summary["wall_s"] = serde_json::json!(wall);
    rundir::write_summary(&dir, &summary)?;
    let done = done_line(&summary, wall, "");
    p.line(&done);
    rundir::append_file(&dir.join("run.log"), &format!("{done}\n"))?;
    report(&dir)?;
    Ok(dir)
}

/// The log line of a satellite that left the swarm.
pub fn departure_line(d: &world::simulation::Departure) -> String {
    let why = match d.reason {
        world::simulation::LeaveReason::Reentry => {
            format!("re-entered ({:.1} km)", d.altitude_km)
        }
        world::simulation::LeaveReason::NonFinite => {
            "stopped: its integrated state was not finite".to_string()
        }
    };
    format!(
        "step {} ({:.3} h): satellite {} {why}; it leaves the swarm",
        d.step,
        d.t_s / 3600.0,
        d.sat
    )
}

fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

/// The done line of a run, from its summary: the live swarm's headline (and, when some
/// satellite is not live, "57 of 58 live" and the figures of all satellites in the swarm
/// beside it), the altitudes, the satellites that left the swarm; `tail` is the mode's
/// own part (latency).
pub fn done_line(summary: &Value, wall: f64, tail: &str) -> String {
    let n = summary["satellites"].as_u64().unwrap_or(0);
    let fl = &summary["final_live"];
    let live = fl["satellites"].as_u64().unwrap_or(n);
    let in_swarm = summary["final_in_swarm"].as_u64().unwrap_or(n);
    let times = |pre: &str| {
        format!(
            "converged_h {} (strict {}), image_formed_h {}",
            fmt_h(&summary[format!("{pre}converged_h")]),
            fmt_h(&summary[format!("{pre}converged_strict_h")]),
            fmt_h(&summary[format!("{pre}image_formed_h")]),
        )
    };
    let mut s = format!("done in {wall:.1} s: ");
    if in_swarm == 0 {
        s += &format!(
            "no satellite left in the swarm; at {:.1} h, the last image: ",
            num(&summary["final_t_h"])
        );
    }
    if live < n && in_swarm > 0 {
        s += &format!(
            "{live} of {n} live: {}, final median error {:.0} m, in place {:.0}%",
            times("live_"),
            num(&fl["median_m"]),
            100.0 * num(&fl["in_place_frac"]),
        );
        if in_swarm > live {
            s += &format!(
                "; all {in_swarm} in the swarm: {}, median {:.0} m, in place {:.0}%",
                times(""),
                num(&summary["final_median_m"]),
                100.0 * num(&summary["final_in_place_frac"]),
            );
        }
    } else {
        s += &format!(
            "{}, final median error {:.0} m, in place {:.0}%",
            times(""),
            num(&summary["final_median_m"]),
            100.0 * num(&summary["final_in_place_frac"]),
        );
    }
    s += &format!(
        ", altitude {:.1} → {:.1} km",
        num(&summary["altitude_start_km"]),
        num(&summary["altitude_end_km"]),
    );
    if let Some(left) = summary["left_swarm"].as_array().filter(|l| !l.is_empty()) {
        let what: Vec<String> = left
            .iter()
            .map(|d| {
                format!(
                    "{} {} at {:.1} h",
                    d["sat"],
                    if d["reason"] == "reentry" {
                        "re-entered"
                    } else {
                        "stopped (non-finite state)"
                    },
                    num(&d["t_h"])
                )
            })
            .collect();
        s += &format!(
            "; {} left the swarm: {}{}",
            left.len(),
            what.join(", "),
            if summary["stop_on_reentry"] == true && !summary["reentry_h"].is_null() {
                " (sim.stop_on_reentry: the run ended there)"
            } else {
                ""
            }
        );
    }
    s + tail
}

fn fmt_h(v: &Value) -> String {
    v.as_f64()
        .map(|h| format!("{h:.1} h"))
        .unwrap_or_else(|| "never".into())
}

/// Draws the plots of a run directory (PNG).
pub fn report(dir: &Path) -> Result<(), String> {
    crate::report::draw_all(dir, &crate::report::ReportOptions::default()).map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn healthy() -> Value {
        json!({
            "satellites": 58, "final_in_swarm": 58,
            "converged_h": 18.2, "converged_strict_h": 39.1, "image_formed_h": null,
            "final_median_m": 301.2, "final_in_place_frac": 0.62,
            "final_live": {"satellites": 58, "median_m": 301.2, "in_place_frac": 0.62},
            "live_converged_h": 18.2, "live_converged_strict_h": 39.1, "live_image_formed_h": null,
            "altitude_start_km": 344.6, "altitude_end_km": 320.6,
            "left_swarm": [], "reentry_h": null, "stop_on_reentry": false,
        })
    }

    #[test]
    fn the_done_line_of_a_healthy_run_has_both_convergence_times() {
        let l = done_line(&healthy(), 6.1, "");
        assert_eq!(
            l,
            "done in 6.1 s: converged_h 18.2 h (strict 39.1 h), image_formed_h never, \
             final median error 301 m, in place 62%, altitude 344.6 → 320.6 km"
        );
    }

    #[test]
    fn after_a_fault_the_done_line_describes_the_live_swarm_with_all_beside() {
        // The case: one agent killed, 57 of 58 live; its satellite 52 km away.
        let mut s = healthy();
        s["final_live"] = json!({"satellites": 57, "median_m": 331.0, "in_place_frac": 0.56});
        s["live_converged_h"] = json!(19.4);
        s["converged_h"] = json!(null);
        s["converged_strict_h"] = json!(null);
        s["final_median_m"] = json!(52005.0);
        s["final_in_place_frac"] = json!(0.0);
        let l = done_line(&s, 9.0, "");
        assert!(
            l.starts_with(
                "done in 9.0 s: 57 of 58 live: converged_h 19.4 h (strict 39.1 h), \
                 image_formed_h never, final median error 331 m, in place 56%; \
                 all 58 in the swarm: converged_h never (strict never), image_formed_h never, \
                 median 52005 m, in place 0%"
            ),
            "{l}"
        );
        // A re-entry: one left the swarm, the others all live.
        let mut s = healthy();
        s["final_in_swarm"] = json!(57);
        s["final_live"]["satellites"] = json!(57);
        s["left_swarm"] = json!([{"sat": 40, "t_h": 31.17, "step": 1870, "reason": "reentry", "altitude_km": 91.5}]);
        s["reentry_h"] = json!(31.17);
        let l = done_line(&s, 9.0, "");
        assert!(l.contains(": 57 of 58 live: converged_h"), "{l}");
        assert!(!l.contains("all 57 in the swarm"), "{l}");
        assert!(
            l.ends_with("; 1 left the swarm: 40 re-entered at 31.2 h"),
            "{l}"
        );
        s["stop_on_reentry"] = json!(true);
        assert!(done_line(&s, 9.0, "").ends_with("(sim.stop_on_reentry: the run ended there)"));
    }

    #[test]
    fn the_progress_headline_names_the_live_swarm_when_some_are_not() {
        let all = Headline {
            in_place_all: 0.552,
            in_place_live: 0.552,
            live: 58,
            in_swarm: 58,
            satellites: 58,
        };
        assert_eq!(all.text(), "in place  55.2%");
        let dead = Headline {
            in_place_all: 0.0,
            in_place_live: 0.561,
            live: 57,
            in_swarm: 58,
            satellites: 58,
        };
        assert_eq!(
            dead.text(),
            "in place  56.1% (57 of 58 live; all 58 in the swarm: 0.0%)"
        );
        // The world's line, new and old forms.
        assert_eq!(
            Headline::parse(&["0", "0.561", "57", "58", "58"]),
            Some(dead)
        );
        assert_eq!(Headline::parse(&["0.5"]), Some(Headline::all(0.5)));
        assert_eq!(Headline::parse(&["x"]), None);
        assert!(!Headline::all(0.5).degraded());
    }

    #[test]
    fn the_last_progress_line_is_the_final_state() {
        // The observer's last call is after the final record: what the progress line
        // shows at 100 % is what summary.json and the done line report.
        let s = Scenario::from_toml_str(
            "name = \"p\"\n",
            "test",
            &[
                "sim.duration_h=1".into(),
                "image.pixels=[[0,0],[700,0],[0,700],[700,700]]".into(),
            ],
        )
        .unwrap();
        let mut seen: Vec<(u64, usize, f64)> = Vec::new();
        let (sim, _) = inprocess::run_observed(&s, 1, &mut |sim: &world::Simulation| {
            let r = sim.records.last().unwrap();
            seen.push((sim.step, sim.records.len(), r.image.in_place_frac));
        })
        .unwrap();
        let last = *seen.last().unwrap();
        assert_eq!((last.0, last.1), (sim.n_steps, sim.n_steps as usize + 1));
        // Every call: the newest record is the state after `step` steps.
        assert!(seen.iter().all(|(k, n, _)| *n as u64 == k + 1));
        let summary = rundir::summary(&sim, "in-process", 0.0, Value::Null, 0, Value::Null);
        assert_eq!(summary["final_in_place_frac"].as_f64(), Some(last.2));
    }
}
