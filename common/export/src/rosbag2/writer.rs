//! [`BagOut`]: a bag being written, row by row, into `<dir>/<name>_0.mcap`
//! (rosbag2's name for a bag's first file), with `metadata.yaml` beside
//! it once whole.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::{McapError, WriteOptions, Writer};
use serde::{Deserialize, Serialize};

use flexjoint_recording::{Meta, Row};

use super::interfaces::{schema, type_hash};
use super::messages::encode;
use super::metadata::{BagMetadata, FileInfo, TopicInfo};
use super::topics::{self, Sink, OFFERED_QOS, TOPICS};
use crate::facts::{Facts, WallClock};
use crate::walk::{LogTimes, Walk};
use crate::ExportError;

/// Chunks of at most this many bytes before compression, rosbag2's own
/// size: what the writer holds in memory, and what a cut file loses at most.
pub const CHUNK_BYTES: u64 = 768 * 1024;

/// What a bag holds.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct BagCounts {
    pub rows: u64,
    /// Messages by topic.
    pub messages: BTreeMap<String, u64>,
    /// Messages logged at their channel's last log time to keep it
    /// monotonic (as [`crate::McapCounts::held_back`]).
    pub held_back: u64,
}

/// The storage file's name in a bag named `name`.
pub fn storage_name(name: &str) -> String {
    format!("{name}_0.mcap")
}

/// A bag being written.
pub struct BagOut {
    out: Out,
    dir: PathBuf,
    name: String,
    walk: Walk,
    custom_data: BTreeMap<String, String>,
    rows: u64,
}

/// The storage file and what has gone into it.
struct Out {
    writer: Writer<BufWriter<File>>,
    path: PathBuf,
    channels: [u16; TOPICS.len()],
    wall: WallClock,
    times: LogTimes<{ TOPICS.len() }>,
    /// Per topic: messages, first and last log time.
    stats: [(u64, u64, u64); TOPICS.len()],
    /// One buffer serialises every message.
    buf: Vec<u8>,
    /// The first failure; nothing is written after it.
    failed: Option<ExportError>,
}

impl BagOut {
    /// Creates `<dir>/<name>_0.mcap` (`dir` must exist) with the `ros2`
    /// profile, the recording's header as the `recording` metadata (as in
    /// the Foxglove export), a schema per type and a channel per topic.
    pub fn create(dir: &Path, name: &str, meta: &Meta, facts: Facts) -> Result<Self, ExportError> {
        let path = dir.join(storage_name(name));
        let file = File::create(&path).map_err(|source| ExportError::Output {
            path: path.clone(),
            source,
        })?;
        let options = WriteOptions::new()
            .profile("ros2")
            .library(format!("flexjoint-export {}", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Lz4))
            .chunk_size(Some(CHUNK_BYTES));
        let failed = |e| mcap_failed(&path, e);
        let mut writer = options
            .create(BufWriter::with_capacity(1 << 20, file))
            .map_err(failed)?;
        writer
            .write_metadata(&Metadata {
                name: "recording".into(),
                metadata: crate::mcap::header(meta),
            })
            .map_err(failed)?;
        let mut channels = [0; TOPICS.len()];
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for (i, t) in TOPICS.iter().enumerate() {
            let text = schema(&t.ty).map_err(|e| invalid(&path, e))?;
            let id = match schemas.get(t.ty.name) {
                Some(id) => *id,
                None => {
                    let id = writer
                        .add_schema(t.ty.name, "ros2msg", text.as_bytes())
                        .map_err(failed)?;
                    schemas.insert(t.ty.name, id);
                    id
                }
            };
            let hash = type_hash(&t.ty).map_err(|e| invalid(&path, e))?;
            let metadata = BTreeMap::from([
                ("offered_qos_profiles".to_string(), OFFERED_QOS.to_string()),
                ("topic_type_hash".to_string(), hash),
            ]);
            channels[i] = writer
                .add_channel(id, t.name, "cdr", &metadata)
                .map_err(failed)?;
        }
        Ok(Self {
            out: Out {
                writer,
                path,
                channels,
                wall: facts.wall,
                times: LogTimes::default(),
                stats: [(0, u64::MAX, 0); TOPICS.len()],
                buf: Vec::with_capacity(512),
                failed: None,
            },
            dir: dir.to_path_buf(),
            name: name.to_string(),
            walk: Walk::new(facts),
            custom_data: custom_data_of(&crate::mcap::header(meta)),
            rows: 0,
        })
    }

    /// The storage file.
    pub fn path(&self) -> &Path {
        &self.out.path
    }

    /// Logs a row's messages.
    pub fn push(&mut self, row: &Row) -> Result<(), ExportError> {
        let mut incidents = Vec::with_capacity(4);
        let stages = self.walk.row(row, |i, t| incidents.push((i, t)));
        topics::row(row, &stages, &self.walk.facts, &incidents, &mut self.out);
        self.rows += 1;
        self.out.check()
    }

    /// Ends the chunk being written and flushes it: a reader of the
    /// growing file sees every row pushed so far.
    pub fn flush(&mut self) -> Result<(), ExportError> {
        let out = &mut self.out;
        if out.failed.is_none() {
            if let Err(e) = out.writer.flush() {
                out.failed = Some(mcap_failed(&out.path, e));
            }
        }
        out.check()
    }

