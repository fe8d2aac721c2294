//! The loop as a ROS 2 bag: rosbag2's default storage (MCAP with the
//! `ros2` profile: schemas in `ros2msg`, messages in CDR, each channel's
//! offered QoS and type hash in its metadata) in a folder with its
//! `metadata.yaml`, which `ros2 bag info`/`play` (Humble's MCAP plugin
//! and Jazzy's default), rosbags and the MCAP project's ROS 2 decoder
//! read as they are. docs/viewers.md lists the topics.
//!
//! [`BagOut`] takes rows as they come: `bench export --rosbag2` a whole
//! recording into `DIR.partial`, renamed to `DIR` once whole;
//! `logger-proc --rosbag2` the loop's rows live, into `DIR` itself,
//! finishing a chunk every second, `metadata.yaml` at the end. A bag whose
//! writer was killed reads up to its last whole chunk; [`reindex`] makes
//! it whole.

pub mod interfaces;
pub mod messages;
pub mod metadata;
mod records;
mod reindex;
pub mod topics;
mod writer;

pub use reindex::{reindex, Reindexed, ReindexedFile};
pub use writer::{storage_name, BagCounts, BagOut, CHUNK_BYTES};
