//! Watching the loop's services as an observer does (logger-proc,
//! `bench top`, `bench link`, the launcher waiting for a logger, the
//! tests): ordinary subscribers, so the loop never waits for them; a buffer
//! full between two drains overwrites its oldest sample. One [`Tap`] per
//! service; a struct of taps ends with the [`Node`] they were opened on,
//! so that they drop before it.
//!
//! ```no_run
//! use flexjoint_wire::channel::{self, Kind, ServiceNames, OBSERVER_BUFFER};
//! use flexjoint_wire::msg::PlantState;
//! use flexjoint_wire::observe::Tap;
//!
//! let names = ServiceNames::new("flexjoint")?;
//! let node = channel::node_for("my-observer", &[&names.plant_state])?;
//! let states: Tap<PlantState> = Tap::open(&node, &names.plant_state, Kind::Observation, OBSERVER_BUFFER)?;
//! let got = states.drain(|s| println!("seq {} link angle {}", s.seq, s.x[0]))?;
//! # Ok::<(), flexjoint_wire::channel::ChannelError>(())
//! ```

use std::time::{Duration, Instant};

use iceoryx2::node::{NodeState, NodeView};
use iceoryx2::prelude::*;

use crate::channel::{
    self, ChannelError, Ipc, Kind, PeerPublishers, PubSubFactory, Role, Subscriber, Verdicts,
};

pub use crate::channel::Node;
pub use iceoryx2::identifiers::UniqueNodeId as NodeId;

/// What the loop's services carry (a `#[repr(C)]` payload of `msg`).
pub trait Payload: std::fmt::Debug + ZeroCopySend + 'static {}
impl<T: std::fmt::Debug + ZeroCopySend + 'static> Payload for T {}

/// One service, subscribed with the loop's QoS. Fields drop in order: the
/// subscriber before its service.
pub struct Tap<T: Payload> {
    subscriber: Subscriber<Ipc, T, ()>,
    service: PubSubFactory<Ipc, T, ()>,
    buffer: usize,
    /// The publisher of the last sample drained (its iceoryx2 id).
    last_publisher: std::cell::Cell<Option<u128>>,
    /// Whose samples count: those of the process holding a role's claim
    /// (while one on this machine holds it), or (`None`) any.
    peer: Option<PeerPublishers>,
    verdicts: std::cell::Cell<Verdicts>,
    /// Samples set aside: from a publisher not of the claim's process.
    foreign: std::cell::Cell<u64>,
}

impl<T: Payload> Tap<T> {
    /// Opens (or creates) `name` with the loop's QoS for `kind` and
    /// subscribes with room for `buffer` samples.
    pub fn open(
        node: &Node<Ipc>,
        name: &ServiceName,
        kind: Kind,
        buffer: usize,
    ) -> Result<Self, ChannelError> {
        let service = channel::pubsub(node, name, kind)?;
        Ok(Self {
            subscriber: channel::subscriber(&service, buffer)?,
            service,
            buffer,
            last_publisher: std::cell::Cell::new(None),
            peer: None,
            verdicts: std::cell::Cell::new(Verdicts::default()),
            foreign: std::cell::Cell::new(0),
        })
    }

    /// [`Tap::open`], taking only the samples of `role`'s process
    /// ([`Tap::only_from`]).
    pub fn of_role(
        node: &Node<Ipc>,
        names: &channel::ServiceNames,
        role: Role,
        name: &ServiceName,
        kind: Kind,
        buffer: usize,
    ) -> Result<Self, ChannelError> {
        let peer = PeerPublishers::open(node, names, role)?;
        Ok(Self::open(node, name, kind, buffer)?.only_from(peer))
    }

    /// Takes only the samples of `peer`'s publishers while a process on
    /// this machine holds its claim; with no claim here (a loop on another
    /// host, through a link; or none yet), any publisher's.
    pub fn only_from(mut self, peer: PeerPublishers) -> Self {
        self.peer = Some(peer);
        self
    }

    /// Samples set aside so far.
    pub fn foreign(&self) -> u64 {
        self.foreign.get()
    }

    /// Whether a sample of `publisher` counts.
    fn counts(&self, publisher: u128) -> bool {
        let Some(peer) = &self.peer else {
            return true;
        };
        let mut v = self.verdicts.get();
        let ours = v.judge(peer, publisher) != Some(false);
        self.verdicts.set(v);
        if !ours {
            self.foreign.set(self.foreign.get() + 1);
        }
        ours
    }

    /// The samples its buffer holds: a drain that takes as many may have
    /// found it full, its oldest samples overwritten (latest wins).
    pub fn buffer(&self) -> usize {
        self.buffer
    }

    /// Hands every waiting sample to `each`, oldest first; how many.
    pub fn drain(&self, mut each: impl FnMut(&T)) -> Result<u64, ChannelError> {
        self.drain_marked(|s, _| each(s))
    }

