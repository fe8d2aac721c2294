//! Service names and QoS of the loop, in one place, so that every process
//! opens the services with the same settings.
//!
//! Loop channels (sensor, torque): the loop's own subscribers hold one
//! sample and the newest overwrites it (safe overflow): latest wins, a late
//! sample never queues up. Observation channels (plant-state, telemetry):
//! subscribers may hold up to [`OBSERVER_BUFFER`] samples; when one is full
//! the oldest is overwritten. No publisher ever blocks on a slow subscriber.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

/// The iceoryx2 types a process of the loop holds, named here so that no
/// crate but this one imports iceoryx2 (`common/tests/layers.rs`).
pub use iceoryx2::node::Node;
pub use iceoryx2::port::publisher::Publisher;
pub use iceoryx2::port::subscriber::Subscriber;
pub use iceoryx2::prelude::ServiceName;
pub use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
/// A request-response service: the loop does not use one, `bench
/// transports` measures it beside publish-subscribe.
pub use iceoryx2::service::port_factory::request_response::PortFactory as ReqRespFactory;

pub use iceoryx2::service::ipc::Service as Ipc;

/// Default prefix of every service name.
pub const DEFAULT_PREFIX: &str = "flexjoint";
/// Most samples an observation subscriber may buffer.
pub const OBSERVER_BUFFER: usize = 1024;
/// Largest buffer a loop-channel subscriber may ask for (loggers).
pub const LOOP_MAX_BUFFER: usize = 64;
pub const MAX_SUBSCRIBERS: usize = 8;
pub const MAX_NODES: usize = 16;
/// The environment variable that leaves room on every data service for
/// the relay publishers of iceoryx2 links (`iox2 link tunnel`, one per
/// remote domain, each opening a publisher and a subscriber on every
/// service it bridges). Unset, a data service admits its one publisher
/// and no other: a process of the same user can then neither forge a
/// sample nor make the loop's `receive()` map a new publisher's segment
/// in its cycle (a publisher churned at full speed cost hundreds of
/// misses a 12 s run, docs/reliability.md §12). A deployment setting, not
/// a flag, because every process of the loop on a machine must agree (the
/// first to create a service sets its size) and spawned ones inherit it.
pub const LINK_SLOTS_VAR: &str = "FLEXJOINT_LINK_SLOTS";
/// Most relays [`LINK_SLOTS_VAR`] may ask room for.
pub const MAX_LINK_SLOTS: usize = 3;
/// Most publishers a data service may admit: the loop's own one and
/// [`MAX_LINK_SLOTS`] relays. One plant and one controller per prefix is
/// guarded by [`claim`], not by this number.
pub const MAX_PUBLISHERS: usize = 1 + MAX_LINK_SLOTS;

/// The relay slots [`LINK_SLOTS_VAR`] asks for (0 when unset), or why its
/// value is not one.
pub fn link_slots() -> Result<usize, ChannelError> {
    parse_link_slots(std::env::var_os(LINK_SLOTS_VAR).as_deref())
}

fn parse_link_slots(value: Option<&std::ffi::OsStr>) -> Result<usize, ChannelError> {
    let Some(value) = value else { return Ok(0) };
    let text = value.to_string_lossy();
    match text.trim().parse::<usize>() {
        Ok(n) if n <= MAX_LINK_SLOTS => Ok(n),
        _ => Err(ChannelError::LinkSlots {
            value: text.into_owned(),
        }),
    }
}

