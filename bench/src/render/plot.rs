//! Pictures: the closed-loop response in the style of the paper's figures.

use std::path::Path;

use common::sim::Row;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::Failure;

/// Most points drawn per series; longer series keep each bucket's min and max,
/// so that chattering stays visible.
const MAX_POINTS: usize = 3000;

pub(crate) type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);

fn decimate(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_POINTS {
        return points;
    }
    let bucket = points.len().div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for chunk in points.chunks(bucket) {
        let lo = chunk.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        let hi = chunk.iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        if lo.0 <= hi.0 {
            out.extend([*lo, *hi]);
        } else {
            out.extend([*hi, *lo]);
        }
    }
    out
}

pub(crate) fn panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    y_label: &str,
    series: Vec<Series>,
    log_y: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let series: Vec<Series> = series
        .into_iter()
        .map(|(n, p, c)| {
            (
                n,
                decimate(p.into_iter().filter(|q| q.1.is_finite()).collect()),
                c,
            )
        })
        .collect();
    let xs = series.iter().flat_map(|s| s.1.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    let ys = series.iter().flat_map(|s| s.1.iter().map(|p| p.1));
    let (mut y0, mut y1) = ys.fold((f64::MAX, f64::MIN), |(a, b), y| (a.min(y), b.max(y)));
    if x0 > x1 {
        return Ok(());
    }
    let mut chart = ChartBuilder::on(area);
    chart
        .caption(title, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(62);
    if log_y {
        y0 = y0.max(1e-6);
        y1 = y1.max(y0 * 10.0);
        let mut c = chart.build_cartesian_2d(x0..x1, (y0..y1 * 1.5).log_scale())?;
        c.configure_mesh()
            .x_desc("t (s)")
            .y_desc(y_label)
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        draw_series(&mut c, series, log_y)?;
    } else {
        if y1 - y0 < 1e-12 {
            y0 -= 1.0;
            y1 += 1.0;
        }
        let pad = 0.05 * (y1 - y0);
        let mut c = chart.build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
        c.configure_mesh()
            .x_desc("t (s)")
            .y_desc(y_label)
            .y_label_formatter(&|v| format!("{v:.3}"))
            .draw()?;
        draw_series(&mut c, series, log_y)?;
    }
    Ok(())
}

fn draw_series<'a, X, Y>(
    c: &mut ChartContext<'a, BitMapBackend<'a>, Cartesian2d<X, Y>>,
    series: Vec<Series>,
    log_y: bool,
) -> Result<(), Box<dyn std::error::Error>>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let named = series.len() > 1;
    for (name, points, color) in series {
        let pts = points
            .into_iter()
            .map(|(x, y)| (x, if log_y { y.max(1e-6) } else { y }));
        let drawn = c.draw_series(LineSeries::new(pts, color.stroke_width(1)))?;
        if named {
            drawn
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        }
    }
    if named {
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()?;
    }
    Ok(())
}

pub(crate) const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Eight panels: y and yr, u, the four observer errors, θ (log scale), η.
pub fn response(path: &Path, rows: &[Row], title: &str) -> Result<(), Failure> {
    draw_response(path, rows, title).map_err(Failure::draw(path))
}

fn draw_response(path: &Path, rows: &[Row], title: &str) -> Result<(), Box<dyn std::error::Error>> {
    let root = super::canvas::canvas(path, (1400, 1500));
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(36);
    head.titled(title, ("sans-serif", 22))?;
    let panels = body.split_evenly((4, 2));
    let col = |f: &dyn Fn(&Row) -> f64| rows.iter().map(|r| (r.t, f(r))).collect::<Vec<_>>();
    panel(
        &panels[0],
        "output y = q2 and reference yr",
        "rad",
        vec![
            ("y", col(&|r| r.y), COLORS[0]),
            ("yr", col(&|r| r.yr), COLORS[1]),
        ],
        false,
    )?;
    panel(
        &panels[1],
        "torque u",
        "N·m",
        vec![("u", col(&|r| r.u), COLORS[0])],
        false,
    )?;
    for i in 0..4 {
        panel(
            &panels[2 + i],
            &format!("observer error z{0} - ẑ{0}", i + 1),
            "",
            vec![("", col(&|r| r.z_err[i]), COLORS[i])],
            false,
        )?;
    }
    let names = ["θ1", "θ2", "θ3", "θ4"];
    panel(
        &panels[6],
        "observer gains θ (log scale)",
        "",
        (0..4)
            .map(|i| (names[i], col(&|r| r.theta[i]), COLORS[i]))
            .collect(),
        true,
    )?;
    panel(
        &panels[7],
        "controller gain η",
        "",
        vec![("η", col(&|r| r.eta), COLORS[0])],
        false,
    )?;
    root.present()?;
    Ok(())
}

