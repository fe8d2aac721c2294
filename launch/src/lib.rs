//! `flexjoint-launch`: the loop as a value. A [`LoopSpec`] goes in; the
//! launcher starts controller-proc and plant-proc (and logger-proc) on it,
//! waits for them without disturbing them, and reads what they recorded
//! into one typed [`PairSummary`] (`bench pair` is this, plus a table and
//! two pictures).
//!
//! A program of your own that runs a loop and reads its summary (the same
//! file is `examples/run_a_loop.rs`, which the integration tests run):
//!
#![doc = concat!("```no_run\n", include_str!("../examples/run_a_loop.rs"), "```")]
//!
//! The steps, for a program that needs them apart: [`Launch::start`]
//! (checks the spec, prepares the folder, starts the processes) gives a
//! [`RunningLoop`] (its processes' ids, [`RunningLoop::kill`] one);
//! [`RunningLoop::wait`] gives a [`Finished`] (the summary or why there is
//! none, the joined trajectory, each process's log), whose
//! [`Finished::outcome`] says whether anything went wrong.
//!
//! The binaries are the workspace's own, found beside the running program
//! ([`common::cli::binary_dir`]: build the workspace first), or any others
//! ([`Launch::binaries`]: a plant of your own speaking the wire contract).

mod error;
mod folder;
mod logger;
mod peers;
mod record;
pub mod replay;
mod run;
mod summarize;
mod wait;

pub use common::report::{PairSummary, Verdict};
pub use common::spec::LoopSpec;
pub use error::{FolderProblem, LaunchError, LoggerProblem, Problem, SummaryError, WriteError};
pub use folder::{fresh_run_dir, own_files};
pub use peers::{describe, expected_files, Binaries, Tether};
pub use run::{attempt, Finished, Launch, ProcessLog, Role, RunningLoop};
pub use wait::Ended;

use common::cli::CoreArg;

/// `--core` of a spec's core.
fn core_arg(core: Option<usize>) -> CoreArg {
    core.map_or(CoreArg::None, CoreArg::Core)
}

/// The default loop at `rate` Hz for `duration` s on `prefix`: what
/// `bench pair --rate R --duration D --prefix P` runs.
pub fn default_spec(prefix: String, rate: f64, duration: f64) -> LoopSpec {
    let mut spec = LoopSpec {
        prefix,
        ..LoopSpec::default()
    };
    spec.scenario.sim.rate = rate;
    spec.scenario.sim.duration = duration;
    spec
}
