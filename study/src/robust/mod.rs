//! Where the loop holds when the true plant drifts from the model: every
//! point of a [`Space`] one offline run of the very loop `bench sim` runs,
//! in parallel on every core; the outcomes are collected in index order
//! and reduced serially, so a seed gives the same files whatever the
//! thread count.
//!
//! [`run`] writes into its folder `robust.json` ([`Robust`]: counts by
//! class, quantiles, the worst cases), `runs.csv` (every run) and
//! `worst-<k>.toml` (each worst case as a configuration `bench sim
//! --config` re-runs), and gives them back as a [`Robustness`].

mod document;

use std::path::Path;
use std::time::Instant;

use flexjoint_control::config::Config;
use flexjoint_control::robust::{Axis, Outcome, Point, Thresholds};

pub use document::{figures, Name, Robust, Worst, FIGURES};

use crate::population::{self, Evaluation};
use crate::{Space, StudyError, Watch};

/// What to sweep and how to judge each run.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustOptions {
    /// The nominal plant and the controller's model and gains.
    pub base: Config,
    pub space: Space,
    /// The loop settings every point gets ([`RobustOptions::loop_settings`]).
    pub fixed: Vec<(Axis, f64)>,
    pub thresholds: Thresholds,
    /// How many worst cases to list (and write as TOML).
    pub worst: usize,
    /// Worker threads (`None`: one per core).
    pub threads: Option<usize>,
}

impl RobustOptions {
    /// The fixed loop settings of a sweep, in the order a point lists
    /// them: a one-period torque delay, a miss rate, an encoder's counts,
    /// sensor noise.
    pub fn loop_settings(
        delay: bool,
        miss_rate: Option<f64>,
        encoder: Option<f64>,
        noise: Option<f64>,
    ) -> Vec<(Axis, f64)> {
        let mut v = Vec::new();
        if delay {
            v.push((Axis::Delay, 1.0));
        }
        for (axis, value) in [
            (Axis::MissRate, miss_rate),
            (Axis::Encoder, encoder),
            (Axis::Noise, noise),
        ] {
            if let Some(x) = value {
                v.push((axis, x));
            }
        }
        v
    }

    /// Refused before any run: a threshold not > 0, loop settings that
    /// make no loop (a miss rate of 2), no worker thread.
    pub fn check(&self) -> Result<(), StudyError> {
        let th = &self.thresholds;
        for (option, v) in [
            ("--track-rms", th.track_rms),
            ("--diverged-max", th.diverged_max),
            ("--saturated", th.saturated),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(StudyError::option(option, v, "must be > 0"));
            }
        }
        Point::new(self.fixed.clone())
            .apply(&self.base)
            .map_err(|e| StudyError::input("the loop settings", e.to_string()))?;
        if self.threads == Some(0) {
            return Err(StudyError::option("--threads", 0, "give at least 1"));
        }
        Ok(())
    }

    /// Point `index` of the sweep, its loop settings included.
    pub fn point(&self, index: u64) -> Point {
        self.space.point(&self.fixed, &self.base, index)
    }
}

/// A finished (or stopped) sweep: what each point gave, and its report.
#[derive(Debug)]
pub struct Robustness {
    /// In index order; `None`: not run, stopped.
    pub outcomes: Vec<Option<Outcome>>,
    pub report: Robust,
}

/// Runs the sweep, watched (a stop leaves the runs not begun out:
/// [`Robust::stopped`]), and writes its files into `out` (which exists).
pub fn run(opts: &RobustOptions, out: &Path, watch: &dyn Watch) -> Result<Robustness, StudyError> {
    opts.check()?;
    let pool = population::pool(opts.threads)?;
    let n = opts.space.len();
    // Every grid point checked before the first run: a bad value names its
    // axis. Monte Carlo factors are within (0, 2): valid if the first is.
    let checked = match opts.space {
        Space::Grid { .. } => n,
        Space::MonteCarlo { .. } => n.min(1),
    };
    for i in 0..checked {
        opts.point(i)
            .apply(&opts.base)
            .map_err(|e| StudyError::input(format!("point {i}"), e.to_string()))?;
    }
    let started = Instant::now();
    let how = Evaluation {
        thresholds: opts.thresholds,
        reject: false,
        spared: &[],
        watch: Some(watch),
    };
    let outcomes =
        pool.install(|| population::evaluate_each(&opts.base, n, &|i| opts.point(i), &how));
    let wall = started.elapsed();
    let report = Robust::new(opts, &outcomes, (wall, pool.current_num_threads(), out));
    document::write(out, opts, &outcomes, &report)?;
    Ok(Robustness { outcomes, report })
}
