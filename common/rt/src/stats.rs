//! Per-cycle timing: HdrHistograms allocated before the first cycle, their
//! summaries, and the HdrHistogram percentile-distribution (`.hgrm`) format.

use std::io::Write;

use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Highest value a latency histogram holds (ns): 60 s. Larger values are
/// clamped to it (and still counted).
pub const MAX_NS: u64 = 60_000_000_000;

/// A latency histogram in nanoseconds, 3 significant digits.
#[derive(Clone, Debug)]
pub struct LatencyHistogram {
    hist: Histogram<u64>,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    pub fn new() -> Self {
        Self::with_digits(3)
    }

    /// `digits` significant digits (1 to 5): `bench top` watches with 2,
    /// an eighth of the memory, so that merging ten times a second is cheap.
    pub fn with_digits(digits: u8) -> Self {
        Self {
            hist: Histogram::new_with_bounds(1, MAX_NS, digits).expect("valid histogram bounds"),
        }
    }

    /// Takes every value of `other` back out (a window's second leaving it).
    pub fn subtract(&mut self, other: &LatencyHistogram) {
        self.hist
            .subtract(&other.hist)
            .expect("other's values were added to this one");
    }

    /// Empties it, keeping its memory.
    pub fn reset(&mut self) {
        self.hist.reset();
    }

    /// Records one value; never allocates (values are clamped into range).
    #[inline(always)]
    pub fn record(&mut self, ns: u64) {
        self.hist.saturating_record(ns.clamp(1, MAX_NS));
    }

    pub fn len(&self) -> u64 {
        self.hist.len()
    }

    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    pub fn summary(&self) -> Summary {
        let h = &self.hist;
        if h.is_empty() {
            return Summary::default();
        }
        Summary {
            count: h.len(),
            min: h.min(),
            mean: h.mean(),
            p50: h.value_at_quantile(0.5),
            p90: h.value_at_quantile(0.9),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            p9999: h.value_at_quantile(0.9999),
            max: h.max(),
        }
    }

    /// Writes the percentile distribution in HdrHistogram's text format,
    /// values in microseconds (output value unit scaling ratio 1000).
    pub fn write_hgrm(&self, out: &mut impl Write) -> std::io::Result<()> {
        let h = &self.hist;
        writeln!(
            out,
            "{:>12} {:>14} {:>10} {:>14}\n",
            "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
        )?;
        if !h.is_empty() {
            let mut total = 0u64;
            for v in h.iter_quantiles(5) {
                total += v.count_since_last_iteration();
                let q = v.quantile_iterated_to();
                let inv = if q < 1.0 {
                    format!("{:14.2}", 1.0 / (1.0 - q))
                } else {
                    format!("{:>14}", "inf")
                };
                writeln!(
                    out,
                    "{:12.3} {:2.12} {:10} {}",
                    v.value_iterated_to() as f64 / 1000.0,
                    q,
                    total,
                    inv
                )?;
            }
        }
        let s = self.summary();
        writeln!(
            out,
            "#[Mean    = {:12.3}, StdDeviation   = {:12.3}]",
            s.mean / 1000.0,
            h.stdev() / 1000.0
        )?;
        writeln!(
            out,
            "#[Max     = {:12.3}, Total count    = {:12}]",
            s.max as f64 / 1000.0,
            s.count
        )?;
        writeln!(
            out,
            "#[Buckets = {:12}, SubBuckets     = {:12}]",
            h.buckets(),
            h.distinct_values()
        )?;
        Ok(())
    }

    /// (percentile, value ns) pairs for a percentile plot.
    pub fn percentile_curve(&self) -> Vec<(f64, u64)> {
        if self.hist.is_empty() {
            return Vec::new();
        }
        self.hist
            .iter_quantiles(5)
            .map(|v| (v.quantile_iterated_to(), v.value_iterated_to()))
            .collect()
    }

    /// Adds every value of `other` (same bounds, so it cannot fail).
    pub fn inner_add(&mut self, other: &LatencyHistogram) {
        self.hist
            .add(&other.hist)
            .expect("histograms share their bounds");
    }
}

/// The figures reported for one histogram (ns).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub count: u64,
    pub min: u64,
    pub mean: f64,
    pub p50: u64,
    pub p90: u64,
    pub p99: u64,
    pub p999: u64,
    pub p9999: u64,
    pub max: u64,
}

/// Parses the `.hgrm` text written by [`LatencyHistogram::write_hgrm`] back
/// into (percentile, value in ns) pairs.
pub fn parse_hgrm(text: &str) -> Vec<(f64, f64)> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let value: f64 = it.next()?.parse().ok()?;
            let q: f64 = it.next()?.parse().ok()?;
            Some((q, value * 1000.0))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_orders_percentiles_and_hgrm_round_trips() {
        let mut h = LatencyHistogram::new();
        for v in 1..=10_000u64 {
            h.record(v * 100);
        }
        h.record(u64::MAX); // clamped, still counted
        let s = h.summary();
        assert_eq!(s.count, 10_001);
        assert!(s.min <= s.p50 && s.p50 <= s.p90 && s.p90 <= s.p99 && s.p99 <= s.p999);
        assert!(s.p999 <= s.p9999 && s.p9999 <= s.max);
        assert!(
            (s.p50 as f64 - 500_000.0).abs() / 500_000.0 < 0.002,
            "{}",
            s.p50
        );
        let mut text = Vec::new();
        h.write_hgrm(&mut text).unwrap();
        let curve = parse_hgrm(std::str::from_utf8(&text).unwrap());
        assert!(curve.len() > 20);
        assert!(curve
            .windows(2)
            .all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1));
        let median = curve.iter().find(|(q, _)| *q >= 0.5).unwrap().1;
        assert!((median - 500_000.0).abs() / 500_000.0 < 0.01);
    }
}
