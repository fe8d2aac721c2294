//! Whether tuned gains may replace the gains they started from, judged on
//! the held-out set: they must never lose where the start holds.
//!
//! The tuned gains dominate the start when, on the same plants, they have
//! no more diverged and no more saturated-bound plants, a chattering tail
//! (the 95th percentile of the steady TV) no higher, and better tracking:
//! more plants tracked, or as many with a lower median RMS. The TV tail is
//! a condition of its own, not only a term of the cost, because gains that
//! track better by chattering on a tail of plants wear a real gearbox out;
//! that is what the gains tuned on ±20 % did at ±50 % (issue 27).

use serde::{Deserialize, Serialize};

use super::objective::SetFigures;

/// The verdict, and each condition that failed in words.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dominance {
    pub dominates: bool,
    pub lost: Vec<String>,
}

impl Dominance {
    pub fn of(tuned: &SetFigures, start: &SetFigures) -> Self {
        let mut lost = Vec::new();
        let mut no_more = |what: &str, t: u64, s: u64| {
            if t > s {
                lost.push(format!("{what} {t} > the start's {s}"));
            }
        };
        no_more("diverged", tuned.diverged, start.diverged);
        no_more(
            "saturated-bound",
            tuned.saturated_bound,
            start.saturated_bound,
        );
        let p95 = |f: &SetFigures| f.tv_steady.map(|q| q.p95);
        if let (Some(t), Some(s)) = (p95(tuned), p95(start)) {
            if t > s {
                lost.push(format!("steady-TV p95 {t:.1} N·m/s > the start's {s:.1}"));
            }
        }
        let p50 = |f: &SetFigures| f.track_rms.map_or(f64::INFINITY, |q| q.p50);
        let better = tuned.tracked > start.tracked
            || (tuned.tracked == start.tracked && p50(tuned) < p50(start));
        if !better {
            lost.push(format!(
                "tracked {} (RMS p50 {:.4}) is not better than the start's {} ({:.4})",
                tuned.tracked,
                p50(tuned),
                start.tracked,
                p50(start)
            ));
        }
        Self {
            dominates: lost.is_empty(),
            lost,
        }
    }

    /// The one line `bench tune` ends with.
    pub fn line(&self) -> String {
        if self.dominates {
            "the tuned gains dominate the start on the held-out set: never more diverged or saturated-bound plants, no higher chattering tail, better tracking".into()
        } else {
            format!(
                "the tuned gains do NOT dominate the start on the held-out set: {}",
                self.lost.join("; ")
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexjoint_control::robust::Quantiles;

    fn q(p50: f64, p95: f64) -> Option<Quantiles> {
        Some(Quantiles {
            p5: p50 / 2.0,
            p50,
            p95,
            max: p95 * 2.0,
        })
    }

    fn figures(tracked: u64, sat: u64, div: u64, rms_p50: f64, tv_p95: f64) -> SetFigures {
        SetFigures {
            cost: 0.0,
            plants: 400,
            tracked,
            untracked: 400 - tracked - sat - div,
            saturated_bound: sat,
            diverged: div,
            track_rms: q(rms_p50, rms_p50 * 3.0),
            tv_steady: q(20.0, tv_p95),
        }
    }

    #[test]
    fn better_tracking_with_no_new_failure_and_no_higher_tail_dominates() {
        let start = figures(79, 0, 0, 0.6, 209.0);
        let d = Dominance::of(&figures(300, 0, 0, 0.1, 150.0), &start);
        assert!(d.dominates, "{d:?}");
        assert!(d.line().contains("dominate the start"));
        // As many tracked with a lower median is better too.
        assert!(Dominance::of(&figures(79, 0, 0, 0.5, 209.0), &start).dominates);
    }

    #[test]
    fn each_loss_is_named_even_when_the_tracking_is_far_better() {
        let start = figures(79, 0, 0, 0.6, 209.0);
        // Today's ±20 % gains at ±50 %: 275 tracked, 32 diverged, 11 saturated-bound, TV p95 431.
        let d = Dominance::of(&figures(275, 11, 32, 0.16, 431.0), &start);
        assert!(!d.dominates);
        assert_eq!(d.lost.len(), 3, "{:?}", d.lost);
        assert_eq!(d.lost[0], "diverged 32 > the start's 0");
        assert_eq!(d.lost[1], "saturated-bound 11 > the start's 0");
        assert!(
            d.lost[2].starts_with("steady-TV p95 431.0"),
            "{}",
            d.lost[2]
        );
        assert!(d.line().contains("do NOT dominate"));
        // One more diverged plant alone is enough.
        assert!(!Dominance::of(&figures(399, 0, 1, 0.01, 10.0), &start).dominates);
        // The same gains do not dominate themselves: nothing is better.
        let same = Dominance::of(&start, &start);
        assert_eq!(same.lost.len(), 1, "{:?}", same.lost);
        assert!(same.lost[0].starts_with("tracked 79"), "{:?}", same.lost);
        // Fewer tracked, whatever the median.
        assert!(!Dominance::of(&figures(78, 0, 0, 0.01, 100.0), &start).dominates);
    }
}
