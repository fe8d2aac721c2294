//! `cost.png`: the best training cost after each Nelder-Mead iteration.

use std::path::Path;

use plotters::prelude::*;

use crate::Failure;

pub fn cost_history(path: &Path, best: &[f64]) -> Result<(), Failure> {
    draw(path, best).map_err(Failure::draw(path))
}

fn draw(path: &Path, best: &[f64]) -> Result<(), Box<dyn std::error::Error>> {
    let finite: Vec<(f64, f64)> = best
        .iter()
        .enumerate()
        .filter(|(_, c)| c.is_finite() && **c > 0.0)
        .map(|(i, c)| ((i + 1) as f64, *c))
        .collect();
    let root = crate::render::canvas::canvas(path, (900, 500));
    root.fill(&WHITE)?;
    if finite.is_empty() {
        root.present()?;
        return Ok(());
    }
    let lo = finite.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let hi = finite.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "bench tune: best training cost per iteration",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            0.0..finite.len() as f64 + 1.0,
            (lo * 0.9..hi * 1.1).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("Nelder-Mead iteration")
        .y_desc("mean cost over the training plants")
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()?;
    chart.draw_series(LineSeries::new(
        finite,
        RGBColor(31, 119, 180).stroke_width(2),
    ))?;
    root.present()?;
    Ok(())
}
