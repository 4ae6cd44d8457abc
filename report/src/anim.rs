//! `image.gif`: the image forming, from `image_frames.csv`: upright (each frame turned
//! back by its reference phase, so the text stands still and the satellites gather on
//! it; each frame notes how it is turned as seen from the ground), or as seen.
//!
//! Frames are drawn by plotters into an RGB buffer, mapped onto one fixed palette (greys
//! and the reds of the plot) and only the part that changed since the previous frame is
//! stored (the rest transparent): small and quick compared with plotters' own GIF
//! backend, which quantises every full frame anew.

use super::plots::{
    draw_image_chart, er, finite_minmax, header, image_phase, spacing_estimate, turn_note, C_RED,
    IMG_MARGIN, IMG_XLAB, IMG_YLAB, R,
};
use plotters::prelude::*;
use rundata::image::Pixel;
use std::path::Path;

/// At most this many frames (the frames of the file are thinned evenly, the last kept).
pub const MAX_FRAMES: usize = 180;
/// A GIF larger than this is drawn again with half the frames.
pub const MAX_BYTES: u64 = 3 << 20;
/// Width of the plotting area of a frame (px); its height follows the image's aspect.
const PLOT_W: f64 = 560.0;
/// Frame delay, 1/100 s.
const DELAY_CS: u16 = 10;
/// The last frame stays this long (1/100 s) before the animation starts again.
const HOLD_CS: u16 = 300;
/// The palette index left transparent in the frames (= unchanged pixels).
const TRANSPARENT: u8 = 255;