/// Why a channel could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum ChannelError {
    #[error("--prefix '{prefix}': {reason}")]
    BadPrefix { prefix: String, reason: String },
    #[error("cannot create the iceoryx2 node: {source:?}{hint}")]
    Node {
        #[source]
        source: Cause,
        /// Why, when the machine tells (a root-owned iceoryx2 folder).
        hint: String,
    },
    /// The node of a process that was about to open these services.
    #[error("cannot open {services}: {reason}")]
    Join { services: String, reason: String },
    /// Another process holds this role on the prefix.
    #[error("{}: service '{service}' admits one publisher and it has one ({source:?})", role.refused_on(prefix))]
    Claimed {
        role: Role,
        prefix: String,
        service: String,
        #[source]
        source: Cause,
    },
    #[error("service '{service}': {what}: {source:?}")]
    Service {
        service: String,
        what: &'static str,
        #[source]
        source: Cause,
    },
    #[error("{LINK_SLOTS_VAR}='{value}': must be a number of iceoryx2 link relays from 0 to {MAX_LINK_SLOTS}")]
    LinkSlots { value: String },
    /// A data service made with fewer publisher slots than this process asks.
    #[error("service '{service}' was made with room for {made} link relays, this process asks for {asked} ({LINK_SLOTS_VAR}): start every process of the loop with the same {LINK_SLOTS_VAR}, or stop them all so the service goes")]
    FewerLinkSlots {
        service: String,
        made: usize,
        asked: usize,
    },
    /// A publisher slot of a data service is taken by a process that is
    /// not of the loop.
    #[error("service '{service}': its {slots} publisher slot(s) are taken (`iox2 service details {service}` lists who holds them); a loop process started twice, or a process that is not of the loop; for iceoryx2 links set {LINK_SLOTS_VAR} in every process of the loop")]
    PublisherSlotsTaken { service: String, slots: usize },
    /// iceoryx2 could not list its nodes (or services) under its root.
    #[error("cannot list the iceoryx2 {what} under {root}: {source:?}")]
    List {
        what: &'static str,
        root: String,
        #[source]
        source: Cause,
    },
}

/// The iceoryx2 error underneath, kept for `source()`; messages show its
/// variant name (`IncompatibleTypes`), which is what a user searches for.
pub type Cause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// iceoryx2 could not list its `what` (services, nodes) under its root.
pub(crate) fn list_failed<E>(what: &'static str) -> impl FnOnce(E) -> ChannelError
where
    E: std::error::Error + Send + Sync + 'static,
{
    move |e| ChannelError::List {
        what,
        root: config().global.root_path().to_string(),
        source: Box::new(e),
    }
}

/// `what` failed on `service`: maps iceoryx2's error into [`ChannelError::Service`].
pub(crate) fn service_error<'a, E>(
    service: &'a ServiceName,
    what: &'static str,
) -> impl FnOnce(E) -> ChannelError + 'a
where
    E: std::error::Error + Send + Sync + 'static,
{
    move |e| ChannelError::Service {
        service: service.to_string(),
        what,
        source: Box::new(e),
    }
}

/// The service names under one prefix.
#[derive(Clone, Debug)]
pub struct ServiceNames {
    pub prefix: String,
    pub sensor: ServiceName,
    pub torque: ServiceName,
    pub plant_state: ServiceName,
    pub telemetry: ServiceName,
    /// Event: "a sensor sample was published" (event-driven wait).
    pub sensor_event: ServiceName,
    /// Event: "a torque sample was published" (event-driven wait).
    pub torque_event: ServiceName,
    /// `<prefix>/owner/plant` and `<prefix>/owner/controller`: see [`claim`].
    pub owner_plant: ServiceName,
    pub owner_controller: ServiceName,
}

impl ServiceNames {
    pub fn new(prefix: &str) -> Result<Self, ChannelError> {
        check_prefix(prefix)?;
        let name = |suffix: &str| service_name(prefix, suffix);
        Ok(Self {
            prefix: prefix.to_string(),
            sensor: name("sensor")?,
            torque: name("torque")?,
            plant_state: name("plant-state")?,
            telemetry: name("telemetry")?,
            sensor_event: name("sensor-event")?,
            torque_event: name("torque-event")?,
            owner_plant: name("owner/plant")?,
            owner_controller: name("owner/controller")?,
        })
    }

    /// The ownership service of `role`.
    pub fn owner(&self, role: Role) -> &ServiceName {
        match role {
            Role::Plant => &self.owner_plant,
            Role::Controller => &self.owner_controller,
        }
    }
}

/// The longest name any tool derives from a prefix: `bench pair --pingpong`'s
/// `<prefix>-pp<pid>/pingpong/ping-event` (a Linux pid has at most 7 digits);
/// the loop's own longest is `<prefix>/sensor-event`.
const LONGEST_SUFFIX: &str = "-pp4194304/pingpong/ping-event";

