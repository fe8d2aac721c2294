//! Two iceoryx2 domains on one machine and the links between them
//! (`iox2 link tunnel zenoh`): whether a link bridges a service, and a
//! probe that crosses from this domain to the other, and [`wait_ready`],
//! which `bench link-ready` calls before a remote run starts its plant.

use std::path::Path;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView as _;
use iceoryx2::prelude::*;

use crate::channel::{self, service_error, Cause, ChannelError, Ipc, Publisher, Subscriber};

/// One iceoryx2 domain: its config (prefix and root folder).
#[derive(Clone)]
pub struct Domain(Config);

/// A domain config that could not be read.
#[derive(Debug, thiserror::Error)]
pub enum DomainError {
    #[error("not a file path ({0:?})")]
    NotAPath(#[source] Cause),
    #[error("not an iceoryx2 config ({0:?})")]
    NotAConfig(#[source] Cause),
}

impl Domain {
    /// This process's domain (`channel::config()`).
    pub fn here() -> Self {
        Self(channel::config().clone())
    }

    /// The domain of an iceoryx2 config file.
    pub fn from_file(path: &Path) -> Result<Self, DomainError> {
        let text = path.to_string_lossy();
        let file =
            FilePath::new(text.as_bytes()).map_err(|e| DomainError::NotAPath(Box::new(e)))?;
        Config::from_file(&file)
            .map(Self)
            .map_err(|e| DomainError::NotAConfig(Box::new(e)))
    }

    /// Its `global.prefix`.
    pub fn prefix(&self) -> String {
        self.0.global.prefix.to_string()
    }

    /// Its root folder.
    pub fn root(&self) -> String {
        self.0.global.root_path().to_string()
    }

    /// Whether both are one domain (same prefix, same root).
    pub fn is(&self, other: &Domain) -> bool {
        self.0.global.prefix == other.0.global.prefix
            && self.0.global.root_path() == other.0.global.root_path()
    }

    /// Whether a link holds a port on `service` here: a live node without
    /// a name (every process of this project names its node).
    pub fn bridges(&self, service: &ServiceName) -> bool {
        let Ok(Some(details)) = Ipc::details(service, &self.0, MessagingPattern::PublishSubscribe)
        else {
            return false;
        };
        details.dynamic_details.is_some_and(|d| {
            d.nodes.iter().any(|n| match n {
                NodeState::Alive(view) => view
                    .details()
                    .as_ref()
                    .is_some_and(|d| d.name().as_str().is_empty()),
                _ => false,
            })
        })
    }

    /// The publishers `service` admits here beside the loop's own one (its
    /// room for links' relays, `channel::LINK_SLOTS_VAR`); `None` while it
    /// does not exist.
    pub fn relay_room(&self, service: &ServiceName) -> Option<usize> {
        let details = Ipc::details(service, &self.0, MessagingPattern::PublishSubscribe).ok()??;
        Some(
            details
                .static_details
                .publish_subscribe()
                .max_publishers()
                .saturating_sub(1),
        )
    }

    fn node(&self, name: &str) -> Result<Node<Ipc>, ChannelError> {
        NodeBuilder::new()
            .name(&NodeName::new(name).expect("a valid node name"))
            .config(&self.0)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| ChannelError::Node {
                source: Box::new(e),
                hint: format!(" (domain '{}')", self.prefix()),
            })
    }
}

/// The probe's service under a prefix: `<prefix>/link-probe`.
const PROBE: &str = "link-probe";

/// The probe's service name under `prefix`.
pub fn probe_service(prefix: &str) -> String {
    format!("{prefix}/{PROBE}")
}

/// `<prefix>/link-probe` (u64): published in this domain, subscribed in
/// the other. Fields drop in order: the ports, then the nodes.
pub struct Probe {
    publisher: Publisher<Ipc, u64, ()>,
    subscriber: Subscriber<Ipc, u64, ()>,
    _nodes: [Node<Ipc>; 2],
}

impl Probe {
    /// Opens the probe's publisher here and its subscriber there.
    pub fn open(prefix: &str, here: &Domain, there: &Domain) -> Result<Self, ChannelError> {
        let name = channel::service_name(prefix, PROBE)?;
        let (node_here, node_there) = (
            here.node("bench-link-ready")?,
            there.node("bench-link-ready")?,
        );
        let open = |node: &Node<Ipc>| {
            node.service_builder(&name)
                .publish_subscribe::<u64>()
                .open_or_create()
                .map_err(service_error(
                    &name,
                    "cannot open or create the probe's service",
                ))
        };
        let (service_here, service_there) = (open(&node_here)?, open(&node_there)?);
        let publisher = service_here
            .publisher_builder()
            .create()
            .map_err(service_error(&name, "cannot create the probe's publisher"))?;
        let subscriber = service_there
            .subscriber_builder()
            .create()
            .map_err(service_error(&name, "cannot create the probe's subscriber"))?;
        Ok(Self {
            publisher,
            subscriber,
            _nodes: [node_here, node_there],
        })
    }

