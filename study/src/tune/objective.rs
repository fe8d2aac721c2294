//! What a tuner minimises over a set of plants, and a set's figures.
//!
//! The per-plant [`Cost`] (tracking RMS + w · steady TV + saturation) is
//! the one of `flexjoint_control::robust`; over the set it becomes a risk measure
//! that refuses to trade safety for the mean:
//!
//! ```text
//! J = mean(c) + β · CVaR_α(c) + w_tail · Q_q(steady TV) + P · (diverged + saturated-bound)
//!     + P_tail · max(0, Q_q(steady TV) / Q_q,start − 1)
//! ```
//!
//! the mean and the CVaR (the mean of the worst α share) of the cost of
//! the sampled plants (the nominal one and the Monte Carlo) that neither
//! diverged nor sat at the torque limit, the q-th quantile of their steady
//! TV (the chattering tail, which a mean hides), and a penalty P per
//! failed plant of the whole set, the box's corners and edges included,
//! larger than any J of a set without one. So an iterate with one failed plant is worse than every iterate
//! with none, and among failing iterates fewer failures are better.
//! The last term holds the tail to the start's on the same plants, as
//! the verdict does: a weight alone let the search buy tracking with
//! chattering (an observer 400× faster tracked 397 of 400 held-out
//! plants with a TV p95 of 426 N·m/s against the paper's 272).
//!
//! An iterate is run on the set a chunk at a time, the box's corners
//! first; once a chunk holds a plant failed that the start holds, the
//! rest is not run (early rejection, [`crate::population`]): its J is the
//! same formula over the plants run, still above P. A failure the start
//! shares does not stop the set: it costs P_s, about an untracked plant,
//! and a J over the first chunks alone would be compared with J's over
//! whole sets (before issue 41 it stopped the set too, and a law whose
//! design failed in the corners was tuned on the corners alone). Chunks
//! are fixed in size and reduced in index order, so the result does not
//! depend on the thread count.

use flexjoint_control::robust::{quantiles, Cost, Outcome, Quantiles, RunClass};
use serde::{Deserialize, Serialize};

use crate::population::failed;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objective {
    /// The per-plant cost.
    pub plant: Cost,
    /// α: the share of the worst plants the CVaR is the mean of.
    pub cvar_share: f64,
    /// β.
    pub cvar_weight: f64,
    /// q: the quantile of the steady TV that is the chattering tail.
    pub tail_quantile: f64,
    /// w_tail, rad per N·m/s.
    pub tail_weight: f64,
    /// P, per diverged or saturated-bound plant that the start holds.
    pub failure_penalty: f64,
    /// Per plant that the start fails on too: a failure, but no loss
    /// against the start (the paper's gains diverge on 28 of the ±50 %
    /// box's 256 corners and edges); of the order of an untracked plant's
    /// cost, so that the search still avoids it.
    pub shared_failure_penalty: f64,
    /// P_tail, per unit of the chattering tail's excess over the start's
    /// (100: 1 % over costs about one untracked plant).
    pub tail_excess_penalty: f64,
}

/// What J needs to know of a set besides its outcomes.
#[derive(Clone, Debug, PartialEq)]
pub struct Roles {
    /// The first plants (the box) count only as failures or not.
    pub constraint_only: usize,
    /// The plants the starting gains fail on, by index.
    pub start_fails: Vec<bool>,
    /// The start's chattering tail on the set (∞: none to keep to).
    pub start_tail: f64,
}

impl Default for Roles {
    fn default() -> Self {
        Self {
            constraint_only: 0,
            start_fails: Vec::new(),
            start_tail: f64::INFINITY,
        }
    }
}

impl Default for Objective {
    fn default() -> Self {
        Self {
            plant: Cost::default(),
            cvar_share: 0.1,
            cvar_weight: 1.0,
            tail_quantile: 0.95,
            tail_weight: 1e-3,
            failure_penalty: 100.0,
            shared_failure_penalty: 1.0,
            tail_excess_penalty: 100.0,
        }
    }
}

/// The terms of J over the plants that held.
struct Terms {
    mean: f64,
    cvar: f64,
    tail: f64,
}

