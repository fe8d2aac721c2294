//! The two subscribers of `bench link`: ordinary ones, with the largest
//! buffers the QoS allows (64 sensor, 1024 plant-state samples), so the
//! loop and a link relay never wait for them; a buffer that fills between
//! two drains overwrites its oldest sample, which the stats count as lost.

use common::channel::{self, ChannelError, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, SensorSample};
use common::rt::now_ns;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::PortFactory as _;

use super::stats::Link;

type Sub<T> = Subscriber<Ipc, T, ()>;

/// Fields drop in order: subscribers, then their services, then the node.
pub struct Ports {
    sensor: Sub<SensorSample>,
    state: Sub<PlantState>,
    sensor_service: PubSubFactory<Ipc, SensorSample, ()>,
    state_service: PubSubFactory<Ipc, PlantState, ()>,
    _node: Node<Ipc>,
}

impl Ports {
    /// Subscribes to `<prefix>/sensor` and `<prefix>/plant-state`.
    pub fn open(names: &ServiceNames) -> Result<Self, ChannelError> {
        let node = channel::node_for("bench-link", &[&names.sensor, &names.plant_state])?;
        let sensor_service = channel::pubsub(&node, &names.sensor, Kind::Loop)?;
        let state_service = channel::pubsub(&node, &names.plant_state, Kind::Observation)?;
        Ok(Self {
            sensor: channel::subscriber(&sensor_service, channel::LOOP_MAX_BUFFER)?,
            state: channel::subscriber(&state_service, channel::OBSERVER_BUFFER)?,
            sensor_service,
            state_service,
            _node: node,
        })
    }

    /// Publishers on the sensor service now: the plant on its own domain,
    /// a link's relay on another.
    pub fn publishers(&self) -> usize {
        self.sensor_service.dynamic_config().number_of_publishers()
    }

    /// Feeds every waiting sample to `link`, each stamped when received;
    /// how many there were.
    pub fn drain(&self, link: &mut Link) -> Result<u64, ChannelError> {
        let mut n = 0;
        while let Some(s) = self
            .sensor
            .receive()
            .map_err(channel::receive_failed(self.sensor_service.name()))?
        {
            link.sensor(&s, now_ns());
            n += 1;
        }
        while let Some(s) = self
            .state
            .receive()
            .map_err(channel::receive_failed(self.state_service.name()))?
        {
            link.state(&s, now_ns());
            n += 1;
        }
        Ok(n)
    }
}
