//! The wire types: what a plugged-in plant, controller or logger must speak.
//!
//! Every payload is `#[repr(C)]`, plain old data with explicit padding, and
//! carries a stable `type_name` so that C, C++ and Python peers open the same
//! services. Timestamps are CLOCK_MONOTONIC nanoseconds of the sending host.

use iceoryx2::prelude::ZeroCopySend;

/// Bits of the `flags` fields.
pub mod flags {
    /// Sensor: the plant's last sample; the controller ends its run.
    pub const END: u32 = 1 << 0;
    /// Sensor / plant-state: a warm-up cycle, left out of the statistics.
    pub const WARMUP: u32 = 1 << 1;
    /// Plant-state: no valid torque by the deadline; the fallback was applied.
    pub const MISS: u32 = 1 << 2;
    /// Plant-state: the plant is in its safe state.
    pub const SAFE: u32 = 1 << 3;
    /// Plant-state: a torque sample was rejected (bad value or sequence number).
    pub const REJECTED: u32 = 1 << 4;
    /// Plant-state: the applied torque was limited to u_max.
    pub const SATURATED: u32 = 1 << 5;
    /// Plant-state: the hypervisor took CPU time (steal in `/proc/stat`)
    /// during the last whole second the plant sampled before this cycle.
    pub const STEAL: u32 = 1 << 6;
    /// Plant-state: bits 8..=11 hold the [`MissCause`](super::MissCause)
    /// code of a missed cycle (0 when the cycle was not missed).
    pub const CAUSE_SHIFT: u32 = 8;
    pub const CAUSE_MASK: u32 = 0xF << CAUSE_SHIFT;
}

/// Why a cycle had no valid torque by its deadline, as the plant judged it
/// with what it knows: its own wake-up against t_k and the budget, and the
/// stamps of the late answer if one came before the end of the next
/// cycle's wait. On the wire in plant-state's `flags` bits 8..=11.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
#[repr(u8)]
pub enum MissCause {
    /// The plant published the sample too late to be answered in time
    /// (its own wake-up took the largest share).
    PlantWokeLate = 1,
    /// The sample reached the controller late (the controller's wake-up or
    /// the sensor leg took the largest share).
    SensorLate = 2,
    /// The controller took too long between receiving and answering.
    ComputeLong = 3,
    /// The answer was sent before the deadline and arrived after it.
    TorqueLate = 4,
    /// No answer to this cycle was seen up to the end of the next cycle's
    /// wait: the controller stalled, froze or is gone.
    NoAnswer = 5,
    /// An answer came in time but was refused (NaN, ∞).
    BadAnswer = 6,
}

impl MissCause {
    pub const ALL: [MissCause; 6] = [
        MissCause::PlantWokeLate,
        MissCause::SensorLate,
        MissCause::ComputeLong,
        MissCause::TorqueLate,
        MissCause::NoAnswer,
        MissCause::BadAnswer,
    ];

    /// Its code in plant-state's `flags` (bits 8..=11).
    #[inline(always)]
    pub const fn bits(self) -> u32 {
        (self as u32) << flags::CAUSE_SHIFT
    }

    /// The cause a plant-state's `flags` carry, if any.
    #[inline]
    pub fn of_flags(f: u32) -> Option<MissCause> {
        let code = (f & flags::CAUSE_MASK) >> flags::CAUSE_SHIFT;
        MissCause::ALL.into_iter().find(|c| *c as u32 == code)
    }

    /// Its name in reports, `summary.json` and `bench top`.
    pub fn name(self) -> &'static str {
        match self {
            MissCause::PlantWokeLate => "plant_woke_late",
            MissCause::SensorLate => "sensor_late",
            MissCause::ComputeLong => "compute_long",
            MissCause::TorqueLate => "torque_late",
            MissCause::NoAnswer => "no_answer",
            MissCause::BadAnswer => "bad_answer",
        }
    }
}

impl std::fmt::Display for MissCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// `<prefix>/owner/plant` and `<prefix>/owner/controller`: the service's one
/// publisher is the process that holds the role on the prefix. Nothing
/// needs to be sent; holding the publisher is the claim.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("flexjoint::Owner")]
#[repr(C)]
pub struct Owner {
    /// The owner's process id.
    pub pid: u64,
}

/// `<prefix>/sensor`, published by the plant at the start of each period.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("flexjoint::SensorSample")]
#[repr(C)]
pub struct SensorSample {
    /// Period index k, from 0, continuous.
    pub seq: u64,
    /// When the plant published the sample.
    pub t_sample_ns: u64,
    /// Simulated time `k T` (s).
    pub sim_time: f64,
    /// Measured motor angle `y = q2` (rad).
    pub y: f64,
    pub flags: u32,
    pub reserved: u32,
}

