//! bench pair's own files: the summary, the joined trajectory, the pictures.

use std::path::Path;

use common::report::{self, Leg, PairSummary};
use common::sim::Row;
use common::stats::parse_hgrm;

use crate::render::{output, plot};
use crate::Failure;

/// What bench pair writes of its own after the run (removed before it,
/// so that an earlier run's do not pass for this one's).
pub fn own_files() -> Vec<String> {
    let mut v: Vec<String> = [
        report::PAIR_SUMMARY,
        report::PAIR_TRAJECTORY,
        report::LATENCY_PLOT,
        report::RESPONSE_PLOT,
    ]
    .map(String::from)
    .into();
    v.extend(report::PINGPONG_HISTOGRAMS.map(|h| format!("{h}.hgrm")));
    v
}

/// Writes one file whole or not at all; on failure says why on stderr and
/// keeps its path for the final error.
pub fn attempt(
    path: &Path,
    unwritten: &mut Vec<String>,
    write: impl FnOnce() -> Result<(), Failure>,
) {
    if let Err(e) = report::write_whole(path, write) {
        eprintln!("bench pair: error: {e}");
        unwritten.push(path.display().to_string());
    }
}

/// summary.json, trajectory.csv, latency.png and response.png.
pub fn write(out: &Path, summary: &PairSummary, rows: &[Row], unwritten: &mut Vec<String>) {
    let path = out.join(report::PAIR_SUMMARY);
    attempt(&path, unwritten, || {
        report::write_json(&path, summary).map_err(|e| Failure::io("write", &path, e))
    });
    // Without the plant's trajectory there is nothing to join or draw.
    if !rows.is_empty() {
        let path = out.join(report::PAIR_TRAJECTORY);
        attempt(&path, unwritten, || output::write_csv(&path, rows));
    }
    let path = out.join(report::LATENCY_PLOT);
    attempt(&path, unwritten, || latency_plot(out, &path));
    if !rows.is_empty() {
        let path = out.join(report::RESPONSE_PLOT);
        attempt(&path, unwritten, || {
            plot::response(&path, rows, "closed loop over iceoryx2")
        });
    }
}

/// Every histogram in `out` with data, on one percentile plot.
fn latency_plot(out: &Path, path: &Path) -> Result<(), Failure> {
    let names = Leg::ALL
        .iter()
        .map(|l| l.name())
        .chain(report::PINGPONG_HISTOGRAMS);
    let mut curves = Vec::new();
    for name in names {
        if let Ok(text) = std::fs::read_to_string(out.join(format!("{name}.hgrm"))) {
            let c = parse_hgrm(&text);
            if !c.is_empty() {
                curves.push((name, c));
            }
        }
    }
    if curves.is_empty() {
        // Nothing measured (a run no longer than its warm-up): not a write failure.
        eprintln!(
            "bench pair: no {}: no histogram has data",
            report::LATENCY_PLOT
        );
        return Ok(());
    }
    plot::percentiles(path, "latency by leg (HdrHistogram percentiles)", &curves)
}
