//! The scenario and parameter flags shared by `bench sim`, `bench pair` and
//! `controller-proc`, so that every one of them reads a run's parameters the
//! same way: defaults, then `--config FILE`, then `--scenario`, then each flag.

use std::path::PathBuf;

use crate::config::{Config, ConfigError, Scenario};
use crate::model::Preset;
use crate::reference::Reference;
use crate::switching::SwitchingKind;

fn parse_preset(s: &str) -> Result<Preset, String> {
    match s {
        "physical" => Ok(Preset::Physical),
        "printed" => Ok(Preset::Printed),
        o => Err(format!(
            "unknown preset '{o}' (expected physical or printed)"
        )),
    }
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [a, b] => {
            let a: f64 = a.parse().map_err(|e| format!("'{a}': {e}"))?;
            let b: f64 = b.parse().map_err(|e| format!("'{b}': {e}"))?;
            if a.is_finite() && b.is_finite() {
                Ok([a, b])
            } else {
                Err(format!("'{s}': both values must be finite"))
            }
        }
        _ => Err(format!("'{s}': expected two numbers, as in 1,1")),
    }
}

fn parse_reference(s: &str) -> Result<Reference, String> {
    match s {
        "cosine" => Ok(Reference::default()),
        "step" => Ok(Reference::default_step()),
        "chirp" => Ok(Reference::default_chirp()),
        o => Err(format!(
            "unknown reference '{o}' (expected cosine, step or chirp; set its parameters in --config)"
        )),
    }
}

fn parse_on_off(s: &str) -> Result<bool, String> {
    match s {
        "on" | "true" => Ok(true),
        "off" | "false" => Ok(false),
        o => Err(format!("'{o}': expected on or off")),
    }
}

/// Parameter flags; every one overrides the configuration file.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ParamArgs {
    /// TOML file with any of the parameters (see `bench config` for every key).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// The paper's figure to reproduce: fig1 (k_o = 0.5, k_c = 0.25) or fig2 (k_o = k_c = 50).
    #[arg(long, value_parser = |s: &str| s.parse::<Scenario>())]
    pub scenario: Option<Scenario>,
    /// True plant's Km: physical (k/Jm = 4000) or printed (4500).
    #[arg(long, value_parser = parse_preset)]
    pub preset: Option<Preset>,
    /// Control rate (Hz).
    #[arg(long, value_name = "HZ", allow_hyphen_values = true)]
    pub rate: Option<f64>,
    /// Run length (s).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// Start of the steady-state window for the metrics (s); default 5, or half a shorter run.
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub settle: Option<f64>,
    /// Observer switching slope k_o.
    #[arg(long, allow_hyphen_values = true)]
    pub ko: Option<f64>,
    /// Controller switching slope k_c.
    #[arg(long, allow_hyphen_values = true)]
    pub kc: Option<f64>,
    /// Controller linear gain φ.
    #[arg(long, allow_hyphen_values = true)]
    pub phi: Option<f64>,
    /// Sliding-surface slope ξ.
    #[arg(long, allow_hyphen_values = true)]
    pub xi: Option<f64>,
    /// λ of the observer gains' λ-modification.
    #[arg(long, allow_hyphen_values = true)]
    pub lambda_o: Option<f64>,
    /// ϑ of the observer gains' λ-modification.
    #[arg(long, allow_hyphen_values = true)]
    pub vartheta_o: Option<f64>,
    /// λ of the controller gain's λ-modification.
    #[arg(long, allow_hyphen_values = true)]
    pub lambda_c: Option<f64>,
    /// ϑ of the controller gain's λ-modification.
    #[arg(long, allow_hyphen_values = true)]
    pub vartheta_c: Option<f64>,
    /// Torque limit (N·m); inf for none.
    #[arg(long, value_name = "NM", allow_hyphen_values = true)]
    pub u_max: Option<f64>,
    /// π of the parameter term b βᵀ(y,u) π, in the plant and (as π̂) in the observer, e.g. 1,1.
    #[arg(long, value_name = "PI1,PI2", value_parser = parse_pair, allow_hyphen_values = true)]
    pub pi: Option<[f64; 2]>,
    /// The observer's π̂ alone (after --pi).
    #[arg(long, value_name = "PI1,PI2", value_parser = parse_pair, allow_hyphen_values = true)]
    pub pi_hat: Option<[f64; 2]>,
    /// Switching function of observer and controller: tanh, sign or sigmoid.
    #[arg(long, value_parser = |s: &str| s.parse::<SwitchingKind>())]
    pub switching: Option<SwitchingKind>,
    /// λ-modification of θ and η: on or off (off freezes the gains).
    #[arg(long, value_parser = parse_on_off)]
    pub adapt: Option<bool>,
    /// The controller law: paper (the default), paper-frozen-gains,
    /// paper-no-sliding, pd-gravity, lqg, adrc or singular-perturbation (a baseline's gains in
    /// --config's [controller.<law>], designed on the model where unset).
    #[arg(long, value_parser = |s: &str| s.parse::<crate::law::LawKind>())]
    pub law: Option<crate::law::LawKind>,
    /// Reference: cosine (1 + cos 2t), step or chirp.
    #[arg(long, value_parser = parse_reference)]
    pub reference: Option<Reference>,
    /// A fault in the plant, KIND[=VALUE]@START[..END] (s), repeatable: link-mass=F,
    /// stiffness=F, actuator-gain=G, sensor-noise=SIGMA, sensor-frozen, sensor-nan.
    #[arg(long, value_name = "FAULT", value_parser = |s: &str| s.parse::<crate::fault::FaultSpec>())]
    pub fault: Vec<crate::fault::FaultSpec>,
}

