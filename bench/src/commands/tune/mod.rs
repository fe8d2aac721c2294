//! `bench tune`: gains chosen by measurement, and kept only when they never
//! lose where the gains they started from hold
//! ([`flexjoint_study::tune::run`]): Nelder-Mead on the logarithms of the
//! chosen gains over a training set that covers the box of plausible
//! plants (`--box`, `--plants`), from the best of `--screen` random
//! starts, judged on a held-out Monte Carlo of another seed beside the
//! starting gains. A result that does not dominate is kept as
//! `dominated.toml` and the command fails, unless `--accept-worse`.
//!
//! Writes into `--out`: `tuned.toml` (the whole configuration, for
//! `--config`; `dominated.toml` instead when it does not dominate),
//! `tune.json`, `cost.png` (the best cost per iteration).

mod plot;
mod table;

use common::cli::ParamArgs;
use common::robust::Cost;
use flexjoint_study::tune::{self as study, BoxPoints, Objective, Reach, TuneOptions};
use flexjoint_study::{Dist, Spread};

use crate::render::progress::StudyBars;
use crate::workers::Workers;
use crate::Failure;

/// [`common::robust::Axis::VARIED_BY_DEFAULT`], as the flag's default.
const DEFAULT_VARY: &str = "mass,com-length,stiffness,link-inertia,motor-inertia,motor-friction";

#[derive(clap::Args)]
pub struct TuneArgs {
    /// The base scenario (the start of the search, the baseline the result
    /// must dominate, and what is not tuned).
    #[command(flatten)]
    pub params: ParamArgs,
    /// The gains to tune, comma-separated: NAME or NAME=LO..HI. Default:
    /// every gain of the law (the paper's: phi, xi, ko, kc, lambda-o,
    /// vartheta-o, lambda-c, vartheta-c, sigma, b-root; pd-gravity: kp, kd,
    /// bandwidth; lqg: angle-tolerance, velocity-tolerance, disturbance;
    /// adrc: controller-bandwidth, observer-bandwidth, b0;
    /// singular-perturbation: bandwidth, joint-damping, disturbance), a
    /// baseline's from its design ÷ 100 to × 100.
    #[arg(long, value_delimiter = ',')]
    pub gains: Option<Vec<String>>,
    /// The plant axes of the box and the Monte Carlo sets, comma-separated:
    /// AXIS (±--spread) or AXIS=SPREAD; factors of the base's constants.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_VARY)]
    pub vary: Vec<String>,
    /// ± share of a bare --vary axis (0.5: factors in [0.5, 1.5]).
    #[arg(long, default_value_t = 0.5)]
    pub spread: f64,
    /// The points of the box in the training set.
    #[arg(long = "box", value_enum, default_value_t = BoxPoints::CornersEdges)]
    pub box_points: BoxPoints,
    /// Monte Carlo plants in the training set, beside the box and the nominal one.
    #[arg(long, default_value_t = 64)]
    pub plants: u64,
    #[arg(long, value_enum, default_value_t = Dist::Uniform)]
    pub dist: Dist,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Monte Carlo plants of the held-out set, which the verdict is on.
    #[arg(long, default_value_t = 400)]
    pub held_out: u64,
    /// The held-out set's seed (default: --seed + 1).
    #[arg(long)]
    pub held_out_seed: Option<u64>,
    /// Plant runs the search may make, the screen's included: the same
    /// budget for every law (docs/tuned-<law>.toml were tuned with it).
    #[arg(long, default_value_t = 100_000)]
    pub budget: u64,
    /// Nelder-Mead iterations at most, over its restarts (docs/tuned-fig1.toml:
    /// 200, before the budget).
    #[arg(long, default_value_t = 100_000)]
    pub iters: u64,
    /// Random points screened for the best start of Nelder-Mead (0: start
    /// from the base's gains).
    #[arg(long, default_value_t = 64)]
    pub screen: u64,
    /// Where the screened points lie: `bounds` (log-uniformly over each
    /// gain's bounds) or log units around the base's gains on each gain
    /// (2: within a factor of e² ≈ 7.4 either way).
    #[arg(long = "screen-radius", default_value = "bounds")]
    pub screen_reach: Reach,
    /// Per plant: weight of the steady TV of u (rad per N·m/s).
    #[arg(long, default_value_t = Cost::default().w)]
    pub w: f64,
    /// Per plant: weight of the share of periods at u_max beyond --saturation-allowed.
    #[arg(long, default_value_t = Cost::default().saturation_weight)]
    pub saturation_weight: f64,
    #[arg(long, default_value_t = Cost::default().saturation_allowed)]
    pub saturation_allowed: f64,
    /// The share of the worst plants whose mean cost is the CVaR.
    #[arg(long, default_value_t = Objective::default().cvar_share)]
    pub cvar: f64,
    #[arg(long, default_value_t = Objective::default().cvar_weight)]
    pub cvar_weight: f64,
    /// The quantile of the steady TV that is the chattering tail.
    #[arg(long, default_value_t = Objective::default().tail_quantile)]
    pub tail_quantile: f64,
    /// Weight of the chattering tail (rad per N·m/s).
    #[arg(long, default_value_t = Objective::default().tail_weight)]
    pub tail_weight: f64,
    /// Cost of each diverged or saturated-bound plant that the start holds.
    #[arg(long, default_value_t = Objective::default().failure_penalty)]
    pub failure_penalty: f64,
    /// Cost of each diverged or saturated-bound plant that the start fails on too.
    #[arg(long, default_value_t = Objective::default().shared_failure_penalty)]
    pub shared_failure_penalty: f64,
    /// Cost per unit of the chattering tail's excess over the start's on
    /// the same plants (0: the tail is only weighted).
    #[arg(long, default_value_t = Objective::default().tail_excess_penalty)]
    pub tail_excess_penalty: f64,
    /// Write tuned.toml and exit 0 even when the tuned gains do not dominate the start.
    #[arg(long)]
    pub accept_worse: bool,
    #[command(flatten)]
    pub workers: Workers,
    /// Print tune.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

impl TuneArgs {
    fn objective(&self) -> Objective {
        Objective {
            plant: Cost {
                w: self.w,
                saturation_weight: self.saturation_weight,
                saturation_allowed: self.saturation_allowed,
            },
            cvar_share: self.cvar,
            cvar_weight: self.cvar_weight,
            tail_quantile: self.tail_quantile,
            tail_weight: self.tail_weight,
            failure_penalty: self.failure_penalty,
            shared_failure_penalty: self.shared_failure_penalty,
            tail_excess_penalty: self.tail_excess_penalty,
        }
    }

