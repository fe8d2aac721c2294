//! What `bench link` measures, with no I/O: samples in (seq, the plant's
//! `t_sample_ns`, the time this process received them), figures out. A
//! test feeds a scripted arrival list and gets the same figures whenever
//! it runs.
//!
//! The one-way delay is `arrival − t_sample_ns`, both CLOCK_MONOTONIC
//! nanoseconds: a difference of two clocks, which means something only
//! when both stamps come from one machine's clock (two iceoryx2 domains on
//! one host, as in examples/remote/). An arrival stamped before its sample
//! (the publisher's clock ahead of this one) is counted, not recorded.

use common::msg::{flags, PlantState, SensorSample};
use common::stats::{LatencyHistogram, Summary};
use serde::Serialize;

/// What the output says of the clock, on the table and in the JSON.
pub const CLOCK_NOTE: &str = "one-way delay = arrival here - t_sample_ns, both CLOCK_MONOTONIC: meaningful only when the publishing plant runs on this machine (two iceoryx2 domains of one host) or the clocks are synchronised";
/// Why plant-state's delay is longer than the link's.
pub const PLANT_STATE_NOTE: &str = "plant-state's delay includes about one period: the plant publishes cycle k's state during cycle k+1, once its miss cause is final";

/// The arrivals of one service.
#[derive(Clone, Debug)]
pub struct Arrivals {
    payload_bytes: usize,
    delay: LatencyHistogram,
    received: u64,
    lost: u64,
    out_of_order: u64,
    clock_behind: u64,
    first_seq: Option<u64>,
    last_seq: Option<u64>,
    first_ns: u64,
    last_ns: u64,
}

impl Arrivals {
    /// For samples of `payload_bytes` each (the bytes/s figure).
    pub fn new(payload_bytes: usize) -> Self {
        Self {
            payload_bytes,
            delay: LatencyHistogram::new(),
            received: 0,
            lost: 0,
            out_of_order: 0,
            clock_behind: 0,
            first_seq: None,
            last_seq: None,
            first_ns: 0,
            last_ns: 0,
        }
    }

    /// Sample `seq`, stamped `t_sample_ns` by the plant, received here at
    /// `arrival_ns`. A seq above the highest seen + 1 counts the ones
    /// between as lost (dropped by a link, or overwritten in a full
    /// buffer); one not above the highest seen (a duplicate, a reordering,
    /// a new loop on the prefix) counts as out of order.
    pub fn sample(&mut self, seq: u64, t_sample_ns: u64, arrival_ns: u64) {
        self.received += 1;
        match self.last_seq {
            None => {
                self.first_seq = Some(seq);
                self.last_seq = Some(seq);
                self.first_ns = arrival_ns;
            }
            Some(last) if seq > last => {
                self.lost += seq - last - 1;
                self.last_seq = Some(seq);
            }
            Some(_) => self.out_of_order += 1,
        }
        self.last_ns = arrival_ns;
        match arrival_ns.checked_sub(t_sample_ns) {
            Some(d) => self.delay.record(d),
            None => self.clock_behind += 1,
        }
    }

    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    pub fn figures(&self) -> Figures {
        let span_ns = self.last_ns.saturating_sub(self.first_ns);
        // Samples after the first over the time they took: the rate of a
        // steady stream, whatever the moment the measurement joined.
        let rate_hz = (self.received >= 2 && span_ns > 0)
            .then(|| (self.received - 1) as f64 / (span_ns as f64 * 1e-9));
        let seen = self.received + self.lost;
        Figures {
            payload_bytes: self.payload_bytes,
            received: self.received,
            lost: self.lost,
            lost_pct: if seen == 0 {
                0.0
            } else {
                100.0 * self.lost as f64 / seen as f64
            },
            out_of_order: self.out_of_order,
            clock_behind: self.clock_behind,
            first_seq: self.first_seq,
            last_seq: self.last_seq,
            span_s: span_ns as f64 * 1e-9,
            rate_hz,
            bytes_per_s: rate_hz.map(|r| r * self.payload_bytes as f64),
            delay_ns: (!self.delay.is_empty()).then(|| self.delay.summary()),
        }
    }
}

/// One service's figures.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Figures {
    pub payload_bytes: usize,
    pub received: u64,
    /// Seqs skipped between the first and the last received.
    pub lost: u64,
    /// lost / (received + lost).
    pub lost_pct: f64,
    pub out_of_order: u64,
    /// Arrivals stamped before their sample: the clocks differ.
    pub clock_behind: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
    /// First to last arrival (s).
    pub span_s: f64,
    /// Samples per second over the span.
    pub rate_hz: Option<f64>,
    /// Payload bytes per second over the span.
    pub bytes_per_s: Option<f64>,
    /// `arrival − t_sample_ns`, ns.
    pub delay_ns: Option<Summary>,
}

/// The two streams `bench link` follows, and the END the plant sent.
#[derive(Clone, Debug)]
pub struct Link {
    pub sensor: Arrivals,
    pub plant_state: Arrivals,
    /// The seq of the plant's END sample, once received (the cycles run).
    pub end_seq: Option<u64>,
}

impl Default for Link {
    fn default() -> Self {
        Self::new()
    }
}

impl Link {
    pub fn new() -> Self {
        Self {
            sensor: Arrivals::new(std::mem::size_of::<SensorSample>()),
            plant_state: Arrivals::new(std::mem::size_of::<PlantState>()),
            end_seq: None,
        }
    }

    pub fn sensor(&mut self, s: &SensorSample, arrival_ns: u64) {
        self.sensor.sample(s.seq, s.t_sample_ns, arrival_ns);
        if s.flags & flags::END != 0 {
            self.end_seq = Some(s.seq);
        }
    }

    pub fn state(&mut self, s: &PlantState, arrival_ns: u64) {
        self.plant_state.sample(s.seq, s.t_sample_ns, arrival_ns);
    }

    /// The plant sent END and the plant-state of its last cycle is in (it
    /// is published before END, but two services need not keep their
    /// order across a link).
    pub fn complete(&self) -> bool {
        self.end_seq.is_some_and(|end| {
            end == 0 || self.plant_state.last_seq().is_some_and(|s| s + 1 >= end)
        })
    }
}

#[cfg(test)]
#[path = "stats_tests.rs"]
mod tests;
