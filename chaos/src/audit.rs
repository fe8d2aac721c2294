//! The books of a chaos run: every life's records read back, and the
//! invariants checked over them. Pure over what was read: the checks take
//! the episodes and the faults as values, so a test can break one on
//! purpose and see it named.
//!
//! Rows of different plant episodes share seqs; a row is known by its seq
//! and its `t_sample_ns` (CLOCK_MONOTONIC, never the same twice).

use std::collections::{HashMap, HashSet};

use common::msg::{flags, MissCause};
use common::report::{
    ControllerReport, EndReason, LoggerEnd, LoggerReport, PlantReport, PortFailures,
};
use serde::{Deserialize, Serialize};

use crate::schedule::Disruption;
use crate::storm::{Done, Episode};
use crate::Invariant;

/// One plant cycle as its record keeps it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantRow {
    pub seq: u64,
    pub t_sample_ns: u64,
    pub flags: u32,
    pub u: f64,
    pub x: [f64; 4],
    pub sim_time: f64,
}

impl PlantRow {
    pub fn missed(&self) -> bool {
        self.flags & flags::MISS != 0
    }
    pub fn safe(&self) -> bool {
        self.flags & flags::SAFE != 0
    }
}

/// How a life ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// Stopped at the run's end: its report is there.
    Stopped,
    /// SIGKILLed by a fault.
    Killed,
}

/// One life of the plant: its stream (`plant.fjs`) and, if it ended
/// well, its report.
#[derive(Clone, Debug)]
pub struct PlantEpisode {
    pub name: String,
    pub end: End,
    pub rows: Vec<PlantRow>,
    /// Rows its ring dropped before each row (same index), and at its end.
    pub dropped_before: Vec<u64>,
    pub dropped_at_end: u64,
    /// The stream has its trailer (the writer finished).
    pub whole: bool,
    pub report: Option<PlantReport>,
    /// Why the stream could not be read.
    pub unreadable: Option<String>,
}

/// One life of the controller: the answers it sent.
#[derive(Clone, Debug)]
pub struct ControllerEpisode {
    pub name: String,
    /// (seq, t_sample_ns) → u's bits.
    pub answers: HashMap<(u64, u64), u64>,
    /// The first and last answered sample's stamp.
    pub span_ns: Option<(u64, u64)>,
    /// Its stream has its trailer and dropped nothing.
    pub complete: bool,
    pub report: Option<ControllerReport>,
    pub unreadable: Option<String>,
}

/// One logged row: what the logger says the plant did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoggedRow {
    pub seq: u64,
    pub t_sample_ns: u64,
    pub y: f64,
    pub u: f64,
    pub flags: u32,
}

/// One life of the logger: its CSV's whole rows and its report.
#[derive(Clone, Debug)]
pub struct LoggerEpisode {
    pub name: String,
    pub end: End,
    pub rows: Vec<LoggedRow>,
    /// The CSV ends in part of a row: what of it there is.
    pub torn_tail: Option<String>,
    /// Its disk was made full during its life.
    pub disk_full: bool,
    /// When it was killed or signalled to stop (CLOCK_MONOTONIC ns; the
    /// plant's cycles after it were no logger's to log).
    pub ended_ns: u64,
    pub report: Option<LoggerReport>,
    pub unreadable: Option<String>,
}

/// A broken promise, named by its invariant, where it broke and the fault
/// that was on then.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Violation {
    pub invariant: Invariant,
    pub episode: String,
    pub seq: Option<u64>,
    /// The injection on (or just over) at that time.
    pub fault: Option<Blame>,
    pub what: String,
}

/// The fault a violation is laid at: which injection, of what kind, and
/// the life its restart began, carried from the storm to the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Blame {
    pub id: usize,
    pub kind: Disruption,
    pub restarted_in: Option<Episode>,
}

impl Blame {
    /// The fault a done injection is.
    pub fn of(d: &Done) -> Self {
        Self {
            id: d.id,
            kind: d.kind,
            restarted_in: d.restarted_in,
        }
    }
}

/// When an injection was on, on CLOCK_MONOTONIC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaultSpan {
    pub fault: Blame,
    pub began_ns: u64,
    pub ended_ns: u64,
}

impl FaultSpan {
    /// When a fault that was acted out was on.
    pub fn of(d: &Done) -> Self {
        Self {
            fault: Blame::of(d),
            began_ns: d.began_ns,
            ended_ns: d.ended_ns,
        }
    }
}

/// Recovery takes up to this long after a fault's end: a miss then is
/// still that fault's.
const AFTERMATH_NS: u64 = 3_000_000_000;

/// The fault on at `t_ns`, or whose aftermath it is in (the latest begun).
pub fn blame(faults: &[FaultSpan], t_ns: u64) -> Option<Blame> {
    faults
        .iter()
        .filter(|f| f.began_ns != 0 && f.began_ns <= t_ns)
        .filter(|f| f.ended_ns == 0 || t_ns <= f.ended_ns + AFTERMATH_NS)
        .max_by_key(|f| f.began_ns)
        .map(|f| f.fault)
}

