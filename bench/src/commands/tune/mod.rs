//! `bench tune`: gains chosen by measurement. Nelder-Mead (argmin) on the
//! logarithms of the chosen gains, within their bounds, minimising the mean
//! [`Cost`] over a set of plants (the nominal one and `--plants` Monte
//! Carlo samples at ±`--spread` of the physical constants, `--seed`), so
//! that the gains are robust rather than tuned to one plant; reported on a
//! held-out Monte Carlo set of another seed beside the paper's Fig. 1 and
//! Fig. 2 gains. Deterministic for a seed: the optimiser is, and every set
//! is evaluated in index order whatever the thread count.
//!
//! Writes into `--out`: `tuned.toml` (the whole configuration, for
//! `--config`), `tune.json`, `cost.png` (the best cost per iteration).

pub mod gains;
mod plot;

use std::borrow::Cow;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{CostFunction, Error as ArgminError, Executor, State, KV};
use argmin::solver::neldermead::NelderMead;
use common::cli::ParamArgs;
use common::config::{Config, Scenario};
use common::report::Document;
use common::robust::{evaluate, Axis, Cost, Outcome, Point, Thresholds, Verdict};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::render::progress;
use crate::space::{self, Dist, Spread};
use crate::workers::Workers;
use crate::Failure;
use gains::Bounded;

const DEFAULT_GAINS: &str = "phi,xi,ko,kc,lambda-o,vartheta-o,lambda-c,vartheta-c";

#[derive(clap::Args)]
pub struct TuneArgs {
    /// The base scenario (the start of the search, and what is not tuned).
    #[command(flatten)]
    pub params: ParamArgs,
    /// The gains to tune, comma-separated: NAME or NAME=LO..HI (phi, xi, ko,
    /// kc, lambda-o, vartheta-o, lambda-c, vartheta-c, sigma).
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_GAINS)]
    pub gains: Vec<String>,
    /// Monte Carlo plants beside the nominal one in the training set.
    #[arg(long, default_value_t = 32)]
    pub plants: u64,
    /// ± share of each physical constant in the Monte Carlo sets.
    #[arg(long, default_value_t = 0.2)]
    pub spread: f64,
    #[arg(long, value_enum, default_value_t = Dist::Uniform)]
    pub dist: Dist,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Monte Carlo plants of the held-out set.
    #[arg(long, default_value_t = 32)]
    pub held_out: u64,
    /// The held-out set's seed (default: --seed + 1).
    #[arg(long)]
    pub held_out_seed: Option<u64>,
    /// Nelder-Mead iterations at most.
    #[arg(long, default_value_t = 200)]
    pub iters: u64,
    /// Cost: weight of the steady TV of u (rad per N·m/s).
    #[arg(long, default_value_t = Cost::default().w)]
    pub w: f64,
    /// Cost: weight of the share of periods at u_max beyond --saturation-allowed.
    #[arg(long, default_value_t = Cost::default().saturation_weight)]
    pub saturation_weight: f64,
    #[arg(long, default_value_t = Cost::default().saturation_allowed)]
    pub saturation_allowed: f64,
    #[command(flatten)]
    pub workers: Workers,
    /// Print tune.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// The plants a cost is the mean over: the base's (an empty point) and
/// Monte Carlo points.
pub fn plant_set(
    n: u64,
    spread: f64,
    dist: Dist,
    seed: u64,
    base_rate: f64,
    nominal: bool,
) -> Vec<Point> {
    let axes: Vec<Spread> = Axis::VARIED_BY_DEFAULT
        .iter()
        .map(|&axis| Spread { axis, spread })
        .collect();
    let mc = (0..n).map(|i| space::monte_carlo_point(&axes, dist, seed, i, base_rate));
    nominal
        .then(|| Point::new(Vec::new()))
        .into_iter()
        .chain(mc)
        .collect()
}

/// A set's figures under one configuration.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetFigures {
    pub cost: f64,
    pub track_rms_mean: f64,
    pub track_rms_worst: f64,
    pub tv_steady_mean: f64,
    pub diverged: u64,
    pub plants: u64,
}