/// Longest prefix accepted: iceoryx2's service names hold at most
/// `MAX_SERVICE_NAME_LENGTH` (255) bytes, suffix included.
pub fn max_prefix_len() -> usize {
    ServiceName::max_len() - LONGEST_SUFFIX.len()
}

/// iceoryx2 0.10's rules for a service name (`ServiceName::new`): not
/// empty, at most 255 bytes, every byte in 1..=127 (ASCII without NUL), not
/// starting with `iox2://` (its internal services). On top of them, no
/// whitespace or other control characters: the prefix is typed on command
/// lines and printed in messages. Each rule has its own message, naming the
/// prefix, in the style of every other refusal.
pub fn check_prefix(prefix: &str) -> Result<(), ChannelError> {
    let bad = |reason: String| {
        Err(ChannelError::BadPrefix {
            prefix: prefix.escape_debug().to_string(),
            reason,
        })
    };
    if prefix.is_empty() {
        return bad("must not be empty".into());
    }
    if let Some(c) = prefix.chars().find(|c| !c.is_ascii()) {
        return bad(format!(
            "must be ASCII: iceoryx2 service names take no character from U+0080 on ('{c}')"
        ));
    }
    if let Some(c) = prefix
        .chars()
        .find(|c| c.is_ascii_whitespace() || c.is_ascii_control())
    {
        return bad(format!(
            "must contain no whitespace or control character ({:?})",
            c
        ));
    }
    if ServiceName::has_iox2_prefix(prefix) {
        return bad("must not start with iox2:// (iceoryx2's internal services)".into());
    }
    if prefix.len() > max_prefix_len() {
        return bad(format!(
            "must be at most {} characters, not {} (iceoryx2 service names hold {} bytes, and the longest is <prefix>{LONGEST_SUFFIX})",
            max_prefix_len(),
            prefix.len(),
            ServiceName::max_len(),
        ));
    }
    Ok(())
}

/// The iceoryx2 configuration of every process of the loop, and the one
/// `bench clean` looks in: iceoryx2's defaults (no config file), root
/// `/tmp/iceoryx2/` on Linux. Nothing here sets permissions: iceoryx2 0.10
/// makes everything owner-only unless built with its `dev_permissions`
/// feature, which this workspace does not enable (the modes:
/// docs/wire-contract.md, "Permissions").
pub fn config() -> &'static Config {
    // iceoryx2 warns on stderr that no config file exists; the defaults are what we want.
    set_log_level(LogLevel::Error);
    Config::global_config()
}

/// Why this user cannot use iceoryx2's root folder, if it cannot: another
/// user's loop created it with iceoryx2's owner-only permissions.
fn root_access_problem() -> Option<String> {
    use std::os::unix::fs::MetadataExt;
    let root = config().global.root_path().to_string();
    let meta = std::fs::metadata(&root).ok()?; // absent: iceoryx2 creates it
    let c = std::ffi::CString::new(root.as_bytes()).ok()?;
    // SAFETY: a valid NUL-terminated path; access() only reads it.
    let ok = unsafe { libc::access(c.as_ptr(), libc::R_OK | libc::W_OK | libc::X_OK) } == 0;
    if ok {
        return None;
    }
    Some(format!(
        "{root} belongs to uid {} (mode {:o}) and this user (uid {}) may not use it: iceoryx2 keeps a user's services to that user",
        meta.uid(),
        meta.mode() & 0o7777,
        // SAFETY: getuid has no preconditions.
        unsafe { libc::getuid() }
    ))
}