impl ParamArgs {
    /// The validated configuration these flags describe.
    pub fn resolve(&self) -> Result<Config, ConfigError> {
        let cfg = match &self.config {
            Some(path) => Config::from_file(path)?,
            None => Config::default(),
        };
        self.resolve_on(cfg)
    }

    /// `cfg` (a recording's, say) with the scenario and each flag applied
    /// on top, validated; `--config` is the caller's to read.
    pub fn resolve_on(&self, mut cfg: Config) -> Result<Config, ConfigError> {
        if let Some(s) = self.scenario {
            s.apply(&mut cfg);
        }
        let set = |slot: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        if let Some(p) = self.preset {
            cfg.plant.preset = p;
        }
        set(&mut cfg.sim.rate, self.rate);
        set(&mut cfg.sim.duration, self.duration);
        if let Some(v) = self.settle {
            cfg.sim.settle = Some(v);
        }
        set(&mut cfg.observer.k, self.ko);
        set(&mut cfg.controller.k, self.kc);
        set(&mut cfg.controller.phi, self.phi);
        set(&mut cfg.controller.xi, self.xi);
        set(&mut cfg.observer.lambda, self.lambda_o);
        set(&mut cfg.observer.vartheta, self.vartheta_o);
        set(&mut cfg.controller.lambda, self.lambda_c);
        set(&mut cfg.controller.vartheta, self.vartheta_c);
        set(&mut cfg.controller.u_max, self.u_max);
        if let Some(pi) = self.pi {
            cfg.plant.pi = pi;
            cfg.observer.pi_hat = pi;
        }
        if let Some(pi) = self.pi_hat {
            cfg.observer.pi_hat = pi;
        }
        if let Some(s) = self.switching {
            cfg.observer.switching = s;
            cfg.controller.switching = s;
        }
        if let Some(a) = self.adapt {
            cfg.observer.adapt = a;
            cfg.controller.adapt = a;
        }
        if let Some(r) = self.reference {
            cfg.reference = r;
        }
        if let Some(law) = self.law {
            cfg.controller.law = law;
        }
        cfg.faults.extend(self.fault.iter().copied());
        cfg.validate()?;
        Ok(cfg)
    }
}

/// `--core N|none`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CoreArg {
    Core(usize),
    None,
}

impl std::str::FromStr for CoreArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "none" {
            return Ok(Self::None);
        }
        let n: usize = s
            .parse()
            .map_err(|_| format!("'{s}': expected a core number or none"))?;
        if crate::rt::core_exists(n) {
            Ok(Self::Core(n))
        } else {
            Err(format!(
                "core {n} does not exist or is not available to this process ({} cores online)",
                std::thread::available_parallelism().map_or(1, |n| n.get())
            ))
        }
    }
}

impl CoreArg {
    pub fn get(self) -> Option<usize> {
        match self {
            Self::Core(n) => Some(n),
            Self::None => None,
        }
    }
}

impl std::fmt::Display for CoreArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Core(n) => write!(f, "{n}"),
            Self::None => f.write_str("none"),
        }
    }
}

