//! The recording: drains every subscriber, joins plant-state with
//! telemetry, writes the rows that are ready, until the run ends.

use std::time::{Duration, Instant};

use common::channel::ServiceNames;
use common::msg::{flags, PlantState, Telemetry};
use common::observe::LoopTaps;
use common::report::join::Joiner;
use common::rt;

use crate::args::Args;
use crate::csv_out::LoggerCsv;
use crate::error::RunError;
use crate::fjr::FjrOut;
use crate::report::{Counts, EndReason, Recorded};

/// A second of the loop at 1 kHz; at higher rates telemetry trails less.
const JOIN_WINDOW: u64 = 1000;

/// After a stop signal, how long the loop must be silent before the
/// logger goes without the plant's END.
const STOP_QUIET: Duration = Duration::from_millis(50);

/// After a stop signal, the longest the logger waits for the loop to end
/// (a logger signalled alone, beside a loop that runs on).
const STOP_GRACE: Duration = Duration::from_millis(500);

/// Records until the run ends, then writes what the joiner still holds.
pub fn record(
    args: &Args,
    names: &ServiceNames,
    ports: &LoopTaps,
    csv: LoggerCsv,
    fjr: Option<FjrOut>,
) -> Result<Recorded, RunError> {
    let mut joiner = Joiner::new(JOIN_WINDOW);
    joiner.prefault();
    let mut r = Recorder {
        args,
        ports,
        csv,
        fjr,
        joiner,
        counts: Counts::default(),
        ended_at: None,
        signalled_at: None,
    };
    let end = r.run(names)?;
    Ok(r.finish(end))
}

struct Recorder<'a> {
    args: &'a Args,
    ports: &'a LoopTaps,
    csv: LoggerCsv,
    /// `--record`.
    fjr: Option<FjrOut>,
    joiner: Joiner,
    counts: Counts,
    /// When the plant's END sample came.
    ended_at: Option<Instant>,
    /// When the logger first saw a stop request.
    signalled_at: Option<Instant>,
}

