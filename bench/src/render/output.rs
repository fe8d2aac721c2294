//! Files a run leaves behind: CSV trajectories and JSON summaries.

use std::path::Path;

use common::sim::Row;

use crate::Failure;

/// Writes `value` as pretty JSON to `path` ([`common::report::write_json`]).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), Failure> {
    common::report::write_json(path, value).map_err(|e| Failure::io("write", path, e))
}

/// Refuses a path whose folder does not exist, before any work is done.
pub fn check_writable(path: &Path) -> Result<(), Failure> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    match parent {
        Some(dir) if !dir.is_dir() => Err(Failure::input(
            format!("cannot write {}", path.display()),
            format!("folder {} does not exist", dir.display()),
        )),
        _ => Ok(()),
    }
}

pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), Failure> {
    common::report::write_trajectory_csv(path, rows).map_err(|e| Failure::io("write", path, e))
}