/// Where each seq of the run went: the sums the report shows.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Accounts {
    /// Plant cycles in the records, over all episodes.
    pub plant_rows: u64,
    /// Rows the plant's ring dropped (counted by the plant).
    pub plant_ring_dropped: u64,
    /// Cycles run after a killed plant's last written row (seen by the
    /// logger or the controller, so they happened), named per episode.
    pub plant_lost_to_kill: u64,
    pub plant_cut_after: Vec<(String, Option<u64>, u64)>,
    /// Plant rows in a logger's CSV.
    pub logged: u64,
    /// Plant rows a living logger did not log and counted as missed.
    pub logger_counted_missed: u64,
    /// Plant rows inside a killed logger's span that it did not log (it
    /// died before it could count them).
    pub logger_lost_to_kill: u64,
    /// A killed plant's last rows that a living logger, behind the loop,
    /// never received (it went on with the new plant's rows).
    pub logger_lost_across_restart: u64,
    /// Plant rows after a logger's first write error (counted by it as
    /// not written).
    pub logger_not_written: u64,
    /// Plant rows while no logger was subscribed (between its lives, and
    /// after the last was signalled to stop).
    pub no_logger: u64,
    /// Answered plant rows whose torque was matched to our controller's
    /// answer, and those whose answer fell in a cut or dropped stretch.
    pub torques_matched: u64,
    pub torques_unverified: u64,
    /// Everything else: must be 0.
    pub unaccounted: u64,
}

/// Everything the checks need.
pub struct Books<'a> {
    pub plants: &'a [PlantEpisode],
    pub controllers: &'a [ControllerEpisode],
    pub loggers: &'a [LoggerEpisode],
    pub faults: &'a [FaultSpan],
    pub safe_after: u32,
    pub resume_after: u32,
    pub x0: [f64; 4],
    /// The offline simulation's first torque (the first answer of any new
    /// plant episode, from the configured initial estimate).
    pub first_u: f64,
}

/// The checks' findings.
#[derive(Default)]
pub struct Findings {
    pub violations: Vec<Violation>,
    pub accounts: Accounts,
}

impl Findings {
    fn broke(
        &mut self,
        invariant: Invariant,
        episode: &str,
        seq: Option<u64>,
        fault: Option<Blame>,
        what: String,
    ) {
        self.violations.push(Violation {
            invariant,
            episode: episode.into(),
            seq,
            fault,
            what,
        });
    }
}

/// Most violations kept per invariant and episode: one broken rule
/// repeats on every row after it.
const KEEP_PER_KIND: usize = 20;

