//! `sweep.png`: what `skywriter sweep` came to, one point per swept value.
//!
//! Three panels over the swept value: (1) `converged_h` and `image_formed_h` (a hollow
//! marker labelled "never" on the end-of-run line when it did not happen); (2) the
//! final median error of all satellites and of the live ones (log scale) with the final
//! fraction of pixels in place on a second axis; (3) the altitude lost, with re-entries
//! marked. Numeric values go on a numeric axis (logarithmic when they span two decades
//! or more), anything else as evenly spaced categories labelled by the value.

use super::plots::{
    er, finite_minmax, fmt_num, header, log_ticks, pad_range, C_BLUE, C_BROWN, C_GREEN, C_GREY,
    C_ORANGE, C_PURPLE, C_RED, FONT, R,
};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde_json::Value;
use std::path::Path;

/// One row of a sweep table: the swept value and the run's summary.json.
#[derive(Clone, Debug)]
pub struct Row {
    pub value: String,
    pub summary: Value,
}

/// Size of `sweep.png`.
pub const SIZE: (u32, u32) = (1200, 1000);
/// Width of the legend column right of each panel.
const LEGEND_W: u32 = 250;
/// Width of panel 2's second y axis (in place, %).
const RIGHT_AXIS: u32 = 60;

/// How the swept values are laid out on x.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum XKind {
    /// Numbers on a linear axis.
    Linear,
    /// Positive numbers spanning two decades or more: x is log10 of the value.
    Log,
    /// Not all numbers: value i at x = i, labelled by the value.
    Categorical,
}

/// The x axis of a sweep plot.
#[derive(Debug, Clone, PartialEq)]
pub struct XAxis {
    pub kind: XKind,
    /// Plot coordinate of each value, in the order of the values.
    pub pos: Vec<f64>,
    /// Shown range of x.
    pub range: (f64, f64),
    /// Labelled ticks (coordinate, label): at the swept values, increasing, thinned so
    /// that labels do not run into each other.
    pub ticks: Vec<(f64, String)>,
}

impl XAxis {
    /// The tick label at `x` (the value's own text), or a number for other positions.
    fn label(&self, x: f64) -> String {
        let tol = 1e-9 * (self.range.1 - self.range.0).abs().max(1e-300);
        match self.ticks.iter().find(|t| (t.0 - x).abs() <= tol) {
            Some(t) => t.1.clone(),
            None if self.kind == XKind::Log => fmt_num(10f64.powf(x)),
            None if self.kind == XKind::Categorical => String::new(),
            None => fmt_num(x),
        }
    }

    /// The value order along x (for joining the points of a numeric axis by lines).
    fn order(&self) -> Vec<usize> {
        let mut o: Vec<usize> = (0..self.pos.len()).collect();
        o.sort_by(|&a, &b| self.pos[a].total_cmp(&self.pos[b]));
        o
    }
}

