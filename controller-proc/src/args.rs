//! controller-proc's command line and what it refuses.

use std::path::PathBuf;

use clap::Parser;
use common::channel::ChannelError;
use common::cli::{ArgError, CoreArg, CycleArgs, LoopArgs, ParamArgs, WatchdogArgs};
use common::config::ConfigError;
use common::spec::{Cores, LoopSpec, SpecError, Timing};
use flexjoint_runtime::{BadTorque, SpoolError, TestTools};

#[derive(Parser)]
#[command(
    name = "controller-proc",
    version,
    about = "Real-time adaptive sliding observer-controller process"
)]
pub struct Args {
    /// The whole loop as one file (what `bench pair` writes; `-`: standard
    /// input) instead of the scenario and loop flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = common::cli::SPEC_REPLACES)]
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub loop_args: LoopArgs,
    /// Core to pin to, or none.
    #[arg(long, default_value = "1")]
    pub core: CoreArg,
    /// How long to wait for the first sensor sample (s).
    #[arg(
        long,
        default_value_t = 30.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub wait_for_plant: f64,
    /// The plant counts as gone after this long without a sample, once running (s).
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub plant_timeout: f64,
    /// Serve a plant on another host (its samples come through an iceoryx2
    /// link, docs/remote.md): refused without this flag, since the loop
    /// would then close over the network, tens of milliseconds per cycle.
    #[arg(long)]
    pub allow_remote_plant: bool,
    /// Write every answered sample (the sample as received, the torque, the
    /// telemetry) to FILE, through a ring the cycle never waits on; `bench
    /// pair --record` merges it into the run's recording.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// Test tool: busy-wait this long before answering (µs), to provoke misses.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "US",
        hide = true,
        allow_hyphen_values = true
    )]
    pub inject_delay_us: f64,
    /// Test tool: delay only every N-th sample (by sequence number).
    #[arg(long, default_value_t = 1, value_name = "N", hide = true, value_parser = clap::value_parser!(u64).range(1..))]
    pub inject_every: u64,
    /// Test tool: answer every --inject-every-th sample with a bad torque
    /// (nan, inf, huge = 1e6 N·m, wrong-seq = seq + 1000), to check the plant's guard.
    #[arg(long, value_enum, hide = true)]
    pub inject_torque: Option<BadTorqueArg>,
    /// Test tool: take the sensor sample SEQ and drop it, counted nowhere
    /// but as received (the books must find it unaccounted).
    #[arg(long, value_name = "SEQ", hide = true)]
    pub inject_discard: Option<u64>,
    /// Count every syscall of the cycle thread from the end of warm-up, by
    /// cycle, into controller.json's `syscalls` (as plant-proc's).
    #[arg(long)]
    pub audit_syscalls: bool,
    /// Loan the next outgoing sample on the critical path, not ahead (and,
    /// for the controller, no law run ahead): the loop as it was before
    /// the warm path, for measuring what it buys (docs/benchmarks.md, "The
    /// warm path").
    #[arg(long)]
    pub cold_path: bool,
}

/// `--inject-torque`.
#[derive(Clone, Copy, Debug, PartialEq, clap::ValueEnum)]
pub enum BadTorqueArg {
    Nan,
    Inf,
    Huge,
    WrongSeq,
}

impl From<BadTorqueArg> for BadTorque {
    fn from(a: BadTorqueArg) -> Self {
        match a {
            BadTorqueArg::Nan => BadTorque::Nan,
            BadTorqueArg::Inf => BadTorque::Inf,
            BadTorqueArg::Huge => BadTorque::Huge,
            BadTorqueArg::WrongSeq => BadTorque::WrongSeq,
        }
    }
}

/// Why controller-proc did not run, or how it ended badly.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Usage(#[from] ArgError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Channel(#[from] ChannelError),
    #[error("--record: {0}")]
    Record(#[from] SpoolError),
    #[error("--audit-syscalls: {0}")]
    Audit(#[from] common::rt::syscall_audit::AuditError),
    #[error("no plant published on '{service}' within {waited_s} s (start plant-proc --prefix {prefix})")]
    NoPlant {
        service: String,
        prefix: String,
        waited_s: f64,
    },
    #[error("the plant on prefix '{prefix}' is on another host: sensor samples came on '{service}' while no process on this machine holds '{owner}' (they came through an iceoryx2 link, which would close the loop over the network); refused without --allow-remote-plant (docs/remote.md)")]
    RemotePlant {
        prefix: String,
        service: String,
        owner: String,
    },
    #[error("the plant on '{service}' runs at another rate: sample {seq} has sim_time {sim_time} s, {} s at this controller's {rate} Hz (start both with the same --rate)", *seq as f64 / rate)]
    RateMismatch {
        service: String,
        seq: u64,
        sim_time: f64,
        rate: f64,
    },
}

impl common::cli::Exit for ControllerError {
    fn exit_code(&self) -> u8 {
        match self {
            ControllerError::Spec(_)
            | ControllerError::Usage(_)
            | ControllerError::Config(_)
            | ControllerError::Record(SpoolError::Create { .. }) => 2,
            _ => 1,
        }
    }
}

impl Args {
    /// The loop to join, checked: the `--spec` file, or the flags (the
    /// plant's cycle and watchdog are not the controller's business).
    pub fn spec(&self) -> Result<(LoopSpec, Timing), SpecError> {
        let (cycle, watchdog) = (CycleArgs::default(), WatchdogArgs::default());
        LoopSpec::resolve(self.spec.as_deref(), || {
            let cores = Cores {
                controller: self.core.get(),
                ..Cores::default()
            };
            let lp = &self.loop_args;
            LoopSpec::from_flags(
                &self.params,
                &lp.prefix,
                &lp.sched,
                &cycle,
                &watchdog,
                cores,
            )
        })
    }

    /// What the spec does not cover: this process's waits, outputs and test tools.
    pub fn check(&self) -> Result<TestTools, ControllerError> {
        for (flag, v) in [
            ("--wait-for-plant", self.wait_for_plant),
            ("--plant-timeout", self.plant_timeout),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ArgError::out_of_range(flag, v, "a positive number of seconds").into());
            }
        }
        let d = self.inject_delay_us;
        if !(d.is_finite() && d >= 0.0) {
            return Err(
                ArgError::out_of_range("--inject-delay-us", d, "a finite number ≥ 0").into(),
            );
        }
        common::cli::create_out_dir(self.loop_args.out.as_deref())?;
        Ok(TestTools {
            delay_ns: (d * 1e3) as u64,
            every: self.inject_every,
            bad_torque: self.inject_torque.map(BadTorque::from),
            discard: self.inject_discard,
        })
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;
    use common::cli::*;

    #[test]
    fn every_flag_a_spec_replaces_exists() {
        let unknown = unknown_ids(&super::Args::command(), &SPEC_REPLACES);
        assert!(
            unknown.is_empty(),
            "--spec conflicts with no such flag: {unknown:?}"
        );
    }
}