    /// As [`Tap::drain`], telling `each` whether a sample is the first from
    /// a publisher other than the last sample's (a restarted peer: its
    /// seqs start over, and its first ones may have gone out before this
    /// subscriber was connected to it).
    pub fn drain_marked(&self, mut each: impl FnMut(&T, bool)) -> Result<u64, ChannelError> {
        let mut n = 0;
        while let Some(s) = self
            .subscriber
            .receive()
            .map_err(channel::receive_failed(self.service.name()))?
        {
            let publisher = s.header().publisher_id().value();
            if !self.counts(publisher) {
                continue;
            }
            let new = self.last_publisher.replace(Some(publisher)) != Some(publisher);
            each(&s, new);
            n += 1;
        }
        Ok(n)
    }

    /// Publishers on the service now (the loop's own, and links' relays).
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Whether `node` holds a subscriber of this service now.
    pub fn subscribed_by(&self, node: &NodeId) -> bool {
        subscribed_by(&self.service, node)
    }

    pub fn name(&self) -> &ServiceName {
        self.service.name()
    }
}

/// Whether `node` holds a subscriber of `service` now.
pub fn subscribed_by<T: Payload>(service: &PubSubFactory<Ipc, T, ()>, node: &NodeId) -> bool {
    let mut found = false;
    service.dynamic_config().list_subscribers(|s| {
        found = s.node_id == *node;
        if found {
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    found
}

/// The iceoryx2 node of the live process `pid`, once it has made one.
pub fn node_of_process(pid: u32) -> Result<Option<NodeId>, ChannelError> {
    let mut id = None;
    Node::<Ipc>::list(channel::config(), |n| {
        if let NodeState::Alive(view) = &n {
            if view
                .details()
                .as_ref()
                .is_some_and(|d| d.process_id().value() == pid as i32)
            {
                id = Some(*view.id());
                return CallbackProgression::Stop;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(crate::channel::list_failed("nodes"))?;
    Ok(id)
}

/// What [`wait_for_ports`] saw last, when what it waited for did not come.
#[derive(Debug, thiserror::Error)]
#[error("no {what} on '{service}' within {within:?} (last seen: {last})")]
pub struct NotThere {
    pub what: String,
    pub service: String,
    pub within: Duration,
    pub last: String,
}

/// Waits until `service` (a payload `T`) has ports `want(publishers,
/// subscribers)` takes: a start barrier on what a peer has opened, polled
/// every 5 ms, instead of a sleep. A service not there yet, or still being
/// created by the peer, is tried again.
pub fn wait_for_ports<T: Payload>(
    node: &Node<Ipc>,
    service: &ServiceName,
    what: &str,
    within: Duration,
    want: impl Fn(usize, usize) -> bool,
) -> Result<(), NotThere> {
    let give_up = Instant::now() + within;
    loop {
        let last = match node
            .service_builder(service)
            .publish_subscribe::<T>()
            .open()
        {
            Ok(s) => {
                let d = s.dynamic_config();
                let (p, c) = (d.number_of_publishers(), d.number_of_subscribers());
                if want(p, c) {
                    return Ok(());
                }
                format!("{p} publisher(s), {c} subscriber(s)")
            }
            Err(e) => format!("{e:?}"),
        };
        if Instant::now() >= give_up {
            return Err(NotThere {
                what: what.to_string(),
                service: service.to_string(),
                within,
                last,
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The loop's four services as one observer taps them (logger-proc,
/// `bench foxglove`): ordinary subscribers, so the loop never waits for
/// them. Fields drop in order: the taps, then the node.
pub struct LoopTaps {
    pub sensor: Tap<crate::msg::SensorSample>,
    pub torque: Tap<crate::msg::TorqueSample>,
    pub state: Tap<crate::msg::PlantState>,
    pub telemetry: Tap<crate::msg::Telemetry>,
    _node: Node<Ipc>,
}

impl LoopTaps {
    /// Subscribes to the four services of `names` on a node named `node`,
    /// with the largest buffers the QoS allows.
    pub fn open(names: &channel::ServiceNames, node: &str) -> Result<Self, ChannelError> {
        let services = [
            &names.sensor,
            &names.torque,
            &names.plant_state,
            &names.telemetry,
        ];
        let node = channel::node_for(node, &services)?;
        let (loop_buffer, observer_buffer) = (channel::LOOP_MAX_BUFFER, channel::OBSERVER_BUFFER);
        // The sensor's last: what the others carry of a seq from the first
        // sample received on was published after they joined (the row
        // assembly of flexjoint-recording relies on it).
        // Each only from the process of its role's claim: any process of
        // the same user may publish on them (docs/reliability.md §12).
        let (o, l) = (Kind::Observation, Kind::Loop);
        let telemetry = Tap::of_role(
            &node,
            names,
            Role::Controller,
            &names.telemetry,
            o,
            observer_buffer,
        )?;
        let state = Tap::of_role(
            &node,
            names,
            Role::Plant,
            &names.plant_state,
            o,
            observer_buffer,
        )?;
        let torque = Tap::of_role(
            &node,
            names,
            Role::Controller,
            &names.torque,
            l,
            loop_buffer,
        )?;
        let sensor = Tap::of_role(&node, names, Role::Plant, &names.sensor, l, loop_buffer)?;
        Ok(Self {
            sensor,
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
