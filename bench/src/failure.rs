//! The error that ends a command, and its exit code.

/// An error that ends a command: bad input (exit 2) or a failed run (exit 1).
#[derive(Debug)]
pub enum Failure {
    Usage(String),
    Run(String),
    /// Ended early by SIGINT/SIGTERM, cleanly (exit 130).
    Stopped(String),
}

impl Failure {
    pub fn exit_code(&self) -> u8 {
        match self {
            Failure::Usage(_) => 2,
            Failure::Run(_) => 1,
            Failure::Stopped(_) => 130,
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Usage(m) | Failure::Run(m) | Failure::Stopped(m) => f.write_str(m),
        }
    }
}

impl From<common::config::ConfigError> for Failure {
    fn from(e: common::config::ConfigError) -> Self {
        Failure::Usage(e.to_string())
    }
}
