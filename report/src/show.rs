//! Plots of the show (`[show]`, docs/show.md), from `show_samples.csv` and
//! summary.json's `show` alone:
//!
//! - `show_sky.png`: the best pass as a person at the site sees it — left, the whole
//!   sky (zenith in the centre, north up, east left as when looking up) with the
//!   swarm's track, the pixels and the Sun's direction below the horizon; right, the
//!   inscription at its brightest moment, seen facing the swarm with the zenith up,
//!   each pixel a star sized and shaded by its magnitude;
//! - `show.gif`: the right-hand view through the whole pass;
//! - `show_spots.png`: the lit spots on the ground around the site (east/north, km) at
//!   that moment, and the tracks of their centres through the pass.
//!
//! Magnitudes are those flown; in `mode = "plan"` (nothing flown, every spot misses)
//! the plots show the prediction with the sails turned to the site ("aimed"), and say so.

use super::plots::{er, FONT, R};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rundata::show::{load, Sample};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const NIGHT: RGBColor = RGBColor(8, 12, 36);
const GRID: RGBColor = RGBColor(70, 80, 120);
const INK: RGBColor = RGBColor(225, 228, 240);
const DIM: RGBColor = RGBColor(120, 126, 150);
const SUN: RGBColor = RGBColor(255, 170, 40);

/// The pass to draw and what to call it.
struct Chosen {
    site: String,
    /// Frames: time → the pixels' samples.
    frames: Vec<(f64, Vec<Sample>)>,
    /// Index of the frame of the sky picture.
    best: usize,
    /// The magnitudes drawn are the flown ones (else the aimed prediction).
    flown: bool,
    /// UTC of t = 0 of the run, when summary.json says.
    epoch: Option<model::time::Epoch>,
}

impl Chosen {
    fn mag(&self, s: &Sample) -> Option<f64> {
        if self.flown {
            s.mag
        } else {
            s.aimed
        }
    }

    fn utc(&self, t: f64) -> String {
        match &self.epoch {
            Some(e) => {
                let s = e.plus_seconds(t).to_string();
                format!("{} {} UTC", &s[..10], &s[11..19])
            }
            None => format!("t = {:.3} h", t / 3600.0),
        }
    }
}

fn choose(samples: &[Sample], summary: &serde_json::Value) -> Option<Chosen> {
    let show = summary.get("show");
    let best = show
        .and_then(|s| s.get("best_pass"))
        .and_then(|b| b.as_u64())
        .and_then(|i| show?.get("passes")?.get(i as usize));
    let key = match best {
        Some(p) => (
            p.get("site")?.as_str()?.to_string(),
            p.get("pass")?.as_u64()? as usize,
        ),
        None => {
            // The pass with the most samples seen.
            let mut count: BTreeMap<(String, usize), usize> = BTreeMap::new();
            for s in samples {
                *count.entry((s.site.clone(), s.pass)).or_default() +=
                    usize::from(s.mag.or(s.aimed).is_some());
            }
            count.into_iter().max_by_key(|x| x.1)?.0
        }
    };
    let epoch = best.and_then(|p| {
        let start = model::time::Epoch::parse(p.get("start_utc")?.as_str()?).ok()?;
        Some(start.plus_seconds(-p.get("start_h")?.as_f64()? * 3600.0))
    });
    let mut by_t: BTreeMap<i64, (f64, Vec<Sample>)> = BTreeMap::new();
    for s in samples
        .iter()
        .filter(|s| s.site == key.0 && s.pass == key.1)
    {
        let e = by_t
            .entry((s.t * 1000.0).round() as i64)
            .or_insert((s.t, Vec::new()));
        e.1.push(s.clone());
    }
    let frames: Vec<(f64, Vec<Sample>)> = by_t.into_values().collect();
    if frames.is_empty() {
        return None;
    }
    let flown = frames.iter().flat_map(|f| &f.1).any(|s| s.mag.is_some());
    let mut c = Chosen {
        site: key.0,
        frames,
        best: 0,
        flown,
        epoch,
    };
    let score = |f: &(f64, Vec<Sample>)| {
        let seen = f.1.iter().filter(|s| c.mag(s).is_some()).count();
        let el = f.1.iter().map(|s| s.el).sum::<f64>() / f.1.len().max(1) as f64;
        (seen, el)
    };
    c.best = (0..c.frames.len())
        .max_by(|&a, &b| {
            let (sa, sb) = (score(&c.frames[a]), score(&c.frames[b]));
            sa.0.cmp(&sb.0).then(sa.1.total_cmp(&sb.1))
        })
        .unwrap_or(0);
    Some(c)
}