/// Lays the swept values out on x: numeric when every value parses as a finite number.
pub fn x_axis(values: &[String]) -> XAxis {
    let nums: Option<Vec<f64>> = values
        .iter()
        .map(|v| v.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect();
    match nums {
        Some(x) if !x.is_empty() => {
            let (lo, hi) = finite_minmax(&x).unwrap_or((0.0, 1.0));
            let log = lo > 0.0 && hi / lo >= 100.0;
            let pos: Vec<f64> = if log {
                x.iter().map(|v| v.log10()).collect()
            } else {
                x
            };
            let range = pad_range(finite_minmax(&pos), 0.06);
            let gap = (range.1 - range.0) / 15.0;
            let mut ax = XAxis {
                kind: if log { XKind::Log } else { XKind::Linear },
                pos,
                range,
                ticks: Vec::new(),
            };
            for i in ax.order() {
                let p = ax.pos[i];
                if ax.ticks.last().is_none_or(|t| p - t.0 >= gap) {
                    ax.ticks.push((p, values[i].trim().to_string()));
                }
            }
            ax
        }
        _ => XAxis {
            kind: XKind::Categorical,
            pos: (0..values.len()).map(|i| i as f64).collect(),
            range: (-0.5, values.len().max(1) as f64 - 0.5),
            ticks: values
                .iter()
                .enumerate()
                .map(|(i, v)| (i as f64, v.trim().to_string()))
                .collect(),
        },
    }
}

/// What the plot shows of one run (NaN / `None`: not in its summary).
#[derive(Debug, Clone)]
struct Point {
    converged_h: Option<f64>,
    formed_h: Option<f64>,
    median_m: f64,
    live_median_m: f64,
    in_place_pct: f64,
    live_in_place_pct: f64,
    alt_lost_km: f64,
    reentry_h: Option<f64>,
}

fn num(s: &Value, pointer: &str) -> Option<f64> {
    s.pointer(pointer)
        .and_then(Value::as_f64)
        .filter(|v| v.is_finite())
}

impl Point {
    fn of(s: &Value) -> Point {
        let nan = |p: &str| num(s, p).unwrap_or(f64::NAN);
        Point {
            converged_h: num(s, "/converged_h"),
            formed_h: num(s, "/image_formed_h"),
            median_m: nan("/final_median_m"),
            live_median_m: nan("/final_live/median_m"),
            in_place_pct: nan("/final_in_place_frac") * 100.0,
            live_in_place_pct: nan("/final_live/in_place_frac") * 100.0,
            alt_lost_km: nan("/altitude_start_km") - nan("/altitude_end_km"),
            reentry_h: num(s, "/reentry_h"),
        }
    }
}

/// A legend entry's mark.
#[derive(Clone, Copy)]
enum Mark {
    Dot,
    Triangle,
    Square,
    Cross,
    Hollow,
    Dashed,
}

type Legend = Vec<(Mark, RGBColor, bool, String)>;

/// Draws the legend entries (mark, colour, with a line, text) down `area`.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, entries: &Legend) -> R {
    let font = (FONT, 15).into_font().color(&BLACK);
    let y0 = 30;
    for (i, (mark, c, line, text)) in entries.iter().enumerate() {
        let y = y0 + 24 * i as i32;
        let (x, c) = (18, *c);
        if *line {
            area.draw(&PathElement::new(
                vec![(x - 12, y), (x + 12, y)],
                c.stroke_width(2),
            ))
            .map_err(er)?;
        }
        match mark {
            Mark::Dot => area.draw(&Circle::new((x, y), 5, c.filled())),
            Mark::Triangle => area.draw(&TriangleMarker::new((x, y), 7, c.filled())),
            Mark::Square => area.draw(&Rectangle::new(
                [(x - 4, y - 4), (x + 4, y + 4)],
                c.filled(),
            )),
            Mark::Cross => area.draw(&Cross::new((x, y), 6, c.stroke_width(3))),
            Mark::Hollow => area.draw(&Circle::new((x, y), 6, c.stroke_width(2))),
            Mark::Dashed => {
                for k in 0..3 {
                    area.draw(&PathElement::new(
                        vec![(x - 12 + 9 * k, y), (x - 7 + 9 * k, y)],
                        c.stroke_width(2),
                    ))
                    .map_err(er)?;
                }
                Ok(())
            }
        }
        .map_err(er)?;
        area.draw(&Text::new(
            text.clone(),
            (x + 22, y),
            font.pos(Pos::new(HPos::Left, VPos::Center)),
        ))
        .map_err(er)?;
    }
    Ok(())
}

/// A linear x coordinate whose grid lines and labels are exactly at `keys` (plotters'
/// `WithKeyPoints` over f64 has no formatter for `configure_mesh`).
#[derive(Clone)]
struct KeyedX {
    inner: RangedCoordf64,
    keys: Vec<f64>,
}

impl Ranged for KeyedX {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(v, limit)
    }
    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.keys.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// Runs of consecutive finite points, in x order (numeric axes only: categories are
