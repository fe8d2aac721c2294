//! What a link between two iceoryx2 domains (iceoryx2's `iox2 link tunnel
//! zenoh`, docs/remote.md) does to the loop's samples: subscribed to
//! `<prefix>/sensor` and `<prefix>/plant-state` as a logger is, drained
//! every poll, each sample's one-way delay (arrival − `t_sample_ns`), the
//! samples received, the seqs lost and the throughput ([`stats`]). Run on
//! the loop's own domain it gives the same figures without the link: the
//! baseline. The delay is a difference of two CLOCK_MONOTONIC stamps,
//! meaningful only when both come from one machine ([`CLOCK_NOTE`]).
//! `bench link` is [`Meter::run`] and a table.
//!
//! ```
//! use flexjoint_measure::link::stats::Link;
//! use common::msg::SensorSample;
//!
//! // Seqs 0 and 2 arrive 40 µs after their stamps: seq 1 is lost.
//! let mut link = Link::new();
//! for seq in [0, 2] {
//!     let t = 1_000_000 * (seq + 1);
//!     link.sensor(&SensorSample { seq, t_sample_ns: t, ..Default::default() }, t + 40_000);
//! }
//! let f = link.sensor.figures();
//! assert_eq!((f.received, f.lost), (2, 1));
//! ```

mod ports;
pub mod stats;

use std::borrow::Cow;
use std::time::{Duration, Instant};

use common::channel::{ChannelError, ServiceNames};
use common::report::Document;
use serde::{Deserialize, Serialize};

use ports::Ports;
pub use stats::{Figures, Link, CLOCK_NOTE, PLANT_STATE_NOTE};

/// How long to wait after END for the last plant-state (two services need
/// not keep their order across a link).
const AFTER_END: Duration = Duration::from_secs(1);

/// How long and how to measure.
#[derive(Clone, Debug)]
pub struct LinkOptions {
    /// Prefix of the loop's services (in the report).
    pub prefix: String,
    /// How long to measure from the first sample; zero: until the plant's
    /// END sample, the loop's silence or a signal.
    pub duration: Duration,
    /// Sleep between two drains; zero spins.
    pub poll: Duration,
    /// How long to wait for the first sample.
    pub wait_for_loop: Duration,
    /// Once measuring, the loop counts as gone after this long without a sample.
    pub loop_timeout: Duration,
}

/// Why the measurement ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ended {
    Duration,
    /// The plant's END sample (and its last plant-state, or 1 s after END).
    End,
    /// Nothing for the loop timeout.
    Silence,
    /// SIGINT or SIGTERM ([`common::rt::stop_requested`]).
    Signal,
}

/// The figures of one measurement (`bench link --json`).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    pub schema_version: u32,
    pub prefix: String,
    pub clock: Cow<'static, str>,
    pub poll_us: u64,
    /// From the first sample to the end (s).
    pub measured_s: f64,
    pub ended_by: Ended,
    pub end_seq: Option<u64>,
    pub sensor: Figures,
    pub plant_state: Figures,
    pub plant_state_note: Cow<'static, str>,
}

common::report::document!(Report, "bench link --json", 1);

/// Why there are no figures.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// iceoryx2 refused the subscribers, or a drain.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// A signal came before the first sample.
    #[error("stopped by a signal before any sample")]
    Stopped,
    /// No sample within the wait; `publisher`: one is there all the same.
    #[error("no sample on '{prefix}/sensor' nor '{prefix}/plant-state' within {} s: {}", .within.as_secs_f64(), no_sample_why(*.publisher))]
    NoSample {
        prefix: String,
        within: Duration,
        publisher: bool,
    },
}

/// What a wait for the first sample without one saw.
pub fn no_sample_why(publisher: bool) -> &'static str {
    if publisher {
        "a publisher is there (the plant, or a link's relay) but sent nothing"
    } else {
        "no publisher: no loop on this domain, and no link bridging one (docs/remote.md)"
    }
}

/// The subscribers of one measurement.
pub struct Meter {
    ports: Ports,
}

impl Meter {
    /// Subscribes to `<prefix>/sensor` and `<prefix>/plant-state`: a
    /// loop started after this loses no sample to it.
    pub fn open(names: &ServiceNames) -> Result<Self, ChannelError> {
        Ok(Self {
            ports: Ports::open(names)?,
        })
    }

    /// Waits for the first sample, then drains until the duration, END,
    /// silence or a signal; the figures.
    pub fn run(&self, opts: &LinkOptions) -> Result<Report, LinkError> {
        let mut link = Link::new();
        self.wait_for_loop(opts, &mut link)?;
        let started = Instant::now();
        let ended_by = self.measure(opts, &mut link, started)?;
        Ok(Report {
            schema_version: Report::SCHEMA_VERSION,
            prefix: opts.prefix.clone(),
            clock: Cow::Borrowed(CLOCK_NOTE),
            poll_us: opts.poll.as_micros().try_into().unwrap_or(u64::MAX),
            measured_s: started.elapsed().as_secs_f64(),
            ended_by,
            end_seq: link.end_seq,
            sensor: link.sensor.figures(),
            plant_state: link.plant_state.figures(),
            plant_state_note: Cow::Borrowed(PLANT_STATE_NOTE),
        })
    }

    /// Until the first sample, polling as the measurement will.
    fn wait_for_loop(&self, opts: &LinkOptions, link: &mut Link) -> Result<(), LinkError> {
        let waiting = Instant::now();
        while self.ports.drain(link)? == 0 {
            if common::rt::stop_requested() {
                return Err(LinkError::Stopped);
            }
            if waiting.elapsed() >= opts.wait_for_loop {
                return Err(LinkError::NoSample {
                    prefix: opts.prefix.clone(),
                    within: opts.wait_for_loop,
                    publisher: self.ports.publishers() > 0,
                });
            }
            pause(opts);
        }
        Ok(())
    }

    /// Drains until the duration, END, silence or a signal.
    fn measure(
        &self,
        opts: &LinkOptions,
        link: &mut Link,
        started: Instant,
    ) -> Result<Ended, LinkError> {
        let mut last_sample = Instant::now();
        let mut end_seen: Option<Instant> = None;
        loop {
            if link.complete() || end_seen.is_some_and(|t| t.elapsed() >= AFTER_END) {
                return Ok(Ended::End);
            }
            if !opts.duration.is_zero() && started.elapsed() >= opts.duration {
                return Ok(Ended::Duration);
            }
            if common::rt::stop_requested() {
                return Ok(Ended::Signal);
            }
            if last_sample.elapsed() >= opts.loop_timeout {
                return Ok(Ended::Silence);
            }
            pause(opts);
            if self.ports.drain(link)? > 0 {
                last_sample = Instant::now();
            }
            if link.end_seq.is_some() && end_seen.is_none() {
                end_seen = Some(Instant::now());
            }
        }
    }
}

fn pause(opts: &LinkOptions) {
    if !opts.poll.is_zero() {
        std::thread::sleep(opts.poll);
    }
}
