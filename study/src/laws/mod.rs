//! Every law on the same plants: each contender (a law with its
//! literature design or its tuned gains) on one held-out Monte Carlo of
//! the physical constants, fault-free and under each fault of a list
//! (every plant with the fault), judged as `bench robust` judges a run and
//! read further for the arm's user ([`Detail`]: the link's error, the
//! torque's peak). Beside the figures, what a step costs: the time of each
//! call on this machine (offline, the nominal plant) and, under callgrind,
//! its instructions ([`instructions`]), which no machine's noise moves.
//!
//! [`run`] writes `laws.json` ([`Laws`]) and `runs.csv` (every run) into
//! its folder. Deterministic for a seed but for the times.

mod document;
pub mod instructions;

use std::path::{Path, PathBuf};
use std::time::Instant;

use flexjoint_control::config::Config;
use flexjoint_control::fault::FaultSpec;
use flexjoint_control::robust::{quantiles, Detail, Outcome, Thresholds};
use flexjoint_control::sim::Simulation;

pub use document::{Condition, Contender, GainsFrom, LawRow, Laws, StepCost};

use crate::population::{self, Evaluation};
use crate::{Dist, Space, Spread, StudyError, Watch};

/// What to compare, on which plants.
#[derive(Clone, Debug, PartialEq)]
pub struct LawsOptions {
    pub contenders: Vec<Contender>,
    /// Each a set of rows; the first is usually fault-free.
    pub conditions: Vec<Condition>,
    pub axes: Vec<Spread>,
    pub plants: u64,
    pub dist: Dist,
    pub seed: u64,
    pub thresholds: Thresholds,
    /// Calls of the step timed on the nominal plant (0: none).
    pub timed_steps: u64,
    /// The program whose `laws --count-steps FILE` runs a contender's
    /// steps under callgrind (`None`: no instructions counted).
    pub counter: Option<PathBuf>,
    pub threads: Option<usize>,
}

impl LawsOptions {
    /// Refused before any run: nothing to compare, a plant count out of
    /// range, a contender or a fault the configuration refuses.
    pub fn check(&self) -> Result<(), StudyError> {
        if self.contenders.is_empty() || self.conditions.is_empty() {
            return Err(StudyError::input(
                "--laws",
                "name at least one law and one condition",
            ));
        }
        if !(1..=100_000).contains(&self.plants) {
            return Err(StudyError::option(
                "--samples",
                self.plants,
                "must be in [1, 100000]",
            ));
        }
        for c in &self.contenders {
            c.config
                .build_law()
                .map_err(|e| StudyError::input(c.label(), e.to_string()))?;
            for cond in &self.conditions {
                with_faults(&c.config, &cond.faults)
                    .validate()
                    .map_err(|e| StudyError::input(&cond.name, e.to_string()))?;
            }
        }
        if self.threads == Some(0) {
            return Err(StudyError::option("--threads", 0, "give at least 1"));
        }
        Ok(())
    }

    fn space(&self) -> Space {
        Space::MonteCarlo {
            axes: self.axes.clone(),
            dist: self.dist,
            samples: self.plants,
            seed: self.seed,
        }
    }
}

/// `cfg` with `faults` on every run, after its own.
fn with_faults(cfg: &Config, faults: &[FaultSpec]) -> Config {
    let mut c = cfg.clone();
    c.faults.extend_from_slice(faults);
    c
}

/// A finished comparison: its report, and every run of each row (in the
/// rows' order, each in the plants' order).
#[derive(Debug)]
pub struct Compared {
    pub report: Laws,
    pub runs: Vec<Vec<(Outcome, Detail)>>,
}

/// Runs every contender on every condition's plants, times and counts
/// each step, and writes `laws.json` and `runs.csv` into `out`.
pub fn run(opts: &LawsOptions, out: &Path, watch: &dyn Watch) -> Result<Compared, StudyError> {
    opts.check()?;
    let pool = population::pool(opts.threads)?;
    let space = opts.space();
    let started = Instant::now();
    let how = Evaluation {
        thresholds: opts.thresholds,
        reject: false,
        spared: &[],
        watch: Some(watch),
    };
    let mut rows = Vec::new();
    let mut runs = Vec::new();
    for contender in &opts.contenders {
        for condition in &opts.conditions {
            let base = with_faults(&contender.config, &condition.faults);
            let point = |i| space.point(&[], &base, i);
            let each = pool
                .install(|| population::evaluate_each_in_detail(&base, opts.plants, &point, &how));
            let each: Vec<(Outcome, Detail)> = each.into_iter().flatten().collect();
            rows.push(LawRow::of(contender, condition, &each));
            runs.push(each);
        }
    }
    let wall_s = started.elapsed().as_secs_f64();
    let steps = opts
        .contenders
        .iter()
        .map(|c| step_cost(c, opts, out))
        .collect::<Result<Vec<_>, _>>()?;
    let report = Laws::new(opts, rows, steps, wall_s, pool.current_num_threads());
    document::write(out, opts, &report, &runs)?;
    Ok(Compared { report, runs })
}

/// The contender's step: each call timed on the nominal plant, and its
/// instructions under callgrind when a counter is given.
fn step_cost(c: &Contender, opts: &LawsOptions, out: &Path) -> Result<StepCost, StudyError> {
    let ns = (opts.timed_steps > 0)
        .then(|| timed_steps(&c.config, opts.timed_steps))
        .transpose()?
        .flatten();
    let instructions = match &opts.counter {
        None => None,
        Some(program) => Some(instructions::per_step(program, &c.config, out, &c.label())?),
    };
    Ok(StepCost {
        law: c.config.controller.law,
        gains: c.gains,
        ns,
        instructions,
    })
}

/// ns of each of the first `n` steps (at most the run's periods) of the
/// closed loop on the nominal plant, the timer's own cost included.
fn timed_steps(
    cfg: &Config,
    n: u64,
) -> Result<Option<flexjoint_control::robust::Quantiles>, StudyError> {
    let sim = Simulation::new(cfg)?;
    let mut ns = Vec::with_capacity(n as usize);
    sim.run_with(|law, t, y| {
        let started = Instant::now();
        let out = law.step(t, y);
        let took = started.elapsed();
        if (ns.len() as u64) < n {
            ns.push(took.as_nanos() as f64);
        }
        out
    });
    Ok(quantiles(ns))
}
