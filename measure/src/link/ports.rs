//! The two subscribers of `bench link`: ordinary ones, with the largest
//! buffers the QoS allows (64 sensor, 1024 plant-state samples), so the
//! loop and a link relay never wait for them; a buffer that fills between
//! two drains overwrites its oldest sample, which the stats count as lost.

use common::channel::{self, ChannelError, Ipc, Kind, ServiceNames};
use common::msg::{PlantState, SensorSample};
use common::observe::{Node, Tap};
use common::rt::now_ns;

use super::stats::Link;

/// Fields drop in order: the taps, then the node.
pub struct Ports {
    sensor: Tap<SensorSample>,
    state: Tap<PlantState>,
    _node: Node<Ipc>,
}

impl Ports {
    /// Subscribes to `<prefix>/sensor` and `<prefix>/plant-state`.
    pub fn open(names: &ServiceNames) -> Result<Self, ChannelError> {
        let node = channel::node_for("bench-link", &[&names.sensor, &names.plant_state])?;
        Ok(Self {
            sensor: Tap::open(&node, &names.sensor, Kind::Loop, channel::LOOP_MAX_BUFFER)?,
            state: Tap::open(
                &node,
                &names.plant_state,
                Kind::Observation,
                channel::OBSERVER_BUFFER,
            )?,
            _node: node,
        })
    }

    /// Publishers on the sensor service now: the plant on its own domain,
    /// a link's relay on another.
    pub fn publishers(&self) -> usize {
        self.sensor.publishers()
    }

    /// Feeds every waiting sample to `link`, each stamped when received;
    /// how many there were.
    pub fn drain(&self, link: &mut Link) -> Result<u64, ChannelError> {
        let sensor = self.sensor.drain(|s| link.sensor(s, now_ns()))?;
        Ok(sensor + self.state.drain(|s| link.state(s, now_ns()))?)
    }
}
