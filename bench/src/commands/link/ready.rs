//! `bench link-ready`: waits until iceoryx2 links between this domain and
//! another one on the same machine carry the loop's samples across, so
//! that a test or a demo starts its plant only then and loses no sample.
//!
//! Samples sent before a link's remote subscriber is known are dropped by
//! zenoh, and the tunnels take from half a second to several on a loaded
//! machine to connect and bridge. Two steps, each before the deadline:
//!
//! 1. On both domains, each of the loop's four data services has a port of
//!    a link (the tunnel's node is the one without a name: every process of
//!    this project names its node).
//! 2. Only then a probe, `<prefix>/link-probe` (u64), is published here
//!    every 5 ms until a subscriber on the other domain receives one. Its
//!    bridges open after the data services' ones, and a zenoh session
//!    passes declarations in order: the probe's arrival means the other
//!    side's subscriptions to the data services are known here too.
//!
//! Both domains must be on this machine: the process opens one node in
//! each. The tunnels must `--allow <prefix>/link-probe` besides the data
//! services.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use common::channel::{self, Ipc, ServiceNames};
use iceoryx2::node::NodeView as _;
use iceoryx2::prelude::*;

use crate::Failure;

/// Between two probes, and two looks at the services.
const PERIOD: Duration = Duration::from_millis(5);

#[derive(clap::Args)]
pub struct ReadyArgs {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The other domain's iceoryx2 config file (for examples/remote:
    /// domain-b/config/iceoryx2.toml).
    #[arg(long, value_name = "TOML")]
    pub remote_config: PathBuf,
    /// How long to wait for both steps (s); then exit 1 naming the step.
    #[arg(long, default_value_t = 30.0, value_name = "S")]
    pub within: f64,
    /// The data services the tunnels bridge (all four unless they
    /// `--allow` fewer).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "sensor,torque,plant-state,telemetry"
    )]
    pub services: Vec<String>,
}

const DATA: [&str; 4] = ["sensor", "torque", "plant-state", "telemetry"];

/// The probe's service name under `prefix`.
pub fn probe_service(prefix: &str) -> String {
    format!("{prefix}/link-probe")
}

