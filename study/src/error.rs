//! Why a study was refused or could not finish. The options are named as
//! bench's flags name them (`--samples`, `--gains b-root`), so that a
//! refusal says what to change.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use flexjoint_control::config::ConfigError;

/// A study refused before any run (bad input, [`StudyError::exit_code`]
/// 2), or one that could not finish (1).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// One option's value.
    #[error("{option} {value}: {must}")]
    Option {
        option: &'static str,
        value: String,
        must: Cow<'static, str>,
    },
    /// Options together, an axis, a gain, or a point that makes no plant.
    #[error("{what}: {why}")]
    Input { what: String, why: String },
    /// The base, or the tuned configuration read back, refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The worker threads could not be started.
    #[error("cannot start the worker threads: {0}")]
    Threads(String),
    /// A file of the study's could not be written, moved or removed.
    #[error("cannot {what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// `runs.csv` could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    /// A worst case's configuration could not be made again.
    #[error("a worst case's configuration: point {index}: {source}")]
    WorstCase {
        index: u64,
        #[source]
        source: ConfigError,
    },
    /// The optimiser failed, in its words.
    #[error("Nelder-Mead: {0}")]
    Search(String),
    /// A tool a study runs (callgrind) failed or is missing.
    #[error("{what}: {why}")]
    Tool { what: String, why: String },
}

impl StudyError {
    /// 2 for input refused before any run, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            StudyError::Option { .. } | StudyError::Input { .. } | StudyError::Config(_) => 2,
            _ => 1,
        }
    }

    pub(crate) fn option(
        option: &'static str,
        value: impl std::fmt::Display,
        must: impl Into<Cow<'static, str>>,
    ) -> Self {
        StudyError::Option {
            option,
            value: value.to_string(),
            must: must.into(),
        }
    }

    pub(crate) fn input(what: impl Into<String>, why: impl Into<String>) -> Self {
        StudyError::Input {
            what: what.into(),
            why: why.into(),
        }
    }

    pub(crate) fn io(what: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| StudyError::Io { what, path, source }
    }
}
