//! A running loop's rows, assembled from the four services as an
//! observer receives them (logger-proc `--record` and `--mcap`, `bench
//! foxglove`), each seq marked with what the observer could see and what
//! it may have lost.
//!
//! What is certain: the subscribers are created sensor last, so every
//! sample of the other three streams for a seq at or after the first
//! sensor sample received was published after they existed (history is
//! 0: a subscriber sees what is published after it joins). The recording
//! starts at that seq. A sample can then be missing only because a buffer
//! overflowed (safe overflow drops the oldest), and one drain that took
//! fewer samples than the buffer holds proves no overflow since the last
//! drain: the seqs between two drains of a stream whose second drain
//! filled its buffer are uncertain for that stream. A seq the controller
//! answered (its torque or telemetry came) needs its sample and its
//! telemetry; a seq with neither is unanswered unless both streams are
//! uncertain there. Either way short of certain, the seq is marked lost,
//! and replay stops at it.

use std::collections::BTreeMap;

use flexjoint_wire::channel::{LOOP_MAX_BUFFER, OBSERVER_BUFFER};
use flexjoint_wire::msg::{PlantState, SensorSample, Telemetry, TorqueSample};

use crate::row::{parts, Row};

/// A row may wait this many periods of the sensor stream for its telemetry.
const WINDOW: u64 = 1000;

/// One stream's view of what it received, and where it may have lost samples.
#[derive(Debug)]
struct Track {
    /// Its subscriber's buffer.
    capacity: usize,
    last: Option<u64>,
    before_drain: Option<u64>,
    drain_first: Option<u64>,
    drain_count: usize,
    /// Open intervals (a, b) of seqs it may have lost (a none: from the start).
    uncertain: Vec<(Option<u64>, u64)>,
}

impl Track {
    fn new(capacity: usize) -> Self {
        Self {
            capacity,
            last: None,
            before_drain: None,
            drain_first: None,
            drain_count: 0,
            uncertain: Vec::new(),
        }
    }

    fn saw(&mut self, seq: u64) {
        if self.drain_count == 0 {
            self.drain_first = Some(seq);
        }
        self.drain_count += 1;
        self.last = Some(self.last.map_or(seq, |l| l.max(seq)));
    }

    /// A drain that filled the buffer may have lost what came before it.
    fn end_drain(&mut self) {
        if let (true, Some(first)) = (self.drain_count >= self.capacity, self.drain_first) {
            self.uncertain.push((self.before_drain, first));
        }
        self.before_drain = self.last;
        self.drain_count = 0;
    }

    /// Whether this stream may have lost `seq`'s sample; past its last
    /// sample, only if its tail is not known to be complete.
    fn may_have_lost(&self, seq: u64, tail_known: bool) -> bool {
        let in_gap = self
            .uncertain
            .iter()
            .any(|(a, b)| a.is_none_or(|a| seq > a) && seq < *b);
        in_gap || (!tail_known && self.last.is_none_or(|l| seq > l))
    }

    fn reached(&self, seq: u64) -> bool {
        self.last.is_some_and(|l| l >= seq)
    }
}

const SENSOR: usize = 0;
const TORQUE: usize = 1;
const STATE: usize = 2;
const TELEMETRY: usize = 3;

/// Rows being assembled: samples in, settled rows out in seq order.
#[derive(Debug)]
pub struct Assembler {
    /// The loop's rate, if known beforehand; else measured from the samples.
    rate: Option<f64>,
    pending: BTreeMap<u64, Row>,
    /// sensor, torque, plant-state, telemetry.
    tracks: [Track; 4],
    /// The first sensor seq received: the rows start there.
    first: Option<u64>,
    /// The next seq to settle.
    next: Option<u64>,
    last_answered: Option<u64>,
    /// Two samples to measure the rate from: (seq, sim_time).
    rate_from: Option<((u64, f64), (u64, f64))>,
    /// Samples stamped before this (CLOCK_MONOTONIC ns) are an earlier
    /// plant episode's ([`Assembler::next_episode`]).
    since_ns: u64,
}

impl Assembler {
    /// Rows of a loop at `rate` Hz, if known (else measured from `sim_time`).
    pub fn new(rate: Option<f64>) -> Self {
        Self {
            rate,
            pending: BTreeMap::new(),
            tracks: [
                Track::new(LOOP_MAX_BUFFER),
                Track::new(LOOP_MAX_BUFFER),
                Track::new(OBSERVER_BUFFER),
                Track::new(OBSERVER_BUFFER),
            ],
            first: None,
            next: None,
            last_answered: None,
            rate_from: None,
            since_ns: 0,
        }
    }

    /// Whether `s` begins a new plant episode: a restarted plant counts
    /// from seq 0 again, and seqs only grow within one episode.
    pub fn begins_episode(&self, s: &SensorSample) -> bool {
        self.tracks[SENSOR].last.is_some_and(|last| s.seq <= last)
    }

    /// The rows of the episode `s` begins (after [`Assembler::finish`] of
    /// this one), at the rate given to this one. A sample stamped before
    /// `s` (sensor, torque and plant-state by `t_sample_ns`, telemetry by
    /// when its sample came) belongs to an episode before, still in a
    /// buffer, and is left out: seqs alone would mix the two.
    pub fn next_episode(&self, s: &SensorSample) -> Self {
        let mut next = Self::new(self.rate);
        next.since_ns = s.t_sample_ns;
        next
    }

