//! `image_final.csv` and `image_frames.csv`: the image in the centroid's orbital frame.

use crate::csv::read_columns;
use std::path::Path;

/// One satellite in an image: actual and desired position relative to the centroid
/// in the centroid's orbital frame (m), whether it was live, and the reference phase ψ
/// of its row (NaN in files written before the column existed).
#[derive(Debug, Clone, Copy)]
pub struct Pixel {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub dx: f64,
    pub dy: f64,
    pub dz: f64,
    pub live: bool,
    pub psi: f64,
}

impl Pixel {
    /// A live pixel without a phase.
    pub fn at(x: f64, y: f64, z: f64, dx: f64, dy: f64, dz: f64) -> Self {
        Pixel {
            x,
            y,
            z,
            dx,
            dy,
            dz,
            live: true,
            psi: f64::NAN,
        }
    }

    /// The pixel in the frame of reference phase 0, where the text reads upright:
    /// actual and desired (x, y) rotated by −ψ about the radial axis (the image of the
    /// projected circular orbits turns rigidly by ψ, docs/design.md, Image and reference
    /// trajectories). Unchanged without a phase.
    pub fn upright(&self) -> Self {
        if !self.psi.is_finite() {
            return *self;
        }
        let (s, c) = self.psi.sin_cos();
        let rot = |x: f64, y: f64| (x * c + y * s, -x * s + y * c);
        let (x, y) = rot(self.x, self.y);
        let (dx, dy) = rot(self.dx, self.dy);
        Pixel {
            x,
            y,
            dx,
            dy,
            ..*self
        }
    }
}

/// The optional `live` and `psi_rad` columns of an image file (all live, no phase
/// when absent).
fn live_and_phase(path: &Path, rows: usize) -> Result<(Vec<bool>, Vec<f64>), String> {
    match read_columns(path, &["live", "psi_rad"]) {
        Ok(mut c) => Ok((c.take(0).iter().map(|l| *l != 0.0).collect(), c.take(1))),
        Err(e) if e.contains("missing column") => Ok((vec![true; rows], vec![f64::NAN; rows])),
        Err(e) => Err(e),
    }
}

/// `image_final.csv`.
pub fn load_image(path: &Path) -> Result<Vec<Pixel>, String> {
    let mut c = read_columns(path, &["x_m", "y_m", "z_m", "dx_m", "dy_m", "dz_m"])?;
    let (x, y, z, dx, dy, dz) = (
        c.take(0),
        c.take(1),
        c.take(2),
        c.take(3),
        c.take(4),
        c.take(5),
    );
    let (live, psi) = live_and_phase(path, x.len())?;
    Ok((0..x.len())
        .map(|i| Pixel {
            x: x[i],
            y: y[i],
            z: z[i],
            dx: dx[i],
            dy: dy[i],
            dz: dz[i],
            live: live[i],
            psi: psi[i],
        })
        .collect())
}

/// `image_frames.csv`: rows grouped by `t_s`; returns (t in hours, pixels) in time order.
pub fn load_frames(path: &Path) -> Result<Vec<(f64, Vec<Pixel>)>, String> {
    let mut c = read_columns(path, &["t_s", "x_m", "y_m", "z_m", "dx_m", "dy_m", "dz_m"])?;
    let t = c.take(0);
    let (x, y, z, dx, dy, dz) = (
        c.take(1),
        c.take(2),
        c.take(3),
        c.take(4),
        c.take(5),
        c.take(6),
    );
    let (live, psi) = live_and_phase(path, t.len())?;
    // Rows grouped by time, in time order (the file need not be sorted).
    let mut order: Vec<usize> = (0..t.len()).filter(|&i| t[i].is_finite()).collect();
    order.sort_by(|&a, &b| t[a].total_cmp(&t[b]));
    let mut frames: Vec<(f64, Vec<Pixel>)> = Vec::new();
    for i in order {
        let p = Pixel {
            x: x[i],
            y: y[i],
            z: z[i],
            dx: dx[i],
            dy: dy[i],
            dz: dz[i],
            live: live[i],
            psi: psi[i],
        };
        let th = t[i] / 3600.0;
        match frames.last_mut() {
            Some((ft, v)) if *ft == th => v.push(p),
            _ => frames.push((th, vec![p])),
        }
    }
    Ok(frames)
}
