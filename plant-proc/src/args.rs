//! plant-proc's command line and what it refuses.

use std::path::PathBuf;

use clap::Parser;
use common::channel::ChannelError;
use common::cli::{ArgError, CoreArg, CycleArgs, LoopArgs, ParamArgs, WatchdogArgs};
use common::spec::{Cores, LoopSpec, SpecError, Timing};
use flexjoint_runtime::blackbox::{BlackboxError, MAX_DUMPS, MAX_RING_ROWS};
use flexjoint_runtime::spool::SpoolError;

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
    /// Write every finished cycle (what was sampled, received and applied)
    /// to FILE, through a ring the cycle never waits on; `bench pair
    /// --record` merges it into the run's recording.
    #[arg(long, value_name = "FILE")]
    pub record: Option<PathBuf>,
    /// How long to wait for a controller to connect (s).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub wait_for_controller: f64,
    /// Be served by a controller on another host (its torques come through
    /// an iceoryx2 link, docs/remote.md): refused without this flag, since
    /// the loop would close over the network.
    #[arg(long)]
    pub allow_remote_controller: bool,
    /// Test tool: after waking for every --inject-late-wake-every-th cycle,
    /// busy-wait this long before sampling (a late plant wake-up on purpose).
    #[arg(long, default_value_t = 0.0, value_name = "US")]
    pub inject_late_wake_us: f64,
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub inject_late_wake_every: u64,
    /// Test tool: do not publish the sensor sample of cycle SEQ, but count
    /// it as published (the books must find it unaccounted).
    #[arg(long, value_name = "SEQ", hide = true)]
    pub inject_skip_publish: Option<u64>,
    /// Count every syscall of the cycle thread from the end of warm-up, by
    /// cycle, into plant.json's `syscalls` (Linux x86-64: syscall user
    /// dispatch; each call then costs a signal, so the loop's timing is not
    /// its own). Nothing of it runs without this flag (docs/loop.md).
    #[arg(long)]
    pub audit_syscalls: bool,
    /// Loan the next outgoing sample on the critical path, not ahead (and,
    /// for the controller, no law run ahead): the loop as it was before
    /// the warm path, for measuring what it buys (docs/benchmarks.md, "The
    /// warm path").
    #[arg(long)]
    pub cold_path: bool,
    #[command(flatten)]
    pub blackbox: BlackboxArgs,
}

/// The flight recorder: the cycles around each incident (safe state,
/// controller silent) in `<out>/blackbox-<seq>.csv`; only with `--out`.
#[derive(clap::Args)]
pub struct BlackboxArgs {
    /// Seconds of cycles kept before an incident; 0: no flight recorder.
    #[arg(
        long = "blackbox-s",
        default_value_t = 2.0,
        value_name = "SECONDS",
        allow_hyphen_values = true
    )]
    pub before_s: f64,
    /// Seconds recorded after the incident's cycle before the dump.
    #[arg(
        long = "blackbox-after-s",
        default_value_t = 0.5,
        value_name = "SECONDS",
        allow_hyphen_values = true
    )]
    pub after_s: f64,
    /// Dumps a run at most: the first ones are kept, later incidents counted.
    #[arg(long = "blackbox-dumps", default_value_t = 4, value_name = "N")]
    pub dumps: usize,
}

/// The flight recorder's rings, in cycles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BlackboxCycles {
    pub before: usize,
    pub after: usize,
    /// The seconds asked for did not fit a ring: both shortened alike.
    pub shortened: bool,
}

impl BlackboxArgs {
    fn check(&self) -> Result<(), PlantError> {
        for (flag, v) in [
            ("--blackbox-s", self.before_s),
            ("--blackbox-after-s", self.after_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(
                    ArgError::out_of_range(flag, v, "a finite number of seconds ≥ 0").into(),
                );
            }
        }
        if self.dumps > MAX_DUMPS {
            return Err(ArgError::out_of_range(
                "--blackbox-dumps",
                self.dumps,
                format!("at most {MAX_DUMPS}"),
            )
            .into());
        }
        Ok(())
    }

