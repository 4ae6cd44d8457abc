//! Plots of a finished run, drawn from the files of its run directory alone
//! (`steps.csv`, `image_final.csv`, `image_frames.csv`, `summary.json`), so that
//! `skywriter report DIR` can redraw an old run.
//!
//! Text is drawn with DejaVu Sans (Cyrillic included) embedded in the binary, through
//! plotters' `ab_glyph` feature: no system fonts, fontconfig or freetype are needed.
//!
//! Files written (PNG, and SVG copies when [`ReportOptions::svg`]):
//! - `image_final.png`: the final image in the ground view (x, −y), equal aspect,
//!   upright: turned back by the reference phase ψ (the projected circular orbits turn
//!   the image rigidly by ψ), with a note of how it is turned as seen at that instant
//!   ([`ReportOptions::as_seen`]: as seen instead); when some satellite is not live, the
//!   live swarm's image (centred on it) with the others marked;
//! - `pair_error.png`: error of satellite 2 relative to satellite 1 (whole run and zoom);
//! - `control.png`: wanted −u, wanted after mapping fw and applied fa of satellite 1, x/y/z
//!   (left: all on one scale; right: fw and fa on their own scale);
//! - `altitude_density.png`: altitude (mean, min–max) and density at satellite 1;
//! - `in_place.png`: fraction of pixels in place, RMS/median/max errors (of the live
//!   swarm, all satellites beside them, when some satellite is not live);
//! - `live_image.png`: runs with faults: the live image against all, faults marked;
//! - `latency.png`: processes mode: the messaging latency histograms (`latency.csv`);
//! - `image.gif`: the image forming, upright (or as seen), when `image_frames.csv` is
//!   there (at most 180 frames, fewer if it would exceed 3 MiB; no SVG copy).
//!
//! `steps.csv` is required; a plot whose input file is missing (`image_final.csv`,
//! `image_frames.csv`) is skipped; a missing `summary.json` only loses the annotations.
//! A malformed file gives an error naming it.

mod anim;
mod latency;
pub mod links;
pub mod plots;
pub mod show;
pub mod sweep;

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

use plots::Ctx;
use rundata::image;
use rundata::steps::Steps;
use rundata::summary::Summary;

/// The DejaVu Sans font (licence in `assets/DejaVuSans-LICENSE.txt`).
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// How the report is drawn.
#[derive(Debug, Clone, Copy, Default)]
pub struct ReportOptions {
    /// Also write an SVG copy of every PNG plot.
    pub svg: bool,
    /// Draw `image_final.png` and `image.gif` as seen from the ground at their instant
    /// (turned by the reference phase) instead of upright.
    pub as_seen: bool,
}

/// Registers the embedded font for the family names plotters may ask for (once).
pub fn ensure_font() -> Result<(), String> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        for family in ["sans-serif", "serif", "monospace"] {
            for style in [FontStyle::Normal, FontStyle::Bold] {
                plotters::style::register_font(family, style, FONT_BYTES)
                    .map_err(|_| "embedded font DejaVuSans.ttf is not a valid font".to_string())?;
            }
        }
        Ok(())
    })
    .clone()
}

#[derive(Clone, Copy)]
enum Plot {
    ImageFinal,
    PairError,
    Control,
    AltitudeDensity,
    InPlace,
    LiveImage,
}

impl Plot {
    fn file_stem(self) -> &'static str {
        match self {
            Plot::ImageFinal => "image_final",
            Plot::PairError => "pair_error",
            Plot::Control => "control",
            Plot::AltitudeDensity => "altitude_density",
            Plot::InPlace => "in_place",
            Plot::LiveImage => "live_image",
        }
    }

    fn size(self) -> (u32, u32) {
        match self {
            Plot::ImageFinal => (1400, 800),
            Plot::Control => (1800, 1100),
            Plot::LiveImage => (1200, 1100),
            _ => (1200, 900),
        }
    }

    fn draw<DB: DrawingBackend>(
        self,
        root: &DrawingArea<DB, Shift>,
        ctx: &Ctx,
    ) -> Result<(), String> {
        match self {
            Plot::ImageFinal => plots::image_final(root, ctx),
            Plot::PairError => plots::pair_error(root, ctx),
            Plot::Control => plots::control(root, ctx),
            Plot::AltitudeDensity => plots::altitude_density(root, ctx),
            Plot::InPlace => plots::in_place(root, ctx),
            Plot::LiveImage => plots::live_image(root, ctx),
        }
    }
}

/// Runs `f`, turning a panic (a bug in the plotting code or the library) into an error.
fn guarded<T>(what: &Path, f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(r) => r.map_err(|e| format!("{}: {e}", what.display())),
        Err(p) => {
            let msg = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".to_string());
            Err(format!("{}: drawing failed: {msg}", what.display()))
        }
    }
}

