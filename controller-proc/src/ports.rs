//! The controller's ends of the wire.

use common::channel::{ChannelError, Claim, LoopServices, Role};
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
    /// Taken once the ports above are open (the plant waits for it).
    _claim: Claim,
    _services: LoopServices,
}

pub fn open(prefix: &str, strategy: WaitStrategy, margin_ns: u64) -> Result<Ports, ChannelError> {
    let svc = LoopServices::open(Role::Controller, prefix, |n| &n.telemetry)?;
    let telemetry = svc.observation::<Telemetry>(|n| &n.telemetry)?;
    let (node, names) = (&svc.node, &svc.names);
    let cycle = CyclePorts {
        torque: Sender::open(node, &svc.torque, &names.torque_event, strategy)?,
        telemetry: Sender::plain(&telemetry)?,
        sensor: Receiver::open(node, &svc.sensor, &names.sensor_event, strategy, margin_ns)?,
    };
    Ok(Ports {
        cycle,
        sensor_name: names.sensor.to_string(),
        _claim: svc.claim()?,
        _services: svc,
    })
}
