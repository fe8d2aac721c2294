//! `bench laws`'s table: a block a condition, a row a contender, then
//! what each step costs.

use std::path::Path;

use common::robust::Quantiles;
use flexjoint_study::laws::Laws;

fn q(v: &Option<Quantiles>, digits: usize) -> String {
    match v {
        Some(q) => format!("{:>8.*} {:>8.*}", digits, q.p50, digits, q.p95),
        None => format!("{:>8} {:>8}", "-", "-"),
    }
}

pub fn print(doc: &Laws, out: &Path) {
    let th = &doc.thresholds;
    println!(
        "bench laws: {} plants a row (Monte Carlo seed {}, {} axes), {} s at {} Hz, in {:.1} s on {} threads; tracked: RMS of y − yr ≤ {} rad, saturated-bound: > {:.0} % of steady periods at u_max, diverged: |y − yr| > {} rad",
        doc.plants,
        doc.seed,
        doc.axes.len(),
        doc.duration_s,
        doc.rate_hz,
        doc.wall_s,
        doc.threads,
        th.track_rms,
        th.saturated * 100.0,
        th.diverged_max
    );
    for cond in &doc.conditions {
        println!("  {}:", cond.name);
        println!(
            "    {:<22} {:<10} | {:>7} {:>9} {:>5} {:>5} | {:>17} | {:>17} | {:>17} | {:>17}",
            "law",
            "gains",
            "tracked",
            "untracked",
            "sat",
            "div",
            "rms y−yr p50 p95",
            "rms link p50 p95",
            "steady TV p50 p95",
            "peak |u| p50 p95"
        );
        for r in doc.rows.iter().filter(|r| r.condition == cond.name) {
            println!(
                "    {:<22} {:<10} | {:>7} {:>9} {:>5} {:>5} | {} | {} | {} | {}",
                r.law.name(),
                r.gains.name(),
                r.tracked,
                r.untracked,
                r.saturated_bound,
                r.diverged,
                q(&r.track_rms, 4),
                q(&r.link_rms, 4),
                q(&r.tv_steady, 1),
                q(&r.u_peak, 1),
            );
        }
    }
    println!(
        "  a step (offline, the nominal plant; ns on this machine, the timer's cost included):"
    );
    println!(
        "    {:<22} {:<10} | {:>8} {:>8} | {:>14}",
        "law", "gains", "ns p50", "ns p95", "instructions"
    );
    for s in &doc.steps {
        let ns = s.ns.map_or(format!("{:>8} {:>8}", "-", "-"), |n| {
            format!("{:>8.0} {:>8.0}", n.p50, n.p95)
        });
        let ir = s
            .instructions
            .map_or("- (--instructions)".to_string(), |i| format!("{i:.0}"));
        println!(
            "    {:<22} {:<10} | {ns} | {ir:>14}",
            s.law.name(),
            s.gains.name()
        );
    }
    println!("  files: {}/{{laws.json,runs.csv,laws.png}}", out.display());
}