/// East, north, up unit vector of (azimuth, elevation) in degrees.
fn enu(az: f64, el: f64) -> [f64; 3] {
    let (a, e) = (az.to_radians(), el.to_radians());
    [e.cos() * a.sin(), e.cos() * a.cos(), e.sin()]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    if n > 0.0 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        a
    }
}

/// The direction of the swarm's centre in a frame: mean of the pixels' unit vectors.
fn centre(f: &[Sample]) -> [f64; 3] {
    let mut c = [0.0; 3];
    for s in f {
        let u = enu(s.az, s.el);
        for k in 0..3 {
            c[k] += u[k];
        }
    }
    unit(c)
}

/// Gnomonic view of a frame as a person facing its centre with the zenith up sees it:
/// each pixel at (right, up) in degrees from the centre.
pub fn view(f: &[Sample]) -> Vec<(f64, f64)> {
    let u = centre(f);
    let z = [0.0, 0.0, 1.0];
    let mut up = [z[0] - u[0] * u[2], z[1] - u[1] * u[2], z[2] - u[2] * u[2]];
    if dot(up, up) < 1e-12 {
        up = [0.0, 1.0, 0.0]; // straight overhead: north up
    }
    let up = unit(up);
    let right = cross(u, up);
    f.iter()
        .map(|s| {
            let d = enu(s.az, s.el);
            let w = dot(d, u).max(1e-9);
            (
                (dot(d, right) / w).atan().to_degrees(),
                (dot(d, up) / w).atan().to_degrees(),
            )
        })
        .collect()
}

/// Star radius (px) and colour for a magnitude: brighter is bigger and whiter, from
/// 35 % of `cap` at magnitude −4 to all of it at −12 and brighter.
fn star(m: f64, cap: f64) -> (i32, RGBColor) {
    let t = ((-m - 4.0) / 8.0).clamp(0.0, 1.0);
    let r = (cap * (0.35 + 0.65 * t)).max(1.5);
    let c = RGBColor(255, (170.0 + 85.0 * t) as u8, (60.0 + 195.0 * t) as u8);
    (r.round() as i32, c)
}

/// Median distance between neighbouring points, in the points' units.
fn neighbour_distance(pts: &[(f64, f64)]) -> f64 {
    let mut d: Vec<f64> = pts
        .iter()
        .enumerate()
        .map(|(i, a)| {
            pts.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| (a.0 - b.0).hypot(a.1 - b.1))
                .fold(f64::INFINITY, f64::min)
        })
        .filter(|x| x.is_finite())
        .collect();
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2]
}

fn compass(az: f64) -> &'static str {
    const N: [&str; 8] = ["N", "NE", "E", "SE", "S", "SW", "W", "NW"];
    N[(((az.rem_euclid(360.0) + 22.5) / 45.0) as usize) % 8]
}

