//! `laws.png`: over the fault-free plants, each contender's figure sorted
//! from its best plant to its worst (a quantile curve: at 0.5 the median,
//! at 0.95 the p95), one panel a figure and gains, so the counts of the
//! table need no threshold trusted. A diverged plant leaves its curve.

use std::path::Path;

use common::law::LawKind;
use common::robust::{Detail, Outcome};
use flexjoint_study::laws::{Compared, GainsFrom, LawsOptions};
use plotters::prelude::*;

use crate::Failure;

type Plot = Result<(), Box<dyn std::error::Error>>;

/// One colour a law, in `LAWS` order.
const COLORS: [RGBColor; 7] = [
    RGBColor(214, 39, 40),
    RGBColor(255, 127, 14),
    RGBColor(188, 189, 34),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

fn color(law: LawKind) -> RGBColor {
    let i = common::law::LAWS
        .iter()
        .position(|(_, l)| *l == law)
        .unwrap_or(0);
    COLORS[i % COLORS.len()]
}

/// A figure of a run, its name and unit, and the line drawn across it.
struct Figure {
    title: &'static str,
    value: fn(&(Outcome, Detail)) -> f64,
    threshold: Option<f64>,
}

pub fn quantiles(path: &Path, opts: &LawsOptions, compared: &Compared) -> Result<(), Failure> {
    draw(path, opts, compared).map_err(Failure::draw(path))
}

fn draw(path: &Path, opts: &LawsOptions, compared: &Compared) -> Plot {
    let figures = [
        Figure {
            title: "RMS of y − yr after settle (rad)",
            value: |(o, _)| o.track_rms,
            threshold: Some(opts.thresholds.track_rms),
        },
        Figure {
            title: "RMS of the link's q1 − yr after settle (rad)",
            value: |(_, d)| d.link_rms,
            threshold: None,
        },
        Figure {
            title: "steady TV of u (N·m/s)",
            value: |(o, _)| o.tv_steady,
            threshold: None,
        },
    ];
    let gains = [GainsFrom::Literature, GainsFrom::Tuned];
    let root = crate::render::canvas::canvas(path, (1500, 1200));
    root.fill(&WHITE)?;
    let cells = root.split_evenly((figures.len(), gains.len()));
    let per_contender = opts.conditions.len();
    for (k, area) in cells.iter().enumerate() {
        let (figure, from) = (&figures[k / gains.len()], gains[k % gains.len()]);
        // The fault-free row of each contender with these gains.
        let curves: Vec<(LawKind, Vec<f64>, usize)> = opts
            .contenders
            .iter()
            .enumerate()
            .filter(|(_, c)| c.gains == from)
            .map(|(i, c)| {
                let runs = &compared.runs[i * per_contender];
                let v = common::quantile::sorted_finite(runs.iter().map(figure.value));
                (c.config.controller.law, v, runs.len())
            })
            .collect();
        panel(area, figure, from, &curves)?;
    }
    root.present()?;
    Ok(())
}

fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    figure: &Figure,
    from: GainsFrom,
    curves: &[(LawKind, Vec<f64>, usize)],
) -> Plot {
    let all = curves.iter().flat_map(|(_, v, _)| v.iter().copied());
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
    if !(lo.is_finite() && hi > 0.0) {
        return Ok(());
    }
    let (lo, hi) = (lo.max(hi * 1e-6).max(1e-9) / 1.5, hi * 1.5);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}, {} gains", figure.title, from.name()),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, (lo..hi).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("share of the plants (sorted best to worst)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()?;
    if let Some(t) = figure.threshold {
        chart
            .draw_series(LineSeries::new([(0.0, t), (1.0, t)], BLACK.mix(0.5)))?
            .label(format!("tracked: ≤ {t}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.mix(0.5)));
    }
    for (law, v, of) in curves {
        let n = (*of).max(1) as f64;
        // Share of all plants, so a law that diverged on some ends early.
        let pts = v
            .iter()
            .enumerate()
            .map(|(i, y)| ((i as f64 + 0.5) / n, *y));
        let c = color(*law);
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
            .label(law.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}
