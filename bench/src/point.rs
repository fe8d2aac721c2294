//! One closed-loop run as a point of a longer benchmark (`sweep`, `soak`,
//! `transports`): launched in-process with [`flexjoint_launch`], its files
//! and pictures written into the point's folder as `bench pair` writes
//! them, its summary returned.

use std::path::Path;

use common::report::PairSummary;
use flexjoint_launch::Launch;

use crate::render::pictures;
use crate::Failure;

/// Runs `launch` into `out` and returns its summary. A run that made no
/// summary is an error; one that made a summary but went wrong otherwise
/// (a process failed, a file unwritten) is a warning naming what.
pub fn run(what: &str, out: &Path, launch: Launch) -> Result<PairSummary, Failure> {
    pictures::clear(out);
    let mut run = launch.out(out).label(format!("bench {what}")).run()?;
    run.write_files();
    pictures::draw(&mut run);
    if let Err(e) = run.outcome() {
        if e.exit_code() == 130 {
            return Err(e.into());
        }
        eprintln!("bench {what}: warning: {e}");
    }
    Ok(run.summary?)
}
