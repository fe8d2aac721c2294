//! What `bench top` knows of a loop, with no I/O: plant-state and telemetry
//! rows in, a [`Snapshot`] out. Time is the loop's own (the rows'
//! CLOCK_MONOTONIC stamps), so a test feeds rows and gets the same figures
//! whenever it runs.
//!
//! A plant-state row is judged as it comes (round trip, miss, cause, SAFE);
//! the controller's legs and the tracking need its telemetry too, matched
//! by seq with the reports' [`Joiner`] (logger-proc's): telemetry for cycle
//! k comes before plant-state for k (the plant publishes k during k+1, once
//! its miss cause is final), so a pair is complete as its plant-state comes.

use std::collections::{BTreeMap, VecDeque};

use common::compare::nan_max;
use common::msg::{flags, MissCause, PlantState, Telemetry};
use common::report::join::Joiner;
use common::report::Leg;
use common::stats::LatencyHistogram;
use serde::{Deserialize, Serialize};

const NS_PER_S: u64 = 1_000_000_000;
/// Seconds of the latency window (the current one, partly filled, included).
pub const WINDOW_S: u64 = 5;
/// Plant-state rows a row without telemetry holds back the pairs after it
/// (the controller missed it): telemetry comes first, so a pair is only
/// ever held back by a missed cycle, for this many cycles.
const JOIN_WINDOW: u64 = 64;
/// Points of the live plots: one every `TRACE_DT_S` of loop time, 10 s.
pub const TRACE_LEN: usize = 1000;
const TRACE_DT_S: f64 = 0.01;
/// Name of a miss whose plant-state carries no cause code.
pub const UNCLASSIFIED: &str = "unclassified";

/// The four legs of a cycle `bench top` follows, in the order they happen
/// (the reports' [`Leg`]s; the wake-up jitters are the processes' own).
pub const LEGS: [Leg; 4] = [
    Leg::RoundTrip,
    Leg::PlantToController,
    Leg::Compute,
    Leg::ControllerToPlant,
];

/// A leg's place in [`LEGS`].
fn slot(leg: Leg) -> usize {
    LEGS.iter()
        .position(|l| *l == leg)
        .expect("top records only its four legs")
}

/// A leg's histogram, ns, 2 significant digits (1 %: enough to watch, and
/// 1/8 of the memory of the reports' 3, so that merging and reading them
/// ten times a second stays cheap).
fn hist() -> LatencyHistogram {
    LatencyHistogram::with_digits(2)
}

type Legs = [LatencyHistogram; 4];

fn legs() -> Legs {
    std::array::from_fn(|_| hist())
}

/// One second of the loop's clock (`t_sample_ns / 1 s`).
struct Second {
    index: u64,
    legs: Legs,
    /// The first cycle seen in it: (seq, t_sample_ns), for the rate.
    first: (u64, u64),
    /// Tracking error of the matched cycles: Σe², max |e|, count.
    err_sq: f64,
    err_max: f64,
    err_n: u64,
}

/// One point of the live plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracePoint {
    pub t: f64,
    pub y: f64,
    pub yr: f64,
    pub u: f64,
}

/// The figures of one leg, ns (`None` while nothing was recorded).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LegFigures {
    pub count: u64,
    pub mean: Option<f64>,
    pub p50: Option<u64>,
    pub p99: Option<u64>,
    pub p999: Option<u64>,
    pub max: Option<u64>,
}

impl LegFigures {
    fn of(h: &LatencyHistogram) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let s = h.summary();
        Self {
            count: s.count,
            mean: Some(s.mean),
            p50: Some(s.p50),
            p99: Some(s.p99),
            p999: Some(s.p999),
            max: Some(s.max),
        }
    }
}

/// The four legs, by name.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LegSet {
    pub round_trip: LegFigures,
    pub plant_to_controller: LegFigures,
    pub compute: LegFigures,
    pub controller_to_plant: LegFigures,
}

impl LegSet {
    fn of(h: &Legs) -> Self {
        Self {
            round_trip: LegFigures::of(&h[0]),
            plant_to_controller: LegFigures::of(&h[1]),
            compute: LegFigures::of(&h[2]),
            controller_to_plant: LegFigures::of(&h[3]),
        }
    }

