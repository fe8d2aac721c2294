//! What each loop process reports at the end of a run (its `--out` JSON).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use flexjoint_control::{guard, watchdog};
use flexjoint_rt::cpu::CpuReport;
use flexjoint_rt::nap::HybridReport;
use flexjoint_rt::sched::RtStep;
use flexjoint_rt::stats::Summary;
use flexjoint_rt::syscall_audit::SyscallTally;

use flexjoint_wire::channel::SendFailure;
use flexjoint_wire::msg::MissCause;
use flexjoint_wire::wait::{Foreign, WaitStrategy};

use crate::document::required;

use crate::files::Leg;

/// The plant process's results.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlantReport {
    /// [`crate::Document::SCHEMA_VERSION`] of the writer (set by the run's `fill`).
    pub schema_version: u32,
    pub rate_hz: f64,
    /// Cycles run, warm-up included.
    pub cycles: u64,
    /// Sensor samples published, END excluded, each counted as its send
    /// went through (`cycles` less the sends that failed).
    pub sensor_published: u64,
    pub warmup_cycles: u64,
    pub budget_ns: u64,
    pub wait: WaitStrategy,
    /// Cycles without a valid torque by the deadline (after warm-up).
    pub deadline_misses: u64,
    /// Misses during warm-up (not in the statistics).
    pub warmup_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Misses after warm-up by the plant's judgement of their cause (they
    /// add up to `deadline_misses`; every cause is listed, zeros included).
    pub misses_by_cause: BTreeMap<MissCause, u64>,
    /// Misses after warm-up in a second where `/proc/stat` showed
    /// hypervisor steal.
    pub misses_with_steal: u64,
    /// Lockstep (no schedule, no budget): each sample waited for the answer
    /// to the one before.
    pub lockstep: bool,
    /// Lockstep: the seq no answer came for within the timeout (the run
    /// ended there: the controller is gone).
    #[serde(deserialize_with = "required")]
    pub controller_gone: Option<u64>,
    /// Controllers that answered one after the other (by their torque
    /// publisher): 2 when one was replaced during the run, 0 if none answered.
    pub controller_episodes: u64,
    /// Torque samples received for an earlier cycle (late answers);
    /// `torque_rejections.late`, kept under its first name.
    pub stale_torques: u64,
    /// Torque samples not applied as sent, by kind.
    pub torque_rejections: guard::TorqueRejections,
    /// Torque samples from publishers that are not the controller's (no
    /// process of the controller's claim), set aside unread.
    #[serde(default)]
    pub foreign_torques: Foreign,
    /// Telemetry from publishers that are not the controller's.
    #[serde(default)]
    pub foreign_telemetry: Foreign,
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
    /// Publishing that failed in the cycle, by kind: an unsent sensor
    /// sample is not the controller's miss.
    pub port_failures: PortFailures,
    /// Trajectory rows not kept because the record was full.
    pub rows_dropped: u64,
    pub rt: Vec<RtStep>,
    /// CPU used from the end of warm-up to the end of the loop.
    pub cpu: CpuReport,
    /// The hybrid wake's naps and margin (none for spin and event; none in
    /// a report written before they were reported).
    #[serde(default)]
    pub hybrid: Option<HybridReport>,
    /// The watchdog's safe-state counts.
    pub watchdog: watchdog::WatchdogReport,
    /// The safe torque law.
    pub safe_torque: String,
    /// Histogram summaries by name (ns).
    pub latency_ns: BTreeMap<Leg, Summary>,
    /// The flight recorder's dumps (with `--out`).
    pub blackbox: BlackboxReport,
    /// Every syscall of the cycle thread from the end of warm-up, by cycle
    /// (`--audit-syscalls`; none without it).
    #[serde(deserialize_with = "required")]
    pub syscalls: Option<SyscallTally>,
}

/// What the plant's flight recorder kept: the cycles around each incident
/// (safe-state entry, controller silent), one `blackbox-<seq>.csv` each.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BlackboxReport {
    /// Cycles kept before an incident and after it (both 0: recorder off).
    pub before_cycles: u64,
    pub after_cycles: u64,
    /// Incidents the plant reported.
    pub incidents: u64,
    /// The dumps, in the order of their incidents; a failed one names its error.
    pub dumps: Vec<BlackboxDump>,
    /// Incidents after the allowed number of dumps: not dumped.
    pub over_limit: u64,
    /// Dumps dropped because the writer still held the spare ring.
    pub writer_busy: u64,
}

/// One flight-recorder dump.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BlackboxDump {
    /// Its file in the output folder, `blackbox-<incident_seq>.csv`.
    pub file: String,
    pub incident_seq: u64,
    /// `safe_state` or `controller_silent`.
    pub incident: String,
    /// Incidents it covers: the first and those in its post-trigger window.
    pub incidents: u64,
    pub rows: u64,
    pub first_seq: u64,
    pub last_seq: u64,
    /// Why the file was not written (`cannot write <path>: <OS error>`); no file then.
    #[serde(deserialize_with = "required")]
    pub error: Option<String>,
}

