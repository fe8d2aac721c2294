//! A chaos run shown: the tables on stdout and the timeline picture.

use std::path::Path;

use flexjoint_chaos::{ChaosReport, ChaosRun, Target};
use plotters::prelude::*;

pub fn print(doc: &ChaosReport, out: &Path) {
    println!(
        "bench chaos: seed {}, {} s at {} Hz{}: {} faults, {} overlapping pairs",
        doc.seed,
        doc.duration_s,
        doc.rate_hz,
        if doc.stopped_early {
            " (stopped early)"
        } else {
            ""
        },
        doc.done.iter().filter(|d| d.began()).count(),
        doc.overlapping_pairs
    );
    println!(
        "  {:<22} {:>8} {:>8} {:>10}  recovery p50 / p99 / max (ms)",
        "fault", "injected", "survived", "violations"
    );
    for k in &doc.kinds {
        let rec: Vec<String> = k
            .recovery
            .iter()
            .map(|(n, q)| {
                format!(
                    "{n} {:.1} / {:.1} / {:.1}",
                    q.p50 * 1e3,
                    q.p99 * 1e3,
                    q.max * 1e3
                )
            })
            .collect();
        println!(
            "  {:<22} {:>8} {:>8} {:>10}  {}",
            k.kind.name(),
            k.injected,
            k.survived,
            k.violations,
            rec.join(", ")
        );
    }
    print_books(doc);
    let judged = doc.lives.iter().filter(|l| l.settled.is_some()).count();
    println!(
        "  lives: {} ({} long enough to judge their resources)",
        doc.lives.len(),
        judged
    );
    if doc.violations.is_empty() {
        println!("  violations: none");
    } else {
        println!("  violations: {}", doc.violations.len());
        for v in doc.violations.iter().take(20) {
            println!(
                "    [{}] {}{}{}: {}",
                v.invariant,
                v.episode,
                v.seq.map_or(String::new(), |s| format!(" seq {s}")),
                v.fault
                    .map_or(String::new(), |f| format!(" (fault #{} {})", f.id, f.kind)),
                v.what
            );
        }
    }
    println!("  results in {}", out.display());
}

/// Misses by phase and where every cycle went.
fn print_books(doc: &ChaosReport) {
    for (phase, m) in &doc.misses_by_phase {
        let causes: Vec<String> = m.by_cause.iter().map(|(c, n)| format!("{c} {n}")).collect();
        println!(
            "  misses while {phase:<6} {} of {} cycles ({:.3} %): {}",
            m.misses,
            m.cycles,
            100.0 * m.misses as f64 / m.cycles.max(1) as f64,
            causes.join(", ")
        );
    }
    let a = &doc.accounts;
    println!(
        "  plant: {} cycles recorded, {} dropped by its ring, {} lost with a kill after the last written row",
        a.plant_rows, a.plant_ring_dropped, a.plant_lost_to_kill
    );
    println!(
        "  logger: {} logged, {} counted missed, {} lost with a killed logger, {} of a killed plant's tail never received, {} not written (disk full), {} with no logger running",
        a.logged,
        a.logger_counted_missed,
        a.logger_lost_to_kill,
        a.logger_lost_across_restart,
        a.logger_not_written,
        a.no_logger
    );
    println!(
        "  torques: {} matched to our controller's answers, {} in a stretch its record lacks; unaccounted cycles: {}",
        a.torques_matched, a.torques_unverified, a.unaccounted
    );
}

/// The strip under the timeline: the share of each bucket's cycles that
/// missed their deadline and that the plant spent in its safe state. At an
/// hour's scale every bucket holds some miss, so marks alone would be one
/// solid line; the share tells a storm from a quiet stretch.
fn marks_strip(
    bottom: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    duration_s: f64,
    bucket: f64,
    miss: &[f64],
    safe: &[f64],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut m = ChartBuilder::on(bottom)
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..duration_s, 0.0..100.0)?;
    m.configure_mesh()
        .y_labels(5)
        .y_desc("% of cycles")
        .x_desc("t (s)")
        .draw()?;
    let at = |v: &[f64]| {
        v.iter()
            .enumerate()
            .map(|(i, &p)| (i as f64 * bucket, p))
            .collect::<Vec<_>>()
    };
    m.draw_series(AreaSeries::new(at(miss), 0.0, RED.mix(0.35)).border_style(RED))?
        .label("missed")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], RED.filled()));
    let orange = RGBColor(255, 127, 14);
    m.draw_series(LineSeries::new(at(safe), orange.stroke_width(2)))?
        .label("in the safe state")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 12, y)], orange.stroke_width(2)));
    m.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Colour of a target's bands.
fn band(t: Target) -> RGBColor {
    match t {
        Target::Controller => RGBColor(214, 39, 40),
        Target::Plant => RGBColor(31, 119, 180),
        Target::Logger => RGBColor(44, 160, 44),
        Target::Outside => RGBColor(148, 103, 189),
    }
}

/// The timeline: tracking error over the run with each fault as a band
/// (red controller, blue plant, green logger, purple load and rogues),
/// and below it the misses and the safe state as marks.
pub fn draw_timeline(path: &Path, run: &ChaosRun) -> Result<(), String> {
    let (doc, done) = (&run.report, &run.report.done);
    let t = |ns: u64| (ns as f64 - doc.start_ns as f64) * 1e-9;
    let bucket = (doc.duration_s / 1500.0).max(1e-3);
    let flexjoint_chaos::Timeline {
        error: err,
        missed_pct: miss,
        safe_pct: safe,
    } = run.timeline(bucket);
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = crate::render::canvas::canvas(path, (1600, 800));
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(600);
        let y_max = err
            .iter()
            .copied()
            .filter(|e| e.is_finite())
            .fold(1e-6, f64::max)
            * 1.1;
        let mut c = ChartBuilder::on(&top)
            .caption(
                format!(
                    "bench chaos: seed {}, {} faults at {} Hz: |tracking error| (rad), faults as bands",
                    doc.seed,
                    done.iter().filter(|d| d.began()).count(),
                    doc.rate_hz
                ),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..doc.duration_s, 0.0..y_max)?;
        c.configure_mesh()
            .x_desc("t (s)")
            .y_desc("|y − r| (rad)")
            .draw()?;
        for d in done.iter().filter(|d| d.began()) {
            let kind = d.kind;
            let (a, b) = (
                t(d.began_ns),
                t(d.ended_ns.max(d.began_ns)).max(t(d.began_ns) + bucket),
            );
            c.draw_series(std::iter::once(Rectangle::new(
                [(a, 0.0), (b, y_max)],
                band(kind.target()).mix(0.25).filled(),
            )))?;
        }
        let pts = err
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_finite())
            .map(|(i, e)| (i as f64 * bucket, *e));
        c.draw_series(LineSeries::new(pts, BLACK.stroke_width(1)))?;
        marks_strip(&bottom, doc.duration_s, bucket, &miss, &safe)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| format!("cannot draw {}: {e}", path.display()))
}