/// A percentile plot in the style of HdrHistogram's plotter: x is
/// 1/(1 - percentile) on a log scale (90 %, 99 %, 99.9 %, ...), y the value
/// in µs on a log scale; one line per series.
pub fn percentiles(
    path: &Path,
    title: &str,
    curves: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), Failure> {
    draw_percentiles(path, title, curves).map_err(Failure::draw(path))
}

/// The percentile plot's line colours, one per curve in turn.
const PERCENTILE_PALETTE: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 0),
    RGBColor(255, 187, 120),
];

fn draw_percentiles(
    path: &Path,
    title: &str,
    curves: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), Box<dyn std::error::Error>> {
    const X_MAX: f64 = 1e6;
    let to_x = |q: f64| {
        if q >= 1.0 {
            X_MAX
        } else {
            (1.0 / (1.0 - q)).min(X_MAX)
        }
    };
    let mut y_min = f64::MAX;
    let mut y_max = f64::MIN;
    let mut x_max: f64 = 10.0;
    for (_, c) in curves {
        for &(q, v) in c {
            y_min = y_min.min(v / 1e3);
            y_max = y_max.max(v / 1e3);
            x_max = x_max.max(to_x(q));
        }
    }
    if y_min > y_max {
        return Err("no histogram has data".into());
    }
    let root = super::canvas::canvas(path, (1100, 700));
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (1.0..x_max * 1.2).log_scale(),
            ((y_min * 0.8).max(1e-3)..y_max * 1.5).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("percentile")
        .y_desc("latency (µs)")
        .x_label_formatter(&|x| {
            let p = 100.0 * (1.0 - 1.0 / x);
            if p <= 0.0 {
                "0%".into()
            } else {
                let s = format!("{p:.4}");
                format!("{}%", s.trim_end_matches('0').trim_end_matches('.'))
            }
        })
        .y_label_formatter(&|v| format!("{v}"))
        .draw()?;
    for (i, (name, c)) in curves.iter().enumerate() {
        let color = PERCENTILE_PALETTE[i % PERCENTILE_PALETTE.len()];
        chart
            .draw_series(LineSeries::new(
                c.iter().map(|&(q, v)| (to_x(q), (v / 1e3).max(1e-3))),
                color.stroke_width(2),
            ))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}

fn rate_label(x: &f64) -> String {
    if *x >= 1000.0 {
        format!("{}k", (x / 1000.0 * 10.0).round() / 10.0)
    } else {
        format!("{x:.0}")
    }
}

/// One wait strategy's points of a sweep: (rate Hz, value).
pub type SweepSeries<'a> = (&'a str, Vec<(f64, f64)>);

/// `bench sweep`'s picture: cycles missed, round-trip p99 and CPU per
/// second against the rate (log x), one line per wait strategy.
pub fn sweep(
    path: &Path,
    misses_pct: &[SweepSeries],
    p99_us: &[SweepSeries],
    cpu: &[SweepSeries],
) -> Result<(), Failure> {
    draw_sweep(path, misses_pct, p99_us, cpu).map_err(Failure::draw(path))
}

/// The sweep's line colours (the budget's is black).
const SWEEP_PALETTE: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The smallest positive value of a panel's series (1 with none: a log
/// axis needs one) and the largest (0 with none), NaNs left out.
fn finite_range(series: &[SweepSeries]) -> (f64, f64) {
    let ys = series.iter().flat_map(|s| s.1.iter().map(|p| p.1));
    let ys = ys.filter(|y| y.is_finite());
    let (min, max) = ys.fold((f64::MAX, 0.0f64), |(lo, hi), y| {
        (if y > 0.0 { lo.min(y) } else { lo }, hi.max(y))
    });
    (if min == f64::MAX { 1.0 } else { min }, max)
}

