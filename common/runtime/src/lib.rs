//! The cycle runner: what every loop process does around its one pure
//! per-cycle task.
//!
//! | piece | what it owns |
//! |---|---|
//! | [`Runner`] | the injected [`Clock`], the warm-up boundary, allocation and CPU counting, publishing failures ([`meter`]) |
//! | [`Runner::run_plant`] | the absolute schedule `t_k = t_0 + k T`, the wake-up, the answer's deadline, misses, the watchdog, the record ([`plant`]) |
//! | [`Runner::run_controller`] | the wait for each sample, gaps and stale samples, the compute time and arrival jitter, the record ([`controller`]) |
//! | [`PlantTask`], [`ControllerTask`] | the physics and the control law of one cycle, no I/O |
//! | [`FlightRecorder`] | the plant's last cycles in a ring, dumped around each incident by a thread of its own ([`blackbox`]) |
//!
//! The transport comes in as [`Inbox`] and [`Outbox`] (iceoryx2 in a
//! process, fakes in the tests of this crate), the time as a [`Clock`]
//! (CLOCK_MONOTONIC, or a hand-driven one), so every miss, late answer,
//! seq jump and watchdog transition is tested in one process.
//!
//! [`Clock`]: flexjoint_rt::clock::Clock
//! [`Inbox`]: flexjoint_wire::port::Inbox
//! [`Outbox`]: flexjoint_wire::port::Outbox

/// The counts both loop processes report under the same names.
macro_rules! fill_counts {
    ($run:expr, $rep:expr, $legs:expr) => {{
        $rep.allocations_in_cycle = $run.measured.allocations;
        $rep.pool_allocations_in_cycle = $run.measured.pool_allocations;
        $rep.transport_loans_in_cycle = $run.measured.loans;
        $rep.cpu = $run.measured.cpu;
        $rep.syscalls = $run.measured.syscalls.clone();
        $rep.port_failures = $run.port_failures;
        $rep.rows_dropped = $run.record.dropped;
        for (leg, h) in $legs.iter().zip(&$run.histograms) {
            $rep.latency_ns.insert(*leg, h.summary());
        }
    }};
}

pub mod blackbox;
pub mod controller;
#[cfg(test)]
mod controller_tests;
/// The runner's fake clock and scripted peers: its tests', and the fuzz
/// targets' (feature `fakes`), which feed the real cycle hostile samples.
#[cfg(any(test, feature = "fakes"))]
pub mod fake;
pub mod meter;
pub mod plant;
#[cfg(test)]
mod plant_tests;
pub mod record;
pub mod sink;
pub mod spool;

pub use blackbox::{BlackboxError, FlightRecorder};
pub use controller::{
    BadTorque, ControllerPorts, ControllerRun, ControllerSchedule, ControllerTask, NoPlant,
    TestTools,
};
pub use meter::Meter;
pub use plant::{PlantPorts, PlantRun, PlantSchedule, PlantTask};
pub use record::Record;
pub use sink::{ControllerCycle, ControllerSink, Incident, PlantCycle, PlantSink};
pub use spool::{Spool, SpoolEnd, SpoolError};

use flexjoint_rt::clock::Clock;

/// Most rows a loop process keeps in memory (a plant row is 80 bytes:
/// about 160 MB); rows past it are counted as dropped.
pub const MAX_RECORD_ROWS: u64 = 2_000_000;

/// Runs one loop process's cycles with the clock `C`.
pub struct Runner<C: Clock> {
    pub clock: C,
    pub meter: Meter,
}

impl<C: Clock> Runner<C> {
    pub fn new(clock: C) -> Self {
        Self {
            clock,
            meter: Meter::default(),
        }
    }
}
