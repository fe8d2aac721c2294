//! `bench tune`: gains chosen by measurement, and kept only when they never
//! lose where the gains they started from hold. Nelder-Mead (argmin) on the
//! logarithms of the chosen gains, within their bounds, minimising a risk
//! measure ([`objective::Objective`]: mean and CVaR of the per-plant cost,
//! the chattering tail, a hard penalty per diverged or saturated-bound
//! plant) over a training set that covers the box of plausible plants
//! ([`plants::training`]: the corners and edge midpoints of ±`--spread`
//! on each `--vary` axis, the nominal plant, `--plants` Monte Carlo
//! points). Judged on a held-out Monte Carlo of another seed beside the
//! starting gains ([`verdict::Dominance`]): a result that does not dominate
//! is kept as `dominated.toml` and the command fails, unless
//! `--accept-worse`. Deterministic for a seed: the optimiser is, and every
//! set is evaluated in index order whatever the thread count.
//!
//! Writes into `--out`: `tuned.toml` (the whole configuration, for
//! `--config`; `dominated.toml` instead when it does not dominate),
//! `tune.json`, `cost.png` (the best cost per iteration).

pub mod gains;
pub mod objective;
pub mod plants;
mod plot;
mod report;
pub mod screen;
pub mod verdict;

use std::borrow::Cow;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State, KV};
use argmin::solver::neldermead::NelderMead;
use common::cli::ParamArgs;
use common::config::Config;
use common::report::Document;
use common::robust::{Cost, Outcome, Point};
use serde::{Deserialize, Serialize};

use crate::render::progress;
use crate::space::{self, Dist, Spread};
use crate::workers::Workers;
use crate::Failure;
use gains::Bounded;
use objective::{Objective, Roles, SetFigures};
use plants::BoxPoints;
use screen::Reach;
use verdict::Dominance;

/// Every gain: the observer's poles (σ, β) decide more than any other
/// (docs/reproduction.md §6).
const DEFAULT_GAINS: &str = "phi,xi,ko,kc,lambda-o,vartheta-o,lambda-c,vartheta-c,sigma,b-root";

/// [`common::robust::Axis::VARIED_BY_DEFAULT`], as the flag's default.
const DEFAULT_VARY: &str = "mass,com-length,stiffness,link-inertia,motor-inertia,motor-friction";

#[derive(clap::Args)]
pub struct TuneArgs {
    /// The base scenario (the start of the search, the baseline the result
    /// must dominate, and what is not tuned).
    #[command(flatten)]
    pub params: ParamArgs,
    /// The gains to tune, comma-separated: NAME or NAME=LO..HI (phi, xi, ko,
    /// kc, lambda-o, vartheta-o, lambda-c, vartheta-c, sigma, b-root).
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_GAINS)]
    pub gains: Vec<String>,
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
    /// Nelder-Mead iterations at most.
    #[arg(long, default_value_t = 200)]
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
}

/// The base with the search point's gains.
fn with_gains(base: &Config, gains: &[Bounded], x: &[f64]) -> Config {
    let mut c = base.clone();
    for (g, xi) in gains.iter().zip(x) {
        g.gain.set(&mut c, g.value(*xi));
    }
    c
}

struct Problem {
    base: Config,
    gains: Vec<Bounded>,
    set: Vec<Point>,
    roles: Roles,
    objective: Objective,
    /// Plant runs so far, for the runs per second.
    runs: Arc<AtomicU64>,
}

impl CostFunction for Problem {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        let cfg = with_gains(&self.base, &self.gains, x);
        // A design the configuration refuses (an observer that is not
        // Hurwitz) is worse than every plant failing.
        if cfg.validate().is_err() {
            let all = self.set.len().max(1) as f64;
            return Ok(self.objective.failure_penalty * (all + 1.0));
        }
        let outcomes = objective::run_set(&cfg, &self.set, true);
        self.runs
            .fetch_add(outcomes.len() as u64, Ordering::Relaxed);
        Ok(self.objective.of(&outcomes, &self.roles))
    }
}

/// The best cost after each iteration, and the progress bar.
#[derive(Clone)]
struct History {
    best: Arc<Mutex<Vec<f64>>>,
    bar: indicatif::ProgressBar,
}

impl<I: State<Float = f64>> Observe<I> for History {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), ArgminError> {
        let best = state.get_best_cost();
        self.best.lock().expect("not poisoned").push(best);
        self.bar.set_position(state.get_iter());
        self.bar.set_message(format!("best cost {best:.4}"));
        Ok(())
    }
}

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
    pub iterations: u64,
    /// Offline plant runs of the search (early rejection skips some), and
    /// its wall time.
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

common::report::document!(Tuned, "bench tune's tune.json", 3);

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