/// The right-hand view of one frame into `area`; `half` the half-width shown, degrees.
fn draw_view<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &Chosen,
    k: usize,
    half: (f64, f64),
    caption: bool,
) -> R {
    let (t, f) = &c.frames[k];
    let pts = view(f);
    let u = centre(f);
    let (az, el) = (
        u[0].atan2(u[1]).to_degrees().rem_euclid(360.0),
        u[2].asin().to_degrees(),
    );
    let seen: Vec<f64> = f.iter().filter_map(|s| c.mag(s)).collect();
    let sun = f.first().map(|s| (s.sun_alt, s.sun_az)).unwrap_or_default();
    let title = format!(
        "{} · {} · facing {} (az {az:.0}°), elevation {el:.0}°",
        c.site,
        c.utc(*t),
        compass(az)
    );
    let (aw, ah) = area.dim_in_pixel();
    let (plot, foot) = area.split_vertically(ah.saturating_sub(26));
    let mut chart = ChartBuilder::on(&plot)
        .margin(12)
        .caption(title, (FONT, 17).into_font().color(&INK))
        .x_label_area_size(34)
        .y_label_area_size(46)
        .build_cartesian_2d(-half.0..half.0, -half.1..half.1)
        .map_err(er)?;
    chart
        .configure_mesh()
        .bold_line_style(GRID.mix(0.5))
        .light_line_style(GRID.mix(0.15))
        .axis_style(GRID)
        .label_style((FONT, 12).into_font().color(&DIM))
        .x_desc("degrees to the right of the swarm's centre")
        .y_desc("degrees up (towards the zenith)")
        .x_label_formatter(&|v| format!("{v:.1}"))
        .y_label_formatter(&|v| format!("{v:.1}"))
        .draw()
        .map_err(er)?;
    let (pw, _) = chart.plotting_area().dim_in_pixel();
    // Stars no wider than 45 % of the distance between neighbouring pixels.
    let px_per_deg = pw as f64 / (2.0 * half.0);
    let cap = (0.45 * neighbour_distance(&pts) * px_per_deg).clamp(3.0, 18.0);
    // Unlit pixels first, as faint rings; then the stars, faint to bright.
    chart
        .draw_series(
            f.iter()
                .zip(&pts)
                .filter(|(s, _)| c.mag(s).is_none())
                .map(|(_, p)| Circle::new(*p, 3, DIM.stroke_width(1))),
        )
        .map_err(er)?;
    let mut lit: Vec<(f64, (f64, f64))> = f
        .iter()
        .zip(&pts)
        .filter_map(|(s, p)| c.mag(s).map(|m| (m, *p)))
        .collect();
    lit.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (m, p) in &lit {
        let (r, col) = star(*m, cap);
        chart
            .draw_series([
                Circle::new(*p, r + 3, col.mix(0.18).filled()),
                Circle::new(*p, r, col.filled()),
            ])
            .map_err(er)?;
    }
    if caption {
        let what = if c.flown {
            "as flown"
        } else {
            "predicted with the sails turned to the site (plan)"
        };
        let mags = match (
            seen.iter().cloned().reduce(f64::min),
            seen.iter().cloned().reduce(f64::max),
        ) {
            (Some(lo), Some(hi)) => format!("magnitudes {lo:.1} … {hi:.1}"),
            _ => "nothing lit".to_string(),
        };
        let text = format!(
            "{} of {} pixels lit, {mags} ({what}); the Sun {:.1}° below the horizon",
            seen.len(),
            f.len(),
            -sun.0
        );
        let _ = ah;
        foot.draw(&Text::new(
            text,
            (aw as i32 / 2, 4),
            (FONT, 13)
                .into_font()
                .color(&INK)
                .pos(Pos::new(HPos::Center, VPos::Top)),
        ))
        .map_err(er)?;
    }
    Ok(())
}

/// The half-widths (deg) that hold every frame's pixels, equal aspect for `w`×`h` px.
fn view_extent(c: &Chosen, w: f64, h: f64) -> (f64, f64) {
    let mut m: f64 = 0.05;
    let mut mx: f64 = 0.05;
    let mut my: f64 = 0.05;
    for (_, f) in &c.frames {
        for (x, y) in view(f) {
            mx = mx.max(x.abs());
            my = my.max(y.abs());
        }
    }
    m = m.max(mx * 1.25).max(my * 1.25 * w / h);
    (m, m * h / w)
}

/// The whole-sky chart: (az, el) → (x, y), zenith at 0, horizon at radius 1.
fn sky_xy(az: f64, el: f64) -> (f64, f64) {
    let r = (90.0 - el) / 90.0;
    let a = az.to_radians();
    (-r * a.sin(), r * a.cos())
}

