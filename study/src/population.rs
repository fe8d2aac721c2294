//! One parallel evaluation of a set of plants: every plant one offline run
//! ([`flexjoint_control::robust::evaluate`]) on the worker threads, the
//! outcomes in index order whatever the thread count. A robustness sweep
//! runs its whole space at once, watched (a stop leaves the runs not begun
//! out); a tuner's iterate runs its set a chunk at a time and may stop
//! after the first chunk holding a failed plant (early rejection).

use flexjoint_control::config::Config;
use flexjoint_control::robust::{
    evaluate, evaluate_in_detail, Detail, Outcome, Point, RunClass, Thresholds,
};
use rayon::prelude::*;

use crate::{Progress, StudyError, Watch};

/// Plants run before an iterate may be rejected: a multiple of the
/// threads of any machine this runs on, and the corners of a 6-axis box.
pub const CHUNK: usize = 64;

/// How a set is run.
#[derive(Clone, Copy)]
pub struct Evaluation<'a> {
    pub thresholds: Thresholds,
    /// A chunk of [`CHUNK`] plants at a time, stopping after the first
    /// chunk with a failed plant ([`failed`]) not `spared`; else the whole
    /// set at once.
    pub reject: bool,
    /// By index, the plants whose failure does not stop a set (a tuner's
    /// start fails there too: such a failure costs about an untracked
    /// plant, not a penalty above every set without one, so the rest of
    /// the set must still be run for J to compare).
    pub spared: &'a [bool],
    /// Asked before each run whether to stop, told of each run done
    /// ([`Progress::Ran`]); `None`: every run runs, untold.
    pub watch: Option<&'a dyn Watch>,
}

impl Evaluation<'_> {
    /// Every plant, unwatched, judged by the default thresholds: a tuner's
    /// set in full.
    pub fn full() -> Evaluation<'static> {
        Evaluation {
            thresholds: Thresholds::default(),
            reject: false,
            spared: &[],
            watch: None,
        }
    }
}

/// Whether a plant counts as failed: diverged or saturated-bound.
pub fn failed(o: &Outcome) -> bool {
    matches!(o.class, RunClass::Diverged | RunClass::SaturatedBound)
}

/// `base` on the `n` plants `point(0..n)`, in index order; `None` where a
/// stop left a run out. A plant the configuration refuses holds nothing:
/// it counts as diverged.
pub fn evaluate_each(
    base: &Config,
    n: u64,
    point: &(dyn Fn(u64) -> Point + Sync),
    how: &Evaluation,
) -> Vec<Option<Outcome>> {
    let judge = |cfg: &Config| evaluate(cfg, &how.thresholds);
    evaluate_each_by(base, n, point, how, &judge, &Outcome::diverged, &failed)
}

/// `cfg` on the plants of `set` in index order, judged by the default
/// thresholds; with `spared`, a chunk at a time up to the first chunk
/// with a failed plant not spared ([`Evaluation::spared`]).
pub fn evaluate_set(cfg: &Config, set: &[Point], spared: Option<&[bool]>) -> Vec<Outcome> {
    let how = Evaluation {
        reject: spared.is_some(),
        spared: spared.unwrap_or(&[]),
        ..Evaluation::full()
    };
    evaluate_each(cfg, set.len() as u64, &|i| set[i as usize].clone(), &how)
        .into_iter()
        .flatten()
        .collect()
}

/// [`evaluate_each`] with each run's [`Detail`] (never rejected early).
pub fn evaluate_each_in_detail(
    base: &Config,
    n: u64,
    point: &(dyn Fn(u64) -> Point + Sync),
    how: &Evaluation,
) -> Vec<Option<(Outcome, Detail)>> {
    let judge = |cfg: &Config| evaluate_in_detail(cfg, &how.thresholds);
    let refused = || (Outcome::diverged(), Detail::DIVERGED);
    let how = Evaluation {
        reject: false,
        ..*how
    };
    evaluate_each_by(base, n, point, &how, &judge, &refused, &|r| failed(&r.0))
}

