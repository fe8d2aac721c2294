//! What iceoryx2 has on this machine: the services under a prefix with the
//! nodes registered in each, and the dead nodes (killed processes) it can
//! clean up. `bench clean` reads and removes through this module, so that
//! iceoryx2's node views stay in the wire crate.
//!
//! iceoryx2 0.10 records in each service's dynamic config the nodes
//! registered in it, alive, dead or unreadable; a dead node in no service
//! at all is only in [`dead_nodes`].

use iceoryx2::node::{DeadNodeView, NodeCleanupFailure, NodeDetails, NodeState, NodeView};
use iceoryx2::prelude::*;

use crate::channel::{self, ChannelError, Ipc};

/// A service under the prefix and the nodes registered in it.
#[derive(Clone)]
pub struct ServiceSeen {
    pub name: String,
    /// `PublishSubscribe`, `Event`, … as iceoryx2 names it.
    pub pattern: String,
    pub nodes: Vec<NodeSeen>,
}

/// A node registered in a service, as iceoryx2 judges it.
#[derive(Clone)]
pub enum NodeSeen {
    /// Its process runs; `who` says which ([`DeadNode::who`]'s words).
    Alive { who: String },
    /// Boxed: iceoryx2's view of a dead node is 5 kB.
    Dead(Box<DeadNode>),
    /// Its state is not readable by this user (another user's node).
    Inaccessible { id: String },
    /// iceoryx2 cannot judge it (its state is inconsistent).
    Undefined { id: String },
}

impl NodeSeen {
    pub fn is_dead(&self) -> bool {
        matches!(self, Self::Dead(_))
    }
}

/// A node whose process is gone, with what it left behind.
#[derive(Clone)]
pub struct DeadNode(DeadNodeView<Ipc>);

/// Why a dead node was not removed.
#[derive(Debug, thiserror::Error)]
pub enum NotRemoved {
    /// Another process cleaned it up first (not a failure).
    #[error("another process removed it first")]
    AlreadyGone,
    #[error("{0:?}")]
    Failed(NodeCleanupFailure),
}

impl DeadNode {
    /// iceoryx2's id of the node, unique on the machine.
    pub fn id(&self) -> u128 {
        self.0.id().value()
    }

    /// Its process's id, if its details are readable.
    pub fn pid(&self) -> Option<u32> {
        self.0
            .details()
            .as_ref()
            .map(|d| d.process_id().value() as u32)
    }

    /// "<id> (pid 1234, plant-proc, node 'plant')", or that its owner is
    /// not readable.
    pub fn who(&self) -> String {
        describe(self.0.id(), self.0.details())
    }

    /// Removes it from every service it was in, then its own files.
    pub fn remove(self) -> Result<(), NotRemoved> {
        self.0.try_remove_stale_resources().map_err(|e| match e {
            NodeCleanupFailure::ResourcesAlreadyCleanedUp
            | NodeCleanupFailure::AnotherInstanceIsCleaningUpTheNode => NotRemoved::AlreadyGone,
            other => NotRemoved::Failed(other),
        })
    }
}

fn describe(id: &impl std::fmt::Display, details: &Option<NodeDetails>) -> String {
    match details {
        Some(d) => format!(
            "{id} (pid {}, {}, node '{}')",
            d.process_id(),
            d.executable(),
            d.name()
        ),
        None => format!("{id} (owner unknown: its details are not readable)"),
    }
}

fn seen(n: NodeState<Ipc>) -> NodeSeen {
    match n {
        NodeState::Alive(a) => NodeSeen::Alive {
            who: describe(a.id(), a.details()),
        },
        NodeState::Dead(d) => NodeSeen::Dead(Box::new(DeadNode(d))),
        NodeState::Inaccessible(id) => NodeSeen::Inaccessible { id: id.to_string() },
        NodeState::Undefined(id) => NodeSeen::Undefined { id: id.to_string() },
    }
}

/// The services whose names start with `<prefix>/`, sorted by name and pattern.
pub fn services_under(prefix: &str) -> Result<Vec<ServiceSeen>, ChannelError> {
    let want = format!("{prefix}/");
    let mut found = Vec::new();
    Ipc::list(channel::config(), |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(&want) {
            found.push(ServiceSeen {
                name,
                pattern: s.static_details.messaging_pattern().to_string(),
                nodes: s
                    .dynamic_details
                    .map(|d| d.nodes.into_iter().map(seen).collect())
                    .unwrap_or_default(),
            });
        }
        CallbackProgression::Continue
    })
    .map_err(channel::list_failed("services"))?;
    found.sort_by(|a, b| (&a.name, &a.pattern).cmp(&(&b.name, &b.pattern)));
    Ok(found)
}

/// Every dead node of this machine's iceoryx2, whatever its services.
pub fn dead_nodes() -> Result<Vec<DeadNode>, ChannelError> {
    let mut dead = Vec::new();
    Node::<Ipc>::list(channel::config(), |n| {
        if let NodeState::Dead(d) = n {
            dead.push(DeadNode(d));
        }
        CallbackProgression::Continue
    })
    .map_err(channel::list_failed("nodes"))?;
    Ok(dead)
}