    /// One of [`LEGS`]; none for a leg top does not follow.
    pub fn get(&self, leg: Leg) -> Option<&LegFigures> {
        match leg {
            Leg::RoundTrip => Some(&self.round_trip),
            Leg::PlantToController => Some(&self.plant_to_controller),
            Leg::Compute => Some(&self.compute),
            Leg::ControllerToPlant => Some(&self.controller_to_plant),
            _ => None,
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Latency {
    /// Over the last [`WINDOW_S`] seconds of the loop's clock.
    pub window: LegSet,
    /// Since `bench top` joined (or the loop restarted).
    pub since_join: LegSet,
    /// The latest cycle's round trip (none on a miss).
    pub round_trip_now: Option<u64>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Misses {
    /// Missed cycles seen (warm-up left out, as in the plant's report).
    pub total: u64,
    /// Missed cycles in the last second of the loop's clock.
    pub last_s: u64,
    /// Longest run of consecutive misses (plant-state `miss_run`).
    pub longest_run: u32,
    /// The run in progress at the latest cycle.
    pub current_run: u32,
    /// Each cause's count (every cause named, zeros included, and
    /// `unclassified` for a miss with no cause code); they sum to `total`.
    pub by_cause: BTreeMap<String, u64>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Watchdog {
    /// The latest cycle carried SAFE.
    pub safe: bool,
    /// Entries into the safe state seen (SAFE after a cycle without it).
    pub safe_entries: u64,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    /// y − yr of the latest matched cycle (y = q2, the measured output), rad.
    pub error: Option<f64>,
    /// RMS and max |y − yr| over the window, rad.
    pub rms: Option<f64>,
    pub max_abs: Option<f64>,
    pub y: Option<f64>,
    pub yr: Option<f64>,
}

common::report::document!(Snapshot, "bench top --once --json", 1);

/// What `bench top --once --json` prints (its fields: docs/loop.md, "Watching a running loop").
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub schema_version: u32,
    pub prefix: String,
    /// A plant publishes plant-state on the prefix now.
    pub loop_seen: bool,
    /// Wall time `bench top` collected for, s.
    pub collected_s: f64,
    /// Plant-state rows received.
    pub cycles: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// Plant-state rows that never reached `bench top` (its buffer
    /// overflowed between two drains): gaps in seq.
    pub lost: u64,
    /// Times the seq went back (a new loop on the prefix): the figures restart.
    pub restarts: u64,
    /// Cycles per second of the loop's clock over the window.
    pub rate_hz: Option<f64>,
    /// Span of the window the rate and `latency_ns.window` cover, s.
    pub window_s: f64,
    /// The latest cycle is a warm-up cycle.
    pub warmup: bool,
    pub latency_ns: Latency,
    pub misses: Misses,
    /// Seconds of the loop's clock in which a cycle carried STEAL.
    pub steal_seconds: u64,
    pub watchdog: Watchdog,
    pub tracking: Tracking,
    /// Applied torque of the latest cycle, N·m.
    pub u: Option<f64>,
    /// The controller's latest θ and η.
    pub theta: Option<[f64; 4]>,
    pub eta: Option<f64>,
}

/// The running figures of one loop as seen from the wire.
pub struct Stats {
    seconds: VecDeque<Second>,
    /// The sum of the seconds' histograms, kept as they come and go.
    window: Legs,
    total: Legs,
    cycles: u64,
    first_seq: Option<u64>,
    last: Option<PlantState>,
    last_tel: Option<Telemetry>,
    last_round_trip: Option<u64>,
    lost: u64,
    restarts: u64,
    misses: u64,
    /// Times of the misses in the last second (t_sample_ns).
    recent_misses: VecDeque<u64>,
    /// Index 0: unclassified; i: the cause with code i.
    by_cause: [u64; 16],
    longest_run: u32,
    steal_seconds: u64,
    last_steal_second: Option<u64>,
    safe_entries: u64,
    last_error: Option<(f64, f64)>,
    joiner: Joiner,
    /// The pairs of one drain of the joiner (reused).
    pairs: Vec<(PlantState, Telemetry)>,
    trace: VecDeque<TracePoint>,
}

impl Default for Stats {
    fn default() -> Self {
        Self::new()
    }
}

impl Stats {
    pub fn new() -> Self {
        Self {
            seconds: VecDeque::with_capacity(WINDOW_S as usize + 1),
            window: legs(),
            total: legs(),
            cycles: 0,
            first_seq: None,
            last: None,
            last_tel: None,
            last_round_trip: None,
            lost: 0,
            restarts: 0,
            misses: 0,
            recent_misses: VecDeque::new(),
            by_cause: [0; 16],
            longest_run: 0,
            steal_seconds: 0,
            last_steal_second: None,
            safe_entries: 0,
            last_error: None,
            joiner: Joiner::new(JOIN_WINDOW),
            pairs: Vec::new(),
            trace: VecDeque::with_capacity(TRACE_LEN),
        }
    }

    /// The live plots' points, oldest first.
    pub fn trace(&self) -> impl Iterator<Item = &TracePoint> {
        self.trace.iter()
    }

    /// A new loop on the prefix (its seq went back): start over, counting it.
    fn restart(&mut self) {
        let restarts = self.restarts + 1;
        *self = Self::new();
        self.restarts = restarts;
    }

    /// One plant-state row.
    pub fn state(&mut self, s: &PlantState) {
        match self.last.map(|l| l.seq) {
            Some(last) if s.seq <= last => self.restart(),
            Some(last) => self.lost += s.seq - last - 1,
            None => {}
        }
        let prev_safe = self.last.map(|l| l.flags & flags::SAFE != 0);
        self.cycles += 1;
        self.first_seq.get_or_insert(s.seq);
        self.second_of(s);
        self.last = Some(*s);
        self.judge(s, prev_safe);
        self.joiner.plant(*s);
        self.join();
    }

    /// One telemetry row.
    pub fn telemetry(&mut self, t: &Telemetry) {
        self.last_tel = Some(*t);
        self.joiner.telemetry(*t);
        self.join();
    }

    /// The pairs the joiner completed (a row without telemetry was judged
    /// when it came).
    fn join(&mut self) {
        let mut pairs = std::mem::take(&mut self.pairs);
        self.joiner.drain(&mut |p, t| {
            if let Some(t) = t {
                pairs.push((*p, *t));
            }
        });
        for (p, t) in pairs.drain(..) {
            self.matched(&p, &t);
        }
        self.pairs = pairs;
    }

    /// The second of this row, opened if new; the window keeps [`WINDOW_S`].
    fn second_of(&mut self, s: &PlantState) {
        let index = s.t_sample_ns / NS_PER_S;
        if self.seconds.back().is_some_and(|b| b.index >= index) {
            return;
        }
        // A second that leaves the window leaves its sum; its histograms
        // are reused for the new one.
        let mut reuse = None;
        while self
            .seconds
            .front()
            .is_some_and(|f| f.index + WINDOW_S <= index)
        {
            let mut gone = self.seconds.pop_front().expect("checked above");
            for (w, h) in self.window.iter_mut().zip(&mut gone.legs) {
                w.subtract(h);
                h.reset();
            }
            reuse = Some(gone.legs);
        }
        self.seconds.push_back(Second {
            index,
            legs: reuse.unwrap_or_else(legs),
            first: (s.seq, s.t_sample_ns),
            err_sq: 0.0,
            err_max: 0.0,
            err_n: 0,
        });
    }

    /// The second a stamp falls in, if the window still holds it.
    fn second_at(&mut self, t_ns: u64) -> Option<&mut Second> {
        let index = t_ns / NS_PER_S;
        self.seconds.iter_mut().rev().find(|s| s.index <= index)
    }

    fn record(&mut self, leg: Leg, t_sample_ns: u64, ns: u64) {
        let i = slot(leg);
        self.total[i].record(ns);
        if let Some(sec) = self.second_at(t_sample_ns) {
            sec.legs[i].record(ns);
            self.window[i].record(ns);
        }
    }

    /// What the plant-state alone tells: round trip, miss, cause, SAFE, STEAL.
    fn judge(&mut self, s: &PlantState, prev_safe: Option<bool>) {
        let safe = s.flags & flags::SAFE != 0;
        if safe && prev_safe == Some(false) {
            self.safe_entries += 1;
        }
        if s.flags & flags::STEAL != 0 {
            let second = s.t_sample_ns / NS_PER_S;
            if self.last_steal_second != Some(second) {
                self.steal_seconds += 1;
                self.last_steal_second = Some(second);
            }
        }
        self.last_round_trip = None;
        if s.flags & flags::WARMUP != 0 {
            return;
        }
        if s.t_torque_ns != 0 {
            let rt = s.t_torque_ns.saturating_sub(s.t_sample_ns);
            self.last_round_trip = Some(rt);
            self.record(Leg::RoundTrip, s.t_sample_ns, rt);
        }
        self.longest_run = self.longest_run.max(s.miss_run);
        while self
            .recent_misses
            .front()
            .is_some_and(|t| t + NS_PER_S <= s.t_sample_ns)
        {
            self.recent_misses.pop_front();
        }
        if s.flags & flags::MISS != 0 {
            self.misses += 1;
            self.recent_misses.push_back(s.t_sample_ns);
            let code = MissCause::of_flags(s.flags).map_or(0, |c| c as usize);
            self.by_cause[code] += 1;
        }
    }

    /// A cycle of which both rows are here: the controller's legs and tracking.
    fn matched(&mut self, s: &PlantState, t: &Telemetry) {
        if s.flags & flags::WARMUP == 0 {
            self.record(
                Leg::PlantToController,
                s.t_sample_ns,
                t.t_recv_ns.saturating_sub(s.t_sample_ns),
            );
            self.record(Leg::Compute, s.t_sample_ns, t.compute_ns);
            if s.t_torque_ns != 0 {
                self.record(
                    Leg::ControllerToPlant,
                    s.t_sample_ns,
                    s.t_torque_ns.saturating_sub(t.t_send_ns),
                );
            }
        }
        // The tracked output is y = q2, the motor angle (docs/model.md; as
        // `bench sim`'s tracking figures).
        let (y, yr) = (s.x[2], t.yr);
        let e = y - yr;
        if self.last.is_some_and(|l| l.seq == s.seq) {
            self.last_error = Some((y, yr));
        }
        if let Some(sec) = self.second_at(s.t_sample_ns) {
            sec.err_sq += e * e;
            sec.err_max = nan_max(sec.err_max, e.abs());
            sec.err_n += 1;
        }
        let due = self
            .trace
            .back()
            .is_none_or(|p| s.sim_time >= p.t + TRACE_DT_S - 1e-12);
        if due {
            if self.trace.len() == TRACE_LEN {
                self.trace.pop_front();
            }
            self.trace.push_back(TracePoint {
                t: s.sim_time,
                y,
                yr,
                u: s.u,
            });
        }
    }

    /// The figures now; `prefix`, `loop_seen` and `collected_s` are the caller's.
    pub fn snapshot(&self, prefix: &str, loop_seen: bool, collected_s: f64) -> Snapshot {
        let (rate_hz, window_s) = match (self.seconds.front(), &self.last) {
            (Some(f), Some(l)) if l.t_sample_ns > f.first.1 => {
                let span = (l.t_sample_ns - f.first.1) as f64 / NS_PER_S as f64;
                (Some((l.seq - f.first.0) as f64 / span), span)
            }
            _ => (None, 0.0),
        };
        let last = self.last.as_ref();
        Snapshot {
            schema_version: <Snapshot as common::report::Document>::SCHEMA_VERSION,
            prefix: prefix.to_string(),
            loop_seen,
            collected_s,
            cycles: self.cycles,
            first_seq: self.first_seq,
            last_seq: last.map(|l| l.seq),
            lost: self.lost,
            restarts: self.restarts,
            rate_hz,
            window_s,
            warmup: last.is_some_and(|l| l.flags & flags::WARMUP != 0),
            latency_ns: Latency {
                window: LegSet::of(&self.window),
                since_join: LegSet::of(&self.total),
                round_trip_now: self.last_round_trip,
            },
            misses: self.misses(),
            steal_seconds: self.steal_seconds,
            watchdog: Watchdog {
                safe: last.is_some_and(|l| l.flags & flags::SAFE != 0),
                safe_entries: self.safe_entries,
            },
            tracking: self.tracking(),
            u: last.map(|l| l.u),
            theta: self.last_tel.map(|t| t.theta),
            eta: self.last_tel.map(|t| t.eta),
        }
    }

    fn misses(&self) -> Misses {
        let mut by_cause: BTreeMap<String, u64> = MissCause::ALL
            .into_iter()
            .map(|c| (c.name().to_string(), self.by_cause[c as usize]))
            .collect();
        // Codes no cause of this build knows count as unclassified too.
        let known: u64 = by_cause.values().sum();
        by_cause.insert(UNCLASSIFIED.to_string(), self.misses - known);
        Misses {
            total: self.misses,
            last_s: self.recent_misses.len() as u64,
            longest_run: self.longest_run,
            current_run: self.last.map_or(0, |l| l.miss_run),
            by_cause,
        }
    }

    fn tracking(&self) -> Tracking {
        let (sq, max, n) = self.seconds.iter().fold((0.0, 0.0f64, 0u64), |a, s| {
            (a.0 + s.err_sq, nan_max(a.1, s.err_max), a.2 + s.err_n)
        });
        Tracking {
            error: self.last_error.map(|(y, yr)| y - yr),
            rms: (n > 0).then(|| (sq / n as f64).sqrt()),
            max_abs: (n > 0).then_some(max),
            y: self.last_error.map(|(y, _)| y),
            yr: self.last_error.map(|(_, yr)| yr),
        }
    }
}

#[cfg(test)]
#[path = "stats_tests.rs"]
mod tests;
