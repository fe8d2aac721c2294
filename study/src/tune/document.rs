//! `tune.json`: the search, the gains, the start beside the tuned gains on
//! each set, and the verdict.

use std::borrow::Cow;

use serde::{Deserialize, Serialize};

use super::dominance::Dominance;
use super::objective::{Objective, Roles, SetFigures};
use super::plants::BoxPoints;
use super::screen::Reach;
use crate::Spread;
use flexjoint_control::law::LawKind;
use flexjoint_control::robust::Outcome;

/// `tune.json`.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Tuned {
    pub schema_version: u32,
    pub gains: Vec<TunedGain>,
    pub objective: Objective,
    pub axes: Vec<Spread>,
    #[serde(rename = "box")]
    pub box_points: BoxPoints,
    pub seed: u64,
    pub held_out_seed: u64,
    /// Plants in the training set (box, nominal, Monte Carlo) and held out.
    pub training_plants: u64,
    pub held_out_plants: u64,
    /// Random starts screened, where they were drawn, and the cost of the
    /// one Nelder-Mead began from.
    pub screened: u64,
    pub screen_reach: Reach,
    pub searched_from_cost: f64,
    /// The law tuned.
    pub law: LawKind,
    /// Nelder-Mead's iterations in all, and how often it began again after
    /// converging with budget left (from its best point, or once that
    /// ended where it began, from the next best screened point).
    pub iterations: u64,
    pub restarts: u64,
    /// The plant runs the search might make, and those it made (the last
    /// iteration's runs past the budget included; fewer when every
    /// screened point has been a start), and its wall time.
    pub budget: u64,
    pub runs: u64,
    pub search_s: f64,
    /// Best training cost after each iteration.
    pub history: Vec<f64>,
    /// The starting and the tuned gains on the nominal plant, the training
    /// set and the held-out set.
    pub compare: Vec<Compared>,
    pub dominance: Dominance,
    /// Where the tuned configuration was written: `tuned.toml`, or
    /// `dominated.toml` when it does not dominate and --accept-worse was
    /// not given.
    pub toml: String,
}

flexjoint_report::document!(Tuned, "bench tune's tune.json", 4);

#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct TunedGain {
    pub name: Cow<'static, str>,
    /// The base's value (clamped into the bounds): the baseline.
    pub start: f64,
    /// The screened point Nelder-Mead began from.
    pub searched_from: f64,
    pub tuned: f64,
    pub lo: f64,
    pub hi: f64,
}

#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Compared {
    pub gains: Cow<'static, str>,
    pub nominal: SetFigures,
    pub training: SetFigures,
    pub held_out: SetFigures,
}

impl Compared {
    pub const START: &'static str = "start";
    pub const TUNED: &'static str = "tuned";
}

/// The roles of the sets a gain set is judged on, in full (no early
/// rejection).
pub(super) struct Sets<'a> {
    pub training: &'a Roles,
    pub held_out: &'a Roles,
    pub objective: &'a Objective,
}

impl Sets<'_> {
    /// A gain set's figures from its runs on the nominal plant, the
    /// training set and the held-out set.
    pub fn compared(&self, name: &'static str, runs: &[Vec<Outcome>; 3]) -> Compared {
        let on = |o: &[Outcome], roles| SetFigures::of(o, roles, self.objective);
        Compared {
            gains: Cow::Borrowed(name),
            nominal: on(&runs[0], &Roles::default()),
            training: on(&runs[1], self.training),
            held_out: on(&runs[2], self.held_out),
        }
    }
}
