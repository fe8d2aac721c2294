//! Gains chosen by measurement, and kept only when they never lose where
//! the gains they started from hold. Nelder-Mead (argmin) on the
//! logarithms of the chosen gains, within their bounds, minimising a risk
//! measure ([`Objective`]: mean and CVaR of the per-plant cost, the
//! chattering tail, a hard penalty per diverged or saturated-bound plant)
//! over a training set that covers the box of plausible plants
//! ([`plants::training`]: the corners and edge midpoints of ±spread on
//! each axis, the nominal plant, a Monte Carlo). Judged on a held-out
//! Monte Carlo of another seed beside the starting gains ([`Dominance`]):
//! a result that does not dominate is kept as `dominated.toml`, unless
//! [`TuneOptions::accept_worse`]. Deterministic for a seed: the optimiser
//! is, and every set is evaluated in index order whatever the thread
//! count.
//!
//! [`run`] writes into its folder `tuned.toml` (the whole configuration,
//! for `--config`; `dominated.toml` instead when it does not dominate) and
//! `tune.json` ([`Tuned`]).

mod document;
pub mod dominance;
pub mod gains;
pub mod objective;
pub mod plants;
pub mod screen;
mod search;

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicU64;
use std::sync::Arc;

use flexjoint_control::config::Config;
use flexjoint_control::robust::Point;
use flexjoint_report::Document;

pub use document::{Compared, Tuned, TunedGain};
pub use dominance::Dominance;
pub use gains::{Bounded, Gain};
pub use objective::{Objective, Roles, SetFigures};
pub use plants::BoxPoints;
pub use screen::Reach;

use crate::population::{self, evaluate_set};
use crate::{Dist, Spread, StudyError, Watch};
use document::Sets;
use search::{with_gains, Problem, Start};

/// What to tune, on which plants, and how a result is judged.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneOptions {
    /// The start of the search, the baseline the result must dominate,
    /// and what is not tuned.
    pub base: Config,
    /// The gains to tune, within their bounds (each once, at least one).
    pub gains: Vec<Bounded>,
    /// The plant axes of the box and the Monte Carlo sets.
    pub axes: Vec<Spread>,
    pub box_points: BoxPoints,
    /// Monte Carlo plants in the training set, beside the box and the nominal one.
    pub plants: u64,
    pub dist: Dist,
    pub seed: u64,
    /// Monte Carlo plants of the held-out set, which the verdict is on.
    pub held_out: u64,
    pub held_out_seed: u64,
    /// Plant runs the search may make, the screen's included: the same
    /// for every law, whatever its number of gains.
    pub budget: u64,
    /// Nelder-Mead iterations at most, over all its restarts.
    pub iters: u64,
    /// Random points screened for the best start of Nelder-Mead (0: start
    /// from the base's gains), and where they lie.
    pub screen: u64,
    pub screen_reach: Reach,
    pub objective: Objective,
    /// Keep the result as `tuned.toml` even when it does not dominate.
    pub accept_worse: bool,
    /// Worker threads (`None`: one per core).
    pub threads: Option<usize>,
}

/// The most plants of a set, starts screened and iterations.
const MOST: u64 = 100_000;
/// The most plant runs of a search.
const MOST_RUNS: u64 = 100_000_000;

impl TuneOptions {
    /// Refused before any run: a gain twice or none, counts out of range,
    /// an objective weight or share out of range, a start whose gains
    /// cannot be read from the base, no worker thread.
    pub fn check(&self) -> Result<(), StudyError> {
        for (i, g) in self.gains.iter().enumerate() {
            if self.gains[..i].iter().any(|o| o.gain == g.gain) {
                return Err(StudyError::input(
                    "--gains",
                    format!("{} given twice", g.gain.name()),
                ));
            }
        }
        if self.gains.is_empty() {
            return Err(StudyError::input("--gains", "name at least one gain"));
        }
        if !(1..=MOST_RUNS).contains(&self.budget) {
            return Err(StudyError::option(
                "--budget",
                self.budget,
                "must be in [1, 100000000] plant runs",
            ));
        }
        if !(1..=MOST).contains(&self.iters) || self.plants > MOST || self.held_out > MOST {
            return Err(StudyError::input(
                format!(
                    "--iters {} --plants {} --held-out {}",
                    self.iters, self.plants, self.held_out
                ),
                "--iters must be in [1, 100000], --plants and --held-out at most 100000",
            ));
        }
        if self.screen > MOST {
            return Err(StudyError::option(
                "--screen",
                self.screen,
                "must be at most 100000",
            ));
        }
        if self.held_out == 0 {
            return Err(StudyError::option(
                "--held-out",
                0,
                "the verdict needs at least one held-out plant",
            ));
        }
        self.objective
            .check()
            .map_err(|(option, v, must)| StudyError::option(option, v, must))?;
        self.start_point()?;
        if self.threads == Some(0) {
            return Err(StudyError::option("--threads", 0, "give at least 1"));
        }
        Ok(())
    }

    /// The base's gains as the search's point (logarithms, clamped into
    /// the bounds), refused when one cannot be read from it.
    fn start_point(&self) -> Result<Vec<f64>, StudyError> {
        self.gains
            .iter()
            .map(|g| {
                g.gain.check(&self.base)?;
                Ok(g.gain.get(&self.base).clamp(g.lo, g.hi).ln())
            })
            .collect()
    }
}