fn validate(a: &TuneArgs) -> Result<(Vec<Bounded>, Vec<Spread>), Failure> {
    let gains = a
        .gains
        .iter()
        .map(|s| gains::parse(s))
        .collect::<Result<Vec<_>, _>>()?;
    for (i, g) in gains.iter().enumerate() {
        if gains[..i].iter().any(|o| o.gain == g.gain) {
            return Err(Failure::input(
                "--gains",
                format!("{} given twice", g.gain.name()),
            ));
        }
    }
    if gains.is_empty() {
        return Err(Failure::input("--gains", "name at least one gain"));
    }
    if !(a.spread.is_finite() && (0.0..1.0).contains(&a.spread)) {
        return Err(Failure::flag("--spread", a.spread, "must be in [0, 1)"));
    }
    let axes = a
        .vary
        .iter()
        .map(|s| space::parse_spread(s, a.spread))
        .collect::<Result<Vec<_>, _>>()?;
    if !(1..=100_000).contains(&a.iters) || a.plants > 100_000 || a.held_out > 100_000 {
        return Err(Failure::input(
            format!(
                "--iters {} --plants {} --held-out {}",
                a.iters, a.plants, a.held_out
            ),
            "--iters must be in [1, 100000], --plants and --held-out at most 100000",
        ));
    }
    if a.screen > 100_000 {
        return Err(Failure::flag(
            "--screen",
            a.screen,
            "must be at most 100000",
        ));
    }
    if a.held_out == 0 {
        return Err(Failure::flag(
            "--held-out",
            0,
            "the verdict needs at least one held-out plant",
        ));
    }
    a.objective()
        .check()
        .map_err(|(flag, v, must)| Failure::flag(flag, v, must))?;
    Ok((gains, axes))
}

/// The first simplex: the start, and one vertex half a unit of log along
/// each axis (towards the inside of the bounds).
fn simplex(gains: &[Bounded], x0: &[f64]) -> Vec<Vec<f64>> {
    let mut s = vec![x0.to_vec()];
    for (i, g) in gains.iter().enumerate() {
        let mut v = x0.to_vec();
        v[i] += if x0[i] + 0.5 <= g.hi.ln() { 0.5 } else { -0.5 };
        s.push(v);
    }
    s
}

/// What the search ran on and found.
struct Search {
    /// The screened start Nelder-Mead began from, and its cost.
    from: Vec<f64>,
    from_cost: f64,
    best: Vec<f64>,
    iterations: u64,
    history: Vec<f64>,
    runs: u64,
    search_s: f64,
}

