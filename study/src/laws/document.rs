//! `laws.json` and `runs.csv`: each contender on each condition, counted
//! by class, its figures' quantiles, and what its step costs.

use std::path::Path;

use flexjoint_control::config::Config;
use flexjoint_control::fault::FaultSpec;
use flexjoint_control::law::LawKind;
use flexjoint_control::robust::{quantiles, Detail, Outcome, Quantiles, RunClass, Thresholds};
use serde::{Deserialize, Serialize};

use super::LawsOptions;
use crate::{Dist, Spread, StudyError};

/// Where a contender's gains come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GainsFrom {
    /// The paper's Fig. 1 gains; a baseline's design on the nominal model.
    Literature,
    /// `bench tune`'s, from that start, with the same budget for every law.
    Tuned,
}

impl GainsFrom {
    pub fn name(self) -> &'static str {
        match self {
            GainsFrom::Literature => "literature",
            GainsFrom::Tuned => "tuned",
        }
    }
}

/// One law with one set of gains.
#[derive(Clone, Debug, PartialEq)]
pub struct Contender {
    pub gains: GainsFrom,
    /// The whole configuration it runs: law, gains, reference, rate.
    pub config: Config,
}

impl Contender {
    /// `law (gains)`, as the table and the errors name it.
    pub fn label(&self) -> String {
        format!(
            "{} ({})",
            self.config.controller.law.name(),
            self.gains.name()
        )
    }
}

/// The faults every plant of a row has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    pub name: String,
    pub faults: Vec<FaultSpec>,
}

/// One contender on one condition's plants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LawRow {
    pub law: LawKind,
    pub gains: GainsFrom,
    pub condition: String,
    pub plants: u64,
    pub tracked: u64,
    pub untracked: u64,
    pub saturated_bound: u64,
    pub diverged: u64,
    /// Over the plants not diverged: RMS of y − yr after settle (rad),
    /// RMS of the link's q1 − yr after settle (rad), the steady TV of u
    /// (N·m/s), the peak |u| (N·m).
    pub track_rms: Option<Quantiles>,
    pub link_rms: Option<Quantiles>,
    pub tv_steady: Option<Quantiles>,
    pub u_peak: Option<Quantiles>,
}

impl LawRow {
    pub fn of(c: &super::Contender, condition: &Condition, runs: &[(Outcome, Detail)]) -> Self {
        let count = |v: RunClass| runs.iter().filter(|(o, _)| o.class == v).count() as u64;
        let held = || runs.iter().filter(|(o, _)| o.class != RunClass::Diverged);
        Self {
            law: c.config.controller.law,
            gains: c.gains,
            condition: condition.name.clone(),
            plants: runs.len() as u64,
            tracked: count(RunClass::Tracked),
            untracked: count(RunClass::Untracked),
            saturated_bound: count(RunClass::SaturatedBound),
            diverged: count(RunClass::Diverged),
            track_rms: quantiles(held().map(|(o, _)| o.track_rms).collect()),
            link_rms: quantiles(held().map(|(_, d)| d.link_rms).collect()),
            tv_steady: quantiles(held().map(|(o, _)| o.tv_steady).collect()),
            u_peak: quantiles(held().map(|(_, d)| d.u_peak).collect()),
        }
    }
}

/// What one contender's step costs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepCost {
    pub law: LawKind,
    pub gains: GainsFrom,
    /// ns of a call on this machine, offline on the nominal plant (the
    /// timer's own cost included); none when not timed.
    pub ns: Option<Quantiles>,
    /// Instructions of a call under callgrind, the mean over a run.
    pub instructions: Option<f64>,
}

/// `laws.json`.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Laws {
    pub schema_version: u32,
    pub axes: Vec<Spread>,
    pub dist: Dist,
    pub seed: u64,
    pub plants: u64,
    pub thresholds: Thresholds,
    pub conditions: Vec<Condition>,
    pub rows: Vec<LawRow>,
    pub steps: Vec<StepCost>,
    /// Each run's simulated length and rate.
    pub duration_s: f64,
    pub rate_hz: f64,
    pub wall_s: f64,
    pub threads: usize,
}

flexjoint_report::document!(Laws, "bench laws's laws.json", 1);

impl Laws {
    pub(super) fn new(
        opts: &LawsOptions,
        rows: Vec<LawRow>,
        steps: Vec<StepCost>,
        wall_s: f64,
        threads: usize,
    ) -> Self {
        let sim = &opts.contenders[0].config.sim;
        Self {
            schema_version: <Self as flexjoint_report::Document>::SCHEMA_VERSION,
            axes: opts.axes.clone(),
            dist: opts.dist,
            seed: opts.seed,
            plants: opts.plants,
            thresholds: opts.thresholds,
            conditions: opts.conditions.clone(),
            rows,
            steps,
            duration_s: sim.duration,
            rate_hz: sim.rate,
            wall_s,
            threads,
        }
    }
}

/// One run of `runs.csv`.
#[derive(Serialize)]
struct Run<'a> {
    law: &'static str,
    gains: &'static str,
    condition: &'a str,
    plant: usize,
    verdict: &'static str,
    track_rms: f64,
    link_rms: f64,
    tv_steady: f64,
    u_peak: f64,
}

/// `laws.json`, and every run (in the rows' order) as `runs.csv`.
pub(super) fn write(
    out: &Path,
    opts: &LawsOptions,
    doc: &Laws,
    runs: &[Vec<(Outcome, Detail)>],
) -> Result<(), StudyError> {
    let json = out.join("laws.json");
    flexjoint_report::write_json(&json, doc).map_err(StudyError::io("write", &json))?;
    let path = out.join("runs.csv");
    let csv_error = |source| StudyError::Csv {
        path: path.clone(),
        source,
    };
    let mut w = csv::Writer::from_path(&path).map_err(csv_error)?;
    let pairs = opts
        .contenders
        .iter()
        .flat_map(|c| opts.conditions.iter().map(move |cond| (c, cond)));
    for ((c, cond), set) in pairs.zip(runs) {
        for (plant, (o, d)) in set.iter().enumerate() {
            w.serialize(Run {
                law: c.config.controller.law.name(),
                gains: c.gains.name(),
                condition: &cond.name,
                plant,
                verdict: o.class.name(),
                track_rms: o.track_rms,
                link_rms: d.link_rms,
                tv_steady: o.tv_steady,
                u_peak: d.u_peak,
            })
            .map_err(csv_error)?;
        }
    }
    w.flush().map_err(|e| csv_error(csv::Error::from(e)))
}
