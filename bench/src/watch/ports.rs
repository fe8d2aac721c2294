//! The two observation subscribers of `bench top` (and of `bench pair`'s
//! live line): ordinary ones, as logger-proc's, so the loop never waits for
//! them; when a buffer is full between two drains its oldest sample is
//! overwritten, and the stats count the gap.

use common::channel::{self, ChannelError, Ipc, Kind, PubSubFactory, ServiceNames};
use common::msg::{PlantState, Telemetry};
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::service::port_factory::PortFactory as _;

use crate::watch::stats::Stats;

type Sub<T> = Subscriber<Ipc, T, ()>;

/// Fields drop in order: subscribers, then their services, then the node.
pub struct Watch {
    state: Sub<PlantState>,
    telemetry: Option<Sub<Telemetry>>,
    state_service: PubSubFactory<Ipc, PlantState, ()>,
    telemetry_service: Option<PubSubFactory<Ipc, Telemetry, ()>>,
    _node: Node<Ipc>,
}

impl Watch {
    /// Subscribes to `<prefix>/plant-state`, and to `telemetry` too when
    /// `with_telemetry`, with the largest buffers the QoS allows.
    pub fn open(
        names: &ServiceNames,
        node: &str,
        with_telemetry: bool,
    ) -> Result<Self, ChannelError> {
        let mut services = vec![&names.plant_state];
        if with_telemetry {
            services.push(&names.telemetry);
        }
        let node = channel::node_for(node, &services)?;
        let state_service = channel::pubsub(&node, &names.plant_state, Kind::Observation)?;
        let telemetry_service = if with_telemetry {
            Some(channel::pubsub(&node, &names.telemetry, Kind::Observation)?)
        } else {
            None
        };
        let telemetry = match &telemetry_service {
            Some(s) => Some(channel::subscriber(s, channel::OBSERVER_BUFFER)?),
            None => None,
        };
        Ok(Self {
            state: channel::subscriber(&state_service, channel::OBSERVER_BUFFER)?,
            telemetry,
            state_service,
            telemetry_service,
            _node: node,
        })
    }

    /// Whether a plant publishes plant-state on the prefix now.
    pub fn loop_seen(&self) -> bool {
        self.state_service.dynamic_config().number_of_publishers() > 0
    }

    /// Feeds every waiting row to `stats`, telemetry first (it comes before
    /// the plant-state of its cycle); how many plant-state rows there were.
    pub fn drain(&self, stats: &mut Stats) -> Result<u64, ChannelError> {
        if let (Some(sub), Some(service)) = (&self.telemetry, &self.telemetry_service) {
            while let Some(t) = sub
                .receive()
                .map_err(channel::receive_failed(service.name()))?
            {
                stats.telemetry(&t);
            }
        }
        let mut rows = 0;
        while let Some(s) = self
            .state
            .receive()
            .map_err(channel::receive_failed(self.state_service.name()))?
        {
            stats.state(&s);
            rows += 1;
        }
        Ok(rows)
    }
}
