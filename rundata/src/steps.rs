//! `steps.csv`: the per-step records of a run.

use crate::csv::read_columns;
use msgs::frame::Row;
use std::path::Path;

/// The per-step time series of `steps.csv` (only the columns the plots use).
#[derive(Debug, Clone, Default)]
pub struct Steps {
    /// The control step of each row.
    pub step: Vec<f64>,
    /// Time in hours.
    pub t_h: Vec<f64>,
    /// Separated satellites.
    pub separated: Vec<f64>,
    /// 90th percentile of the observer-plane error, m.
    pub plane_p90_m: Vec<f64>,
    pub n: Vec<f64>,
    pub plane_rms_m: Vec<f64>,
    pub rms_m: Vec<f64>,
    pub max_m: Vec<f64>,
    pub median_m: Vec<f64>,
    pub in_place_frac: Vec<f64>,
    /// Error of satellite 2 relative to satellite 1: x, y, z (m).
    pub pair_e: [Vec<f64>; 3],
    /// Commanded control u of satellite 1 (m/s²).
    pub u1: [Vec<f64>; 3],
    /// Force wanted after mapping (m/s²).
    pub fw1: [Vec<f64>; 3],
    /// Force actually applied (m/s²).
    pub fa1: [Vec<f64>; 3],
    pub alt_mean_km: Vec<f64>,
    pub alt_min_km: Vec<f64>,
    pub alt_max_km: Vec<f64>,
    pub rho1: Vec<f64>,
    /// Satellites with a fresh command (empty for runs written before faults were recorded).
    pub live: Vec<f64>,
    /// The image of the live satellites alone: median 3-D error and fraction in place.
    pub live_median_m: Vec<f64>,
    pub live_in_place_frac: Vec<f64>,
    /// 90th percentile of the observer-plane error of the live satellites, m.
    pub live_plane_p90_m: Vec<f64>,
    /// The live image's RMS and largest 3-D error and RMS in the image plane, and the
    /// satellites that have left the swarm (empty for older runs).
    pub live_rms_m: Vec<f64>,
    pub live_max_m: Vec<f64>,
    pub live_plane_rms_m: Vec<f64>,
    pub left: Vec<f64>,
}

/// The columns of `steps.csv` as the simulation writes them.
pub const STEPS_COLUMNS: [&str; 37] = [
    "step",
    "t_s",
    "separated",
    "n",
    "plane_rms_m",
    "plane_max_m",
    "plane_p90_m",
    "rms_m",
    "max_m",
    "median_m",
    "in_place_frac",
    "phase",
    "pair_ex_m",
    "pair_ey_m",
    "pair_ez_m",
    "u1x",
    "u1y",
    "u1z",
    "fw1x",
    "fw1y",
    "fw1z",
    "fa1x",
    "fa1y",
    "fa1z",
    "k1",
    "alt_mean_km",
    "alt_min_km",
    "alt_max_km",
    "rho1",
    "live",
    "live_median_m",
    "live_plane_p90_m",
    "live_in_place_frac",
    "left",
    "live_rms_m",
    "live_max_m",
    "live_plane_rms_m",
];

impl Steps {
    pub fn load(path: &Path) -> Result<Self, String> {
        const USED: [&str; 26] = [
            "step",
            "separated",
            "plane_p90_m",
            "t_s",
            "n",
            "plane_rms_m",
            "rms_m",
            "max_m",
            "median_m",
            "in_place_frac",
            "pair_ex_m",
            "pair_ey_m",
            "pair_ez_m",
            "u1x",
            "u1y",
            "u1z",
            "fw1x",
            "fw1y",
            "fw1z",
            "fa1x",
            "fa1y",
            "fa1z",
            "alt_mean_km",
            "alt_min_km",
            "alt_max_km",
            "rho1",
        ];
        let mut c = read_columns(path, &USED)?;
        let (step, separated, plane_p90_m) = (c.take(0), c.take(1), c.take(2));
        let t_h = c.take(3).into_iter().map(|t| t / 3600.0).collect();
        // Columns added over time, each group empty when an older run lacks it.
        let (live, live_median_m, live_in_place_frac) =
            match read_columns(path, &["live", "live_median_m", "live_in_place_frac"]) {
                Ok(mut l) => (l.take(0), l.take(1), l.take(2)),
                Err(_) => Default::default(),
            };
        let live_plane_p90_m = read_columns(path, &["live_plane_p90_m"])
            .map(|mut l| l.take(0))
            .unwrap_or_default();
        let (left, live_rms_m, live_max_m, live_plane_rms_m) = match read_columns(
            path,
            &["left", "live_rms_m", "live_max_m", "live_plane_rms_m"],
        ) {
            Ok(mut l) => (l.take(0), l.take(1), l.take(2), l.take(3)),
            Err(_) => Default::default(),
        };
        Ok(Steps {
            step,
            separated,
            plane_p90_m,
            live,
            live_median_m,
            live_in_place_frac,
            live_plane_p90_m,
            left,
            live_rms_m,
            live_max_m,
            live_plane_rms_m,
            t_h,
            n: c.take(4),
            plane_rms_m: c.take(5),
            rms_m: c.take(6),
            max_m: c.take(7),
            median_m: c.take(8),
            in_place_frac: c.take(9),
            pair_e: [c.take(10), c.take(11), c.take(12)],
            u1: [c.take(13), c.take(14), c.take(15)],
            fw1: [c.take(16), c.take(17), c.take(18)],
            fa1: [c.take(19), c.take(20), c.take(21)],
            alt_mean_km: c.take(22),
            alt_min_km: c.take(23),
            alt_max_km: c.take(24),
            rho1: c.take(25),
        })
    }

    /// Index of the last row with a finite time.
    pub fn last(&self) -> Option<usize> {
        self.t_h.iter().rposition(|t| t.is_finite())
    }

    /// Whether some satellite in the swarm was not live (no fresh command) at some step,
    /// or some satellite left the swarm: the headlines then describe the live swarm.
    pub fn degraded(&self) -> bool {
        self.live
            .iter()
            .zip(&self.n)
            .any(|(l, n)| l.is_finite() && l < n)
            || self.left.iter().any(|l| *l > 0.0)
    }

    /// Column `v` at row `i`, if it has one.
    pub fn at(v: &[f64], i: usize) -> Option<f64> {
        v.get(i).copied().filter(|x| x.is_finite())
    }

    /// The rows of the live page (runs written before the live columns existed show
    /// every satellite as live).
    pub fn rows(&self) -> Vec<Row> {
        let or = |v: &Vec<f64>, i: usize, d: f64| v.get(i).copied().unwrap_or(d);
        (0..self.t_h.len())
            .filter(|&i| self.t_h[i].is_finite() && self.step[i].is_finite())
            .map(|i| Row {
                step: self.step[i].max(0.0) as u64,
                t_h: self.t_h[i],
                separated: self.separated[i].max(0.0) as u32,
                live: or(&self.live, i, self.separated[i]).max(0.0) as u32,
                median_m: self.median_m[i],
                p90_m: self.plane_p90_m[i],
                in_place: self.in_place_frac[i],
                live_median_m: or(&self.live_median_m, i, self.median_m[i]),
                live_p90_m: or(&self.live_plane_p90_m, i, self.plane_p90_m[i]),
                live_in_place: or(&self.live_in_place_frac, i, self.in_place_frac[i]),
                alt_mean_km: self.alt_mean_km[i],
                alt_min_km: self.alt_min_km[i],
                alt_max_km: self.alt_max_km[i],
            })
            .collect()
    }
}
