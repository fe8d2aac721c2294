//! `bench robust`'s table: the runs, the counts by class, the quantiles
//! of each figure, the worst cases with the command that re-runs each.

use std::path::Path;

use common::robust::RunClass;
use flexjoint_study::robust::Robust;

/// The table on stdout.
pub fn print(doc: &Robust, out: &Path) {
    let rate = doc
        .rate_hz
        .map_or("the points' rates".to_string(), |r| format!("{r} Hz"));
    println!(
        "bench robust: {} runs of {} s at {rate} in {:.1} s on {} threads ({:.0} runs/s)",
        doc.runs, doc.duration_s, doc.wall_s, doc.threads, doc.runs_per_s
    );
    let th = &doc.thresholds;
    println!(
        "  verdicts (tracked: RMS ≤ {} rad; diverged: |y − yr| > {} rad; saturated-bound: > {:.0} % of steady periods at u_max):",
        th.track_rms,
        th.diverged_max,
        th.saturated * 100.0
    );
    let line: Vec<String> = RunClass::ALL
        .iter()
        .rev()
        .map(|v| format!("{} {}", v.name(), doc.verdicts[v.name()]))
        .collect();
    println!("    {}", line.join(", "));
    println!(
        "  {:<20} {:>11} {:>11} {:>11} {:>11}",
        "figure (not diverged)", "p5", "p50", "p95", "max"
    );
    for (name, q) in &doc.quantiles {
        println!(
            "  {name:<20} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e}",
            q.p5, q.p50, q.p95, q.max
        );
    }
    if !doc.worst.is_empty() {
        println!("  worst cases (re-run from {}):", out.display());
    }
    for w in &doc.worst {
        let values: Vec<String> = w
            .values
            .iter()
            .map(|(k, v)| format!("{k}={v:.4}"))
            .collect();
        println!(
            "    #{:<6} {:<15} rms {:.3e}  {}\n            {}",
            w.index,
            w.outcome.class.name(),
            w.outcome.track_rms,
            values.join(" "),
            w.command
        );
    }
    println!(
        "  files: {}/{{robust.json,runs.csv,robust.png,worst-*.toml}}",
        out.display()
    );
}