pub fn run(args: &ReadyArgs) -> Result<(), Failure> {
    if !(args.within.is_finite() && args.within > 0.0 && args.within <= 86_400.0) {
        return Err(Failure::flag(
            "--within",
            args.within,
            "must be in (0, 86400] s",
        ));
    }
    let names = ServiceNames::new(&args.prefix)?;
    let here = channel::config().clone();
    let there = remote_config(args, &here)?;
    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(args.within);
    common::rt::install_stop_handler();
    let data = data_services(args, &names)?;
    for (domain, config) in [("this domain", &here), ("the other domain", &there)] {
        for service in &data {
            wait(deadline, || bridged(service, config)).map_err(|why| Failure::NotWithin {
                what: format!(
                    "no iceoryx2 link bridges '{service}' on {domain} ({})",
                    config.global.prefix
                ),
                within_s: args.within,
                why: format!(
                    "{why}: are the tunnels running with --allow for it (docs/remote.md)?"
                )
                .into(),
            })?;
        }
    }
    let bridged_at = started.elapsed();
    let probes = probe(&args.prefix, &here, &there, deadline).map_err(|why| {
        Failure::NotWithin {
            what: format!(
                "the links bridge the loop's services but no probe on '{}' crossed to the other domain",
                probe_service(&args.prefix)
            ),
            within_s: args.within,
            why: format!("{why}: do both tunnels --allow it?").into(),
        }
    })?;
    common::say!(
        "bench link-ready: the links bridge {}'s services after {:.0} ms; probe {probes} crossed after {:.0} ms",
        args.prefix,
        bridged_at.as_secs_f64() * 1e3,
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

/// `--services`, each one of the loop's four data services.
fn data_services(args: &ReadyArgs, names: &ServiceNames) -> Result<Vec<ServiceName>, Failure> {
    args.services
        .iter()
        .map(|leaf| match leaf.as_str() {
            "sensor" => Ok(names.sensor),
            "torque" => Ok(names.torque),
            "plant-state" => Ok(names.plant_state),
            "telemetry" => Ok(names.telemetry),
            other => Err(Failure::input(
                "--services",
                format!(
                    "'{other}' is none of the loop's data services ({})",
                    DATA.join(", ")
                ),
            )),
        })
        .collect()
}

/// The other domain's config; refused when it is this domain's.
fn remote_config(args: &ReadyArgs, here: &Config) -> Result<Config, Failure> {
    let path = args.remote_config.to_string_lossy();
    let file = FilePath::new(path.as_bytes())
        .map_err(|e| Failure::flag("--remote-config", &path, format!("not a file path ({e:?})")))?;
    let there = Config::from_file(&file)
        .map_err(|e| Failure::flag("--remote-config", &path, format!("{e:?}")))?;
    if there.global.prefix == here.global.prefix
        && there.global.root_path() == here.global.root_path()
    {
        return Err(Failure::flag(
            "--remote-config",
            &path,
            format!(
                "this domain's own (prefix '{}' in {}): give the other domain's",
                here.global.prefix,
                here.global.root_path()
            ),
        ));
    }
    Ok(there)
}

/// Polls `done` every [`PERIOD`] until it holds, the deadline or a signal.
fn wait(deadline: Instant, mut done: impl FnMut() -> bool) -> Result<(), &'static str> {
    while !done() {
        if common::rt::stop_requested() {
            return Err(" (stopped by a signal)");
        }
        if Instant::now() >= deadline {
            return Err("");
        }
        std::thread::sleep(PERIOD);
    }
    Ok(())
}

/// Whether a live node without a name (a link's) holds a port on `service`.
fn bridged(service: &ServiceName, config: &Config) -> bool {
    let Ok(Some(details)) = Ipc::details(service, config, MessagingPattern::PublishSubscribe)
    else {
        return false;
    };
    details
        .dynamic_details
        .is_some_and(|d| d.nodes.iter().any(is_link))
}

fn is_link(node: &NodeState<Ipc>) -> bool {
    match node {
        NodeState::Alive(view) => view
            .details()
            .as_ref()
            .is_some_and(|d| d.name().as_str().is_empty()),
        _ => false,
    }
}

/// Publishes the probe here until it arrives there; the probes sent.
fn probe(prefix: &str, here: &Config, there: &Config, deadline: Instant) -> Result<u64, String> {
    let name = ServiceName::new(&probe_service(prefix)).map_err(|e| format!(" ({e:?})"))?;
    let node = |config: &Config| {
        NodeBuilder::new()
            .name(&NodeName::new("bench-link-ready").expect("a valid node name"))
            .config(config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| format!(" (node: {e:?})"))
    };
    let (node_here, node_there) = (node(here)?, node(there)?);
    let open = |node: &Node<Ipc>| {
        node.service_builder(&name)
            .publish_subscribe::<u64>()
            .open_or_create()
            .map_err(|e| format!(" (service: {e:?})"))
    };
    let (service_here, service_there) = (open(&node_here)?, open(&node_there)?);
    let publisher = service_here
        .publisher_builder()
        .create()
        .map_err(|e| format!(" (publisher: {e:?})"))?;
    let subscriber = service_there
        .subscriber_builder()
        .create()
        .map_err(|e| format!(" (subscriber: {e:?})"))?;
    let mut sent = 0u64;
    let mut arrived = None;
    wait(deadline, || {
        if let Ok(Some(s)) = subscriber.receive() {
            arrived = Some(*s.payload());
            return true;
        }
        sent += 1;
        // A failed send is one probe fewer: the deadline says the rest.
        let _ = publisher.send_copy(sent);
        false
    })
    .map_err(str::to_string)?;
    arrived.ok_or_else(String::new)
}
