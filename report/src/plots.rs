//! The individual plots, generic over the drawing backend (PNG bitmap or SVG).

use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rundata::{image::Pixel, steps::Steps, summary::Summary};

/// A point of a plot.
type Xy = (f64, f64);

pub const FONT: &str = "sans-serif";

pub type R<T = ()> = Result<T, String>;

pub fn er<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

pub const C_BLUE: RGBColor = RGBColor(31, 119, 180);
pub const C_ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const C_GREEN: RGBColor = RGBColor(44, 160, 44);
pub const C_RED: RGBColor = RGBColor(214, 39, 40);
pub const C_PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const C_GREY: RGBColor = RGBColor(110, 110, 110);
pub const C_LIGHT: RGBColor = RGBColor(200, 200, 200);
pub const C_BROWN: RGBColor = RGBColor(140, 86, 75);

/// Everything a plot may use.
pub struct Ctx<'a> {
    pub summary: &'a Summary,
    pub steps: &'a Steps,
    pub image: Option<&'a [Pixel]>,
    /// Scenario name for titles.
    pub name: String,
    /// Draw the image as seen from the ground at its instant, not upright.
    pub as_seen: bool,
}

impl Ctx<'_> {
    /// One line under the title: mode, satellites, spacing, milestones.
    pub fn subtitle(&self) -> String {
        let s = self.summary;
        let mut parts = Vec::new();
        if let Some(m) = &s.mode {
            parts.push(format!("mode: {m}"));
        }
        if let Some(n) = s.satellites {
            parts.push(format!("{n:.0} satellites"));
        }
        if let Some(sp) = s.spacing_m {
            parts.push(format!("spacing {} m", fmt_num(sp)));
        }
        let times = |conv: Option<f64>, formed: Option<f64>| {
            format!(
                "{}, {}",
                match conv {
                    Some(h) => format!("converged at {h:.2} h"),
                    None => "not converged".to_string(),
                },
                match formed {
                    Some(h) => format!("image formed at {h:.2} h"),
                    None => "image not formed".to_string(),
                }
            )
        };
        if self.steps.degraded() {
            parts.push(format!(
                "live swarm: {}",
                times(s.live_converged_h, s.live_image_formed_h)
            ));
            parts.push(format!("all: {}", times(s.converged_h, s.image_formed_h)));
        } else {
            parts.push(times(s.converged_h, s.image_formed_h));
            if let Some(h) = s.converged_strict_h {
                parts.push(format!("strictly below 500 m from {h:.2} h"));
            }
        }
        parts.join("  ·  ")
    }

    /// Vertical milestone lines: (time in h, legend label, colour).
    fn milestones(&self) -> Vec<(f64, String, RGBColor)> {
        let mut v = Vec::new();
        if let Some(h) = self.summary.converged_h {
            v.push((h, format!("converged ({h:.2} h)"), C_GREY));
        }
        if let Some(h) = self.summary.image_formed_h {
            v.push((h, format!("image formed ({h:.2} h)"), C_PURPLE));
        }
        v
    }
}

// ---------------------------------------------------------------------------
// Number helpers

/// Compact number for text: no trailing zeros, scientific when very large/small.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return "—".to_string();
    }
    let a = v.abs();
    if a == 0.0 {
        return "0".to_string();
    }
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.3e}");
    }
    // About four significant digits.
    let dec = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.dec$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Tick label for a linear axis spanning `span`.
fn fmt_tick(v: f64, span: f64) -> String {
    let a = v.abs();
    if a >= 1e6 || (span > 0.0 && span < 1e-4) {
        return format!("{v:.2e}");
    }
    // Enough decimals for ticks down to span/20 apart; trailing zeros dropped.
    let dec = if span > 0.0 && span.is_finite() {
        (-(span / 20.0).log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let s = format!("{v:.dec$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Tick label for a log axis.
fn fmt_log_tick(v: f64) -> String {
    if (0.01..100000.0).contains(&v) {
        return fmt_num(v);
    }
    let e = v.log10().floor();
    let m = v / 10f64.powf(e);
    if (m - m.round()).abs() < 1e-6 {
        if m.round() == 1.0 {
            format!("1e{}", e as i32)
        } else {
            format!("{}e{}", m.round(), e as i32)
        }
    } else {
        format!("{v:.1e}")
    }
}

/// Tick marks of a log axis over `lo..hi`: (labelled, light grid lines).
pub fn log_ticks(lo: f64, hi: f64) -> (Vec<f64>, Vec<f64>) {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return (Vec::new(), Vec::new());
    }
    let e0 = lo.log10().floor() as i32;
    let e1 = hi.log10().ceil() as i32;
    let decades = e1 - e0;
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let pick = |mults: &[f64], step: i32| -> Vec<f64> {
        let mut v = Vec::new();
        let mut e = e0;
        while e <= e1 {
            for m in mults {
                let x = m * 10f64.powi(e);
                if inside(x) {
                    v.push(x);
                }
            }
            e += step;
        }
        v
    };
    const ALL: [f64; 9] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
    let mut bold = if decades <= 4 {
        pick(&[1.0, 2.0, 5.0], 1)
    } else {
        pick(&[1.0], (decades + 9) / 10)
    };
    if bold.len() < 4 {
        bold = pick(&ALL, 1);
    }
    let light = if decades <= 6 {
        pick(&ALL, 1)
    } else {
        pick(&[1.0], 1)
    };
    (bold, light)
}

pub fn finite_minmax<'a>(it: impl IntoIterator<Item = &'a f64>) -> Option<(f64, f64)> {
    let mut r: Option<(f64, f64)> = None;
    for &v in it {
        if v.is_finite() {
            r = Some(match r {
                None => (v, v),
                Some((a, b)) => (a.min(v), b.max(v)),
            });
        }
    }
    r
}

/// `lo..hi` widened by `frac` of its span; a degenerate or missing range becomes a sane one.
pub fn pad_range(r: Option<(f64, f64)>, frac: f64) -> (f64, f64) {
    match r {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() => {
            let span = hi - lo;
            if !span.is_finite() {
                return (lo, hi);
            }
            let scale = lo.abs().max(hi.abs());
            if span <= scale * 1e-9 || span <= f64::MIN_POSITIVE {
                let d = if scale > 0.0 { scale * 0.1 } else { 1.0 };
                (lo - d, hi + d)
            } else {
                (lo - span * frac, hi + span * frac)
            }
        }
        _ => (0.0, 1.0),
    }
}

/// The p-th quantile (0..1) of the finite values.
pub fn quantile(values: &[f64], p: f64) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let pos = p.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let i = pos.floor() as usize;
    let j = (i + 1).min(v.len() - 1);
    Some(v[i] + (v[j] - v[i]) * (pos - i as f64))
}

/// Positive-finite range for a log axis, widened a little; a default when nothing fits.
fn log_range(values: &[f64]) -> (f64, f64) {
    let pos: Vec<f64> = values
        .iter()
        .copied()
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    match finite_minmax(&pos) {
        Some((lo, hi)) => {
            let (lo, hi) = if hi / lo < 1.5 {
                (lo / 1.5, hi * 1.5)
            } else {
                (lo / 1.2, hi * 1.2)
            };
            (lo, hi)
        }
        None => (1e-3, 1.0),
    }
}

/// Time range of the run in hours.
fn time_range(t: &[f64]) -> (f64, f64) {
    match finite_minmax(t) {
        Some((a, b)) if b > a => (a, b),
        Some((a, _)) => (a - 0.5, a + 0.5),
        None => (0.0, 1.0),
    }
}

/// An SI prefix for a quantity whose magnitude is about `max_abs`: (factor, prefix).
pub fn si_scale(max_abs: f64) -> (f64, &'static str) {
    const P: [(f64, &str); 5] = [(1.0, ""), (1e3, "m"), (1e6, "µ"), (1e9, "n"), (1e12, "p")];
    if !(max_abs.is_finite() && max_abs > 0.0) {
        return (1.0, "");
    }
    for (f, p) in P {
        if max_abs * f >= 1.0 {
            return (f, p);
        }
    }
    P[P.len() - 1]
}

// ---------------------------------------------------------------------------
// Generic time-series panel

pub struct Series<'a> {
    pub name: String,
    pub xs: &'a [f64],
    pub ys: Vec<f64>,
    pub color: RGBColor,
    pub width: u32,
    pub dashed: bool,
}

