//! The bag's topics, under `/flexjoint`: standard messages for every
//! signal a ROS 2 tool plots (`sensor_msgs/JointState` for the joints,
//! `std_msgs/Float64` for the scalars), the project's own
//! (`flexjoint_msgs`) only for what no standard type carries. A row's
//! messages come from the same values as the Foxglove channels
//! ([`crate::topics::messages`]), at the same stages.

use serde::Serialize;

use common::config::ModelConfig;
use flexjoint_recording::{parts, Row};

use super::interfaces::{MsgType, CYCLE, FLOAT64, INCIDENT, JOINT_STATE, OBSERVER_CONTROLLER};
use super::messages::{Cycle, Float64, Header, Incident, JointState, ObserverController};
use crate::cycle::{Incident as Happened, Stages};
use crate::facts::Facts;

/// A topic: its name and type, and what it carries.
#[derive(Clone, Copy, Debug)]
pub struct Topic {
    pub name: &'static str,
    pub ty: MsgType,
}

pub const MEASURED: usize = 0;
pub const REFERENCE: usize = 1;
pub const TRACKING_ERROR: usize = 2;
pub const TORQUE_COMMAND: usize = 3;
pub const JOINT_STATES: usize = 4;
pub const CYCLE_TOPIC: usize = 5;
pub const ESTIMATED: usize = 6;
pub const OBSERVER: usize = 7;
pub const INCIDENTS: usize = 8;

/// Every topic, in the order of their channels.
pub const TOPICS: [Topic; 9] = [
    // The sensor sample: the motor's encoder, as a driver publishes it.
    Topic {
        name: "/flexjoint/measured_joint_states",
        ty: JOINT_STATE,
    },
    Topic {
        name: "/flexjoint/reference",
        ty: FLOAT64,
    },
    Topic {
        name: "/flexjoint/tracking_error",
        ty: FLOAT64,
    },
    // The torque the controller sent.
    Topic {
        name: "/flexjoint/torque_command",
        ty: FLOAT64,
    },
    // The plant's true state and the torque it applied.
    Topic {
        name: "/flexjoint/joint_states",
        ty: JOINT_STATE,
    },
    Topic {
        name: "/flexjoint/cycle",
        ty: CYCLE,
    },
    // The observer's estimate in joint terms.
    Topic {
        name: "/flexjoint/estimated_joint_states",
        ty: JOINT_STATE,
    },
    Topic {
        name: "/flexjoint/observer_controller",
        ty: OBSERVER_CONTROLLER,
    },
    Topic {
        name: "/flexjoint/incidents",
        ty: INCIDENT,
    },
];

/// The QoS every topic is offered with, as metadata.yaml version 8 and
/// Humble's rosbag2 write it (a YAML list in a string, the policies as
/// rmw's integers): reliable, volatile, keep the last 10, no deadline,
/// lifespan or lease; liveliness automatic. `ros2 bag play` publishes so,
/// and a reliable publisher serves best-effort subscribers too.
pub const OFFERED_QOS: &str = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n  avoid_ros_namespace_conventions: false";

/// The joints' names in a `JointState`.
const LINK_AND_MOTOR: [&str; 2] = ["link", "motor"];
const MOTOR: [&str; 1] = ["motor"];

/// Where a row's messages go: `topic`, at `monotonic_ns` (the stage the
/// message stands for, which becomes its log time).
pub trait Sink {
    fn put<T: Serialize>(&mut self, topic: usize, monotonic_ns: u64, msg: &T);
}

/// The messages of `row`, its stages and its incidents, into `out`.
pub fn row(
    row: &Row,
    stages: &Stages,
    facts: &Facts,
    incidents: &[(Happened, u64)],
    out: &mut impl Sink,
) {
    let m = crate::topics::messages(row, stages, facts);
    let stamp = Header::at(facts.wall.unix_ns(stages.sample));
    if let Some((t, s)) = &m.sensor {
        out.put(
            MEASURED,
            *t,
            &JointState {
                header: stamp,
                name: &MOTOR,
                position: &[s.y],
                velocity: &[],
                effort: &[],
            },
        );
        if let (Some(yr), Some(e)) = (s.yr, s.error) {
            out.put(REFERENCE, *t, &Float64 { data: yr });
            out.put(TRACKING_ERROR, *t, &Float64 { data: e });
        }
    }
    if let Some((t, q)) = &m.torque {
        out.put(TORQUE_COMMAND, *t, &Float64 { data: q.u });
    }
    if let Some((t, p)) = &m.plant_state {
        plant(
            row,
            stages,
            stamp,
            (*t, p),
            m.torque.as_ref().map(|(_, q)| q),
            out,
        );
    }
    if let Some((t, g)) = &m.telemetry {
        observer(facts, stamp, (*t, g), out);
    }
    for (i, t) in incidents {
        out.put(
            INCIDENTS,
            *t,
            &Incident {
                header: Header::at(facts.wall.unix_ns(*t)),
                seq: row.seq,
                kind: i.kind(),
                cause: i.cause().unwrap_or(""),
            },
        );
    }
}

