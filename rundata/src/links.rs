//! The communication graph's files (runs with imperfect links or link faults,
//! docs/links.md): the `links_*` columns of `steps.csv`, `links_edges.csv` (the graph
//! every whole hour and at the last step), `image_frames.csv` with the satellite of
//! each row, and the `[links]` settings and link faults of `summary.json`.

use crate::csv::read_columns;
use crate::image::Pixel;
use std::path::Path;

/// The link columns of `steps.csv`.
#[derive(Debug, Clone, Default)]
pub struct LinkSteps {
    pub t_h: Vec<f64>,
    pub components: Vec<f64>,
    pub largest: Vec<f64>,
    pub nodes: Vec<f64>,
    pub heard: Vec<f64>,
    pub known: Vec<f64>,
    pub age_s: Vec<f64>,
    pub median_m: Vec<f64>,
    pub groups_median_m: Vec<f64>,
    pub in_place: Vec<f64>,
    pub groups_in_place: Vec<f64>,
}

impl LinkSteps {
    /// None for a run directory written before the link columns existed.
    pub fn load(path: &Path) -> Result<Option<Self>, String> {
        const COLS: [&str; 11] = [
            "t_s",
            "links_components",
            "links_largest",
            "links_nodes",
            "links_heard_mean",
            "links_known_mean",
            "links_age_mean_s",
            "median_m",
            "links_groups_median_m",
            "in_place_frac",
            "links_groups_in_place_frac",
        ];
        let mut c = match read_columns(path, &COLS) {
            Ok(c) => c,
            Err(e) if e.contains("missing column") => return Ok(None),
            Err(e) => return Err(e),
        };
        Ok(Some(LinkSteps {
            t_h: c.take(0).into_iter().map(|t| t / 3600.0).collect(),
            components: c.take(1),
            largest: c.take(2),
            nodes: c.take(3),
            heard: c.take(4),
            known: c.take(5),
            age_s: c.take(6),
            median_m: c.take(7),
            groups_median_m: c.take(8),
            in_place: c.take(9),
            groups_in_place: c.take(10),
        }))
    }
}

/// From summary.json: the `[links]` settings in words, and the link faults (time h,
/// action). A missing file gives neither.
pub fn describe(path: &Path) -> Result<(String, Vec<(f64, String)>), String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(_) => return Ok((String::new(), Vec::new())),
    };
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("summary.json: not valid JSON: {e}"))?;
    let l = &v["links"];
    let mut parts = Vec::new();
    match (l["model"].as_str(), l["range_m"].as_f64()) {
        (Some("range"), Some(r)) => parts.push(format!("range {} km", r / 1000.0)),
        (Some(m), _) => parts.push(format!("model {m}")),
        _ => {}
    }
    if let Some(k) = l["max_neighbors"].as_u64().filter(|k| *k > 0) {
        parts.push(format!("{k} nearest"));
    }
    if let Some(p) = l["loss"].as_f64().filter(|p| *p > 0.0) {
        parts.push(format!("loss {p}"));
    }
    if let Some(d) = l["latency_steps"].as_u64().filter(|d| *d > 0) {
        parts.push(format!("latency {d} steps"));
    }
    if let Some(p) = l["period_steps"].as_u64().filter(|p| *p > 1) {
        parts.push(format!("every {p} steps"));
    }
    let faults = v["faults"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|f| {
                    let action = f["action"].as_str()?;
                    matches!(action, "partition" | "partition_end" | "jam" | "jam_end")
                        .then(|| Some((f["at_h"].as_f64()?, action.to_string())))?
                })
                .collect()
        })
        .unwrap_or_default();
    Ok((parts.join(", "), faults))
}

/// One frame of the graph: time (h) and the edges (a, b, mutual).
pub type EdgeFrame = (f64, Vec<(usize, usize, bool)>);

/// `links_edges.csv`, grouped by time.
pub fn load_edges(path: &Path) -> Result<Vec<EdgeFrame>, String> {
    let mut c = read_columns(path, &["t_s", "a", "b", "mutual"])?;
    let (t, a, b, m) = (c.take(0), c.take(1), c.take(2), c.take(3));
    let mut frames: Vec<EdgeFrame> = Vec::new();
    for i in 0..t.len() {
        if !(t[i].is_finite() && a[i] >= 0.0 && b[i] >= 0.0) {
            continue;
        }
        let e = (a[i] as usize, b[i] as usize, m[i] > 0.5);
        let th = t[i] / 3600.0;
        match frames.last_mut() {
            Some((ft, v)) if *ft == th => v.push(e),
            _ => frames.push((th, vec![e])),
        }
    }
    Ok(frames)
}

/// One frame of `image_frames.csv`: (time h, [(sat, pixel)]).
pub type SatFrame = (f64, Vec<(usize, Pixel)>);

/// `image_frames.csv` with the satellite of each row.
pub fn load_sat_frames(path: &Path) -> Result<Vec<SatFrame>, String> {
    let mut c = read_columns(
        path,
        &["t_s", "sat", "x_m", "y_m", "z_m", "dx_m", "dy_m", "dz_m"],
    )?;
    let t = c.take(0);
    let sat = c.take(1);
    let (x, y, z, dx, dy, dz) = (
        c.take(2),
        c.take(3),
        c.take(4),
        c.take(5),
        c.take(6),
        c.take(7),
    );
    let mut frames: Vec<(f64, Vec<(usize, Pixel)>)> = Vec::new();
    for i in 0..t.len() {
        if !(t[i].is_finite() && sat[i] >= 0.0) {
            continue;
        }
        let p = Pixel::at(x[i], y[i], z[i], dx[i], dy[i], dz[i]);
        let th = t[i] / 3600.0;
        let k = sat[i] as usize;
        match frames.last_mut() {
            // A time written twice (the last step is also a 10-min frame): once.
            Some((ft, v)) if *ft == th => {
                if !v.iter().any(|(s, _)| *s == k) {
                    v.push((k, p))
                }
            }
            _ => frames.push((th, vec![(k, p)])),
        }
    }
    Ok(frames)
}