impl Books<'_> {
    pub fn check(&self) -> Findings {
        let mut f = Findings::default();
        self.ends(&mut f);
        self.cycles_allocate_nothing(&mut f);
        self.plant_records(&mut f);
        self.watchdog(&mut f);
        self.first_cycles(&mut f);
        self.torques(&mut f);
        self.loggers(&mut f);
        self.sensor_samples(&mut f);
        self.port_failures(&mut f);
        thin(&mut f.violations);
        f
    }

    /// The cycle is sacred under chaos too: no life that finished counted a
    /// system allocation in its cycle (a killed one left no count).
    fn cycles_allocate_nothing(&self, f: &mut Findings) {
        let counts = self
            .plants
            .iter()
            .filter_map(|p| {
                p.report
                    .as_ref()
                    .map(|r| (&p.name, r.allocations_in_cycle, r.cycles))
            })
            .chain(self.controllers.iter().filter_map(|c| {
                c.report
                    .as_ref()
                    .map(|r| (&c.name, r.allocations_in_cycle, r.answered))
            }));
        for (name, n, cycles) in counts {
            if n > 0 {
                f.broke(
                    Invariant::NoAllocationInTheCycle,
                    name,
                    None,
                    None,
                    format!("{n} system allocations in {cycles} cycles"),
                );
            }
        }
    }

    /// No process of the loop gave up on its own while the storm ran:
    /// each report that is there says it was stopped by the signal at the
    /// end (a life killed by a fault has none). The last controller's and
    /// logger's END is the plant's orderly stop, when the last plant was
    /// stopped by the signal: the launcher signals all three at once, and
    /// the plant's END may come first (a quiet 30-second soak saw it).
    fn ends(&self, f: &mut Findings) {
        let stopped_plant = self
            .plants
            .last()
            .and_then(|p| p.report.as_ref())
            .is_some_and(|r| r.stopped_by_signal);
        let ended_by_the_stop = |i: usize, n: usize| stopped_plant && i + 1 == n;
        let n = self.loggers.len();
        for (i, l) in self.loggers.iter().enumerate() {
            let Some(r) = &l.report else { continue };
            let fine = r.end_reason == LoggerEnd::Signal
                || (r.end_reason == LoggerEnd::End && ended_by_the_stop(i, n));
            if !fine {
                f.broke(
                    Invariant::NoProcessGivesUp,
                    &l.name,
                    None,
                    None,
                    format!("logger-proc ended by itself: {:?}", r.end_reason),
                );
            }
        }
        let n = self.controllers.len();
        for (i, c) in self.controllers.iter().enumerate() {
            let Some(r) = &c.report else { continue };
            let fine = r.end_reason == EndReason::Signal
                || (r.end_reason == EndReason::End && ended_by_the_stop(i, n));
            if !fine {
                f.broke(
                    Invariant::NoProcessGivesUp,
                    &c.name,
                    None,
                    None,
                    format!("controller-proc ended by itself: {:?}", r.end_reason),
                );
            }
        }
        for p in self.plants {
            if let Some(r) = p.report.as_ref().filter(|r| !r.stopped_by_signal) {
                f.broke(
                    Invariant::NoProcessGivesUp,
                    &p.name,
                    None,
                    None,
                    format!("plant-proc ended by itself after {} cycles", r.cycles),
                );
            }
        }
    }

    /// Every cycle of every plant episode is in its record from seq 0,
    /// whole, with the ring's drops counted; a finished episode's record
    /// holds as many cycles as its report (and, none dropped, as many MISS
    /// rows as it counted misses); a killed one's tail is named.
    fn plant_records(&self, f: &mut Findings) {
        for p in self.plants {
            if let Some(e) = &p.unreadable {
                f.broke(
                    Invariant::EveryPlantCycleAccounted,
                    &p.name,
                    None,
                    None,
                    format!("its record is unreadable: {e}"),
                );
                continue;
            }
            let mut expect = 0;
            for (r, dropped) in p.rows.iter().zip(&p.dropped_before) {
                expect += dropped;
                if r.seq != expect {
                    f.broke(
                        Invariant::EveryPlantCycleAccounted,
                        &p.name,
                        Some(r.seq),
                        blame(self.faults, r.t_sample_ns),
                        format!("seq {} where seq {expect} was due ({dropped} dropped rows counted before it)", r.seq),
                    );
                    expect = r.seq;
                }
                expect += 1;
            }
            let dropped: u64 = p.dropped_before.iter().sum::<u64>() + p.dropped_at_end;
            f.accounts.plant_rows += p.rows.len() as u64;
            f.accounts.plant_ring_dropped += dropped;
            match (p.end, &p.report) {
                (End::Stopped, Some(rep)) => Self::finished_record(p, rep, dropped, f),
                (End::Stopped, None) => f.broke(
                    Invariant::EveryPlantCycleAccounted,
                    &p.name,
                    None,
                    None,
                    "it was stopped at the end but wrote no report".into(),
                ),
                (End::Killed, _) if p.whole => f.broke(
                    Invariant::EveryPlantCycleAccounted,
                    &p.name,
                    None,
                    None,
                    "its record has a trailer though its writer was killed: a cut file read as whole".into(),
                ),
                (End::Killed, _) => {
                    let last = p.rows.last().map(|r| (r.seq, r.t_sample_ns));
                    let lost = self.seen_after_cut(p);
                    f.accounts.plant_lost_to_kill += lost;
                    f.accounts
                        .plant_cut_after
                        .push((p.name.clone(), last.map(|l| l.0), lost));
                }
            }
        }
    }

    /// A finished episode's record against its report: as many cycles,
    /// whole, and (none dropped) as many MISS rows as counted misses.
    fn finished_record(p: &PlantEpisode, rep: &PlantReport, dropped: u64, f: &mut Findings) {
        if !p.whole || rep.cycles != p.rows.len() as u64 + dropped {
            f.broke(
                Invariant::EveryPlantCycleAccounted,
                &p.name,
                None,
                None,
                format!(
                    "its report says {} cycles, its record holds {} rows and {dropped} counted drops{}",
                    rep.cycles,
                    p.rows.len(),
                    if p.whole { "" } else { ", without its trailer" }
                ),
            );
        }
        let flagged = p.rows.iter().filter(|r| r.missed()).count() as u64;
        let counted = rep.deadline_misses + rep.warmup_misses;
        if dropped == 0 && flagged != counted {
            f.broke(
                Invariant::EveryPlantCycleAccounted,
                &p.name,
                None,
                None,
                format!("its report counts {counted} misses, its record flags {flagged}"),
            );
        }
    }

    /// Cycles of killed episode `p` after its last written row that the
    /// logger logged or the controller answered: they ran, and the record
    /// lost them with the kill.
    fn seen_after_cut(&self, p: &PlantEpisode) -> u64 {
        let Some(last) = p.rows.last() else { return 0 };
        // The next episode's first stamp bounds this one.
        let next = self
            .plants
            .iter()
            .filter_map(|q| q.rows.first().map(|r| r.t_sample_ns))
            .filter(|&t| t > last.t_sample_ns)
            .min()
            .unwrap_or(u64::MAX);
        let mut seen = HashSet::new();
        for l in self.loggers {
            for r in &l.rows {
                if r.t_sample_ns > last.t_sample_ns && r.t_sample_ns < next && r.seq > last.seq {
                    seen.insert(r.seq);
                }
            }
        }
        for c in self.controllers {
            for &(seq, t) in c.answers.keys() {
                if t > last.t_sample_ns && t < next && seq > last.seq {
                    seen.insert(seq);
                }
            }
        }
        seen.into_iter().max().map_or(0, |m| m - last.seq)
    }

    /// After a controller is lost the plant is safe by the `safe_after`-th
    /// miss in a row; once it is back, the safe state ends at exactly the
    /// `resume_after`-th valid answer in a row. Not checked across rows the
    /// ring dropped (the run of misses is unknown there).
    fn watchdog(&self, f: &mut Findings) {
        for p in self.plants {
            let (mut misses, mut answers, mut safe) = (0u32, 0u32, false);
            for (r, &dropped) in p.rows.iter().zip(&p.dropped_before) {
                if dropped > 0 {
                    // Unknown across the gap: take the record's word.
                    (misses, answers, safe) = (0, 0, r.safe());
                    continue;
                }
                if r.missed() {
                    misses += 1;
                    answers = 0;
                    if !safe && self.safe_after > 0 && misses >= self.safe_after {
                        safe = true;
                    }
                } else {
                    misses = 0;
                    if safe {
                        answers += 1;
                        if answers >= self.resume_after {
                            safe = false;
                        }
                    }
                }
                if r.safe() != safe {
                    let what = if safe {
                        format!(
                            "not safe after {misses} misses in a row (safe after {})",
                            self.safe_after
                        )
                    } else if r.missed() {
                        format!(
                            "safe after only {misses} misses in a row (safe after {})",
                            self.safe_after
                        )
                    } else {
                        format!(
                            "still safe after {answers} valid answers in a row (resume after {})",
                            self.resume_after
                        )
                    };
                    f.broke(
                        Invariant::SafeStateOnTime,
                        &p.name,
                        Some(r.seq),
                        blame(self.faults, r.t_sample_ns),
                        what,
                    );
                    safe = r.safe();
                }
            }
        }
    }

    /// A plant episode starts at the configured state, and its first answer
    /// (if seq 0 was answered) is the offline simulation's: the controller
    /// began again from the configured initial estimate.
    fn first_cycles(&self, f: &mut Findings) {
        for p in self.plants {
            let Some(first) = p.rows.first() else {
                continue;
            };
            if first.seq != 0 {
                continue;
            }
            if first.x != self.x0 {
                f.broke(
                    Invariant::NewPlantStartsFresh,
                    &p.name,
                    Some(0),
                    blame(self.faults, first.t_sample_ns),
                    format!("state {:?}, configured {:?}", first.x, self.x0),
                );
            }
            let answer = self
                .controllers
                .iter()
                .find_map(|c| c.answers.get(&(0, first.t_sample_ns)));
            if let Some(&bits) = answer {
                if bits != self.first_u.to_bits() {
                    f.broke(
                        Invariant::NewPlantStartsFresh,
                        &p.name,
                        Some(0),
                        blame(self.faults, first.t_sample_ns),
                        format!(
                            "first torque {}, the offline run's {} (the controller kept an old estimate)",
                            f64::from_bits(bits),
                            self.first_u
                        ),
                    );
                }
            }
        }
    }

    /// Every torque the plant applied is one our controller sent for that
    /// cycle; an answer missing from a controller's whole, undropped record
    /// that covers the cycle came from someone else.
    fn torques(&self, f: &mut Findings) {
        for p in self.plants {
            for r in p.rows.iter().filter(|r| !r.missed() && !r.safe()) {
                let key = (r.seq, r.t_sample_ns);
                match self.controllers.iter().find_map(|c| c.answers.get(&key)) {
                    Some(&bits) if bits == r.u.to_bits() => f.accounts.torques_matched += 1,
                    Some(&bits) => f.broke(
                        Invariant::NoTorqueFromARefusedPeer,
                        &p.name,
                        Some(r.seq),
                        blame(self.faults, r.t_sample_ns),
                        format!(
                            "applied {}, our controller sent {}",
                            r.u,
                            f64::from_bits(bits)
                        ),
                    ),
                    None => {
                        let covered = self.controllers.iter().any(|c| {
                            c.complete
                                && c.span_ns
                                    .is_some_and(|(a, b)| a <= r.t_sample_ns && r.t_sample_ns <= b)
                        });
                        if covered {
                            f.broke(
                                Invariant::NoTorqueFromARefusedPeer,
                                &p.name,
                                Some(r.seq),
                                blame(self.faults, r.t_sample_ns),
                                format!("applied {}, which no controller of ours sent", r.u),
                            );
                        } else {
                            f.accounts.torques_unverified += 1;
                        }
                    }
                }
            }
        }
    }

    /// Every row a logger wrote is the plant's (not misread), whole but
    /// for a cut tail; every plant row a logger did not log is one it
    /// counted, or one of a stretch it could not count (killed, out of
    /// disk) or when none ran.
    fn loggers(&self, f: &mut Findings) {
        let mut plant_rows: HashMap<(u64, u64), &PlantRow> = HashMap::new();
        for p in self.plants {
            for r in &p.rows {
                plant_rows.insert((r.seq, r.t_sample_ns), r);
            }
        }
        let mut logged: HashSet<(u64, u64)> = HashSet::new();
        for l in self.loggers {
            if let Some(e) = &l.unreadable {
                if l.end == End::Stopped {
                    f.broke(
                        Invariant::EveryLoggedRowThePlants,
                        &l.name,
                        None,
                        None,
                        format!("its CSV is unreadable: {e}"),
                    );
                }
                continue;
            }
            if let (Some(tail), false) = (&l.torn_tail, l.end == End::Killed || l.disk_full) {
                f.broke(
                    Invariant::EveryLoggedRowThePlants,
                    &l.name,
                    None,
                    None,
                    format!("its CSV ends in a torn row '{tail}' though nothing cut it"),
                );
            }
            for r in &l.rows {
                let key = (r.seq, r.t_sample_ns);
                match plant_rows.get(&key) {
                    Some(p) if p.x[2].to_bits() == r.y.to_bits() && p.u.to_bits() == r.u.to_bits() && p.flags == r.flags => {}
                    Some(p) => f.broke(
                        Invariant::EveryLoggedRowThePlants,
                        &l.name,
                        Some(r.seq),
                        blame(self.faults, r.t_sample_ns),
                        format!("logged y {} u {} flags {:#x}, the plant's record y {} u {} flags {:#x}", r.y, r.u, r.flags, p.x[2], p.u, p.flags),
                    ),
                    // A row the plant's record lost with its kill.
                    None if self.after_a_cut(r) => {}
                    None => f.broke(
                        Invariant::EveryLoggedRowThePlants,
                        &l.name,
                        Some(r.seq),
                        blame(self.faults, r.t_sample_ns),
                        "logged a cycle no plant episode ran".into(),
                    ),
                }
                logged.insert(key);
            }
            f.accounts.logged += l.rows.len() as u64;
        }
        self.unlogged(&logged, f);
    }

    /// Each plant row nobody logged: whose was it to count?
    fn unlogged(&self, logged: &HashSet<(u64, u64)>, f: &mut Findings) {
        // Each plant row nobody logged: whose was it to count?
        let mut owed: HashMap<usize, u64> = HashMap::new();
        let last_of = self.last_logged_of_each_episode();
        for (pi, p) in self.plants.iter().enumerate() {
            for r in &p.rows {
                if logged.contains(&(r.seq, r.t_sample_ns)) {
                    continue;
                }
                // A life's span: from its first logged row (it subscribed)
                // to its kill or the run's stop.
                let life = self.loggers.iter().enumerate().find(|(_, l)| {
                    l.rows
                        .first()
                        .is_some_and(|a| a.t_sample_ns <= r.t_sample_ns)
                        && r.t_sample_ns < l.ended_ns
                });
                let after_last = |l: &LoggerEpisode| {
                    l.rows.last().is_some_and(|b| b.t_sample_ns < r.t_sample_ns)
                };
                match life {
                    // Its disk was full: nothing after its last row was written.
                    Some((_, l)) if l.disk_full && after_last(l) => {
                        f.accounts.logger_not_written += 1;
                    }
                    // Killed, it could not count what it missed.
                    Some((_, l)) if l.end == End::Killed => f.accounts.logger_lost_to_kill += 1,
                    // A killed plant's last cycles that a logger behind the
                    // loop never received: its next sample was the new
                    // plant's seq 0 ..., and a gap across two plants has
                    // no length it could count.
                    Some((i, _))
                        if p.end == End::Killed
                            && last_of.get(&(i, pi)).is_some_and(|&t| t < r.t_sample_ns) =>
                    {
                        f.accounts.logger_lost_across_restart += 1;
                    }
                    Some((i, _)) => *owed.entry(i).or_default() += 1,
                    None => f.accounts.no_logger += 1,
                }
            }
        }
        for (i, n) in owed {
            let l = &self.loggers[i];
            let counted = l.report.as_ref().map_or(0, |r| r.plant_state.missed);
            f.accounts.logger_counted_missed += n.min(counted);
            if n > counted {
                f.accounts.unaccounted += n - counted;
                f.broke(
                    Invariant::EveryLoggedRowThePlants,
                    &l.name,
                    None,
                    None,
                    format!("{n} plant cycles inside its span are not in its CSV, it counted {counted} missed"),
                );
            }
        }
    }

    /// (logger, plant episode) → the stamp of the last row of that episode
    /// the logger logged.
    fn last_logged_of_each_episode(&self) -> HashMap<(usize, usize), u64> {
        let mut episode_of = HashMap::new();
        for (pi, p) in self.plants.iter().enumerate() {
            for r in &p.rows {
                episode_of.insert((r.seq, r.t_sample_ns), pi);
            }
        }
        let mut last = HashMap::new();
        for (li, l) in self.loggers.iter().enumerate() {
            for r in &l.rows {
                if let Some(&pi) = episode_of.get(&(r.seq, r.t_sample_ns)) {
                    let t: &mut u64 = last.entry((li, pi)).or_default();
                    *t = (*t).max(r.t_sample_ns);
                }
            }
        }
        last
    }

    /// A row after a killed plant episode's last written one.
    fn after_a_cut(&self, r: &LoggedRow) -> bool {
        self.plants.iter().any(|p| {
            p.end == End::Killed
                && p.rows
                    .last()
                    .is_some_and(|l| r.seq > l.seq && r.t_sample_ns > l.t_sample_ns)
        })
    }

    /// No publisher failed or blocked: each finished life's port counts are 0.
    /// Sensor samples, each count on its own (common/report's accounting):
    /// every sample a finished controller life received was answered,
    /// refused or an END; every seq a finished logger life missed where
    /// its buffer had room is one the plants said they did not send.
    fn sensor_samples(&self, f: &mut Findings) {
        for c in self.controllers {
            let Some(n) = c.report.as_ref().map(ControllerReport::unaccounted_samples) else {
                continue;
            };
            if n != 0 {
                let what =
                    format!("{n} sensor samples received neither answered, refused nor an END");
                f.broke(
                    Invariant::EverySensorSampleAccounted,
                    &c.name,
                    None,
                    None,
                    what,
                );
            }
        }
        let unsent: u64 = self
            .plants
            .iter()
            .filter_map(|p| p.report.as_ref())
            .map(|r| r.cycles - r.sensor_published)
            .sum();
        for l in self.loggers {
            let Some(n) = l.report.as_ref().map(|r| r.sensor.never_published()) else {
                continue;
            };
            if n > unsent {
                let what = format!(
                    "{n} sensor seqs missed where its buffer had room: never published, yet the plants left only {unsent} unsent"
                );
                f.broke(
                    Invariant::EverySensorSampleAccounted,
                    &l.name,
                    None,
                    None,
                    what,
                );
            }
        }
    }

    fn port_failures(&self, f: &mut Findings) {
        let none = PortFailures::default();
        let reports = self
            .plants
            .iter()
            .filter_map(|p| p.report.as_ref().map(|r| (&p.name, r.port_failures)))
            .chain(
                self.controllers
                    .iter()
                    .filter_map(|c| c.report.as_ref().map(|r| (&c.name, r.port_failures))),
            );
        for (name, pf) in reports {
            if pf != none {
                f.broke(
                    Invariant::NoPublisherFailed,
                    name,
                    None,
                    None,
                    format!("{pf:?}"),
                );
            }
        }
    }
}