/// The nominal plant alone.
const NOMINAL: [Point; 1] = [Point(Vec::new())];

/// Tunes, judges the result on the held-out set, and writes `tuned.toml`
/// (or `dominated.toml`) and `tune.json` into `out` (which exists). A
/// result that does not dominate is an answer ([`Tuned::dominance`]),
/// not an error.
pub fn run(opts: &TuneOptions, out: &Path, watch: &dyn Watch) -> Result<Tuned, StudyError> {
    opts.check()?;
    let (base, gains, objective) = (&opts.base, &opts.gains, opts.objective);
    let x0 = opts.start_point()?;
    let pool = population::pool(opts.threads)?;
    let rate = base.sim.rate;
    let (axes, seed) = (&opts.axes, opts.seed);
    let training = plants::training(axes, opts.box_points, opts.plants, opts.dist, seed, rate)?;
    let box_len = plants::box_points(axes, opts.box_points, rate)?.len();
    let held_out = plants::monte_carlo(axes, opts.held_out, opts.dist, opts.held_out_seed, rate);
    // The start's runs, once: where it fails already, failing is no loss
    // against it, and they are its column of the side-by-side.
    let start_on = |set: &[Point]| pool.install(|| evaluate_set(base, set, None));
    let start_runs = [start_on(&NOMINAL), start_on(&training), start_on(&held_out)];
    let roles = objective.roles(box_len, &start_runs[1]);
    let held_out_roles = objective.roles(0, &start_runs[2]);
    let problem = Problem {
        base: base.clone(),
        gains: gains.clone(),
        set: training.clone(),
        roles: roles.clone(),
        objective,
        runs: Arc::new(AtomicU64::new(0)),
    };
    let start = Start {
        x0: &x0,
        screen: opts.screen,
        reach: opts.screen_reach,
        seed,
        iters: opts.iters,
        budget: opts.budget,
    };
    let found = search::search(problem, &start, &pool, watch)?;
    let tuned = with_gains(base, gains, &found.best);
    // What --config reads back is what is judged: the file, not the memory.
    let candidate = out.join("candidate.toml");
    std::fs::write(&candidate, tuned.to_toml()).map_err(StudyError::io("write", &candidate))?;
    let reloaded = Config::from_file(&candidate)?;
    let sets = Sets {
        training: &roles,
        held_out: &held_out_roles,
        objective: &objective,
    };
    let tuned_runs = pool.install(|| {
        [&NOMINAL[..], &training, &held_out].map(|set| evaluate_set(&reloaded, set, None))
    });
    let compare = vec![
        sets.compared(Compared::START, &start_runs),
        sets.compared(Compared::TUNED, &tuned_runs),
    ];
    let dominance = Dominance::of(&compare[1].held_out, &compare[0].held_out);
    let toml = keep(out, &candidate, dominance.dominates || opts.accept_worse)?;
    let doc = Tuned {
        schema_version: Tuned::SCHEMA_VERSION,
        gains: tuned_gains(gains, &x0, &found.from, &reloaded),
        screened: opts.screen,
        screen_reach: opts.screen_reach,
        searched_from_cost: found.from_cost,
        objective,
        axes: axes.clone(),
        box_points: opts.box_points,
        seed,
        held_out_seed: opts.held_out_seed,
        training_plants: training.len() as u64,
        held_out_plants: held_out.len() as u64,
        law: base.controller.law,
        iterations: found.iterations,
        restarts: found.restarts,
        budget: opts.budget,
        runs: found.runs,
        search_s: found.search_s,
        history: found.history,
        compare,
        dominance,
        toml: toml.display().to_string(),
    };
    let json = out.join("tune.json");
    flexjoint_report::write_json(&json, &doc).map_err(StudyError::io("write", &json))?;
    Ok(doc)
}

/// The candidate becomes `tuned.toml` when it may be used, else
/// `dominated.toml`; the other name is removed, so a folder never holds a
/// `tuned.toml` of an earlier run beside a dominated result.
fn keep(out: &Path, candidate: &Path, usable: bool) -> Result<PathBuf, StudyError> {
    let (name, other) = if usable {
        ("tuned.toml", "dominated.toml")
    } else {
        ("dominated.toml", "tuned.toml")
    };
    let stale = out.join(other);
    match std::fs::remove_file(&stale) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(StudyError::io("remove", &stale)(e))
        }
        _ => {}
    }
    let path = out.join(name);
    std::fs::rename(candidate, &path).map_err(StudyError::io("write", &path))?;
    Ok(path)
}

/// Each gain where it started (`x0`, log scale) and where `tuned` has it.
fn tuned_gains(gains: &[Bounded], x0: &[f64], from: &[f64], tuned: &Config) -> Vec<TunedGain> {
    gains
        .iter()
        .zip(x0.iter().zip(from))
        .map(|(g, (x, f))| TunedGain {
            name: Cow::Borrowed(g.gain.name()),
            start: x.exp(),
            searched_from: g.value(*f),
            tuned: g.gain.get(tuned),
            lo: g.lo,
            hi: g.hi,
        })
        .collect()
}