/// `<prefix>/torque`, the controller's answer to one sensor sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("flexjoint::TorqueSample")]
#[repr(C)]
pub struct TorqueSample {
    /// The `seq` of the sensor sample this answers.
    pub seq: u64,
    /// Echo of the sensor sample's `t_sample_ns`.
    pub t_sample_ns: u64,
    /// When the controller received the sensor sample.
    pub t_recv_ns: u64,
    /// When the controller published this answer.
    pub t_send_ns: u64,
    /// Motor torque to apply over the period (N·m).
    pub u: f64,
    pub flags: u32,
    pub reserved: u32,
}

/// `<prefix>/plant-state`, ground truth after each period's torque is known.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("flexjoint::PlantState")]
#[repr(C)]
pub struct PlantState {
    pub seq: u64,
    pub t_sample_ns: u64,
    /// When the plant received the torque (0 on a miss).
    pub t_torque_ns: u64,
    pub sim_time: f64,
    /// `[q1, q1', q2, q2']` at `sim_time`, before this period's torque acts.
    pub x: [f64; 4],
    /// Torque applied over the period (N·m).
    pub u: f64,
    pub flags: u32,
    /// Consecutive misses up to and including this period.
    pub miss_run: u32,
}

/// `<prefix>/telemetry`, the observer-controller's state for each answer.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("flexjoint::Telemetry")]
#[repr(C)]
pub struct Telemetry {
    pub seq: u64,
    pub t_recv_ns: u64,
    pub t_send_ns: u64,
    /// ẑ the law used.
    pub z_hat: [f64; 4],
    /// Observer switching gains θ.
    pub theta: [f64; 4],
    /// Controller switching gain η.
    pub eta: f64,
    /// Sliding variable S.
    pub s: f64,
    /// Reference yr.
    pub yr: f64,
    /// Torque sent.
    pub u: f64,
    /// Receive to publish, the controller's share of the round trip.
    pub compute_ns: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cause_round_trips_through_the_flags_without_touching_other_bits() {
        let others = flags::MISS | flags::SAFE | flags::STEAL | flags::SATURATED;
        for c in MissCause::ALL {
            let f = others | c.bits();
            assert_eq!(MissCause::of_flags(f), Some(c));
            assert_eq!(f & !flags::CAUSE_MASK, others);
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()));
        }
        assert_eq!(MissCause::of_flags(others), None);
        assert_eq!(MissCause::of_flags(15 << flags::CAUSE_SHIFT), None);
    }
    use std::mem::{align_of, offset_of, size_of};

    /// The byte layout docs/wire-contract.md documents.
    #[test]
    fn layouts_match_the_documented_contract() {
        assert_eq!(
            (size_of::<SensorSample>(), align_of::<SensorSample>()),
            (40, 8)
        );
        assert_eq!(
            [
                offset_of!(SensorSample, seq),
                offset_of!(SensorSample, t_sample_ns),
                offset_of!(SensorSample, sim_time),
                offset_of!(SensorSample, y),
                offset_of!(SensorSample, flags),
                offset_of!(SensorSample, reserved)
            ],
            [0, 8, 16, 24, 32, 36]
        );
        assert_eq!(
            (size_of::<TorqueSample>(), align_of::<TorqueSample>()),
            (48, 8)
        );
        assert_eq!(
            [
                offset_of!(TorqueSample, seq),
                offset_of!(TorqueSample, t_sample_ns),
                offset_of!(TorqueSample, t_recv_ns),
                offset_of!(TorqueSample, t_send_ns),
                offset_of!(TorqueSample, u),
                offset_of!(TorqueSample, flags),
                offset_of!(TorqueSample, reserved)
            ],
            [0, 8, 16, 24, 32, 40, 44]
        );
        assert_eq!((size_of::<PlantState>(), align_of::<PlantState>()), (80, 8));
        assert_eq!(
            [
                offset_of!(PlantState, seq),
                offset_of!(PlantState, t_sample_ns),
                offset_of!(PlantState, t_torque_ns),
                offset_of!(PlantState, sim_time),
                offset_of!(PlantState, x),
                offset_of!(PlantState, u),
                offset_of!(PlantState, flags),
                offset_of!(PlantState, miss_run)
            ],
            [0, 8, 16, 24, 32, 64, 72, 76]
        );
        assert_eq!((size_of::<Telemetry>(), align_of::<Telemetry>()), (128, 8));
        assert_eq!(
            [
                offset_of!(Telemetry, seq),
                offset_of!(Telemetry, t_recv_ns),
                offset_of!(Telemetry, t_send_ns),
                offset_of!(Telemetry, z_hat),
                offset_of!(Telemetry, theta),
                offset_of!(Telemetry, eta),
                offset_of!(Telemetry, s),
                offset_of!(Telemetry, yr),
                offset_of!(Telemetry, u),
                offset_of!(Telemetry, compute_ns)
            ],
            [0, 8, 16, 24, 56, 88, 96, 104, 112, 120]
        );
    }
}