/// Indices of at most `max` frames out of `n`, evenly spread, first and last included.
pub fn pick_frames(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    if max < 2 {
        return if max == 1 { vec![n - 1] } else { Vec::new() };
    }
    let mut v: Vec<usize> = (0..max)
        .map(|i| ((i as f64) * (n - 1) as f64 / (max - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

/// A fixed palette of at most 255 colours (index 255 is the transparent one) and a lazily
/// filled 15-bit RGB lookup of the nearest colour.
struct Palette {
    rgb: Vec<[u8; 3]>,
    lut: Vec<u16>,
}

const UNKNOWN: u16 = u16::MAX;

impl Palette {
    fn new() -> Self {
        let mut rgb: Vec<[u8; 3]> = Vec::new();
        let lerp = |a: [u8; 3], b: [u8; 3], t: f64| -> [u8; 3] {
            std::array::from_fn(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * t).round() as u8)
        };
        let (white, black) = ([255, 255, 255], [0, 0, 0]);
        let red = [C_RED.0, C_RED.1, C_RED.2];
        let faint = [240, 150, 150];
        // 64 greys, then blends of white, black and the two reds.
        for i in 0..64 {
            rgb.push(lerp(black, white, i as f64 / 63.0));
        }
        for (a, b, n) in [
            (white, red, 32),
            (white, faint, 24),
            (black, red, 16),
            (faint, black, 16),
            (faint, red, 8),
        ] {
            for i in 1..n {
                rgb.push(lerp(a, b, i as f64 / (n - 1) as f64));
            }
        }
        // A coarse colour cube for anything else.
        let levels = [0u8, 85, 170, 255];
        for r in levels {
            for g in levels {
                for b in levels {
                    rgb.push([r, g, b]);
                }
            }
        }
        rgb.truncate(255);
        Palette {
            rgb,
            lut: vec![UNKNOWN; 32768],
        }
    }

    /// The palette index nearest to an RGB pixel (looked up once per 15-bit colour).
    fn index(&mut self, p: &[u8]) -> u8 {
        let c = ((p[0] as usize >> 3) << 10) | ((p[1] as usize >> 3) << 5) | (p[2] as usize >> 3);
        if self.lut[c] == UNKNOWN {
            let q = [(c >> 10) & 31, (c >> 5) & 31, c & 31].map(|v| (v * 255 / 31) as i32);
            let mut best = (i32::MAX, 0u16);
            for (i, e) in self.rgb.iter().enumerate() {
                let (dr, dg, db) = (e[0] as i32 - q[0], e[1] as i32 - q[1], e[2] as i32 - q[2]);
                let d = dr * dr + dg * dg + db * db;
                if d < best.0 {
                    best = (d, i as u16);
                }
            }
            self.lut[c] = best.1;
        }
        self.lut[c] as u8
    }

    fn bytes(&self) -> Vec<u8> {
        let mut v: Vec<u8> = self.rgb.iter().flatten().copied().collect();
        v.resize(256 * 3, 255);
        v
    }
}

/// Writes the animation, with fewer frames if it would be larger than `MAX_BYTES`.
pub fn draw_gif(
    path: &Path,
    frames: &[(f64, Vec<Pixel>)],
    name: &str,
    spacing_m: Option<f64>,
    as_seen: bool,
) -> R {
    let upright: Vec<(f64, Vec<Pixel>)>;
    let frames = if as_seen {
        frames
    } else {
        upright = frames
            .iter()
            .map(|(t, px)| (*t, px.iter().map(|p| p.upright()).collect()))
            .collect();
        &upright[..]
    };
    let mut max = MAX_FRAMES;
    loop {
        draw_gif_frames(path, frames, name, spacing_m, max, as_seen)?;
        let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        if size <= MAX_BYTES || max <= 20 {
            return Ok(());
        }
        max /= 2;
    }
}

fn draw_gif_frames(
    path: &Path,
    frames: &[(f64, Vec<Pixel>)],
    name: &str,
    spacing_m: Option<f64>,
    max_frames: usize,
    as_seen: bool,
) -> R {
    let frames: Vec<&(f64, Vec<Pixel>)> = frames.iter().filter(|(_, p)| !p.is_empty()).collect();
    if frames.is_empty() {
        return Err("image_frames.csv: no frames".to_string());
    }
    let picked = pick_frames(frames.len(), max_frames);
    // One view for the whole animation: every desired pixel of the frames shown.
    let view_px: Vec<Pixel> = picked
        .iter()
        .flat_map(|&i| frames[i].1.iter())
        .map(|p| Pixel {
            x: p.dx,
            y: p.dy,
            z: p.dz,
            ..*p
        })
        .collect();
    let spacing = spacing_m.or_else(|| spacing_estimate(&frames[frames.len() - 1].1));

    let (w, h) = frame_size(&view_px, spacing);
    let mut palette = Palette::new();
    let file = std::fs::File::create(path).map_err(|e| format!("cannot create: {e}"))?;
    let mut enc = gif::Encoder::new(
        std::io::BufWriter::new(file),
        w as u16,
        h as u16,
        &palette.bytes(),
    )
    .map_err(er)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(er)?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    // The previous frame, RGB.
    let mut prev: Option<Vec<u8>> = None;
    for (n, &i) in picked.iter().enumerate() {
        let (t, px) = frames[i];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            let (title, note) = match (as_seen, image_phase(px)) {
                (false, Some(psi)) => (
                    format!("{name} — upright"),
                    format!("  ·  as seen: {}", turn_note(psi)),
                ),
                _ => (format!("{name} — seen from the ground"), String::new()),
            };
            let area = header(
                &root,
                &title,
                &format!("t = {t:.2} h{note}  ·  red: desired, black: satellites"),
            )?;
            draw_image_chart(&area, px, spacing, Some(&view_px), true, false, 0.85)?;
            root.present().map_err(er)?;
        }
        let delay = if n + 1 == picked.len() {
            HOLD_CS
        } else {
            DELAY_CS
        };
        let frame = match &prev {
            None => gif::Frame {
                width: w as u16,
                height: h as u16,
                delay,
                buffer: std::borrow::Cow::Owned(
                    rgb.chunks_exact(3).map(|p| palette.index(p)).collect(),
                ),
                ..Default::default()
            },
            Some(old) => diff_frame(&mut palette, old, &rgb, w as usize, h as usize, delay),
        };
        enc.write_frame(&frame).map_err(er)?;
        match &mut prev {
            Some(p) => p.copy_from_slice(&rgb),
            None => prev = Some(rgb.clone()),
        }
    }
    Ok(())
}

/// Frame size in pixels: a plotting area `PLOT_W` wide and as high as the desired image's
/// aspect asks (within limits), plus axes and title.
fn frame_size(view_px: &[Pixel], spacing_m: Option<f64>) -> (u32, u32) {
    let xs: Vec<f64> = view_px.iter().map(|p| p.dx).collect();
    let ys: Vec<f64> = view_px.iter().map(|p| p.dy).collect();
    let pad = 2.4 * spacing_m.unwrap_or(0.0);
    let aspect = match (finite_minmax(&xs), finite_minmax(&ys)) {
        (Some((x0, x1)), Some((y0, y1))) if x1 - x0 + pad > 0.0 => {
            (y1 - y0 + pad) / (x1 - x0 + pad)
        }
        _ => 1.0,
    };
    let ph = (PLOT_W * aspect).clamp(280.0, 620.0);
    let w = PLOT_W as u32 + 2 * IMG_MARGIN + IMG_YLAB;
    let h = ph as u32 + 2 * IMG_MARGIN + IMG_XLAB + 80;
    (w, h)
}

/// Pixels compared at once (as one slice comparison, fast even in a debug build).
const CHUNK: usize = 16;

/// The smallest rectangle holding every pixel changed from `old` to `new` (RGB), as a
/// frame of palette indices with the unchanged pixels transparent.
fn diff_frame(
    pal: &mut Palette,
    old: &[u8],
    new: &[u8],
    w: usize,
    h: usize,
    delay: u16,
) -> gif::Frame<'static> {
    let row = |y: usize| y * w * 3..(y + 1) * w * 3;
    let changed: Vec<bool> = (0..h).map(|y| old[row(y)] != new[row(y)]).collect();
    let (Some(y0), Some(y1)) = (
        changed.iter().position(|c| *c),
        changed.iter().rposition(|c| *c),
    ) else {
        // Nothing changed: one transparent pixel.
        return gif::Frame {
            width: 1,
            height: 1,
            delay,
            transparent: Some(TRANSPARENT),
            buffer: std::borrow::Cow::Owned(vec![TRANSPARENT]),
            ..Default::default()
        };
    };
    // Changed chunks of each changed row.
    let nchunks = w.div_ceil(CHUNK);
    let chunk = |y: usize, c: usize| -> std::ops::Range<usize> {
        let a = y * w * 3 + c * CHUNK * 3;
        a..(y * w * 3 + ((c + 1) * CHUNK).min(w) * 3)
    };
    let mut spans: Vec<(usize, usize)> = Vec::new();
    let (mut x0, mut x1) = (w, 0);
    for (y, _) in changed.iter().enumerate().filter(|(_, c)| **c) {
        for c in 0..nchunks {
            let r = chunk(y, c);
            if old[r.clone()] != new[r] {
                spans.push((y, c));
                x0 = x0.min(c * CHUNK);
                x1 = x1.max(((c + 1) * CHUNK).min(w) - 1);
            }
        }
    }
    let (fw, fh) = (x1 - x0 + 1, y1 - y0 + 1);
    let mut buf = vec![TRANSPARENT; fw * fh];
    for (y, c) in spans {
        for x in c * CHUNK..((c + 1) * CHUNK).min(w) {
            let k = (y * w + x) * 3;
            if old[k..k + 3] != new[k..k + 3] {
                buf[(y - y0) * fw + (x - x0)] = pal.index(&new[k..k + 3]);
            }
        }
    }
    gif::Frame {
        left: x0 as u16,
        top: y0 as u16,
        width: fw as u16,
        height: fh as u16,
        delay,
        transparent: Some(TRANSPARENT),
        dispose: gif::DisposalMethod::Keep,
        buffer: std::borrow::Cow::Owned(buf),
        ..Default::default()
    }
}
