//! MCAP for Foxglove: the five channels of [`crate::topics`] written by
//! the Foxglove SDK's own writer, chunks compressed with lz4.
//!
//! [`McapOut`] takes rows as they come. `bench export --mcap` gives it a
//! whole recording into `FILE.partial`, renamed to `FILE` once the
//! footer is written; `logger-proc --mcap` (and so `bench pair --mcap`)
//! gives it the loop's rows live, into `FILE` itself, finishing a chunk
//! every second: the file grows during the run, and one whose writer was
//! killed reads up to its last whole chunk (it has no footer: a reader
//! sees it was cut).

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use foxglove::{
    Channel, ChannelBuilder, Context, McapWriteOptions, McapWriter, McapWriterHandle,
    PartialMetadata,
};
use serde::{Deserialize, Serialize};

use flexjoint_recording::{Meta, Row};

use crate::facts::Facts;
use crate::topics::{self, IncidentMsg, Messages};
use crate::walk::{LogTimes, Walk};
use crate::ExportError;

/// What an MCAP file holds, by channel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct McapCounts {
    pub rows: u64,
    pub sensor: u64,
    pub torque: u64,
    pub plant_state: u64,
    pub telemetry: u64,
    pub incidents: u64,
    /// Messages whose log time was held at their channel's last one to
    /// keep it monotonic (a stamp earlier than the one before: none on
    /// one machine's clock).
    pub held_back: u64,
}

/// The channels on one Foxglove context: what an MCAP sink (or a
/// WebSocket server) on that context receives.
pub struct Channels {
    sensor: Channel<topics::Sensor>,
    torque: Channel<topics::Torque>,
    plant_state: Channel<topics::PlantState>,
    telemetry: Channel<topics::Telemetry>,
    incidents: Channel<IncidentMsg>,
    /// Log times per channel (Unix ns), in [`topics::ALL`]'s order.
    times: LogTimes<5>,
    pub counts: McapCounts,
    walk: Walk,
}

impl Channels {
    /// Advertises the five channels on `ctx`, with the recording's prefix
    /// and source in each channel's metadata.
    pub fn new(ctx: &Arc<Context>, meta: &Meta, facts: Facts) -> Self {
        fn channel<T: foxglove::Encode>(
            ctx: &Arc<Context>,
            topic: &str,
            meta: &Meta,
        ) -> Channel<T> {
            ChannelBuilder::new(topic)
                .context(ctx)
                .add_metadata("prefix", &meta.prefix)
                .add_metadata("source", &meta.source)
                .build()
        }
        Self {
            sensor: channel(ctx, topics::SENSOR, meta),
            torque: channel(ctx, topics::TORQUE, meta),
            plant_state: channel(ctx, topics::PLANT_STATE, meta),
            telemetry: channel(ctx, topics::TELEMETRY, meta),
            incidents: channel(ctx, topics::INCIDENTS, meta),
            times: LogTimes::default(),
            counts: McapCounts::default(),
            walk: Walk::new(facts),
        }
    }

    /// Unix ns of a monotonic stamp, held monotonic on channel `i`.
    fn log_time(&mut self, i: usize, monotonic_ns: u64) -> PartialMetadata {
        let t = self.times.at(i, self.walk.facts.wall.unix_ns(monotonic_ns));
        self.counts.held_back = self.times.held_back;
        PartialMetadata::with_log_time(t)
    }

    /// Logs one row's messages and incidents.
    pub fn row(&mut self, row: &Row) {
        let mut incidents = Vec::with_capacity(4);
        let stages = self.walk.row(row, |i, t| incidents.push((i, t)));
        let m: Messages = topics::messages(row, &stages, &self.walk.facts);
        self.counts.rows += 1;
        if let Some((t, msg)) = m.sensor {
            let meta = self.log_time(0, t);
            self.sensor.log_with_meta(&msg, meta);
            self.counts.sensor += 1;
        }
        if let Some((t, msg)) = m.torque {
            let meta = self.log_time(1, t);
            self.torque.log_with_meta(&msg, meta);
            self.counts.torque += 1;
        }
        if let Some((t, msg)) = m.plant_state {
            let meta = self.log_time(2, t);
            self.plant_state.log_with_meta(&msg, meta);
            self.counts.plant_state += 1;
        }
        if let Some((t, msg)) = m.telemetry {
            let meta = self.log_time(3, t);
            self.telemetry.log_with_meta(&msg, meta);
            self.counts.telemetry += 1;
        }
        for (i, t) in incidents {
            self.incident(row.seq, i, t);
        }
    }

    /// Logs only a row's incidents (a live server serving every Nth row).
    pub fn incidents_of(&mut self, row: &Row) {
        let mut incidents = Vec::with_capacity(4);
        self.walk.row(row, |i, t| incidents.push((i, t)));
        for (i, t) in incidents {
            self.incident(row.seq, i, t);
        }
    }

    fn incident(&mut self, seq: u64, i: crate::cycle::Incident, t: u64) {
        let meta = self.log_time(4, t);
        self.incidents.log_with_meta(
            &IncidentMsg {
                seq,
                kind: i.kind(),
                cause: i.cause(),
                t_ns: t,
            },
            meta,
        );
        self.counts.incidents += 1;
    }

    /// The episode's end, after the last row.
    pub fn end(&mut self) {
        if let Some((seq, t)) = self.walk.end() {
            self.incident(seq, crate::cycle::Incident::EpisodeEnd, t);
        }
    }
}