fn draw_allsky<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, c: &Chosen) -> R {
    let mut chart = ChartBuilder::on(area)
        .margin(20)
        .caption(
            format!("{} — the whole sky during the pass", c.site),
            (FONT, 17).into_font().color(&INK),
        )
        .build_cartesian_2d(-1.25..1.25, -1.25..1.25)
        .map_err(er)?;
    let ring =
        |el: f64| -> Vec<(f64, f64)> { (0..=120).map(|k| sky_xy(k as f64 * 3.0, el)).collect() };
    for el in [0.0, 30.0, 60.0] {
        let style = if el == 0.0 {
            INK.stroke_width(2)
        } else {
            GRID.stroke_width(1)
        };
        chart
            .draw_series(LineSeries::new(ring(el), style))
            .map_err(er)?;
        if el > 0.0 {
            chart
                .draw_series([Text::new(
                    format!("{el:.0}°"),
                    sky_xy(180.0, el),
                    (FONT, 11).into_font().color(&DIM),
                )])
                .map_err(er)?;
        }
    }
    for (az, label) in [(0.0, "N"), (90.0, "E"), (180.0, "S"), (270.0, "W")] {
        chart
            .draw_series(LineSeries::new(
                [sky_xy(az, 90.0), sky_xy(az, 0.0)],
                GRID.stroke_width(1),
            ))
            .map_err(er)?;
        let (x, y) = sky_xy(az, -10.0);
        chart
            .draw_series([Text::new(
                label.to_string(),
                (x, y),
                (FONT, 16)
                    .into_font()
                    .color(&INK)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )])
            .map_err(er)?;
    }
    // The swarm's track, a tick each minute, and the pixels at the picture's moment.
    let track: Vec<(f64, (f64, f64))> = c
        .frames
        .iter()
        .map(|(t, f)| {
            let u = centre(f);
            (
                *t,
                sky_xy(u[0].atan2(u[1]).to_degrees(), u[2].asin().to_degrees()),
            )
        })
        .collect();
    chart
        .draw_series(LineSeries::new(
            track.iter().map(|x| x.1),
            SUN.mix(0.6).stroke_width(2),
        ))
        .map_err(er)?;
    let t0 = track.first().map(|x| x.0).unwrap_or(0.0);
    for (_, p) in track.iter().filter(|(t, _)| ((t - t0) % 60.0).abs() < 1e-6) {
        chart
            .draw_series([Circle::new(*p, 3, SUN.filled())])
            .map_err(er)?;
    }
    if let (Some(a), Some(b)) = (track.first(), track.last()) {
        for (p, label) in [(a, "start"), (b, "end")] {
            chart
                .draw_series([Text::new(
                    format!("{label} {}", &c.utc(p.0)[11..16]),
                    p.1,
                    (FONT, 12).into_font().color(&INK),
                )])
                .map_err(er)?;
        }
    }
    let (_, f) = &c.frames[c.best];
    chart
        .draw_series(f.iter().map(|s| {
            let col = if c.mag(s).is_some() {
                RGBColor(255, 250, 210)
            } else {
                DIM
            };
            Circle::new(sky_xy(s.az, s.el), 2, col.filled())
        }))
        .map_err(er)?;
    // The Sun, below the horizon: its azimuth on the horizon.
    if let Some(s) = f.first() {
        let p = sky_xy(s.sun_az, 0.0);
        chart
            .draw_series([Circle::new(p, 7, SUN.filled())])
            .map_err(er)?;
        let q = sky_xy(s.sun_az, -19.0);
        chart
            .draw_series([Text::new(
                format!("Sun {:.1}° below", -s.sun_alt),
                q,
                (FONT, 13)
                    .into_font()
                    .color(&SUN)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )])
            .map_err(er)?;
    }
    Ok(())
}

