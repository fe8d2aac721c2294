//! `bench chaos-flood`: a rogue peer on one of the loop's services
//! (`flexjoint_chaos::flood`): forged samples as fast as it can, a
//! subscriber that never releases, or a publisher opened and closed in a
//! loop. The storm's helper and the tests' (tests/tests/rogue_peers.rs).

use std::time::Duration;

use flexjoint_chaos::flood::{self, Mode, Service};

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ServiceArg {
    Sensor,
    Torque,
    PlantState,
    Telemetry,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    Flood,
    Hoard,
    Churn,
}

#[derive(clap::Args)]
pub struct ChaosFloodArgs {
    /// Prefix of the loop's services.
    #[arg(long, default_value = common::channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// The service to be a rogue on.
    #[arg(long, value_enum)]
    pub service: ServiceArg,
    /// What to do there.
    #[arg(long, value_enum, default_value = "flood")]
    pub mode: ModeArg,
    /// How long (s).
    #[arg(long, value_name = "S")]
    pub seconds: f64,
}

pub fn run(args: &ChaosFloodArgs) -> Result<(), crate::Failure> {
    if !(args.seconds.is_finite() && args.seconds >= 0.0) {
        return Err(crate::Failure::flag(
            "--seconds",
            args.seconds,
            "must be a time in seconds",
        ));
    }
    common::rt::install_stop_handler();
    let service = match args.service {
        ServiceArg::Sensor => Service::Sensor,
        ServiceArg::Torque => Service::Torque,
        ServiceArg::PlantState => Service::PlantState,
        ServiceArg::Telemetry => Service::Telemetry,
    };
    let mode = match args.mode {
        ModeArg::Flood => Mode::Flood,
        ModeArg::Hoard => Mode::Hoard,
        ModeArg::Churn => Mode::Churn,
    };
    let done = flood::flood(
        &args.prefix,
        service,
        mode,
        Duration::from_secs_f64(args.seconds),
    )?;
    println!(
        "{}",
        serde_json::to_string(&done).map_err(|source| crate::Failure::Json {
            what: "what the rogue did",
            source,
        })?
    );
    Ok(())
}