impl<'a> Series<'a> {
    pub fn new(name: impl Into<String>, xs: &'a [f64], ys: Vec<f64>, color: RGBColor) -> Self {
        Series {
            name: name.into(),
            xs,
            ys,
            color,
            width: 2,
            dashed: false,
        }
    }
    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

#[derive(Clone, Copy, PartialEq)]
pub enum YRange {
    /// Data range, padded.
    Auto,
    /// Fixed; values outside are clamped to the edge.
    Fixed(f64, f64),
    /// Logarithmic over the positive data.
    Log,
}

pub struct Panel<'a> {
    pub caption: Option<String>,
    pub y_desc: String,
    pub series: Vec<Series<'a>>,
    pub y: YRange,
    /// Only this time window (h) is shown; `None` = the whole run.
    pub x_window: Option<(f64, f64)>,
    /// Horizontal reference lines: (y, legend label, colour).
    pub hlines: Vec<(f64, String, RGBColor)>,
    /// A filled band between two curves: (lower, upper, colour, label).
    pub band: Option<(Vec<f64>, Vec<f64>, RGBColor, String)>,
    pub legend_pos: SeriesLabelPosition,
    /// Vertical event lines: (time h, legend label — empty: none, colour).
    pub vlines: Vec<(f64, String, RGBColor)>,
    /// Draw the legend box inside the panel (off: the figure has one legend strip).
    pub legend: bool,
}

impl<'a> Panel<'a> {
    pub fn new(y_desc: impl Into<String>, series: Vec<Series<'a>>) -> Self {
        Panel {
            caption: None,
            y_desc: y_desc.into(),
            series,
            y: YRange::Auto,
            x_window: None,
            hlines: Vec::new(),
            band: None,
            legend_pos: SeriesLabelPosition::UpperRight,
            vlines: Vec::new(),
            legend: true,
        }
    }
}