fn draw_sky<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Chosen, name: &str) -> R {
    root.fill(&NIGHT).map_err(er)?;
    let (w, h) = root.dim_in_pixel();
    let (top, body) = root.split_vertically(40);
    top.draw(&Text::new(
        format!("{name} — the show seen from {}", c.site),
        (w as i32 / 2, 10),
        (FONT, 22)
            .into_font()
            .color(&INK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(er)?;
    let (left, right) = body.split_horizontally(h - 40);
    draw_allsky(&left, c)?;
    let (rw, rh) = right.dim_in_pixel();
    let half = view_extent(c, rw as f64 - 70.0, rh as f64 - 90.0);
    draw_view(&right, c, c.best, half, true)
}

/// One panel of the spot map: the site, the spot tracks (gold while in the show
/// attitude, grey otherwise), the spots of the chosen moment as ellipses; `ext` the
/// half-width, km.
fn spot_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    c: &Chosen,
    ext: f64,
    title: &str,
) -> R {
    let (_, f) = &c.frames[c.best];
    let mut chart = ChartBuilder::on(area)
        .margin(14)
        .caption(title, (FONT, 16))
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(-ext..ext, -ext..ext)
        .map_err(er)?;
    chart
        .configure_mesh()
        .x_desc("east of the site, km")
        .y_desc("north of the site, km")
        .draw()
        .map_err(er)?;
    let inside = |p: (f64, f64)| p.0.abs() <= ext && p.1.abs() <= ext;
    // Per satellite, its spot's centre (east, north km) at each frame, and whether flown.
    type SpotTrack = Vec<((f64, f64), bool)>;
    let mut by_sat: BTreeMap<usize, SpotTrack> = BTreeMap::new();
    for (_, fr) in &c.frames {
        for s in fr {
            if let Some(p) = s.spot {
                by_sat
                    .entry(s.sat)
                    .or_default()
                    .push(((p[0], p[1]), s.flown));
            }
        }
    }
    for tr in by_sat.values() {
        for w in tr.windows(2) {
            let jump = (w[1].0 .0 - w[0].0 .0).hypot(w[1].0 .1 - w[0].0 .1);
            if !(inside(w[0].0) || inside(w[1].0)) || jump > 0.25 * ext.max(20.0) {
                continue; // off the map, or the jump when the attitude switches
            }
            let col = if w[0].1 && w[1].1 {
                RGBColor(220, 150, 0)
            } else {
                RGBColor(150, 150, 150)
            };
            chart
                .draw_series(LineSeries::new([w[0].0, w[1].0], col.mix(0.5)))
                .map_err(er)?;
        }
    }
    for s in f.iter().filter_map(|s| s.spot) {
        // Ellipse: `along` along the ray's azimuth, `across` perpendicular to it.
        let (a, b) = (0.5 * s[3], 0.5 * s[2]);
        let (sa, ca) = s[4].to_radians().sin_cos();
        let poly: Vec<(f64, f64)> = (0..=48)
            .map(|k| {
                let p = k as f64 * std::f64::consts::TAU / 48.0;
                let (u, v) = (a * p.cos(), b * p.sin());
                (s[0] + u * sa + v * ca, s[1] + u * ca - v * sa)
            })
            .collect();
        if !poly.iter().any(|p| inside(*p)) {
            continue;
        }
        chart
            .draw_series([Polygon::new(poly.clone(), RGBColor(255, 200, 0).mix(0.15))])
            .map_err(er)?;
        chart
            .draw_series(LineSeries::new(poly, RGBColor(220, 150, 0).mix(0.7)))
            .map_err(er)?;
    }
    chart
        .draw_series([Cross::new((0.0, 0.0), 8, RED.stroke_width(3))])
        .map_err(er)?;
    chart
        .draw_series([Text::new(
            c.site.clone(),
            (0.0, 0.0),
            (FONT, 15)
                .into_font()
                .color(&RED)
                .pos(Pos::new(HPos::Left, VPos::Bottom)),
        )])
        .map_err(er)?;
    Ok(())
}

fn draw_spots<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &Chosen, name: &str) -> R {
    root.fill(&WHITE).map_err(er)?;
    let (t, f) = &c.frames[c.best];
    let spots: Vec<[f64; 5]> = f.iter().filter_map(|s| s.spot).collect();
    let near: Vec<&[f64; 5]> = spots.iter().filter(|s| s[0].hypot(s[1]) < 50.0).collect();
    let mut zoom: f64 = 5.0;
    for s in &near {
        zoom = zoom
            .max(s[0].abs() + 0.6 * s[3])
            .max(s[1].abs() + 0.6 * s[3]);
    }
    let mut wide: f64 = 4.0 * zoom;
    for (_, fr) in &c.frames {
        for p in fr.iter().filter_map(|s| s.spot) {
            if p[0].hypot(p[1]) < 3000.0 {
                wide = wide.max(p[0].abs().max(p[1].abs()) * 1.05);
            }
        }
    }
    let (w, h) = root.dim_in_pixel();
    let (top, rest) = root.split_vertically(34);
    let mode = if c.flown {
        "as flown"
    } else {
        "as flown (plan: the sails are not turned to the site)"
    };
    top.draw(&Text::new(
        format!(
            "{name} — lit spots around {} at {}, {mode}",
            c.site,
            c.utc(*t)
        ),
        (w as i32 / 2, 8),
        (FONT, 19)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(er)?;
    let (body, foot) = rest.split_vertically(h - 34 - 28);
    let (left, right) = body.split_horizontally(w / 2);
    spot_panel(&left, c, zoom, "the spots now")?;
    spot_panel(
        &right,
        c,
        wide,
        "their centres through the pass (gold: sails turned to the site)",
    )?;
    let note = match near.first() {
        Some(s) => format!(
            "{} of {} spots within 50 km of the site; one spot ≈ {:.1} km across × {:.1} km along the beam's azimuth",
            near.len(),
            f.len(),
            s[2],
            s[3]
        ),
        None => format!(
            "no spot within 50 km of the site ({} of {} reach the ground at all)",
            spots.len(),
            f.len()
        ),
    };
    foot.draw(&Text::new(
        note,
        (w as i32 / 2, 4),
        (FONT, 14)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Top)),
    ))
    .map_err(er)?;
    Ok(())
}

/// A fixed night-sky palette (navy → white, navy → gold, greys) with a 15-bit lookup.
struct Palette {
    rgb: Vec<[u8; 3]>,
    lut: Vec<u8>,
    known: Vec<bool>,
}

impl Palette {
    fn new() -> Self {
        let lerp = |a: [u8; 3], b: [u8; 3], t: f64| -> [u8; 3] {
            std::array::from_fn(|k| (a[k] as f64 + (b[k] as f64 - a[k] as f64) * t).round() as u8)
        };
        let night = [NIGHT.0, NIGHT.1, NIGHT.2];
        let mut rgb = Vec::new();
        let gold = [255u8, 170, 60];
        for (a, b, n) in [
            (night, [255u8, 255, 255], 80),
            (night, [255, 200, 80], 48),
            (night, [GRID.0, GRID.1, GRID.2], 32),
            (night, [0, 0, 0], 16),
            (night, [255, 120, 40], 32),
            // The stars' own colours (see `star`).
            (gold, [255, 255, 255], 48),
        ] {
            for i in 0..n {
                rgb.push(lerp(a, b, i as f64 / (n - 1) as f64));
            }
        }
        rgb.truncate(256);
        Palette {
            rgb,
            lut: vec![0; 32768],
            known: vec![false; 32768],
        }
    }

    fn index(&mut self, p: &[u8]) -> u8 {
        let c = ((p[0] as usize >> 3) << 10) | ((p[1] as usize >> 3) << 5) | (p[2] as usize >> 3);
        if !self.known[c] {
            let q = [(c >> 10) & 31, (c >> 5) & 31, c & 31].map(|v| (v * 255 / 31) as i32);
            let best = self
                .rgb
                .iter()
                .enumerate()
                .min_by_key(|(_, e)| {
                    let d = [e[0] as i32 - q[0], e[1] as i32 - q[1], e[2] as i32 - q[2]];
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                })
                .map(|(i, _)| i)
                .unwrap_or(0);
            self.lut[c] = best as u8;
            self.known[c] = true;
        }
        self.lut[c]
    }

    fn bytes(&self) -> Vec<u8> {
        let mut v: Vec<u8> = self.rgb.iter().flatten().copied().collect();
        v.resize(256 * 3, 0);
        v
    }
}

/// `show.gif`: the right-hand view, one frame per sample (every second one beyond 120).
fn draw_gif(path: &Path, c: &Chosen) -> R {
    let (w, h) = (760u32, 600u32);
    let half = view_extent(c, w as f64 - 70.0, h as f64 - 90.0);
    let step = c.frames.len().div_ceil(120).max(1);
    let mut pal = Palette::new();
    let file = std::fs::File::create(path).map_err(|e| format!("cannot create: {e}"))?;
    let mut enc = gif::Encoder::new(
        std::io::BufWriter::new(file),
        w as u16,
        h as u16,
        &pal.bytes(),
    )
    .map_err(er)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(er)?;
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let picked: Vec<usize> = (0..c.frames.len()).step_by(step).collect();
    for (n, &k) in picked.iter().enumerate() {
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
            root.fill(&NIGHT).map_err(er)?;
            draw_view(&root, c, k, half, true)?;
            root.present().map_err(er)?;
        }
        let frame = gif::Frame {
            width: w as u16,
            height: h as u16,
            delay: if n + 1 == picked.len() { 250 } else { 12 },
            buffer: std::borrow::Cow::Owned(rgb.chunks_exact(3).map(|p| pal.index(p)).collect()),
            ..Default::default()
        };
        enc.write_frame(&frame).map_err(er)?;
    }
    Ok(())
}