/// How a loop process waits and schedules itself; `bench pair` takes the
/// same flags and hands them on in a [`crate::spec::LoopSpec`].
#[derive(clap::Args, Debug, Clone)]
pub struct SchedArgs {
    /// How to wait for samples: auto (the default: measures this machine's
    /// sleeps at start-up and runs hybrid in naps short enough to wake hot,
    /// with a learned margin), spin, event or hybrid (docs/loop.md,
    /// "Choosing the wait").
    #[arg(long, default_value = "auto", value_parser = |s: &str| s.parse::<crate::wait::WaitStrategy>())]
    pub wait: crate::wait::WaitStrategy,
    /// Hybrid wait: stop sleeping this long before a sample is expected (µs); must exceed
    /// the machine's timer wake-up latency (event mode's plant_wake_jitter shows it).
    /// With a learned margin (auto, --learn-margin), its ceiling.
    #[arg(
        long,
        default_value_t = 200.0,
        value_name = "US",
        allow_hyphen_values = true
    )]
    pub spin_margin_us: f64,
    /// Hybrid wait: sleep in sleeps of at most this long (µs; 0: one sleep).
    /// On a VM, a sleep longer than the host's halt polling comes back cold
    /// (auto measures where that is).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "US",
        allow_hyphen_values = true
    )]
    pub sleep_slice_us: f64,
    /// Hybrid wait: learn the margin from this process's own wake-ups (twice
    /// their p99 over the last 256, plus 10 µs, from 20 µs up to --spin-margin-us).
    #[arg(long)]
    pub learn_margin: bool,
    /// mlockall and SCHED_FIFO; each step reports what it could do.
    #[arg(long)]
    pub rt: bool,
    /// SCHED_FIFO priority with --rt.
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub priority: i32,
    /// Hold a PM QoS CPU wake-up latency request of this many µs while running
    /// (/dev/cpu_dma_latency, as cyclictest does; needs root or write access),
    /// or off.
    #[arg(long, default_value = "0", value_name = "US|off", value_parser = |s: &str| s.parse::<crate::rt::CpuLatency>())]
    pub cpu_latency: crate::rt::CpuLatency,
}

impl SchedArgs {
    /// The hybrid margin in nanoseconds.
    pub fn spin_margin_ns(&self) -> u64 {
        (self.spin_margin_us * 1e3) as u64
    }
}