/// Splits (x, y) into runs of finite points inside the x window.
fn segments(
    xs: &[f64],
    ys: &[f64],
    xw: (f64, f64),
    clamp: Option<(f64, f64)>,
) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (&x, &y) in xs.iter().zip(ys) {
        if x.is_finite() && y.is_finite() && x >= xw.0 && x <= xw.1 {
            let y = match clamp {
                Some((lo, hi)) => y.clamp(lo, hi),
                None => y,
            };
            cur.push((x, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    let bucket = (xw.1 - xw.0) / DECIMATE_BUCKETS as f64;
    out.into_iter().map(|s| decimate(s, bucket)).collect()
}

/// Lines longer than this are thinned before drawing.
const DECIMATE_ABOVE: usize = 6000;
/// Into this many time buckets over the window (about 2 per pixel column).
const DECIMATE_BUCKETS: usize = 2400;

/// Keeps the first, lowest, highest and last point of each time bucket (in their order),
/// so a long line keeps its envelope while the PNG and especially the SVG stay small.
pub fn decimate(seg: Vec<(f64, f64)>, bucket: f64) -> Vec<(f64, f64)> {
    if seg.len() <= DECIMATE_ABOVE || bucket.is_nan() || bucket <= 0.0 {
        return seg;
    }
    let mut out = Vec::with_capacity(4 * DECIMATE_BUCKETS + 4);
    let mut i = 0;
    while i < seg.len() {
        let b = (seg[i].0 / bucket).floor();
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < seg.len() && (seg[j].0 / bucket).floor() == b {
            if seg[j].1 < seg[lo].1 {
                lo = j;
            }
            if seg[j].1 > seg[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo, hi, j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(seg[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Splits a line (data points `pts`, at pixels `px`) for drawing with a stroke wider than
/// 1 px: plotters outlines such a path as one polygon whose joins spike far out where the
/// line turns back sharply (noisy or bang-bang data, several samples per pixel column).
/// Points on the same pixel as the previous one are dropped, and the line is cut where
/// it turns by more than about 100°; pieces join end to start, so nothing is lost.
pub fn stroke_pieces(pts: &[(f64, f64)], px: &[(i32, i32)]) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut cur_px: Vec<(i32, i32)> = Vec::new();
    for (&p, &q) in pts.iter().zip(px) {
        if cur_px.last() == Some(&q) {
            continue;
        }
        if cur_px.len() >= 2 {
            let (a, b) = (cur_px[cur_px.len() - 2], cur_px[cur_px.len() - 1]);
            let v1 = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
            let v2 = ((q.0 - b.0) as f64, (q.1 - b.1) as f64);
            let cos = (v1.0 * v2.0 + v1.1 * v2.1) / (v1.0.hypot(v1.1) * v2.0.hypot(v2.1));
            if cos < -0.17 {
                let last = *cur.last().unwrap_or(&p);
                out.push(std::mem::replace(&mut cur, vec![last]));
                cur_px = vec![b];
            }
        }
        cur.push(p);
        cur_px.push(q);
    }
    // (Empty when every point is on one pixel.)
    if cur.len() >= 2 {
        out.push(cur);
    }
    out
}

/// Draws a time-series panel (time in hours on x) onto `area`.
pub fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, ctx: &Ctx, p: &Panel) -> R {
    let full = time_range(&ctx.steps.t_h);
    let xw = p.x_window.unwrap_or(full);
    let xw = if xw.1 > xw.0 { xw } else { full };
    let in_window = |s: &Series| -> Vec<f64> {
        s.xs.iter()
            .zip(&s.ys)
            .filter(|(x, _)| **x >= xw.0 && **x <= xw.1)
            .map(|(_, y)| *y)
            .collect()
    };
    let mut all: Vec<f64> = p.series.iter().flat_map(in_window).collect();
    if let Some((lo, hi, ..)) = &p.band {
        for v in [lo, hi] {
            all.extend(
                ctx.steps
                    .t_h
                    .iter()
                    .zip(v)
                    .filter(|(x, _)| **x >= xw.0 && **x <= xw.1)
                    .map(|(_, y)| *y),
            );
        }
    }
    let has_data = all.iter().any(|v| v.is_finite());

    let mut cb = ChartBuilder::on(area);
    cb.margin(10)
        .margin_right(25)
        .x_label_area_size(50)
        .y_label_area_size(90);
    if let Some(c) = &p.caption {
        cb.caption(c, (FONT, 20));
    }
    match p.y {
        YRange::Log => {
            let (lo, hi) = log_range(&all);
            let mut chart = cb
                .build_cartesian_2d(
                    xw.0..xw.1,
                    (lo..hi)
                        .log_scale()
                        .with_key_points(log_ticks(lo, hi).0)
                        .with_light_points(log_ticks(lo, hi).1),
                )
                .map_err(er)?;
            chart
                .configure_mesh()
                .x_desc("time (h)")
                .y_desc(p.y_desc.as_str())
                .label_style((FONT, 16))
                .axis_desc_style((FONT, 18))
                .x_label_formatter(&|v| fmt_tick(*v, xw.1 - xw.0))
                .y_label_formatter(&|v| fmt_log_tick(*v))
                .light_line_style(RGBColor(235, 235, 235))
                .max_light_lines(4)
                .draw()
                .map_err(er)?;
            fill_chart(&mut chart, ctx, p, xw, Some((lo, hi)), true, has_data)
        }
        YRange::Auto | YRange::Fixed(..) => {
            let (lo, hi, clamp) = match p.y {
                YRange::Fixed(lo, hi) if hi > lo => (lo, hi, Some((lo, hi))),
                _ => {
                    let (lo, hi) = pad_range(finite_minmax(&all), 0.05);
                    (lo, hi, None)
                }
            };
            let mut chart = cb.build_cartesian_2d(xw.0..xw.1, lo..hi).map_err(er)?;
            chart
                .configure_mesh()
                .x_desc("time (h)")
                .y_desc(p.y_desc.as_str())
                .label_style((FONT, 16))
                .axis_desc_style((FONT, 18))
                .x_label_formatter(&|v| fmt_tick(*v, xw.1 - xw.0))
                .y_label_formatter(&|v| fmt_tick(*v, hi - lo))
                .light_line_style(RGBColor(235, 235, 235))
                .max_light_lines(4)
                .draw()
                .map_err(er)?;
            fill_chart(
                &mut chart,
                ctx,
                p,
                xw,
                clamp.or(Some((lo, hi))),
                false,
                has_data,
            )
        }
    }
}

fn fill_chart<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    ctx: &Ctx,
    p: &Panel,
    xw: (f64, f64),
    clamp: Option<(f64, f64)>,
    log: bool,
    has_data: bool,
) -> R
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (ylo, yhi) = clamp.unwrap_or((0.0, 1.0));
    let fix = |v: f64| -> f64 {
        if log && v <= 0.0 {
            f64::NAN
        } else {
            v
        }
    };
    let mut legend = false;

    if let Some((lo, hi, color, label)) = &p.band {
        let lo: Vec<f64> = lo.iter().map(|v| fix(*v)).collect();
        let hi: Vec<f64> = hi.iter().map(|v| fix(*v)).collect();
        // Polygons over runs where both bounds are finite.
        let t = &ctx.steps.t_h;
        let mut first = true;
        let mut start = 0;
        let n = t.len().min(lo.len()).min(hi.len());
        let ok = |i: usize| {
            t[i].is_finite()
                && lo[i].is_finite()
                && hi[i].is_finite()
                && t[i] >= xw.0
                && t[i] <= xw.1
        };
        while start < n {
            if !ok(start) {
                start += 1;
                continue;
            }
            let mut end = start;
            while end < n && ok(end) {
                end += 1;
            }
            let mut poly: Vec<(f64, f64)> = (start..end)
                .map(|i| (t[i], hi[i].clamp(ylo, yhi)))
                .collect();
            poly.extend((start..end).rev().map(|i| (t[i], lo[i].clamp(ylo, yhi))));
            let style = color.mix(0.25).filled();
            let anno = chart
                .draw_series(std::iter::once(Polygon::new(poly, style)))
                .map_err(er)?;
            if first {
                let c = *color;
                anno.label(label.as_str()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.mix(0.25).filled())
                });
                legend = true;
                first = false;
            }
            start = end;
        }
    }

    for (y, label, color) in &p.hlines {
        let style = ShapeStyle::from(*color).stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(xw.0, *y), (xw.1, *y)],
                10,
                6,
                style,
            ))
            .map_err(er)?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        legend = true;
    }

    for s in &p.series {
        let ys: Vec<f64> = s.ys.iter().map(|v| fix(*v)).collect();
        let segs = segments(s.xs, &ys, xw, clamp);
        let style = ShapeStyle::from(s.color).stroke_width(s.width);
        let mut labelled = false;
        for seg in segs.iter().filter(|g| !g.is_empty()) {
            let anno = if s.dashed {
                chart
                    .draw_series(DashedLineSeries::new(seg.clone(), 6, 4, style))
                    .map_err(er)?
            } else if seg.len() == 1 {
                chart
                    .draw_series(std::iter::once(Circle::new(seg[0], 2, style.filled())))
                    .map_err(er)?
            } else if s.width <= 1 {
                chart
                    .draw_series(LineSeries::new(seg.iter().copied(), style))
                    .map_err(er)?
            } else {
                let px: Vec<(i32, i32)> = seg.iter().map(|p| chart.backend_coord(p)).collect();
                let pieces = stroke_pieces(seg, &px);
                if pieces.is_empty() {
                    chart
                        .draw_series(std::iter::once(Circle::new(seg[0], 2, style.filled())))
                        .map_err(er)?
                } else {
                    chart
                        .draw_series(pieces.into_iter().map(|p| PathElement::new(p, style)))
                        .map_err(er)?
                }
            };
            if !labelled {
                anno.label(s.name.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                labelled = true;
                legend = true;
            }
        }
        if !labelled {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(er)?
                .label(format!("{} (no data)", s.name))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            legend = true;
        }
    }

    for (h, label, color) in ctx.milestones() {
        if h >= xw.0 && h <= xw.1 {
            let style = ShapeStyle::from(color).stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(vec![(h, ylo), (h, yhi)], 8, 6, style))
                .map_err(er)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            legend = true;
        }
    }

    for (h, label, color) in &p.vlines {
        if *h >= xw.0 && *h <= xw.1 {
            let style = ShapeStyle::from(*color).stroke_width(2);
            let anno = chart
                .draw_series(LineSeries::new(vec![(*h, ylo), (*h, yhi)], style))
                .map_err(er)?;
            if !label.is_empty() {
                anno.label(label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
                legend = true;
            }
        }
    }

    if !has_data {
        let mid_x = 0.5 * (xw.0 + xw.1);
        let mid_y = if log {
            (ylo * yhi).sqrt()
        } else {
            0.5 * (ylo + yhi)
        };
        chart
            .draw_series(std::iter::once(Text::new(
                "no data",
                (mid_x, mid_y),
                (FONT, 28)
                    .into_font()
                    .color(&C_GREY)
                    .pos(Pos::new(HPos::Center, VPos::Center)),
            )))
            .map_err(er)?;
    }

    if legend && p.legend {
        chart
            .configure_series_labels()
            .position(p.legend_pos.clone())
            .label_font((FONT, 16))
            .background_style(WHITE.mix(0.85))
            .border_style(C_LIGHT)
            .draw()
            .map_err(er)?;
    }
    Ok(())
}

/// One entry of a [`legend_strip`]: label, colour, line width, dashed.
pub type LegendItem = (String, RGBColor, u32, bool);

/// A one-line legend across the top of `area` (for figures whose panels are too full
/// for a legend box of their own); returns the area below it.
pub fn legend_strip<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    items: &[LegendItem],
) -> R<DrawingArea<DB, Shift>> {
    let (strip, rest) = area.split_vertically(34);
    let font = (FONT, 17).into_font().color(&BLACK);
    let (w, _) = strip.dim_in_pixel();
    let widths: Vec<i32> = items
        .iter()
        .map(|(l, ..)| {
            strip
                .estimate_text_size(l, &font)
                .map(|s| s.0 as i32)
                .unwrap_or(0)
        })
        .collect();
    let total: i32 = widths.iter().map(|w| w + 30 + 36).sum();
    let mut x = ((w as i32 - total) / 2).max(10);
    let y = 17;
    for ((label, color, width, dashed), tw) in items.iter().zip(widths) {
        let style = ShapeStyle::from(*color).stroke_width(*width);
        if *dashed {
            for k in 0..3 {
                strip
                    .draw(&PathElement::new(
                        vec![(x + 10 * k, y), (x + 10 * k + 6, y)],
                        style,
                    ))
                    .map_err(er)?;
            }
        } else {
            strip
                .draw(&PathElement::new(vec![(x, y), (x + 26, y)], style))
                .map_err(er)?;
        }
        strip
            .draw_text(
                label,
                &font.pos(Pos::new(HPos::Left, VPos::Center)),
                (x + 32, y),
            )
            .map_err(er)?;
        x += tw + 30 + 36;
    }
    Ok(rest)
}

