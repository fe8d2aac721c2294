//! The storm, drawn from a seed before anything runs: which fault, when,
//! for how long, and which of them overlap. Pure: the same seed, duration,
//! kinds and rate give the same schedule on any machine, so a run that
//! found a violation can be run again as it was.
//!
//! The run is cut into equal slots, one fault each, in a shuffled order
//! that holds every kind asked for at least once. A fault keeps to its
//! slot, so two faults on one process never overlap; every third slot also
//! gets a partner, a fault on another process that begins while the first
//! one holds (a controller killed while the plant is frozen, a logger's
//! disk full during a burst of load).

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A disruption of the loop's processes: what a fault does, and to whom
/// (not a plant fault of `flexjoint_control::fault`, which the plant's
/// model suffers; these are done to the processes from outside). Its
/// kebab-case name is the one `--faults` takes and chaos.json holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Disruption {
    /// SIGKILL, restarted after the hold (a new controller episode).
    ControllerKill,
    /// SIGSTOP for fewer periods than the watchdog's `--safe-after`.
    ControllerStopShort,
    /// SIGSTOP for many times `--safe-after` periods: the plant goes safe.
    ControllerStopLong,
    /// SIGKILL, restarted at once, within the controller's `--plant-timeout`.
    PlantKill,
    /// SIGSTOP for less than the controller's `--plant-timeout`.
    PlantStop,
    LoggerStop,
    /// SIGKILL, restarted after the hold.
    LoggerKill,
    /// RLIMIT_FSIZE 0 on the running logger for the hold, then lifted and
    /// the logger restarted (it writes nothing after its first failure).
    LoggerDiskFull,
    /// A burst of CPU load on the loop's cores (the built-in load process).
    Load,
    /// stress-ng's memory and I/O workers for the hold (OSADL's load).
    Stress,
    /// A second controller-proc on the prefix: must be refused.
    RogueController,
    /// A second plant-proc on the prefix: must be refused.
    RoguePlant,
    /// A subscriber that never reads (a logger-proc frozen once subscribed).
    RogueSubscriber,
    /// Forged samples as fast as a process can on one of the loop's
    /// services (by the injection's number: sensor, torque, plant-state,
    /// telemetry), each claiming the seq after the latest real one
    /// (`bench chaos-flood`): all set aside, none taken.
    RoguePublisher,
    /// A publisher opened, one forged sample, closed, again and again, on
    /// sensor or torque (by the injection's number).
    RogueChurn,
}

/// Which process a fault acts on; two faults of one target never overlap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    Controller,
    Plant,
    Logger,
    /// The machine (load), or a process of its own (a rogue peer).
    Outside,
}

impl Disruption {
    pub const ALL: [Disruption; 15] = [
        Disruption::ControllerKill,
        Disruption::ControllerStopShort,
        Disruption::ControllerStopLong,
        Disruption::PlantKill,
        Disruption::PlantStop,
        Disruption::LoggerStop,
        Disruption::LoggerKill,
        Disruption::LoggerDiskFull,
        Disruption::Load,
        Disruption::Stress,
        Disruption::RogueController,
        Disruption::RoguePlant,
        Disruption::RogueSubscriber,
        Disruption::RoguePublisher,
        Disruption::RogueChurn,
    ];

