//! The error that ends a command, and its exit code.

use std::path::{Path, PathBuf};

use common::channel::ChannelError;
use common::config::ConfigError;
use common::spec::SpecError;

/// An error that ends a command: bad input (exit 2), a failed run (exit 1)
/// or a stop asked for by a signal (exit 130).
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// A flag or a value refused before anything starts.
    #[error("{0}")]
    Usage(String),
    /// A scenario refused (`--config`, a parameter flag).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A loop spec refused (`--spec`, or the flags it is made of).
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// A file that could not be created, written or read.
    #[error("cannot {what} {}: {source}", .path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// iceoryx2 refused a node, a service or a port.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// A measurement ended without its figures.
    #[error(transparent)]
    Measure(#[from] flexjoint_measure::MeasureError),
    /// A loop that could not be launched, or that failed.
    #[error(transparent)]
    Launch(#[from] flexjoint_launch::LaunchError),
    /// A loop that ran and left no summary.
    #[error("no summary: {0}")]
    NoSummary(#[from] flexjoint_launch::SummaryError),
    /// The run failed: a process, a measurement, a picture.
    #[error("{0}")]
    Run(String),
    /// Ended early by SIGINT/SIGTERM, cleanly.
    #[error("{0}")]
    Stopped(String),
    /// The command ran and its answer is "different" (`bench replay`).
    #[error("{0}")]
    Differs(String),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Usage(_) | Failure::Config(_) | Failure::Spec(_) => 2,
            Failure::Measure(flexjoint_measure::MeasureError::Prefix { .. }) => 2,
            Failure::Launch(e) => e.exit_code(),
            Failure::Io { .. }
            | Failure::Channel(_)
            | Failure::Measure(_)
            | Failure::NoSummary(_)
            | Failure::Run(_)
            | Failure::Differs(_) => 1,
            Failure::Stopped(_) => 130,
        }
    }

    /// iceoryx2 could not list its `what` (services, nodes).
    pub fn iceoryx2_list(what: &str, e: impl std::fmt::Debug) -> Self {
        Failure::Run(format!(
            "cannot list the iceoryx2 {what} under {}: {e:?}",
            common::channel::config().global.root_path()
        ))
    }

    /// `cannot <what> <path>: <OS error>`.
    pub fn io(what: &'static str, path: &Path, source: std::io::Error) -> Self {
        Failure::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }
}
