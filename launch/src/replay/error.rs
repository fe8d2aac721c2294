//! Why a recording could not be replayed.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use common::channel::ChannelError;
use common::cli::NotBuilt;
use common::config::ConfigError;
use flexjoint_recording::RecordingError;

use crate::LaunchError;

/// A replay that could not start or could not go on. Bad input
/// ([`ReplayError::exit_code`] 2) is refused before any sample is sent.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording could not be read, or is not one this build reads.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// It does not start at seq 0: the controller's state before is unknown.
    #[error("{}: it starts at seq {first_seq} (the recorder joined a running loop): the controller's state before it is unknown, nothing can be replayed", .path.display())]
    JoinedLate { path: PathBuf, first_seq: u64 },
    /// The replayed scenario is refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A recorded sample's time is not its seq's at the replayed rate.
    #[error("seq {seq}: sim_time {sim_time} s is not seq × T at the replayed rate")]
    SimTime { seq: u64, sim_time: f64 },
    /// A file or folder of the replay could not be created or written.
    #[error("cannot {what} {}: {source}", .path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// controller-proc is not built.
    #[error(transparent)]
    NotBuilt(#[from] NotBuilt),
    /// iceoryx2 refused the replay's node, services or ports.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// controller-proc could not be started.
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// A sample could not be published.
    #[error("cannot publish a sample: seq {seq}: {why}")]
    Publish { seq: u64, why: String },
    /// controller-proc failed: what went wrong and what it said.
    #[error("controller-proc: {what}; its stderr:\n{stderr}")]
    Controller {
        what: Cow<'static, str>,
        stderr: String,
    },
}

impl ReplayError {
    /// 2 for a recording or a scenario refused as what it is, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReplayError::Recording(RecordingError::Read { .. } | RecordingError::Write { .. }) => 1,
            ReplayError::Recording(_) | ReplayError::JoinedLate { .. } => 2,
            ReplayError::Config(_) | ReplayError::SimTime { .. } => 2,
            ReplayError::Channel(ChannelError::BadPrefix { .. }) => 2,
            ReplayError::Launch(e) => e.exit_code(),
            _ => 1,
        }
    }

    pub(crate) fn io<'p>(
        what: &'static str,
        path: &'p Path,
    ) -> impl FnOnce(std::io::Error) -> Self + 'p {
        move |source| ReplayError::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }
}
