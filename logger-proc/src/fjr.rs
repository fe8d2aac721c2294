//! `--record FILE`: the loop as a binary recording (docs/replay.md), from
//! the four subscribers, each seq marked with what the logger could see
//! and what it may have lost.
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
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::channel::{LOOP_MAX_BUFFER, OBSERVER_BUFFER};
use common::config::Config;
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use flexjoint_export::{ExportError, Facts, McapCounts, McapOut};
use flexjoint_recording::{parts, Meta, RecordingError, Row, Trailer, Writer};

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

/// `--mcap`: the rows as MCAP, live.
struct LiveMcap {
    path: PathBuf,
    /// Created at the start, the header with the first row, as the recording's.
    file: Option<File>,
    out: Option<McapOut>,
    flushed: Instant,
    error: Option<ExportError>,
}

/// A reader of the growing file sees what is at most this old.
const MCAP_FLUSH_EVERY: Duration = Duration::from_secs(1);

impl LiveMcap {
    fn push(&mut self, meta: &Meta, row: &Row) {
        if self.error.is_some() {
            return;
        }
        if self.out.is_none() {
            let file = self.file.take().expect("the file until the header");
            match McapOut::on_file(file, &self.path, meta, Facts::of(meta, None)) {
                Ok(o) => self.out = Some(o),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
        let out = self.out.as_mut().expect("opened");
        let mut done = out.push(row);
        if done.is_ok() && self.flushed.elapsed() > MCAP_FLUSH_EVERY {
            done = out.flush();
            self.flushed = Instant::now();
        }
        self.error = done.err();
    }

    fn finish(self, meta: &Meta) -> Result<(PathBuf, McapCounts), ExportError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let out = match (self.out, self.file) {
            (Some(o), _) => o,
            // No row at all: an MCAP of its header, whole.
            (None, Some(file)) => McapOut::on_file(file, &self.path, meta, Facts::of(meta, None))?,
            (None, None) => unreachable!("the file is taken only by the writer"),
        };
        Ok((self.path, out.finish()?))
    }
}

/// What the recorders wrote, or why they failed.
pub struct Written {
    pub fjr: Option<Result<(PathBuf, Trailer), RecordingError>>,
    pub mcap: Option<Result<(PathBuf, McapCounts), ExportError>>,
}

/// The recording being written (`--record`, `--mcap` or both: the same rows).
pub struct FjrOut {
    /// `--record`, if asked for.
    path: Option<PathBuf>,
    /// Created at the start; the header goes in with the first row (the
    /// rate is known then).
    file: Option<File>,
    writer: Option<Writer>,
    mcap: Option<LiveMcap>,
    meta: Meta,
    /// From `--config`; else measured from the samples.
    rate: Option<f64>,
    pending: BTreeMap<u64, Row>,
    /// sensor, torque, plant-state, telemetry.
    tracks: [Track; 4],
    /// The first sensor seq received: the recording starts there.
    first: Option<u64>,
    /// The next seq to write.
    next: Option<u64>,
    last_answered: Option<u64>,
    /// Two samples to measure the rate from: (seq, sim_time).
    rate_from: Option<((u64, f64), (u64, f64))>,
    error: Option<RecordingError>,
}

const SENSOR: usize = 0;
const TORQUE: usize = 1;
const STATE: usize = 2;
const TELEMETRY: usize = 3;

/// Why `--record` cannot start.
#[derive(Debug, thiserror::Error)]
pub enum FjrError {
    #[error("--record {}: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("--config: {0}")]
    Config(#[from] common::config::ConfigError),
    #[error("--mcap: {0}")]
    Mcap(#[from] ExportError),
}

impl FjrOut {
    /// Creates `record` and `mcap` (refused before anything is subscribed to).
    pub fn create(
        record: Option<&Path>,
        mcap: Option<&Path>,
        prefix: &str,
        config: Option<&Path>,
    ) -> Result<Self, FjrError> {
        let cfg = config.map(Config::from_file).transpose()?;
        let file = record
            .map(|path| {
                File::create(path).map_err(|source| FjrError::Create {
                    path: path.to_path_buf(),
                    source,
                })
            })
            .transpose()?;
        let mcap = mcap
            .map(|path| {
                let file = File::create(path).map_err(|source| ExportError::Output {
                    path: path.to_path_buf(),
                    source,
                })?;
                Ok::<_, ExportError>(LiveMcap {
                    path: path.to_path_buf(),
                    file: Some(file),
                    out: None,
                    flushed: Instant::now(),
                    error: None,
                })
            })
            .transpose()?;
        let mut meta = Meta::new("logger-proc", prefix, 0.0);
        meta.scenario_toml = cfg.as_ref().map(Config::to_toml);
        Ok(Self {
            path: record.map(Path::to_path_buf),
            file,
            writer: None,
            mcap,
            meta,
            rate: cfg.map(|c| c.sim.rate),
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
            error: None,
        })
    }

    /// The longest sleep between drains that keeps the 64-sample sensor
    /// buffer from overflowing: 32 periods, when the rate is known.
    pub fn max_poll(&self) -> Option<std::time::Duration> {
        self.rate
            .map(|r| std::time::Duration::from_secs_f64(LOOP_MAX_BUFFER as f64 / 2.0 / r))
    }

    fn row(&mut self, seq: u64) -> Option<&mut Row> {
        // Before the recording's start, or already written: nothing to keep.
        if self.next.is_some_and(|n| seq < n) || self.first.is_some_and(|f| seq < f) {
            return None;
        }
        Some(self.pending.entry(seq).or_insert_with(|| Row::new(seq)))
    }

    pub fn sensor(&mut self, s: &SensorSample) {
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
        self.tracks[TORQUE].saw(t.seq);
        if let Some(r) = self.row(t.seq) {
            // The telemetry may have set u already: the torque's is the one sent.
            r.set_torque(t);
        }
    }

    pub fn state(&mut self, p: &PlantState) {
        self.tracks[STATE].saw(p.seq);
        if let Some(r) = self.row(p.seq) {
            r.set_state(p);
        }
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        self.tracks[TELEMETRY].saw(t.seq);
        if let Some(r) = self.row(t.seq) {
            r.set_telemetry(t);
        }
    }

    /// After each drain of the four streams: notes possible losses, writes
    /// the rows that are settled.
    pub fn end_drain(&mut self) {
        for t in &mut self.tracks {
            t.end_drain();
        }
        self.write_settled(None);
    }

    /// Writes every row whose four streams have gone past it, or that has
    /// waited [`WINDOW`] periods; at the end (`last`), every row, the tail
    /// known complete only if the loop ended with its END sample.
    fn write_settled(&mut self, last: Option<bool>) {
        let Some(mut seq) = self.next else { return };
        // The header carries the rate: wait for two samples to measure it.
        let rate_known = self.rate.is_some() || self.measured_rate().is_some();
        if self.writer.is_none() && !rate_known && last.is_none() {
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
            self.write(&row);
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

    fn write(&mut self, row: &Row) {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = self.rate.or_else(|| self.measured_rate()).unwrap_or(0.0);
        }
        if let Some(m) = &mut self.mcap {
            m.push(&self.meta, row);
        }
        let Some(path) = &self.path else { return };
        if self.error.is_some() {
            return;
        }
        if self.writer.is_none() {
            let file = self.file.take().expect("the file until the header");
            match Writer::on_file(file, path, &self.meta) {
                Ok(w) => self.writer = Some(w),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
        if let Err(e) = self.writer.as_mut().expect("opened").push(row) {
            self.error = Some(e);
        }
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

    /// Writes what is left and the trailers; `ended`: the loop sent END.
    pub fn finish(mut self, ended: bool) -> Written {
        self.write_settled(Some(ended));
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = self.rate.unwrap_or(0.0);
        }
        let mcap = self.mcap.take().map(|m| m.finish(&self.meta));
        Written {
            fjr: self.path.take().map(|path| self.finish_fjr(path)),
            mcap,
        }
    }

    fn finish_fjr(mut self, path: PathBuf) -> Result<(PathBuf, Trailer), RecordingError> {
        if self.writer.is_none() && self.error.is_none() {
            // No sample at all: an empty recording, whole.
            let file = self.file.take().expect("the file until the header");
            self.writer = Some(Writer::on_file(file, &path, &self.meta)?);
        }
        if let Some(e) = self.error {
            return Err(e);
        }
        let trailer = self.writer.expect("opened").finish()?;
        Ok((path, trailer))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(name: &str) -> FjrOut {
        let dir = std::env::temp_dir().join(format!("fjr-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        FjrOut::create(Some(&dir.join(name)), None, "p", None).unwrap()
    }

    fn sample(seq: u64) -> SensorSample {
        SensorSample {
            seq,
            sim_time: seq as f64 * 1e-3,
            y: seq as f64,
            ..Default::default()
        }
    }

    /// One cycle as the loop publishes it: sample, answer unless skipped, state.
    fn cycle(o: &mut FjrOut, seq: u64, answered: bool) {
        o.sensor(&sample(seq));
        if answered {
            o.torque(&TorqueSample {
                seq,
                u: seq as f64,
                ..Default::default()
            });
            o.telemetry(&Telemetry {
                seq,
                u: seq as f64,
                ..Default::default()
            });
        }
        o.state(&PlantState {
            seq,
            ..Default::default()
        });
    }

    fn rows(path: &Path) -> Vec<Row> {
        let rec = flexjoint_recording::Recording::open(path).unwrap();
        rec.rows().unwrap().map(Result::unwrap).collect()
    }

    #[test]
    fn unanswered_seqs_are_certain_and_coasting_is_counted() {
        let mut o = out("a.fjr");
        for k in 0..10 {
            cycle(&mut o, k, k != 4 && k != 5);
            o.end_drain();
        }
        let (path, t) = o.finish(true).fjr.unwrap().unwrap();
        assert_eq!((t.rows, t.answered, t.lost), (10, 8, 0));
        let r = rows(&path);
        assert_eq!(r[6].coasted, 2);
        assert!(!r[4].answered() && !r[4].lost());
        let rec = flexjoint_recording::Recording::open(&path).unwrap();
        assert_eq!(rec.meta.rate_hz, 1000.0, "measured from sim_time");
    }

    #[test]
    fn a_full_buffer_makes_the_seqs_before_it_uncertain() {
        let mut o = out("b.fjr");
        cycle(&mut o, 0, true);
        o.end_drain();
        // One drain with a full telemetry and torque buffer, starting at 100:
        // 1..=99 may have been answered and lost.
        for k in 100..100 + LOOP_MAX_BUFFER as u64 {
            o.torque(&TorqueSample {
                seq: k,
                ..Default::default()
            });
        }
        for k in 100..100 + OBSERVER_BUFFER as u64 {
            o.telemetry(&Telemetry {
                seq: k,
                ..Default::default()
            });
        }
        for k in 1..100 + OBSERVER_BUFFER as u64 {
            o.sensor(&sample(k));
            o.state(&PlantState {
                seq: k,
                ..Default::default()
            });
        }
        o.end_drain();
        let (path, t) = o.finish(true).fjr.unwrap().unwrap();
        let r = rows(&path);
        assert!(r[0].answered() && !r[0].lost());
        assert!(r[1].lost() && r[99].lost(), "{:?}", r[1]);
        assert_eq!(t.lost, 99);
        // Torque lost past its 64 but telemetry there: answered, not lost.
        assert!(r[200].complete_answer() && !r[200].lost());
    }

    #[test]
    fn an_answer_without_its_telemetry_is_lost_and_the_tail_after_a_stop_too() {
        let mut o = out("c.fjr");
        cycle(&mut o, 0, true);
        o.sensor(&sample(1));
        o.torque(&TorqueSample {
            seq: 1,
            ..Default::default()
        });
        o.state(&PlantState {
            seq: 1,
            ..Default::default()
        });
        o.sensor(&sample(2));
        o.end_drain();
        // Stopped by a signal: seq 2's answer may still have been on its way.
        let (path, _) = o.finish(false).fjr.unwrap().unwrap();
        let r = rows(&path);
        assert_eq!(
            r.iter().map(Row::lost).collect::<Vec<_>>(),
            [false, true, true]
        );
    }
}