/// Creates the process's node. Signal handling is left to [`flexjoint_rt::signals`].
pub fn node(name: &str) -> Result<Node<Ipc>, ChannelError> {
    let config = config();
    let node_name = NodeName::new(name).map_err(|e| ChannelError::Node {
        source: Box::new(e),
        hint: String::new(),
    })?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| ChannelError::Node {
            source: Box::new(e),
            hint: root_access_problem().map_or(String::new(), |why| format!(": {why}")),
        })?;
    // A SIGKILLed process leaves its node and ports registered (a dead
    // controller holds the torque service's one publisher slot). iceoryx2's
    // default config already removes dead nodes on creation; this says so
    // when one is still found, or cannot be removed.
    let cleaned = node.try_cleanup_dead_nodes();
    if cleaned.cleanups > 0 || cleaned.failed_cleanups > 0 {
        crate::say!(
            "{name}: removed the stale resources of {} dead iceoryx2 node(s){}",
            cleaned.cleanups,
            if cleaned.failed_cleanups > 0 {
                format!(", {} could not be removed", cleaned.failed_cleanups)
            } else {
                String::new()
            }
        );
    }
    Ok(node)
}

/// [`node`] for a process about to open `services`: a failure names them
/// (another user's process is refused here, before any service).
pub fn node_for(name: &str, services: &[&ServiceName]) -> Result<Node<Ipc>, ChannelError> {
    node(name).map_err(|e| ChannelError::Join {
        services: services
            .iter()
            .map(|s| format!("'{s}'"))
            .collect::<Vec<_>>()
            .join(", "),
        reason: e.to_string(),
    })
}

/// The two ends of a loop: at most one of each runs on a prefix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Plant,
    Controller,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Controller => "controller",
        }
    }

    /// What a second process of this role on `prefix` is refused with:
    /// the start of [`ChannelError::Claimed`]'s message, which a
    /// supervisor reading the refused one's stderr can look for.
    pub fn refused_on(self, prefix: &str) -> String {
        format!("another {self} already runs on prefix '{prefix}'")
    }

    /// The other end of the loop.
    pub fn peer(self) -> Role {
        match self {
            Role::Plant => Role::Controller,
            Role::Controller => Role::Plant,
        }
    }
}

impl std::fmt::Display for Role {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A process's claim to its role on a prefix, held for as long as it runs
/// (a SIGKILLed owner's claim goes with its dead node, which the next
/// process's node cleans up).
pub struct Claim {
    _publisher: Publisher<Ipc, crate::msg::Owner, ()>,
    _service: PubSubFactory<Ipc, crate::msg::Owner, ()>,
}

/// `<prefix>/owner/<role>`'s one publisher: the guard against a second
/// plant or a second controller on a prefix. iceoryx2 counts a service's
/// publishers atomically in shared memory, so of two processes starting
/// at once exactly one gets it. A service of its own, not the data
/// services' `max_publishers`, so that iceoryx2's link can add its relay
/// publishers to those; a link cannot bridge this one (it would need a
/// publisher of its own here), so a claim never leaves its machine.
///
/// Taken once the process's ports are open, so that a peer that sees the
/// claim (see [`PeerClaim`]) knows its ports are there too: a tunnel's
/// relay ports on the data services are no sign of a plant or controller.
pub fn claim(node: &Node<Ipc>, names: &ServiceNames, role: Role) -> Result<Claim, ChannelError> {
    let name = names.owner(role);
    let service = owner_service(node, names, role)?;
    let publisher = service
        .publisher_builder()
        .create()
        .map_err(|e| ChannelError::Claimed {
            role,
            prefix: names.prefix.clone(),
            service: name.to_string(),
            source: Box::new(e),
        })?;
    Ok(Claim {
        _publisher: publisher,
        _service: service,
    })
}

/// The ownership service of `role` on the prefix; a process holds its
/// role while this has a publisher.
fn owner_service(
    node: &Node<Ipc>,
    names: &ServiceNames,
    role: Role,
) -> Result<PubSubFactory<Ipc, crate::msg::Owner, ()>, ChannelError> {
    let name = names.owner(role);
    node.service_builder(name)
        .publish_subscribe::<crate::msg::Owner>()
        .max_publishers(1)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .history_size(0)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(service_error(
            name,
            "cannot open or create the ownership service",
        ))
}

/// The peer's ownership service, watched: its claim is held on this
/// machine while the service has a publisher (a claim never crosses a link).
pub struct PeerClaim {
    service: PubSubFactory<Ipc, crate::msg::Owner, ()>,
}

impl PeerClaim {
    /// Whether a process on this machine holds the peer's role now.
    pub fn held(&self) -> bool {
        self.service.dynamic_config().number_of_publishers() >= 1
    }
}

/// Which publishers of the loop's services are the peer's: those of the
/// process that holds the peer's claim on this machine. Where a service
/// has room for links' relays ([`LINK_SLOTS_VAR`]), any process of the
/// same user may take a slot and publish; only the claim says which
/// publisher is the plant or the controller.
pub struct PeerPublishers {
    claim: PubSubFactory<Ipc, crate::msg::Owner, ()>,
}

impl PeerPublishers {
    /// The publishers of `role`'s process, on any of the prefix's services.
    pub fn open(node: &Node<Ipc>, names: &ServiceNames, role: Role) -> Result<Self, ChannelError> {
        Ok(Self {
            claim: owner_service(node, names, role)?,
        })
    }