/// Keeps the first [`KEEP_PER_KIND`] of each invariant and episode, and a
/// last one saying how many more there were.
fn thin(v: &mut Vec<Violation>) {
    let mut seen: HashMap<(Invariant, String), usize> = HashMap::new();
    let mut kept = Vec::new();
    for x in v.drain(..) {
        let n = seen.entry((x.invariant, x.episode.clone())).or_default();
        *n += 1;
        if *n <= KEEP_PER_KIND {
            kept.push(x);
        }
    }
    for ((invariant, episode), n) in seen {
        if n > KEEP_PER_KIND {
            kept.push(Violation {
                invariant,
                episode,
                seq: None,
                fault: None,
                what: format!("… and {} more like these", n - KEEP_PER_KIND),
            });
        }
    }
    *v = kept;
}

/// Misses of one phase of load, by cause.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseMisses {
    pub cycles: u64,
    pub misses: u64,
    pub by_cause: std::collections::BTreeMap<String, u64>,
}

/// Misses by cause in each phase: `quiet`, `load` (the built-in load on)
/// and `stress` (stress-ng on); `spans` of load and stress on CLOCK_MONOTONIC.
pub fn misses_by_phase(
    plants: &[PlantEpisode],
    load: &[(u64, u64)],
    stress: &[(u64, u64)],
) -> std::collections::BTreeMap<String, PhaseMisses> {
    let within = |spans: &[(u64, u64)], t: u64| spans.iter().any(|&(a, b)| a <= t && t <= b);
    let mut phases = std::collections::BTreeMap::new();
    for r in plants.iter().flat_map(|p| &p.rows) {
        let phase = if within(stress, r.t_sample_ns) {
            "stress"
        } else if within(load, r.t_sample_ns) {
            "load"
        } else {
            "quiet"
        };
        let m: &mut PhaseMisses = phases.entry(phase.to_string()).or_default();
        m.cycles += 1;
        if r.missed() {
            m.misses += 1;
            let cause = MissCause::of_flags(r.flags).map_or("none", MissCause::name);
            *m.by_cause.entry(cause.to_string()).or_default() += 1;
        }
    }
    phases
}

