//! `--record FILE` and `--mcap FILE`: the loop's rows as the logger
//! assembles them from its four subscribers
//! ([`flexjoint_recording::assemble`], which says what is certain and what
//! is marked lost), written as a binary recording (docs/replay.md) and as
//! MCAP for Foxglove, live (docs/viewers.md).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::config::Config;
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use flexjoint_export::{ExportError, Facts, McapCounts, McapOut};
use flexjoint_recording::assemble::Assembler;
use flexjoint_recording::{Meta, RecordingError, Row, Trailer, Writer};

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

/// The recording being written (`--record`, `--mcap` or both: the same rows).
pub struct FjrOut {
    rows: Assembler,
    sinks: Sinks,
}

/// Where the settled rows go.
struct Sinks {
    /// `--record`, if asked for.
    path: Option<PathBuf>,
    /// Created at the start; the header goes in with the first row (the
    /// rate is known then).
    file: Option<File>,
    writer: Option<Writer>,
    mcap: Option<LiveMcap>,
    meta: Meta,
    error: Option<RecordingError>,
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
            rows: Assembler::new(cfg.map(|c| c.sim.rate)),
            sinks: Sinks {
                path: record.map(Path::to_path_buf),
                file,
                writer: None,
                mcap,
                meta,
                error: None,
            },
        })
    }

    /// The longest sleep between drains that keeps the sensor buffer from
    /// overflowing, when the rate is known.
    pub fn max_poll(&self) -> Option<Duration> {
        self.rows.max_poll()
    }

    pub fn sensor(&mut self, s: &SensorSample) {
        self.rows.sensor(s);
    }

    pub fn torque(&mut self, t: &TorqueSample) {
        self.rows.torque(t);
    }

    pub fn state(&mut self, p: &PlantState) {
        self.rows.state(p);
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        self.rows.telemetry(t);
    }

    /// After each drain of the four streams: writes the rows that are settled.
    pub fn end_drain(&mut self) {
        let rate = self.rows.rate();
        let sinks = &mut self.sinks;
        self.rows.end_drain(&mut |row| sinks.write(rate, row));
    }

    /// Writes what is left and the trailers; `ended`: the loop sent END.
    pub fn finish(mut self, ended: bool) -> Written {
        let rate = self.rows.rate();
        let sinks = &mut self.sinks;
        self.rows.finish(ended, &mut |row| sinks.write(rate, row));
        self.sinks.finish(rate)
    }
}

impl Sinks {
    fn write(&mut self, rate: Option<f64>, row: &Row) {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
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

    fn finish(mut self, rate: Option<f64>) -> Written {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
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
    use common::channel::{LOOP_MAX_BUFFER, OBSERVER_BUFFER};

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
