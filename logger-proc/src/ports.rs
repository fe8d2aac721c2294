//! The logger's four subscribers, ordinary ones: the loop never waits for
//! them (a full buffer overwrites its oldest sample).

use common::channel::{self, ChannelError, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::port_factory::PortFactory as _;

use crate::error::RunError;

type Sub<T> = Subscriber<Ipc, T, ()>;
type Service<T> = PubSubFactory<Ipc, T, ()>;

/// Fields drop in order: subscribers, then their services, then the node.
pub struct Ports {
    pub sensor: Sub<SensorSample>,
    pub torque: Sub<TorqueSample>,
    pub state: Sub<PlantState>,
    pub telemetry: Sub<Telemetry>,
    sensor_service: Service<SensorSample>,
    _services: (
        Service<TorqueSample>,
        Service<PlantState>,
        Service<Telemetry>,
    ),
    _node: Node<Ipc>,
}

impl Ports {
    pub fn open(names: &ServiceNames) -> Result<Self, ChannelError> {
        let services = [
            &names.sensor,
            &names.torque,
            &names.plant_state,
            &names.telemetry,
        ];
        let node = channel::node_for("logger", &services)?;
        let sensor = channel::pubsub(&node, &names.sensor, Kind::Loop)?;
        let torque = channel::pubsub(&node, &names.torque, Kind::Loop)?;
        let state = channel::pubsub(&node, &names.plant_state, Kind::Observation)?;
        let telemetry = channel::pubsub(&node, &names.telemetry, Kind::Observation)?;
        // The sensor's last: what the others carry of a seq from the first
        // sample received on was published after they joined (`--record`
        // relies on it, src/fjr.rs).
        let telemetry_sub = channel::subscriber(&telemetry, channel::OBSERVER_BUFFER)?;
        let state_sub = channel::subscriber(&state, channel::OBSERVER_BUFFER)?;
        let torque_sub = channel::subscriber(&torque, channel::LOOP_MAX_BUFFER)?;
        Ok(Self {
            sensor: channel::subscriber(&sensor, channel::LOOP_MAX_BUFFER)?,
            torque: torque_sub,
            state: state_sub,
            telemetry: telemetry_sub,
            sensor_service: sensor,
            _services: (torque, state, telemetry),
            _node: node,
        })
    }

    /// Whether a plant publishes the sensor samples.
    pub fn loop_seen(&self) -> bool {
        self.sensor_service.dynamic_config().number_of_publishers() > 0
    }
}

/// Hands every waiting sample to `each`; whether there was any.
pub fn drain<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
    sub: &Sub<T>,
    mut each: impl FnMut(T),
) -> Result<bool, RunError> {
    let mut any = false;
    while let Some(s) = sub.receive().map_err(RunError::Receive)? {
        each(*s);
        any = true;
    }
    Ok(any)
}