#[cfg(test)]
mod tests {
    use super::*;

    const N: u32 = 3;
    const M: u32 = 2;

    /// A plant episode of `pattern`: `.` answered, `x` missed, each row's
    /// safe flag as the watchdog rule gives it; u = seq, stamps 1000 + seq.
    fn episode(pattern: &str) -> PlantEpisode {
        let (mut misses, mut answers, mut safe) = (0, 0, false);
        let rows: Vec<PlantRow> = pattern
            .chars()
            .enumerate()
            .map(|(i, c)| {
                let missed = c == 'x';
                if missed {
                    (misses, answers) = (misses + 1, 0);
                    safe |= misses >= N;
                } else {
                    misses = 0;
                    if safe {
                        answers += 1;
                        safe = answers < M;
                    }
                }
                let flags =
                    if missed { flags::MISS } else { 0 } | if safe { flags::SAFE } else { 0 };
                PlantRow {
                    seq: i as u64,
                    t_sample_ns: 1000 + i as u64,
                    flags,
                    u: i as f64,
                    x: if i == 0 { [0.0; 4] } else { [1.0; 4] },
                    sim_time: i as f64 * 1e-3,
                }
            })
            .collect();
        PlantEpisode {
            name: "plant-1".into(),
            end: End::Killed,
            dropped_before: vec![0; rows.len()],
            rows,
            dropped_at_end: 0,
            whole: false,
            report: None,
            unreadable: None,
        }
    }

