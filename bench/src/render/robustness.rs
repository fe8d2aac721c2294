//! `bench robust`'s `robust.png`: a heat map of the tracking RMS over a
//! 2-D grid, the RMS against the axis for a 1-D grid, histograms of four
//! figures for Monte Carlo.

use std::path::Path;

use common::robust::{Axis, Outcome, RunClass};
use flexjoint_study::robust::{figures, RobustOptions, FIGURES};
use flexjoint_study::{GridAxis, Space};
use plotters::prelude::*;

use crate::Failure;

type Plot = Result<(), Box<dyn std::error::Error>>;

const BLUE: RGBColor = RGBColor(31, 119, 180);
const RED: RGBColor = RGBColor(214, 39, 40);

/// A finished sweep: its points and what each gave.
pub struct Runs<'a> {
    pub opts: &'a RobustOptions,
    pub outcomes: &'a [Option<Outcome>],
}

impl Runs<'_> {
    /// The value on the point's `k`-th axis of each run done, with its outcome.
    fn done(&self, k: usize) -> impl Iterator<Item = (f64, &Outcome)> {
        self.outcomes.iter().enumerate().filter_map(move |(i, o)| {
            let v = self.opts.point(i as u64).0[k].1;
            Some((v, o.as_ref()?))
        })
    }
}

pub fn draw(path: &Path, runs: &Runs) -> Result<(), Failure> {
    let drawn = match &runs.opts.space {
        Space::Grid { axes } if axes.len() == 2 => heat_map(path, runs, axes),
        Space::Grid { axes } => curve(path, runs, axes[0].axis),
        Space::MonteCarlo { samples, .. } => histograms(path, runs.outcomes, *samples),
    };
    drawn.map_err(Failure::draw(path))
}