/// The runs of [`evaluate_each`], each judged by `judge` (`refused`: a
/// plant the configuration refuses; `failed`: what early rejection stops at).
fn evaluate_each_by<T: Send>(
    base: &Config,
    n: u64,
    point: &(dyn Fn(u64) -> Point + Sync),
    how: &Evaluation,
    judge: &(dyn Fn(&Config) -> T + Sync),
    refused: &(dyn Fn() -> T + Sync),
    failed: &(dyn Fn(&T) -> bool + Sync),
) -> Vec<Option<T>> {
    let run = |i: u64| {
        if how.watch.is_some_and(|w| w.stop()) {
            return None;
        }
        let o = match point(i).apply(base) {
            Ok(cfg) => judge(&cfg),
            Err(_) => refused(),
        };
        if let Some(w) = how.watch {
            w.progress(Progress::Ran { of: n });
        }
        Some(o)
    };
    if !how.reject {
        return (0..n).into_par_iter().map(run).collect();
    }
    let mut out = Vec::with_capacity(n as usize);
    let mut start = 0;
    while start < n {
        let end = n.min(start + CHUNK as u64);
        let ran: Vec<Option<T>> = (start..end).into_par_iter().map(run).collect();
        let spared = |i: u64| how.spared.get(i as usize) == Some(&true);
        let stop = (start..end)
            .zip(&ran)
            .any(|(i, r)| r.as_ref().is_some_and(failed) && !spared(i));
        out.extend(ran);
        if stop {
            break;
        }
        start = end;
    }
    out
}

/// The pool of `threads` workers (`None`: one per core; refused: 0).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, StudyError> {
    if threads == Some(0) {
        return Err(StudyError::option("--threads", 0, "give at least 1"));
    }
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| StudyError::Threads(e.to_string()))
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicU64, Ordering};

    use super::*;

    fn saturating() -> Config {
        let mut cfg = Config::default();
        cfg.sim.duration = 2.0;
        // A torque limit far below gravity's load: saturated-bound everywhere.
        cfg.controller.u_max = 0.5;
        cfg
    }

    #[test]
    fn an_early_rejected_set_stops_after_the_chunk_with_the_failure() {
        let cfg = saturating();
        let set = vec![Point::new(Vec::new()); CHUNK + 3];
        assert_eq!(evaluate_set(&cfg, &set, Some(&[])).len(), CHUNK);
        assert_eq!(evaluate_set(&cfg, &set, None).len(), CHUNK + 3);
    }

    #[test]
    fn a_failure_the_start_shares_does_not_stop_the_set() {
        let cfg = saturating();
        let set = vec![Point::new(Vec::new()); CHUNK + 3];
        let all = vec![true; set.len()];
        assert_eq!(evaluate_set(&cfg, &set, Some(&all)).len(), CHUNK + 3);
        // One plant of the second chunk the start held: stopped after it.
        let mut one = all.clone();
        one[CHUNK + 1] = false;
        assert_eq!(evaluate_set(&cfg, &set, Some(&one)).len(), CHUNK + 3);
        let mut first = all;
        first[5] = false;
        assert_eq!(evaluate_set(&cfg, &set, Some(&first)).len(), CHUNK);
    }

    /// Stops once told of `after` runs, counting what it is told.
    struct StopAfter {
        after: u64,
        ran: AtomicU64,
    }

    impl Watch for StopAfter {
        fn progress(&self, p: Progress) {
            assert_eq!(p, Progress::Ran { of: 40 });
            self.ran.fetch_add(1, Ordering::Relaxed);
        }
        fn stop(&self) -> bool {
            self.ran.load(Ordering::Relaxed) >= self.after
        }
    }

    #[test]
    fn a_stop_leaves_the_runs_not_begun_out_and_each_run_is_told() {
        let mut cfg = Config::default();
        cfg.sim.duration = 0.5;
        let watch = StopAfter {
            after: 3,
            ran: AtomicU64::new(0),
        };
        let how = Evaluation {
            watch: Some(&watch),
            ..Evaluation::full()
        };
        let pool = pool(Some(1)).unwrap();
        let out = pool.install(|| evaluate_each(&cfg, 40, &|_| Point::new(Vec::new()), &how));
        assert_eq!(out.len(), 40);
        let ran = out.iter().flatten().count() as u64;
        assert_eq!(ran, watch.ran.load(Ordering::Relaxed));
        // One thread: exactly the three before the stop ran.
        assert_eq!(ran, 3, "{out:?}");
        assert!(out[3..].iter().all(Option::is_none));
    }

    #[test]
    fn a_plant_the_configuration_refuses_counts_as_diverged() {
        let cfg = Config::default();
        let bad = [Point::new(vec![(
            flexjoint_control::robust::Axis::Stiffness,
            0.0,
        )])];
        assert_eq!(evaluate_set(&cfg, &bad, None), [Outcome::diverged()]);
        assert_eq!(
            pool(Some(0)).unwrap_err().to_string(),
            "--threads 0: give at least 1"
        );
    }
}