/// Fills the area white and draws the title (and subtitle); returns the area below.
pub fn header<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: &str,
) -> R<DrawingArea<DB, Shift>> {
    area.fill(&WHITE).map_err(er)?;
    let area = area.margin(8, 0, 0, 0);
    let below = area
        .titled(title, (FONT, 28).into_font().color(&BLACK))
        .map_err(er)?;
    if subtitle.is_empty() {
        return Ok(below);
    }
    below
        .titled(subtitle, (FONT, 17).into_font().color(&C_GREY))
        .map_err(er)
}

// ---------------------------------------------------------------------------
// The plots

/// Plot 2: Error of satellite 2 relative to satellite 1.
pub fn pair_error<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let area = header(
        root,
        &format!(
            "{} — error of satellite 2 relative to satellite 1",
            ctx.name
        ),
        &ctx.subtitle(),
    )?;
    let panels = area.split_evenly((2, 1));
    let st = ctx.steps;
    let t = &st.t_h;
    let mk = || {
        vec![
            Series::new("e_x (along-track)", t, st.pair_e[0].clone(), C_BLUE),
            Series::new("e_y (cross-track)", t, st.pair_e[1].clone(), C_GREEN),
            Series::new("e_z (radial)", t, st.pair_e[2].clone(), C_RED),
        ]
    };
    let mut top = Panel::new("error (m)", mk());
    top.caption = Some("whole run".into());
    draw_panel(&panels[0], ctx, &top)?;

    // Zoom on the last 75 % of the run with robust limits.
    let (t0, t1) = time_range(t);
    let tz = t0 + 0.25 * (t1 - t0);
    let tail: Vec<f64> = (0..3)
        .flat_map(|k| {
            t.iter()
                .zip(&st.pair_e[k])
                .filter(|(x, _)| **x >= tz)
                .map(|(_, y)| *y)
                .collect::<Vec<_>>()
        })
        .collect();
    let mut zoom = Panel::new("error (m)", mk());
    zoom.x_window = Some((tz, t1));
    let (lo, hi) = (quantile(&tail, 0.01), quantile(&tail, 0.99));
    if let (Some(lo), Some(hi)) = (lo, hi) {
        let (lo, hi) = pad_range(Some((lo.min(0.0), hi.max(0.0))), 0.1);
        zoom.y = YRange::Fixed(lo, hi);
    }
    zoom.caption =
        Some("last 75 % of the run (y limited to the 1st–99th percentile, 0 included)".into());
    draw_panel(&panels[1], ctx, &zoom)
}

/// Robust y limits (0.5–99.5 % quantiles, 0 included, padded) when the full range is more
/// than 4× wider, i.e. when a short transient would flatten the rest of the plot.
fn robust_limits(all: &[f64]) -> Option<(f64, f64)> {
    let (a, b) = finite_minmax(all)?;
    let (lo, hi) = (
        quantile(all, 0.005)?.min(0.0),
        quantile(all, 0.995)?.max(0.0),
    );
    (hi > lo && (b - a) > 4.0 * (hi - lo)).then(|| pad_range(Some((lo, hi)), 0.1))
}

fn max_abs<'a>(v: impl IntoIterator<Item = &'a Vec<f64>>) -> f64 {
    v.into_iter()
        .flatten()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

/// Plot 3: Control of satellite 1: commanded −u, wanted after mapping fw and applied fa. The
/// left column has all on one scale, the right one the force after mapping on its own.
pub fn control<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let area = header(
        root,
        &format!("{} — control of satellite 1: wanted vs applied", ctx.name),
        &ctx.subtitle(),
    )?;
    let st = ctx.steps;
    let t = &st.t_h;
    let neg_u: [Vec<f64>; 3] = std::array::from_fn(|k| st.u1[k].iter().map(|v| -v).collect());
    let (f, prefix) = si_scale(max_abs(neg_u.iter().chain(&st.fw1).chain(&st.fa1)));
    let (fr, prefix_r) = si_scale(max_abs(st.fw1.iter().chain(&st.fa1)));
    let scale = |v: &Vec<f64>, f: f64| -> Vec<f64> { v.iter().map(|x| x * f).collect() };
    // One legend for the figure: boxes inside the panels covered the data.
    let mut items: Vec<LegendItem> = vec![
        ("wanted −u".into(), C_BLUE, 2, false),
        ("wanted after mapping fw".into(), C_ORANGE, 2, true),
        ("applied fa".into(), C_RED, 2, false),
    ];
    for (_, label, color) in ctx.milestones() {
        items.push((label, color, 2, true));
    }
    let area = legend_strip(&area, &items)?;
    let panels = area.split_evenly((3, 2));
    let names = ["x (along-track)", "y (cross-track)", "z (radial)"];
    for k in 0..3 {
        let axis = &names[k][..1];
        let left = vec![
            Series::new("wanted −u", t, scale(&neg_u[k], f), C_BLUE),
            Series::new("wanted after mapping fw", t, scale(&st.fw1[k], f), C_ORANGE)
                .width(1)
                .dashed(),
            Series::new("applied fa", t, scale(&st.fa1[k], f), C_RED),
        ];
        let right = vec![
            Series::new(
                "wanted after mapping fw",
                t,
                scale(&st.fw1[k], fr),
                C_ORANGE,
            )
            .dashed(),
            Series::new("applied fa", t, scale(&st.fa1[k], fr), C_RED),
        ];
        for (col, series, pre, what) in [
            (0, left, prefix, "wanted and applied"),
            (1, right, prefix_r, "after mapping, own scale"),
        ] {
            let all: Vec<f64> = series.iter().flat_map(|s| s.ys.iter().copied()).collect();
            let mut p = Panel::new(format!("{axis} ({pre}m/s²)"), series);
            p.legend = false;
            p.caption = Some(format!("{}: {what}", names[k]));
            if let Some((lo, hi)) = robust_limits(&all) {
                p.y = YRange::Fixed(lo, hi);
                p.caption = Some(format!("{}: {what} (clipped to 0.5–99.5 %)", names[k]));
            }
            draw_panel(&panels[2 * k + col], ctx, &p)?;
        }
    }
    Ok(())
}

/// Plot 4: Altitude (mean, min–max band) and density at satellite 1.
pub fn altitude_density<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let area = header(
        root,
        &format!("{} — altitude and atmospheric density", ctx.name),
        &ctx.subtitle(),
    )?;
    let st = ctx.steps;
    let t = &st.t_h;
    let panels = area.split_evenly((2, 1));
    let mut alt = Panel::new(
        "altitude (km)",
        vec![Series::new(
            "mean altitude",
            t,
            st.alt_mean_km.clone(),
            C_BLUE,
        )],
    );
    alt.band = Some((
        st.alt_min_km.clone(),
        st.alt_max_km.clone(),
        C_BLUE,
        "min–max over the swarm".into(),
    ));
    alt.caption = Some("altitude of the swarm".into());
    draw_panel(&panels[0], ctx, &alt)?;
    let mut rho = Panel::new(
        "density (kg/m³)",
        vec![Series::new(
            "density at satellite 1",
            t,
            st.rho1.clone(),
            C_BROWN,
        )],
    );
    rho.y = YRange::Log;
    rho.legend_pos = SeriesLabelPosition::UpperLeft;
    rho.caption = Some("atmospheric density at satellite 1 (log scale)".into());
    draw_panel(&panels[1], ctx, &rho)
}

