//! Rogue peers on the loop's own services: what any process of the same
//! user may do to them, since iceoryx2 admits several publishers and
//! subscribers on each (for links' relays and observers). A flood
//! publishes forged samples as fast as it can, each claiming the seq
//! after the latest real one it saw; a hoard subscribes and never
//! releases what it received; a churn opens a publisher, sends one
//! forged sample and closes it, again and again. The loop must end every
//! cycle on time, set the forged samples aside counted (`foreign_*` in
//! its reports), and lose nothing of its own (docs/reliability.md §12).
//! `bench chaos-flood` runs one; the storm and the tests start that.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use common::channel::{self, ChannelError, Kind, ServiceNames};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use iceoryx2::prelude::ZeroCopySend;

/// A forged sample: the seq it claims, values no real peer would send.
pub trait Forge: std::fmt::Debug + ZeroCopySend + Copy + 'static {
    fn seq(&self) -> u64;
    fn forged(seq: u64, now_ns: u64) -> Self;
}

/// An angle, a torque, a state a thousand times any real one.
const FORGED: f64 = 1.0e3;

impl Forge for SensorSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn forged(seq: u64, now_ns: u64) -> Self {
        Self {
            seq,
            t_sample_ns: now_ns,
            y: FORGED,
            ..Self::default()
        }
    }
}

impl Forge for TorqueSample {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn forged(seq: u64, now_ns: u64) -> Self {
        Self {
            seq,
            t_sample_ns: now_ns,
            t_recv_ns: now_ns,
            t_send_ns: now_ns,
            u: FORGED,
            ..Self::default()
        }
    }
}

impl Forge for PlantState {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn forged(seq: u64, now_ns: u64) -> Self {
        Self {
            seq,
            t_sample_ns: now_ns,
            x: [FORGED; 4],
            ..Self::default()
        }
    }
}

impl Forge for Telemetry {
    fn seq(&self) -> u64 {
        self.seq
    }
    fn forged(seq: u64, now_ns: u64) -> Self {
        Self {
            seq,
            t_recv_ns: now_ns,
            t_send_ns: now_ns,
            eta: FORGED,
            ..Self::default()
        }
    }
}

/// Which of the loop's services.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Service {
    Sensor,
    Torque,
    PlantState,
    Telemetry,
}

/// What the rogue does there.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Forged samples as fast as it can.
    Flood,
    /// Subscribes, takes what it may and never releases it.
    Hoard,
    /// A publisher opened, one forged sample, closed; again.
    Churn,
}

/// What a rogue did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Flooded {
    /// Forged samples it sent.
    pub sent: u64,
    /// Publishers it opened.
    pub publishers: u64,
    /// Samples it took and held.
    pub held: u64,
    /// Publishers it asked for and was refused: the service had no slot
    /// for it (no link slots, `channel::LINK_SLOTS_VAR`).
    #[serde(default)]
    pub refused: u64,
}

/// Runs a rogue on `service` of `prefix` for `duration`, or until a stop
/// is requested.
pub fn flood(
    prefix: &str,
    service: Service,
    mode: Mode,
    duration: Duration,
) -> Result<Flooded, ChannelError> {
    let names = ServiceNames::new(prefix)?;
    let (name, kind) = match service {
        Service::Sensor => (&names.sensor, Kind::Loop),
        Service::Torque => (&names.torque, Kind::Loop),
        Service::PlantState => (&names.plant_state, Kind::Observation),
        Service::Telemetry => (&names.telemetry, Kind::Observation),
    };
    let until = Instant::now() + duration;
    match service {
        Service::Sensor => run::<SensorSample>(name, kind, mode, until),
        Service::Torque => run::<TorqueSample>(name, kind, mode, until),
        Service::PlantState => run::<PlantState>(name, kind, mode, until),
        Service::Telemetry => run::<Telemetry>(name, kind, mode, until),
    }
}

fn run<T: Forge>(
    name: &iceoryx2::prelude::ServiceName,
    kind: Kind,
    mode: Mode,
    until: Instant,
) -> Result<Flooded, ChannelError> {
    let node = channel::node("rogue")?;
    let service = channel::pubsub::<T>(&node, name, kind)?;
    // It reads the service too: the seq to forge comes from the real peer.
    let eyes = channel::subscriber(&service, 1)?;
    let mut done = Flooded::default();
    let mut latest = 0;
    let going = || Instant::now() < until && !common::rt::stop_requested();
    match mode {
        Mode::Flood => {
            // Refused while the service has no free slot: it asks again
            // each millisecond, and floods once one frees.
            let mut publisher = None;
            while going() {
                let Some(p) = publisher.as_ref() else {
                    match open_publisher(&service, &mut done) {
                        Some(p) => publisher = Some(p),
                        None => std::thread::sleep(Duration::from_millis(1)),
                    }
                    continue;
                };
                let own = p.id().value();
                while let Ok(Some(s)) = eyes.receive() {
                    if s.header().publisher_id().value() != own {
                        latest = latest.max(s.seq());
                    }
                }
                if channel::publish(p, T::forged(latest + 1, common::rt::now_ns())).is_ok() {
                    done.sent += 1;
                }
            }
        }
        Mode::Hoard => {
            let mut held = Vec::new();
            while going() {
                match eyes.receive() {
                    Ok(Some(s)) => held.push(s),
                    _ => std::thread::sleep(Duration::from_millis(1)),
                }
                done.held = held.len() as u64;
            }
        }
        Mode::Churn => {
            while going() {
                while let Ok(Some(s)) = eyes.receive() {
                    latest = latest.max(s.seq());
                }
                let Some(publisher) = open_publisher(&service, &mut done) else {
                    continue;
                };
                if channel::publish(&publisher, T::forged(latest + 1, common::rt::now_ns())).is_ok()
                {
                    done.sent += 1;
                }
            }
        }
    }
    Ok(done)
}

/// A publisher on `service`, counted as opened or refused.
fn open_publisher<T: Forge>(
    service: &channel::PubSubFactory<channel::Ipc, T, ()>,
    done: &mut Flooded,
) -> Option<channel::Publisher<channel::Ipc, T, ()>> {
    match channel::publisher(service) {
        Ok(p) => {
            done.publishers += 1;
            Some(p)
        }
        Err(_) => {
            done.refused += 1;
            None
        }
    }
}