/// The plant's state (`joint_states`) and the cycle's account (`cycle`).
fn plant(
    row: &Row,
    stages: &Stages,
    stamp: Header,
    (t, p): (u64, &crate::topics::PlantState),
    torque: Option<&crate::topics::Torque>,
    out: &mut impl Sink,
) {
    // The link is driven through the spring, not by a torque of its own.
    out.put(
        JOINT_STATES,
        t,
        &JointState {
            header: stamp,
            name: &LINK_AND_MOTOR,
            position: &[p.q1, p.q2],
            velocity: &[p.q1_dot, p.q2_dot],
            effort: &[f64::NAN, p.u_applied],
        },
    );
    let own = |v: Option<u64>| v.unwrap_or(0);
    let us = |v: Option<f64>| v.unwrap_or(f64::NAN);
    let l = p.latency_us;
    out.put(
        CYCLE_TOPIC,
        t,
        &Cycle {
            header: stamp,
            seq: p.seq,
            t_due_ns: own(stages.due),
            t_sample_ns: p.t_sample_ns,
            t_recv_ns: own(torque.and_then(|q| q.t_recv_ns)),
            t_send_ns: own(torque.and_then(|q| q.t_send_ns)),
            t_torque_ns: own(stages.torque),
            wake_us: us(l.wake),
            sensor_us: us(l.sensor),
            compute_us: us(l.compute),
            torque_us: us(l.torque),
            round_trip_us: us(l.round_trip),
            miss: p.miss,
            cause: p.cause.unwrap_or(""),
            miss_run: p.miss_run,
            coasted: if row.has(parts::TORQUE) {
                row.coasted
            } else {
                0
            },
            safe: p.safe,
            rejected: p.rejected,
            saturated: p.saturated,
            steal: p.steal,
            warmup: p.warmup,
        },
    );
}

/// The observer's estimate in joint terms and the law's own terms.
fn observer(
    facts: &Facts,
    stamp: Header,
    (t, g): (u64, &crate::topics::Telemetry),
    out: &mut impl Sink,
) {
    let (position, velocity) = estimated_joints(&g.z_hat, facts.model.as_ref());
    let (both, motor) = ([f64::NAN, g.u], [g.u]);
    let two = position.len() == 2;
    out.put(
        ESTIMATED,
        t,
        &JointState {
            header: stamp,
            name: if two { &LINK_AND_MOTOR } else { &MOTOR },
            position: &position,
            velocity: &velocity,
            effort: if two { &both } else { &motor },
        },
    );
    out.put(
        OBSERVER,
        t,
        &ObserverController {
            header: stamp,
            seq: g.seq,
            z_hat: g.z_hat,
            theta: g.theta,
            eta: g.eta,
            s: g.s,
        },
    );
}

/// ẑ in joint terms, (positions, rates) of [link, motor]: the inverse of
/// the observer's change of coordinates (docs/architecture.md, model.md
/// §2) on the controller's own model, x1 = (ẑ3 + B̂m ẑ2 + K̂m ẑ1) / K̂m and
/// x2 = (ẑ4 + B̂m ẑ3 + K̂m ẑ2) / K̂m; the motor's alone when the recording
/// names no scenario (ẑ1 and ẑ2 are its angle and rate whatever the model).
pub fn estimated_joints(z: &[f64; 4], model: Option<&ModelConfig>) -> (Vec<f64>, Vec<f64>) {
    match model {
        Some(m) => (
            vec![(z[2] + m.bm * z[1] + m.km * z[0]) / m.km, z[0]],
            vec![(z[3] + m.bm * z[2] + m.km * z[1]) / m.km, z[1]],
        ),
        None => (vec![z[0]], vec![z[1]]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::config::Config;

    /// The link's estimate is the plant's link where ẑ = T(x) on the
    /// model: T by model.md §2, forwards here, backwards in the export.
    #[test]
    fn the_estimate_in_joint_terms_inverts_the_observers_coordinates() {
        let m = Config::default().model;
        let x = [0.3, -1.2, 0.25, 0.7];
        let (km, bm) = (m.km, m.bm);
        let z = [
            x[2],
            x[3],
            -bm * x[3] + km * (x[0] - x[2]),
            (bm * bm - km) * x[3] - bm * km * (x[0] - x[2]) + km * x[1],
        ];
        let (p, v) = estimated_joints(&z, Some(&m));
        for (got, want) in [(p[0], x[0]), (v[0], x[1]), (p[1], x[2]), (v[1], x[3])] {
            assert!((got - want).abs() < 1e-12, "{got} against {want}");
        }
        assert_eq!(estimated_joints(&z, None), (vec![x[2]], vec![x[3]]));
    }

    #[test]
    fn topic_names_are_ros_names_under_one_namespace_and_each_type_has_a_schema() {
        for t in TOPICS {
            let rest = t.name.strip_prefix("/flexjoint/").expect(t.name);
            assert!(
                rest.chars().all(|c| c.is_ascii_lowercase() || c == '_') && !rest.starts_with('_'),
                "{}",
                t.name
            );
            super::super::interfaces::schema(&t.ty).unwrap();
        }
    }
}
