//! Comparisons of runs that cannot pass by accident.
//!
//! `f64::max` returns the other operand when one is NaN, so a fold of
//! `f64::max` over a series with a NaN in it gives the largest
//! of the numbers around the NaN, and a zip of two series of different
//! lengths compares only the shorter's rows. Either makes a broken run look
//! like a good one. Here a NaN is a difference and so are lengths:
//!
//! - [`nan_max`], the fold of a maximum that is NaN as soon as one value is
//!   (`fold(0.0, nan_max)` where folding `f64::max` would skip it);
//! - [`Difference`], one series against another it should equal row for
//!   row: how many rows each has, where each first holds a NaN, and the
//!   largest |a − b| over the rows both have. [`Difference::is_same`] is
//!   what "bit for bit" means: every row of both there and equal.
//!
//! ```
//! use flexjoint_control::compare::{nan_max, Difference};
//!
//! assert!([0.5, f64::NAN, 2.0].into_iter().fold(0.0, nan_max).is_nan());
//! assert!(Difference::of([1.0, 2.0], [1.0, 2.0]).is_same());
//! // The first rows equal, the run stopped early: not the same run.
//! let short = Difference::of([1.0], [1.0, 2.0]);
//! assert_eq!((short.max_abs_diff, short.is_same()), (0.0, false));
//! let nan = Difference::of([1.0, f64::NAN], [1.0, 2.0]);
//! assert_eq!(nan.first_nan, Some(1));
//! assert!(nan.max_abs_diff.is_nan() && !nan.is_same());
//! ```

use serde::{Deserialize, Deserializer, Serialize};

/// The larger of `a` and `b`, NaN if either is: the fold of a maximum
/// that a NaN cannot fall out of (`f64::max` returns the other operand).
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// How far a series `a` is from a series `b` it should equal row for row
/// (the loop's y against the offline run's, say).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Difference {
    /// Rows in `a`.
    pub rows: u64,
    /// Rows in `b`, the series `a` is set against.
    pub against_rows: u64,
    /// The largest |a_k − b_k| over the rows both have (0 for none): NaN
    /// when either is NaN on one of them, ∞ when one is infinite.
    pub max_abs_diff: f64,
    /// The first row where `a` is NaN, if any.
    #[serde(deserialize_with = "required")]
    pub first_nan: Option<u64>,
    /// The first row where `b` is NaN, if any.
    #[serde(deserialize_with = "required")]
    pub against_first_nan: Option<u64>,
}

/// An `Option` whose key must be there (`null` for none), as in every
/// JSON document of the project: serde would take a missing key for `None`.
fn required<'de, D: Deserializer<'de>>(d: D) -> Result<Option<u64>, D::Error> {
    Option::<u64>::deserialize(d)
}

impl Difference {
    /// `a` against `b`, every row of each read.
    pub fn of(a: impl IntoIterator<Item = f64>, b: impl IntoIterator<Item = f64>) -> Self {
        let (mut a, mut b) = (a.into_iter(), b.into_iter());
        let mut d = Self {
            rows: 0,
            against_rows: 0,
            max_abs_diff: 0.0,
            first_nan: None,
            against_first_nan: None,
        };
        let count = |v: Option<f64>, rows: &mut u64, first_nan: &mut Option<u64>| {
            if let Some(v) = v {
                if v.is_nan() && first_nan.is_none() {
                    *first_nan = Some(*rows);
                }
                *rows += 1;
            }
            v
        };
        loop {
            let x = count(a.next(), &mut d.rows, &mut d.first_nan);
            let y = count(b.next(), &mut d.against_rows, &mut d.against_first_nan);
            match (x, y) {
                (Some(x), Some(y)) => d.max_abs_diff = nan_max(d.max_abs_diff, (x - y).abs()),
                (None, None) => return d,
                _ => {}
            }
        }
    }

    /// Every row of both there and equal: no row missing on either side,
    /// no NaN, no difference. The only case "bit for bit" may be said of
    /// (0.0 and −0.0 count as equal).
    pub fn is_same(&self) -> bool {
        self.rows == self.against_rows && self.max_abs_diff == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_anywhere_makes_the_maximum_nan_whatever_its_place() {
        for at in 0..3 {
            let mut v = [0.5, 1.0, 2.0];
            v[at] = f64::NAN;
            assert!(v.into_iter().fold(0.0, nan_max).is_nan(), "NaN at {at}");
            // What it replaces: f64::max steps over the NaN.
            assert!(
                !v.into_iter().fold(0.0_f64, f64::max).is_nan(),
                "NaN at {at}"
            );
        }
        assert_eq!([0.5, 2.0, 1.0].into_iter().fold(0.0, nan_max), 2.0);
        assert_eq!([].into_iter().fold(0.0, nan_max), 0.0);
        assert_eq!(nan_max(f64::INFINITY, 1.0), f64::INFINITY);
    }

    #[test]
    fn equal_series_are_the_same_and_a_changed_row_is_its_difference() {
        let a = [0.0, 1.0, -2.0, 3.5];
        let same = Difference::of(a, a);
        assert!(same.is_same(), "{same:?}");
        assert_eq!((same.rows, same.against_rows), (4, 4));
        assert_eq!((same.first_nan, same.against_first_nan), (None, None));
        assert!(Difference::of([0.0], [-0.0]).is_same());
        assert!(Difference::of([], []).is_same());
        let mut b = a;
        b[2] = -2.25;
        let d = Difference::of(a, b);
        assert_eq!(d.max_abs_diff, 0.25);
        assert!(!d.is_same());
    }

    #[test]
    fn a_nan_in_either_series_is_a_difference_with_its_row() {
        let a = [0.0, 1.0, 2.0, 3.0];
        let mut b = a;
        b[2] = f64::NAN;
        b[3] = f64::NAN;
        let d = Difference::of(b, a);
        assert!(d.max_abs_diff.is_nan(), "{d:?}");
        assert_eq!((d.first_nan, d.against_first_nan), (Some(2), None));
        assert!(!d.is_same());
        let d = Difference::of(a, b);
        assert_eq!((d.first_nan, d.against_first_nan), (None, Some(2)));
        assert!(!d.is_same());
        // NaN on both sides at the same row is no agreement either.
        let d = Difference::of(b, b);
        assert_eq!((d.first_nan, d.against_first_nan), (Some(2), Some(2)));
        assert!(!d.is_same());
        // Infinite against finite: an infinite difference.
        let d = Difference::of([f64::INFINITY], [1.0]);
        assert_eq!(d.max_abs_diff, f64::INFINITY);
        assert!(!d.is_same());
    }

    #[test]
    fn a_short_series_is_a_difference_though_its_rows_agree() {
        let whole = [0.0, 1.0, 2.0, 3.0];
        let short = Difference::of(whole[..3].iter().copied(), whole);
        assert_eq!((short.rows, short.against_rows), (3, 4));
        assert_eq!(short.max_abs_diff, 0.0, "the rows both have agree");
        assert!(!short.is_same());
        let long = Difference::of(whole, whole[..1].iter().copied());
        assert_eq!((long.rows, long.against_rows), (4, 1));
        assert!(!long.is_same());
        // A NaN past the other's end is counted, though no row compares it.
        let d = Difference::of([1.0, f64::NAN], [1.0]);
        assert_eq!((d.first_nan, d.max_abs_diff), (Some(1), 0.0));
        assert!(!d.is_same());
        assert!(!Difference::of([], [1.0]).is_same());
    }
}