/// Plot 5: Fraction of pixels in place, and RMS/median errors. When some satellite is
/// not live (or has left the swarm), these are the live swarm's, with all satellites'
/// in grey beside them.
pub fn in_place<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let area = header(
        root,
        &format!("{} — pixels in place and image errors", ctx.name),
        &ctx.subtitle(),
    )?;
    let st = ctx.steps;
    let t = &st.t_h;
    let panels = area.split_evenly((2, 1));
    let pct = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x * 100.0).collect() };
    // The live columns, where the file has them.
    let has = |v: &[f64]| v.len() == t.len();
    let degraded = st.degraded() && has(&st.live_in_place_frac);
    let last = st.last();
    let at = |v: &[f64]| last.and_then(|i| Steps::at(v, i));
    let total = ctx.summary.satellites.or(at(&st.n));
    let mut top = if degraded {
        Panel::new(
            "in place (%)",
            vec![
                Series::new("live satellites", t, pct(&st.live_in_place_frac), C_GREEN),
                Series::new("all in the swarm", t, pct(&st.in_place_frac), C_GREY).width(1),
            ],
        )
    } else {
        Panel::new(
            "in place (%)",
            vec![Series::new(
                "pixels in place",
                t,
                pct(&st.in_place_frac),
                C_GREEN,
            )],
        )
    };
    top.y = YRange::Fixed(0.0, 102.0);
    top.hlines = vec![(90.0, "90 %".into(), C_RED)];
    top.legend_pos = SeriesLabelPosition::LowerRight;
    let live_end = if has(&st.live) { at(&st.live) } else { None };
    top.caption = Some(match (degraded, live_end, total, at(&st.n)) {
        (true, Some(l), Some(n), Some(sw)) => format!(
            "fraction of pixels in place: {l:.0} of {n:.0} satellites live at the end ({sw:.0} in the swarm)"
        ),
        (_, _, Some(n), _) => format!("fraction of pixels in place ({n:.0} of {n:.0} satellites live at the end)"),
        _ => "fraction of pixels in place".into(),
    });
    draw_panel(&panels[0], ctx, &top)?;
    let live_err = degraded && has(&st.live_rms_m) && has(&st.live_max_m);
    let (rms, median, max, plane) = if live_err {
        (
            &st.live_rms_m,
            &st.live_median_m,
            &st.live_max_m,
            &st.live_plane_rms_m,
        )
    } else {
        (&st.rms_m, &st.median_m, &st.max_m, &st.plane_rms_m)
    };
    let mut series = vec![
        Series::new("RMS", t, rms.clone(), C_BLUE),
        Series::new("median", t, median.clone(), C_ORANGE),
        Series::new("max", t, max.clone(), C_LIGHT).width(1),
        Series::new("RMS in the image plane", t, plane.clone(), C_PURPLE)
            .width(1)
            .dashed(),
    ];
    if live_err {
        series
            .push(Series::new("median, all in the swarm", t, st.median_m.clone(), C_GREY).width(1));
    }
    let mut err = Panel::new("error (m)", series);
    err.y = YRange::Log;
    err.caption = Some(if live_err {
        "position errors of the live satellites' pixels (log scale)".into()
    } else {
        "position errors of the pixels (log scale)".into()
    });
    draw_panel(&panels[1], ctx, &err)
}

/// The faults of the run as vertical lines, one legend entry per kind
/// (`kill (5, 17, 40)`), coloured by kind.
fn fault_lines(ctx: &Ctx) -> Vec<(f64, String, RGBColor)> {
    let kinds: [(&str, &str, RGBColor); 6] = [
        ("kill", "kill", C_RED),
        ("stop", "stop", C_ORANGE),
        ("cont", "cont", C_BROWN),
        ("restart", "restart", C_GREEN),
        ("delay", "delay", C_PURPLE),
        ("delay_end", "delay end", RGBColor(23, 190, 207)),
    ];
    let mut v = Vec::new();
    for (action, name, color) in kinds {
        let of: Vec<&(f64, String, usize)> = ctx
            .summary
            .faults
            .iter()
            .filter(|f| f.1 == action)
            .collect();
        let sats: Vec<String> = of.iter().map(|f| f.2.to_string()).collect();
        for (i, f) in of.iter().enumerate() {
            let label = if i == 0 {
                format!("{name} (sat {})", sats.join(", "))
            } else {
                String::new()
            };
            v.push((f.0, label, color));
        }
    }
    // Satellites that left the swarm (re-entered, or stopped on a non-finite state).
    for (reason, name) in [("reentry", "re-entry"), ("non_finite_state", "stopped")] {
        let of: Vec<&(f64, usize, String)> = ctx
            .summary
            .left_swarm
            .iter()
            .filter(|l| l.2 == reason)
            .collect();
        let sats: Vec<String> = of.iter().map(|l| l.1.to_string()).collect();
        for (i, l) in of.iter().enumerate() {
            let label = if i == 0 {
                format!("{name} (sat {})", sats.join(", "))
            } else {
                String::new()
            };
            v.push((l.0, label, BLACK));
        }
    }
    v
}

/// Whether a run has something to show in [`live_image`]: faults, satellites that left
/// the swarm, or steps where some agent did not answer.
pub fn has_live_view(ctx: &Ctx) -> bool {
    let st = ctx.steps;
    !ctx.summary.faults.is_empty()
        || !ctx.summary.left_swarm.is_empty()
        || st
            .live
            .iter()
            .zip(&st.n)
            .any(|(l, n)| l.is_finite() && l < n)
}

/// Plot 6 (runs with faults): the image of the live satellites (those whose agent
/// answered the step) against the image of all, with the faults marked.
pub fn live_image<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let area = header(
        root,
        &format!("{} — the image of the live satellites and of all", ctx.name),
        &ctx.subtitle(),
    )?;
    let st = ctx.steps;
    let t = &st.t_h;
    let lines = fault_lines(ctx);
    let panels = area.split_evenly((3, 1));
    let pct = |v: &[f64]| -> Vec<f64> { v.iter().map(|x| x * 100.0).collect() };
    let mut top = Panel::new(
        "in place (%)",
        vec![
            Series::new("all satellites", t, pct(&st.in_place_frac), C_GREY),
            Series::new("live satellites", t, pct(&st.live_in_place_frac), C_BLUE),
        ],
    );
    top.y = YRange::Fixed(0.0, 102.0);
    top.hlines = vec![(90.0, "90 %".into(), C_LIGHT)];
    top.vlines = lines.clone();
    top.legend_pos = SeriesLabelPosition::UpperLeft;
    top.caption = Some("fraction of pixels in place".into());
    draw_panel(&panels[0], ctx, &top)?;
    let mut err = Panel::new(
        "median error (m)",
        vec![
            Series::new("all satellites", t, st.median_m.clone(), C_GREY),
            Series::new("live satellites", t, st.live_median_m.clone(), C_BLUE),
        ],
    );
    err.y = YRange::Log;
    err.hlines = vec![(500.0, "500 m".into(), C_LIGHT)];
    err.vlines = lines
        .iter()
        .map(|(h, _, c)| (*h, String::new(), *c))
        .collect();
    err.caption = Some("median 3-D position error (log scale)".into());
    draw_panel(&panels[1], ctx, &err)?;
    let mut n = Panel::new(
        "satellites",
        vec![
            Series::new("in the swarm", t, st.n.clone(), C_GREY),
            Series::new("answering (live)", t, st.live.clone(), C_BLUE),
        ],
    );
    n.vlines = lines
        .iter()
        .map(|(h, _, c)| (*h, String::new(), *c))
        .collect();
    n.legend_pos = SeriesLabelPosition::LowerRight;
    n.caption = Some("satellites whose agent answered the step".into());
    draw_panel(&panels[2], ctx, &n)
}

// ---------------------------------------------------------------------------
// The image as seen from the ground

/// Ground view of pixel positions in km: (x, −y).
pub fn ground(x: f64, y: f64) -> (f64, f64) {
    (x / 1000.0, -y / 1000.0)
}