    /// The longest sleep between drains that keeps the 64-sample sensor
    /// buffer from overflowing: 32 periods, when the rate is known.
    pub fn max_poll(&self) -> Option<std::time::Duration> {
        self.rate
            .map(|r| std::time::Duration::from_secs_f64(LOOP_MAX_BUFFER as f64 / 2.0 / r))
    }

    /// The rate given, or measured once two samples came.
    pub fn rate(&self) -> Option<f64> {
        self.rate.or_else(|| self.measured_rate())
    }

    fn row(&mut self, seq: u64) -> Option<&mut Row> {
        // Before the recording's start, or already written: nothing to keep.
        if self.next.is_some_and(|n| seq < n) || self.first.is_some_and(|f| seq < f) {
            return None;
        }
        Some(self.pending.entry(seq).or_insert_with(|| Row::new(seq)))
    }

    pub fn sensor(&mut self, s: &SensorSample) {
        if s.t_sample_ns < self.since_ns {
            return;
        }
        self.tracks[SENSOR].saw(s.seq);
        if self.first.is_none() {
            self.first = Some(s.seq);
            self.next = Some(s.seq);
            self.pending = self.pending.split_off(&s.seq);
        }
        let point = (s.seq, s.sim_time);
        self.rate_from = Some(self.rate_from.map_or((point, point), |(a, _)| (a, point)));
        if let Some(r) = self.row(s.seq) {
            r.set_sample(s);
        }
    }

    pub fn torque(&mut self, t: &TorqueSample) {
        if t.t_sample_ns < self.since_ns {
            return;
        }
        self.tracks[TORQUE].saw(t.seq);
        if let Some(r) = self.row(t.seq) {
            // The telemetry may have set u already: the torque's is the one sent.
            r.set_torque(t);
        }
    }

    pub fn state(&mut self, p: &PlantState) {
        if p.t_sample_ns < self.since_ns {
            return;
        }
        self.tracks[STATE].saw(p.seq);
        if let Some(r) = self.row(p.seq) {
            r.set_state(p);
        }
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        if t.t_recv_ns < self.since_ns {
            return;
        }
        self.tracks[TELEMETRY].saw(t.seq);
        if let Some(r) = self.row(t.seq) {
            r.set_telemetry(t);
        }
    }

    /// After each drain of the four streams: notes possible losses, hands
    /// the rows that are settled to `emit`.
    pub fn end_drain(&mut self, emit: &mut dyn FnMut(&Row)) {
        for t in &mut self.tracks {
            t.end_drain();
        }
        self.write_settled(None, emit);
    }

    /// Every row left; `ended`: the loop sent END (its tail is complete).
    pub fn finish(&mut self, ended: bool, emit: &mut dyn FnMut(&Row)) {
        self.write_settled(Some(ended), emit);
    }

    /// Hands on every row whose four streams have gone past it, or that has
    /// waited [`WINDOW`] periods; at the end (`last`), every row, the tail
    /// known complete only if the loop ended with its END sample.
    fn write_settled(&mut self, last: Option<bool>, emit: &mut dyn FnMut(&Row)) {
        let Some(mut seq) = self.next else { return };
        // A recording's header carries the rate: wait for two samples to measure it.
        if self.rate().is_none() && last.is_none() {
            return;
        }
        let newest = self.tracks[SENSOR]
            .last
            .max(self.tracks[STATE].last)
            .unwrap_or(0);
        while seq <= newest {
            let all_past = self.tracks.iter().all(|t| t.reached(seq));
            let waited = self.tracks[SENSOR].last.is_some_and(|l| l >= seq + WINDOW);
            let tail_known = match last {
                None if all_past || waited => true,
                None => break,
                Some(ended) => ended || all_past || waited,
            };
            let row = self.pending.remove(&seq).unwrap_or_else(|| Row::new(seq));
            let row = self.settle(row, tail_known);
            emit(&row);
            seq += 1;
            self.next = Some(seq);
        }
        for t in &mut self.tracks {
            t.uncertain.retain(|(_, b)| *b > seq);
        }
    }

    /// Marks what this row's streams cannot vouch for; counts the coasting.
    fn settle(&mut self, mut row: Row, tail_known: bool) -> Row {
        let k = row.seq;
        let lost = |i: usize| self.tracks[i].may_have_lost(k, tail_known);
        let unknown = if row.answered() {
            !row.complete_answer()
        } else {
            lost(TORQUE) && lost(TELEMETRY)
        };
        if unknown {
            row.parts |= parts::LOST;
        } else if row.answered() {
            row.coasted = self
                .last_answered
                .map_or(0, |a| (k - a - 1).min(u32::MAX as u64) as u32);
            self.last_answered = Some(k);
        }
        row
    }

    /// The loop's rate from two samples' sim_time (close to a whole number
    /// of Hz: that number).
    fn measured_rate(&self) -> Option<f64> {
        let ((s0, t0), (s1, t1)) = self.rate_from?;
        (s1 > s0 && t1 > t0).then(|| {
            let rate = (s1 - s0) as f64 / (t1 - t0);
            if (rate - rate.round()).abs() < 1e-6 * rate {
                rate.round()
            } else {
                rate
            }
        })
    }
}
