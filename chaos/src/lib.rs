//! `flexjoint-chaos`: the loop (plant, controller, logger) under a seeded
//! storm of overlapping process disruptions and load, and its audit:
//! every cycle of every life of every process accounted, the watchdog on
//! time, no foreign torque applied, resources flat, nothing of iceoryx2
//! left behind. Built on the launcher's handles
//! ([`flexjoint_launch::RunningLoop`]): the storm kills, freezes, restarts
//! and starves the processes a launch started, as a supervisor or a bad
//! day would.
//!
//! The floors, from the pure to the running: [`Schedule`] (drawn from a
//! seed, the same on any machine), the [`audit`] (the promises checked
//! over records given as values, each broken one an [`Invariant`]), the
//! [`storm`] acting a schedule out, and [`run`], which does it all from
//! [`ChaosOptions`] and writes chaos.json ([`ChaosReport`]).
//!
//! A schedule, and what it holds (no process is started):
//!
//! ```
//! use flexjoint_chaos::{ChaosOptions, Disruption};
//!
//! let options = ChaosOptions { duration_s: 60.0, seed: 11, ..ChaosOptions::default() };
//! let schedule = options.schedule().unwrap();
//! // Every kind asked for at least once, in time order, each numbered.
//! for kind in Disruption::defaults() {
//!     assert!(schedule.injections.iter().any(|i| i.kind == kind), "{kind}");
//! }
//! assert!(schedule.injections.windows(2).all(|w| w[0].at_s <= w[1].at_s));
//! assert_eq!(options.schedule().unwrap(), schedule, "the same seed, the same storm");
//! // chaos.json names a disruption as `--faults` does.
//! assert_eq!(serde_json::to_string(&Disruption::LoggerDiskFull).unwrap(), "\"logger-disk-full\"");
//! ```
//!
//! A run is `flexjoint_chaos::run(&options, &mut |progress| …)`, which
//! needs the workspace's binaries built (`bench chaos` is that call, a
//! table and a picture). With `quiet` set it is a soak: no disruption,
//! the same audit, judged as a [`SoakPoint`] (`bench soak`).

pub mod audit;
pub mod flood;
mod invariant;
pub mod judge;
pub mod lives;
mod options;
pub mod records;
mod report;
mod run;
pub mod schedule;
pub mod soak;
pub mod storm;

pub use audit::{Accounts, Blame, Books, Findings, Violation};
pub use invariant::{Invariant, UnknownInvariant};
pub use lives::{Life, ResourceWatch};
pub use options::{ChaosOptions, OptionsError};
pub use report::{ChaosReport, KindRow, Quantiles};
pub use run::{run, ChaosError, ChaosRun, Progress, Timeline, CHAOS_REPORT};
pub use schedule::{Disruption, Injection, Schedule, ScheduleError, Target, UnknownDisruption};
pub use soak::{Soak, SoakPoint};
pub use storm::{Done, Episode, InjectError, RogueEnd};
