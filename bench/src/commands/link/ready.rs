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

use common::channel::{self, ServiceName, ServiceNames};
use common::link::{probe_service, Domain, Probe};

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

pub fn run(args: &ReadyArgs) -> Result<(), Failure> {
    if !(args.within.is_finite() && args.within > 0.0 && args.within <= 86_400.0) {
        return Err(Failure::flag(
            "--within",
            args.within,
            "must be in (0, 86400] s",
        ));
    }
    let names = ServiceNames::new(&args.prefix)?;
    let here = Domain::here();
    let there = remote_domain(args, &here)?;
    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(args.within);
    common::rt::install_stop_handler();
    let data = data_services(args, &names)?;
    for (domain, config) in [("this domain", &here), ("the other domain", &there)] {
        for service in &data {
            wait(deadline, || config.bridges(service)).map_err(|why| Failure::NotWithin {
                what: format!(
                    "no iceoryx2 link bridges '{service}' on {domain} ({})",
                    config.prefix()
                ),
                within_s: args.within,
                why: match config.relay_room(service) {
                    Some(0) => format!(
                        "{why}: it was made with room for no link relay: start every process of the loop with {}=1 (docs/remote.md)",
                        channel::LINK_SLOTS_VAR
                    ),
                    _ => format!(
                        "{why}: are the tunnels running with --allow for it (docs/remote.md)?"
                    ),
                }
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
fn remote_domain(args: &ReadyArgs, here: &Domain) -> Result<Domain, Failure> {
    let path = args.remote_config.display();
    let there = Domain::from_file(&args.remote_config)
        .map_err(|e| Failure::flag("--remote-config", &path, e.to_string()))?;
    if there.is(here) {
        return Err(Failure::flag(
            "--remote-config",
            &path,
            format!(
                "this domain's own (prefix '{}' in {}): give the other domain's",
                here.prefix(),
                here.root()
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

/// Why no probe crossed; its words follow the step's message.
#[derive(Debug, thiserror::Error)]
enum NotCrossed {
    #[error(" ({0})")]
    Ports(#[from] common::channel::ChannelError),
    #[error("{0}")]
    Wait(&'static str),
}

/// Publishes the probe here until it arrives there; the probes sent.
fn probe(
    prefix: &str,
    here: &Domain,
    there: &Domain,
    deadline: Instant,
) -> Result<u64, NotCrossed> {
    let probe = Probe::open(prefix, here, there)?;
    let mut sent = 0u64;
    let mut arrived = None;
    wait(deadline, || {
        arrived = probe.arrived();
        if arrived.is_some() {
            return true;
        }
        sent += 1;
        // A failed send is one probe fewer: the deadline says the rest.
        probe.send(sent);
        false
    })
    .map_err(NotCrossed::Wait)?;
    arrived.ok_or(NotCrossed::Wait(""))
}