    /// Whether publisher `id` (iceoryx2's value of its unique id) is of the
    /// process that holds the peer's claim now; `None` while no process on
    /// this machine holds it. An iceoryx2 id is made of its process's pid
    /// (and a time and a counter), so only the claim's one publisher is
    /// listed; called once a new publisher, not a sample.
    pub fn owns(&self, id: u128) -> Option<bool> {
        let mut owner = None;
        self.claim.dynamic_config().list_publishers(|d| {
            owner = Some(pid_of(d.publisher_id.value()));
            CallbackProgression::Stop
        });
        Some(pid_of(id) == owner?)
    }
}

/// The process an iceoryx2 id (of a publisher, a node) was made in.
fn pid_of(id: u128) -> u32 {
    iceoryx2_bb_posix::unique_system_id::UniqueSystemId::from(id)
        .pid()
        .value() as u32
}

/// Publishers whose verdict a receiver remembers.
const VERDICTS: usize = 8;

/// Publishers judged, each the peer's or not, remembered so that a
/// publisher is looked up once, not each sample. A verdict reached while
/// no process held the claim is not kept: the peer may be about to take it.
#[derive(Clone, Copy, Debug, Default)]
pub struct Verdicts {
    seen: [Option<(u128, bool)>; VERDICTS],
    next: usize,
    /// Publishers judged not the peer's, each counted once.
    pub foreign: u64,
}

impl Verdicts {
    /// Whether publisher `id` is the peer's; `None` while no process on
    /// this machine holds the claim.
    #[inline]
    pub fn judge(&mut self, peer: &PeerPublishers, id: u128) -> Option<bool> {
        if let Some((_, ours)) = self.seen.iter().flatten().find(|v| v.0 == id) {
            return Some(*ours);
        }
        let ours = peer.owns(id)?;
        self.seen[self.next % VERDICTS] = Some((id, ours));
        self.next += 1;
        if !ours {
            self.foreign += 1;
        }
        Some(ours)
    }
}

/// Which QoS a service gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// sensor, torque: latest wins.
    Loop,
    /// plant-state, telemetry: buffered for loggers.
    Observation,
}

/// Opens (or creates) a publish-subscribe service with the loop's QoS.
pub fn pubsub<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
    kind: Kind,
) -> Result<PubSubFactory<Ipc, T, ()>, ChannelError> {
    pubsub_with_slots(node, name, kind, link_slots()?)
}

fn pubsub_with_slots<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
    kind: Kind,
    slots: usize,
) -> Result<PubSubFactory<Ipc, T, ()>, ChannelError> {
    let max_buffer = match kind {
        Kind::Loop => LOOP_MAX_BUFFER,
        Kind::Observation => OBSERVER_BUFFER,
    };
    let opened = node
        .service_builder(name)
        .publish_subscribe::<T>()
        .max_publishers(1 + slots)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .history_size(0)
        .subscriber_max_buffer_size(max_buffer)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .open_or_create();
    use iceoryx2::service::builder::publish_subscribe::{
        PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
    };
    match opened {
        Ok(service) => Ok(service),
        Err(PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
            PublishSubscribeOpenError::DoesNotSupportRequestedAmountOfPublishers,
        )) => Err(ChannelError::FewerLinkSlots {
            service: name.to_string(),
            made: made_slots::<T>(node, name),
            asked: slots,
        }),
        Err(e) => Err(service_error(
            name,
            "cannot open or create the publish-subscribe service",
        )(e)),
    }
}

