//! The two observation subscribers of `bench top` (and of `bench pair`'s
//! live line): ordinary ones, as logger-proc's, so the loop never waits for
//! them; when a buffer is full between two drains its oldest sample is
//! overwritten, and the stats count the gap.

use common::channel::{self, ChannelError, Ipc, Kind, Role, ServiceNames};
use common::msg::{PlantState, Telemetry};
use common::observe::{Node, Tap};

use crate::watch::stats::Stats;

/// Fields drop in order: the taps, then the node.
pub struct Watch {
    state: Tap<PlantState>,
    telemetry: Option<Tap<Telemetry>>,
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
        let buffer = channel::OBSERVER_BUFFER;
        // Only the loop's own: a rogue's samples would be drawn as its.
        let (o, plant, controller) = (Kind::Observation, Role::Plant, Role::Controller);
        let state = Tap::of_role(&node, names, plant, &names.plant_state, o, buffer)?;
        let telemetry = with_telemetry
            .then(|| Tap::of_role(&node, names, controller, &names.telemetry, o, buffer))
            .transpose()?;
        Ok(Self {
            state,
            telemetry,
            _node: node,
        })
    }

    /// Whether a plant publishes plant-state on the prefix now.
    pub fn loop_seen(&self) -> bool {
        self.state.publishers() > 0
    }

    /// Feeds every waiting row to `stats`, telemetry first (it comes before
    /// the plant-state of its cycle); how many plant-state rows there were.
    pub fn drain(&self, stats: &mut Stats) -> Result<u64, ChannelError> {
        if let Some(t) = &self.telemetry {
            t.drain(|t| stats.telemetry(t))?;
        }
        self.state.drain(|s| stats.state(s))
    }
}