/// Median nearest-neighbour distance of the desired pixels (m).
pub fn spacing_estimate(px: &[Pixel]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = px
        .iter()
        .filter(|p| p.dx.is_finite() && p.dy.is_finite())
        .map(|p| (p.dx, p.dy))
        .collect();
    if pts.len() < 2 || pts.len() > 5000 {
        return None;
    }
    let nn: Vec<f64> = pts
        .iter()
        .enumerate()
        .map(|(i, a)| {
            pts.iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, b)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt())
                .filter(|d| *d > 0.0)
                .fold(f64::INFINITY, f64::min)
        })
        .filter(|d| d.is_finite())
        .collect();
    quantile(&nn, 0.5)
}

/// The view of an image plot: ranges in km with the same km per pixel on both axes.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub x: (f64, f64),
    pub y: (f64, f64),
    /// km per pixel.
    pub km_per_px: f64,
}

/// A view that shows the desired image (and the satellites near it) undistorted in a
/// plotting area of `pw × ph` pixels.
///
/// `reserve_top` pixels at the top are kept free of the image (for the legend).
pub fn image_view(
    px: &[Pixel],
    spacing_m: Option<f64>,
    pw: u32,
    ph: u32,
    reserve_top: u32,
) -> View {
    let des: Vec<(f64, f64)> = px.iter().map(|p| ground(p.dx, p.dy)).collect();
    let act: Vec<(f64, f64)> = px.iter().map(|p| ground(p.x, p.y)).collect();
    let bb = |v: &[(f64, f64)]| {
        let xs: Vec<f64> = v.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = v.iter().map(|p| p.1).collect();
        finite_minmax(&xs).zip(finite_minmax(&ys))
    };
    let sp_km = spacing_m.unwrap_or(1000.0) / 1000.0;
    let (mut xr, mut yr) = bb(&des)
        .or_else(|| bb(&act))
        .unwrap_or(((-1.0, 1.0), (-1.0, 1.0)));
    // Take in the satellites that are not far off (within the image's size again).
    let ext = (xr.1 - xr.0).max(yr.1 - yr.0).max(4.0 * sp_km);
    for &(x, y) in &act {
        if x.is_finite()
            && y.is_finite()
            && x > xr.0 - ext
            && x < xr.1 + ext
            && y > yr.0 - ext
            && y < yr.1 + ext
        {
            xr = (xr.0.min(x), xr.1.max(x));
            yr = (yr.0.min(y), yr.1.max(y));
        }
    }
    let pad = 1.2 * sp_km;
    let (cx, cy) = (0.5 * (xr.0 + xr.1), 0.5 * (yr.0 + yr.1));
    let hx = 0.5 * (xr.1 - xr.0) + pad;
    let hy = 0.5 * (yr.1 - yr.0) + pad;
    let (wpx, hpx) = ((pw.max(2) - 1) as f64, (ph.max(2) - 1) as f64);
    let avail = (hpx - reserve_top as f64).max(0.5 * hpx);
    let s = (2.0 * hx / wpx).max(2.0 * hy / avail).max(1e-9);
    // The image centred in the part below the reserved band.
    let y0 = cy - 0.5 * s * avail;
    View {
        x: (cx - 0.5 * s * wpx, cx + 0.5 * s * wpx),
        y: (y0, y0 + s * hpx),
        km_per_px: s,
    }
}

pub const IMG_MARGIN: u32 = 15;
pub const IMG_XLAB: u32 = 55;
pub const IMG_YLAB: u32 = 80;

/// A chart of the ground view, km on both axes.
pub type ImageChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The desired pixels drawn faintly (under satellites or edges).
pub fn faint_desired_style() -> ShapeStyle {
    ShapeStyle::from(RGBColor(240, 150, 150)).stroke_width(2)
}

/// The axes of a ground-view chart: along-track x and −cross-track in km, light grid;
/// `fonts` = (tick labels, axis names); `ticks` labels the ticks to the view's span
/// ([`fmt_tick`]) instead of plotters' default.
pub fn image_mesh<'a, DB: DrawingBackend + 'a>(
    chart: &mut ImageChart<'a, DB>,
    v: &View,
    fonts: (u32, u32),
    ticks: bool,
) -> R {
    let xspan = v.x.1 - v.x.0;
    let yspan = v.y.1 - v.y.0;
    let fx = |x: &f64| fmt_tick(*x, xspan);
    let fy = |y: &f64| fmt_tick(*y, yspan);
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("along-track x (km) →")
        .y_desc("−cross-track (km)")
        .label_style((FONT, fonts.0))
        .axis_desc_style((FONT, fonts.1));
    if ticks {
        mesh.x_label_formatter(&fx).y_label_formatter(&fy);
    }
    mesh.light_line_style(RGBColor(240, 240, 240))
        .max_light_lines(4)
        .draw()
        .map_err(er)
}

/// Satellites off the view (ground km): a grey marker on the view's border in the
/// direction of each, with a legend entry.
pub fn off_view_markers<'a, DB: DrawingBackend + 'a>(
    chart: &mut ImageChart<'a, DB>,
    v: &View,
    out: &[Xy],
) -> R {
    if out.is_empty() {
        return Ok(());
    }
    let st = ShapeStyle::from(C_GREY).filled();
    let (cx, cy) = (0.5 * (v.x.0 + v.x.1), 0.5 * (v.y.0 + v.y.1));
    let (hx, hy) = (0.5 * (v.x.1 - v.x.0) * 0.98, 0.5 * (v.y.1 - v.y.0) * 0.98);
    let edge: Vec<(f64, f64)> = out
        .iter()
        .map(|p| {
            let (dx, dy) = (p.0 - cx, p.1 - cy);
            let k = (dx.abs() / hx).max(dy.abs() / hy).max(1e-12);
            (cx + dx / k, cy + dy / k)
        })
        .collect();
    chart
        .draw_series(edge.iter().map(|p| TriangleMarker::new(*p, 5, st)))
        .map_err(er)?
        .label(format!(
            "{} off the view (on the border, towards them)",
            out.len()
        ))
        .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 5, st));
    Ok(())
}

/// The legend of a ground-view chart, upper right, over a pale background.
pub fn image_legend<'a, DB: DrawingBackend + 'a>(chart: &mut ImageChart<'a, DB>, font: u32) -> R {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, font))
        .background_style(WHITE.mix(0.85))
        .border_style(C_LIGHT)
        .draw()
        .map_err(er)
}