/// The link relay slots an existing service of `name` was made with.
fn made_slots<T: std::fmt::Debug + ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> usize {
    node.service_builder(name)
        .publish_subscribe::<T>()
        .open()
        .map_or(0, |s| s.static_config().max_publishers().saturating_sub(1))
}

/// Opens (or creates) a request-response service of `Req` and `Resp`
/// with iceoryx2's default QoS (what `bench transports` measures).
pub fn request_response<Req, Resp>(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<ReqRespFactory<Ipc, Req, (), Resp, ()>, ChannelError>
where
    Req: std::fmt::Debug + ZeroCopySend + 'static,
    Resp: std::fmt::Debug + ZeroCopySend + 'static,
{
    node.service_builder(name)
        .request_response::<Req, Resp>()
        .open_or_create()
        .map_err(service_error(
            name,
            "cannot open or create the request-response service",
        ))
}

/// Servers on a request-response service now.
pub fn servers<Req, Resp>(service: &ReqRespFactory<Ipc, Req, (), Resp, ()>) -> usize
where
    Req: std::fmt::Debug + ZeroCopySend + 'static,
    Resp: std::fmt::Debug + ZeroCopySend + 'static,
{
    service.dynamic_config().number_of_servers()
}

/// `<prefix>/<suffix>` as a service name, or why the prefix makes none.
pub fn service_name(prefix: &str, suffix: &str) -> Result<ServiceName, ChannelError> {
    ServiceName::new(&format!("{prefix}/{suffix}")).map_err(|e| ChannelError::BadPrefix {
        prefix: prefix.to_string(),
        reason: format!("must give a valid iceoryx2 service name ({e:?})"),
    })
}

/// Publishers on `service` now.
pub fn publishers<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
) -> usize {
    service.dynamic_config().number_of_publishers()
}

/// Subscribers on `service` now.
pub fn subscribers<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
) -> usize {
    service.dynamic_config().number_of_subscribers()
}

/// The loop's publisher of a service (its process holds the [`claim`]).
pub fn publisher<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
) -> Result<Publisher<Ipc, T, ()>, ChannelError> {
    use iceoryx2::port::publisher::PublisherCreateError;
    service
        .publisher_builder()
        .max_loaned_samples(2)
        .create()
        .map_err(|e| match e {
            PublisherCreateError::ExceedsMaxSupportedPublishers => {
                ChannelError::PublisherSlotsTaken {
                    service: service.name().to_string(),
                    slots: service.static_config().max_publishers(),
                }
            }
            e => service_error(service.name(), "cannot create the publisher")(e),
        })
}

/// A subscriber holding at most `buffer` samples (1 on the loop: latest wins).
pub fn subscriber<T: std::fmt::Debug + ZeroCopySend + 'static>(
    service: &PubSubFactory<Ipc, T, ()>,
    buffer: usize,
) -> Result<Subscriber<Ipc, T, ()>, ChannelError> {
    service
        .subscriber_builder()
        .buffer_size(buffer)
        .create()
        .map_err(service_error(
            service.name(),
            "cannot create the subscriber",
        ))
}

