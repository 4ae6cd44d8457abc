//! `latency.png`: the processes mode's latency histograms (`latency.csv`, read by
//! `rundata::latency`), one curve per histogram, log time axis.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;

/// Draws the histograms as the fraction of samples per bucket against the bucket's
/// upper edge.
pub fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    h: &BTreeMap<String, Vec<(f64, f64)>>,
) -> Result<(), String> {
    let er = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(er)?;
    let xs = h.values().flatten().map(|p| p.0).filter(|x| *x > 0.0);
    let lo = xs.clone().fold(f64::INFINITY, f64::min).max(0.1);
    let hi = xs.fold(0.0f64, f64::max).max(lo * 10.0);
    let frac = |v: &[(f64, f64)]| {
        let total: f64 = v.iter().map(|p| p.1).sum::<f64>().max(1.0);
        v.iter().map(|p| (p.0, p.1 / total)).collect::<Vec<_>>()
    };
    let ymax = h
        .values()
        .flat_map(|v| frac(v))
        .map(|p| p.1)
        .fold(0.0f64, f64::max)
        .max(1e-3)
        * 1.1;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 26))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((lo * 0.8..hi * 1.25).log_scale(), 0.0..ymax)
        .map_err(er)?;
    chart
        .configure_mesh()
        .x_desc("latency (µs, log scale)")
        .y_desc("fraction of samples per bucket")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(er)?;
    let colours = [BLUE, RED, GREEN, BLACK, MAGENTA, CYAN];
    for (k, (name, v)) in h.iter().enumerate() {
        let c = colours[k % colours.len()];
        chart
            .draw_series(LineSeries::new(frac(v), c.stroke_width(2)))
            .map_err(er)?
            .label(name.replace('_', " "))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(er)?;
    Ok(())
}
