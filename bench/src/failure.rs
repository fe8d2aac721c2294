//! The error that ends a command, and its exit code. Each variant says what
//! went wrong in the domain's terms (the flag, the file, the process); the
//! texts the tests check (`tests/tests/bad_input.rs`) are the same as
//! before the variants were typed.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::process::ExitStatus;

use common::channel::ChannelError;
use common::cli::NotBuilt;
use common::config::ConfigError;
use common::report::DocumentError;
use common::spec::SpecError;

/// An error that ends a command: bad input (exit 2), a failed run (exit 1)
/// or a stop asked for by a signal (exit 130).
#[derive(Debug, thiserror::Error)]
pub enum Failure {
    /// A flag whose value is refused before anything starts.
    #[error("{flag} {value}: {must}")]
    Flag {
        flag: Cow<'static, str>,
        value: String,
        must: Cow<'static, str>,
    },
    /// An input other than one flag's value (a recording, flags together, a
    /// sampled point) refused before anything starts.
    #[error("{what}: {why}")]
    Input { what: String, why: String },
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
    /// A file of records (CSV) that could not be read back.
    #[error(transparent)]
    Records(#[from] common::report::RecordsError),
    /// A CSV of bench's own that could not be written.
    #[error("cannot write {}: {source}", .path.display())]
    Csv {
        path: PathBuf,
        #[source]
        source: csv::Error,
    },
    /// cyclictest's output (or bench jitter's in its format) lacks what is
    /// read from it.
    #[error("{}: {source}", .path.display())]
    CyclictestOutput {
        path: PathBuf,
        #[source]
        source: flexjoint_measure::cyclictest::OutputError,
    },
    /// A recording that could not be read.
    #[error(transparent)]
    Recording(flexjoint_recording::RecordingError),
    /// A recording refused as what it is (not one, another version, cut).
    #[error(transparent)]
    RecordingRefused(flexjoint_recording::RecordingError),
    /// A recording that could not be exported, or an output that could not
    /// be written.
    #[error(transparent)]
    Export(#[from] flexjoint_export::ExportError),
    /// A JSON document of another kind or version, or unreadable.
    #[error(transparent)]
    Document(#[from] DocumentError),
    /// A value that could not be written as JSON.
    #[error("cannot write {what} as JSON: {source}")]
    Json {
        what: &'static str,
        #[source]
        source: serde_json::Error,
    },
    /// A picture that could not be drawn.
    #[error("cannot draw {}: {why}", .path.display())]
    Draw { path: PathBuf, why: String },
    /// iceoryx2 refused a node, a service or a port.
    #[error(transparent)]
    Channel(#[from] ChannelError),
    /// A workspace binary bench starts is not built.
    #[error(transparent)]
    NotBuilt(#[from] NotBuilt),
    /// A process bench starts could not start, or failed.
    #[error("{program}: {why}")]
    Child {
        program: &'static str,
        why: ChildProblem,
    },
    /// A measurement ended without its figures.
    #[error(transparent)]
    Measure(#[from] flexjoint_measure::MeasureError),
    /// A loop that could not be launched, or that failed.
    #[error(transparent)]
    Launch(#[from] flexjoint_launch::LaunchError),
    /// A robustness sweep or a tuner refused, or unfinished.
    #[error(transparent)]
    Study(#[from] flexjoint_study::StudyError),
    /// A recording that could not be replayed.
    #[error(transparent)]
    Replay(#[from] flexjoint_launch::replay::ReplayError),
    /// A loop that ran and left no summary.
    #[error("no summary: {0}")]
    NoSummary(#[from] flexjoint_launch::SummaryError),
    /// What a command waited for did not come.
    #[error("{what} within {within_s} s{why}")]
    NotWithin {
        what: String,
        within_s: f64,
        why: Cow<'static, str>,
    },
    /// A step of the command's own work failed (its tool's words).
    #[error("{step}: {why}")]
    Step { step: &'static str, why: String },
    /// A run whose own checks failed; the report says which.
    #[error("{failed} (see {})", .report.display())]
    Checks { failed: String, report: PathBuf },
    /// Ended early by SIGINT/SIGTERM, cleanly: what holds the results.
    #[error("stopped by a signal{}", .then.as_deref().unwrap_or(""))]
    Stopped { then: Option<String> },
    /// The command ran and its answer is "different" (`bench replay`).
    #[error("{0}")]
    Differs(Difference),
}

/// How a child process of bench failed.
#[derive(Debug, thiserror::Error)]
pub enum ChildProblem {
    #[error("cannot start it: {0}")]
    Start(#[source] std::io::Error),
    #[error("ended with {0}")]
    Ended(ExitStatus),
    #[error("{what}; its stderr:\n{stderr}")]
    Said {
        what: Cow<'static, str>,
        stderr: String,
    },
}

/// What `bench replay` found different.
#[derive(Debug, thiserror::Error)]
pub enum Difference {
    #[error("the replay differs from the recording")]
    Answers,
    #[error("the replayed controller differs from the recorded one ({}): its answers do too", .0.join(", "))]
    Controller(Vec<String>),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Flag { .. } | Failure::Input { .. } | Failure::RecordingRefused(_) => 2,
            Failure::Config(_) | Failure::Spec(_) => 2,
            Failure::Channel(ChannelError::BadPrefix { .. }) => 2,
            Failure::Measure(flexjoint_measure::MeasureError::Channel(
                ChannelError::BadPrefix { .. },
            )) => 2,
            Failure::Launch(e) => e.exit_code(),
            Failure::Study(e) => e.exit_code(),
            Failure::Replay(e) => e.exit_code(),
            Failure::Export(e) if e.is_refusal() => 2,
            Failure::Stopped { .. } => 130,
            _ => 1,
        }
    }

    /// `<flag> <value>: <must>`, refused before anything starts (exit 2).
    pub fn flag(
        flag: impl Into<Cow<'static, str>>,
        value: impl std::fmt::Display,
        must: impl Into<Cow<'static, str>>,
    ) -> Self {
        Failure::Flag {
            flag: flag.into(),
            value: value.to_string(),
            must: must.into(),
        }
    }

    /// `<what>: <why>`, an input refused before anything starts (exit 2).
    pub fn input(what: impl Into<String>, why: impl Into<String>) -> Self {
        Failure::Input {
            what: what.into(),
            why: why.into(),
        }
    }

    /// `cannot <what> <path>: <OS error>`.
    pub fn io(what: &'static str, path: &Path, source: std::io::Error) -> Self {
        Failure::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }

    /// `cannot draw <path>: <why>`.
    pub fn draw(path: &Path) -> impl FnOnce(Box<dyn std::error::Error>) -> Self + '_ {
        move |e| Failure::Draw {
            path: path.to_path_buf(),
            why: e.to_string(),
        }
    }
}

/// A chaos run's failure as bench's; a refused option is the command's
/// to name by its flag (`bench chaos` does, `bench soak` by its point).
impl From<flexjoint_chaos::ChaosError> for Failure {
    fn from(e: flexjoint_chaos::ChaosError) -> Self {
        use flexjoint_chaos::ChaosError;
        match e {
            ChaosError::Options(e) => Failure::Input {
                what: "chaos options".into(),
                why: e.to_string(),
            },
            ChaosError::Io { what, path, source } => Failure::Io { what, path, source },
            ChaosError::Launch(e) => Failure::Launch(e),
            ChaosError::Report(e) => Failure::Document(e),
            ChaosError::Config(e) => Failure::Config(e),
        }
    }
}