fn event_service(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>, ChannelError> {
    node.service_builder(name)
        .event()
        .max_nodes(MAX_NODES)
        .max_notifiers(2)
        .max_listeners(MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(service_error(
            name,
            "cannot open or create the event service",
        ))
}

pub fn notifier(node: &Node<Ipc>, name: &ServiceName) -> Result<Notifier<Ipc>, ChannelError> {
    event_service(node, name)?
        .notifier_builder()
        .create()
        .map_err(service_error(name, "cannot create the notifier"))
}

pub fn listener(node: &Node<Ipc>, name: &ServiceName) -> Result<Listener<Ipc>, ChannelError> {
    event_service(node, name)?
        .listener_builder()
        .create()
        .map_err(service_error(name, "cannot create the listener"))
}

/// The node of a loop process and the two services of the cycle itself
/// (sensor and torque); `observation` names its third service, for errors.
pub struct LoopServices {
    pub node: Node<Ipc>,
    pub role: Role,
    pub names: ServiceNames,
    pub sensor: PubSubFactory<Ipc, crate::msg::SensorSample, ()>,
    pub torque: PubSubFactory<Ipc, crate::msg::TorqueSample, ()>,
}

impl LoopServices {
    pub fn open(
        role: Role,
        prefix: &str,
        observation: fn(&ServiceNames) -> &ServiceName,
    ) -> Result<Self, ChannelError> {
        Self::open_with_link_slots(role, prefix, observation, link_slots()?)
    }

    /// [`LoopServices::open`] with room for `slots` link relays on the
    /// two services, whatever [`LINK_SLOTS_VAR`] says (a test that needs
    /// a rogue's publisher beside the loop's).
    pub fn open_with_link_slots(
        role: Role,
        prefix: &str,
        observation: fn(&ServiceNames) -> &ServiceName,
        slots: usize,
    ) -> Result<Self, ChannelError> {
        let names = ServiceNames::new(prefix)?;
        let node = node_for(
            role.name(),
            &[&names.sensor, &names.torque, observation(&names)],
        )?;
        Ok(Self {
            role,
            sensor: pubsub_with_slots(&node, &names.sensor, Kind::Loop, slots)?,
            torque: pubsub_with_slots(&node, &names.torque, Kind::Loop, slots)?,
            node,
            names,
        })
    }

    /// This process's claim to its role: call once its ports are open.
    pub fn claim(&self) -> Result<Claim, ChannelError> {
        claim(&self.node, &self.names, self.role)
    }

    /// The ownership service of the other end of the loop.
    pub fn peer_claim(&self) -> Result<PeerClaim, ChannelError> {
        Ok(PeerClaim {
            service: owner_service(&self.node, &self.names, self.role.peer())?,
        })
    }

    /// `e`, or, when it is a publisher slot taken while another process
    /// holds this process's own role's claim, the refusal of a second
    /// plant or controller ([`ChannelError::Claimed`]): with no link slots
    /// a second one is refused its publisher before it gets to the claim.
    pub fn second_of_role(&self, e: ChannelError) -> ChannelError {
        let ChannelError::PublisherSlotsTaken { .. } = e else {
            return e;
        };
        let held = owner_service(&self.node, &self.names, self.role)
            .is_ok_and(|s| s.dynamic_config().number_of_publishers() >= 1);
        if !held {
            return e;
        }
        ChannelError::Claimed {
            role: self.role,
            prefix: self.names.prefix.clone(),
            service: self.names.owner(self.role).to_string(),
            source: Box::new(e),
        }
    }

    /// The publishers that are the peer's.
    pub fn peer_publishers(&self) -> Result<PeerPublishers, ChannelError> {
        PeerPublishers::open(&self.node, &self.names, self.role.peer())
    }

    /// A controller's ports on the cycle's services now: one publishes
    /// torques and one subscribes to the samples (its own, or a link's).
    pub fn controller_ports_up(&self) -> bool {
        self.torque.dynamic_config().number_of_publishers() >= 1
            && self.sensor.dynamic_config().number_of_subscribers() >= 1
    }

    /// The observation service this process publishes.
    pub fn observation<T: std::fmt::Debug + ZeroCopySend + 'static>(
        &self,
        name: fn(&ServiceNames) -> &ServiceName,
    ) -> Result<PubSubFactory<Ipc, T, ()>, ChannelError> {
        pubsub(&self.node, name(&self.names), Kind::Observation)
    }
}

/// Maps a failed receive on `service` into [`ChannelError::Service`].
pub fn receive_failed(
    service: &ServiceName,
) -> impl FnOnce(iceoryx2::port::ReceiveError) -> ChannelError {
    let service = service.to_string();
    move |e| ChannelError::Service {
        service,
        what: "cannot receive",
        source: Box::new(e),
    }
}

/// Which step of publishing failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SendFailure {
    /// No sample to loan: every one is still held by a subscriber.
    Loan,
    /// The loaned sample could not be delivered.
    Send,
    /// The event notification after the send failed.
    Notify,
}