    /// Our controller's answers to every answered row (u = seq), whole.
    fn controller_of(p: &PlantEpisode) -> ControllerEpisode {
        let answers = p
            .rows
            .iter()
            .filter(|r| !r.missed())
            .map(|r| ((r.seq, r.t_sample_ns), r.u.to_bits()))
            .collect();
        ControllerEpisode {
            name: "controller-1".into(),
            answers,
            span_ns: Some((p.rows[0].t_sample_ns, p.rows.last().unwrap().t_sample_ns)),
            complete: true,
            report: None,
            unreadable: None,
        }
    }

    fn logger_of(p: &PlantEpisode) -> LoggerEpisode {
        LoggerEpisode {
            name: "logger-1".into(),
            end: End::Killed,
            rows: p
                .rows
                .iter()
                .map(|r| LoggedRow {
                    seq: r.seq,
                    t_sample_ns: r.t_sample_ns,
                    y: r.x[2],
                    u: r.u,
                    flags: r.flags,
                })
                .collect(),
            torn_tail: None,
            disk_full: false,
            ended_ns: u64::MAX,
            report: None,
            unreadable: None,
        }
    }

    fn logger_report(missed: u64, end_reason: LoggerEnd) -> LoggerReport {
        let count = common::report::StreamCount::default();
        let mut plant_state = count;
        plant_state.missed = missed;
        LoggerReport {
            schema_version: 2,
            prefix: "p".into(),
            csv: "logger.csv".into(),
            sensor: count,
            torque: count,
            plant_state,
            telemetry: count,
            rows_written: 20,
            rows_without_telemetry: 0,
            telemetry_unmatched: 0,
            end_reason,
            write_error: None,
        }
    }

    #[test]
    fn a_received_sample_left_unanswered_and_a_logger_gap_with_room_are_named() {
        let p = episode(".....");
        let mut c = controller_of(&p);
        // Five answered, the END, and one received that went nowhere.
        c.report = Some(ControllerReport {
            received: 7,
            end_samples: 1,
            answered: 5,
            ..Default::default()
        });
        let mut l = logger_of(&p);
        let mut r = logger_report(0, LoggerEnd::End);
        for seq in [0, 1, 3, 4] {
            r.sensor.saw(seq);
            r.sensor.drained(1, 64);
        }
        l.report = Some(r);
        let f = check(&p, &c, &l);
        assert_broke(
            &f,
            Invariant::EverySensorSampleAccounted,
            "1 sensor samples received neither answered",
        );
        assert_broke(
            &f,
            Invariant::EverySensorSampleAccounted,
            "1 sensor seqs missed where its buffer had room",
        );
        // Balanced, and the gap in a full drain: no such violation.
        c.report.as_mut().unwrap().received = 6;
        let r = l.report.as_mut().unwrap();
        r.sensor = common::report::StreamCount::default();
        r.sensor.saw(0);
        r.sensor.saw(2);
        r.sensor.drained(64, 64);
        let f = check(&p, &c, &l);
        assert!(
            !f.violations
                .iter()
                .any(|v| v.invariant == Invariant::EverySensorSampleAccounted),
            "{:?}",
            f.violations
        );
    }

