//! The plant's ends of the wire, and the wait for a controller.

use std::time::Duration;

use common::channel::{self, ChannelError, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, SensorSample, TorqueSample};
use common::port::Sender;
use common::rt::{self, Wake};
use common::wait::{Receiver, WaitStrategy};
use iceoryx2::prelude::PortFactory;

use crate::args::PlantError;

/// How the plant waits for t_k under each strategy: the event strategy
/// sleeps (nothing notifies the plant of time).
pub fn wake(strategy: WaitStrategy, margin_ns: u64) -> Wake {
    match strategy {
        WaitStrategy::Spin => Wake::Spin,
        WaitStrategy::Event => Wake::Sleep,
        WaitStrategy::Hybrid => Wake::Hybrid { margin_ns },
    }
}

pub type CyclePorts =
    flexjoint_runtime::PlantPorts<Sender<SensorSample>, Sender<PlantState>, Receiver<TorqueSample>>;

/// The services and ports; the node is kept alive with them.
pub struct Ports {
    pub cycle: CyclePorts,
    sensor_svc: PubSubFactory<Ipc, SensorSample, ()>,
    torque_svc: PubSubFactory<Ipc, TorqueSample, ()>,
    _node: iceoryx2::node::Node<Ipc>,
}

pub fn open(prefix: &str, strategy: WaitStrategy, margin_ns: u64) -> Result<Ports, ChannelError> {
    let names = ServiceNames::new(prefix)?;
    let node = channel::node_for("plant", &[&names.sensor, &names.torque, &names.plant_state])?;
    let sensor_svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop)?;
    let torque_svc = channel::pubsub::<TorqueSample>(&node, &names.torque, Kind::Loop)?;
    let state_svc = channel::pubsub::<PlantState>(&node, &names.plant_state, Kind::Observation)?;
    let cycle = CyclePorts {
        sensor: Sender::open(&node, &sensor_svc, &names.sensor_event, strategy)?,
        state: Sender::plain(&state_svc)?,
        torque: Receiver::open(&node, &torque_svc, &names.torque_event, strategy, margin_ns)?,
    };
    Ok(Ports {
        cycle,
        sensor_svc,
        torque_svc,
        _node: node,
    })
}

impl Ports {
    /// Waits until a controller publishes torques and reads the sensor;
    /// false if a stop request came first.
    pub fn wait_for_controller(&self, prefix: &str, limit_s: f64) -> Result<bool, PlantError> {
        let give_up = rt::now_ns() + (limit_s * 1e9) as u64;
        loop {
            if self.torque_svc.dynamic_config().number_of_publishers() >= 1
                && self.sensor_svc.dynamic_config().number_of_subscribers() >= 1
            {
                return Ok(true);
            }
            if rt::stop_requested() {
                return Ok(false);
            }
            if rt::now_ns() >= give_up {
                return Err(PlantError::NoController {
                    prefix: prefix.to_string(),
                    waited_s: limit_s,
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
