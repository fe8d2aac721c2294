//! Why a loop could not be launched, or ended without its summary.

use std::path::PathBuf;

use common::channel::ChannelError;
use common::cli::NotBuilt;
use common::config::ConfigError;
use common::spec::SpecError;
use flexjoint_measure::MeasureError;

/// A loop that could not be launched, or that ended badly. Bad input
/// ([`LaunchError::exit_code`] 2) is refused before any process starts.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The spec is not a loop both processes would run.
    #[error(transparent)]
    Spec(#[from] SpecError),
    /// The scenario is refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The results folder cannot take the run's files.
    #[error("{what} {}: {why}", path.display())]
    Folder {
        /// `--out`, `results folder`.
        what: &'static str,
        path: PathBuf,
        why: FolderProblem,
    },
    /// A loop binary is not built.
    #[error(transparent)]
    NotBuilt(#[from] NotBuilt),
    /// A process or a thread of the launcher could not be started.
    #[error("cannot start {what}: {source}")]
    Start {
        what: String,
        #[source]
        source: std::io::Error,
    },
    /// iceoryx2 refused the launcher's own node or services.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// The logger ended, or did not subscribe, before the loop started.
    #[error("logger-proc {how}: {stderr}")]
    Logger { how: LoggerProblem, stderr: String },
    /// `pingpong(n)`: the ping-pong before the loop failed.
    #[error(transparent)]
    PingPong(#[from] MeasureError),
    /// A process asked for is not part of this run (a logger without one).
    #[error("{0} is not part of this run")]
    NotInRun(&'static str),
    /// A process of the run could not be signalled.
    #[error("cannot signal {what}: {source}")]
    Signal {
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The run ended on SIGINT/SIGTERM, cleanly.
    #[error("stopped by a signal; what the loop recorded up to then is in {}", out.display())]
    Stopped { out: PathBuf },
    /// A process failed, or files were not written.
    #[error("{} (results in {})", joined(problems), out.display())]
    Failed {
        problems: Vec<Problem>,
        out: PathBuf,
    },
}

impl LaunchError {
    /// 2 for bad input, 130 for a stop by a signal, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            LaunchError::Spec(_) | LaunchError::Config(_) | LaunchError::Folder { .. } => 2,
            LaunchError::PingPong(MeasureError::Channel(ChannelError::BadPrefix { .. })) => 2,
            LaunchError::Channel(ChannelError::BadPrefix { .. }) => 2,
            LaunchError::Stopped { .. } => 130,
            _ => 1,
        }
    }
}

/// What is wrong with a results folder.
#[derive(Debug, thiserror::Error)]
pub enum FolderProblem {
    #[error("cannot create the folder: {0}")]
    Create(#[source] std::io::Error),
    #[error("cannot write {name} there: {source}")]
    Write {
        name: &'static str,
        #[source]
        source: std::io::Error,
    },
}

/// How the logger failed to get ready.
#[derive(Debug, thiserror::Error)]
pub enum LoggerProblem {
    #[error("ended with {} before the loop started", crate::describe(.0))]
    Ended(std::process::ExitStatus),
    #[error("did not subscribe within {0} s")]
    NotSubscribed(u64),
}

/// One thing that went wrong in a run that ended.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum Problem {
    /// A process ended with an error (`<name> ended with <status>`).
    #[error("{name} ended with {status}")]
    Ended { name: String, status: String },
    /// Files that should be in the results folder and are not.
    #[error("files not written: {}", .0.join(", "))]
    NotWritten(Vec<String>),
}

/// Why the run's files did not make a summary.
#[derive(Debug, thiserror::Error)]
pub enum SummaryError {
    /// A process's report of another version, or unreadable.
    #[error(transparent)]
    Report(#[from] common::report::DocumentError),
    #[error("{0}: no round_trip latency")]
    NoRoundTrip(&'static str),
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// A file of the launcher's that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct WriteError {
    pub path: PathBuf,
    #[source]
    pub source: std::io::Error,
}

impl WriteError {
    pub(crate) fn at(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self + '_ {
        move |source| Self {
            path: path.to_path_buf(),
            source,
        }
    }
}

fn joined(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(Problem::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}
