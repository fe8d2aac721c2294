//! `bench reindex BAG`: a bag made whole, as `ros2 bag reindex` does for
//! rosbag2's own. A live bag whose writer was killed has a storage file
//! cut short (no summary, no footer: MCAP's streaming readers read it to
//! its last whole chunk) and no `metadata.yaml` (written at the end).
//! Each file is read up to its last whole record; a cut one is written
//! again whole from what it holds (through `FILE.partial`, renamed over
//! it); then `metadata.yaml` is written from what the files hold.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata, Record};
use mcap::{WriteOptions, Writer};
use serde::{Deserialize, Serialize};

use super::metadata::{BagMetadata, FileInfo, TopicInfo};
use super::records::{whole_prefix, Records, MAGIC};
use super::writer::{custom_data_of, mcap_failed, write_metadata, CHUNK_BYTES};
use crate::ExportError;

/// What reindexing did to one storage file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReindexedFile {
    pub path: PathBuf,
    /// It had its summary and footer already.
    pub whole: bool,
    pub messages: u64,
    /// Bytes after its last whole record, left out (0 for a whole file).
    pub dropped_bytes: u64,
}

/// What `reindex` found and wrote.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Reindexed {
    pub files: Vec<ReindexedFile>,
    /// Messages by topic, over every file.
    pub messages: BTreeMap<String, u64>,
}

/// One storage file as read.
struct Read<'a> {
    whole: bool,
    library: String,
    schemas: Vec<(u16, String, String, Cow<'a, [u8]>)>,
    channels: Vec<mcap::records::Channel>,
    metadata: Vec<Metadata>,
    messages: Vec<(MessageHeader, Cow<'a, [u8]>)>,
    /// Where the last whole record ended.
    good_to: u64,
}

/// Makes the bag in `dir` whole and writes its `metadata.yaml`.
pub fn reindex(dir: &Path) -> Result<Reindexed, ExportError> {
    let refuse = |why: String| ExportError::Bag {
        path: dir.to_path_buf(),
        why,
    };
    let entries = std::fs::read_dir(dir).map_err(|e| refuse(format!("cannot list it: {e}")))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(refuse("it holds no .mcap storage file".into()));
    }
    let mut data = Vec::with_capacity(files.len());
    for path in &files {
        let bytes = std::fs::read(path).map_err(|source| ExportError::Output {
            path: path.clone(),
            source,
        })?;
        data.push(bytes);
    }
    let mut read = Vec::with_capacity(files.len());
    for (path, bytes) in files.iter().zip(&data) {
        read.push(read_file(path, bytes)?);
    }
    let metadata = metadata_of(&files, &read);
    let mut out = Vec::new();
    for ((path, bytes), r) in files.iter().zip(&data).zip(&read) {
        if !r.whole {
            rewrite(path, r, &metadata)?;
        }
        out.push(ReindexedFile {
            path: path.clone(),
            whole: r.whole,
            messages: r.messages.len() as u64,
            dropped_bytes: bytes.len() as u64 - r.good_to,
        });
    }
    write_metadata(dir, &metadata)?;
    Ok(Reindexed {
        files: out,
        messages: metadata
            .topics
            .iter()
            .map(|t| (t.name.clone(), t.message_count))
            .collect(),
    })
}

/// Every whole record of `bytes`, chunks unpacked; a file whose records
/// all read, summary and footer included, and that ends in the magic is
/// whole.
fn read_file<'a>(path: &Path, bytes: &'a [u8]) -> Result<Read<'a>, ExportError> {
    let refuse = |why: String| ExportError::Bag {
        path: path.to_path_buf(),
        why,
    };
    let mut r = Read {
        whole: false,
        library: String::new(),
        schemas: Vec::new(),
        channels: Vec::new(),
        metadata: Vec::new(),
        messages: Vec::new(),
        good_to: 0,
    };
    let mut footer = false;
    for rec in Records::new(bytes) {
        let Ok(rec) = rec else { break };
        match rec {
            Record::Header(h) => {
                if h.profile != "ros2" {
                    return Err(refuse(format!(
                        "its profile is `{}`, not rosbag2's `ros2`",
                        h.profile
                    )));
                }
                r.library = h.library;
            }
            Record::Schema { header, data } if !r.schemas.iter().any(|s| s.0 == header.id) => {
                r.schemas
                    .push((header.id, header.name, header.encoding, data));
            }
            Record::Channel(c) if !r.channels.iter().any(|k| k.id == c.id) => r.channels.push(c),
            Record::Message { header, data } => r.messages.push((header, data)),
            Record::Metadata(m) if m.name != "rosbag2" => r.metadata.push(m),
            Record::Footer(_) => {
                footer = true;
                break;
            }
            _ => {}
        }
    }
    if r.library.is_empty() {
        return Err(refuse("it has no MCAP header".into()));
    }
    // A cut file ends at its last whole chunk, which the message count
    // stands for (the reader does not say where it stopped).
    r.whole = footer && bytes.ends_with(MAGIC);
    r.good_to = if r.whole {
        bytes.len() as u64
    } else {
        whole_prefix(bytes)
    };
    Ok(r)
}

