//! One resolved closed loop: the scenario plus everything the two loop
//! processes must agree on (prefix, wait, budget, warm-up, watchdog, cores).
//!
//! `bench pair` (and through it `sweep`, `soak`, `transports`) writes it once
//! as `spec.toml` in the results folder and hands it to each child with
//! `--spec FILE`; a person at a shell gives the same settings as flags, which
//! [`LoopSpec::from_flags`] turns into the same struct. Either way the
//! processes check it with [`LoopSpec::check`] before anything starts.
//!
//! ```
//! use common::spec::LoopSpec;
//!
//! let spec = LoopSpec::default();
//! let text = spec.to_toml();
//! let back = LoopSpec::from_toml_str(&text, "spec.toml").unwrap();
//! assert_eq!(back, spec);
//! assert_eq!(back.check().unwrap().budget_ns, 500_000); // half of 1 ms
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::channel::ServiceNames;
use crate::cli::{self, CycleArgs, ParamArgs, SchedArgs, WatchdogArgs};
use crate::config::{Config, ConfigError};
use crate::rt::nap::{Hybrid, WakeProfile};
use crate::wait::WaitStrategy;
use crate::watchdog::SafeTorque;

/// The watchdog's settings (see [`crate::watchdog`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WatchdogSpec {
    /// Consecutive misses that put the plant in its safe state (0: never).
    pub safe_after: u32,
    /// Consecutive valid answers that end it (≥ 1).
    pub resume_after: u32,
    pub safe_torque: SafeTorque,
    /// D of the damping law (N·m·s/rad, ≥ 0).
    pub safe_damping: f64,
}

impl Default for WatchdogSpec {
    fn default() -> Self {
        Self {
            safe_after: 3,
            resume_after: 10,
            safe_torque: SafeTorque::Zero,
            safe_damping: 0.5,
        }
    }
}

/// Where each process is pinned (none: not pinned).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cores {
    pub plant: Option<usize>,
    pub controller: Option<usize>,
}

impl Cores {
    /// The cores the loop's two cycle threads are pinned to.
    pub fn loop_cores(&self) -> Vec<usize> {
        self.plant.into_iter().chain(self.controller).collect()
    }
}

impl Default for Cores {
    fn default() -> Self {
        Self {
            plant: Some(0),
            controller: Some(1),
        }
    }
}

/// Everything one closed loop needs, as one value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopSpec {
    /// Prefix of every service name (`<prefix>/sensor`, ...).
    pub prefix: String,
    pub wait: WaitStrategy,
    /// Hybrid wait: stop sleeping this long before a sample is due (µs);
    /// the ceiling of a learned margin.
    pub spin_margin_us: f64,
    /// Hybrid wait: the longest single sleep (µs; 0: one sleep).
    #[serde(default)]
    pub sleep_slice_us: f64,
    /// Hybrid wait: the margin learned from each process's wake-ups.
    #[serde(default)]
    pub learn_margin: bool,
    /// What `wait = "auto"` chose and why, once resolved ([`Self::choose_wait`]).
    #[serde(default)]
    pub wait_choice: Option<String>,
    /// mlockall and SCHED_FIFO.
    pub rt: bool,
    /// SCHED_FIFO priority with `rt` (1..=99).
    pub priority: i32,
    /// The CPU wake-up latency request each process holds ("off" or µs).
    #[serde(default)]
    pub cpu_latency: crate::rt::CpuLatency,
    /// Torque deadline after the scheduled start of a cycle (µs); none: half the period.
    pub budget_us: Option<f64>,
    /// Cycles left out of the statistics at the start.
    pub warmup_cycles: u64,
    /// No schedule and no budget: each sample waits for the previous answer.
    #[serde(default)]
    pub lockstep: bool,
    /// Lockstep: no answer for this long ends the plant's run (s).
    #[serde(default = "default_controller_timeout")]
    pub controller_timeout_s: f64,
    pub watchdog: WatchdogSpec,
    pub cores: Cores,
    /// Run until SIGINT/SIGTERM instead of `scenario.sim.duration`
    /// (`--duration 0`; the record keeps the first rows that fit).
    #[serde(default)]
    pub until_stopped: bool,
    /// The scenario: plant, observer, controller, reference, rate, duration, faults.
    pub scenario: Config,
}