/// Draws the show's plots of a run directory (none without `show_samples.csv` or a
/// viewable pass); returns the files written.
pub fn draw(dir: &Path, name: &str) -> R<Vec<PathBuf>> {
    let csv = dir.join("show_samples.csv");
    if !csv.is_file() {
        return Ok(Vec::new());
    }
    let samples = load(&csv)?;
    let summary: serde_json::Value = std::fs::read_to_string(dir.join("summary.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    let Some(c) = choose(&samples, &summary) else {
        return Ok(Vec::new());
    };
    let mut written = Vec::new();
    let sky = dir.join("show_sky.png");
    super::guarded(&sky, || {
        let root = BitMapBackend::new(&sky, (1500, 760)).into_drawing_area();
        draw_sky(&root, &c, name)?;
        root.present().map_err(er)
    })?;
    written.push(sky);
    let spots = dir.join("show_spots.png");
    super::guarded(&spots, || {
        let root = BitMapBackend::new(&spots, (1600, 860)).into_drawing_area();
        draw_spots(&root, &c, name)?;
        root.present().map_err(er)
    })?;
    written.push(spots);
    let gif = dir.join("show.gif");
    super::guarded(&gif, || draw_gif(&gif, &c))?;
    written.push(gif);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;

    fn sample(az: f64, el: f64) -> Sample {
        Sample {
            site: "S".into(),
            pass: 0,
            t: 0.0,
            sat: 0,
            az,
            el,
            mag: None,
            aimed: None,
            status: String::new(),
            flown: false,
            spot: None,
            sun_alt: -10.0,
            sun_az: 270.0,
        }
    }

    #[test]
    fn the_view_is_what_a_person_facing_the_swarm_sees() {
        // Facing south at 30°: higher is up, the west (larger azimuth) is to the right.
        let f = vec![
            sample(180.0, 30.0),
            sample(180.0, 31.0),
            sample(181.0, 30.0),
        ];
        let v = view(&f);
        let c = view(&f[..1])[0];
        assert!(c.0.abs() < 1e-9 && c.1.abs() < 1e-9);
        assert!(v[1].1 > v[0].1 && (v[1].0 - v[0].0).abs() < 0.02, "{v:?}");
        assert!(v[2].0 > v[0].0 && (v[2].1 - v[0].1).abs() < 0.02, "{v:?}");
        // One degree of azimuth at 30° elevation spans cos 30° of a degree across.
        let span = view(&[sample(180.0, 30.0), sample(181.0, 30.0)]);
        assert!(
            ((span[1].0 - span[0].0) - 30f64.to_radians().cos()).abs() < 0.01,
            "{span:?}"
        );
        // Facing north, the east is to the right.
        let n = view(&[sample(0.0, 20.0), sample(1.0, 20.0)]);
        assert!(n[1].0 > n[0].0);
        assert_eq!(compass(359.0), "N");
        assert_eq!(compass(200.0), "S");
        let (r1, _) = star(-6.0, 10.0);
        let (r2, _) = star(-11.0, 10.0);
        assert!(r2 > r1);
    }

    /// A run directory with one pass of 9 pixels over 10 samples.
    fn write_dir(dir: &Path) {
        let mut csv = rundata::show::COLUMNS.join(",") + "\n";
        for j in 0..10 {
            let t = 1000.0 + 5.0 * j as f64;
            for k in 0..9 {
                let (az, el) = (
                    170.0 + j as f64 + 0.1 * (k % 3) as f64,
                    40.0 + 0.1 * (k / 3) as f64,
                );
                let mag = if j >= 2 {
                    format!("{:.3}", -9.0 - 0.1 * k as f64)
                } else {
                    String::new()
                };
                let status = if j >= 2 { "visible" } else { "spot_missed" };
                writeln!(
                    csv,
                    "Here,0,{t},{k},{az},{el},600,1,{mag},-9.5,{status},{},0.01,-0.02,5.0,7.5,{},-9.5,280",
                    u8::from(j >= 2),
                    az
                )
                .unwrap();
            }
        }
        std::fs::write(dir.join("show_samples.csv"), csv).unwrap();
        std::fs::write(
            dir.join("summary.json"),
            r#"{"show": {"best_pass": 0, "passes": [{"site": "Here", "pass": 0, "start_utc": "2020-03-21T16:36:40.000Z", "start_h": 0.27777777777777778}]}}"#,
        )
        .unwrap();
    }

    #[test]
    fn draws_the_sky_the_spots_and_the_pass() {
        let dir =
            std::env::temp_dir().join(format!("skywriter-show-report-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        super::super::ensure_font().unwrap();
        write_dir(&dir);
        let files = draw(&dir, "demo").unwrap();
        let names: Vec<String> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["show_sky.png", "show_spots.png", "show.gif"]);
        for f in &files[..2] {
            let b = std::fs::read(f).unwrap();
            assert_eq!(&b[..8], b"\x89PNG\r\n\x1a\n");
        }
        // One GIF frame per sample; the last has the nine stars (bright yellow-white).
        let mut opts = gif::DecodeOptions::new();
        opts.set_color_output(gif::ColorOutput::RGBA);
        let mut dec = opts
            .read_info(std::fs::File::open(dir.join("show.gif")).unwrap())
            .unwrap();
        let mut frames = Vec::new();
        while let Some(f) = dec.read_next_frame().unwrap() {
            frames.push(f.buffer.to_vec());
        }
        assert_eq!(frames.len(), 10);
        let bright = |f: &[u8]| {
            f.chunks_exact(4)
                .filter(|p| p[0] > 240 && p[1] > 220 && p[2] > 150)
                .count()
        };
        assert!(bright(&frames[9]) > 9 * 20, "{}", bright(&frames[9]));
        assert!(
            bright(&frames[9]) > 3 * bright(&frames[0]),
            "{} {}",
            bright(&frames[9]),
            bright(&frames[0])
        );
        // The UTC of a sample follows from the pass's start.
        let s = load(&dir.join("show_samples.csv")).unwrap();
        let c = choose(
            &s,
            &serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap())
                .unwrap(),
        )
        .unwrap();
        assert_eq!(c.utc(1000.0), "2020-03-21 16:36:40 UTC");
        assert!(c.flown && c.best >= 2);
        // A broken file is named; no file draws nothing.
        std::fs::write(
            dir.join("show_samples.csv"),
            rundata::show::COLUMNS.join(",") + "\nHere,0,x\n",
        )
        .unwrap();
        let e = draw(&dir, "demo").unwrap_err();
        assert!(e.contains("show_samples.csv:2"), "{e}");
        std::fs::remove_file(dir.join("show_samples.csv")).unwrap();
        assert!(draw(&dir, "demo").unwrap().is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
