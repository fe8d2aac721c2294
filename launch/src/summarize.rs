//! What the processes recorded, read back and set against the offline
//! simulation of the same scenario: one [`PairSummary`].

use std::path::Path;

use common::config::Config;
use common::report::summary::{self, PingPongSummary, PinnedCores};
use common::report::{self, document, ControllerReport, LoggerReport, PairSummary, PlantReport};
use common::rt::Environment;
use common::sim::{self, Metrics, Row, Simulation};
use common::spec::LoopSpec;
use common::stats::Summary;

use crate::wait::Ended;
use crate::{core_arg, SummaryError};

/// The processes' reports and records, as far as they were written.
struct Recorded {
    plant: PlantReport,
    /// None when controller-proc wrote no report (it crashed).
    controller: Option<ControllerReport>,
    /// The joined trajectory; empty without the plant's record.
    rows: Vec<Row>,
    /// Set against the offline run; none without the trajectory.
    offline: Option<AgainstOffline>,
    logger: Option<LoggerReport>,
}

/// Reads what the run left in `out`. Without the trajectory (a full disk)
/// the latencies and counts still make a summary; tracking and the offline
/// comparison are then none.
fn read(label: &str, cfg: &Config, out: &Path, logger: bool) -> Result<Recorded, SummaryError> {
    let plant: PlantReport = document::read(&out.join(report::PLANT_REPORT))?;
    let controller = document::read(&out.join(report::CONTROLLER_REPORT)).ok();
    let traj = report::read_plant_csv(&out.join(report::PLANT_TRAJECTORY)).ok();
    let tel =
        report::read_telemetry_csv(&out.join(report::CONTROLLER_TELEMETRY)).unwrap_or_default();
    let rows = traj
        .as_ref()
        .map_or_else(Vec::new, |t| report::join::rows(cfg, t, &tel));
    let offline = match traj {
        Some(_) => Some(against_offline(cfg, &rows)?),
        None => None,
    };
    let logger_report = out.join(report::LOGGER_REPORT);
    // A report that is not there is named among the missing files.
    let logger = (logger && logger_report.is_file())
        .then(|| document::read(&logger_report))
        .transpose()
        .unwrap_or_else(|e| {
            eprintln!("{label}: warning: {e}");
            None
        });
    Ok(Recorded {
        plant,
        controller,
        rows,
        offline,
        logger,
    })
}

/// The loop against the offline run of the same scenario.
struct AgainstOffline {
    /// The largest |y_loop − y_sim| (0 without misses).
    max_abs_diff: f64,
    /// The loop's own metrics.
    metrics: Metrics,
    /// The offline run's tracking.
    offline: sim::Tracking,
}

fn against_offline(cfg: &Config, rows: &[Row]) -> Result<AgainstOffline, SummaryError> {
    let offline = Simulation::new(cfg)?.run();
    let diff = rows
        .iter()
        .zip(&offline.rows)
        .map(|(a, b)| (a.y - b.y).abs())
        .fold(0.0, f64::max);
    let m = sim::metrics(
        rows,
        cfg.sim.period(),
        cfg.sim.settle(),
        &cfg.model.coeffs(),
    );
    Ok(AgainstOffline {
        max_abs_diff: diff,
        metrics: m,
        offline: offline.metrics.tracking,
    })
}

/// The summary of a run, and its joined trajectory (empty without the
/// plant's record).
pub fn summarize(
    label: &str,
    spec: &LoopSpec,
    out: &Path,
    environment: Environment,
    ended: &Ended,
    pingpong: Option<(Summary, Summary)>,
    logger: bool,
) -> Result<(PairSummary, Vec<Row>), SummaryError> {
    let cfg = &spec.scenario;
    let r = read(label, cfg, out, logger)?;
    let faults = sim::fault_responses(cfg, &r.rows)?;
    let pingpong = match pingpong {
        Some((paced, hot)) => {
            let loop_rt = r
                .plant
                .latency_ns
                .get(&report::Leg::RoundTrip)
                .ok_or(SummaryError::NoRoundTrip(report::PLANT_REPORT))?;
            Some(PingPongSummary::new(paced, hot, loop_rt))
        }
        None => None,
    };
    let offline = r.offline.as_ref();
    let s = PairSummary {
        schema_version: summary::SCHEMA_VERSION,
        plant: r.plant,
        controller: r.controller,
        logger: r.logger,
        tracking: offline.map(|o| (&o.metrics.tracking).into()),
        offline_tracking: offline.map(|o| (&o.offline).into()),
        observer_error: offline.map(|o| (&o.metrics.observer_error).into()),
        offline_max_abs_diff: offline.map(|o| o.max_abs_diff),
        faults,
        pingpong,
        processes: ended.statuses.clone(),
        environment,
        cores: PinnedCores {
            plant: core_arg(spec.cores.plant).to_string(),
            controller: core_arg(spec.cores.controller).to_string(),
        },
        steal_ms_per_s: ended.steal_ms_per_s.clone(),
        files_missing: ended.missing.clone(),
        rss_kb: ended.rss.clone(),
    };
    Ok((s, r.rows))
}
