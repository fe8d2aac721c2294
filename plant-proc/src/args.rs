//! plant-proc's command line and what it refuses.

use std::path::PathBuf;

use clap::Parser;
use common::channel::ChannelError;
use common::cli::{CoreArg, CycleArgs, LoopArgs, ParamArgs, WatchdogArgs};
use common::spec::{Cores, LoopSpec, SpecError, Timing};

#[derive(Parser)]
#[command(
    name = "plant-proc",
    version,
    about = "Real-time flexible-joint plant process"
)]
pub struct Args {
    /// The whole loop as one file (what `bench pair` writes; `-`: standard
    /// input) instead of the scenario, loop, cycle and watchdog flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = common::cli::SPEC_REPLACES.iter().chain(&common::cli::SPEC_REPLACES_TOO))]
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub loop_args: LoopArgs,
    /// Core to pin to, or none.
    #[arg(long, default_value = "0")]
    pub core: CoreArg,
    #[command(flatten)]
    pub cycle: CycleArgs,
    #[command(flatten)]
    pub watchdog: WatchdogArgs,
    /// How long to wait for a controller to connect (s).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub wait_for_controller: f64,
    /// Test tool: after waking for every --inject-late-wake-every-th cycle,
    /// busy-wait this long before sampling (a late plant wake-up on purpose).
    #[arg(long, default_value_t = 0.0, value_name = "US")]
    pub inject_late_wake_us: f64,
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub inject_late_wake_every: u64,
}

/// Why plant-proc did not run, or stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Channel(#[from] ChannelError),
    #[error("no controller on prefix '{prefix}' after {waited_s} s (start controller-proc --prefix {prefix})")]
    NoController { prefix: String, waited_s: f64 },
}

impl common::cli::Exit for PlantError {
    fn exit_code(&self) -> u8 {
        match self {
            PlantError::Spec(_) | PlantError::Usage(_) => 2,
            PlantError::Channel(_) | PlantError::NoController { .. } => 1,
        }
    }
}

impl Args {
    /// The loop to run, checked: the `--spec` file, or the flags.
    pub fn spec(&self) -> Result<(LoopSpec, Timing), SpecError> {
        let cores = Cores {
            plant: self.core.get(),
            ..Cores::default()
        };
        LoopSpec::resolve(self.spec.as_deref(), || {
            let lp = &self.loop_args;
            LoopSpec::from_flags(
                &self.params,
                &lp.prefix,
                &lp.sched,
                &self.cycle,
                &self.watchdog,
                cores,
            )
        })
    }

    /// What the spec does not cover: this process's own waits and outputs.
    pub fn check(&self) -> Result<(), PlantError> {
        let w = self.wait_for_controller;
        if !(w.is_finite() && w >= 0.0) {
            return Err(PlantError::Usage(format!(
                "--wait-for-controller {w}: must be a finite number of seconds ≥ 0"
            )));
        }
        let d = self.inject_late_wake_us;
        if !(d.is_finite() && d >= 0.0) {
            return Err(PlantError::Usage(format!(
                "--inject-late-wake-us {d}: must be a finite number ≥ 0"
            )));
        }
        common::cli::check_out_dir(self.loop_args.out.as_deref()).map_err(PlantError::Usage)
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;
    use common::cli::*;

    #[test]
    fn every_flag_a_spec_replaces_exists() {
        let unknown = unknown_ids(
            &super::Args::command(),
            SPEC_REPLACES.iter().chain(&SPEC_REPLACES_TOO),
        );
        assert!(
            unknown.is_empty(),
            "--spec conflicts with no such flag: {unknown:?}"
        );
    }
}