/// `cfg` on every plant of `set`, in parallel, reduced in index order.
pub fn set_figures(cfg: &Config, set: &[Point], cost: &Cost) -> SetFigures {
    let th = Thresholds::default();
    let outcomes: Vec<Option<Outcome>> = set
        .par_iter()
        .map(|p| Some(evaluate(&p.apply(cfg).ok()?, &th)))
        .collect();
    let mut f = SetFigures {
        cost: 0.0,
        track_rms_mean: 0.0,
        track_rms_worst: 0.0,
        tv_steady_mean: 0.0,
        diverged: 0,
        plants: set.len() as u64,
    };
    let mut tracked = 0u64;
    for o in &outcomes {
        match o {
            Some(o) if o.verdict != Verdict::Diverged => {
                f.cost += cost.of(o);
                f.track_rms_mean += o.track_rms;
                f.track_rms_worst = f.track_rms_worst.max(o.track_rms);
                f.tv_steady_mean += o.tv_steady;
                tracked += 1;
            }
            _ => {
                f.cost += Cost::DIVERGED;
                f.diverged += 1;
            }
        }
    }
    let n = set.len().max(1) as f64;
    f.cost /= n;
    let t = tracked.max(1) as f64;
    f.track_rms_mean /= t;
    f.tv_steady_mean /= t;
    if f.diverged > 0 {
        f.track_rms_worst = f64::INFINITY;
    }
    f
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
    cost: Cost,
}

impl CostFunction for Problem {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        let cfg = with_gains(&self.base, &self.gains, x);
        // A design the configuration refuses (an observer that is not
        // Hurwitz) is as bad as a diverged run.
        if cfg.validate().is_err() {
            return Ok(Cost::DIVERGED);
        }
        Ok(set_figures(&cfg, &self.set, &self.cost).cost)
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
    pub cost: Cost,
    pub seed: u64,
    pub held_out_seed: u64,
    pub spread: f64,
    pub iterations: u64,
    pub evaluations_s: f64,
    /// Best training cost after each iteration.
    pub history: Vec<f64>,
    /// The tuned, Fig. 1 and Fig. 2 gains on the nominal plant, the
    /// training set and the held-out set.
    pub compare: Vec<Compared>,
    pub toml: String,
}

common::report::document!(Tuned, "bench tune's tune.json", 1);

#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct TunedGain {
    pub name: Cow<'static, str>,
    pub start: f64,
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

fn validate(a: &TuneArgs) -> Result<Vec<Bounded>, Failure> {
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
    if !(1..=100_000).contains(&a.iters) || a.plants > 100_000 || a.held_out > 100_000 {
        return Err(Failure::input(
            format!(
                "--iters {} --plants {} --held-out {}",
                a.iters, a.plants, a.held_out
            ),
            "--iters must be in [1, 100000], --plants and --held-out at most 100000",
        ));
    }
    let weights = [
        ("--w", a.w),
        ("--saturation-weight", a.saturation_weight),
        ("--saturation-allowed", a.saturation_allowed),
    ];
    for (flag, v) in weights {
        if !(v.is_finite() && v >= 0.0) {
            return Err(Failure::flag(flag, v, "must be ≥ 0"));
        }
    }
    Ok(gains)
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

pub fn run(a: &TuneArgs) -> Result<(), Failure> {
    let gains = validate(a)?;
    let base = a.params.resolve()?;
    let pool = a.workers.pool()?;
    let out = a.workers.out_dir("tune")?;
    let cost = Cost {
        w: a.w,
        saturation_weight: a.saturation_weight,
        saturation_allowed: a.saturation_allowed,
    };
    let held_out_seed = a.held_out_seed.unwrap_or(a.seed.wrapping_add(1));
    let rate = base.sim.rate;
    let training = plant_set(a.plants, a.spread, a.dist, a.seed, rate, true);
    let held_out = plant_set(a.held_out, a.spread, a.dist, held_out_seed, rate, false);
    let x0: Vec<f64> = gains
        .iter()
        .map(|g| g.gain.get(&base).clamp(g.lo, g.hi).ln())
        .collect();
    let started = Instant::now();
    let history = History {
        best: Arc::new(Mutex::new(Vec::new())),
        bar: progress::bar(a.iters, "bench tune"),
    };
    let problem = Problem {
        base: base.clone(),
        gains: gains.clone(),
        set: training.clone(),
        cost,
    };
    let solver = NelderMead::new(simplex(&gains, &x0))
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
    let iterations = result.state().get_iter();
    let tuned = with_gains(&base, &gains, &best);
    let toml_path = out.join("tuned.toml");
    std::fs::write(&toml_path, tuned.to_toml()).map_err(|e| Failure::io("write", &toml_path, e))?;
    // What --config reads back is what was tuned: the same cost.
    let reloaded = Config::from_file(&toml_path)?;
    let compare = pool.install(|| compare(&base, &reloaded, &training, &held_out, &cost));
    let history = history.best.lock().expect("not poisoned").clone();
    let doc = Tuned {
        schema_version: Tuned::SCHEMA_VERSION,
        gains: tuned_gains(&gains, &x0, &reloaded),
        cost,
        seed: a.seed,
        held_out_seed,
        spread: a.spread,
        iterations,
        evaluations_s: started.elapsed().as_secs_f64(),
        history,
        compare,
        toml: toml_path.display().to_string(),
    };
    show(a, &doc, &out)
}

/// The optimiser's failure, in its words.
fn nelder_mead(e: ArgminError) -> Failure {
    Failure::Step {
        step: "Nelder-Mead",
        why: e.to_string(),
    }
}

/// Each gain where it started (`x0`, log scale) and where `tuned` has it.
fn tuned_gains(gains: &[Bounded], x0: &[f64], tuned: &Config) -> Vec<TunedGain> {
    gains
        .iter()
        .zip(x0)
        .map(|(g, x)| TunedGain {
            name: Cow::Borrowed(g.gain.name()),
            start: x.exp(),
            tuned: g.gain.get(tuned),
            lo: g.lo,
            hi: g.hi,
        })
        .collect()
}

/// tune.json and cost.png, then the table (or the JSON).
fn show(a: &TuneArgs, doc: &Tuned, out: &std::path::Path) -> Result<(), Failure> {
    crate::render::output::write_json(&out.join("tune.json"), doc)?;
    plot::cost_history(&out.join("cost.png"), &doc.history)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(doc).expect("serialises"));
    } else {
        print(doc, out);
    }
    Ok(())
}

