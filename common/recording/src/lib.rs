//! The binary recording of a loop (`.fjr`): one fixed-size row per cycle
//! ([`row`]) between a header with the configuration, the versions and the
//! episode and a trailer with the counts ([`format`]); and the merge of the
//! loop processes' own per-cycle streams into one ([`merge`]).
//!
//! `bench pair --record` writes one from the processes' spools, so that
//! nothing depends on a subscriber keeping up; `logger-proc --record` writes
//! one from its four subscribers, for a loop with any plant, marking what it
//! lost. `bench replay` feeds the recorded sensor samples to a controller
//! and compares its answers bit for bit (docs/replay.md).
//!
//! Size: 208 bytes a cycle, plus the header (the two TOML files, ~5 kB) and
//! a 40-byte trailer: 0.75 GB an hour at 1 kHz, 7.5 GB an hour at 10 kHz
//! (75 GB for ten hours).
//!
//! ```
//! use flexjoint_recording::{Meta, Recording, Row, Writer};
//!
//! let path = std::env::temp_dir().join(format!("doc-{}.fjr", std::process::id()));
//! let mut w = Writer::create(&path, &Meta::new("doc", "flexjoint", 1000.0)).unwrap();
//! for k in 0..3 {
//!     w.push(&Row::new(k)).unwrap();
//! }
//! w.finish().unwrap();
//! let rec = Recording::open(&path).unwrap();
//! assert_eq!((rec.trailer.rows, rec.meta.rate_hz), (3, 1000.0));
//! assert_eq!(rec.rows().unwrap().count(), 3);
//! # std::fs::remove_file(&path).unwrap();
//! ```

pub mod assemble;
pub mod format;
pub mod merge;
pub mod row;

pub use format::{Meta, Recording, RecordingError, Rows, Trailer, Writer, VERSION};
pub use merge::{merge, MergeError, Merged};
pub use row::{parts, Row, ROW_SIZE};

/// The recording `bench pair --record` leaves in its results folder.
pub const RECORDING: &str = "recording.fjr";
/// The plant's and the controller's spools there, until merged.
pub const PLANT_SPOOL: &str = "plant.fjs";
pub const CONTROLLER_SPOOL: &str = "controller.fjs";

#[cfg(test)]
mod tests;
