//! The pictures of a loop run (bench pair's, and each point's of a sweep):
//! the latency percentiles and the response.

use std::path::Path;

use common::report::{self, Leg};
use common::stats::parse_hgrm;
use flexjoint_launch::{attempt, Finished};

use crate::render::plot;
use crate::Failure;

/// The pictures bench pair draws (removed before a run, so that an
/// earlier run's do not pass for this one's).
const PICTURES: [&str; 2] = [report::LATENCY_PLOT, report::RESPONSE_PLOT];

pub fn clear(out: &Path) {
    for name in PICTURES {
        let _ = std::fs::remove_file(out.join(name));
    }
}

/// latency.png and response.png; one that cannot be written is named
/// among the run's unwritten files.
pub fn draw(run: &mut Finished) {
    let out = run.out.clone();
    let path = out.join(report::LATENCY_PLOT);
    attempt("bench pair", &path, &mut run.unwritten, || {
        latency_plot(&out, &path)
    });
    if !run.rows.is_empty() {
        let path = out.join(report::RESPONSE_PLOT);
        let rows = &run.rows;
        attempt("bench pair", &path, &mut run.unwritten, || {
            plot::response(&path, rows, "closed loop over iceoryx2")
        });
    }
}

/// Every histogram in `out` with data, on one percentile plot.
fn latency_plot(out: &Path, path: &Path) -> Result<(), Failure> {
    let names = Leg::ALL
        .iter()
        .filter(|l| !l.is_part())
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