/// The tuned gains beside the paper's two figures' on the three sets.
fn compare(
    base: &Config,
    tuned: &Config,
    training: &[Point],
    held_out: &[Point],
    cost: &Cost,
) -> Vec<Compared> {
    let scenario = |s: Scenario| {
        let mut c = base.clone();
        s.apply(&mut c);
        c
    };
    [
        ("tuned", tuned.clone()),
        ("fig1", scenario(Scenario::Fig1)),
        ("fig2", scenario(Scenario::Fig2)),
    ]
    .into_iter()
    .map(|(name, cfg)| Compared {
        gains: Cow::Borrowed(name),
        nominal: set_figures(&cfg, &[Point::new(Vec::new())], cost),
        training: set_figures(&cfg, training, cost),
        held_out: set_figures(&cfg, held_out, cost),
    })
    .collect()
}

fn print(doc: &Tuned, out: &std::path::Path) {
    println!(
        "bench tune: {} Nelder-Mead iterations in {:.1} s; cost = RMS(y − yr) after settle + {} · steady TV(u) + {} · max(0, share at u_max − {})",
        doc.iterations, doc.evaluations_s, doc.cost.w, doc.cost.saturation_weight, doc.cost.saturation_allowed
    );
    println!("  {:<12} {:>12} {:>12}   bounds", "gain", "start", "tuned");
    for g in &doc.gains {
        println!(
            "  {:<12} {:>12.5} {:>12.5}   [{}, {}]",
            g.name, g.start, g.tuned, g.lo, g.hi
        );
    }
    println!(
        "  {:<6} | {:>9} {:>9} {:>8} | {:>9} {:>9} | {:>9} {:>9} {:>9} {:>4}",
        "gains",
        "nom cost",
        "nom rms",
        "nom tv",
        "train",
        "train rms",
        "held-out",
        "rms mean",
        "rms worst",
        "div"
    );
    for c in &doc.compare {
        println!(
            "  {:<6} | {:>9.4} {:>9.4} {:>8.2} | {:>9.4} {:>9.4} | {:>9.4} {:>9.4} {:>9.4} {:>4}",
            c.gains,
            c.nominal.cost,
            c.nominal.track_rms_mean,
            c.nominal.tv_steady_mean,
            c.training.cost,
            c.training.track_rms_mean,
            c.held_out.cost,
            c.held_out.track_rms_mean,
            c.held_out.track_rms_worst,
            c.held_out.diverged
        );
    }
    println!(
        "  files: {}/{{tuned.toml,tune.json,cost.png}}; run it: bench pair --config {}",
        out.display(),
        doc.toml
    );
}