    /// The rings at `rate_hz` for a run of `run_cycles` (no longer than
    /// the run, and shortened to what a ring holds); none when off.
    pub fn cycles(&self, rate_hz: f64, run_cycles: u64) -> Option<BlackboxCycles> {
        if self.before_s == 0.0 {
            return None;
        }
        let most = run_cycles as f64;
        let before = (self.before_s * rate_hz).round().min(most);
        let after = (self.after_s * rate_hz).round().min(most);
        let room = (MAX_RING_ROWS - 1) as f64;
        let scale = (room / (before + after)).min(1.0);
        Some(BlackboxCycles {
            before: (before * scale).floor() as usize,
            after: (after * scale).floor() as usize,
            shortened: scale < 1.0,
        })
    }
}

/// Why plant-proc did not run, or stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Usage(#[from] ArgError),
    #[error(transparent)]
    Channel(#[from] ChannelError),
    #[error(transparent)]
    Blackbox(#[from] BlackboxError),
    #[error("--record: {0}")]
    Record(#[from] SpoolError),
    #[error("--audit-syscalls: {0}")]
    Audit(#[from] common::rt::syscall_audit::AuditError),
    #[error("no controller on prefix '{prefix}' after {waited_s} s (start controller-proc --prefix {prefix})")]
    NoController { prefix: String, waited_s: f64 },
    #[error("no controller on this machine holds '{owner}' after {waited_s} s, but '{torque}' has a publisher and '{sensor}' a subscriber that are no local controller's: an iceoryx2 link's relays, so a controller would answer from another host and the loop close over the network; refused without --allow-remote-controller (docs/remote.md)")]
    RemoteController {
        owner: String,
        torque: String,
        sensor: String,
        waited_s: f64,
    },
}

impl common::cli::Exit for PlantError {
    fn exit_code(&self) -> u8 {
        match self {
            PlantError::Spec(_)
            | PlantError::Usage(_)
            | PlantError::Record(SpoolError::Create { .. }) => 2,
            PlantError::Channel(_)
            | PlantError::NoController { .. }
            | PlantError::RemoteController { .. }
            | PlantError::Blackbox(_)
            | PlantError::Audit(_)
            | PlantError::Record(_) => 1,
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
            return Err(ArgError::out_of_range(
                "--wait-for-controller",
                w,
                "a finite number of seconds ≥ 0",
            )
            .into());
        }
        let d = self.inject_late_wake_us;
        if !(d.is_finite() && d >= 0.0) {
            return Err(
                ArgError::out_of_range("--inject-late-wake-us", d, "a finite number ≥ 0").into(),
            );
        }
        self.blackbox.check()?;
        Ok(common::cli::create_out_dir(self.loop_args.out.as_deref())?)
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;
    use common::cli::*;

    use super::{BlackboxArgs, BlackboxCycles};

    #[test]
    fn the_flight_recorder_keeps_its_seconds_at_the_rate_within_the_run_and_a_ring() {
        let args = |before_s, after_s| BlackboxArgs {
            before_s,
            after_s,
            dumps: 4,
        };
        let cycles = |before, after, shortened| {
            Some(BlackboxCycles {
                before,
                after,
                shortened,
            })
        };
        assert_eq!(
            args(2.0, 0.5).cycles(1000.0, 60_000),
            cycles(2000, 500, false)
        );
        assert_eq!(
            args(2.0, 0.5).cycles(1000.0, 1200),
            cycles(1200, 500, false)
        );
        assert_eq!(args(0.0, 0.5).cycles(1000.0, 60_000), None);
        let c = args(2.0, 0.5).cycles(1e6, u64::MAX).unwrap();
        assert!(
            c.shortened && c.before + c.after < super::MAX_RING_ROWS,
            "{c:?}"
        );
        let ratio = c.before as f64 / c.after as f64;
        assert!((ratio - 4.0).abs() < 1e-3, "both shortened alike: {c:?}");
    }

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
