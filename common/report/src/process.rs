//! What each loop process reports at the end of a run (its `--out` JSON).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use flexjoint_control::{guard, watchdog};
use flexjoint_rt::rt;
use flexjoint_rt::stats::Summary;

/// The plant process's results.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PlantReport {
    pub rate_hz: f64,
    /// Cycles run, warm-up included.
    pub cycles: u64,
    pub warmup_cycles: u64,
    pub budget_ns: u64,
    pub wait: String,
    /// Cycles without a valid torque by the deadline (after warm-up).
    pub deadline_misses: u64,
    /// Misses during warm-up (not in the statistics).
    pub warmup_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Torque samples received for an earlier cycle (late answers);
    /// `torque_rejections.late`, kept under its first name.
    pub stale_torques: u64,
    /// Torque samples not applied as sent, by kind.
    #[serde(default)]
    pub torque_rejections: guard::TorqueRejections,
    /// Calls into the system allocator between the end of warm-up and the
    /// end of the loop (must be 0).
    pub allocations_in_cycle: u64,
    /// Blocks served by the pre-faulted pool in that time (iceoryx2 0.10's
    /// one shared state per loan: equals `transport_loans_in_cycle`).
    pub pool_allocations_in_cycle: u64,
    /// Samples loaned for publishing in that time.
    pub transport_loans_in_cycle: u64,
    /// The run ended on SIGINT/SIGTERM.
    pub stopped_by_signal: bool,
    /// Trajectory rows not kept because the record was full.
    pub rows_dropped: u64,
    pub rt: Vec<rt::RtStep>,
    /// CPU used from the end of warm-up to the end of the loop.
    #[serde(default)]
    pub cpu: rt::CpuReport,
    /// The watchdog's safe-state counts.
    #[serde(default)]
    pub watchdog: watchdog::WatchdogReport,
    /// The safe torque law.
    #[serde(default)]
    pub safe_torque: String,
    /// Histogram summaries by name (ns).
    pub latency_ns: BTreeMap<String, Summary>,
}

/// The controller process's results.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Sensor samples answered.
    pub answered: u64,
    /// Periods the controller never saw (latest-wins overwrote them, or
    /// before its first / after its last sample); between two samples the
    /// observer coasted over them with the last torque.
    pub gaps: u64,
    /// Sensor samples not used as sent, by kind.
    #[serde(default)]
    pub sensor_rejections: guard::SensorRejections,
    pub allocations_in_cycle: u64,
    pub pool_allocations_in_cycle: u64,
    pub transport_loans_in_cycle: u64,
    pub stopped_by_signal: bool,
    /// Why the run ended: "end" (plant said so), "signal", "plant-gone".
    pub end_reason: String,
    pub rows_dropped: u64,
    pub rt: Vec<rt::RtStep>,
    /// CPU used from the first sample after warm-up to the end of the loop.
    #[serde(default)]
    pub cpu: rt::CpuReport,
    pub latency_ns: BTreeMap<String, Summary>,
}
