//! A run's results folder: named, created, and cleared of what an earlier
//! run left, before anything starts.

use std::path::{Path, PathBuf};

use common::report;
use common::spec::LoopSpec;
use flexjoint_recording as recording;

use crate::{peers, FolderProblem, LaunchError};

/// `runs/<kind>-<unix seconds>-<pid>`: a results folder no other run uses.
pub fn fresh_run_dir(kind: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{kind}-{secs}-{}", std::process::id()))
}

/// What a launch writes of its own after the run (removed before it, so
/// that an earlier run's do not pass for this one's).
pub fn own_files() -> Vec<String> {
    let mut v: Vec<String> = [report::PAIR_SUMMARY, report::PAIR_TRAJECTORY]
        .map(String::from)
        .into();
    v.extend(report::PINGPONG_HISTOGRAMS.map(|h| format!("{h}.hgrm")));
    v
}

/// Creates `out` with the spec the processes will read and the scenario
/// alone (`config.toml`, for people and `bench sim`), and clears what an
/// earlier run left there. A folder that cannot take them (read-only, not
/// creatable) is refused before anything starts; `what` names it in the
/// error (`--out`, `results folder`).
pub fn prepare(what: &'static str, out: &Path, spec: &LoopSpec) -> Result<(), LaunchError> {
    let refuse = |why| LaunchError::Folder {
        what,
        path: out.to_path_buf(),
        why,
    };
    std::fs::create_dir_all(out).map_err(|e| refuse(FolderProblem::Create(e)))?;
    for (name, text) in [
        (report::CONFIG, spec.scenario.to_toml()),
        (report::SPEC, spec.to_toml()),
    ] {
        std::fs::write(out.join(name), text)
            .map_err(|source| refuse(FolderProblem::Write { name, source }))?;
    }
    let stale = peers::expected_files(true)
        .into_iter()
        .chain(own_files())
        .chain(
            [
                recording::RECORDING,
                recording::PLANT_SPOOL,
                recording::CONTROLLER_SPOOL,
            ]
            .map(String::from),
        );
    for name in stale {
        let _ = std::fs::remove_file(out.join(name));
    }
    Ok(())
}
