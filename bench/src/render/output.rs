//! Files a run leaves behind: CSV trajectories and JSON summaries.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::Duration;

use common::config::Config;
use common::sim::{Row, SimRun, CSV_HEADER};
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
    let file = File::create(path).map_err(|e| Failure::io("create", path, e))?;
    let mut w = csv::Writer::from_writer(BufWriter::new(file));
    let fail = |e: csv::Error| Failure::Run(format!("cannot write {}: {e}", path.display()));
    w.write_record(CSV_HEADER).map_err(fail)?;
    for r in rows {
        // `{}` of an f64 is the shortest text that reads back to the same value.
        w.write_record(r.csv_values().iter().map(f64::to_string))
            .map_err(fail)?;
    }
    w.flush().map_err(|e| Failure::io("write", path, e))?;
    Ok(())
}

/// The `--json` document of `bench sim`.
pub fn sim_summary(
    cfg: &Config,
    run: &SimRun,
    faults: &[common::fault::FaultResponse],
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
