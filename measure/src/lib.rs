//! The measurements the loop is set against, as a library: what runs while
//! a figure is taken. `bench` (`pair --pingpong`, `transports`, `jitter`,
//! `vs-cyclictest`) calls it; so can any program.
//!
//! | module | measures |
//! |---|---|
//! | [`pingpong`] | the loop's payloads ping-ponged over iceoryx2 between two pinned processes |
//! | [`transports`] | the same round trip over sockets, pipes, request-response and the shared-memory floor |
//! | [`jitter`] | wake-up lateness of the periodic timer alone, or the CPU taken from a spinning thread |
//! | [`cyclictest`] | rt-tests' cyclictest, run and read back at 1 µs |
//!
//! The answering side of a ping-pong is a process of its own, so that what
//! is measured crosses processes as the loop does: the `flexjoint-echo`
//! binary of this crate (`flexjoint-echo pingpong …`, `flexjoint-echo
//! transport …`), found like the loop's binaries
//! ([`common::cli::binary_dir`]).
//!
//! ```no_run
//! use flexjoint_measure::pingpong;
//! use common::cli::CoreArg;
//! use common::wait::WaitStrategy;
//!
//! // 10 000 round trips back to back, after 1 000 unrecorded ones.
//! let h = pingpong::measure("demo", CoreArg::Core(0), CoreArg::Core(1), 1_000, 10_000, 0, WaitStrategy::Spin)?;
//! println!("round trip p50 {} ns", h.summary().p50);
//! # Ok::<(), flexjoint_measure::MeasureError>(())
//! ```

pub mod cyclictest;
mod error;
pub mod jitter;
pub mod link;
pub mod pingpong;
pub mod transports;
pub mod vs_cyclictest;

pub use error::MeasureError;

/// The echo binary's name.
pub const ECHO_BINARY: &str = "flexjoint-echo";

/// The echo binary, where the workspace build puts it.
fn echo_binary() -> Result<std::path::PathBuf, MeasureError> {
    Ok(common::cli::sibling_binary(ECHO_BINARY)?)
}
