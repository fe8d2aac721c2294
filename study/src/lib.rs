//! `flexjoint-study`: populations of offline runs of the flexible-joint
//! loop. One run of one plant is `flexjoint-control`'s
//! ([`flexjoint_control::robust::evaluate`], pure); this crate is the
//! population around it: the plant [`Space`] and its sampling (every point
//! from a seed and its index alone), one parallel evaluation of a set
//! ([`population`]: in index order whatever the thread count, watched, or
//! a chunk at a time with early rejection), the robustness sweep
//! ([`robust::run`]), and the tuner ([`tune::run`]: the objective, the
//! screened starts, Nelder-Mead, the dominance verdict on a held-out set).
//! `bench robust` and `bench tune` are these, plus flags, a table and a
//! picture.
//!
//! A sweep of four Monte Carlo plants, two seconds each, into a folder:
//!
//! ```
//! use flexjoint_control::config::Config;
//! use flexjoint_control::robust::{Axis, Thresholds};
//! use flexjoint_study::robust::{self, RobustOptions};
//! use flexjoint_study::{Dist, Space, Spread, Unwatched};
//!
//! let mut base = Config::default();
//! base.sim.duration = 2.0;
//! let axes = vec![Spread { axis: Axis::Stiffness, spread: 0.1 }];
//! let opts = RobustOptions {
//!     base,
//!     space: Space::monte_carlo(axes, Dist::Uniform, 4, 1)?,
//!     fixed: RobustOptions::loop_settings(true, None, None, None),
//!     thresholds: Thresholds::default(),
//!     worst: 1,
//!     threads: Some(2),
//! };
//! let out = tempfile::tempdir()?;
//! let swept = robust::run(&opts, out.path(), &Unwatched)?;
//! assert_eq!((swept.report.runs, swept.report.stopped), (4, false));
//! assert_eq!(swept.report.verdicts.values().sum::<u64>(), 4);
//! assert!(out.path().join("runs.csv").is_file() && out.path().join("worst-1.toml").is_file());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
pub mod laws;
pub mod population;
pub mod robust;
pub mod space;
pub mod tune;

pub use error::StudyError;
pub use space::{Dist, GridAxis, Space, Spread};

/// What a study tells while it runs, from its worker threads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Progress {
    /// One more run of a watched set of `of` plants done.
    Ran { of: u64 },
    /// `done` of the `of` screened starts of a tuner scored.
    Screened { done: u64, of: u64 },
    /// Nelder-Mead's iteration `iter` done, the plant runs made of the
    /// search's budget, and the best cost so far.
    Iteration {
        iter: u64,
        runs: u64,
        budget: u64,
        best_cost: f64,
    },
}

/// Who watches a study: told of its progress, asked whether to stop (a
/// robustness sweep leaves the runs not begun out; a tuner does not ask).
pub trait Watch: Sync {
    fn progress(&self, _progress: Progress) {}

    fn stop(&self) -> bool {
        false
    }
}

/// Nobody: no progress told, never stopped.
pub struct Unwatched;

impl Watch for Unwatched {}
