//! The live plots' points, with no drawing: a trace thinned to what a
//! terminal column shows (its spikes kept), and the axes' bounds.

use crate::watch::stats::TracePoint;

/// `value` of the trace as the lowest and highest point of each of
/// `columns` slices, in time order: the plot keeps its spikes with a few
/// points per column.
pub fn envelope(
    trace: &[TracePoint],
    columns: usize,
    value: fn(&TracePoint) -> f64,
) -> Vec<(f64, f64)> {
    let per = trace.len().div_ceil(columns.max(1)).max(1);
    let mut out = Vec::with_capacity(2 * columns);
    for slice in trace.chunks(per) {
        let at = |p: &TracePoint| (p.t, value(p));
        let lo = slice.iter().map(at).min_by(|a, b| a.1.total_cmp(&b.1));
        let hi = slice.iter().map(at).max_by(|a, b| a.1.total_cmp(&b.1));
        if let (Some(lo), Some(hi)) = (lo, hi) {
            let (a, b) = if lo.0 <= hi.0 { (lo, hi) } else { (hi, lo) };
            out.push(a);
            if b != a {
                out.push(b);
            }
        }
    }
    out
}

/// The trace's first and last time, or (0, 1) for fewer than two times.
pub fn time_span(trace: &[TracePoint]) -> (f64, f64) {
    match (trace.first(), trace.last()) {
        (Some(a), Some(b)) if b.t > a.t => (a.t, b.t),
        _ => (0.0, 1.0),
    }
}

/// The finite values of `series`, padded by 5 % (±1 around a flat line,
/// −1..1 with none): the value axis.
pub fn value_range(series: &[&[(f64, f64)]]) -> (f64, f64) {
    let (lo, hi) = series
        .iter()
        .flat_map(|s| s.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo.is_finite() && hi > lo {
        let pad = (hi - lo) * 0.05;
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plot_envelope_keeps_spikes_with_two_points_a_column() {
        let trace: Vec<TracePoint> = (0..1000)
            .map(|i| TracePoint {
                t: i as f64 * 0.01,
                y: if i == 537 { 9.0 } else { 0.0 },
                yr: 0.0,
                u: -(i as f64),
            })
            .collect();
        let y = envelope(&trace, 50, |p| p.y);
        assert!(y.len() <= 100, "{}", y.len());
        assert!(y.contains(&(5.37, 9.0)), "the spike is kept");
        assert!(y.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        let u = envelope(&trace, 50, |p| p.u);
        assert_eq!((u[0], *u.last().unwrap()), ((0.0, 0.0), (9.99, -999.0)));
    }

    #[test]
    fn the_value_axis_pads_a_range_and_widens_a_flat_line() {
        assert_eq!(value_range(&[&[(0.0, 0.0), (1.0, 10.0)]]), (-0.5, 10.5));
        assert_eq!(value_range(&[&[(0.0, 2.0), (1.0, f64::NAN)]]), (1.0, 3.0));
        assert_eq!(value_range(&[]), (-1.0, 1.0));
        assert_eq!(time_span(&[]), (0.0, 1.0));
    }
}