    #[test]
    fn a_killed_plants_tail_a_logger_never_got_is_named_and_a_logger_that_gave_up_is_a_violation() {
        let p1 = episode(STORM);
        let mut p2 = episode("....");
        p2.name = "plant-2".into();
        for r in &mut p2.rows {
            r.t_sample_ns += 100;
        }
        let mut l = logger_of(&p1);
        l.rows.truncate(p1.rows.len() - 3);
        l.rows.extend(logger_of(&p2).rows);
        l.end = End::Stopped;
        l.report = Some(logger_report(0, LoggerEnd::Signal));
        let (c1, mut c2) = (controller_of(&p1), controller_of(&p2));
        c2.name = "controller-2".into();
        let books = |l: &LoggerEpisode| {
            Books {
                plants: &[p1.clone(), p2.clone()],
                controllers: &[c1.clone(), c2.clone()],
                loggers: std::slice::from_ref(l),
                faults: &[],
                safe_after: N,
                resume_after: M,
                x0: [0.0; 4],
                first_u: 0.0,
            }
            .check()
        };
        let f = books(&l);
        assert_eq!(f.violations, vec![]);
        assert_eq!(
            (
                f.accounts.logger_lost_across_restart,
                f.accounts.unaccounted
            ),
            (3, 0)
        );
        l.report = Some(logger_report(0, LoggerEnd::LoopGone));
        let f = books(&l);
        assert_broke(&f, Invariant::NoProcessGivesUp, "LoopGone");
    }

    #[test]
    fn a_killed_plants_record_is_read_as_cut_and_a_whole_one_is_a_misread() {
        let p = episode(STORM);
        let (c, l) = (controller_of(&p), logger_of(&p));
        let f = check(&p, &c, &l);
        assert_eq!(f.violations, vec![]);
        let last = p.rows.last().unwrap().seq;
        assert_eq!(
            f.accounts.plant_cut_after,
            vec![("plant-1".to_string(), Some(last), 0)],
            "the cut is named at its last whole row"
        );
        let mut whole = p.clone();
        whole.whole = true;
        let f = check(&whole, &c, &l);
        assert_broke(
            &f,
            Invariant::EveryPlantCycleAccounted,
            "trailer though its writer was killed",
        );
    }

    #[test]
    fn a_finished_plant_whose_report_counts_other_misses_than_its_record_is_named() {
        let mut p = episode(STORM);
        let flagged = p.rows.iter().filter(|r| r.missed()).count() as u64;
        (p.end, p.whole) = (End::Stopped, true);
        let report = |deadline_misses, warmup_misses| PlantReport {
            cycles: p.rows.len() as u64,
            deadline_misses,
            warmup_misses,
            stopped_by_signal: true,
            ..Default::default()
        };
        p.report = Some(report(flagged - 2, 2));
        let (c, l) = (controller_of(&p), logger_of(&p));
        assert_eq!(check(&p, &c, &l).violations, vec![]);
        p.report = Some(report(flagged - 2, 1));
        assert_broke(
            &check(&p, &c, &l),
            Invariant::EveryPlantCycleAccounted,
            &format!("counts {} misses, its record flags {flagged}", flagged - 1),
        );
    }

    #[test]
    fn the_last_controllers_end_is_the_stopped_plants_and_any_other_end_gives_up() {
        let mut p = episode(STORM);
        (p.end, p.whole) = (End::Stopped, true);
        let flagged = p.rows.iter().filter(|r| r.missed()).count() as u64;
        p.report = Some(PlantReport {
            cycles: p.rows.len() as u64,
            deadline_misses: flagged,
            stopped_by_signal: true,
            ..Default::default()
        });
        let mut c = controller_of(&p);
        let ended = |end_reason| ControllerReport {
            end_reason,
            answered: c.answers.len() as u64,
            received: c.answers.len() as u64,
            ..Default::default()
        };
        c.report = Some(ended(EndReason::End));
        let l = logger_of(&p);
        let gave_up = |f: &Findings| {
            f.violations
                .iter()
                .filter(|v| v.invariant == Invariant::NoProcessGivesUp)
                .count()
        };
        assert_eq!(gave_up(&check(&p, &c, &l)), 0, "END after the stop");
        c.report = Some(ended(EndReason::PlantGone));
        assert_broke(&check(&p, &c, &l), Invariant::NoProcessGivesUp, "PlantGone");
        // A plant that ended by itself: its END is no stop's.
        c.report = Some(ended(EndReason::End));
        p.report.as_mut().unwrap().stopped_by_signal = false;
        assert_broke(
            &check(&p, &c, &l),
            Invariant::NoProcessGivesUp,
            "controller-proc ended by itself: End",
        );
    }

    /// `f` holds a violation of `invariant` whose text holds `needle`.
    fn assert_broke(f: &Findings, invariant: Invariant, needle: &str) {
        assert!(
            f.violations
                .iter()
                .any(|v| v.invariant == invariant && v.what.contains(needle)),
            "no '{invariant}' naming '{needle}' in {:?}",
            f.violations
        );
    }

    /// The one fault of [`check`]'s runs: the fifth, a controller kill
    /// whose restart began the second controller life.
    const FAULT: Blame = Blame {
        id: 4,
        kind: Disruption::ControllerKill,
        restarted_in: Some(Episode {
            role: flexjoint_launch::Role::Controller,
            n: 2,
        }),
    };

