//! The five channels of an export, as Foxglove shows them: one per service
//! of the wire contract and one of incidents. Each message is a JSON
//! object whose JSON schema is derived from its type, so Foxglove's Plot
//! panel offers every field without configuration (`/sensor.y`,
//! `/plant_state.latency_us.round_trip`, …). The CLOCK_MONOTONIC stamps of
//! the wire stay in the messages (`t_*_ns`); each message's MCAP
//! `log_time` is its stage on the wall clock.
//!
//! JSON has no NaN or infinity: a value that is not finite (a NaN torque
//! the plant refused) is `null`.

use schemars::JsonSchema;
use serde::Serialize;

use common::msg::flags;
use flexjoint_recording::{parts, Row};

use crate::cycle::{Incident, Legs, Stages};
use crate::facts::Facts;

/// The channels' topics, in the order they are advertised.
pub const SENSOR: &str = "/sensor";
pub const TORQUE: &str = "/torque";
pub const PLANT_STATE: &str = "/plant_state";
pub const TELEMETRY: &str = "/telemetry";
pub const INCIDENTS: &str = "/incidents";
pub const ALL: [&str; 5] = [SENSOR, TORQUE, PLANT_STATE, TELEMETRY, INCIDENTS];

/// `<prefix>/sensor`: the motor angle the plant published, and the
/// reference it is to track.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Sensor {
    pub seq: u64,
    /// CLOCK_MONOTONIC when the plant published it.
    pub t_sample_ns: u64,
    /// k T (s).
    pub sim_time: f64,
    /// The measured motor angle q2 (rad).
    pub y: f64,
    /// The reference at `sim_time` (rad), from the recording's scenario;
    /// null when the recording names none.
    pub yr: Option<f64>,
    /// y − yr (rad).
    pub error: Option<f64>,
    /// A warm-up cycle (left out of the statistics).
    pub warmup: bool,
}

/// `<prefix>/torque`: the controller's answer as it sent it.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Torque {
    pub seq: u64,
    /// The torque sent (N m).
    pub u: f64,
    /// CLOCK_MONOTONIC: the sample's stamp, when the controller received
    /// it, when it sent this. Null where the observer lost the sensor
    /// sample of the seq: a row keeps the torque's stamps relative to it.
    pub t_sample_ns: Option<u64>,
    pub t_recv_ns: Option<u64>,
    pub t_send_ns: Option<u64>,
    /// Periods the controller coasted over before this answer.
    pub coasted: u32,
}

/// `<prefix>/plant-state`: the true state over the period, what the plant
/// applied, how the cycle went, and its latency legs.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct PlantState {
    pub seq: u64,
    pub t_sample_ns: u64,
    /// Link angle and rate, motor angle and rate: x = [q1, q1', q2, q2'].
    pub q1: f64,
    pub q1_dot: f64,
    pub q2: f64,
    pub q2_dot: f64,
    /// The torque applied over the period (N m).
    pub u_applied: f64,
    /// No valid torque by the deadline; `cause` names why.
    pub miss: bool,
    pub cause: Option<&'static str>,
    /// Consecutive misses up to this cycle.
    pub miss_run: u32,
    pub safe: bool,
    pub rejected: bool,
    pub saturated: bool,
    /// The hypervisor took CPU time in the last whole second.
    pub steal: bool,
    pub warmup: bool,
    /// The cycle's legs in µs (null where the row does not know them).
    pub latency_us: LatencyUs,
}

/// The legs of `bench pair`'s table, in µs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
pub struct LatencyUs {
    pub wake: Option<f64>,
    pub sensor: Option<f64>,
    pub compute: Option<f64>,
    pub torque: Option<f64>,
    pub round_trip: Option<f64>,
}

impl From<Legs> for LatencyUs {
    fn from(l: Legs) -> Self {
        let us = |ns: Option<u64>| ns.map(|n| n as f64 / 1e3);
        Self {
            wake: us(l.wake),
            sensor: us(l.sensor),
            compute: us(l.compute),
            torque: us(l.torque),
            round_trip: us(l.round_trip),
        }
    }
}

/// `<prefix>/telemetry`: the observer's estimate and the adaptive gains.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct Telemetry {
    pub seq: u64,
    pub u: f64,
    /// ẑ, the observer's state estimate.
    pub z_hat: [f64; 4],
    /// θ, the adaptive gains.
    pub theta: [f64; 4],
    /// η, the adaptive switching gain.
    pub eta: f64,
    /// s, the sliding variable.
    pub s: f64,
}

/// What happened at a seq: `kind` is one of `episode_start`,
/// `episode_end`, `miss` (with its `cause`), `safe_enter`, `safe_exit`,
/// `lost`.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
pub struct IncidentMsg {
    pub seq: u64,
    pub kind: &'static str,
    pub cause: Option<&'static str>,
    /// CLOCK_MONOTONIC of the incident.
    pub t_ns: u64,
}

