//! The search: the screened starts scored, then Nelder-Mead (argmin) on
//! the logarithms of the chosen gains from the best of them, each point
//! costed as [`Objective::of`] the base with its gains over the training
//! set, early rejection included. It stops when its plant runs reach the
//! budget, the screen's counted, so a law of 3 gains and one of 10 are
//! searched as long: Nelder-Mead that converges first begins again from
//! its best point, and once a new start ends where it began, from the
//! next best screened point, until the budget is spent (or every
//! screened point has been a start).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{
    CostFunction, Error as ArgminError, Executor, IterState, Problem as Posed, Solver, State,
    TerminationReason, TerminationStatus, KV,
};
use argmin::solver::neldermead::NelderMead;
use flexjoint_control::config::Config;
use flexjoint_control::robust::Point;

use super::gains::Bounded;
use super::objective::{Objective, Roles};
use super::screen::{self, Reach};
use crate::population;
use crate::{Progress, StudyError, Watch};

/// The base with the search point's gains.
pub fn with_gains(base: &Config, gains: &[Bounded], x: &[f64]) -> Config {
    let mut c = base.clone();
    for (g, xi) in gains.iter().zip(x) {
        g.gain.set(&mut c, g.value(*xi));
    }
    c
}

/// What a point of the search costs.
pub struct Problem {
    pub base: Config,
    pub gains: Vec<Bounded>,
    pub set: Vec<Point>,
    pub roles: Roles,
    pub objective: Objective,
    /// Plant runs so far, for the runs per second.
    pub runs: Arc<AtomicU64>,
}

impl CostFunction for Problem {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        let cfg = with_gains(&self.base, &self.gains, x);
        // A design the configuration refuses (an observer that is not
        // Hurwitz, a Riccati equation without a solution) is worse than
        // every plant failing.
        if cfg.build_law().is_err() {
            let all = self.set.len().max(1) as f64;
            return Ok(self.objective.failure_penalty * (all + 1.0));
        }
        let outcomes = population::evaluate_set(&cfg, &self.set, Some(&self.roles.start_fails));
        self.runs
            .fetch_add(outcomes.len() as u64, Ordering::Relaxed);
        Ok(self.objective.of(&outcomes, &self.roles))
    }
}

/// The best cost after each iteration, sent to the thread that tells the
/// watch (argmin's observers must own all they hold).
struct Forward(mpsc::Sender<(u64, f64)>);

impl<I: State<Float = f64>> Observe<I> for Forward {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), ArgminError> {
        // The receiver outlives the executor: a send cannot fail.
        let _ = self.0.send((state.get_iter(), state.get_best_cost()));
        Ok(())
    }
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

/// Where the search starts and how long it may go.
pub struct Start<'a> {
    /// The base's gains (logarithms).
    pub x0: &'a [f64],
    /// Random starts screened, where, and their seed.
    pub screen: u64,
    pub reach: Reach,
    pub seed: u64,
    /// Nelder-Mead iterations at most, over all its restarts.
    pub iters: u64,
    /// Plant runs at most, the screen's included.
    pub budget: u64,
}

/// What the search ran on and found.
pub struct Search {
    /// The screened start Nelder-Mead began from, and its cost.
    pub from: Vec<f64>,
    pub from_cost: f64,
    pub best: Vec<f64>,
    pub iterations: u64,
    pub restarts: u64,
    /// The best cost after each iteration.
    pub history: Vec<f64>,
    pub runs: u64,
    pub search_s: f64,
}

/// Screens the starts (all of them, whatever the budget), then runs
/// Nelder-Mead from the best, and from the next best while the budget
/// lasts, on `pool`.
pub fn search(
    problem: Problem,
    start: &Start,
    pool: &rayon::ThreadPool,
    watch: &dyn Watch,
) -> Result<Search, StudyError> {
    let started = Instant::now();
    let runs = Arc::clone(&problem.runs);
    let candidates = screen::candidates(
        &problem.gains,
        start.x0,
        start.screen,
        start.reach,
        start.seed,
    );
    let of = candidates.len() as u64;
    let mut costs = Vec::with_capacity(candidates.len());
    for x in &candidates {
        costs.push(pool.install(|| problem.cost(x)).map_err(nelder_mead)?);
        watch.progress(Progress::Screened {
            done: costs.len() as u64,
            of,
        });
    }
    let first = screen::best(&costs);
    let from = candidates[first].clone();
    let problem = Arc::new(problem);
    let (mut best, mut best_cost) = (from.clone(), costs[first]);
    let (mut iterations, mut restarts, mut history) = (0, 0, Vec::new());
    // The screened points best first (ties in index order, so `first`
    // leads): each a start once the one before has converged for good.
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
    'starts: for s in order {
        let (mut at, mut at_cost) = (candidates[s].clone(), costs[s]);
        loop {
            if iterations > 0 {
                restarts += 1;
            }
            let leg = nelder_mead_leg(&problem, &at, start, iterations, pool, watch)?;
            iterations += leg.iterations;
            // The best of the whole search after each iteration.
            history.extend(leg.history.iter().map(|c| c.min(best_cost)));
            let moved = leg.best_cost < at_cost;
            if moved {
                (at, at_cost) = (leg.best, leg.best_cost);
            }
            if at_cost < best_cost {
                (best, best_cost) = (at.clone(), at_cost);
            }
            let spent = runs.load(Ordering::Relaxed) >= start.budget || iterations >= start.iters;
            if spent || !leg.converged {
                break 'starts;
            }
            // Converged where it began: that start is done, the next begins.
            if !moved {
                break;
            }
        }
    }
    Ok(Search {
        from_cost: costs[first],
        from,
        best,
        iterations,
        restarts,
        history,
        runs: runs.load(Ordering::Relaxed),
        search_s: started.elapsed().as_secs_f64(),
    })
}

