//! Files a run leaves behind: CSV trajectories and JSON summaries.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Duration;

use common::config::Config;
use common::sim::{Row, SimRun, CSV_HEADER};
use serde_json::{json, Value};

use crate::Failure;

fn io_failure(path: &Path, what: &str, e: impl std::fmt::Display) -> Failure {
    Failure::Run(format!("cannot {what} {}: {e}", path.display()))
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
    let file = File::create(path).map_err(|e| io_failure(path, "create", e))?;
    let mut w = csv::Writer::from_writer(BufWriter::new(file));
    let fail = |e: csv::Error| io_failure(path, "write", e);
    w.write_record(CSV_HEADER).map_err(fail)?;
    for r in rows {
        // `{}` of an f64 is the shortest text that reads back to the same value.
        w.write_record(r.csv_values().iter().map(f64::to_string))
            .map_err(fail)?;
    }
    w.flush().map_err(|e| io_failure(path, "write", e))?;
    Ok(())
}

pub fn write_json(path: &Path, value: &Value) -> Result<(), Failure> {
    let file = File::create(path).map_err(|e| io_failure(path, "create", e))?;
    let mut w = BufWriter::new(file);
    serde_json::to_writer_pretty(&mut w, value).map_err(|e| io_failure(path, "write", e))?;
    w.write_all(b"\n")
        .and_then(|_| w.flush())
        .map_err(|e| io_failure(path, "write", e))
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

/// The fault-response table of `bench sim` and `bench pair`: each fault's
/// first second and the rest of the run, with the fault and without it.
pub fn print_fault_responses(responses: &[common::fault::FaultResponse]) {
    if responses.is_empty() {
        return;
    }
    println!("  faults (with the fault / without it, same window):");
    for r in responses {
        for (label, w) in [("first", &r.first), ("rest", &r.rest)] {
            let th: Vec<String> = (0..4)
                .map(|i| format!("{:.2}", w.theta_max.with_fault[i] / w.theta_max.without[i]))
                .collect();
            println!(
                "    {:<22} {:>5} [{:.1}, {:.1}) s: tracking rms {:.3} / {:.3} rad | max |z1-ẑ1| {:.3} / {:.3} rad | max η {:.3} / {:.3} | max θ ratio [{}]{}",
                if label == "first" { r.fault.as_str() } else { "" },
                label,
                w.from,
                w.to,
                w.tracking_rms.with_fault,
                w.tracking_rms.without,
                w.motor_angle_error_max.with_fault,
                w.motor_angle_error_max.without,
                w.eta_max.with_fault,
                w.eta_max.without,
                th.join(", "),
                if w.finite { "" } else { "  (not finite)" }
            );
        }
    }
}