/// The controller process's results.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerReport {
    /// [`crate::Document::SCHEMA_VERSION`] of the writer (set by the run's `fill`).
    pub schema_version: u32,
    /// Sensor samples the inbox handed over, END included, each counted as
    /// it came: answered, refused as stale, an END, or the one that showed
    /// another rate ([`ControllerReport::unaccounted_samples`]).
    pub received: u64,
    /// END samples among them.
    pub end_samples: u64,
    /// Sensor samples answered.
    pub answered: u64,
    /// Plants served one after the other: a plant restarted on the same
    /// prefix within `--plant-timeout` is a new episode (seq from 0, a new
    /// publisher), served from the initial estimate, θ and η again.
    pub plant_episodes: u64,
    /// Periods the controller never saw (latest-wins overwrote them, or
    /// before its first / after its last sample); between two samples the
    /// observer coasted over them with the last torque.
    pub gaps: u64,
    /// Gaps longer than the coasting bound (`MAX_COAST_PERIODS`, 32): the
    /// observer kept ẑ, θ and η and continued from the sample's time.
    pub resyncs: u64,
    /// The periods those gaps skipped.
    pub resynced_periods: u64,
    /// Sensor samples not used as sent, by kind.
    pub sensor_rejections: guard::SensorRejections,
    /// Sensor samples from publishers that are not the plant's (no
    /// process of the plant's claim), set aside unread.
    #[serde(default)]
    pub foreign_sensors: Foreign,
    pub allocations_in_cycle: u64,
    pub pool_allocations_in_cycle: u64,
    pub transport_loans_in_cycle: u64,
    pub stopped_by_signal: bool,
    /// Why the run ended.
    pub end_reason: EndReason,
    /// Publishing that failed in the cycle, by kind.
    pub port_failures: PortFailures,
    pub rows_dropped: u64,
    pub rt: Vec<RtStep>,
    /// CPU used from the last warm-up answer (without warm-up: the wait for
    /// the first sample) to the end of the loop.
    pub cpu: CpuReport,
    /// As the plant's: the hybrid wait's naps and margin.
    #[serde(default)]
    pub hybrid: Option<HybridReport>,
    pub latency_ns: BTreeMap<Leg, Summary>,
    /// As the plant's: the cycle thread's syscalls (`--audit-syscalls`).
    #[serde(deserialize_with = "required")]
    pub syscalls: Option<SyscallTally>,
}

impl ControllerReport {
    /// Received samples neither answered, nor refused (stale), nor an END,
    /// nor the sample at another rate that ended the run: must be 0. Each
    /// term is counted on its own, so a sample dropped without a word shows
    /// here (negative: more fates than samples, as wrong).
    pub fn unaccounted_samples(&self) -> i64 {
        let mismatch = u64::from(self.end_reason == EndReason::RateMismatch);
        self.received as i64
            - (self.answered + self.sensor_rejections.stale + self.end_samples + mismatch) as i64
    }
}

/// Why the controller's run ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// The plant said so (its END sample).
    #[default]
    End,
    /// SIGINT or SIGTERM.
    Signal,
    /// No sample within the plant timeout.
    PlantGone,
    /// The plant runs at another rate.
    RateMismatch,
    /// The transport failed (receive error, listener error).
    TransportFailed,
}

impl EndReason {
    /// In declaration order: the names serde gives them.
    const NAMES: [&'static str; 5] = [
        "end",
        "signal",
        "plant-gone",
        "rate-mismatch",
        "transport-failed",
    ];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Failed publishing or receiving in the cycle, by step. None of these stop the loop:
/// the peer sees a miss, and the report says whose it was.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PortFailures {
    /// No sample could be loaned (all in flight).
    pub loan: u64,
    /// A loaned sample could not be sent.
    pub send: u64,
    /// The event notification after a send failed.
    pub notify: u64,
    /// Receiving failed (the subscriber or the listener reported an error).
    pub receive: u64,
}

impl PortFailures {
    /// Counts a failed step; passes a success through.
    #[inline]
    pub fn count(&mut self, r: Result<(), SendFailure>) -> bool {
        match r {
            Ok(()) => return true,
            Err(SendFailure::Loan) => self.loan += 1,
            Err(SendFailure::Send) => self.send += 1,
            Err(SendFailure::Notify) => self.notify += 1,
        }
        false
    }

    pub fn total(&self) -> u64 {
        self.loan + self.send + self.notify + self.receive
    }
}