/// metadata.yaml of the files read: topics by name (type, QoS and hash
/// from their channels), counts and spans from their messages.
fn metadata_of(files: &[PathBuf], read: &[Read]) -> BagMetadata {
    let mut topics: Vec<TopicInfo> = Vec::new();
    let mut out_files = Vec::new();
    let mut custom = BTreeMap::new();
    for (path, r) in files.iter().zip(read) {
        let (mut first, mut last) = (u64::MAX, 0);
        for (h, _) in &r.messages {
            first = first.min(h.log_time);
            last = last.max(h.log_time);
        }
        let n = r.messages.len() as u64;
        out_files.push(FileInfo {
            path: path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            starting_ns: if n > 0 { first } else { 0 },
            duration_ns: if n > 0 { last - first } else { 0 },
            message_count: n,
        });
        for c in &r.channels {
            let count = r
                .messages
                .iter()
                .filter(|(h, _)| h.channel_id == c.id)
                .count() as u64;
            let ty = r
                .schemas
                .iter()
                .find(|s| s.0 == c.schema_id)
                .map_or(String::new(), |s| s.1.clone());
            match topics.iter_mut().find(|t| t.name == c.topic) {
                Some(t) => t.message_count += count,
                None => topics.push(TopicInfo {
                    name: c.topic.clone(),
                    ty,
                    offered_qos_profiles: c
                        .metadata
                        .get("offered_qos_profiles")
                        .cloned()
                        .unwrap_or_default(),
                    type_description_hash: c
                        .metadata
                        .get("topic_type_hash")
                        .cloned()
                        .unwrap_or_default(),
                    message_count: count,
                }),
            }
        }
        if let Some(m) = r.metadata.iter().find(|m| m.name == "recording") {
            custom = custom_data_of(&m.metadata);
        }
    }
    BagMetadata {
        topics,
        files: out_files,
        custom_data: custom,
    }
}

/// `r` written whole over `path` (through `path.partial`).
fn rewrite(path: &Path, r: &Read, metadata: &BagMetadata) -> Result<(), ExportError> {
    let partial = crate::partial_path(path);
    let failed = |e| mcap_failed(&partial, e);
    let file = std::fs::File::create(&partial).map_err(|source| ExportError::Output {
        path: partial.clone(),
        source,
    })?;
    let mut w: Writer<_> = WriteOptions::new()
        .profile("ros2")
        .library(r.library.clone())
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(CHUNK_BYTES))
        .create(std::io::BufWriter::new(file))
        .map_err(failed)?;
    let done = (|| {
        for m in &r.metadata {
            w.write_metadata(m)?;
        }
        for (id, name, encoding, data) in &r.schemas {
            w.add_schema_with_id(*id, name, encoding, data)?;
        }
        for c in &r.channels {
            w.add_channel_with_id(
                c.id,
                c.schema_id,
                &c.topic,
                &c.message_encoding,
                &c.metadata,
            )?;
        }
        for (h, data) in &r.messages {
            w.write_to_known_channel(h, data)?;
        }
        w.write_metadata(&Metadata {
            name: "rosbag2".into(),
            metadata: BTreeMap::from([("serialized_metadata".to_string(), metadata.serialized())]),
        })?;
        w.finish()?;
        Ok(())
    })()
    .map_err(failed)
    .and_then(|()| {
        use std::io::Write;
        w.into_inner()
            .flush()
            .map_err(|source| ExportError::Output {
                path: partial.clone(),
                source,
            })
    })
    .and_then(|()| {
        std::fs::rename(&partial, path).map_err(|source| ExportError::Output {
            path: path.to_path_buf(),
            source,
        })
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    done
}