/// Flags every real-time loop process takes.
#[derive(clap::Args, Debug, Clone)]
pub struct LoopArgs {
    /// Prefix of every service name (`<prefix>/sensor`, ...).
    #[arg(long, default_value = crate::channel::DEFAULT_PREFIX)]
    pub prefix: String,
    #[command(flatten)]
    pub sched: SchedArgs,
    /// Folder for this process's results (JSON, .hgrm, CSV), created if
    /// missing; none: summary on screen only.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// A flag or setting refused before anything starts (exit 2); each names
/// the flag and its value.
#[derive(Debug, thiserror::Error)]
pub enum ArgError {
    /// `--budget-us 0: must be positive and at most the period (1000 µs)`.
    #[error("{flag} {value}: must be {must}")]
    OutOfRange {
        flag: &'static str,
        value: String,
        must: std::borrow::Cow<'static, str>,
    },
    /// The clock cannot keep the rate.
    #[error("sim.rate = {rate}: must be at most {max_hz} Hz on this machine: CLOCK_MONOTONIC's resolution is {resolution_ns} ns")]
    Clock {
        rate: f64,
        max_hz: f64,
        resolution_ns: u64,
    },
    /// A core this process cannot run on.
    #[error("{flag} {core}: core {core} does not exist or is not available to this process")]
    NoCore { flag: &'static str, core: usize },
    /// A results folder that cannot be created.
    #[error("{flag} {}: cannot create the folder: {source}", dir.display())]
    Folder {
        flag: String,
        dir: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl ArgError {
    /// `flag value: must be must`.
    pub fn out_of_range(
        flag: &'static str,
        value: impl std::fmt::Display,
        must: impl Into<std::borrow::Cow<'static, str>>,
    ) -> Self {
        Self::OutOfRange {
            flag,
            value: value.to_string(),
            must: must.into(),
        }
    }
}

/// An error a process ends with, and the exit code it maps to.
pub trait Exit: std::fmt::Display {
    /// 2: bad input, nothing started; 1: the run failed.
    fn exit_code(&self) -> u8;
}

/// A process's end: its code, or its error printed as `<program>: error: …`.
pub fn exit<E: Exit>(
    program: &str,
    result: Result<std::process::ExitCode, E>,
) -> std::process::ExitCode {
    result.unwrap_or_else(|e| {
        crate::say!("{program}: error: {e}");
        std::process::ExitCode::from(e.exit_code())
    })
}

/// The ids in `ids` that are no argument of `cmd` (a typo in a
/// `conflicts_with_all` list is not caught by clap in a release build).
pub fn unknown_ids<'a>(
    cmd: &clap::Command,
    ids: impl IntoIterator<Item = &'a &'a str>,
) -> Vec<&'a str> {
    let known: Vec<&str> = cmd.get_arguments().map(|a| a.get_id().as_str()).collect();
    ids.into_iter()
        .copied()
        .filter(|id| !known.contains(id))
        .collect()
}

/// The flags a `--spec` file replaces in every loop process (clap ids).
pub const SPEC_REPLACES: [&str; 30] = [
    "config",
    "scenario",
    "preset",
    "rate",
    "duration",
    "settle",
    "ko",
    "kc",
    "phi",
    "xi",
    "lambda_o",
    "vartheta_o",
    "lambda_c",
    "vartheta_c",
    "u_max",
    "pi",
    "pi_hat",
    "switching",
    "adapt",
    "reference",
    "fault",
    "wait",
    "spin_margin_us",
    "sleep_slice_us",
    "learn_margin",
    "rt",
    "priority",
    "cpu_latency",
    "prefix",
    "core",
];

/// And in the plant (and `bench pair`): its cycle and watchdog.
pub const SPEC_REPLACES_TOO: [&str; 8] = [
    "budget_us",
    "warmup_cycles",
    "lockstep",
    "controller_timeout",
    "safe_after",
    "resume_after",
    "safe_torque",
    "safe_damping",
];

/// The plant's cycle: its deadline and its warm-up (`plant-proc`, `bench pair`).
#[derive(clap::Args, Debug, Clone)]
pub struct CycleArgs {
    /// Deadline for the torque after the scheduled start of the cycle t_k (µs); default half the period.
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    pub budget_us: Option<f64>,
    /// Cycles at the start left out of the statistics.
    #[arg(long, default_value_t = 200)]
    pub warmup_cycles: u64,
    /// No schedule and no budget: sample k is published once the answer to
    /// k-1 is applied, so the loop is deterministic on any machine.
    #[arg(long)]
    pub lockstep: bool,
    /// Lockstep: the controller counts as gone after this long without an answer (s).
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub controller_timeout: f64,
}

impl Default for CycleArgs {
    /// The flags' defaults.
    fn default() -> Self {
        Self {
            budget_us: None,
            warmup_cycles: 200,
            lockstep: false,
            controller_timeout: 1.0,
        }
    }
}

/// The plant's watchdog (`plant-proc`, `bench pair`).
#[derive(clap::Args, Debug, Clone)]
pub struct WatchdogArgs {
    /// Consecutive deadline misses that put the plant in its safe state (0: never;
    /// hold the last torque for ever).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub safe_after: u32,
    /// Consecutive valid answers that end the safe state.
    #[arg(long, default_value_t = 10, value_name = "M", value_parser = clap::value_parser!(u32).range(1..))]
    pub resume_after: u32,
    /// Torque law in the safe state: zero, or motor damping u = -D q2'.
    #[arg(long, default_value = "zero", value_parser = |s: &str| s.parse::<crate::watchdog::SafeTorque>())]
    pub safe_torque: crate::watchdog::SafeTorque,
    /// D of the damping law (N·m·s/rad).
    #[arg(
        long,
        default_value_t = 0.5,
        value_name = "D",
        allow_hyphen_values = true
    )]
    pub safe_damping: f64,
}

impl Default for WatchdogArgs {
    /// The flags' defaults.
    fn default() -> Self {
        Self {
            safe_after: 3,
            resume_after: 10,
            safe_torque: crate::watchdog::SafeTorque::Zero,
            safe_damping: 0.5,
        }
    }
}

