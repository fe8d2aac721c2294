//! The logger's four subscribers, ordinary ones: the loop never waits for
//! them (a full buffer overwrites its oldest sample).

use common::channel::{self, ChannelError, Ipc, Kind, ServiceNames};
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use common::observe::{Node, Tap};

/// Fields drop in order: the taps, then the node.
pub struct Ports {
    pub sensor: Tap<SensorSample>,
    pub torque: Tap<TorqueSample>,
    pub state: Tap<PlantState>,
    pub telemetry: Tap<Telemetry>,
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
        let (loop_buffer, observer_buffer) = (channel::LOOP_MAX_BUFFER, channel::OBSERVER_BUFFER);
        // The sensor's last: what the others carry of a seq from the first
        // sample received on was published after they joined (`--record`
        // relies on it, src/fjr.rs).
        let telemetry = Tap::open(&node, &names.telemetry, Kind::Observation, observer_buffer)?;
        let state = Tap::open(
            &node,
            &names.plant_state,
            Kind::Observation,
            observer_buffer,
        )?;
        let torque = Tap::open(&node, &names.torque, Kind::Loop, loop_buffer)?;
        Ok(Self {
            sensor: Tap::open(&node, &names.sensor, Kind::Loop, loop_buffer)?,
            torque,
            state,
            telemetry,
            _node: node,
        })
    }

    /// Whether a plant publishes the sensor samples.
    pub fn loop_seen(&self) -> bool {
        self.sensor.publishers() > 0
    }
}
