//! Two iceoryx2 domains on one machine and the links between them
//! (`iox2 link tunnel zenoh`): whether a link bridges a service, and a
//! probe that crosses from this domain to the other. `bench link-ready`
//! waits on these before a remote run starts its plant.

use std::path::Path;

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