/// not joined).
fn lines(ax: &XAxis, ys: &[f64]) -> Vec<Vec<(f64, f64)>> {
    if ax.kind == XKind::Categorical {
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for i in ax.order() {
        if ys[i].is_finite() {
            cur.push((ax.pos[i], ys[i]));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// A panel's chart builder.
fn builder<'a, 'b, DB: DrawingBackend>(a: &'a DrawingArea<DB, Shift>) -> ChartBuilder<'a, 'b, DB> {
    let mut cb = ChartBuilder::on(a);
    cb.margin(8)
        // Room for panel 2's second axis on every panel, so that x lines up.
        .margin_right(12 + RIGHT_AXIS)
        .x_label_area_size(42)
        .y_label_area_size(75);
    cb
}

/// Draws the sweep plot: `title` on top, the values' runs in `rows`.
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    key: &str,
    rows: &[Row],
) -> R {
    let values: Vec<String> = rows.iter().map(|r| r.value.clone()).collect();
    let ax = x_axis(&values);
    let pts: Vec<Point> = rows.iter().map(|r| Point::of(&r.summary)).collect();
    let sim_h = rows
        .iter()
        .filter_map(|r| num(&r.summary, "/sim_hours"))
        .fold(f64::NAN, f64::max);
    let layout = match ax.kind {
        XKind::Linear => "",
        XKind::Log => " (log scale)",
        XKind::Categorical => "",
    };
    let mut sub = format!("{} runs", rows.len());
    if sim_h.is_finite() {
        sub += &format!(" of {} h", fmt_num(sim_h));
    }
    sub += &format!("  ·  x: {key}{layout}");
    let area = header(root, title, &sub)?;
    let x_desc = format!("{key}{layout}");
    let panels = area.split_evenly((3, 1));
    let (w, _) = area.dim_in_pixel();
    let split = |p: &DrawingArea<DB, Shift>| p.split_horizontally(w.saturating_sub(LEGEND_W));
    let (a1, l1) = split(&panels[0]);
    let (a2, l2) = split(&panels[1]);
    let (a3, l3) = split(&panels[2]);
    let xr = || KeyedX {
        inner: (ax.range.0..ax.range.1).into(),
        keys: ax.ticks.iter().map(|t| t.0).collect(),
    };
    let xfmt = |v: &f64| ax.label(*v);
    let light = RGBColor(235, 235, 235);

    // (1) Milestones.
    {
        let hours: Vec<f64> = pts
            .iter()
            .flat_map(|p| [p.converged_h, p.formed_h])
            .flatten()
            .collect();
        let data_max = finite_minmax(&hours).map_or(0.0, |m| m.1);
        let never_y = if sim_h.is_finite() && sim_h > 0.0 {
            sim_h.max(data_max)
        } else if data_max > 0.0 {
            data_max
        } else {
            1.0
        };
        let top = never_y * 1.16;
        let mut ch = builder(&a1)
            .build_cartesian_2d(xr(), 0.0..top)
            .map_err(er)?;
        ch.configure_mesh()
            .x_desc(x_desc.as_str())
            .y_desc("time (h)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&xfmt)
            .y_label_formatter(&|v| fmt_num(*v))
            .bold_line_style(light)
            .light_line_style(WHITE)
            .draw()
            .map_err(er)?;
        ch.draw_series(DashedLineSeries::new(
            vec![(ax.range.0, never_y), (ax.range.1, never_y)],
            6,
            5,
            C_GREY.stroke_width(1),
        ))
        .map_err(er)?;
        let mut legend: Legend = Vec::new();
        for (k, (name, col)) in [("converged_h", C_BLUE), ("image_formed_h", C_ORANGE)]
            .into_iter()
            .enumerate()
        {
            let get = |p: &Point| if k == 0 { p.converged_h } else { p.formed_h };
            let dx = if k == 0 { -6 } else { 6 };
            let ys: Vec<f64> = pts.iter().map(|p| get(p).unwrap_or(f64::NAN)).collect();
            for l in lines(&ax, &ys) {
                ch.draw_series(LineSeries::new(l, col.stroke_width(2)))
                    .map_err(er)?;
            }
            let mut shown = Vec::new();
            let mut never = Vec::new();
            for (i, p) in pts.iter().enumerate() {
                match get(p) {
                    Some(h) => shown.push((ax.pos[i], h)),
                    None => never.push((ax.pos[i], never_y)),
                }
            }
            if k == 0 {
                ch.draw_series(
                    shown
                        .iter()
                        .map(|&c| EmptyElement::at(c) + Circle::new((dx, 0), 5, col.filled())),
                )
                .map_err(er)?;
            } else {
                ch.draw_series(
                    shown.iter().map(|&c| {
                        EmptyElement::at(c) + TriangleMarker::new((dx, 0), 7, col.filled())
                    }),
                )
                .map_err(er)?;
            }
            ch.draw_series(
                never
                    .iter()
                    .map(|&c| EmptyElement::at(c) + Circle::new((dx, 0), 6, col.stroke_width(2))),
            )
            .map_err(er)?;
            let mark = if k == 0 { Mark::Dot } else { Mark::Triangle };
            legend.push((mark, col, ax.kind != XKind::Categorical, name.to_string()));
        }
        let never_font = (FONT, 13)
            .into_font()
            .color(&C_GREY)
            .pos(Pos::new(HPos::Center, VPos::Bottom));
        ch.draw_series(
            pts.iter()
                .enumerate()
                .filter(|(_, p)| p.converged_h.is_none() || p.formed_h.is_none())
                .map(|(i, _)| {
                    EmptyElement::at((ax.pos[i], never_y))
                        + Text::new("never", (0, -9), never_font.clone())
                }),
        )
        .map_err(er)?;
        legend.push((Mark::Hollow, C_GREY, false, "never (by the end)".into()));
        legend.push((Mark::Dashed, C_GREY, false, "end of the run".into()));
        draw_legend(&l1, &legend)?;
    }

    // (2) Final errors (log) and fraction in place (second axis).
    {
        let med: Vec<f64> = pts.iter().map(|p| p.median_m).collect();
        let live: Vec<f64> = pts.iter().map(|p| p.live_median_m).collect();
        let inp: Vec<f64> = pts.iter().map(|p| p.in_place_pct).collect();
        let live_inp: Vec<f64> = pts.iter().map(|p| p.live_in_place_pct).collect();
        let pos: Vec<f64> = med
            .iter()
            .chain(&live)
            .copied()
            .filter(|v| v.is_finite() && *v > 0.0)
            .collect();
        let (lo, hi) = match finite_minmax(&pos) {
            Some((lo, hi)) if hi / lo < 3.0 => (lo / 2.0, hi * 2.0),
            Some((lo, hi)) => (lo / 1.4, hi * 1.4),
            None => (1.0, 1e4),
        };
        let (bold, thin) = log_ticks(lo, hi);
        let mut ch = builder(&a2)
            .margin_right(12)
            .right_y_label_area_size(RIGHT_AXIS)
            .build_cartesian_2d(
                xr(),
                (lo..hi)
                    .log_scale()
                    .with_key_points(bold)
                    .with_light_points(thin),
            )
            .map_err(er)?
            .set_secondary_coord(xr(), -4.0..104.0);
        ch.configure_mesh()
            .x_desc(x_desc.as_str())
            .y_desc("final median error (m)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&xfmt)
            .y_label_formatter(&|v| fmt_num(*v))
            .bold_line_style(light)
            .light_line_style(RGBColor(245, 245, 245))
            .draw()
            .map_err(er)?;
        ch.configure_secondary_axes()
            .y_desc("in place (%)")
            .label_style((FONT, 15).into_font().color(&C_GREEN))
            .axis_desc_style((FONT, 17).into_font().color(&C_GREEN))
            .y_label_formatter(&|v| fmt_num(*v))
            .draw()
            .map_err(er)?;
        let finite = |ys: &[f64]| -> Vec<(f64, f64)> {
            ax.pos
                .iter()
                .zip(ys)
                .filter(|(_, y)| y.is_finite() && **y > 0.0)
                .map(|(x, y)| (*x, *y))
                .collect()
        };
        let mut legend: Legend = Vec::new();
        let numeric = ax.kind != XKind::Categorical;
        for l in lines(&ax, &med) {
            ch.draw_series(LineSeries::new(
                l.into_iter().filter(|p| p.1 > 0.0),
                C_BLUE.stroke_width(2),
            ))
            .map_err(er)?;
        }
        ch.draw_series(
            finite(&med)
                .into_iter()
                .map(|c| Circle::new(c, 5, C_BLUE.filled())),
        )
        .map_err(er)?;
        legend.push((Mark::Dot, C_BLUE, numeric, "median, all (m)".into()));
        if live.iter().any(|v| v.is_finite()) {
            for l in lines(&ax, &live) {
                ch.draw_series(DashedLineSeries::new(
                    l.into_iter().filter(|p| p.1 > 0.0),
                    7,
                    5,
                    C_RED.stroke_width(2),
                ))
                .map_err(er)?;
            }
            ch.draw_series(
                finite(&live)
                    .into_iter()
                    .map(|c| Cross::new(c, 6, C_RED.stroke_width(2))),
            )
            .map_err(er)?;
            legend.push((Mark::Cross, C_RED, numeric, "median, live (m)".into()));
        }
        let inp_pts = |ys: &[f64]| -> Vec<(f64, f64)> {
            ax.pos
                .iter()
                .zip(ys)
                .filter(|(_, y)| y.is_finite())
                .map(|(x, y)| (*x, y.clamp(0.0, 100.0)))
                .collect()
        };
        for l in lines(&ax, &inp) {
            ch.draw_secondary_series(LineSeries::new(l, C_GREEN.stroke_width(2)))
                .map_err(er)?;
        }
        ch.draw_secondary_series(inp_pts(&inp).into_iter().map(|(x, y)| {
            EmptyElement::at((x, y)) + Rectangle::new([(-4, -4), (4, 4)], C_GREEN.filled())
        }))
        .map_err(er)?;
        legend.push((Mark::Square, C_GREEN, numeric, "in place, all (%)".into()));
        let differs = inp
            .iter()
            .zip(&live_inp)
            .any(|(a, b)| b.is_finite() && (a - b).abs() > 1e-9);
        if differs {
            for l in lines(&ax, &live_inp) {
                ch.draw_secondary_series(DashedLineSeries::new(l, 7, 5, C_PURPLE.stroke_width(2)))
                    .map_err(er)?;
            }
            ch.draw_secondary_series(
                inp_pts(&live_inp)
                    .into_iter()
                    .map(|c| Cross::new(c, 6, C_PURPLE.stroke_width(2))),
            )
            .map_err(er)?;
            legend.push((Mark::Cross, C_PURPLE, numeric, "in place, live (%)".into()));
        } else if live_inp.iter().any(|v| v.is_finite()) {
            legend.push((
                Mark::Square,
                C_GREEN,
                false,
                "in place, live: the same".into(),
            ));
        }
        draw_legend(&l2, &legend)?;
    }

    // (3) Altitude lost, re-entries marked.
    {
        let lost: Vec<f64> = pts.iter().map(|p| p.alt_lost_km).collect();
        let (lo, hi) = match finite_minmax(&lost) {
            Some((lo, hi)) => (lo.min(0.0), hi.max(0.0)),
            None => (0.0, 1.0),
        };
        let (lo, hi) = if hi > lo {
            (
                lo - (hi - lo) * 0.02 * f64::from(lo < 0.0),
                hi + (hi - lo) * 0.2,
            )
        } else {
            pad_range(Some((lo, hi)), 0.1)
        };
        let mut ch = builder(&a3).build_cartesian_2d(xr(), lo..hi).map_err(er)?;
        ch.configure_mesh()
            .x_desc(x_desc.as_str())
            .y_desc("altitude lost (km)")
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .x_label_formatter(&xfmt)
            .y_label_formatter(&|v| fmt_num(*v))
            .bold_line_style(light)
            .light_line_style(WHITE)
            .draw()
            .map_err(er)?;
        for l in lines(&ax, &lost) {
            ch.draw_series(LineSeries::new(l, C_BROWN.stroke_width(2)))
                .map_err(er)?;
        }
        let finite: Vec<(usize, f64)> = lost
            .iter()
            .enumerate()
            .filter(|(_, y)| y.is_finite())
            .map(|(i, y)| (i, *y))
            .collect();
        ch.draw_series(
            finite
                .iter()
                .map(|&(i, y)| Circle::new((ax.pos[i], y), 5, C_BROWN.filled())),
        )
        .map_err(er)?;
        let label_font = (FONT, 13)
            .into_font()
            .color(&C_BROWN)
            .pos(Pos::new(HPos::Center, VPos::Bottom));
        ch.draw_series(finite.iter().map(|&(i, y)| {
            EmptyElement::at((ax.pos[i], y)) + Text::new(fmt_num(y), (0, -9), label_font.clone())
        }))
        .map_err(er)?;
        let mut legend: Legend = vec![(
            Mark::Dot,
            C_BROWN,
            ax.kind != XKind::Categorical,
            "start − end (km)".into(),
        )];
        let reentries: Vec<(f64, f64, f64)> = pts
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let y = if p.alt_lost_km.is_finite() {
                    p.alt_lost_km
                } else {
                    hi * 0.9
                };
                p.reentry_h.map(|h| (ax.pos[i], y, h))
            })
            .collect();
        if !reentries.is_empty() {
            let font = (FONT, 13)
                .into_font()
                .color(&C_RED)
                .pos(Pos::new(HPos::Center, VPos::Top));
            ch.draw_series(reentries.iter().map(|&(x, y, h)| {
                EmptyElement::at((x, y))
                    + Cross::new((0, 0), 9, C_RED.stroke_width(3))
                    + Text::new(format!("re-entry {} h", fmt_num(h)), (0, 12), font.clone())
            }))
            .map_err(er)?;
            legend.push((Mark::Cross, C_RED, false, "re-entry (at h)".into()));
        }
        draw_legend(&l3, &legend)?;
    }
    Ok(())
}

/// Writes `sweep.png` of a sweep of `key` over the scenario `name` into `dir`.
pub fn write_png(
    dir: &Path,
    name: &str,
    key: &str,
    rows: &[Row],
) -> Result<std::path::PathBuf, String> {
    super::ensure_font()?;
    let png = dir.join("sweep.png");
    let title = format!("{name} — sweep of {key}");
    super::guarded(&png, || {
        let root = BitMapBackend::new(&png, SIZE).into_drawing_area();
        draw(&root, &title, key, rows)?;
        root.present().map_err(er)
    })?;
    Ok(png)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vals(s: &str) -> Vec<String> {
        s.split(',').map(String::from).collect()
    }

    #[test]
    fn numbers_go_on_a_numeric_axis_at_their_values() {
        let ax = x_axis(&vals("1.5,0.5, 2,1"));
        assert_eq!(ax.kind, XKind::Linear);
        assert_eq!(ax.pos, vec![1.5, 0.5, 2.0, 1.0]);
        assert!(ax.range.0 < 0.5 && ax.range.1 > 2.0);
        let ticks: Vec<(f64, &str)> = ax.ticks.iter().map(|t| (t.0, t.1.as_str())).collect();
        assert_eq!(
            ticks,
            vec![(0.5, "0.5"), (1.0, "1"), (1.5, "1.5"), (2.0, "2")]
        );
        assert_eq!(ax.label(1.5), "1.5");
        assert_eq!(ax.label(1.25), "1.25");
        assert_eq!(ax.order(), vec![1, 3, 0, 2]);
    }

    #[test]
    fn decades_go_on_a_log_axis_and_close_ticks_are_thinned() {
        let ax = x_axis(&vals("1e13,1e14,1e15,1.01e15"));
        assert_eq!(ax.kind, XKind::Log);
        assert!((ax.pos[1] - 14.0).abs() < 1e-12);
        let labels: Vec<&str> = ax.ticks.iter().map(|t| t.1.as_str()).collect();
        assert_eq!(labels, vec!["1e13", "1e14", "1e15"]);
        // Negative or narrow numeric values stay linear.
        assert_eq!(x_axis(&vals("-1,100")).kind, XKind::Linear);
        assert_eq!(x_axis(&vals("10,500")).kind, XKind::Linear);
    }

    #[test]
    fn other_values_are_evenly_spaced_categories() {
        let ax = x_axis(&vals("off,curvilinear,cartesian"));
        assert_eq!(ax.kind, XKind::Categorical);
        assert_eq!(ax.pos, vec![0.0, 1.0, 2.0]);
        assert_eq!(ax.range, (-0.5, 2.5));
        assert_eq!(ax.label(1.0), "curvilinear");
        assert_eq!(ax.label(0.5), "");
        assert!(lines(&ax, &[1.0, 2.0, 3.0]).is_empty());
        // One non-number makes it all categorical; so do inf and NaN.
        assert_eq!(x_axis(&vals("1,2,x")).kind, XKind::Categorical);
        assert_eq!(x_axis(&vals("1,inf")).kind, XKind::Categorical);
    }

    #[test]
    fn a_single_value_gets_a_sane_range() {
        let ax = x_axis(&vals("350"));
        assert_eq!(ax.kind, XKind::Linear);
        assert!(ax.range.0 < 350.0 && ax.range.1 > 350.0);
        assert_eq!(ax.ticks.len(), 1);
    }

    #[test]
    fn lines_break_at_missing_values_in_x_order() {
        let ax = x_axis(&vals("3,1,2,4"));
        let l = lines(&ax, &[30.0, 10.0, f64::NAN, 40.0]);
        assert_eq!(l, vec![vec![(1.0, 10.0)], vec![(3.0, 30.0), (4.0, 40.0)]]);
    }

    #[test]
    fn draws_with_missing_and_never_values() {
        use serde_json::json;
        let rows = vec![
            Row {
                value: "off".into(),
                summary: json!({"converged_h": null, "image_formed_h": null,
                    "final_median_m": 3000.0, "final_in_place_frac": 0.0,
                    "altitude_start_km": 343.0, "altitude_end_km": 200.0,
                    "reentry_h": 31.5, "sim_hours": 40.0}),
            },
            Row {
                value: "curvilinear".into(),
                summary: json!({"converged_h": 12.0, "image_formed_h": 20.0,
                    "final_median_m": 90.0, "final_in_place_frac": 0.97,
                    "final_live": {"median_m": 80.0, "in_place_frac": 0.99},
                    "altitude_start_km": 343.0, "altitude_end_km": 313.0,
                    "reentry_h": null, "sim_hours": 40.0}),
            },
            Row {
                value: "cartesian".into(),
                summary: json!({}),
            },
        ];
        crate::ensure_font().unwrap();
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            draw(&root, "t — sweep of control.law", "control.law", &rows).unwrap();
            root.present().unwrap();
        }
        for needle in ["never", "re-entry 31.5 h", "curvilinear", "in place, live"] {
            assert!(svg.contains(needle), "no {needle:?} in the plot");
        }
        // SKYW_SWEEP_PNG=FILE: also draw it as a PNG there, to look at.
        if let Ok(f) = std::env::var("SKYW_SWEEP_PNG") {
            let root = BitMapBackend::new(&f, SIZE).into_drawing_area();
            draw(&root, "t — sweep of control.law", "control.law", &rows).unwrap();
            root.present().unwrap();
        }
    }
}