/// `--budget-us`: the torque deadline after the scheduled start of a cycle,
/// in whole nanoseconds; none: half the period. The same check in
/// `plant-proc` and `bench pair`, against the same integer period, so that
/// a budget `bench pair` accepts is one its plant accepts.
pub fn budget_ns(budget_us: Option<f64>, period_ns: u64) -> Result<u64, ArgError> {
    let Some(b) = budget_us else {
        return Ok(period_ns / 2);
    };
    let ns = (b * 1e3).round();
    if b.is_finite() && ns >= 1.0 && ns <= period_ns as f64 {
        Ok(ns as u64)
    } else {
        Err(ArgError::out_of_range(
            "--budget-us",
            b,
            format!(
                "positive and at most the period ({} µs)",
                period_ns as f64 / 1e3
            ),
        ))
    }
}

/// Refuses a rate whose period is shorter than CLOCK_MONOTONIC's resolution
/// (see [`crate::config::MAX_RATE_HZ`]).
pub fn check_clock(cfg: &Config) -> Result<(), ArgError> {
    let res = crate::rt::clock_resolution_ns();
    if cfg.sim.period_ns() < res {
        Err(ArgError::Clock {
            rate: cfg.sim.rate,
            max_hz: 1e9 / res as f64,
            resolution_ns: res,
        })
    } else {
        Ok(())
    }
}

/// `--out DIR` of a loop process: created with its parents when missing,
/// as every `--out` of this project is, before anything starts. A folder
/// that cannot be written is found, and reported file by file, when the
/// results are written.
pub fn create_out_dir(dir: Option<&std::path::Path>) -> Result<(), ArgError> {
    match dir {
        Some(d) => create_folder("--out", d),
        None => Ok(()),
    }
}

/// Creates `dir` and its parents for `flag`; the error names both. The
/// loop processes' `--out` and `bench pair`'s results folder.
pub fn create_folder(flag: &str, dir: &std::path::Path) -> Result<(), ArgError> {
    std::fs::create_dir_all(dir).map_err(|source| ArgError::Folder {
        flag: flag.to_string(),
        dir: dir.to_path_buf(),
        source,
    })
}

/// The folder the workspace's binaries are in: `$FLEXJOINT_BIN_DIR` when
/// set; else this executable's folder, or its parent when that is cargo's
/// `deps/` or `examples/` (a test, a doc test, an example of the workspace).
pub fn binary_dir() -> Result<std::path::PathBuf, NotBuilt> {
    if let Some(dir) = std::env::var_os("FLEXJOINT_BIN_DIR") {
        return Ok(dir.into());
    }
    let exe = std::env::current_exe().map_err(NotBuilt::NoExe)?;
    let dir = exe.parent().ok_or(NotBuilt::NoFolder)?;
    match dir.file_name().and_then(|n| n.to_str()) {
        Some("deps" | "examples") => Ok(dir.parent().unwrap_or(dir).to_path_buf()),
        _ => Ok(dir.to_path_buf()),
    }
}

/// The workspace binary `name` ([`binary_dir`]), there or refused by name.
pub fn sibling_binary(name: &'static str) -> Result<std::path::PathBuf, NotBuilt> {
    let dir = binary_dir()?;
    let path = dir.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(NotBuilt::Missing { name, dir })
    }
}

/// A workspace binary that is not where [`binary_dir`] looks.
#[derive(Debug, thiserror::Error)]
pub enum NotBuilt {
    #[error("cannot locate this executable: {0}")]
    NoExe(#[source] std::io::Error),
    #[error("this executable has no parent folder")]
    NoFolder,
    #[error(
        "{name} not found in {} (this executable's folder, or $FLEXJOINT_BIN_DIR): build the whole workspace first with `cargo build --release --workspace`",
        dir.display()
    )]
    Missing {
        name: &'static str,
        dir: std::path::PathBuf,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budgets_are_checked_against_the_integer_period() {
        assert_eq!(budget_ns(None, 333_333).unwrap(), 166_666);
        assert_eq!(budget_ns(Some(333.333), 333_333).unwrap(), 333_333);
        assert_eq!(budget_ns(Some(100.0), 333_333).unwrap(), 100_000);
        for bad in [333.334, 0.0, 0.0004, -1.0, f64::NAN, f64::INFINITY] {
            let e = budget_ns(Some(bad), 333_333).unwrap_err();
            assert!(
                matches!(
                    e,
                    ArgError::OutOfRange {
                        flag: "--budget-us",
                        ..
                    }
                ),
                "{e:?}"
            );
            assert_eq!(
                e.to_string(),
                format!("--budget-us {bad}: must be positive and at most the period (333.333 µs)")
            );
        }
    }
}