    /// The default set: everything this project brings (not stress-ng).
    pub fn defaults() -> Vec<Disruption> {
        Self::ALL
            .into_iter()
            .filter(|k| *k != Disruption::Stress)
            .collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Disruption::ControllerKill => "controller-kill",
            Disruption::ControllerStopShort => "controller-stop-short",
            Disruption::ControllerStopLong => "controller-stop-long",
            Disruption::PlantKill => "plant-kill",
            Disruption::PlantStop => "plant-stop",
            Disruption::LoggerStop => "logger-stop",
            Disruption::LoggerKill => "logger-kill",
            Disruption::LoggerDiskFull => "logger-disk-full",
            Disruption::Load => "load",
            Disruption::Stress => "stress",
            Disruption::RogueController => "rogue-controller",
            Disruption::RoguePlant => "rogue-plant",
            Disruption::RogueSubscriber => "rogue-subscriber",
            Disruption::RoguePublisher => "rogue-publisher",
            Disruption::RogueChurn => "rogue-churn",
        }
    }

    pub fn target(self) -> Target {
        use Disruption::*;
        match self {
            ControllerKill | ControllerStopShort | ControllerStopLong => Target::Controller,
            PlantKill | PlantStop => Target::Plant,
            LoggerStop | LoggerKill | LoggerDiskFull => Target::Logger,
            Load | Stress | RogueController | RoguePlant | RogueSubscriber | RoguePublisher
            | RogueChurn => Target::Outside,
        }
    }

    /// The process a rogue would stand in for: while that one is dead, a
    /// second one is no rogue but its replacement, so the two never pair.
    fn stands_in(self) -> Target {
        match self {
            Disruption::RogueController => Target::Controller,
            Disruption::RoguePlant => Target::Plant,
            _ => Target::Outside,
        }
    }

    /// The hold's range (s) for a loop of period `period_s` whose watchdog
    /// trips after `safe_after` misses and whose controller gives a plant
    /// up after `plant_timeout` s.
    fn hold_range(self, t: &Timing) -> (f64, f64) {
        use Disruption::*;
        let trip = f64::from(t.safe_after) * t.period_s;
        match self {
            // Shorter than the watchdog needs, and a signal's latency on a
            // busy VM is a millisecond or two: at most half the trip time.
            ControllerStopShort => (0.0, 0.5 * trip),
            ControllerStopLong => ((10.0 * trip).max(0.2), (50.0 * trip).max(2.0)),
            ControllerKill => (0.1, 1.0),
            // The kill and the restart take what they take; the hold is the
            // pause between them, well inside the plant timeout.
            PlantKill => (0.0, (0.1 * t.plant_timeout_s).min(0.5)),
            PlantStop => (0.05, 0.5 * t.plant_timeout_s),
            LoggerStop => (0.1, 3.0),
            LoggerKill => (0.0, 1.0),
            LoggerDiskFull => (0.5, 3.0),
            Load | Stress => (1.0, 8.0),
            // A rogue is refused at its start; by the hold's end it must
            // have been.
            RogueController | RoguePlant => (2.0, 2.0),
            RogueSubscriber | RoguePublisher => (1.0, 5.0),
            RogueChurn => (1.0, 3.0),
        }
    }
}

/// A name that is no [`Disruption`]'s.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown fault '{name}' (known: {})", known_names())]
pub struct UnknownDisruption {
    pub name: String,
}

fn known_names() -> String {
    let names: Vec<_> = Disruption::ALL.iter().map(|k| k.name()).collect();
    names.join(", ")
}

impl std::str::FromStr for Disruption {
    type Err = UnknownDisruption;
    fn from_str(s: &str) -> Result<Self, UnknownDisruption> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownDisruption { name: s.into() })
    }
}

impl std::fmt::Display for Disruption {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The loop's figures a schedule is drawn for.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub period_s: f64,
    pub safe_after: u32,
    pub plant_timeout_s: f64,
}

/// One fault: `kind` from `at_s` (since the loop started) for `hold_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Injection {
    /// Its number in the schedule, in time order (the report names it).
    pub id: usize,
    pub kind: Disruption,
    pub at_s: f64,
    pub hold_s: f64,
    /// The injection it overlaps on purpose (it began during that one's hold).
    pub overlaps: Option<usize>,
}

impl Injection {
    pub fn end_s(&self) -> f64 {
        self.at_s + self.hold_s
    }
}

/// Quiet time before the first fault (the loop settles, every process is
/// sampled once) and after the last (the last recovery is seen).
pub const LEAD_S: f64 = 5.0;
pub const TAIL_S: f64 = 5.0;
/// The shortest slot: the longest recovery (a plant restarted, its
/// controller back, M answers) fits in it on this VM with room to spare.
pub const MIN_SLOT_S: f64 = 3.0;
/// Every this many slots holds an overlapping pair.
const PAIR_EVERY: usize = 3;

/// Why no schedule can be drawn.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScheduleError {
    #[error("too short for one fault of each of the {kinds} kinds asked for: it needs at least {needed} s ({LEAD_S} s before the first, {MIN_SLOT_S} s a fault, {TAIL_S} s after the last)")]
    TooShort {
        duration: f64,
        kinds: usize,
        needed: f64,
    },
    #[error("--faults is empty")]
    NoFaults,
    #[error("{duration} s: a quiet run lasts at least 1 s")]
    QuietTooShort { duration: f64 },
}

/// The schedule: its inputs and its injections in time order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    pub seed: u64,
    pub duration_s: f64,
    pub faults_per_minute: f64,
    pub kinds: Vec<Disruption>,
    pub timing: Timing,
    pub injections: Vec<Injection>,
}

/// The shortest run that holds one fault of each of `kinds` kinds.
pub fn min_duration(kinds: usize) -> f64 {
    LEAD_S + TAIL_S + MIN_SLOT_S * kinds as f64
}

impl Schedule {
    /// No disruption at all for `duration_s` seconds: the storm only
    /// watches, and the audit judges an undisturbed run (`bench soak`).
    pub fn quiet(duration_s: f64, timing: Timing) -> Result<Self, ScheduleError> {
        if !(duration_s.is_finite() && duration_s >= 1.0) {
            return Err(ScheduleError::QuietTooShort {
                duration: duration_s,
            });
        }
        Ok(Self {
            seed: 0,
            duration_s,
            faults_per_minute: 0.0,
            kinds: Vec::new(),
            timing,
            injections: Vec::new(),
        })
    }