impl Objective {
    /// The roles of a set whose first `constraint_only` plants are the box,
    /// from the start's outcomes on it.
    pub fn roles(&self, constraint_only: usize, start: &[Outcome]) -> Roles {
        Roles {
            constraint_only,
            start_fails: start.iter().map(failed).collect(),
            start_tail: self
                .terms(start, constraint_only)
                .map_or(f64::INFINITY, |t| t.tail),
        }
    }

    /// The mean, CVaR and tail over the plants past the box (over the box's
    /// when none past it was run) that did not fail; `None` if all failed.
    fn terms(&self, outcomes: &[Outcome], constraint_only: usize) -> Option<Terms> {
        let sample = outcomes.get(constraint_only..).filter(|s| !s.is_empty());
        let ok: Vec<&Outcome> = sample
            .unwrap_or(outcomes)
            .iter()
            .filter(|o| !failed(o))
            .collect();
        if ok.is_empty() {
            return None;
        }
        let mut costs: Vec<f64> = ok.iter().map(|o| self.plant.of(o)).collect();
        let mean = costs.iter().sum::<f64>() / costs.len() as f64;
        costs.sort_by(|a, b| b.total_cmp(a));
        let worst = ((self.cvar_share * costs.len() as f64).ceil() as usize).clamp(1, costs.len());
        let cvar = costs[..worst].iter().sum::<f64>() / worst as f64;
        // 0 of an empty set: no plant held, no chattering.
        let tail =
            flexjoint_control::quantile::of(ok.iter().map(|o| o.tv_steady), self.tail_quantile)
                .unwrap_or(0.0);
        Some(Terms { mean, cvar, tail })
    }

    /// J over the outcomes run (all of a set, or its first chunks), of
    /// which the first `constraint_only` (the box) count only as failures
    /// or not: the mean, the CVaR and the tail are over the rest, a sample
    /// of the plants to expect. (Over the box they would be over corners,
    /// where every constant is off by the whole spread at once; a mean
    /// there rewards gains for the corners, not for the plants a user
    /// has.) An iterate rejected inside the box has them over the box's
    /// plants run, so that among rejected iterates the better still wins.
    pub fn of(&self, outcomes: &[Outcome], roles: &Roles) -> f64 {
        let penalty: f64 = outcomes
            .iter()
            .enumerate()
            .filter(|(_, o)| failed(o))
            .map(|(i, _)| {
                if roles.start_fails.get(i) == Some(&true) {
                    self.shared_failure_penalty
                } else {
                    self.failure_penalty
                }
            })
            .sum();
        // Nothing held: worse than any set where something did.
        let Some(t) = self.terms(outcomes, roles.constraint_only) else {
            return penalty + self.failure_penalty;
        };
        let excess = if roles.start_tail > 0.0 {
            (t.tail / roles.start_tail - 1.0).max(0.0)
        } else {
            0.0
        };
        t.mean
            + self.cvar_weight * t.cvar
            + self.tail_weight * t.tail
            + self.tail_excess_penalty * excess
            + penalty
    }

    /// Every weight finite and ≥ 0, the shares in (0, 1]; the flag named.
    pub fn check(&self) -> Result<(), (&'static str, f64, &'static str)> {
        let weights = [
            ("--w", self.plant.w),
            ("--saturation-weight", self.plant.saturation_weight),
            ("--saturation-allowed", self.plant.saturation_allowed),
            ("--cvar-weight", self.cvar_weight),
            ("--tail-weight", self.tail_weight),
            ("--failure-penalty", self.failure_penalty),
            ("--shared-failure-penalty", self.shared_failure_penalty),
            ("--tail-excess-penalty", self.tail_excess_penalty),
        ];
        for (flag, v) in weights {
            if !(v.is_finite() && v >= 0.0) {
                return Err((flag, v, "must be ≥ 0"));
            }
        }
        for (flag, v) in [
            ("--cvar", self.cvar_share),
            ("--tail-quantile", self.tail_quantile),
        ] {
            if !(v > 0.0 && v <= 1.0) {
                return Err((flag, v, "must be in (0, 1]"));
            }
        }
        Ok(())
    }
}