/// One row's messages, each with its CLOCK_MONOTONIC time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Messages {
    pub sensor: Option<(u64, Sensor)>,
    pub torque: Option<(u64, Torque)>,
    pub plant_state: Option<(u64, PlantState)>,
    pub telemetry: Option<(u64, Telemetry)>,
}

/// The messages of `row`, at the stages of `stages` (its own, or a
/// stand-in for a row whose sample was lost).
pub fn messages(row: &Row, stages: &Stages, facts: &Facts) -> Messages {
    let yr = row
        .has(parts::SAMPLE)
        .then(|| facts.yr(row.sim_time))
        .flatten();
    let warmup = row.sample_flags & flags::WARMUP != 0;
    Messages {
        sensor: row.has(parts::SAMPLE).then(|| {
            (
                stages.sample,
                Sensor {
                    seq: row.seq,
                    t_sample_ns: row.t_sample_ns,
                    sim_time: row.sim_time,
                    y: row.y,
                    yr,
                    error: yr.map(|r| row.y - r),
                    warmup,
                },
            )
        }),
        torque: row.has(parts::TORQUE).then(|| {
            // Without its sample the row's torque stamps (kept relative to
            // the sample's) are unknown, and `stages` is a stand-in.
            let own = row.has(parts::SAMPLE);
            (
                stages.sent.unwrap_or(stages.sample),
                Torque {
                    seq: row.seq,
                    u: row.u,
                    t_sample_ns: own.then_some(row.t_sample_ns),
                    t_recv_ns: stages.received.filter(|_| own),
                    t_send_ns: stages.sent.filter(|_| own),
                    coasted: row.coasted,
                },
            )
        }),
        plant_state: row
            .has(parts::STATE)
            .then(|| (state_time(stages, facts), plant_state(row, stages))),
        telemetry: row.has(parts::TELEMETRY).then(|| {
            (
                stages.sent.unwrap_or(stages.sample),
                Telemetry {
                    seq: row.seq,
                    u: row.u,
                    z_hat: row.z_hat,
                    theta: row.theta,
                    eta: row.eta,
                    s: row.s,
                },
            )
        }),
    }
}

/// Plant-state goes out at the end of the plant's cycle: its deadline
/// (or its late wake-up, or the answer, whichever came last) when the
/// budget is known, else when it had the answer, else its sample.
fn state_time(stages: &Stages, facts: &Facts) -> u64 {
    match stages.deadline(facts.budget_ns) {
        Some(d) => d.max(stages.sample).max(stages.torque.unwrap_or(0)),
        None => stages
            .torque
            .or(stages.answer_seen)
            .unwrap_or(stages.sample),
    }
}

fn plant_state(row: &Row, stages: &Stages) -> PlantState {
    let f = row.state_flags;
    let on = |bit: u32| f & bit != 0;
    let miss = on(flags::MISS);
    PlantState {
        seq: row.seq,
        t_sample_ns: row.t_sample_ns,
        q1: row.x[0],
        q1_dot: row.x[1],
        q2: row.x[2],
        q2_dot: row.x[3],
        u_applied: row.u_applied,
        miss,
        cause: miss
            .then(|| Incident::Miss(common::msg::MissCause::of_flags(f)).cause())
            .flatten(),
        miss_run: row.miss_run,
        safe: on(flags::SAFE),
        rejected: on(flags::REJECTED),
        saturated: on(flags::SATURATED),
        steal: on(flags::STEAL),
        warmup: on(flags::WARMUP),
        latency_us: stages.legs().into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walk::Walk;
    use flexjoint_recording::Meta;

    #[test]
    fn a_torque_whose_sample_was_lost_has_no_stamps_and_keeps_its_u() {
        let meta = Meta::new("test", "p", 1000.0);
        let mut walk = Walk::new(Facts::of(&meta, None));
        let mut whole = Row::new(0);
        whole.parts = parts::SAMPLE | parts::TORQUE | parts::ANSWERED;
        whole.t_sample_ns = 5_000_000;
        whole.recv_ns = 3_000;
        whole.compute_ns = 1_000;
        whole.u = 1.5;
        let stages = walk.row(&whole, |_, _| {});
        let (_, t) = messages(&whole, &stages, &walk.facts).torque.unwrap();
        assert_eq!(
            (t.t_sample_ns, t.t_recv_ns, t.t_send_ns),
            (Some(5_000_000), Some(5_003_000), Some(5_004_000))
        );
        let mut lost = whole;
        lost.seq = 1;
        lost.parts = parts::TORQUE | parts::ANSWERED;
        lost.t_sample_ns = 0;
        lost.u = 2.5;
        let stages = walk.row(&lost, |_, _| {});
        let m = messages(&lost, &stages, &walk.facts);
        let (_, t) = m.torque.unwrap();
        assert_eq!(
            (t.t_sample_ns, t.t_recv_ns, t.t_send_ns, t.u),
            (None, None, None, 2.5)
        );
        assert!(m.sensor.is_none());
    }
}