fn search(
    a: &TuneArgs,
    problem: Problem,
    x0: &[f64],
    pool: &rayon::ThreadPool,
) -> Result<Search, Failure> {
    let started = Instant::now();
    let runs = Arc::clone(&problem.runs);
    let candidates = screen::candidates(&problem.gains, x0, a.screen, a.screen_reach, a.seed);
    let bar = progress::bar(candidates.len() as u64, "bench tune: screening starts");
    let mut costs = Vec::with_capacity(candidates.len());
    for x in &candidates {
        costs.push(problem.cost(x).map_err(nelder_mead)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let first = screen::best(&costs);
    let from = candidates[first].clone();
    let history = History {
        best: Arc::new(Mutex::new(Vec::new())),
        bar: progress::bar(a.iters, "bench tune"),
    };
    let solver = NelderMead::new(simplex(&problem.gains, &from))
        .with_sd_tolerance(1e-5)
        .map_err(nelder_mead)?;
    let result = pool.install(|| {
        Executor::new(problem, solver)
            .configure(|s| s.max_iters(a.iters))
            .add_observer(history.clone(), ObserverMode::Always)
            .run()
    });
    history.bar.finish_and_clear();
    let result = result.map_err(nelder_mead)?;
    let best = result
        .state()
        .get_best_param()
        .cloned()
        .ok_or_else(|| Failure::Step {
            step: "Nelder-Mead",
            why: "it ended without a best point".into(),
        })?;
    let history = history.best.lock().expect("not poisoned").clone();
    Ok(Search {
        from_cost: costs[first],
        from,
        best,
        iterations: result.state().get_iter(),
        history,
        runs: runs.load(Ordering::Relaxed),
        search_s: started.elapsed().as_secs_f64(),
    })
}

/// The base's gains as the search's point (logarithms, clamped into the
/// bounds), refused before any run when one cannot be read from it.
fn start_point(gains: &[Bounded], base: &Config) -> Result<Vec<f64>, Failure> {
    gains
        .iter()
        .map(|g| {
            g.gain.check(base)?;
            Ok(g.gain.get(base).clamp(g.lo, g.hi).ln())
        })
        .collect()
}

pub fn run(a: &TuneArgs) -> Result<(), Failure> {
    let (gains, axes) = validate(a)?;
    let base = a.params.resolve()?;
    let x0 = start_point(&gains, &base)?;
    let pool = a.workers.pool()?;
    let out = a.workers.out_dir("tune")?;
    let objective = a.objective();
    let held_out_seed = a.held_out_seed.unwrap_or(a.seed.wrapping_add(1));
    let rate = base.sim.rate;
    let training = plants::training(&axes, a.box_points, a.plants, a.dist, a.seed, rate)?;
    let box_len = plants::box_points(&axes, a.box_points, rate)?.len();
    let held_out = plants::monte_carlo(&axes, a.held_out, a.dist, held_out_seed, rate);
    // The start's runs, once: where it fails already, failing is no loss
    // against it, and they are its column of the side-by-side.
    let start_on = |set: &[Point]| pool.install(|| objective::run_set(&base, set, false));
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
    let found = search(a, problem, &x0, &pool)?;
    let tuned = with_gains(&base, &gains, &found.best);
    // What --config reads back is what is judged: the file, not the memory.
    let candidate = out.join("candidate.toml");
    std::fs::write(&candidate, tuned.to_toml()).map_err(|e| Failure::io("write", &candidate, e))?;
    let reloaded = Config::from_file(&candidate)?;
    let sets = Sets {
        training: &roles,
        held_out: &held_out_roles,
        objective: &objective,
    };
    let tuned_runs = pool.install(|| {
        [&NOMINAL[..], &training, &held_out].map(|set| objective::run_set(&reloaded, set, false))
    });
    let compare = vec![
        sets.compared(Compared::START, &start_runs),
        sets.compared(Compared::TUNED, &tuned_runs),
    ];
    let dominance = Dominance::of(&compare[1].held_out, &compare[0].held_out);
    let toml = keep(&out, &candidate, dominance.dominates || a.accept_worse)?;
    let doc = Tuned {
        schema_version: Tuned::SCHEMA_VERSION,
        gains: tuned_gains(&gains, &x0, &found.from, &reloaded),
        screened: a.screen,
        screen_reach: a.screen_reach,
        searched_from_cost: found.from_cost,
        objective,
        axes,
        box_points: a.box_points,
        seed: a.seed,
        held_out_seed,
        training_plants: training.len() as u64,
        held_out_plants: held_out.len() as u64,
        iterations: found.iterations,
        runs: found.runs,
        search_s: found.search_s,
        history: found.history,
        compare,
        dominance,
        toml: toml.display().to_string(),
    };
    show(a, &doc, &out)?;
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

/// The candidate becomes `tuned.toml` when it may be used, else
/// `dominated.toml`; the other name is removed, so a folder never holds a
/// `tuned.toml` of an earlier run beside a dominated result.
fn keep(out: &Path, candidate: &Path, usable: bool) -> Result<std::path::PathBuf, Failure> {
    let (name, other) = if usable {
        ("tuned.toml", "dominated.toml")
    } else {
        ("dominated.toml", "tuned.toml")
    };
    let stale = out.join(other);
    match std::fs::remove_file(&stale) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(Failure::io("remove", &stale, e))
        }
        _ => {}
    }
    let path = out.join(name);
    std::fs::rename(candidate, &path).map_err(|e| Failure::io("write", &path, e))?;
    Ok(path)
}

/// The optimiser's failure, in its words.
fn nelder_mead(e: ArgminError) -> Failure {
    Failure::Step {
        step: "Nelder-Mead",
        why: e.to_string(),
    }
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

/// tune.json and cost.png, then the table (or the JSON).
fn show(a: &TuneArgs, doc: &Tuned, out: &Path) -> Result<(), Failure> {
    crate::render::output::write_json(&out.join("tune.json"), doc)?;
    plot::cost_history(&out.join("cost.png"), &doc.history)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(doc).expect("serialises"));
    } else {
        report::print(doc, out);
    }
    Ok(())
}

/// The nominal plant alone.
const NOMINAL: [Point; 1] = [Point(Vec::new())];

/// The roles of the sets a gain set is judged on, in full (no early
/// rejection).
struct Sets<'a> {
    training: &'a Roles,
    held_out: &'a Roles,
    objective: &'a Objective,
}

impl Sets<'_> {
    /// A gain set's figures from its runs on the nominal plant, the
    /// training set and the held-out set.
    fn compared(&self, name: &'static str, runs: &[Vec<Outcome>; 3]) -> Compared {
        let on = |o: &[Outcome], roles| SetFigures::of(o, roles, self.objective);
        Compared {
            gains: Cow::Borrowed(name),
            nominal: on(&runs[0], &Roles::default()),
            training: on(&runs[1], self.training),
            held_out: on(&runs[2], self.held_out),
        }
    }
}