/// The rate axis of the sweep's panels: every point's rate, with a margin.
fn sweep_rates<'a, 'b: 'a>(
    all: impl Iterator<Item = &'a SweepSeries<'b>>,
) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let (x0, x1) = all
        .flat_map(|s| s.1.iter().map(|p| p.0))
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    if x0 > x1 {
        return Err("the sweep has no points".into());
    }
    Ok((x0 / 1.3, x1 * 1.3))
}

fn draw_sweep(
    path: &Path,
    misses_pct: &[SweepSeries],
    p99_us: &[SweepSeries],
    cpu: &[SweepSeries],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = super::canvas::canvas(path, (1500, 520));
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let (x0, x1) = sweep_rates(misses_pct.iter().chain(p99_us).chain(cpu))?;
    for (i, (area, (title, series, log_y))) in panels
        .iter()
        .zip([
            ("cycles missed (% of measured)", misses_pct, false),
            ("round trip p99 (µs)", p99_us, true),
            ("CPU s per s (plant + controller)", cpu, false),
        ])
        .enumerate()
    {
        let (y_min, y_max) = finite_range(series);
        let mut chart = ChartBuilder::on(area);
        chart
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(60);
        macro_rules! lines {
            ($c:expr) => {
                for (j, (name, pts)) in series.iter().enumerate() {
                    let color = if *name == "budget" {
                        RGBColor(0, 0, 0)
                    } else {
                        SWEEP_PALETTE[j % SWEEP_PALETTE.len()]
                    };
                    let pts: Vec<(f64, f64)> =
                        pts.iter().copied().filter(|p| p.1.is_finite()).collect();
                    $c.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                        .label(*name)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                        });
                    $c.draw_series(pts.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
                }
                if i < 2 {
                    $c.configure_series_labels()
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK)
                        .position(SeriesLabelPosition::UpperLeft)
                        .draw()?;
                }
            };
        }
        if log_y {
            let mut c = chart.build_cartesian_2d(
                (x0..x1).log_scale(),
                ((y_min * 0.7).max(1e-3)..(y_max * 1.5).max(y_min * 10.0)).log_scale(),
            )?;
            c.configure_mesh()
                .x_desc("rate (Hz)")
                .x_labels(6)
                .x_label_formatter(&rate_label)
                .y_label_formatter(&|v| format!("{v}"))
                .draw()?;
            lines!(c);
        } else {
            let mut c =
                chart.build_cartesian_2d((x0..x1).log_scale(), 0.0..(y_max * 1.15).max(1e-3))?;
            c.configure_mesh()
                .x_desc("rate (Hz)")
                .x_labels(6)
                .x_label_formatter(&rate_label)
                .draw()?;
            lines!(c);
        }
    }
    root.present()?;
    Ok(())
}

/// cyclictest's picture: wake-ups per 1 µs bucket, log count, up to the
/// last non-empty bucket.
pub fn wakeup_histogram(path: &Path, title: &str, bins: &[u64]) -> Result<(), Failure> {
    draw_wakeup_histogram(path, title, bins).map_err(Failure::draw(path))
}

fn draw_wakeup_histogram(
    path: &Path,
    title: &str,
    bins: &[u64],
) -> Result<(), Box<dyn std::error::Error>> {
    let last = bins
        .iter()
        .rposition(|n| *n > 0)
        .ok_or("no wake-up recorded")?;
    let top = bins.iter().copied().max().unwrap_or(1) as f64;
    let root = super::canvas::canvas(path, (1100, 500));
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (0.8..(last + 2) as f64 * 1.2).log_scale(),
            (0.8..top * 2.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("wake-up latency (µs, 1 µs buckets; log scale)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_desc("wake-ups")
        .y_label_formatter(&|v| format!("{v:.0}"))
        .draw()?;
    let color = RGBColor(31, 119, 180);
    chart.draw_series(
        bins[..=last]
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(us, n)| {
                Rectangle::new(
                    [((us as f64).max(0.8), 0.8), (us as f64 + 1.0, *n as f64)],
                    color.filled(),
                )
            }),
    )?;
    root.present()?;
    Ok(())
}
