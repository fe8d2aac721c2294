//! Why a measurement could not be taken.

use std::process::ExitStatus;

use common::channel::{ChannelError, SendFailure};
use common::cli::NotBuilt;

/// A measurement that ended without its figures.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// iceoryx2 refused a node, a service or a port, or a prefix that
    /// makes no service name.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// The echo's binary is not where the workspace build puts it.
    #[error(transparent)]
    NotBuilt(#[from] NotBuilt),
    /// An operating-system call of one step failed.
    #[error("{what}: {source}")]
    Io {
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// A step of a transport's own API failed (its error, as it words it).
    #[error("{what}: {why}")]
    Step { what: &'static str, why: String },
    /// A ping or pong that could not be published: its round would time out
    /// and count as a slow one, so the measurement ends.
    #[error("ping-pong: publishing failed at the {0:?} step")]
    Unsent(SendFailure),
    /// The other side never showed up.
    #[error("{peer} did not connect within {within_s} s")]
    NoPeer { peer: &'static str, within_s: u64 },
    /// The echo got no ping for this long.
    #[error("{0}: no ping for 10 s")]
    NoPing(&'static str),
    /// An answer that belongs to another question.
    #[error("{transport}: pong {got} for ping {sent}")]
    WrongPong {
        transport: &'static str,
        got: u64,
        sent: u64,
    },
    /// The echo process failed.
    #[error("{peer} ended with {status}")]
    EchoEnded { peer: String, status: ExitStatus },
    /// The measuring thread died.
    #[error("{0} thread panicked")]
    Panicked(&'static str),
    /// cyclictest is not installed.
    #[error("cannot run cyclictest: {0} (install it: apt-get install rt-tests)")]
    NoCyclictest(#[source] std::io::Error),
    /// cyclictest ran and failed.
    #[error("cyclictest {args} failed ({status}): {stderr}")]
    Cyclictest {
        args: String,
        status: ExitStatus,
        stderr: String,
    },
    /// cyclictest's output lacks what is read from it.
    #[error("{0}")]
    CyclictestOutput(#[from] crate::cyclictest::OutputError),
}

impl MeasureError {
    pub(crate) fn io(what: &'static str) -> impl FnOnce(std::io::Error) -> Self {
        move |source| Self::Io { what, source }
    }
}
