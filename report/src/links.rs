//! `links.png` (runs with imperfect links or link faults, docs/links.md): the
//! communication graph over time beside the image error, and one frame of the graph
//! drawn over the sky image — an edge between two satellites when one tracks the other.
//!
//! Inputs: the `links_*` columns of `steps.csv`, `links_edges.csv` (the graph every
//! whole hour and at the last step) and `image_frames.csv` (positions every 10 min).
//! The frame shown is the hourly frame with the most components (the latest of them),
//! or the last step when the graph never splits.

use super::plots::{
    draw_panel, er, faint_desired_style, ground, header, image_legend, image_mesh, image_view,
    off_view_markers, Ctx, Panel, Series, YRange, C_BLUE, C_GREEN, C_GREY, C_LIGHT, C_ORANGE,
    C_PURPLE, C_RED, FONT, R,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use rundata::image::Pixel;
use rundata::links::{EdgeFrame, LinkSteps};

/// The frame to draw: the latest hourly frame with the most components of the graph
/// (read from the steps), else the last.
pub fn pick_frame(edges: &[EdgeFrame], ls: &LinkSteps) -> Option<usize> {
    if edges.is_empty() {
        return None;
    }
    let comps = |t: f64| -> f64 {
        ls.t_h
            .iter()
            .position(|x| (x - t).abs() < 1e-9)
            .map(|i| ls.components[i])
            .filter(|c| c.is_finite())
            .unwrap_or(0.0)
    };
    let best = edges
        .iter()
        .map(|f| comps(f.0))
        .fold(f64::NEG_INFINITY, f64::max);
    if best <= 1.0 {
        return Some(edges.len() - 1);
    }
    edges.iter().rposition(|f| comps(f.0) == best)
}

/// The satellites of the largest connected component of a frame's graph (ties: the
/// one holding the lowest satellite), ascending.
pub fn largest_group(sats: &[(usize, Pixel)], edges: &[(usize, usize, bool)]) -> Vec<usize> {
    let n = sats.iter().map(|(k, _)| k + 1).max().unwrap_or(0);
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for &(a, b, _) in edges {
        if a < n && b < n {
            let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut size = vec![0usize; n];
    for (k, _) in sats {
        let r = root(&mut parent, *k);
        size[r] += 1;
    }
    let best = (0..n).max_by_key(|r| (size[*r], std::cmp::Reverse(*r)));
    let Some(best) = best else {
        return Vec::new();
    };
    let mut g: Vec<usize> = sats
        .iter()
        .map(|(k, _)| *k)
        .filter(|k| root(&mut parent, *k) == best)
        .collect();
    g.sort_unstable();
    g
}

/// The graph over the sky image at one time: desired pixels, satellites, edges.
fn graph_over_image<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    t_h: f64,
    sats: &[(usize, Pixel)],
    edges: &[(usize, usize, bool)],
    components: Option<f64>,
) -> R {
    // A split swarm: the largest component's own image (its satellites about their
    // centroid, its pixels about their mean), the others moved with it.
    let group = largest_group(sats, edges);
    let shifted: Vec<(usize, Pixel)>;
    let sats = if group.len() < sats.len() {
        let of = |f: &dyn Fn(&Pixel) -> f64| {
            let v: Vec<f64> = sats
                .iter()
                .filter(|(k, _)| group.contains(k))
                .map(|(_, p)| f(p))
                .collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let (ax, ay) = (of(&|p| p.x), of(&|p| p.y));
        let (dx, dy) = (of(&|p| p.dx), of(&|p| p.dy));
        shifted = sats
            .iter()
            .map(|(k, p)| {
                let mine = group.contains(k);
                let q = Pixel {
                    x: p.x - ax,
                    y: p.y - ay,
                    dx: if mine { p.dx - dx } else { f64::NAN },
                    dy: if mine { p.dy - dy } else { f64::NAN },
                    ..*p
                };
                (*k, q)
            })
            .collect();
        &shifted[..]
    } else {
        sats
    };
    // The view of the sky image plots: the desired image and the satellites near it,
    // undistorted; the others are marked on the border, towards them.
    let px: Vec<Pixel> = sats.iter().map(|(_, p)| *p).collect();
    if px.is_empty() {
        return Ok(());
    }
    let (w, h) = area.dim_in_pixel();
    let v = image_view(
        &px,
        None,
        w.saturating_sub(105).max(10),
        h.saturating_sub(110).max(10),
        110,
    );
    let inside = |p: (f64, f64)| p.0 >= v.x.0 && p.0 <= v.x.1 && p.1 >= v.y.0 && p.1 <= v.y.1;
    let pos = |k: usize| {
        sats.iter()
            .find(|(s, _)| *s == k)
            .map(|(_, p)| ground(p.x, p.y))
    };
    let mut title = match components {
        Some(c) => format!("communication graph at {t_h:.1} h: {c:.0} component(s)"),
        None => format!("communication graph at {t_h:.1} h"),
    };
    if group.len() < sats.len() {
        title += &format!("; the largest ({} satellites) on its own", group.len());
    }
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 20))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(v.x.0..v.x.1, v.y.0..v.y.1)
        .map_err(er)?;
    image_mesh(&mut chart, &v, (15, 17), false)?;
    let des_style = faint_desired_style();
    chart
        .draw_series(
            sats.iter()
                .filter(|(_, p)| p.dx.is_finite())
                .map(|(_, p)| Circle::new(ground(p.dx, p.dy), 7, des_style)),
        )
        .map_err(er)?
        .label("desired pixels")
        .legend(move |(x, y)| Circle::new((x + 10, y), 6, des_style));
    let mutual = ShapeStyle::from(C_BLUE.mix(0.5)).stroke_width(2);
    let oneway = ShapeStyle::from(C_ORANGE.mix(0.7)).stroke_width(2);
    let lines: Vec<(Vec<(f64, f64)>, bool)> = edges
        .iter()
        .filter_map(|(a, b, m)| Some((vec![pos(*a)?, pos(*b)?], *m)))
        .filter(|(l, _)| l.iter().all(|p| inside(*p)))
        .collect();
    chart
        .draw_series(
            lines
                .iter()
                .filter(|l| l.1)
                .map(|l| PathElement::new(l.0.clone(), mutual)),
        )
        .map_err(er)?
        .label("each hears the other")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], mutual));
    chart
        .draw_series(
            lines
                .iter()
                .filter(|l| !l.1)
                .map(|l| PathElement::new(l.0.clone(), oneway)),
        )
        .map_err(er)?
        .label("one hears the other")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], oneway));
    let act = ShapeStyle::from(BLACK).filled();
    type Points = Vec<(f64, f64)>;
    let (act_in, act_out): (Points, Points) = sats
        .iter()
        .map(|(_, p)| ground(p.x, p.y))
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .partition(|p| inside(*p));
    chart
        .draw_series(act_in.iter().map(|p| Circle::new(*p, 3, act)))
        .map_err(er)?
        .label(format!("satellites ({})", sats.len()))
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, act));
    off_view_markers(&mut chart, &v, &act_out)?;
    image_legend(&mut chart, 14)
}