    /// Draws the schedule of `duration_s` seconds with `per_minute` faults a
    /// minute (at least one of each of `kinds`).
    pub fn draw(
        seed: u64,
        duration_s: f64,
        per_minute: f64,
        kinds: &[Disruption],
        timing: Timing,
    ) -> Result<Self, ScheduleError> {
        if kinds.is_empty() {
            return Err(ScheduleError::NoFaults);
        }
        let needed = min_duration(kinds.len());
        if duration_s < needed {
            return Err(ScheduleError::TooShort {
                duration: duration_s,
                kinds: kinds.len(),
                needed,
            });
        }
        let span = duration_s - LEAD_S - TAIL_S;
        let wanted = (per_minute * duration_s / 60.0).round() as usize;
        let most = (span / MIN_SLOT_S).floor() as usize;
        let slots = wanted.clamp(kinds.len(), most.max(kinds.len()));
        let slot = span / slots as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Every kind once, the rest drawn evenly; then shuffled.
        let mut order: Vec<Disruption> = kinds.to_vec();
        while order.len() < slots {
            order.push(kinds[rng.random_range(0..kinds.len())]);
        }
        order.shuffle(&mut rng);
        let mut injections = Vec::new();
        for (i, &kind) in order.iter().enumerate() {
            let start = LEAD_S + i as f64 * slot;
            let first = place(&mut rng, kind, start, slot, &timing);
            injections.push(first);
            if i % PAIR_EVERY != PAIR_EVERY - 1 {
                continue;
            }
            // It begins while the first holds, and ends in the slot.
            let begin = first.at_s + rng.random_range(0.0..=1.0) * first.hold_s;
            let room = start + 0.8 * slot - begin;
            if let Some(other) = partner_of(&mut rng, kind, kinds, room, &timing) {
                let (lo, hi) = other.hold_range(&timing);
                let hi = hi.min(room);
                injections.push(Injection {
                    id: 0,
                    kind: other,
                    at_s: begin,
                    hold_s: if hi > lo {
                        rng.random_range(lo..=hi)
                    } else {
                        lo
                    },
                    overlaps: Some(usize::MAX),
                });
            }
        }
        injections.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        // Number them in time order; a partner names the one it overlaps.
        for (id, inj) in injections.iter_mut().enumerate() {
            inj.id = id;
        }
        for i in 0..injections.len() {
            if injections[i].overlaps.is_some() {
                let me = injections[i];
                injections[i].overlaps = injections[..i]
                    .iter()
                    .rev()
                    .find(|o| o.at_s <= me.at_s && o.end_s() >= me.at_s)
                    .map(|o| o.id);
            }
        }
        Ok(Self {
            seed,
            duration_s,
            faults_per_minute: per_minute,
            kinds: kinds.to_vec(),
            timing,
            injections,
        })
    }

    /// Pairs of injections that overlap in time (on different targets).
    pub fn overlapping_pairs(&self) -> usize {
        let v = &self.injections;
        let mut n = 0;
        for (i, a) in v.iter().enumerate() {
            for b in &v[i + 1..] {
                if b.at_s <= a.end_s() && a.at_s <= b.end_s() {
                    n += 1;
                }
            }
        }
        n
    }

    /// How many of each kind.
    #[cfg(test)]
    pub fn count(&self, kind: Disruption) -> usize {
        self.injections.iter().filter(|i| i.kind == kind).count()
    }
}

/// One line per injection: when, what, how long, what it overlaps, under
/// a line of the figures it was drawn for (what `bench chaos --dry-run`
/// prints).
impl std::fmt::Display for Schedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "bench chaos: seed {}, {} s at {} Hz, {} faults ({} overlapping pairs):",
            self.seed,
            self.duration_s,
            1.0 / self.timing.period_s,
            self.injections.len(),
            self.overlapping_pairs()
        )?;
        for i in &self.injections {
            let during = i
                .overlaps
                .map_or(String::new(), |o| format!("  (during #{o})"));
            writeln!(
                f,
                "  #{:<4} {:>8.3} s  {:<22} for {:>6.3} s{during}",
                i.id,
                i.at_s,
                i.kind.name(),
                i.hold_s,
            )?;
        }
        Ok(())
    }
}

/// A fault of `kind` starting in `[start, start + 0.2 slot)`, held within
/// 80 % of the slot.
fn place(
    rng: &mut ChaCha8Rng,
    kind: Disruption,
    start: f64,
    slot: f64,
    timing: &Timing,
) -> Injection {
    let (lo, hi) = kind.hold_range(timing);
    let at_s = start + rng.random_range(0.0..=0.2) * slot;
    let hi = hi.min(start + 0.8 * slot - at_s).max(lo.min(hi));
    let hold_s = if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    };
    Injection {
        id: 0,
        kind,
        at_s,
        hold_s,
        overlaps: None,
    }
}