    /// The options, each value as given; the library checks them together.
    fn options(&self) -> Result<TuneOptions, Failure> {
        let base = self.params.resolve()?;
        let gains = match &self.gains {
            None => study::gains::defaults(&base)?,
            Some(named) => named
                .iter()
                .map(|s| study::gains::parse(s, &base))
                .collect::<Result<Vec<_>, _>>()?,
        };
        if !(self.spread.is_finite() && (0.0..1.0).contains(&self.spread)) {
            return Err(Failure::flag("--spread", self.spread, "must be in [0, 1)"));
        }
        let axes = self
            .vary
            .iter()
            .map(|s| Spread::parse(s, self.spread))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(TuneOptions {
            base,
            gains,
            axes,
            box_points: self.box_points,
            plants: self.plants,
            dist: self.dist,
            seed: self.seed,
            held_out: self.held_out,
            held_out_seed: self.held_out_seed.unwrap_or(self.seed.wrapping_add(1)),
            budget: self.budget,
            iters: self.iters,
            screen: self.screen,
            screen_reach: self.screen_reach,
            objective: self.objective(),
            accept_worse: self.accept_worse,
            threads: self.workers.threads,
        })
    }
}

pub fn run(a: &TuneArgs) -> Result<(), Failure> {
    let opts = a.options()?;
    opts.check()?;
    let out = a.workers.out_dir("tune")?;
    let bars = StudyBars::new("bench tune");
    let doc = study::run(&opts, &out, &bars);
    bars.finish();
    let doc = doc?;
    plot::cost_history(&out.join("cost.png"), &doc.history)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).expect("serialises")
        );
    } else {
        table::print(&doc, &out);
    }
    if doc.dominance.dominates || a.accept_worse {
        return Ok(());
    }
    Err(Failure::Checks {
        failed: format!(
            "{}; the gains are in {}, not tuned.toml (--accept-worse writes it)",
            doc.dominance.line(),
            doc.toml
        ),
        report: out.join("tune.json"),
    })
}
