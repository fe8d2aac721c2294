//! What a chaos run is asked for, and the schedule it draws: the options
//! are checked here, once, before anything starts.

use std::path::PathBuf;

use crate::schedule::{Disruption, Schedule, ScheduleError, Timing};

/// A chaos run's options. [`Default`] is `bench chaos`'s defaults: a
/// minute at 1 kHz, 8 faults a minute of every kind but stress.
#[derive(Clone, Debug, PartialEq)]
pub struct ChaosOptions {
    /// How long the storm blows (s), quiet lead-in and tail included.
    pub duration_s: f64,
    /// The schedule's seed: the same seed and options, the same schedule.
    pub seed: u64,
    /// The disruptions to draw from (empty: [`Disruption::defaults`]).
    pub kinds: Vec<Disruption>,
    /// No disruption at all (`kinds`, the seed and the rate of faults
    /// unused): the same audit of an undisturbed run, `bench soak`'s.
    pub quiet: bool,
    /// Faults a minute (at least one of each kind asked for).
    pub faults_per_minute: f64,
    /// The loop's rate (Hz).
    pub rate_hz: f64,
    /// The controller gives a silent plant up after this long (s); a plant
    /// is restarted well within it.
    pub plant_timeout_s: f64,
    /// The plant goes safe after this many misses in a row, and leaves it
    /// after `resume_after` valid answers in a row.
    pub safe_after: u32,
    pub resume_after: u32,
    /// A process's private resident memory may grow by this much (kB).
    pub rss_slack_kb: u64,
    /// The results folder (chaos.json, a folder per process life); `None`:
    /// a fresh one under runs/.
    pub out: Option<PathBuf>,
    /// The loop's iceoryx2 prefix; `None`: `chaos-<this process's id>`.
    pub prefix: Option<String>,
    /// The program the built-in load runs as `<it> chaos-load --seconds S`
    /// (bench); its folder holds the loop's binaries the rogues are run
    /// from. `None`: `bench` in [`common::cli::binary_dir`].
    pub load_program: Option<PathBuf>,
}

impl Default for ChaosOptions {
    fn default() -> Self {
        Self {
            duration_s: 60.0,
            seed: 1,
            kinds: Vec::new(),
            quiet: false,
            faults_per_minute: 8.0,
            rate_hz: 1000.0,
            plant_timeout_s: 5.0,
            safe_after: 20,
            resume_after: 10,
            rss_slack_kb: 64,
            out: None,
            prefix: None,
            load_program: None,
        }
    }
}

/// An option refused before anything starts; each names its value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OptionsError {
    #[error("must be in (0, 100000] Hz")]
    Rate { rate_hz: f64 },
    #[error("must be more than 0")]
    FaultsPerMinute { per_minute: f64 },
    #[error("must be at least 1 s (a plant restarts within it)")]
    PlantTimeout { timeout_s: f64 },
    #[error("must be at least 1: the watchdog is what is checked")]
    Watchdog,
    #[error("needs stress-ng on PATH (Debian: apt-get install stress-ng)")]
    NoStressNg,
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
}

impl ChaosOptions {
    /// The kinds asked for, or the defaults.
    pub fn kinds(&self) -> Vec<Disruption> {
        if self.kinds.is_empty() {
            Disruption::defaults()
        } else {
            let mut kinds = Vec::new();
            for &k in &self.kinds {
                if !kinds.contains(&k) {
                    kinds.push(k);
                }
            }
            kinds
        }
    }

    /// The schedule these options draw, or why they cannot run.
    pub fn schedule(&self) -> Result<Schedule, OptionsError> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 100_000.0) {
            return Err(OptionsError::Rate {
                rate_hz: self.rate_hz,
            });
        }
        if !(self.faults_per_minute.is_finite() && self.faults_per_minute > 0.0) {
            return Err(OptionsError::FaultsPerMinute {
                per_minute: self.faults_per_minute,
            });
        }
        if !(self.plant_timeout_s.is_finite() && self.plant_timeout_s >= 1.0) {
            return Err(OptionsError::PlantTimeout {
                timeout_s: self.plant_timeout_s,
            });
        }
        if self.safe_after == 0 || self.resume_after == 0 {
            return Err(OptionsError::Watchdog);
        }
        let timing = Timing {
            period_s: 1.0 / self.rate_hz,
            safe_after: self.safe_after,
            plant_timeout_s: self.plant_timeout_s,
        };
        if self.quiet {
            return Ok(Schedule::quiet(self.duration_s, timing)?);
        }
        let kinds = self.kinds();
        if kinds.contains(&Disruption::Stress) && !on_path("stress-ng") {
            return Err(OptionsError::NoStressNg);
        }
        Ok(Schedule::draw(
            self.seed,
            self.duration_s,
            self.faults_per_minute,
            &kinds,
            timing,
        )?)
    }
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_draw_a_schedule_and_a_bad_option_is_refused_by_value() {
        let s = ChaosOptions::default().schedule().unwrap();
        assert_eq!((s.seed, s.duration_s), (1, 60.0));
        assert_eq!(s.kinds, Disruption::defaults());
        let bad = ChaosOptions {
            rate_hz: 0.0,
            ..ChaosOptions::default()
        };
        assert_eq!(bad.schedule(), Err(OptionsError::Rate { rate_hz: 0.0 }));
        let short = ChaosOptions {
            duration_s: 20.0,
            ..ChaosOptions::default()
        };
        assert!(matches!(
            short.schedule(),
            Err(OptionsError::Schedule(ScheduleError::TooShort {
                kinds: 14,
                ..
            }))
        ));
        let twice = ChaosOptions {
            kinds: vec![Disruption::PlantKill, Disruption::PlantKill],
            ..ChaosOptions::default()
        };
        assert_eq!(twice.kinds(), vec![Disruption::PlantKill]);
        // Quiet: no injection, whatever the kinds and however short.
        let quiet = ChaosOptions {
            quiet: true,
            duration_s: 20.0,
            kinds: vec![Disruption::Stress],
            ..ChaosOptions::default()
        };
        let s = quiet.schedule().unwrap();
        assert!(s.injections.is_empty() && s.kinds.is_empty(), "{s:?}");
        assert_eq!(s.duration_s, 20.0);
        let instant = ChaosOptions {
            duration_s: 0.5,
            ..quiet
        };
        assert_eq!(
            instant.schedule(),
            Err(OptionsError::Schedule(ScheduleError::QuietTooShort {
                duration: 0.5
            }))
        );
    }
}