/// A file that remembers the first error the SDK's writer met: the SDK
/// logs a sink's errors and goes on, so a full disk would otherwise pass
/// unseen until the end.
struct Watched {
    file: BufWriter<File>,
    error: Arc<Mutex<Option<std::io::Error>>>,
}

impl Watched {
    fn keep<T>(&self, r: std::io::Result<T>) -> std::io::Result<T> {
        if let Err(e) = &r {
            let mut first = self.error.lock().unwrap_or_else(|p| p.into_inner());
            first.get_or_insert_with(|| std::io::Error::new(e.kind(), e.to_string()));
        }
        r
    }
}

impl Write for Watched {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.file.write(buf);
        self.keep(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.file.flush();
        self.keep(r)
    }
}

impl Seek for Watched {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        let r = self.file.seek(pos);
        self.keep(r)
    }
}

/// An MCAP file being written.
pub struct McapOut {
    channels: Channels,
    handle: Option<McapWriterHandle<Watched>>,
    error: Arc<Mutex<Option<std::io::Error>>>,
    path: PathBuf,
    _ctx: Arc<Context>,
}

impl McapOut {
    /// Creates `path` (replacing one that exists), writes the header, the
    /// recording's header as MCAP metadata, and advertises the channels.
    pub fn create(path: &Path, meta: &Meta, facts: Facts) -> Result<Self, ExportError> {
        let file = File::create(path).map_err(|source| ExportError::Output {
            path: path.to_path_buf(),
            source,
        })?;
        Self::on_file(file, path, meta, facts)
    }

    /// The same on `file`, created earlier at `path` (to refuse a path
    /// that cannot be written before anything starts).
    pub fn on_file(
        file: File,
        path: &Path,
        meta: &Meta,
        facts: Facts,
    ) -> Result<Self, ExportError> {
        let error = Arc::new(Mutex::new(None));
        let ctx = Context::new();
        let options = McapWriteOptions::new()
            .library(format!("flexjoint-export {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(foxglove::McapCompression::Lz4));
        let handle = McapWriter::with_options(options)
            .context(&ctx)
            .create(Watched {
                file: BufWriter::with_capacity(1 << 20, file),
                error: error.clone(),
            })
            .map_err(|e| foxglove_failed(path, e))?;
        let channels = Channels::new(&ctx, meta, facts);
        handle
            .write_metadata("recording", header(meta))
            .map_err(|e| foxglove_failed(path, e))?;
        let out = Self {
            channels,
            handle: Some(handle),
            error,
            path: path.to_path_buf(),
            _ctx: ctx,
        };
        out.check()?;
        Ok(out)
    }

    /// Logs a row.
    pub fn push(&mut self, row: &Row) -> Result<(), ExportError> {
        self.channels.row(row);
        self.check()
    }

    /// Finishes the chunk being written and flushes: a reader of the
    /// growing file sees every row pushed so far.
    pub fn flush(&mut self) -> Result<(), ExportError> {
        if let Some(h) = &self.handle {
            h.flush().map_err(|e| self.failed(e))?;
        }
        self.check()
    }

    /// The episode's end, the summary and the footer: only now is the file whole.
    pub fn finish(mut self) -> Result<McapCounts, ExportError> {
        self.channels.end();
        let handle = self.handle.take().expect("finished once");
        let mut watched = handle.close().map_err(|e| self.failed(e))?;
        let flushed = watched.flush();
        self.check()?;
        flushed.map_err(|source| ExportError::Output {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.channels.counts)
    }

    /// The SDK's error, or rather the I/O error under it if the file met one
    /// (the SDK's words for it lose the OS's: "File too large").
    fn failed(&self, e: foxglove::FoxgloveError) -> ExportError {
        self.check()
            .err()
            .unwrap_or_else(|| foxglove_failed(&self.path, e))
    }

    /// The first write error, if the writer met one.
    fn check(&self) -> Result<(), ExportError> {
        let mut first = self.error.lock().unwrap_or_else(|p| p.into_inner());
        match first.take() {
            Some(source) => Err(ExportError::Output {
                path: self.path.clone(),
                source,
            }),
            None => Ok(()),
        }
    }
}

/// The SDK's error for `path`: an I/O error as one, anything else in its words.
fn foxglove_failed(path: &Path, e: foxglove::FoxgloveError) -> ExportError {
    match e {
        foxglove::FoxgloveError::IoError(source) => ExportError::Output {
            path: path.to_path_buf(),
            source,
        },
        other => ExportError::Output {
            path: path.to_path_buf(),
            source: std::io::Error::other(other.to_string()),
        },
    }
}

/// The recording's header as MCAP metadata: who recorded, with which
/// build, the scenario and the spec.
pub(crate) fn header(meta: &Meta) -> std::collections::BTreeMap<String, String> {
    let mut m = std::collections::BTreeMap::new();
    m.insert("source".into(), meta.source.clone());
    m.insert("version".into(), meta.version.clone());
    m.insert("prefix".into(), meta.prefix.clone());
    m.insert("started_utc".into(), meta.started_utc.clone());
    m.insert("started_unix_ns".into(), meta.started_unix_ns.to_string());
    if let Some(mono) = meta.started_monotonic_ns {
        m.insert("started_monotonic_ns".into(), mono.to_string());
    }
    m.insert("rate_hz".into(), meta.rate_hz.to_string());
    if let Some(c) = &meta.git_commit {
        m.insert("git_commit".into(), c.clone());
    }
    if let Some(t) = &meta.scenario_toml {
        m.insert("scenario_toml".into(), t.clone());
    }
    if let Some(t) = &meta.spec_toml {
        m.insert("spec_toml".into(), t.clone());
    }
    m
}