/// Draws pixels (desired faint/red circles, actual black dots) in a view; used by the final
/// image and by the animation frames. Returns how many satellites are outside the view.
pub fn draw_image_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    px: &[Pixel],
    spacing_m: Option<f64>,
    view_from: Option<&[Pixel]>,
    faint_desired: bool,
    legend: bool,
    font_scale: f64,
) -> R<usize> {
    let (w, h) = area.dim_in_pixel();
    let m = IMG_MARGIN;
    let pw = w.saturating_sub(2 * m + IMG_YLAB).max(10);
    let ph = h.saturating_sub(2 * m + IMG_XLAB).max(10);
    let sp = spacing_m.or_else(|| spacing_estimate(view_from.unwrap_or(px)));
    let reserve = if legend {
        (90.0 * font_scale) as u32
    } else {
        0
    };
    let v = image_view(view_from.unwrap_or(px), sp, pw, ph, reserve);
    let mut chart = ChartBuilder::on(area)
        .margin(m)
        .x_label_area_size(IMG_XLAB)
        .y_label_area_size(IMG_YLAB)
        .build_cartesian_2d(v.x.0..v.x.1, v.y.0..v.y.1)
        .map_err(er)?;
    let fs = |s: f64| (s * font_scale).round() as u32;
    image_mesh(&mut chart, &v, (fs(16.0), fs(18.0)), true)?;

    let sp_px = sp.map(|s| s / 1000.0 / v.km_per_px).unwrap_or(20.0);
    let r_des = (0.33 * sp_px).clamp(3.0, 14.0).round() as i32;
    let r_act = (0.14 * sp_px).clamp(2.0, 5.0).round() as i32;
    let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let des_of = |live: bool| -> Vec<(f64, f64)> {
        px.iter()
            .filter(|p| p.live == live)
            .map(|p| ground(p.dx, p.dy))
            .filter(finite)
            .collect()
    };
    let (des, des_dead) = (des_of(true), des_of(false));
    let inside = |p: &(f64, f64)| p.0 >= v.x.0 && p.0 <= v.x.1 && p.1 >= v.y.0 && p.1 <= v.y.1;
    let act_of = |live: bool| -> Vec<(f64, f64)> {
        px.iter()
            .filter(|p| p.live == live)
            .map(|p| ground(p.x, p.y))
            .filter(finite)
            .collect()
    };
    let (act, dead) = (act_of(true), act_of(false));
    let (act_in, mut act_out): (Vec<Xy>, Vec<Xy>) = act.iter().partition(|p| inside(p));
    let (dead_in, dead_out): (Vec<Xy>, Vec<Xy>) = dead.iter().partition(|p| inside(p));
    act_out.extend(dead_out);

    let des_style = if faint_desired {
        faint_desired_style()
    } else {
        ShapeStyle::from(C_RED).stroke_width(2)
    };
    let what = if dead.is_empty() { "" } else { "live " };
    chart
        .draw_series(des.iter().map(|p| Circle::new(*p, r_des, des_style)))
        .map_err(er)?
        .label(if dead.is_empty() {
            format!("desired pixels ({})", des.len())
        } else {
            format!("desired pixels of the live satellites ({})", des.len())
        })
        .legend(move |(x, y)| Circle::new((x + 10, y), 6, des_style));
    if !des_dead.is_empty() {
        let st = ShapeStyle::from(C_LIGHT).stroke_width(2);
        chart
            .draw_series(des_dead.iter().map(|p| Circle::new(*p, r_des, st)))
            .map_err(er)?
            .label(format!(
                "pixels of the satellites not live ({})",
                des_dead.len()
            ))
            .legend(move |(x, y)| Circle::new((x + 10, y), 6, st));
    }
    let act_style = ShapeStyle::from(BLACK).filled();
    chart
        .draw_series(act_in.iter().map(|p| Circle::new(*p, r_act, act_style)))
        .map_err(er)?
        .label(format!("{what}satellites ({})", act.len()))
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, act_style));
    if !dead.is_empty() {
        let st = ShapeStyle::from(C_GREY).stroke_width(2);
        let r = r_act + 2;
        chart
            .draw_series(dead_in.iter().map(|p| Cross::new(*p, r, st)))
            .map_err(er)?
            .label(format!(
                "satellites not live: agent dead, frozen or late ({})",
                dead.len()
            ))
            .legend(move |(x, y)| Cross::new((x + 10, y), 4, st));
    }
    off_view_markers(&mut chart, &v, &act_out)?;
    if legend {
        image_legend(&mut chart, fs(15.0))?;
    } else if !act_out.is_empty() {
        let pos = (v.x.0 + 8.0 * v.km_per_px, v.y.0 + 8.0 * v.km_per_px);
        chart
            .draw_series(std::iter::once(Text::new(
                format!("▲ {} off the view", act_out.len()),
                pos,
                (FONT, fs(16.0))
                    .into_font()
                    .color(&C_GREY)
                    .pos(Pos::new(HPos::Left, VPos::Bottom)),
            )))
            .map_err(er)?;
    }
    Ok(act_out.len())
}

/// The rotation of an image as seen from the ground, from its reference phase ψ: the
/// projected circular orbits turn the image rigidly by ψ about the radial axis, which
/// the ground view (x, −y) shows as a clockwise turn. "turned 33° clockwise".
pub fn turn_note(psi: f64) -> String {
    let deg = psi.to_degrees().rem_euclid(360.0);
    let a = if deg > 180.0 { deg - 360.0 } else { deg };
    if a.abs() < 0.5 {
        "upright".to_string()
    } else if a > 0.0 {
        format!("turned {a:.0}° clockwise")
    } else {
        format!("turned {:.0}° anticlockwise", -a)
    }
}

/// The phase of an image's rows (the first finite one).
pub fn image_phase(px: &[Pixel]) -> Option<f64> {
    px.iter().map(|p| p.psi).find(|x| x.is_finite())
}

/// Plot 1: The final image, upright (in the frame of reference phase 0, where the text
/// reads as designed), or with `ctx.as_seen` as seen from the ground at that instant.
/// When some satellite is not live it shows the live swarm's image (centred on it) with
/// the others marked, and states both figures.
pub fn image_final<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, ctx: &Ctx) -> R {
    let mut sub = Vec::new();
    let st = ctx.steps;
    let raw = ctx.image.unwrap_or(&[]);
    let psi = image_phase(raw);
    let px: Vec<Pixel> = if ctx.as_seen {
        raw.to_vec()
    } else {
        raw.iter().map(|p| p.upright()).collect()
    };
    let dead = px.iter().filter(|p| !p.live).count();
    if let Some(i) = st.last() {
        sub.push(format!("t = {:.2} h", st.t_h[i]));
        let live = Steps::at(&st.live, i);
        let n = ctx.summary.satellites.or(Steps::at(&st.n, i));
        match (live, n) {
            (Some(l), Some(n)) if ctx.steps.degraded() || l < n => {
                let lip = Steps::at(&st.live_in_place_frac, i);
                let lrms = Steps::at(&st.live_rms_m, i);
                let mut live_part = format!("{l:.0} of {n:.0} live");
                if let Some(f) = lip {
                    live_part += &format!(": {:.0} % in place", f * 100.0);
                }
                if let Some(r) = lrms {
                    live_part += &format!(", RMS {} m", fmt_num(r));
                }
                sub.push(live_part);
                if let (Some(ns), true) = (Steps::at(&st.n, i), dead > 0) {
                    sub.push(format!(
                        "all {ns:.0} in the swarm: {:.0} % in place, RMS {} m",
                        st.in_place_frac[i] * 100.0,
                        fmt_num(st.rms_m[i])
                    ));
                }
            }
            _ => {
                if st.in_place_frac[i].is_finite() {
                    sub.push(format!("{:.0} % in place", st.in_place_frac[i] * 100.0));
                }
                if st.rms_m[i].is_finite() {
                    sub.push(format!("RMS error {} m", fmt_num(st.rms_m[i])));
                }
            }
        }
    }
    let zs: Vec<f64> = px.iter().filter(|p| p.live).map(|p| p.z - p.dz).collect();
    if let (Some(lo), Some(hi)) = (quantile(&zs, 0.0), quantile(&zs, 1.0)) {
        sub.push(format!(
            "radial error (not visible from the ground) {}…{} m",
            fmt_num(lo),
            fmt_num(hi)
        ));
    }
    if let Some(sp) = ctx.summary.spacing_m {
        sub.push(format!("spacing {} m", fmt_num(sp)));
    }
    let title = match (ctx.as_seen, psi) {
        (false, Some(psi)) => format!(
            "{} — final image, upright (as seen from the ground it is {})",
            ctx.name,
            turn_note(psi)
        ),
        (true, Some(psi)) => format!(
            "{} — final image as seen from the ground ({} from upright)",
            ctx.name,
            turn_note(psi)
        ),
        (_, None) => format!("{} — final image as seen from the ground", ctx.name),
    };
    let area = header(root, &title, &sub.join("  ·  "))?;
    if px.is_empty() {
        area.draw_text(
            "no satellites in image_final.csv",
            &(FONT, 28).into_font().color(&C_GREY),
            (40, 80),
        )
        .map_err(er)?;
        return Ok(());
    }
    draw_image_chart(&area, &px, ctx.summary.spacing_m, None, false, true, 1.0)?;
    Ok(())
}

// ---- Sailing controller plots: drawn by `launcher/examples/sailing_plots.rs`
// (tools/sailing_plots.sh), not by `skywriter report`.

