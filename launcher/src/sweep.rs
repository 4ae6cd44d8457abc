//! `skywriter sweep SCENARIO --param KEY=V1,V2,... [--set KEY=VALUE]... [--out DIR]`:
//! one in-process run per value, spread over the cores, and a table (CSV and
//! Markdown) of what came out, and its plot (`sweep.png`, report::sweep).

use crate::{inprocess, rundir};
use msgs::Scenario;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use report::sweep::Row;

/// Columns of the table: (header, JSON pointer into summary.json). The `live_`
/// columns are the image of the satellites whose agent answers (equal to the others
/// without faults); the `links_` and `groups_` ones describe the communication graph
/// at the end and the image of each of its components on its own (docs/links.md).
pub const COLUMNS: &[(&str, &str)] = &[
    ("converged_h", "/converged_h"),
    ("converged_strict_h", "/converged_strict_h"),
    ("image_formed_h", "/image_formed_h"),
    ("final_median_m", "/final_median_m"),
    ("final_rms_m", "/final_rms_m"),
    ("final_max_m", "/final_max_m"),
    ("final_in_place_frac", "/final_in_place_frac"),
    ("live_final_median_m", "/final_live/median_m"),
    ("live_final_in_place_frac", "/final_live/in_place_frac"),
    ("altitude_start_km", "/altitude_start_km"),
    ("altitude_end_km", "/altitude_end_km"),
    ("reentry_h", "/reentry_h"),
    ("links_final_components", "/links/final_components"),
    ("links_mean_neighbors", "/links/mean_neighbors"),
    ("groups_final_median_m", "/links/final_groups_median_m"),
    (
        "groups_final_in_place_frac",
        "/links/final_groups_in_place_frac",
    ),
];

/// A summary value by JSON pointer (null when absent).
fn at<'a>(summary: &'a Value, pointer: &str) -> &'a Value {
    summary.pointer(pointer).unwrap_or(&Value::Null)
}

fn cell(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x.abs() >= 100.0 {
                format!("{x:.0}")
            } else {
                format!("{x:.2}")
            }
        }
        other => other.to_string(),
    }
}