    fn check(p: &PlantEpisode, c: &ControllerEpisode, l: &LoggerEpisode) -> Findings {
        let faults = [FaultSpan {
            fault: FAULT,
            began_ns: 1000,
            ended_ns: 1005,
        }];
        Books {
            plants: std::slice::from_ref(p),
            controllers: std::slice::from_ref(c),
            loggers: std::slice::from_ref(l),
            faults: &faults,
            safe_after: N,
            resume_after: M,
            x0: [0.0; 4],
            first_u: 0.0,
        }
        .check()
    }

    const STORM: &str = "..xx.xxxx..x..xxx.x...";

    #[test]
    fn a_run_that_keeps_every_promise_has_no_violation_and_every_cycle_accounted() {
        let p = episode(STORM);
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        assert_eq!(f.violations, vec![]);
        assert_eq!(f.accounts.plant_rows, STORM.len() as u64);
        assert_eq!(f.accounts.logged, STORM.len() as u64);
        // Answered and not safe: seqs 0, 1, 4, 10, 12, 13, 20, 21.
        assert_eq!(f.accounts.torques_matched, 8);
        assert_eq!(f.accounts.unaccounted, 0);
    }

    #[test]
    fn a_safe_state_one_cycle_late_or_left_one_answer_early_is_named_with_its_seq_and_fault() {
        let mut p = episode(STORM);
        // Seq 7 is the third miss in a row of 5..=8: safe from there.
        assert!(p.rows[7].safe() && !p.rows[6].safe());
        p.rows[7].flags &= !flags::SAFE;
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        let v: Vec<_> = f
            .violations
            .iter()
            .filter(|v| v.invariant == Invariant::SafeStateOnTime)
            .collect();
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!((v[0].seq, v[0].fault), (Some(7), Some(FAULT)));
        assert!(
            v[0].what.contains("not safe after 3 misses in a row"),
            "{}",
            v[0].what
        );

        let mut p = episode(STORM);
        // Seq 9 is the first answer after the run: still safe (M = 2).
        assert!(p.rows[9].safe() && !p.rows[10].safe());
        p.rows[9].flags &= !flags::SAFE;
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        let v: Vec<_> = f
            .violations
            .iter()
            .filter(|v| v.invariant == Invariant::SafeStateOnTime)
            .collect();
        assert_eq!(v.len(), 1, "{v:?}");
        assert_eq!(v[0].seq, Some(9));
    }

    #[test]
    fn a_torque_no_controller_of_ours_sent_is_named() {
        let p = episode(STORM);
        let mut c = controller_of(&p);
        c.answers.insert((10, 1010), 99.5f64.to_bits());
        c.answers.remove(&(12, 1012));
        let f = check(&p, &c, &logger_of(&p));
        let v: Vec<_> = f
            .violations
            .iter()
            .filter(|v| v.invariant == Invariant::NoTorqueFromARefusedPeer)
            .collect();
        assert_eq!(v.len(), 2, "{v:?}");
        assert_eq!(v[0].seq, Some(10));
        assert!(
            v[0].what.contains("our controller sent 99.5"),
            "{}",
            v[0].what
        );
        assert_eq!(v[1].seq, Some(12));
        // A stretch the controller's record lacks is counted, not judged.
        c.complete = false;
        let f = check(&p, &c, &logger_of(&p));
        assert_eq!(f.accounts.torques_unverified, 1);
    }

    #[test]
    fn a_misread_logged_row_and_an_uncounted_gap_are_named() {
        let p = episode(STORM);
        let c = controller_of(&p);
        let mut l = logger_of(&p);
        l.rows[3].u = 7.0;
        let f = check(&p, &c, &l);
        assert!(
            f.violations
                .iter()
                .any(|v| v.seq == Some(3) && v.what.contains("logged y")),
            "{:?}",
            f.violations
        );
        // A living logger that skipped two rows and counted one.
        let mut l = logger_of(&p);
        l.end = End::Stopped;
        l.rows.remove(5);
        l.rows.remove(5);
        l.report = Some(logger_report(1, LoggerEnd::Signal));
        let f = check(&p, &c, &l);
        assert_eq!(f.accounts.unaccounted, 1);
        assert!(
            f.violations.iter().any(|v| v.what.contains(
                "2 plant cycles inside its span are not in its CSV, it counted 1 missed"
            )),
            "{:?}",
            f.violations
        );
        // Killed, it could not count them: lost with it.
        l.end = End::Killed;
        l.report = None;
        let f = check(&p, &c, &l);
        assert_eq!(
            (f.accounts.unaccounted, f.accounts.logger_lost_to_kill),
            (0, 2)
        );
    }

    #[test]
    fn a_gap_in_the_plant_record_and_a_new_episode_off_its_initial_state_are_named() {
        let mut p = episode(STORM);
        p.rows.remove(4);
        p.dropped_before.remove(4);
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        assert!(
            f.violations
                .iter()
                .any(|v| v.invariant == Invariant::EveryPlantCycleAccounted && v.seq == Some(5)),
            "{:?}",
            f.violations
        );
        // Counted as dropped by the ring: accounted.
        p.dropped_before[4] = 1;
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        assert!(
            !f.violations
                .iter()
                .any(|v| v.invariant == Invariant::EveryPlantCycleAccounted),
            "{:?}",
            f.violations
        );
        assert_eq!(f.accounts.plant_ring_dropped, 1);
        let mut p = episode(STORM);
        p.rows[0].x = [0.1, 0.0, 0.0, 0.0];
        let f = check(&p, &controller_of(&p), &logger_of(&p));
        assert!(
            f.violations
                .iter()
                .any(|v| v.seq == Some(0) && v.what.contains("configured")),
            "{:?}",
            f.violations
        );
    }
}