/// Sleeps of each length [`LoopSpec::choose_wait`] times on each core:
/// about a ninth of a second in all (it runs at every launch).
const WAKE_PROFILE_SLEEPS: usize = 40;

fn default_controller_timeout() -> f64 {
    1.0
}

impl Default for LoopSpec {
    fn default() -> Self {
        Self {
            prefix: crate::channel::DEFAULT_PREFIX.to_string(),
            wait: WaitStrategy::Hybrid,
            spin_margin_us: 200.0,
            sleep_slice_us: 0.0,
            learn_margin: false,
            wait_choice: None,
            rt: false,
            priority: 80,
            cpu_latency: crate::rt::CpuLatency::default(),
            budget_us: None,
            warmup_cycles: 200,
            lockstep: false,
            controller_timeout_s: default_controller_timeout(),
            watchdog: WatchdogSpec::default(),
            cores: Cores::default(),
            until_stopped: false,
            scenario: Config::default(),
        }
    }
}

/// What makes a spec unusable; each names the flag or key.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("--spec {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("--spec {path}: {message}")]
    Parse { path: String, message: String },
    /// A flag or setting out of its range.
    #[error(transparent)]
    Invalid(#[from] cli::ArgError),
    /// A prefix that gives no service name.
    #[error(transparent)]
    Prefix(#[from] crate::channel::ChannelError),
}

/// The numbers a checked spec gives the cycle, in whole nanoseconds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// The schedule's period (see [`crate::config::SimConfig::period_ns`]).
    pub period_ns: u64,
    /// The torque deadline after t_k.
    pub budget_ns: u64,
    /// The hybrid wait's margin, naps and learning.
    pub hybrid: Hybrid,
}

impl LoopSpec {
    /// The spec a person's flags describe (defaults, `--config`, then each
    /// flag; `--duration 0` runs until stopped).
    pub fn from_flags(
        params: &ParamArgs,
        prefix: &str,
        sched: &SchedArgs,
        cycle: &CycleArgs,
        watchdog: &WatchdogArgs,
        cores: Cores,
    ) -> Result<Self, SpecError> {
        Ok(Self {
            prefix: prefix.to_string(),
            wait: sched.wait,
            spin_margin_us: sched.spin_margin_us,
            sleep_slice_us: sched.sleep_slice_us,
            learn_margin: sched.learn_margin,
            wait_choice: None,
            rt: sched.rt,
            priority: sched.priority,
            cpu_latency: sched.cpu_latency,
            budget_us: cycle.budget_us,
            warmup_cycles: cycle.warmup_cycles,
            lockstep: cycle.lockstep,
            controller_timeout_s: cycle.controller_timeout,
            watchdog: WatchdogSpec {
                safe_after: watchdog.safe_after,
                resume_after: watchdog.resume_after,
                safe_torque: watchdog.safe_torque,
                safe_damping: watchdog.safe_damping,
            },
            cores,
            until_stopped: params.duration == Some(0.0),
            scenario: if params.duration == Some(0.0) {
                ParamArgs {
                    duration: None,
                    ..params.clone()
                }
                .resolve()?
            } else {
                params.resolve()?
            },
        })
    }

    /// `--spec FILE` when given, else what `flags` describe; then checked.
    pub fn resolve(
        file: Option<&Path>,
        flags: impl FnOnce() -> Result<Self, SpecError>,
    ) -> Result<(Self, Timing), SpecError> {
        let mut spec = match file {
            Some(path) => Self::from_file(path)?,
            None => flags()?,
        };
        let timing = spec.check()?;
        // A process started alone with `auto` measures its own core.
        spec.choose_wait();
        let timing = Timing {
            hybrid: spec.hybrid(),
            ..timing
        };
        Ok((spec, timing))
    }

