//! What the processes recorded, read back and set against the offline
//! simulation of the same scenario: one [`PairSummary`].

use std::path::Path;

use common::compare::Difference;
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
    /// The loop's y against the offline run's, every row of each: a run
    /// that stopped early or went NaN differs, whatever its other rows.
    difference: Difference,
    /// The loop's own metrics.
    metrics: Metrics,
    /// The offline run's tracking.
    offline: sim::Tracking,
}

fn against_offline(cfg: &Config, rows: &[Row]) -> Result<AgainstOffline, SummaryError> {
    let offline = Simulation::new(cfg)?.run();
    let difference = Difference::of(rows.iter().map(|r| r.y), offline.rows.iter().map(|r| r.y));
    let m = sim::metrics(
        rows,
        cfg.sim.period(),
        cfg.sim.settle(),
        &cfg.model.coeffs(),
    );
    Ok(AgainstOffline {
        difference,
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
        offline_difference: offline.map(|o| o.difference),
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
        wait_choice: spec.wait_choice.clone(),
    };
    Ok((s, r.rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 300 cycles of the default scenario, and its offline rows.
    fn scenario() -> (Config, Vec<Row>) {
        let mut cfg = Config::default();
        cfg.sim.duration = 0.3;
        let rows = Simulation::new(&cfg).unwrap().run().rows;
        (cfg, rows)
    }

    #[test]
    fn the_offline_run_s_own_rows_are_the_same_trajectory() {
        let (cfg, rows) = scenario();
        let d = against_offline(&cfg, &rows).unwrap().difference;
        assert!(d.is_same(), "{d:?}");
        assert_eq!((d.rows, d.against_rows), (300, 300));
    }

    #[test]
    fn a_run_that_stopped_early_differs_though_its_rows_are_the_offline_ones() {
        let (cfg, rows) = scenario();
        let d = against_offline(&cfg, &rows[..200]).unwrap().difference;
        assert!(
            !d.is_same(),
            "200 of 300 rows taken for the whole run: {d:?}"
        );
        assert_eq!((d.rows, d.against_rows, d.max_abs_diff), (200, 300, 0.0));
    }

    #[test]
    fn a_nan_y_differs_and_is_found_at_its_cycle() {
        let (cfg, mut rows) = scenario();
        rows[150].y = f64::NAN;
        let d = against_offline(&cfg, &rows).unwrap().difference;
        assert!(d.max_abs_diff.is_nan(), "max |Δy| {}", d.max_abs_diff);
        assert_eq!((d.first_nan, d.against_first_nan), (Some(150), None));
        assert!(!d.is_same());
    }
}
