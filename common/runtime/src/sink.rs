//! Where the runner hands each finished cycle besides the wire: the flight
//! recorder, the binary recording. A sink is called in the cycle, so it
//! must not allocate, lock, print or block: it copies the row into memory
//! it set up before the first cycle and leaves any I/O to a thread of its
//! own.

use flexjoint_wire::msg::{PlantState, SensorSample, Telemetry, TorqueSample};

/// Bits of [`PlantCycle::has`].
pub mod has {
    /// `answer` holds the torque sample that answered this cycle (in time,
    /// refused, or late: the late one explains the miss).
    pub const ANSWER: u32 = 1 << 0;
    /// `answer` arrived after the deadline (seen in the next cycle's wait).
    pub const LATE_ANSWER: u32 = 1 << 1;
    /// `telemetry` holds the controller's telemetry for this seq.
    pub const TELEMETRY: u32 = 1 << 2;
}

/// One plant cycle as the plant saw it. Finished one cycle later, once a
/// late answer and the controller's telemetry have had their chance to
/// come, so `state.flags` carries the final miss cause.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct PlantCycle {
    /// t_k, the scheduled start (lockstep: when the previous answer was applied).
    pub t_scheduled_ns: u64,
    /// When the plant had the answer (0: none).
    pub t_answer_seen_ns: u64,
    pub sample: SensorSample,
    pub answer: TorqueSample,
    pub state: PlantState,
    pub telemetry: Telemetry,
    /// Which of the parts above are filled ([`has`]).
    pub has: u32,
    pub reserved: u32,
}

/// Why the plant asks its sinks to keep what they hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Incident {
    /// The watchdog entered the safe state at this seq.
    SafeState,
    /// The controller has not answered for [`CONTROLLER_SILENT_CYCLES`] cycles in a row
    /// (with the watchdog off, the only sign it vanished).
    ControllerSilent,
}

/// Cycles without any answer after which the plant reports [`Incident::ControllerSilent`].
pub const CONTROLLER_SILENT_CYCLES: u64 = 100;

/// Receives the plant's finished cycles.
pub trait PlantSink {
    /// One finished cycle, in seq order, warm-up included.
    fn cycle(&mut self, row: &PlantCycle);
    /// Something happened at `seq` (the cycle rows up to `seq - 1` were
    /// already handed over).
    fn incident(&mut self, seq: u64, what: Incident);
}

/// No sink.
impl PlantSink for () {
    #[inline(always)]
    fn cycle(&mut self, _: &PlantCycle) {}
    #[inline(always)]
    fn incident(&mut self, _: u64, _: Incident) {}
}

impl<A: PlantSink, B: PlantSink> PlantSink for (A, B) {
    #[inline(always)]
    fn cycle(&mut self, row: &PlantCycle) {
        self.0.cycle(row);
        self.1.cycle(row);
    }
    #[inline(always)]
    fn incident(&mut self, seq: u64, what: Incident) {
        self.0.incident(seq, what);
        self.1.incident(seq, what);
    }
}

/// One answered sensor sample as the controller saw it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct ControllerCycle {
    /// The sample as received (its `y` is what the observer used).
    pub sample: SensorSample,
    /// The answer as published (after any test-tool corruption).
    pub torque: TorqueSample,
    pub telemetry: Telemetry,
    /// Periods coasted over before this sample (seq jump).
    pub coasted: u64,
}

/// Receives the controller's answered samples.
pub trait ControllerSink {
    fn answered(&mut self, row: &ControllerCycle);
}

impl ControllerSink for () {
    #[inline(always)]
    fn answered(&mut self, _: &ControllerCycle) {}
}

impl<A: ControllerSink, B: ControllerSink> ControllerSink for (A, B) {
    #[inline(always)]
    fn answered(&mut self, row: &ControllerCycle) {
        self.0.answered(row);
        self.1.answered(row);
    }
}
