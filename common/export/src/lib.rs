//! `flexjoint-export`: a loop's cycles in the viewers robotics engineers
//! already run. [`mcap`] writes the five channels of [`topics`] (one per
//! service of the wire contract, and the incidents) with the Foxglove
//! SDK's MCAP writer, from a recording or live; [`perfetto`] writes a
//! timeline of both processes, slice by slice on CLOCK_MONOTONIC, with
//! each miss named by its cause. Both read a row through [`cycle`], so the
//! two agree on when each stage happened. docs/viewers.md says what each
//! format holds and what a user sees.
//!
//! ```no_run
//! use flexjoint_recording::Recording;
//!
//! let rec = Recording::open("runs/pair-x/recording.fjr".as_ref())?;
//! let counts = flexjoint_export::to_mcap(&rec, "run.mcap".as_ref())?;
//! println!("{} plant-state messages", counts.plant_state);
//! flexjoint_export::to_perfetto(&rec, "run.perfetto-trace".as_ref())?;
//! # Ok::<(), flexjoint_export::ExportError>(())
//! ```

pub mod cycle;
pub mod facts;
#[cfg(feature = "websocket")]
pub mod live;
pub mod mcap;
pub mod perfetto;
pub mod rosbag2;
pub mod topics;
pub mod walk;

use std::path::{Path, PathBuf};

use flexjoint_recording::{Recording, RecordingError, Row};

pub use facts::{Facts, WallClock};
#[cfg(feature = "websocket")]
pub use live::{ClientServed, LiveServed, LiveServer};
pub use mcap::{McapCounts, McapOut};
pub use perfetto::{TraceCounts, TraceOut};
pub use rosbag2::{BagCounts, BagOut};

/// Why an export failed; each names its file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The recording was refused (cut, foreign, newer) or could not be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The live server could not listen (a port in use, an address not here).
    #[error("cannot serve on {addr}: {source}")]
    Serve {
        addr: String,
        #[source]
        source: std::io::Error,
    },
    /// A folder that is not a bag this project can read or make whole.
    #[error("{}: not a rosbag2 bag of MCAP storage: {why}", .path.display())]
    Bag { path: PathBuf, why: String },
    /// A bag's folder that exists already and is not empty (rosbag2
    /// refuses to record into one too).
    #[error("{}: the bag's folder exists and is not empty: give a new one", .path.display())]
    BagExists { path: PathBuf },
    /// The output could not be created or written (a missing folder, no
    /// permission, a full disk); nothing is left under its name.
    #[error("cannot write {}: {source}", .path.display())]
    Output {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl ExportError {
    /// Refused as given (exit 2): a recording that is not a whole one, an
    /// output that cannot be written; 1 for a recording that could not be read.
    pub fn is_refusal(&self) -> bool {
        !matches!(self, ExportError::Recording(RecordingError::Read { .. }))
    }
}

/// The recording's facts, anchored on its first row.
pub fn facts_of(rec: &Recording) -> Result<Facts, ExportError> {
    let first = rec.rows()?.next().transpose()?.map(|r| r.t_sample_ns);
    Ok(Facts::of(&rec.meta, first))
}

/// `rec` as MCAP at `out`: written to `out.partial`, renamed once whole.
pub fn to_mcap(rec: &Recording, out: &Path) -> Result<McapCounts, ExportError> {
    let facts = facts_of(rec)?;
    whole(out, |partial| {
        let mut m = McapOut::create(partial, &rec.meta, facts)?;
        each_row(rec, |r| m.push(r))?;
        m.finish()
    })
}

/// `rec` as a rosbag2 bag in the folder `out`: written into
/// `out.partial/`, renamed once whole (`metadata.yaml` included).
pub fn to_rosbag2(rec: &Recording, out: &Path) -> Result<BagCounts, ExportError> {
    let facts = facts_of(rec)?;
    let name = bag_name(out)?;
    let partial = partial_path(out);
    let done = (|| {
        if out.exists() && !empty_dir(out) {
            return Err(ExportError::BagExists {
                path: out.to_path_buf(),
            });
        }
        let _ = std::fs::remove_dir_all(&partial);
        std::fs::create_dir_all(&partial).map_err(|source| ExportError::Output {
            path: partial.clone(),
            source,
        })?;
        let mut bag = BagOut::create(&partial, &name, &rec.meta, facts)?;
        each_row(rec, |r| bag.push(r))?;
        let counts = bag.finish()?;
        if out.exists() {
            let _ = std::fs::remove_dir(out);
        }
        std::fs::rename(&partial, out).map_err(|source| ExportError::Output {
            path: out.to_path_buf(),
            source,
        })?;
        Ok(counts)
    })();
    if done.is_err() {
        let _ = std::fs::remove_dir_all(&partial);
    }
    done
}

/// A bag's name: its folder's (rosbag2 names the storage file after it).
pub fn bag_name(dir: &Path) -> Result<String, ExportError> {
    dir.file_name()
        .and_then(|n| n.to_str())
        .filter(|n| !n.is_empty())
        .map(str::to_string)
        .ok_or_else(|| ExportError::Bag {
            path: dir.to_path_buf(),
            why: "a bag is a folder with a UTF-8 name".into(),
        })
}

/// A folder that exists and holds nothing.
pub fn empty_dir(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_none())
}

/// `rec` as a Perfetto trace at `out`: written to `out.partial`, renamed once whole.
pub fn to_perfetto(rec: &Recording, out: &Path) -> Result<TraceCounts, ExportError> {
    let facts = facts_of(rec)?;
    whole(out, |partial| {
        let mut t = TraceOut::create(partial, facts)?;
        each_row(rec, |r| t.push(r))?;
        t.finish()
    })
}

fn each_row(
    rec: &Recording,
    mut f: impl FnMut(&Row) -> Result<(), ExportError>,
) -> Result<(), ExportError> {
    for row in rec.rows()? {
        f(&row?)?;
    }
    Ok(())
}

/// `<out>.partial`, the name a file has until it is whole.
pub fn partial_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    out.with_file_name(name)
}

/// Writes through `write` into the partial file, then renames it to
/// `out`; on any error removes it, so no file under `out` looks whole.
fn whole<T>(
    out: &Path,
    write: impl FnOnce(&Path) -> Result<T, ExportError>,
) -> Result<T, ExportError> {
    let partial = partial_path(out);
    let done = write(&partial).and_then(|t| {
        std::fs::rename(&partial, out)
            .map(|()| t)
            .map_err(|source| ExportError::Output {
                path: out.to_path_buf(),
                source,
            })
    });
    if done.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    done
}