/// What one run of Nelder-Mead found.
struct Leg {
    best: Vec<f64>,
    best_cost: f64,
    iterations: u64,
    history: Vec<f64>,
    /// It ended by its own tolerance, with budget and iterations left.
    converged: bool,
}

/// Nelder-Mead from `from` until it converges or the budget or the
/// iterations (`done` of them already made) are spent.
fn nelder_mead_leg(
    problem: &Arc<Problem>,
    from: &[f64],
    start: &Start,
    done: u64,
    pool: &rayon::ThreadPool,
    watch: &dyn Watch,
) -> Result<Leg, StudyError> {
    let solver = Budgeted {
        inner: NelderMead::new(simplex(&problem.gains, from))
            .with_sd_tolerance(1e-5)
            .map_err(nelder_mead)?,
        runs: Arc::clone(&problem.runs),
        budget: start.budget,
    };
    let (tx, rx) = mpsc::channel();
    let runs = Arc::clone(&problem.runs);
    let (result, history) = std::thread::scope(|s| {
        let told = s.spawn(move || {
            let mut history = Vec::new();
            for (iter, best_cost) in rx {
                history.push(best_cost);
                watch.progress(Progress::Iteration {
                    iter: done + iter,
                    runs: runs.load(Ordering::Relaxed),
                    budget: start.budget,
                    best_cost,
                });
            }
            history
        });
        let result = pool.install(|| {
            Executor::new(Shared(Arc::clone(problem)), solver)
                .configure(|s| s.max_iters(start.iters - done))
                .add_observer(Forward(tx), ObserverMode::Always)
                .run()
        });
        (result, told.join().expect("the watch does not panic"))
    });
    let result = result.map_err(nelder_mead)?;
    let state = result.state();
    let best = state
        .get_best_param()
        .cloned()
        .ok_or_else(|| StudyError::Search("it ended without a best point".into()))?;
    let converged = matches!(
        state.get_termination_reason(),
        Some(TerminationReason::SolverConverged)
    );
    Ok(Leg {
        best,
        best_cost: state.get_best_cost(),
        iterations: state.get_iter(),
        history,
        converged,
    })
}

/// The problem, shared by the legs of a search.
struct Shared(Arc<Problem>);

impl CostFunction for Shared {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Vec<f64>) -> Result<f64, ArgminError> {
        self.0.cost(x)
    }
}

/// Nelder-Mead that also stops when the plant runs reach the budget.
struct Budgeted {
    inner: NelderMead<Vec<f64>, f64>,
    runs: Arc<AtomicU64>,
    budget: u64,
}

type NmState = IterState<Vec<f64>, (), (), (), (), f64>;

impl Solver<Shared, NmState> for Budgeted {
    fn name(&self) -> &str {
        "Nelder-Mead within a budget of plant runs"
    }

    fn init(
        &mut self,
        problem: &mut Posed<Shared>,
        state: NmState,
    ) -> Result<(NmState, Option<KV>), ArgminError> {
        self.inner.init(problem, state)
    }

    fn next_iter(
        &mut self,
        problem: &mut Posed<Shared>,
        state: NmState,
    ) -> Result<(NmState, Option<KV>), ArgminError> {
        self.inner.next_iter(problem, state)
    }

    fn terminate(&mut self, state: &NmState) -> TerminationStatus {
        if self.runs.load(Ordering::Relaxed) >= self.budget {
            return TerminationStatus::Terminated(TerminationReason::SolverExit(
                "the budget of plant runs is spent".into(),
            ));
        }
        Solver::<Shared, NmState>::terminate(&mut self.inner, state)
    }
}

/// The optimiser's failure, in its words.
fn nelder_mead(e: ArgminError) -> StudyError {
    StudyError::Search(e.to_string())
}