impl Recorder<'_> {
    fn run(&mut self, names: &ServiceNames) -> Result<EndReason, RunError> {
        let started = Instant::now();
        let mut poll = Duration::from_secs_f64(self.args.poll_ms / 1e3);
        if let Some(max) = self.fjr.as_ref().and_then(FjrOut::max_poll) {
            if max < poll {
                common::say!(
                    "logger-proc: --record: draining every {:.1} ms, not {} (the sensor buffer holds 64 samples, {:.1} ms of this loop)",
                    max.as_secs_f64() * 1e3,
                    self.args.poll_ms,
                    2.0 * max.as_secs_f64() * 1e3
                );
                poll = max;
            }
        }
        let end_at = (self.args.duration > 0.0)
            .then(|| started + Duration::from_secs_f64(self.args.duration));
        let mut last_sample = started;
        let mut last_flush = started;
        let mut loop_seen = false;
        loop {
            // A subscriber that only waits misses the first samples of a
            // publisher that appears meanwhile: drain from the start, every
            // millisecond until the loop runs.
            if !loop_seen {
                loop_seen = self.ports.loop_seen();
                if !loop_seen && started.elapsed().as_secs_f64() > self.args.wait_for_loop {
                    return Err(RunError::NoLoop {
                        service: names.sensor.to_string(),
                        waited: self.args.wait_for_loop,
                        prefix: self.args.prefix.clone(),
                    });
                }
            }
            // Until the first sample, a plant may still be waiting for its
            // controller: that is not a loop gone.
            if self.counts.sensor.received == 0 && self.counts.plant_state.received == 0 {
                last_sample = Instant::now();
            }
            // The loop is judged gone from the time of this drain: a logger
            // stalled after it (SIGSTOP, a VM pause) has not seen the loop
            // go quiet, it has not looked.
            let drained_at = Instant::now();
            let any = self.drain()?;
            self.write_ready(false);
            if any {
                last_sample = drained_at;
            }
            if last_flush.elapsed() > Duration::from_secs(1) {
                self.csv.flush();
                last_flush = Instant::now();
            }
            if let Some(end) = self.end(end_at, drained_at.saturating_duration_since(last_sample)) {
                return Ok(end);
            }
            std::thread::sleep(
                if self.counts.plant_state.received > 0 && self.signalled_at.is_none() {
                    poll
                } else {
                    Duration::from_millis(1)
                },
            );
        }
    }

    /// Takes every waiting sample of the four streams; whether there was any.
    fn drain(&mut self) -> Result<bool, RunError> {
        let (c, joiner, ended_at) = (&mut self.counts, &mut self.joiner, &mut self.ended_at);
        let fjr = &mut self.fjr;
        let csv = &mut self.csv;
        let ports = &self.ports;
        // Each stream's drain tells its gaps overwritten from never sent.
        let mut n = 0;
        let taken = ports.sensor.drain_marked(|s, new_publisher| {
            if s.flags & flags::END != 0 {
                ended_at.get_or_insert(Instant::now());
            } else {
                c.sensor.saw_from(s.seq, new_publisher);
                if let Some(f) = fjr.as_mut() {
                    f.sensor(s);
                }
            }
        })?;
        c.sensor.drained(taken, ports.sensor.buffer() as u64);
        n += taken;
        let taken = ports.torque.drain(|t| {
            c.torque.saw(t.seq);
            if let Some(f) = fjr.as_mut() {
                f.torque(t);
            }
        })?;
        c.torque.drained(taken, ports.torque.buffer() as u64);
        n += taken;
        let taken = ports.state.drain_marked(|p, new_publisher| {
            c.plant_state.saw_from(p.seq, new_publisher);
            if let Some(f) = fjr.as_mut() {
                f.state(p);
            }
            if joiner.new_episode(p.seq) {
                // The old episode's rows out first, whole.
                joiner.finish(&mut |p, t| csv.write(p, t));
                joiner.restart();
            }
            joiner.plant(*p);
        })?;
        c.plant_state.drained(taken, ports.state.buffer() as u64);
        n += taken;
        let taken = ports.telemetry.drain(|t| {
            c.telemetry.saw(t.seq);
            if let Some(f) = fjr.as_mut() {
                f.telemetry(t);
            }
            joiner.telemetry(*t);
        })?;
        c.telemetry.drained(taken, ports.telemetry.buffer() as u64);
        n += taken;
        let any = n > 0;
        if let Some(f) = fjr {
            f.end_drain();
        }
        Ok(any)
    }

    /// Writes the rows the joiner has ready (all of them with `all`).
    fn write_ready(&mut self, all: bool) {
        let csv = &mut self.csv;
        let mut each = |p: &PlantState, t: Option<&Telemetry>| csv.write(p, t);
        if all {
            self.joiner.finish(&mut each);
        } else {
            self.joiner.drain(&mut each);
        }
    }

    /// Whether the run is over, and why; a signal first.
    /// `quiet`: how long the loop had been silent at the last drain.
    fn end(&mut self, end_at: Option<Instant>, quiet: Duration) -> Option<EndReason> {
        if rt::stop_requested() {
            // A terminal's Ctrl-C or a launcher's stop signals the plant
            // with the logger, and the plant publishes its last row after
            // its loop, then END: going at once lost that row (1 in a few
            // soak runs). So the logger drains on, every millisecond, until
            // END, a silent loop, or the grace is over.
            let since = *self.signalled_at.get_or_insert_with(Instant::now);
            (self.ended_at.is_some() || quiet >= STOP_QUIET || since.elapsed() >= STOP_GRACE)
                .then_some(EndReason::Signal)
        } else if self
            .ended_at
            // After END, one more drain for the plant-state and telemetry that trail it.
            .is_some_and(|t| t.elapsed() > Duration::from_millis(100))
        {
            Some(EndReason::End)
        } else if end_at.is_some_and(|t| Instant::now() > t) {
            Some(EndReason::Duration)
        } else if quiet.as_secs_f64() > self.args.loop_timeout {
            Some(EndReason::LoopGone)
        } else {
            None
        }
    }

    fn finish(mut self, end: EndReason) -> Recorded {
        self.write_ready(true);
        let (rows_written, csv_error) = self.csv.finish();
        let written = self.fjr.map(|f| f.finish(end == EndReason::End));
        let written = written.unwrap_or_default();
        self.counts.rows_without_telemetry = self.joiner.rows_without_telemetry;
        self.counts.telemetry_unmatched = self.joiner.telemetry_unmatched;
        let c = &mut self.counts;
        c.sensor.foreign = self.ports.sensor.foreign();
        c.torque.foreign = self.ports.torque.foreign();
        c.plant_state.foreign = self.ports.state.foreign();
        c.telemetry.foreign = self.ports.telemetry.foreign();
        Recorded {
            counts: self.counts,
            end,
            rows_written,
            csv_error,
            fjr: written.fjr,
            mcap: written.mcap,
            rosbag2: written.rosbag2,
            views: written.views,
        }
    }
}