    /// Parses and validates the scenario of a spec file's text (`origin`
    /// names it in errors).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, SpecError> {
        let spec: Self = toml::from_str(text).map_err(|e| SpecError::Parse {
            path: origin.to_string(),
            message: e.message().to_string(),
        })?;
        spec.scenario.validate()?;
        Ok(spec)
    }

    /// Reads a spec file, or standard input for `-`.
    pub fn from_file(path: &Path) -> Result<Self, SpecError> {
        let origin = path.display().to_string();
        let text = if origin == "-" {
            std::io::read_to_string(std::io::stdin())
        } else {
            std::fs::read_to_string(path)
        }
        .map_err(|source| SpecError::Read {
            path: origin.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &origin)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("every field of LoopSpec serialises")
    }

    /// Every check both processes make before they start: the clock can
    /// keep the rate, the budget fits the period, the prefix is a service
    /// name, the numbers are numbers. Returns the cycle's timing.
    pub fn check(&self) -> Result<Timing, SpecError> {
        cli::check_clock(&self.scenario)?;
        let period_ns = self.scenario.sim.period_ns();
        let budget_ns = cli::budget_ns(self.budget_us, period_ns)?;
        let range = |flag, value: &dyn std::fmt::Display, must: &'static str| {
            Err(cli::ArgError::out_of_range(flag, value, must).into())
        };
        let m = self.spin_margin_us;
        if !(m.is_finite() && m >= 0.0) {
            return range("--spin-margin-us", &m, "a finite number ≥ 0");
        }
        let sl = self.sleep_slice_us;
        if !(sl.is_finite() && sl >= 0.0) {
            return range("--sleep-slice-us", &sl, "a finite number ≥ 0");
        }
        if !(1..=99).contains(&self.priority) {
            return range("--priority", &self.priority, "from 1 to 99");
        }
        let d = self.watchdog.safe_damping;
        if !(d.is_finite() && d >= 0.0) {
            return range("--safe-damping", &d, "a finite number ≥ 0");
        }
        if self.watchdog.resume_after == 0 {
            return range("--resume-after", &0, "at least 1");
        }
        let c = self.controller_timeout_s;
        if !(c.is_finite() && c > 0.0 && c <= 3600.0) {
            return range(
                "--controller-timeout",
                &c,
                "a number of seconds > 0 and ≤ 3600",
            );
        }
        for (flag, core) in [
            ("--plant-core", self.cores.plant),
            ("--controller-core", self.cores.controller),
        ] {
            if let Some(core) = core {
                if !crate::rt::core_exists(core) {
                    return Err(cli::ArgError::NoCore { flag, core }.into());
                }
            }
        }
        ServiceNames::new(&self.prefix)?;
        Ok(Timing {
            period_ns,
            budget_ns,
            hybrid: self.hybrid(),
        })
    }

    /// The hybrid wait's settings in nanoseconds.
    pub fn hybrid(&self) -> Hybrid {
        Hybrid {
            margin_ns: (self.spin_margin_us * 1e3) as u64,
            slice_ns: (self.sleep_slice_us * 1e3) as u64,
            learn: self.learn_margin,
        }
    }

    /// Resolves `wait = "auto"` (once, before the processes start): sleeps
    /// of each length are timed on each loop core at once, and the wait
    /// becomes hybrid in naps no longer than the longest that woke as fast
    /// as a short one ([`WakeProfile::slice_ns`]), with a learned margin;
    /// spin when the period is no longer than the margin's ceiling (a
    /// hybrid wait would spin throughout), plain hybrid in lockstep (no
    /// schedule to sleep to). [`Self::wait_choice`] says which and why.
    /// Any other wait is left as it is.
    pub fn choose_wait(&mut self) {
        if self.wait != WaitStrategy::Auto {
            return;
        }
        if self.lockstep {
            // No schedule: each sample follows the answer before it.
            self.wait = WaitStrategy::Hybrid;
            self.wait_choice =
                Some("auto chose hybrid without timing sleeps: a lockstep loop has no schedule to sleep to".into());
            return;
        }
        let period_ns = self.scenario.sim.period_ns();
        let ceiling_ns = self.hybrid().margin_ns;
        if period_ns <= ceiling_ns {
            // Hybrid would never sleep, and so never learn: say it spins.
            self.wait = WaitStrategy::Spin;
            self.wait_choice = Some(format!(
                "auto chose spin: the period ({} µs) is no longer than the spin margin's ceiling (--spin-margin-us {} µs), so a hybrid wait would spin throughout",
                period_ns as f64 / 1e3,
                self.spin_margin_us
            ));
            return;
        }
        let cores = self.cores.loop_cores();
        let profiles: Vec<(Option<usize>, WakeProfile)> = if cores.is_empty() {
            vec![(None, WakeProfile::measure(WAKE_PROFILE_SLEEPS))]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = cores
                    .iter()
                    .map(|&c| {
                        s.spawn(move || {
                            crate::rt::pin_to_core(c);
                            crate::rt::set_timer_slack(1);
                            (Some(c), WakeProfile::measure(WAKE_PROFILE_SLEEPS))
                        })
                    })
                    .collect();
                handles.into_iter().filter_map(|h| h.join().ok()).collect()
            })
        };
        // The strictest core's: the shortest slice any core needs.
        let chosen = profiles
            .iter()
            .map(|(c, p)| (c, p, p.slice_ns(period_ns)))
            .filter(|(_, _, s)| *s > 0)
            .min_by_key(|(_, _, s)| *s);
        self.wait = WaitStrategy::Hybrid;
        self.learn_margin = true;
        self.wait_choice = Some(match chosen {
            Some((core, p, slice)) => {
                self.sleep_slice_us = slice as f64 / 1e3;
                format!(
                    "auto chose hybrid in naps of at most {} µs with a learned margin: {}",
                    slice / 1000,
                    p.why(
                        period_ns,
                        core.map_or("this".into(), |c| format!("core {c}"))
                    )
                )
            }
            None => {
                self.sleep_slice_us = 0.0;
                let (core, p) = &profiles[0];
                format!(
                    "auto chose hybrid, one sleep a period, with a learned margin: {}",
                    p.why(
                        period_ns,
                        core.map_or("this".into(), |c| format!("core {c}"))
                    )
                )
            }
        });
    }

    /// Cycles the plant runs (`u64::MAX`: until stopped).
    pub fn cycles(&self) -> u64 {
        if self.until_stopped {
            u64::MAX
        } else {
            self.scenario.sim.cycles()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spec_reads_back_as_written() {
        let mut spec = LoopSpec {
            prefix: "p/q".into(),
            wait: WaitStrategy::Hybrid,
            budget_us: Some(123.5),
            cores: Cores {
                plant: None,
                controller: Some(0),
            },
            ..Default::default()
        };
        spec.watchdog.safe_torque = SafeTorque::Damping;
        spec.scenario.sim.rate = 2500.0;
        let back = LoopSpec::from_toml_str(&spec.to_toml(), "t").unwrap();
        assert_eq!(back, spec);
        let t = back.check().unwrap();
        assert_eq!((t.period_ns, t.budget_ns), (400_000, 123_500));
    }

    #[test]
    fn a_bad_spec_is_refused_by_name() {
        let e = LoopSpec::from_toml_str("prefix = 'x'\nbogus = 1\n", "s.toml").unwrap_err();
        assert!(e.to_string().starts_with("--spec s.toml: "), "{e}");
        assert!(e.to_string().contains("bogus"), "{e}");
        let mut spec = LoopSpec {
            budget_us: Some(2000.0),
            ..Default::default()
        };
        let e = spec.check().unwrap_err().to_string();
        assert!(e.starts_with("--budget-us 2000: must be"), "{e}");
        spec.budget_us = None;
        spec.watchdog.safe_damping = f64::NAN;
        let e = spec.check().unwrap_err().to_string();
        assert!(e.starts_with("--safe-damping NaN"), "{e}");
        spec.watchdog.safe_damping = 0.5;
        spec.prefix = String::new();
        assert!(spec.check().is_err());
        let mut bad = LoopSpec::default().to_toml();
        bad = bad.replace("mass = ", "mass = -");
        let e = LoopSpec::from_toml_str(&bad, "s.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mass"), "{e}");
    }
}