/// Runs the sweep; returns the rows in the order of the values.
pub fn sweep(
    s0: &Path,
    param: &str,
    sets: &[String],
    workers: usize,
    quiet: bool,
) -> Result<(String, Vec<Row>), String> {
    let (key, values) = param
        .split_once('=')
        .ok_or_else(|| format!("--param {param}: expected KEY=V1,V2,..."))?;
    let values: Vec<String> = values
        .split(',')
        .map(|v| v.trim().to_string())
        .filter(|v| !v.is_empty())
        .collect();
    if values.is_empty() {
        return Err(format!("--param {param}: no values"));
    }
    // Validate every variant before running any: the scenario with the --set values
    // first (its errors are theirs), then each value of --param (its errors name it).
    // `K1+K2=V,…` sets several keys to the same value (atmosphere.f107+atmosphere.f81=70,150).
    Scenario::from_file(s0, sets).map_err(|e| e.to_string())?;
    let mut scenarios = Vec::new();
    for v in &values {
        let mut all = sets.to_vec();
        let mine: Vec<String> = key
            .split('+')
            .map(|k| format!("{}={v}", k.trim()))
            .collect();
        all.extend(mine.iter().cloned());
        let sc = Scenario::from_file(s0, &all)
            .map_err(|e| param_error(s0, sets, &mine, key, v, &e.to_string()))?;
        scenarios.push(sc);
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(workers.max(1))
        .build()
        .map_err(|e| format!("sweep workers: {e}"))?;
    let results: Vec<Result<Value, String>> = pool.install(|| {
        use rayon::prelude::*;
        scenarios
            .par_iter()
            .zip(values.par_iter())
            .map(|(sc, v)| {
                let t0 = Instant::now();
                let out = inprocess::run_full(sc, 1, &mut |_, _, _| {}).map(|(sim, info)| {
                    let mut sm = rundir::summary(
                        &sim,
                        "in-process",
                        t0.elapsed().as_secs_f64(),
                        Value::Null,
                        0,
                        Value::Array(vec![]),
                    );
                    info.add_to_summary(&mut sm);
                    sm
                });
                if !quiet {
                    match &out {
                        Ok(sm) => eprintln!(
                            "  {key} = {v}: converged_h {} (strict {}), image_formed_h {} ({:.1} s)",
                            cell(&sm["converged_h"]),
                            cell(&sm["converged_strict_h"]),
                            cell(&sm["image_formed_h"]),
                            t0.elapsed().as_secs_f64()
                        ),
                        Err(e) => eprintln!("  {key} = {v}: failed: {e}"),
                    }
                }
                out
            })
            .collect()
    });
    let mut rows = Vec::new();
    for (v, r) in values.iter().zip(results) {
        rows.push(Row {
            value: v.clone(),
            summary: r?,
        });
    }
    Ok((key.to_string(), rows))
}

/// An error of one --param value, named as such: the scenario loader reports overrides
/// as `FILE with --set K=V …: why` or `FILE: why`; the --set part of that is the
/// variant's own value here.
fn param_error(s0: &Path, sets: &[String], mine: &[String], key: &str, v: &str, e: &str) -> String {
    let origin = s0.display().to_string();
    let mut all = sets.to_vec();
    all.extend(mine.iter().cloned());
    let why = e
        .strip_prefix(&format!("{origin} with --set {}: ", all.join(" ")))
        .or_else(|| e.strip_prefix(&format!("{origin}: ")))
        .unwrap_or(e);
    // Messages that quote the override by its --set name.
    let why = mine.iter().fold(why.to_string(), |w, m| {
        w.replace(&format!("--set {m}"), &format!("--param {m}"))
    });
    format!("{origin}: --param {key}: value {v:?}: {why}")
}

/// The table as CSV.
pub fn csv(key: &str, rows: &[Row]) -> String {
    let mut out = format!(
        "{key},{}\n",
        COLUMNS.iter().map(|c| c.0).collect::<Vec<_>>().join(",")
    );
    for r in rows {
        let cells: Vec<String> = COLUMNS
            .iter()
            .map(|(_, k)| match at(&r.summary, k) {
                Value::Null => String::new(),
                v => v.to_string(),
            })
            .collect();
        out += &format!("{},{}\n", r.value, cells.join(","));
    }
    out
}

/// The table as Markdown.
pub fn markdown(key: &str, rows: &[Row]) -> String {
    let mut out = format!(
        "| {key} | {} |\n",
        COLUMNS.iter().map(|c| c.0).collect::<Vec<_>>().join(" | ")
    );
    out += &format!("|{}\n", "---|".repeat(COLUMNS.len() + 1));
    for r in rows {
        let cells: Vec<String> = COLUMNS
            .iter()
            .map(|(_, k)| cell(at(&r.summary, k)))
            .collect();
        out += &format!("| {} | {} |\n", r.value, cells.join(" | "));
    }
    out
}

/// `skywriter sweep`: runs and writes DIR/sweep.csv, DIR/sweep.md, DIR/summaries.json
/// and DIR/sweep.png.
pub fn run(
    s0: &Path,
    param: &str,
    sets: &[String],
    out: Option<PathBuf>,
    workers: usize,
    quiet: bool,
) -> Result<PathBuf, String> {
    let (key, rows) = sweep(s0, param, sets, workers, quiet)?;
    let name = Scenario::from_file(s0, sets)
        .map_err(|e| e.to_string())?
        .name;
    // Unique like a run directory (time to the ms and a random suffix), created
    // atomically: a second identical sweep gets its own directory.
    let dir = out.unwrap_or_else(|| {
        rundir::unique_dir(&format!("sweep-{name}-{}", key.replace(['.', '+'], "_")))
    });
    rundir::prepare(&dir)?;
    let md = markdown(&key, &rows);
    rundir::write_file(&dir.join("sweep.csv"), csv(&key, &rows))?;
    rundir::write_file(&dir.join("sweep.md"), &md)?;
    let all: Vec<Value> = rows
        .iter()
        .map(|r| serde_json::json!({"value": r.value, "summary": r.summary}))
        .collect();
    rundir::write_file(
        &dir.join("summaries.json"),
        serde_json::to_string_pretty(&all).unwrap_or_default(),
    )?;
    println!("{md}");
    crate::report::sweep::write_png(&dir, &name, &key, &rows)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S0: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/ipm-350km.toml");

    #[test]
    fn a_bad_param_value_is_named_as_a_param_and_a_bad_set_as_a_set() {
        let e = sweep(Path::new(S0), "control.phase=fixed,bogus", &[], 1, true).unwrap_err();
        assert!(
            e.contains("--param control.phase: value \"bogus\"") && !e.contains("--set"),
            "{e}"
        );
        // An impossible value (the validator's message), also named as the --param's.
        let e = sweep(Path::new(S0), "orbit.altitude_km=350,-5", &[], 1, true).unwrap_err();
        assert!(e.contains("--param orbit.altitude_km: value \"-5\""), "{e}");
        assert!(e.contains("altitude_km"), "{e}");
        // A bad --set stays a --set error.
        let e = sweep(
            Path::new(S0),
            "control.phase=fixed,tracking",
            &["control.law=bogus".into()],
            1,
            true,
        )
        .unwrap_err();
        assert!(e.contains("--set") && !e.contains("--param"), "{e}");
    }
}