    /// The episode's end, the `rosbag2` metadata record, the summary and
    /// footer, then `metadata.yaml` (written beside and renamed): only now
    /// is the bag whole.
    pub fn finish(mut self) -> Result<BagCounts, ExportError> {
        if let Some((seq, t)) = self.walk.end() {
            let facts = &self.walk.facts;
            let end = super::messages::Incident {
                header: super::messages::Header::at(facts.wall.unix_ns(t)),
                seq,
                kind: crate::cycle::Incident::EpisodeEnd.kind(),
                cause: "",
            };
            self.out.put(topics::INCIDENTS, t, &end);
        }
        self.out.check()?;
        let metadata = self.metadata();
        let path = self.out.path.clone();
        let failed = |e| mcap_failed(&path, e);
        self.out
            .writer
            .write_metadata(&Metadata {
                name: "rosbag2".into(),
                metadata: BTreeMap::from([(
                    "serialized_metadata".to_string(),
                    metadata.serialized(),
                )]),
            })
            .map_err(failed)?;
        self.out.writer.finish().map_err(failed)?;
        let mut file = self.out.writer.into_inner();
        file.flush().map_err(|source| ExportError::Output {
            path: path.clone(),
            source,
        })?;
        write_metadata(&self.dir, &metadata)?;
        Ok(BagCounts {
            rows: self.rows,
            messages: TOPICS
                .iter()
                .zip(&self.out.stats)
                .map(|(t, s)| (t.name.to_string(), s.0))
                .collect(),
            held_back: self.out.times.held_back,
        })
    }

    /// metadata.yaml of what is written so far.
    fn metadata(&self) -> BagMetadata {
        let (mut first, mut last, mut count) = (u64::MAX, 0, 0);
        for s in self.out.stats.iter().filter(|s| s.0 > 0) {
            first = first.min(s.1);
            last = last.max(s.2);
            count += s.0;
        }
        BagMetadata {
            topics: TOPICS
                .iter()
                .zip(&self.out.stats)
                .map(|(t, s)| TopicInfo {
                    name: t.name.into(),
                    ty: t.ty.name.into(),
                    offered_qos_profiles: OFFERED_QOS.into(),
                    type_description_hash: type_hash(&t.ty).unwrap_or_default(),
                    message_count: s.0,
                })
                .collect(),
            files: vec![FileInfo {
                path: storage_name(&self.name),
                starting_ns: if count > 0 { first } else { 0 },
                duration_ns: last.saturating_sub(if count > 0 { first } else { 0 }),
                message_count: count,
            }],
            custom_data: self.custom_data.clone(),
        }
    }
}

impl Out {
    fn check(&mut self) -> Result<(), ExportError> {
        match self.failed.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Sink for Out {
    fn put<T: Serialize>(&mut self, topic: usize, monotonic_ns: u64, msg: &T) {
        if self.failed.is_some() {
            return;
        }
        if let Err(e) = encode(msg, &mut self.buf) {
            self.failed = Some(invalid(&self.path, e));
            return;
        }
        let t = self.times.at(topic, self.wall.unix_ns(monotonic_ns));
        let s = &mut self.stats[topic];
        let header = MessageHeader {
            channel_id: self.channels[topic],
            sequence: s.0 as u32,
            log_time: t,
            publish_time: t,
        };
        s.0 += 1;
        s.1 = s.1.min(t);
        s.2 = s.2.max(t);
        if let Err(e) = self.writer.write_to_known_channel(&header, &self.buf) {
            self.failed = Some(mcap_failed(&self.path, e));
        }
    }
}

/// Writes `dir/metadata.yaml` through `metadata.yaml.partial`, renamed once whole.
pub fn write_metadata(dir: &Path, metadata: &BagMetadata) -> Result<(), ExportError> {
    let path = dir.join("metadata.yaml");
    let partial = crate::partial_path(&path);
    let out = |source| ExportError::Output {
        path: path.clone(),
        source,
    };
    std::fs::write(&partial, metadata.to_yaml()).map_err(out)?;
    std::fs::rename(&partial, &path).map_err(out)
}

/// The recording's header (as the `recording` metadata holds it) in
/// `custom_data`: which loop, from which recorder and build.
pub(crate) fn custom_data_of(recording: &BTreeMap<String, String>) -> BTreeMap<String, String> {
    ["prefix", "source", "version", "rate_hz", "git_commit"]
        .into_iter()
        .filter_map(|k| {
            recording
                .get(k)
                .map(|v| (format!("flexjoint.{k}"), v.clone()))
        })
        .collect()
}

/// The MCAP writer's error for `path`: an I/O error as one (so that a
/// full disk says "No space left on device"), anything else in its words.
pub(crate) fn mcap_failed(path: &Path, e: McapError) -> ExportError {
    match e {
        McapError::Io(source) => ExportError::Output {
            path: path.to_path_buf(),
            source,
        },
        other => invalid(path, other),
    }
}

fn invalid(path: &Path, e: impl std::fmt::Display) -> ExportError {
    ExportError::Output {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}