/// A colour for `f` in [0, 1]: blue, through yellow, to red.
fn ramp(f: f64) -> RGBColor {
    const YELLOW: RGBColor = RGBColor(250, 200, 20);
    let f = f.clamp(0.0, 1.0);
    let (a, b, g) = if f <= 0.5 {
        (BLUE, YELLOW, f * 2.0)
    } else {
        (YELLOW, RED, (f - 0.5) * 2.0)
    };
    let mix = |x: u8, y: u8| (x as f64 + (y as f64 - x as f64) * g).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn heat_map(path: &Path, runs: &Runs, grid: &[GridAxis]) -> Plot {
    let (outcomes, th) = (runs.outcomes, &runs.opts.thresholds);
    let (gx, gy) = (grid[0], grid[1]);
    // The colour scale's ends over the runs that held, NaN left out by
    // name (a fold with f64::max would skip it only by accident).
    let finite = common::quantile::sorted_finite(
        outcomes
            .iter()
            .flatten()
            .filter(|o| o.class != RunClass::Diverged)
            .map(|o| o.track_rms.max(1e-9).log10()),
    );
    let lo = finite.first().copied().unwrap_or(f64::INFINITY);
    let hi = finite.last().copied().unwrap_or(f64::NEG_INFINITY);
    let span = (hi - lo).max(1e-9);
    let root = crate::render::canvas::canvas(path, (900, 760));
    root.fill(&WHITE)?;
    let (dx, dy) = (step(gx.lo, gx.hi, gx.n), step(gy.lo, gy.hi, gy.n));
    let caption = format!(
        "tracking RMS after settle: log10 from {lo:.2} (blue) to {hi:.2} (red); black: diverged, grey: saturated-bound; ✕: RMS > {} rad",
        th.track_rms
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(caption, ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (gx.lo - dx / 2.0)..(gx.hi + dx / 2.0),
            (gy.lo - dy / 2.0)..(gy.hi + dy / 2.0),
        )?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(label(gx.axis))
        .y_desc(label(gy.axis))
        .draw()?;
    for ((x, o), (y, _)) in runs.done(0).zip(runs.done(1)) {
        let color = match o.class {
            RunClass::Diverged => BLACK,
            RunClass::SaturatedBound => RGBColor(150, 150, 150),
            _ => ramp((o.track_rms.max(1e-9).log10() - lo) / span),
        };
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x - dx / 2.0, y - dy / 2.0), (x + dx / 2.0, y + dy / 2.0)],
            color.filled(),
        )))?;
        if o.class == RunClass::Untracked {
            chart.draw_series(std::iter::once(Cross::new(
                (x, y),
                4,
                WHITE.stroke_width(1),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}

fn step(lo: f64, hi: f64, n: usize) -> f64 {
    if n > 1 {
        (hi - lo) / (n - 1) as f64
    } else {
        (lo.abs() * 0.1).max(0.1)
    }
}

fn label(axis: Axis) -> String {
    if axis.is_factor() {
        format!("{} (factor of the nominal)", axis.name())
    } else {
        axis.name().to_string()
    }
}

fn curve(path: &Path, runs: &Runs, axis: Axis) -> Plot {
    let th = &runs.opts.thresholds;
    let pts: Vec<(f64, &Outcome)> = runs.done(0).collect();
    let (x0, x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| {
            (a.min(*x), b.max(*x))
        });
    let ys: Vec<f64> = pts
        .iter()
        .filter(|(_, o)| o.class != RunClass::Diverged)
        .map(|(_, o)| o.track_rms.max(1e-9))
        .collect();
    let y0 = ys.iter().copied().fold(th.track_rms, f64::min) / 2.0;
    let y1 = ys.iter().copied().fold(th.track_rms, f64::max) * 2.0;
    let root = crate::render::canvas::canvas(path, (900, 500));
    root.fill(&WHITE)?;
    let x_pad = ((x1 - x0) * 0.02).max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "tracking RMS after settle (log); dashed: {} rad; red ✕: diverged",
                th.track_rms
            ),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((x0 - x_pad)..(x1 + x_pad), (y0..y1).log_scale())?;
    chart
        .configure_mesh()
        .x_desc(label(axis))
        .y_desc("RMS of y − yr (rad)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    chart.draw_series(LineSeries::new(
        pts.iter()
            .filter(|(_, o)| o.class != RunClass::Diverged)
            .map(|(x, o)| (*x, o.track_rms.max(1e-9))),
        BLUE.stroke_width(2),
    ))?;
    chart.draw_series(DashedLineSeries::new(
        [(x0, th.track_rms), (x1, th.track_rms)],
        6,
        4,
        BLACK.stroke_width(1),
    ))?;
    chart.draw_series(
        pts.iter()
            .filter(|(_, o)| o.class == RunClass::Diverged)
            .map(|(x, _)| Cross::new((*x, y1 / 1.5), 6, RED.stroke_width(2))),
    )?;
    root.present()?;
    Ok(())
}

/// Four histograms (40 bins, linear) of the runs that did not diverge.
fn histograms(path: &Path, outcomes: &[Option<Outcome>], samples: u64) -> Plot {
    let done: Vec<&Outcome> = outcomes.iter().flatten().collect();
    let diverged = done
        .iter()
        .filter(|o| o.class == RunClass::Diverged)
        .count();
    let root = crate::render::canvas::canvas(path, (1100, 800));
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "Monte Carlo: {} of {samples} runs, {diverged} diverged (left out)",
            done.len()
        ),
        ("sans-serif", 20),
    )?;
    let panels = root.split_evenly((2, 2));
    let shown = [
        (0, "tracking RMS after settle (rad)"),
        (3, "steady TV of u (N·m/s)"),
        (4, "share of periods at u_max"),
        (6, "observer link angle error, max after settle (rad)"),
    ];
    for (area, (k, title)) in panels.iter().zip(shown) {
        debug_assert!(FIGURES.len() > k);
        let v: Vec<f64> = done
            .iter()
            .filter(|o| o.class != RunClass::Diverged)
            .map(|o| figures(o)[k])
            .filter(|x| x.is_finite())
            .collect();
        histogram(area, title, &v)?;
    }
    root.present()?;
    Ok(())
}

fn histogram(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    v: &[f64],
) -> Plot {
    const BINS: usize = 40;
    if v.is_empty() {
        return Ok(());
    }
    // Up to the 99.5th percentile: a few outliers would squash the rest
    // into one bin; the caption says how many lie beyond and how far.
    let mut sorted = v.to_vec();
    sorted.sort_by(f64::total_cmp);
    let lo = sorted[0];
    let max = sorted[sorted.len() - 1];
    let hi = sorted[((0.995 * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    let beyond = sorted.iter().filter(|x| **x > hi).count();
    let width = ((hi - lo) / BINS as f64).max(1e-12);
    let mut counts = [0u64; BINS];
    for x in sorted.iter().filter(|x| **x <= hi) {
        counts[(((x - lo) / width) as usize).min(BINS - 1)] += 1;
    }
    let title = if beyond > 0 {
        format!("{title}; {beyond} above {hi:.3}, up to {max:.3}")
    } else {
        title.to_string()
    };
    let top = counts.iter().copied().max().unwrap_or(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(lo..(lo + width * BINS as f64), 0.0..top * 1.1)?;
    chart
        .configure_mesh()
        .y_desc("runs")
        .x_label_formatter(&|x| format!("{x:.3}"))
        .draw()?;
    chart.draw_series(counts.iter().enumerate().map(|(i, n)| {
        let x = lo + i as f64 * width;
        Rectangle::new([(x, 0.0), (x + width, *n as f64)], BLUE.filled())
    }))?;
    Ok(())
}
