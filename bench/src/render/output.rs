//! Files a run leaves behind: CSV trajectories and JSON summaries.

use std::path::Path;
use std::time::Duration;

use common::config::Config;
use common::sim::{Row, SimRun};
use serde_json::{json, Value};

use crate::Failure;

/// Writes `value` as pretty JSON to `path` ([`common::report::write_json`]).
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<(), Failure> {
    common::report::write_json(path, value).map_err(|e| Failure::io("write", path, e))
}

/// Refuses a path whose folder does not exist, before any work is done.
pub fn check_writable(path: &Path) -> Result<(), Failure> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    match parent {
        Some(dir) if !dir.is_dir() => Err(Failure::Usage(format!(
            "cannot write {}: folder {} does not exist",
            path.display(),
            dir.display()
        ))),
        _ => Ok(()),
    }
}

pub fn write_csv(path: &Path, rows: &[Row]) -> Result<(), Failure> {
    common::report::write_trajectory_csv(path, rows).map_err(|e| Failure::io("write", path, e))
}

/// The `--json` document of `bench sim`.
pub fn sim_summary(
    cfg: &Config,
    run: &SimRun,
    faults: &[common::sim::FaultResponse],
    elapsed: Duration,
) -> Value {
    let m = &run.metrics;
    json!({
        "rate_hz": cfg.sim.rate,
        "duration_s": cfg.sim.duration,
        "periods": run.rows.len(),
        "wall_time_s": elapsed.as_secs_f64(),
        "plant_km": cfg.plant.coeffs().km,
        "tracking": m.tracking,
        "observer_error": m.observer_error,
        "chattering": m.chattering,
        "saturated_fraction": m.saturated_fraction,
        "finite": m.finite,
        "faults": faults,
        "config": cfg,
    })
}