/// A kind of another target than `kind`'s, drawn from `kinds`, whose
/// shortest hold fits in `room` seconds (load and a rogue peer make no
/// pair: one of them is on the loop's own processes).
fn partner_of(
    rng: &mut ChaCha8Rng,
    kind: Disruption,
    kinds: &[Disruption],
    room: f64,
    timing: &Timing,
) -> Option<Disruption> {
    let outside = |k: Disruption| k.target() == Target::Outside;
    let others: Vec<Disruption> = kinds
        .iter()
        .copied()
        .filter(|&k| k.target() != kind.target() && !(outside(k) && outside(kind)))
        .filter(|&k| k.stands_in() != kind.target() && kind.stands_in() != k.target())
        .filter(|k| k.hold_range(timing).0 <= room)
        .collect();
    (!others.is_empty()).then(|| others[rng.random_range(0..others.len())])
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: Timing = Timing {
        period_s: 1e-3,
        safe_after: 20,
        plant_timeout_s: 5.0,
    };

    fn hour() -> Schedule {
        Schedule::draw(7, 3600.0, 8.0, &Disruption::defaults(), T).unwrap()
    }

    #[test]
    fn the_same_seed_gives_the_same_schedule_and_another_seed_another() {
        let a = Schedule::draw(11, 120.0, 8.0, &Disruption::defaults(), T).unwrap();
        let b = Schedule::draw(11, 120.0, 8.0, &Disruption::defaults(), T).unwrap();
        let c = Schedule::draw(12, 120.0, 8.0, &Disruption::defaults(), T).unwrap();
        assert_eq!(a, b);
        assert_ne!(a.injections, c.injections);
    }

    #[test]
    fn an_hour_holds_twenty_of_each_kind_and_ten_overlapping_pairs() {
        let s = hour();
        for k in Disruption::defaults() {
            assert!(s.count(k) >= 20, "{k}: {}", s.count(k));
        }
        assert_eq!(s.count(Disruption::Stress), 0);
        assert!(s.overlapping_pairs() >= 10, "{}", s.overlapping_pairs());
        assert!(s.injections.iter().filter(|i| i.overlaps.is_some()).count() >= 10);
    }

    #[test]
    fn faults_on_one_process_never_overlap_and_all_fit_the_run() {
        let s = hour();
        let v = &s.injections;
        for (i, a) in v.iter().enumerate() {
            assert!(
                a.at_s >= LEAD_S && a.end_s() <= s.duration_s - TAIL_S,
                "{a:?}"
            );
            let (lo, hi) = a.kind.hold_range(&T);
            assert!(a.hold_s >= lo && a.hold_s <= hi, "{a:?}");
            for b in &v[i + 1..] {
                let overlap = b.at_s <= a.end_s() && a.at_s <= b.end_s();
                if overlap {
                    assert_ne!(a.kind.target(), b.kind.target(), "{a:?} {b:?}");
                }
            }
        }
        assert!(v.windows(2).all(|w| w[0].at_s <= w[1].at_s));
    }

    #[test]
    fn a_short_stop_is_shorter_than_the_watchdog_needs_and_a_long_one_longer() {
        let (_, short) = Disruption::ControllerStopShort.hold_range(&T);
        let (long, _) = Disruption::ControllerStopLong.hold_range(&T);
        let trip = 20.0 * 1e-3;
        assert!(short < trip && long > trip);
        let (_, plant) = Disruption::PlantStop.hold_range(&T);
        assert!(plant < T.plant_timeout_s);
    }

    #[test]
    fn a_run_too_short_for_one_of_each_is_refused_by_the_figures() {
        let kinds = Disruption::defaults();
        let needed = min_duration(kinds.len());
        let err = Schedule::draw(1, needed - 1.0, 8.0, &kinds, T).unwrap_err();
        assert_eq!(
            err,
            ScheduleError::TooShort {
                duration: needed - 1.0,
                kinds: kinds.len(),
                needed
            }
        );
        let s = Schedule::draw(1, needed, 8.0, &kinds, T).unwrap();
        for k in kinds {
            assert!(s.count(k) >= 1, "{k}");
        }
        assert_eq!(
            "disk-full".parse::<Disruption>().unwrap_err().to_string(),
            "unknown fault 'disk-full' (known: controller-kill, controller-stop-short, controller-stop-long, plant-kill, plant-stop, logger-stop, logger-kill, logger-disk-full, load, stress, rogue-controller, rogue-plant, rogue-subscriber, rogue-publisher, rogue-churn)"
        );
    }
}