/// Copies `value` into a loaned sample and sends it. No allocation of its
/// own (iceoryx2 0.10 keeps one small shared state per loan, served by the
/// counting allocator's pool in the cycle).
#[inline]
pub fn publish<T: std::fmt::Debug + ZeroCopySend + 'static>(
    publisher: &Publisher<Ipc, T, ()>,
    value: T,
) -> Result<(), SendFailure> {
    let sample = publisher.loan_uninit().map_err(|_| SendFailure::Loan)?;
    sample
        .write_payload(value)
        .send()
        .map(|_| ())
        .map_err(|_| SendFailure::Send)
}

/// Writes `value` into a sample loaned ahead and publishes it.
#[inline]
pub fn publish_loaned<T: std::fmt::Debug + ZeroCopySend + 'static>(
    sample: iceoryx2::sample_mut_uninit::SampleMutUninit<Ipc, std::mem::MaybeUninit<T>, ()>,
    value: T,
) -> Result<(), SendFailure> {
    sample
        .write_payload(value)
        .send()
        .map(|_| ())
        .map_err(|_| SendFailure::Send)
}

/// Wakes the listener of the event strategy, if there is one.
#[inline]
pub fn notify(notifier: Option<&Notifier<Ipc>>) -> Result<(), SendFailure> {
    match notifier {
        Some(n) => n.notify().map(|_| ()).map_err(|_| SendFailure::Notify),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_follow_iceoryx2s_service_name_rules() {
        for ok in ["flexjoint", "a/b", "x-1_2.3", &"p".repeat(max_prefix_len())] {
            ServiceNames::new(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
        for (bad, why) in [
            ("", "empty"),
            ("has space", "whitespace"),
            ("tab\there", "whitespace"),
            ("bell\u{7}", "control"),
            ("fléx", "ASCII"),
            ("iox2://mine", "iox2://"),
            (&"p".repeat(max_prefix_len() + 1), "at most"),
        ] {
            let e = ServiceNames::new(bad).unwrap_err().to_string();
            assert!(
                e.starts_with("--prefix '") && e.contains(why),
                "{bad:?}: {e}"
            );
        }
    }

    #[test]
    fn link_slots_are_a_small_number_or_refused_by_name() {
        use std::ffi::OsStr;
        assert_eq!(parse_link_slots(None).unwrap(), 0);
        assert_eq!(parse_link_slots(Some(OsStr::new("2"))).unwrap(), 2);
        assert_eq!(parse_link_slots(Some(OsStr::new(" 3 "))).unwrap(), 3);
        for bad in ["4", "-1", "one", ""] {
            let e = parse_link_slots(Some(OsStr::new(bad)))
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with(&format!("{LINK_SLOTS_VAR}='{bad}'")) && e.contains("0 to 3"),
                "{bad:?}: {e}"
            );
        }
    }

    #[test]
    fn a_data_service_admits_its_publisher_and_the_link_slots_asked_no_more() {
        let node = node("test-slots").unwrap();
        let closed = service_name(&format!("test-slots-{}", std::process::id()), "closed").unwrap();
        let open = service_name(&format!("test-slots-{}", std::process::id()), "open").unwrap();
        let s0 =
            pubsub_with_slots::<crate::msg::SensorSample>(&node, &closed, Kind::Loop, 0).unwrap();
        let _ours = publisher(&s0).unwrap();
        let e = publisher(&s0).err().unwrap().to_string();
        assert!(
            e.contains("publisher slot(s) are taken") && e.contains(LINK_SLOTS_VAR),
            "{e}"
        );
        // A process asking for more room than the service was made with.
        let e = pubsub_with_slots::<crate::msg::SensorSample>(&node, &closed, Kind::Loop, 2)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("room for 0 link relays") && e.contains("asks for 2"),
            "{e}"
        );
        // Asking for less than there is opens it.
        let s1 =
            pubsub_with_slots::<crate::msg::SensorSample>(&node, &open, Kind::Loop, 1).unwrap();
        pubsub_with_slots::<crate::msg::SensorSample>(&node, &open, Kind::Loop, 0).unwrap();
        let (_a, _b) = (publisher(&s1).unwrap(), publisher(&s1).unwrap());
        assert!(publisher(&s1).is_err());
    }
}