/// A set's figures under one configuration: what the verdict compares.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetFigures {
    /// J over the whole set.
    pub cost: f64,
    pub plants: u64,
    pub tracked: u64,
    pub untracked: u64,
    pub saturated_bound: u64,
    pub diverged: u64,
    /// RMS of y − yr after settle (rad), over the plants not diverged.
    pub track_rms: Option<Quantiles>,
    /// Steady TV of u (N·m/s), over the plants not diverged.
    pub tv_steady: Option<Quantiles>,
}

impl SetFigures {
    pub fn of(outcomes: &[Outcome], roles: &Roles, objective: &Objective) -> Self {
        let count = |v: RunClass| outcomes.iter().filter(|o| o.class == v).count() as u64;
        let held = || outcomes.iter().filter(|o| o.class != RunClass::Diverged);
        Self {
            cost: objective.of(outcomes, roles),
            plants: outcomes.len() as u64,
            tracked: count(RunClass::Tracked),
            untracked: count(RunClass::Untracked),
            saturated_bound: count(RunClass::SaturatedBound),
            diverged: count(RunClass::Diverged),
            track_rms: quantiles(held().map(|o| o.track_rms).collect()),
            tv_steady: quantiles(held().map(|o| o.tv_steady).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn outcome(class: RunClass, rms: f64, tv: f64) -> Outcome {
        Outcome {
            class,
            track_rms: rms,
            track_max: rms * 2.0,
            tv_transient: 100.0,
            tv_steady: tv,
            saturated_steady: 0.0,
            saturated: 0.0,
            observer_link_max: 0.01,
        }
    }

    fn plain() -> Objective {
        Objective {
            plant: Cost {
                w: 0.0,
                saturation_weight: 0.0,
                saturation_allowed: 0.0,
            },
            cvar_weight: 0.0,
            tail_weight: 0.0,
            ..Objective::default()
        }
    }

    #[test]
    fn the_cvar_is_the_mean_of_the_worst_share_and_the_tail_a_quantile() {
        let set: Vec<Outcome> = (1..=20)
            .map(|i| outcome(RunClass::Tracked, f64::from(i) / 100.0, f64::from(i)))
            .collect();
        let mean = 0.105;
        assert!((plain().of(&set, &Roles::default()) - mean).abs() < 1e-12);
        // The worst 10 % of 20 plants: RMS 0.20 and 0.19.
        let cvar = Objective {
            cvar_weight: 1.0,
            ..plain()
        };
        assert!((cvar.of(&set, &Roles::default()) - (mean + 0.195)).abs() < 1e-12);
        // The 95th percentile of TV 1..20 is the 19th.
        let tail = Objective {
            tail_weight: 1e-3,
            ..plain()
        };
        assert!((tail.of(&set, &Roles::default()) - (mean + 0.019)).abs() < 1e-12);
    }

    #[test]
    fn one_failed_plant_costs_more_than_any_set_without_one() {
        let o = Objective::default();
        let awful: Vec<Outcome> = (0..10)
            .map(|_| outcome(RunClass::Untracked, 2.5, 500.0))
            .collect();
        let mut one_failed = vec![outcome(RunClass::Tracked, 0.01, 5.0); 9];
        one_failed.push(outcome(RunClass::SaturatedBound, 0.01, 5.0));
        assert!(
            o.of(&one_failed, &Roles::default()) > o.of(&awful, &Roles::default()),
            "saturated-bound is a failure"
        );
        let mut two = one_failed.clone();
        two[0] = Outcome::diverged();
        assert!(
            o.of(&two, &Roles::default()) > o.of(&one_failed, &Roles::default()),
            "fewer failures are better"
        );
        assert!(
            o.of(&[Outcome::diverged()], &Roles::default()) > o.of(&two[..2], &Roles::default())
        );
        assert!(o.of(&awful, &Roles::default()).is_finite());
    }

    #[test]
    fn the_box_counts_only_by_its_failures_unless_nothing_past_it_was_run() {
        let o = plain();
        let corners = vec![outcome(RunClass::Untracked, 2.0, 400.0); 4];
        let sample = vec![outcome(RunClass::Tracked, 0.1, 10.0); 4];
        let set = [corners.clone(), sample].concat();
        let boxed = Roles {
            constraint_only: 4,
            ..Roles::default()
        };
        assert!(
            (o.of(&set, &boxed) - 0.1).abs() < 1e-12,
            "the corners' RMS left out"
        );
        assert!((o.of(&set, &Roles::default()) - 1.05).abs() < 1e-12);
        let mut failing = set.clone();
        failing[1] = Outcome::diverged();
        assert!((o.of(&failing, &boxed) - (0.1 + o.failure_penalty)).abs() < 1e-9);
        // Rejected inside the box: the box's plants run are the terms.
        assert!((o.of(&corners, &boxed) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_failure_the_start_shares_costs_the_shared_penalty_only() {
        let o = Objective::default();
        let mut set = vec![outcome(RunClass::Tracked, 0.1, 10.0); 4];
        set[0] = Outcome::diverged();
        let start = [
            Outcome::diverged(),
            set[1].clone(),
            set[2].clone(),
            set[3].clone(),
        ];
        let shared = o.roles(0, &start);
        let new = o.roles(0, &set[1..]);
        let held = o.of(&set[1..], &Roles::default());
        assert!((o.of(&set, &shared) - (held + o.shared_failure_penalty)).abs() < 1e-9);
        assert!((o.of(&set, &new) - (held + o.failure_penalty)).abs() < 1e-9);
        // A new failure is worse than many shared ones.
        let mut many = vec![Outcome::diverged(); 30];
        many.push(outcome(RunClass::Tracked, 0.1, 10.0));
        let all_shared = o.roles(0, &many);
        assert!(o.of(&set, &new) > o.of(&many, &all_shared));
    }

    #[test]
    fn a_chattering_tail_above_the_start_s_costs_its_excess_and_below_it_nothing() {
        let o = plain();
        let start: Vec<Outcome> = (1..=20)
            .map(|i| outcome(RunClass::Tracked, 0.1, f64::from(i) * 10.0))
            .collect();
        // The start's p95 TV past the box (2 plants): the 18th of 30..200.
        let roles = o.roles(2, &start);
        assert_eq!(roles.start_tail, 200.0);
        let calmer: Vec<Outcome> = start
            .iter()
            .map(|s| outcome(RunClass::Tracked, 0.1, s.tv_steady / 2.0))
            .collect();
        assert!((o.of(&calmer, &roles) - 0.1).abs() < 1e-12);
        // 10 % above the start's tail costs P_tail · 0.1.
        let louder: Vec<Outcome> = start
            .iter()
            .map(|s| outcome(RunClass::Tracked, 0.1, s.tv_steady * 1.1))
            .collect();
        let want = 0.1 + o.tail_excess_penalty * 0.1;
        assert!((o.of(&louder, &roles) - want).abs() < 1e-9);
        // The box's chattering is not the tail's.
        let mut loud_box = calmer.clone();
        loud_box[0] = outcome(RunClass::Tracked, 0.1, 1e4);
        assert!((o.of(&loud_box, &roles) - 0.1).abs() < 1e-12);
        assert_eq!(Roles::default().start_tail, f64::INFINITY);
    }

    #[test]
    fn the_figures_count_each_verdict_and_leave_the_diverged_out_of_the_quantiles() {
        let set = [
            outcome(RunClass::Tracked, 0.1, 10.0),
            outcome(RunClass::Untracked, 0.5, 30.0),
            outcome(RunClass::SaturatedBound, 0.3, 20.0),
            Outcome::diverged(),
        ];
        let f = SetFigures::of(&set, &Roles::default(), &Objective::default());
        assert_eq!(
            (
                f.tracked,
                f.untracked,
                f.saturated_bound,
                f.diverged,
                f.plants
            ),
            (1, 1, 1, 1, 4)
        );
        assert_eq!(f.track_rms.unwrap().max, 0.5);
        assert_eq!(f.tv_steady.unwrap().p50, 20.0);
    }
}
