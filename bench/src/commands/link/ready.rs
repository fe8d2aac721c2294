//! `bench link-ready`: waits until iceoryx2 links between this domain and
//! another one on the same machine carry the loop's samples across
//! ([`common::link::wait_ready`]: each data service bridged in both
//! domains, then a probe crossed), so that a test or a demo starts its
//! plant only then and loses no sample: zenoh drops the samples sent
//! before a link's remote subscriber is known, and the tunnels take from
//! half a second to several on a loaded machine to connect and bridge.
//!
//! Both domains must be on this machine: the process opens one node in
//! each. The tunnels must `--allow <prefix>/link-probe` besides the data
//! services.

use std::path::PathBuf;
use std::time::Duration;

use common::channel::{self, ServiceName, ServiceNames};
use common::link::{wait_ready, Domain, NotReady};

use crate::Failure;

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
    let data = data_services(args, &names)?;
    common::rt::install_stop_handler();
    let within = Duration::from_secs_f64(args.within);
    let ready =
        wait_ready(&args.prefix, &here, &there, &data, within).map_err(|e| Failure::NotWithin {
            what: e.to_string(),
            within_s: args.within,
            why: hint(&e).into(),
        })?;
    common::say!(
        "bench link-ready: the links bridge {}'s services after {:.0} ms; probe {} crossed after {:.0} ms",
        args.prefix,
        ready.bridged_after.as_secs_f64() * 1e3,
        ready.probe,
        ready.crossed_after.as_secs_f64() * 1e3
    );
    Ok(())
}

/// What to look at, after how the wait ended.
fn hint(e: &NotReady) -> String {
    let how = |stopped: bool| {
        if stopped {
            " (stopped by a signal)"
        } else {
            ""
        }
    };
    match e {
        NotReady::NotBridged {
            relay_room: Some(0),
            stopped,
            ..
        } => format!(
            "{}: it was made with room for no link relay: start every process of the loop with {}=1 (docs/remote.md)",
            how(*stopped),
            channel::LINK_SLOTS_VAR
        ),
        NotReady::NotBridged { stopped, .. } => format!(
            "{}: are the tunnels running with --allow for it (docs/remote.md)?",
            how(*stopped)
        ),
        NotReady::NotCrossed {
            ports: Some(p), ..
        } => format!(" ({p}): do both tunnels --allow it?"),
        NotReady::NotCrossed { stopped, .. } => {
            format!("{}: do both tunnels --allow it?", how(*stopped))
        }
    }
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