fn emit(
    dir: &Path,
    plot: Plot,
    ctx: &Ctx,
    svg: bool,
    written: &mut Vec<PathBuf>,
) -> Result<(), String> {
    let png = dir.join(format!("{}.png", plot.file_stem()));
    guarded(&png, || {
        let root = BitMapBackend::new(&png, plot.size()).into_drawing_area();
        plot.draw(&root, ctx)?;
        root.present().map_err(plots::er)
    })?;
    written.push(png);
    if svg {
        let path = dir.join(format!("{}.svg", plot.file_stem()));
        guarded(&path, || {
            let root = SVGBackend::new(&path, plot.size()).into_drawing_area();
            plot.draw(&root, ctx)?;
            root.present().map_err(plots::er)
        })?;
        written.push(path);
    }
    Ok(())
}

/// Draws every plot of a finished run directory; returns the files written.
pub fn draw_all(dir: &Path, opts: &ReportOptions) -> Result<Vec<PathBuf>, String> {
    ensure_font()?;
    if !dir.is_dir() {
        return Err(format!("{}: not a run directory", dir.display()));
    }
    let summary = Summary::load(&dir.join("summary.json"))?;
    let steps_path = dir.join("steps.csv");
    if !steps_path.is_file() {
        return Err(format!("{}: steps.csv not found", dir.display()));
    }
    let steps = Steps::load(&steps_path)?;
    let image_path = dir.join("image_final.csv");
    let image = if image_path.is_file() {
        Some(image::load_image(&image_path)?)
    } else {
        None
    };
    let frames_path = dir.join("image_frames.csv");
    let frames = if frames_path.is_file() {
        Some(image::load_frames(&frames_path)?)
    } else {
        None
    };
    let name = summary.scenario.clone().unwrap_or_else(|| {
        dir.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "run".to_string())
    });
    let ctx = Ctx {
        summary: &summary,
        steps: &steps,
        image: image.as_deref(),
        name,
        as_seen: opts.as_seen,
    };

    let mut written = Vec::new();
    if image.is_some() {
        emit(dir, Plot::ImageFinal, &ctx, opts.svg, &mut written)?;
    }
    for plot in [
        Plot::PairError,
        Plot::Control,
        Plot::AltitudeDensity,
        Plot::InPlace,
    ] {
        emit(dir, plot, &ctx, opts.svg, &mut written)?;
    }
    if plots::has_live_view(&ctx) {
        emit(dir, Plot::LiveImage, &ctx, opts.svg, &mut written)?;
    }
    if let Some(png) = links_plot(dir, &ctx, &steps_path)? {
        written.push(png);
    }
    let lat_csv = dir.join("latency.csv");
    if lat_csv.is_file() {
        let hist = rundata::latency::load(&lat_csv)?;
        let png = dir.join("latency.png");
        let title = format!("{} — world↔agent messaging latency", ctx.name);
        guarded(&png, || {
            let root = BitMapBackend::new(&png, (1200, 700)).into_drawing_area();
            latency::draw(&root, &title, &hist)?;
            root.present().map_err(plots::er)
        })?;
        written.push(png);
        if opts.svg {
            let svg = dir.join("latency.svg");
            guarded(&svg, || {
                let root = SVGBackend::new(&svg, (1200, 700)).into_drawing_area();
                latency::draw(&root, &title, &hist)?;
                root.present().map_err(plots::er)
            })?;
            written.push(svg);
        }
    }
    if let Some(frames) = frames
        .as_ref()
        .filter(|f| f.iter().any(|(_, p)| !p.is_empty()))
    {
        let gif = dir.join("image.gif");
        guarded(&gif, || {
            anim::draw_gif(&gif, frames, &ctx.name, summary.spacing_m, opts.as_seen)
        })?;
        written.push(gif);
    }
    written.extend(show::draw(dir, &ctx.name)?);
    Ok(written)
}