    /// Sends probe `n` here; false if it could not be sent.
    pub fn send(&self, n: u64) -> bool {
        self.publisher.send_copy(n).is_ok()
    }

    /// A probe that crossed to the other domain, if one has.
    pub fn arrived(&self) -> Option<u64> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Some(*s.payload()),
            _ => None,
        }
    }
}

/// Between two probes, and two looks at the services.
const PERIOD: Duration = Duration::from_millis(5);

/// When the links between two domains were ready.
#[derive(Clone, Copy, Debug)]
pub struct Ready {
    /// Since the call, when a link held a port on each service in both domains.
    pub bridged_after: Duration,
    /// The probe that crossed (probes are numbered from 1).
    pub probe: u64,
    /// Since the call, when it had crossed.
    pub crossed_after: Duration,
}

/// Why the links were not ready within the time given.
#[derive(Debug, thiserror::Error)]
pub enum NotReady {
    /// No link held a port on `service` in one domain.
    #[error("no iceoryx2 link bridges '{service}' on {domain} ({prefix})")]
    NotBridged {
        service: String,
        /// "this domain" or "the other domain".
        domain: &'static str,
        /// That domain's iceoryx2 prefix.
        prefix: String,
        /// The relays the service admits there (`Domain::relay_room`): 0
        /// means no link can ever bridge it.
        relay_room: Option<usize>,
        /// Ended by a signal, not by the deadline.
        stopped: bool,
    },
    /// Every service was bridged, but no probe crossed.
    #[error("the links bridge the loop's services but no probe on '{service}' crossed to the other domain")]
    NotCrossed {
        service: String,
        /// The probe's ports could not be opened.
        ports: Option<ChannelError>,
        stopped: bool,
    },
}

/// Waits until links between `here` and `there` carry the loop's samples
/// across, in two steps before `within` is up (or a stop signal):
///
/// 1. in both domains, each of `services` has a link's port (a node
///    without a name, [`Domain::bridges`]);
/// 2. only then a probe, `<prefix>/link-probe`, is published here every
///    5 ms until the other domain receives one. Its bridges open after
///    the data services' ones and a zenoh session passes declarations in
///    order, so its arrival means the other side's subscriptions to the
///    data services are known here too: samples sent before that would be
///    dropped.
pub fn wait_ready(
    prefix: &str,
    here: &Domain,
    there: &Domain,
    services: &[ServiceName],
    within: Duration,
) -> Result<Ready, NotReady> {
    let started = Instant::now();
    let deadline = started + within;
    for (domain, config) in [("this domain", here), ("the other domain", there)] {
        for service in services {
            poll_until(deadline, || config.bridges(service)).map_err(|stopped| {
                NotReady::NotBridged {
                    service: service.to_string(),
                    domain,
                    prefix: config.prefix(),
                    relay_room: config.relay_room(service),
                    stopped,
                }
            })?;
        }
    }
    let bridged_after = started.elapsed();
    let not_crossed = |ports, stopped| NotReady::NotCrossed {
        service: probe_service(prefix),
        ports,
        stopped,
    };
    let probe = Probe::open(prefix, here, there).map_err(|e| not_crossed(Some(e), false))?;
    let (mut sent, mut arrived) = (0u64, None);
    poll_until(deadline, || {
        arrived = probe.arrived();
        if arrived.is_none() {
            sent += 1;
            // A failed send is one probe fewer: the deadline says the rest.
            probe.send(sent);
        }
        arrived.is_some()
    })
    .map_err(|stopped| not_crossed(None, stopped))?;
    Ok(Ready {
        bridged_after,
        probe: arrived.expect("the poll ends when a probe arrived"),
        crossed_after: started.elapsed(),
    })
}

/// Polls `done` every [`PERIOD`] until it holds; `Err(stopped)` at the
/// deadline (false) or on a stop signal (true).
fn poll_until(deadline: Instant, mut done: impl FnMut() -> bool) -> Result<(), bool> {
    while !done() {
        if flexjoint_rt::signals::stop_requested() {
            return Err(true);
        }
        if Instant::now() >= deadline {
            return Err(false);
        }
        std::thread::sleep(PERIOD);
    }
    Ok(())
}