/// One setting of the issue-#8 trade-off plot: its group (colour), altitude lost, km,
/// and time to image, h (None: no image within the run).
pub struct TradePoint {
    pub group: String,
    pub alt_lost_km: f64,
    pub image_h: Option<f64>,
}

const TRADE_COLORS: [RGBColor; 6] = [C_BLUE, C_ORANGE, C_GREEN, C_RED, C_PURPLE, C_BROWN];

/// Time to image against altitude spent, one marker per setting (hollow at
/// the top edge: no image within `horizon_h`), with vertical lines at the altitude
/// budget's floors (`floors`: km and label).
pub fn sailing_tradeoff<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    points: &[TradePoint],
    floors: &[(f64, String)],
    horizon_h: f64,
) -> R {
    root.fill(&WHITE).map_err(er)?;
    let xmax = points
        .iter()
        .map(|p| p.alt_lost_km)
        .chain(floors.iter().map(|f| f.0))
        .fold(0.0, f64::max)
        * 1.1;
    let ytop = horizon_h * 1.08;
    let mut ch = ChartBuilder::on(root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..xmax, 0.0..ytop)
        .map_err(er)?;
    ch.configure_mesh()
        .x_desc("altitude lost (km)")
        .y_desc("time to image, image_formed_h (h)")
        .light_line_style(WHITE)
        .draw()
        .map_err(er)?;
    for (i, (x, label)) in floors.iter().enumerate() {
        let col = [BLACK, C_GREY, RGBColor(230, 140, 140)][i.min(2)];
        ch.draw_series(LineSeries::new(
            vec![(*x, 0.0), (*x, ytop)],
            ShapeStyle::from(&col).stroke_width(2),
        ))
        .map_err(er)?
        .label(label.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    ch.draw_series(LineSeries::new(
        vec![(0.0, horizon_h), (xmax, horizon_h)],
        C_GREY.mix(0.5),
    ))
    .map_err(er)?;
    let mut groups: Vec<&str> = Vec::new();
    for p in points {
        if !groups.contains(&p.group.as_str()) {
            groups.push(&p.group);
        }
    }
    for (gi, g) in groups.iter().enumerate() {
        let col = TRADE_COLORS[gi % TRADE_COLORS.len()];
        let formed: Vec<Xy> = points
            .iter()
            .filter(|p| p.group == *g)
            .filter_map(|p| p.image_h.map(|h| (p.alt_lost_km, h)))
            .collect();
        let missed: Vec<Xy> = points
            .iter()
            .filter(|p| p.group == *g && p.image_h.is_none())
            .map(|p| (p.alt_lost_km, horizon_h * 1.04))
            .collect();
        ch.draw_series(formed.iter().map(|&c| Circle::new(c, 5, col.filled())))
            .map_err(er)?
            .label(g.to_string())
            .legend(move |(x, y)| Circle::new((x + 9, y), 5, col.filled()));
        ch.draw_series(
            missed
                .iter()
                .map(|&c| Circle::new(c, 5, col.stroke_width(2))),
        )
        .map_err(er)?;
    }
    ch.draw_series(std::iter::once(Text::new(
        "hollow: no image within the run",
        (xmax * 0.02, horizon_h * 1.0),
        (FONT, 13).into_font().color(&C_GREY),
    )))
    .map_err(er)?;
    ch.configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(C_LIGHT)
        .label_font((FONT, 13))
        .draw()
        .map_err(er)
}

/// One satellite of the issue-#8 lift-phasing plot: times, h; commanded lateral
/// (cross-track) acceleration, m/s²; out-of-plane error velocity ė_y, m/s.
pub struct PhasingSeries {
    pub label: String,
    pub t_h: Vec<f64>,
    pub ay: Vec<f64>,
    pub ey_dot: Vec<f64>,
}

/// For a few satellites, the commanded cross-track acceleration and −ė_y,
/// each normalized by its largest magnitude, over time: in phase when the lift works.
pub fn sailing_lift_phasing<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    series: &[PhasingSeries],
) -> R {
    root.fill(&WHITE).map_err(er)?;
    let (top, rest) = root.split_vertically(32);
    top.draw(&Text::new(
        title.to_string(),
        (10, 6),
        (FONT, 19).into_font(),
    ))
    .map_err(er)?;
    let panels = rest.split_evenly((series.len().max(1), 1));
    for (s, area) in series.iter().zip(panels.iter()) {
        let amax = s.ay.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-30);
        let vmax = s
            .ey_dot
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(1e-30);
        let (t0, t1) = time_range(&s.t_h);
        let mut ch = ChartBuilder::on(area)
            .caption(
                format!(
                    "{}: a_y / {:.2e} m/s² and −ė_y / {:.2} m/s",
                    s.label, amax, vmax
                ),
                (FONT, 14),
            )
            .margin(6)
            .x_label_area_size(28)
            .y_label_area_size(40)
            .build_cartesian_2d(t0..t1, -1.1..1.1)
            .map_err(er)?;
        ch.configure_mesh()
            .x_desc("t (h)")
            .light_line_style(WHITE)
            .draw()
            .map_err(er)?;
        let v: Vec<Xy> = s
            .t_h
            .iter()
            .zip(&s.ey_dot)
            .map(|(t, v)| (*t, -v / vmax))
            .collect();
        let a: Vec<Xy> = s
            .t_h
            .iter()
            .zip(&s.ay)
            .map(|(t, v)| (*t, v / amax))
            .collect();
        ch.draw_series(LineSeries::new(v, C_GREY.stroke_width(2)))
            .map_err(er)?
            .label("−ė_y (normalized)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], C_GREY.stroke_width(2)));
        ch.draw_series(LineSeries::new(a, C_RED.stroke_width(1)))
            .map_err(er)?
            .label("commanded a_y (normalized)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], C_RED));
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(C_LIGHT)
            .label_font((FONT, 12))
            .draw()
            .map_err(er)?;
    }
    Ok(())
}

/// One run of the issue-#8 altitude plot: label, times, h, mean altitude, km, and the
/// end of its build phase, h.
pub struct AltitudeRun {
    pub label: String,
    pub t_h: Vec<f64>,
    pub alt_km: Vec<f64>,
    pub build_end_h: Option<f64>,
}

/// The swarm's mean altitude over time for a few runs, the end of each
/// build phase marked.
pub fn sailing_altitude<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    runs: &[AltitudeRun],
) -> R {
    root.fill(&WHITE).map_err(er)?;
    let all_t: Vec<f64> = runs.iter().flat_map(|r| r.t_h.iter().copied()).collect();
    let (t0, t1) = time_range(&all_t);
    let (a0, a1) = pad_range(
        finite_minmax(runs.iter().flat_map(|r| r.alt_km.iter())),
        0.05,
    );
    let mut ch = ChartBuilder::on(root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(t0..t1, a0..a1)
        .map_err(er)?;
    ch.configure_mesh()
        .x_desc("t (h)")
        .y_desc("mean altitude of the swarm (km)")
        .light_line_style(WHITE)
        .draw()
        .map_err(er)?;
    for (i, r) in runs.iter().enumerate() {
        let col = TRADE_COLORS[i % TRADE_COLORS.len()];
        let pts = decimate(
            r.t_h
                .iter()
                .copied()
                .zip(r.alt_km.iter().copied())
                .collect(),
            (t1 - t0) / 600.0,
        );
        ch.draw_series(LineSeries::new(pts, col.stroke_width(2)))
            .map_err(er)?
            .label(r.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
        if let Some(tb) = r.build_end_h {
            ch.draw_series(LineSeries::new(
                vec![(tb, a0), (tb, a1)],
                ShapeStyle::from(&col.mix(0.6)).stroke_width(1),
            ))
            .map_err(er)?;
        }
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(C_LIGHT)
        .label_font((FONT, 13))
        .draw()
        .map_err(er)
}