/// logger-proc's report (`<csv>.json`): what it counted and wrote, and why
/// it ended. logger-proc writes this struct, the launcher reads it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LoggerReport {
    /// [`crate::Document::SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    pub prefix: String,
    pub csv: String,
    pub sensor: StreamCount,
    pub torque: StreamCount,
    pub plant_state: StreamCount,
    pub telemetry: StreamCount,
    pub rows_written: u64,
    pub rows_without_telemetry: u64,
    pub telemetry_unmatched: u64,
    pub end_reason: LoggerEnd,
    /// Why the CSV could not be written to its end.
    #[serde(deserialize_with = "required")]
    pub write_error: Option<String>,
}

/// One stream as the logger saw it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamCount {
    pub received: u64,
    /// Samples set aside unread: from a publisher not of the process that
    /// holds the role's claim (a rogue on the service).
    #[serde(default)]
    pub foreign: u64,
    /// Sequence numbers skipped between two received samples: lost to a
    /// full buffer (or never sent, e.g. torques for missed cycles).
    pub missed: u64,
    /// Of `missed`: the seqs before a new plant episode's first sample
    /// this logger got (a restarted plant's first samples, sent before its
    /// publisher connected to this subscriber).
    pub missed_at_start: u64,
    /// Of `missed`: gaps found in a drain that came back full (as many
    /// samples as the buffer holds), which latest-wins may have overwritten.
    /// A gap in a drain with room cannot have been: that sample was never
    /// published ([`StreamCount::never_published`]).
    pub missed_while_full: u64,
    #[serde(deserialize_with = "required")]
    pub first_seq: Option<u64>,
    #[serde(deserialize_with = "required")]
    pub last_seq: Option<u64>,
    /// Gaps of the drain under way (not yet known to be a full one's).
    #[serde(skip)]
    drain_gaps: u64,
}

impl StreamCount {
    /// Counts a received seq and the gap before it. A seq no newer than
    /// the last is a new plant episode's (a plant restarted on the prefix
    /// counts from 0): the seqs of it before this one were missed.
    pub fn saw(&mut self, seq: u64) {
        self.saw_from(seq, false);
    }

    /// As [`StreamCount::saw`]; `new_publisher`: the first sample of a
    /// publisher other than the last one's, a new episode whatever its seq.
    pub fn saw_from(&mut self, seq: u64, new_publisher: bool) {
        self.received += 1;
        if let (Some(_), true) = (self.last_seq, new_publisher) {
            self.missed += seq;
            self.missed_at_start += seq;
        } else if let Some(last) = self.last_seq {
            if seq > last + 1 {
                self.missed += seq - last - 1;
                self.drain_gaps += seq - last - 1;
            } else if seq <= last {
                self.missed += seq;
                self.missed_at_start += seq;
            }
        } else {
            self.first_seq = Some(seq);
        }
        self.last_seq = Some(seq);
    }

    /// A drain took `taken` samples from a buffer of `buffer`: its gaps
    /// were overwritten in it if it was full, else never published.
    pub fn drained(&mut self, taken: u64, buffer: u64) {
        if taken >= buffer {
            self.missed_while_full += self.drain_gaps;
        }
        self.drain_gaps = 0;
    }

    /// Seqs missed mid-episode in drains with room: samples that never
    /// reached the service (a publisher that skipped them, or failed to
    /// send), counted by this subscriber on its own.
    pub fn never_published(&self) -> u64 {
        self.missed - self.missed_at_start - self.missed_while_full
    }
}

/// Why logger-proc's recording ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LoggerEnd {
    /// The plant's END sample.
    End,
    /// Its `--duration` was up.
    Duration,
    Signal,
    /// No sample for its timeout.
    LoopGone,
}

impl LoggerEnd {
    pub fn name(self) -> &'static str {
        match self {
            Self::End => "end",
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::LoopGone => "loop-gone",
        }
    }
}

impl std::fmt::Display for LoggerEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

crate::document!(PlantReport, "plant-proc's plant.json", 2);

crate::document!(LoggerReport, "logger-proc's report", 2);

crate::document!(ControllerReport, "controller-proc's controller.json", 2);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_count_counts_the_gaps_between_received_samples() {
        let mut c = StreamCount::default();
        for seq in [3, 4, 7, 8, 10] {
            c.saw(seq);
        }
        assert_eq!((c.received, c.missed), (5, 3));
        assert_eq!((c.first_seq, c.last_seq), (Some(3), Some(10)));
    }

    #[test]
    fn logger_ends_are_named_as_serde_names_them() {
        use LoggerEnd::*;
        for r in [End, Duration, Signal, LoopGone] {
            assert_eq!(
                serde_json::to_string(&r).unwrap(),
                format!("\"{}\"", r.name())
            );
        }
    }

    #[test]
    fn end_reasons_are_named_as_serde_names_them() {
        use EndReason::*;
        for r in [End, Signal, PlantGone, RateMismatch, TransportFailed] {
            assert_eq!(
                serde_json::to_string(&r).unwrap(),
                format!("\"{}\"", r.name())
            );
        }
    }
}