/// The link faults of the run as vertical lines.
fn link_fault_lines(ctx: &Ctx, faults: &[(f64, String)]) -> Vec<(f64, String, RGBColor)> {
    let _ = ctx;
    let mut v = Vec::new();
    let mut named = std::collections::BTreeSet::new();
    for (h, a) in faults {
        let color = match a.as_str() {
            "partition" => C_RED,
            "partition_end" => C_GREEN,
            "jam" => C_PURPLE,
            "jam_end" => C_ORANGE,
            _ => C_GREY,
        };
        let label = if named.insert(a.clone()) {
            a.replace('_', " ")
        } else {
            String::new()
        };
        v.push((*h, label, color));
    }
    v
}

/// Draws `links.png`: (left) components and the largest, peers heard and known with
/// their age, the image error of the whole swarm and of each group on its own; (right)
/// one frame of the graph over the sky image.
#[allow(clippy::too_many_arguments)]
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ctx: &Ctx,
    ls: &LinkSteps,
    faults: &[(f64, String)],
    edges: &[EdgeFrame],
    frames: &[(f64, Vec<(usize, Pixel)>)],
    what: &str,
) -> R {
    let area = header(
        root,
        &format!("{} — what the satellites hear ({what})", ctx.name),
        &ctx.subtitle(),
    )?;
    let (left, right) = area.split_horizontally((55).percent_width());
    let panels = left.split_evenly((3, 1));
    let t = &ls.t_h;
    let lines = link_fault_lines(ctx, faults);
    let quiet: Vec<(f64, String, RGBColor)> = lines
        .iter()
        .map(|(h, _, c)| (*h, String::new(), *c))
        .collect();
    let mut p = Panel::new(
        "satellites / components",
        vec![
            Series::new("components", t, ls.components.clone(), C_RED),
            Series::new("largest component", t, ls.largest.clone(), C_BLUE),
            Series::new("nodes (commanding)", t, ls.nodes.clone(), C_GREY).dashed(),
        ],
    );
    p.y = YRange::Log;
    p.vlines = lines.clone();
    p.legend_pos = SeriesLabelPosition::LowerRight;
    p.caption = Some("communication graph: connected components (log scale)".into());
    draw_panel(&panels[0], ctx, &p)?;
    let mut q = Panel::new(
        "peers per satellite / age (min)",
        vec![
            Series::new("heard this step", t, ls.heard.clone(), C_ORANGE),
            Series::new("known (within the timeout)", t, ls.known.clone(), C_BLUE),
            Series::new(
                "mean age of what is known (min)",
                t,
                ls.age_s.iter().map(|a| a / 60.0).collect(),
                C_GREY,
            )
            .dashed(),
        ],
    );
    q.vlines = quiet.clone();
    q.legend_pos = SeriesLabelPosition::UpperRight;
    q.caption = Some("mean peers heard and known".into());
    draw_panel(&panels[1], ctx, &q)?;
    let mut e = Panel::new(
        "median error (m)",
        vec![
            Series::new("whole image", t, ls.median_m.clone(), C_GREY),
            Series::new(
                "each group on its own",
                t,
                ls.groups_median_m.clone(),
                C_BLUE,
            ),
        ],
    );
    e.y = YRange::Log;
    e.hlines = vec![(500.0, "500 m".into(), C_LIGHT)];
    e.vlines = quiet;
    e.caption =
        Some("median 3-D error: the whole swarm, and each component centred on itself".into());
    draw_panel(&panels[2], ctx, &e)?;
    if let Some(i) = pick_frame(edges, ls) {
        let (th, ref es) = edges[i];
        let sats = frames
            .iter()
            .min_by(|a, b| (a.0 - th).abs().total_cmp(&(b.0 - th).abs()))
            .filter(|f| (f.0 - th).abs() < 0.02)
            .map(|f| f.1.clone())
            .unwrap_or_default();
        let comps = ls
            .t_h
            .iter()
            .position(|x| (x - th).abs() < 1e-9)
            .map(|k| ls.components[k]);
        graph_over_image(&right, th, &sats, es, comps)?;
    }
    Ok(())
}
