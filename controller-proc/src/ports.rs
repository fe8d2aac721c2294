//! The controller's ends of the wire.

use common::channel::{self, ChannelError, Ipc, Kind, ServiceNames};
use common::msg::{SensorSample, Telemetry, TorqueSample};
use common::port::Sender;
use common::wait::{Receiver, WaitStrategy};

pub type CyclePorts = flexjoint_runtime::ControllerPorts<
    Receiver<SensorSample>,
    Sender<TorqueSample>,
    Sender<Telemetry>,
>;

/// The ports; the node is kept alive with them.
pub struct Ports {
    pub cycle: CyclePorts,
    /// `<prefix>/sensor`, for messages.
    pub sensor_name: String,
    _node: iceoryx2::node::Node<Ipc>,
}

pub fn open(prefix: &str, strategy: WaitStrategy, margin_ns: u64) -> Result<Ports, ChannelError> {
    let names = ServiceNames::new(prefix)?;
    let node = channel::node_for(
        "controller",
        &[&names.sensor, &names.torque, &names.telemetry],
    )?;
    let sensor_svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop)?;
    let torque_svc = channel::pubsub::<TorqueSample>(&node, &names.torque, Kind::Loop)?;
    let telemetry_svc = channel::pubsub::<Telemetry>(&node, &names.telemetry, Kind::Observation)?;
    let cycle = CyclePorts {
        torque: Sender::open(&node, &torque_svc, &names.torque_event, strategy)?,
        telemetry: Sender::plain(&telemetry_svc)?,
        sensor: Receiver::open(&node, &sensor_svc, &names.sensor_event, strategy, margin_ns)?,
    };
    Ok(Ports {
        cycle,
        sensor_name: names.sensor.to_string(),
        _node: node,
    })
}
