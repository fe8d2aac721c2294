//! The one quantile of a set of values this project prints or judges: of
//! runs (`bench robust`'s plants, `bench tune`'s sets), of rounds
//! (`bench jitter --vs-cyclictest`'s medians) and of samples a run counted
//! (`bench chaos`'s recoveries). The latency legs' percentiles are their
//! HdrHistograms' own and are not this.
//!
//! **Nearest rank**: the `q` quantile of `n` sorted values is the value of
//! rank `⌈q·n⌉` (1-based, at least 1), so it is always one of the values,
//! never an interpolation between two; the median of an even count is
//! the lower of the middle two. Only finite values count: a NaN or an
//! infinity is a diverged run, reported as such, not a large figure.
//!
//! ```
//! use flexjoint_control::quantile::{median, of};
//!
//! assert_eq!(median([3.0, 1.0, 2.0]), Some(2.0));
//! assert_eq!(median([1.0, 2.0]), Some(1.0), "one of the values: the lower middle");
//! assert_eq!(of([4.0, f64::NAN, 1.0, 2.0, 3.0], 0.95), Some(4.0));
//! assert_eq!(of([f64::NAN], 0.5), None, "no finite value, no quantile");
//! ```

/// The nearest-rank `q` quantile (`q` in [0, 1]) of sorted, non-empty values.
///
/// # Panics
/// On an empty slice: callers hold a non-empty sorted set ([`of`] does not).
pub fn nearest_rank(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1]
}

/// The finite values, sorted: what a quantile is taken over.
pub fn sorted_finite(values: impl IntoIterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    v
}

/// The nearest-rank `q` quantile of the finite values, if there is one.
pub fn of(values: impl IntoIterator<Item = f64>, q: f64) -> Option<f64> {
    let v = sorted_finite(values);
    (!v.is_empty()).then(|| nearest_rank(&v, q))
}

/// The nearest-rank median of the finite values, if there is one.
pub fn median(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    of(values, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_are_one_based_and_rounded_up() {
        let v: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(nearest_rank(&v, 0.0), 1.0);
        assert_eq!(nearest_rank(&v, 0.05), 1.0);
        assert_eq!(nearest_rank(&v, 0.051), 2.0);
        assert_eq!(nearest_rank(&v, 0.5), 10.0);
        assert_eq!(nearest_rank(&v, 0.95), 19.0);
        assert_eq!(nearest_rank(&v, 0.99), 20.0);
        assert_eq!(nearest_rank(&v, 1.0), 20.0);
    }

    #[test]
    fn two_values_have_the_lower_as_median_and_infinities_are_left_out() {
        assert_eq!(median([2.0, 1.0]), Some(1.0));
        assert_eq!(median([f64::INFINITY, 5.0, f64::NEG_INFINITY]), Some(5.0));
        assert_eq!(median(std::iter::empty()), None);
    }
}
