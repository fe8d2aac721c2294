//! What can go wrong, one type per operation; [`Failure`] is what ends the
//! process early, with its exit code.

use std::io;
use std::path::PathBuf;

use common::channel::ChannelError;

/// A command line that cannot run.
#[derive(Debug, thiserror::Error)]
pub enum ArgsError {
    #[error("{flag} {value}: must be a positive number")]
    NotPositive { flag: &'static str, value: f64 },
    #[error(transparent)]
    Prefix(#[from] ChannelError),
    #[error("--config is kept in a recording: give it with --record, --mcap or --rosbag2")]
    ConfigAlone,
    #[error("{flag} {}: cannot create the folder {}: {source}", file.display(), dir.display())]
    NoFolder {
        flag: &'static str,
        file: PathBuf,
        dir: PathBuf,
        source: io::Error,
    },
}

/// The CSV could not be created, or a row not written.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("cannot create {}: {source}", path.display())]
    Create { path: PathBuf, source: io::Error },
    #[error("cannot write {}: {source}", path.display())]
    Write { path: PathBuf, source: io::Error },
}

/// The counts could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}", path.display())]
pub struct JsonError {
    pub path: PathBuf,
    pub source: io::Error,
}

/// The recording could not go on.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(
        "no plant publishes on '{service}' after {waited} s (start the loop with --prefix {prefix})"
    )]
    NoLoop {
        service: String,
        waited: f64,
        prefix: String,
    },
    #[error("receive failed: {0}")]
    Receive(#[from] ChannelError),
}

/// What ends logger-proc before it has recorded anything to report.
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    #[error(transparent)]
    Args(#[from] ArgsError),
    #[error(transparent)]
    Csv(#[from] CsvError),
    /// Opening the loop's services.
    #[error(transparent)]
    Open(#[from] ChannelError),
    #[error(transparent)]
    Run(#[from] RunError),
    #[error(transparent)]
    Record(#[from] crate::fjr::FjrError),
}

impl Failure {
    /// 2 for input refused before anything was opened, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Args(_) | Self::Csv(CsvError::Create { .. }) | Self::Record(_) => 2,
            Self::Csv(CsvError::Write { .. }) | Self::Open(_) | Self::Run(_) => 1,
        }
    }
}