/// `links.png`, for a run whose links were not the thesis's perfect ones or that had
/// link faults (and whose directory has the link columns and `links_edges.csv`).
fn links_plot(dir: &Path, ctx: &Ctx, steps_path: &Path) -> Result<Option<PathBuf>, String> {
    let edges_path = dir.join("links_edges.csv");
    if !edges_path.is_file() {
        return Ok(None);
    }
    let Some(ls) = rundata::links::LinkSteps::load(steps_path)? else {
        return Ok(None);
    };
    let edges = rundata::links::load_edges(&edges_path)?;
    let frames_path = dir.join("image_frames.csv");
    let frames = if frames_path.is_file() {
        rundata::links::load_sat_frames(&frames_path)?
    } else {
        Vec::new()
    };
    let (what, faults) = rundata::links::describe(&dir.join("summary.json"))?;
    let png = dir.join("links.png");
    guarded(&png, || {
        let root = BitMapBackend::new(&png, (2000, 1150)).into_drawing_area();
        links::draw(&root, ctx, &ls, &faults, &edges, &frames, &what)?;
        root.present().map_err(plots::er)
    })?;
    Ok(Some(png))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rundata::image::Pixel;
    use std::fmt::Write as _;

    /// A unique temporary directory, removed on drop.
    struct TempDir(PathBuf);
    impl TempDir {
        fn new(tag: &str) -> Self {
            use std::sync::atomic::{AtomicU32, Ordering};
            static N: AtomicU32 = AtomicU32::new(0);
            let nanos = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.subsec_nanos())
                .unwrap_or(0);
            let p = std::env::temp_dir().join(format!(
                "skywriter-report-{tag}-{}-{}-{nanos}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// The desired pixels of «ИПМ» on a 500 m grid, centred, in (along-track, cross-track)
    /// metres such that the ground view (x, −y) shows the letters upright.
    fn ipm_pixels(spacing: f64) -> Vec<(f64, f64)> {
        let mut cells: Vec<(i32, i32)> = Vec::new();
        for (letter, off) in [(0, 0), (1, 6), (2, 12)] {
            for r in 0..7 {
                cells.push((off, r));
                cells.push((off + 4, r));
            }
            let inner: &[(i32, i32)] = match letter {
                0 => &[(1, 2), (2, 3), (3, 4)],
                1 => &[(1, 6), (2, 6), (3, 6)],
                _ => &[(1, 5), (2, 4), (3, 5)],
            };
            cells.extend(inner.iter().map(|(c, r)| (off + c, *r)));
        }
        let n = cells.len() as f64;
        let cx = cells.iter().map(|c| c.0 as f64).sum::<f64>() / n;
        let cy = cells.iter().map(|c| c.1 as f64).sum::<f64>() / n;
        cells
            .iter()
            .map(|(c, r)| ((*c as f64 - cx) * spacing, -(*r as f64 - cy) * spacing))
            .collect()
    }

    /// A deterministic pseudo-random number in −1..1.
    fn noise(i: usize, k: usize) -> f64 {
        let x = ((i * 7919 + k * 104729) as f64 * 12.9898).sin() * 43758.5453;
        2.0 * (x - x.floor()) - 1.0
    }

    /// Writes a plausible run directory: `rows` control steps of 30 s.
    fn write_run(dir: &Path, rows: usize, frames: bool) {
        let spacing = 500.0;
        let des = ipm_pixels(spacing);
        let dt = 30.0;
        let t_end = rows as f64 * dt;
        let mut s = rundata::steps::STEPS_COLUMNS.join(",");
        s.push('\n');
        for i in 0..rows {
            let t = i as f64 * dt;
            let h = t / 3600.0;
            let w = 2.0 * std::f64::consts::PI / 5460.0 * t;
            let decay = (-h / 3.0).exp();
            let rms = 3000.0 * decay + 25.0 + 5.0 * noise(i, 1).abs();
            let frac = 1.0 / (1.0 + (-(h - 10.0) * 1.2).exp()) * 0.97;
            let e = [
                5000.0 * decay * w.cos() + 8.0 * noise(i, 2),
                800.0 * decay * w.sin() + 5.0 * noise(i, 3),
                2500.0 * decay * (w + 1.0).sin() + 6.0 * noise(i, 4),
            ];
            let u = [
                -2e-5 * decay * w.sin() - 1e-7 * noise(i, 5),
                -5e-6 * decay * w.cos(),
                -1e-5 * decay * (w + 0.5).cos(),
            ];
            let fw = [-u[0], 0.0, -u[2] * 0.8];
            let fa = [fw[0].clamp(-8e-6, 8e-6), 0.0, fw[2].clamp(-4e-6, 4e-6)];
            let alt = 350.0 - 30.0 * t / t_end;
            let rho = 8e-12 * ((350.0 - alt) / 45.0).exp() * (1.0 + 0.2 * w.sin());
            let phase = if h < 10.0 { "gather" } else { "hold" };
            writeln!(
                s,
                "{i},{t},{},{},{},{},{},{},{},{},{},{phase},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},0,{},{},{}",
                if h > 0.1 { "true" } else { "false" },
                des.len(),
                rms * 0.8,
                rms * 2.5,
                rms * 1.4,
                rms,
                rms * 3.0,
                rms * 0.7,
                frac,
                e[0],
                e[1],
                e[2],
                u[0],
                u[1],
                u[2],
                fw[0],
                fw[1],
                fw[2],
                fa[0],
                fa[1],
                fa[2],
                0.5,
                alt,
                alt - 0.4 - 0.2 * w.sin(),
                alt + 0.4 + 0.2 * w.cos(),
                rho,
                // The live image: two agents silent from 12 h on.
                des.len() - if h > 12.0 { 2 } else { 0 },
                rms * 0.7 * if h > 12.0 { 0.9 } else { 1.0 },
                rms * 1.4,
                frac * if h > 12.0 { 1.02 } else { 1.0 },
                // live_rms_m, live_max_m, live_plane_rms_m (left: 0).
                rms * if h > 12.0 { 0.9 } else { 1.0 },
                rms * 2.8,
                rms * 0.75,
            )
            .unwrap();
        }
        std::fs::write(dir.join("steps.csv"), s).unwrap();

        let pos = |h: f64, k: usize, d: (f64, f64)| -> [f64; 6] {
            let a = 20000.0 * (-h / 3.0).exp() + 30.0;
            let x = d.0 + a * noise(k, 10);
            let y = d.1 + a * noise(k, 11);
            let z = a * 0.5 * noise(k, 12);
            [x, y, z, d.0, d.1, 0.0]
        };
        let mut img = String::from("sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n");
        let h_end = t_end / 3600.0;
        for (k, d) in des.iter().enumerate() {
            let mut p = pos(h_end, k, *d);
            if k == 7 {
                // One satellite lost far away.
                p[0] += 40000.0;
            }
            writeln!(
                img,
                "{},{},{},{},{},{},{}",
                k + 1,
                p[0],
                p[1],
                p[2],
                p[3],
                p[4],
                p[5]
            )
            .unwrap();
        }
        std::fs::write(dir.join("image_final.csv"), img).unwrap();

        if frames {
            let mut fr = String::from("t_s,sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n");
            let mut t = 0.0;
            while t <= t_end {
                for (k, d) in des.iter().enumerate() {
                    let p = pos(t / 3600.0, k, *d);
                    writeln!(
                        fr,
                        "{t},{},{},{},{},{},{},{}",
                        k + 1,
                        p[0],
                        p[1],
                        p[2],
                        p[3],
                        p[4],
                        p[5]
                    )
                    .unwrap();
                }
                t += 600.0;
            }
            std::fs::write(dir.join("image_frames.csv"), fr).unwrap();
        }

        std::fs::write(
            dir.join("summary.json"),
            format!(
                r#"{{"scenario": "«ИПМ» demo", "mode": "single-process", "satellites": {}, "converged_h": 10.5, "image_formed_h": 12.25, "spacing_m": {spacing}}}"#,
                des.len()
            ),
        )
        .unwrap();
    }

    /// Width and height of a PNG file, checking its signature.
    fn png_size(path: &Path) -> (u32, u32) {
        let b = std::fs::read(path).unwrap();
        assert!(b.len() > 33, "{} too short", path.display());
        assert_eq!(
            &b[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            path.display()
        );
        assert_eq!(&b[12..16], b"IHDR");
        let w = u32::from_be_bytes(b[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(b[20..24].try_into().unwrap());
        (w, h)
    }

    /// Pixels of colour `c` in a PNG (decoded as 8-bit RGB or RGBA).
    fn count_color(path: &Path, c: RGBColor) -> usize {
        let dec = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        let step = match info.color_type {
            png::ColorType::Rgb => 3,
            png::ColorType::Rgba => 4,
            other => panic!("{}: colour type {other:?}", path.display()),
        };
        buf[..info.buffer_size()]
            .chunks(step)
            .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
            .count()
    }

    /// Decodes a GIF, compositing its frames (disposal "keep", transparency): (width,
    /// height, RGB of every frame).
    fn decode_gif(path: &Path) -> (usize, usize, Vec<Vec<u8>>) {
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::Indexed);
        let mut dec = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
        let (w, h) = (dec.width() as usize, dec.height() as usize);
        let pal = dec.global_palette().unwrap().to_vec();
        let mut canvas = vec![255u8; w * h * 3];
        let mut out = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            let (l, t, fw) = (f.left as usize, f.top as usize, f.width as usize);
            for (k, &c) in f.buffer.iter().enumerate() {
                if Some(c) == f.transparent {
                    continue;
                }
                let (x, y) = (l + k % fw, t + k / fw);
                canvas[(y * w + x) * 3..][..3].copy_from_slice(&pal[c as usize * 3..][..3]);
            }
            out.push(canvas.clone());
        }
        (w, h, out)
    }

    /// Writes an RGB buffer as a PNG (to look at frames of the GIF).
    fn write_png(path: &Path, w: usize, h: usize, rgb: &[u8]) {
        let root = BitMapBackend::new(path, (w as u32, h as u32)).into_drawing_area();
        for y in 0..h {
            for x in 0..w {
                let p = &rgb[(y * w + x) * 3..][..3];
                root.draw_pixel((x as i32, y as i32), &RGBColor(p[0], p[1], p[2]))
                    .unwrap();
            }
        }
        root.present().unwrap();
    }

    const PNGS: [&str; 5] = [
        "image_final.png",
        "pair_error.png",
        "control.png",
        "altitude_density.png",
        "in_place.png",
    ];

    #[test]
    fn draws_every_plot_of_a_run() {
        let tmp = TempDir::new("full");
        write_run(&tmp.0, 600, true);
        let files = draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        for name in PNGS {
            let p = tmp.0.join(name);
            assert!(files.contains(&p), "{name} not reported");
            let (w, h) = png_size(&p);
            assert!(
                (600..=3000).contains(&w) && (400..=3000).contains(&h),
                "{name}: {w}x{h}"
            );
            let svg = p.with_extension("svg");
            assert!(files.contains(&svg));
            let text = std::fs::read_to_string(&svg).unwrap();
            assert!(
                text.contains("<svg") && text.contains("ИПМ"),
                "{}",
                svg.display()
            );
        }
        let gif = std::fs::read(tmp.0.join("image.gif")).unwrap();
        assert!(gif.starts_with(b"GIF89a"));
        assert!(gif.len() < 3 << 20, "image.gif is {} bytes", gif.len());
        // 600 steps of 30 s = 5 h, a frame every 10 min: 30 frames and t = 0.
        let (w, h, frames) = decode_gif(&tmp.0.join("image.gif"));
        assert_eq!(frames.len(), 31);
        assert!((400..=2000).contains(&w) && (400..=2000).contains(&h));
        // Keep a copy to look at when asked to.
        if let Ok(keep) = std::env::var("SKYWRITER_REPORT_KEEP") {
            let keep = Path::new(&keep);
            std::fs::create_dir_all(keep).unwrap();
            for f in &files {
                std::fs::copy(f, keep.join(f.file_name().unwrap())).unwrap();
            }
        }
    }

    /// A full-size run (2400 steps, 20 h) for looking at the plots and timing draw_all:
    /// `SKYWRITER_REPORT_KEEP=/tmp/demo cargo test -p launcher demo_run -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn demo_run() {
        let tmp = TempDir::new("demo");
        write_run(&tmp.0, 2400, true);
        for svg in [false, true] {
            let t0 = std::time::Instant::now();
            let files = draw_all(
                &tmp.0,
                &ReportOptions {
                    svg,
                    ..Default::default()
                },
            )
            .unwrap();
            println!(
                "draw_all(svg: {svg}): {:.2} s, {} files",
                t0.elapsed().as_secs_f64(),
                files.len()
            );
        }
        let t0 = std::time::Instant::now();
        let frames = image::load_frames(&tmp.0.join("image_frames.csv")).unwrap();
        anim::draw_gif(&tmp.0.join("image.gif"), &frames, "x", Some(500.0), false).unwrap();
        println!(
            "image.gif alone: {:.2} s, {} frames, {} bytes",
            t0.elapsed().as_secs_f64(),
            frames.len(),
            std::fs::metadata(tmp.0.join("image.gif")).unwrap().len()
        );
        if let Ok(keep) = std::env::var("SKYWRITER_REPORT_KEEP") {
            let keep = Path::new(&keep);
            std::fs::create_dir_all(keep).unwrap();
            let (w, h, frames) = decode_gif(&tmp.0.join("image.gif"));
            for k in [0, frames.len() / 4, frames.len() / 2, frames.len() - 1] {
                write_png(
                    &keep.join(format!("gif_frame_{k:03}.png")),
                    w,
                    h,
                    &frames[k],
                );
            }
            for f in std::fs::read_dir(&tmp.0).unwrap() {
                let f = f.unwrap().path();
                std::fs::copy(&f, keep.join(f.file_name().unwrap())).unwrap();
            }
        }
    }

    /// Redraws a run directory named by `SKYWRITER_REPORT_DIR` (in place), timing it.
    #[test]
    #[ignore]
    fn draw_dir_from_env() {
        let Ok(dir) = std::env::var("SKYWRITER_REPORT_DIR") else {
            return;
        };
        let t0 = std::time::Instant::now();
        let files = draw_all(
            Path::new(&dir),
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        println!("{dir}: {:.2} s, {files:?}", t0.elapsed().as_secs_f64());
        // A few frames of the animation as PNG, to look at.
        let gif = Path::new(&dir).join("image.gif");
        if gif.is_file() {
            let (w, h, frames) = decode_gif(&gif);
            for k in [0, frames.len() / 4, frames.len() / 2, frames.len() - 1] {
                write_png(
                    &Path::new(&dir).join(format!("gif_frame_{k:03}.png")),
                    w,
                    h,
                    &frames[k],
                );
            }
        }
    }

    #[test]
    fn short_run_without_summary_or_frames() {
        let tmp = TempDir::new("short");
        write_run(&tmp.0, 3, false);
        std::fs::remove_file(tmp.0.join("summary.json")).unwrap();
        let files = draw_all(&tmp.0, &ReportOptions::default()).unwrap();
        assert_eq!(files.len(), PNGS.len());
        for name in PNGS {
            png_size(&tmp.0.join(name));
        }
        // Three rows are drawn: the in-place line (green) runs across its panel, and
        // the image shows the desired pixels.
        let green = count_color(&tmp.0.join("in_place.png"), plots::C_GREEN);
        println!("in_place.png: {green} green pixels");
        assert!(green > 500, "in_place.png: {green} green pixels");
    }

    #[test]
    fn header_only_and_nan_rows_do_not_fail() {
        let tmp = TempDir::new("empty");
        write_run(&tmp.0, 1, false);
        let header = rundata::steps::STEPS_COLUMNS.join(",");
        std::fs::write(tmp.0.join("steps.csv"), format!("{header}\n")).unwrap();
        std::fs::write(
            tmp.0.join("image_final.csv"),
            "sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n",
        )
        .unwrap();
        draw_all(&tmp.0, &ReportOptions::default()).unwrap();
        // No rows: the axes and the legend, no line.
        let empty = count_color(&tmp.0.join("in_place.png"), plots::C_GREEN);
        println!("in_place.png without rows: {empty} green pixels");
        assert!(
            empty < 200,
            "in_place.png without rows: {empty} green pixels"
        );
        let nan_row = vec!["NaN"; rundata::steps::STEPS_COLUMNS.len()].join(",");
        let row = vec!["1"; rundata::steps::STEPS_COLUMNS.len()].join(",");
        std::fs::write(
            tmp.0.join("steps.csv"),
            format!("{header}\n{nan_row}\n{row}\n{nan_row}\n"),
        )
        .unwrap();
        draw_all(&tmp.0, &ReportOptions::default()).unwrap();
        for name in PNGS {
            png_size(&tmp.0.join(name));
        }
        // The NaN rows are gaps, not zeros: with one finite row between them there is
        // no line to draw (a NaN read as 0 would join it to two zeros).
        let nan = count_color(&tmp.0.join("in_place.png"), plots::C_GREEN);
        println!("in_place.png with NaN rows: {nan} green pixels");
        assert!(nan < 200, "in_place.png with NaN rows: {nan} green pixels");
    }

    #[test]
    fn extreme_values_do_not_fail() {
        let tmp = TempDir::new("extreme");
        write_run(&tmp.0, 1, false);
        let header = rundata::steps::STEPS_COLUMNS.join(",");
        let mut s = format!("{header}\n");
        for (i, v) in ["1e300", "-1e300", "1e-300", "0", "inf", "-inf", "-5", "nan"]
            .iter()
            .enumerate()
        {
            let mut row = vec![v.to_string(); rundata::steps::STEPS_COLUMNS.len()];
            row[1] = (i as f64 * 30.0).to_string();
            s.push_str(&row.join(","));
            s.push('\n');
        }
        std::fs::write(tmp.0.join("steps.csv"), s).unwrap();
        std::fs::write(
            tmp.0.join("image_final.csv"),
            "sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n1,1e300,-1e300,0,0,0,0\n2,nan,5,5,inf,0,0\n3,0,0,0,0,0,0\n",
        )
        .unwrap();
        std::fs::write(
            tmp.0.join("image_frames.csv"),
            "t_s,sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n0,1,1e300,0,0,0,0,0\n0,2,0,0,0,0,0,0\n",
        )
        .unwrap();
        let files = draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(files.len(), 2 * PNGS.len() + 1);
        // The finite rows among them are drawn (the in-place fraction 0, 1e-300, −5
        // …): the extremes did not blank the plot.
        let green = count_color(&tmp.0.join("in_place.png"), plots::C_GREEN);
        println!("in_place.png with extreme rows: {green} green pixels");
        assert!(
            green > 200,
            "in_place.png with extreme rows: {green} green pixels"
        );
    }

    #[test]
    fn long_lines_are_thinned_keeping_the_envelope() {
        let seg: Vec<(f64, f64)> = (0..100_000)
            .map(|i| (i as f64 * 0.001, ((i * 7919) % 1000) as f64))
            .collect();
        let d = plots::decimate(seg.clone(), 100.0 / 2400.0);
        assert!(d.len() < 4 * 2400 + 8, "{}", d.len());
        assert_eq!(d.first(), seg.first());
        assert_eq!(d.last(), seg.last());
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!((min, max), (0.0, 999.0));
        assert!(d.windows(2).all(|w| w[1].0 >= w[0].0));
    }

    #[test]
    fn frames_are_grouped_by_time_in_any_row_order() {
        let tmp = TempDir::new("frames");
        let p = tmp.0.join("image_frames.csv");
        std::fs::write(
            &p,
            "t_s,sat,x_m,y_m,z_m,dx_m,dy_m,dz_m\n600,1,1,0,0,0,0,0\n0,1,2,0,0,0,0,0\n600,2,3,0,0,0,0,0\n0,2,4,0,0,0,0,0\n",
        )
        .unwrap();
        let f = image::load_frames(&p).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!((f[0].0, f[1].0), (0.0, 600.0 / 3600.0));
        let xs: Vec<f64> = f[1].1.iter().map(|p| p.x).collect();
        assert_eq!(xs, vec![1.0, 3.0]);
    }

    #[test]
    fn malformed_steps_csv_is_an_error_naming_it() {
        let tmp = TempDir::new("bad");
        write_run(&tmp.0, 10, false);
        let good = std::fs::read_to_string(tmp.0.join("steps.csv")).unwrap();
        // A short row.
        std::fs::write(tmp.0.join("steps.csv"), format!("{good}1,2,3\n")).unwrap();
        let e = draw_all(&tmp.0, &ReportOptions::default()).unwrap_err();
        assert!(e.contains("steps.csv"), "{e}");
        // Not a number.
        let bad = good.replacen("\n0,0,", "\n0,zero,", 1);
        std::fs::write(tmp.0.join("steps.csv"), bad).unwrap();
        let e = draw_all(&tmp.0, &ReportOptions::default()).unwrap_err();
        assert!(e.contains("steps.csv") && e.contains("t_s"), "{e}");
        // A missing column.
        std::fs::write(tmp.0.join("steps.csv"), "step,t_s\n0,0\n").unwrap();
        let e = draw_all(&tmp.0, &ReportOptions::default()).unwrap_err();
        assert!(e.contains("steps.csv"), "{e}");
        // Missing altogether.
        std::fs::remove_file(tmp.0.join("steps.csv")).unwrap();
        let e = draw_all(&tmp.0, &ReportOptions::default()).unwrap_err();
        assert!(e.contains("steps.csv"), "{e}");
        // A malformed image file is named too.
        std::fs::write(tmp.0.join("steps.csv"), good).unwrap();
        std::fs::write(tmp.0.join("image_final.csv"), "sat,x_m\n1,2\n").unwrap();
        let e = draw_all(&tmp.0, &ReportOptions::default()).unwrap_err();
        assert!(e.contains("image_final.csv"), "{e}");
    }

    #[test]
    fn image_view_has_equal_aspect() {
        let px: Vec<Pixel> = ipm_pixels(500.0)
            .into_iter()
            .map(|(x, y)| Pixel::at(x, y, 0.0, x, y, 0.0))
            .collect();
        for (pw, ph) in [(1000, 600), (500, 900), (300, 300)] {
            let v = plots::image_view(&px, Some(500.0), pw, ph, 0);
            let kx = (v.x.1 - v.x.0) / (pw - 1) as f64;
            let ky = (v.y.1 - v.y.0) / (ph - 1) as f64;
            assert!((kx / ky - 1.0).abs() < 1e-9, "{kx} vs {ky}");
            for p in &px {
                let (x, y) = (p.dx / 1000.0, -p.dy / 1000.0);
                assert!(x > v.x.0 && x < v.x.1 && y > v.y.0 && y < v.y.1);
            }
        }
        // The plotting area is the size the view was computed for.
        ensure_font().unwrap();
        let mut buf = vec![0u8; 1400 * 800 * 3];
        let root = BitMapBackend::with_buffer(&mut buf, (1400, 800)).into_drawing_area();
        let (w, h) = root.dim_in_pixel();
        let chart = ChartBuilder::on(&root)
            .margin(plots::IMG_MARGIN)
            .x_label_area_size(plots::IMG_XLAB)
            .y_label_area_size(plots::IMG_YLAB)
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)
            .unwrap();
        let (pw, ph) = chart.plotting_area().dim_in_pixel();
        assert_eq!(pw, w - 2 * plots::IMG_MARGIN - plots::IMG_YLAB);
        assert_eq!(ph, h - 2 * plots::IMG_MARGIN - plots::IMG_XLAB);
    }

    /// A real (tiny) run written by the world's own writer: six pixels for half an hour,
    /// every agent answering, except agent `dead` from step 10 on.
    fn tiny_run(tag: &str, dead: Option<usize>) -> (TempDir, world::Simulation) {
        let tmp = TempDir::new(tag);
        let s = msgs::Scenario::from_toml_str(
            "name = \"tiny\"\n",
            "test",
            &[
                "sim.duration_h=0.5".into(),
                "image.pixels=[[0,0],[700,0],[0,700],[700,700],[1400,0],[1400,700]]".into(),
            ],
        )
        .unwrap();
        let mut sim = world::Simulation::new(&s).unwrap();
        let n = sim.satellites();
        let mut agents: Vec<Option<agent::Controller>> = (0..n)
            .map(|k| Some(agent::Controller::from_scenario(&s, k, sim.pixels.clone())))
            .collect();
        while !sim.done() {
            let active: Vec<bool> = (0..n).map(|k| Some(k) != dead || sim.step < 10).collect();
            sim.prepare_estimates();
            // The in-process driver's step, on one thread (launcher::inprocess).
            let cmds: Vec<_> = agents
                .iter_mut()
                .enumerate()
                .map(|(i, a)| {
                    let a = a.as_mut()?;
                    if !sim.in_swarm(i) || !active[i] {
                        return None;
                    }
                    Some(a.command(sim.estimate_ref(i)?))
                })
                .collect();
            sim.apply(&cmds);
            sim.record();
            sim.advance();
        }
        sim.finish();
        let summary = world::rundir::summary(
            &sim,
            "in-process",
            0.0,
            serde_json::Value::Null,
            0,
            serde_json::Value::Array(vec![]),
        );
        world::rundir::write_all(&tmp.0, &sim, &summary, "").unwrap();
        (tmp, sim)
    }

    #[test]
    fn upright_turns_the_image_back_to_its_pixels() {
        let (tmp, sim) = tiny_run("upright", None);
        let px = image::load_image(&tmp.0.join("image_final.csv")).unwrap();
        let last = sim.records.last().unwrap();
        let psi = plots::image_phase(&px).unwrap();
        // The phase the metrics used, ≈ 0.5 h of a 1.53 h orbit: turned ≈ 117°.
        assert_eq!(psi, last.image.phase);
        assert!(
            (psi - 0.5 / 1.533 * std::f64::consts::TAU).abs() < 0.01,
            "{psi}"
        );
        // Upright, the desired positions are the scenario's pixels (centred), whatever
        // the phase; as written they are not.
        let n = sim.pixels.len() as f64;
        let c = sim
            .pixels
            .iter()
            .fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
        for (k, p) in px.iter().enumerate() {
            let u = p.upright();
            let want = [sim.pixels[k][0] - c[0], sim.pixels[k][1] - c[1]];
            assert!(
                (u.dx - want[0]).abs() < 1e-6 && (u.dy - want[1]).abs() < 1e-6,
                "pixel {k}: upright ({}, {}), want {want:?}",
                u.dx,
                u.dy
            );
            assert!((p.dx - want[0]).abs() > 1.0 || (p.dy - want[1]).abs() > 1.0);
            // The error is the same in both frames.
            let e = |q: &Pixel| (q.x - q.dx).hypot(q.y - q.dy);
            assert!((e(&u) - e(p)).abs() < 1e-6);
            assert!(p.live);
        }
        assert_eq!(plots::turn_note(psi), "turned 117° clockwise");
        assert_eq!(plots::turn_note(-0.5), "turned 29° anticlockwise");
        assert_eq!(plots::turn_note(std::f64::consts::TAU * 3.0), "upright");
        // The plot says so (SVG text), and --as-seen draws it as seen.
        draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        let svg = std::fs::read_to_string(tmp.0.join("image_final.svg")).unwrap();
        assert!(
            svg.contains(
                "final image, upright (as seen from the ground it is turned 117° clockwise)"
            ),
            "{}",
            &svg[..400.min(svg.len())]
        );
        draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                as_seen: true,
            },
        )
        .unwrap();
        let svg = std::fs::read_to_string(tmp.0.join("image_final.svg")).unwrap();
        assert!(svg
            .contains("final image as seen from the ground (turned 117° clockwise from upright)"));
    }

    #[test]
    fn with_a_dead_agent_the_headlines_describe_the_live_swarm() {
        let (tmp, sim) = tiny_run("dead", Some(3));
        let last = sim.records.last().unwrap();
        assert_eq!((last.live, last.separated), (5, 6));
        // image_final.csv marks it and is centred on the five live satellites.
        let px = image::load_image(&tmp.0.join("image_final.csv")).unwrap();
        let live: Vec<bool> = px.iter().map(|p| p.live).collect();
        assert_eq!(live, [true, true, true, false, true, true]);
        let mean = |f: &dyn Fn(&Pixel) -> f64, all: bool| {
            let v: Vec<f64> = px.iter().filter(|p| all || p.live).map(f).collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        for f in
            [&|p: &Pixel| p.x, &|p: &Pixel| p.y, &|p: &Pixel| p.dx] as [&dyn Fn(&Pixel) -> f64; 3]
        {
            assert!(mean(f, false).abs() < 1e-6, "{}", mean(f, false));
        }
        assert!(mean(&|p| p.dx, true).abs() > 1.0);
        // The plots' text names the live swarm and all beside it.
        draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        let img = std::fs::read_to_string(tmp.0.join("image_final.svg")).unwrap();
        assert!(img.contains("5 of 6 live"), "image_final.svg");
        assert!(img.contains("all 6 in the swarm"), "image_final.svg");
        assert!(img.contains("satellites not live"), "image_final.svg");
        let ip = std::fs::read_to_string(tmp.0.join("in_place.svg")).unwrap();
        assert!(
            ip.contains("5 of 6 satellites live at the end"),
            "in_place.svg"
        );
        assert!(ip.contains("all in the swarm"), "in_place.svg");
        assert!(tmp.0.join("live_image.svg").is_file());
    }

    #[test]
    fn svg_copies_include_the_latency_plot() {
        let tmp = TempDir::new("latency");
        write_run(&tmp.0, 20, false);
        std::fs::write(
            tmp.0.join("latency.csv"),
            "histogram,upper_us,count\nround_trip,100,5\nround_trip,120,9\nworld_to_agent,20,14\n",
        )
        .unwrap();
        let files = draw_all(
            &tmp.0,
            &ReportOptions {
                svg: true,
                ..Default::default()
            },
        )
        .unwrap();
        let svg = tmp.0.join("latency.svg");
        assert!(files.contains(&svg) && files.contains(&tmp.0.join("latency.png")));
        assert!(std::fs::read_to_string(svg).unwrap().contains("round trip"));
        let files = draw_all(&tmp.0, &ReportOptions::default()).unwrap();
        assert!(!files
            .iter()
            .any(|f| f.extension().is_some_and(|e| e == "svg")));
    }

    #[test]
    fn frame_picking() {
        assert_eq!(anim::pick_frames(5, 10), vec![0, 1, 2, 3, 4]);
        let v = anim::pick_frames(1000, 180);
        assert_eq!(v.len(), 180);
        assert_eq!((v[0], v[179]), (0, 999));
        assert!(v.windows(2).all(|w| w[1] > w[0]));
        assert_eq!(anim::pick_frames(10, 1), vec![9]);
    }
}
