//! `bench tune`'s table: the search, the gains, the start beside the tuned
//! gains on each set, and the verdict in one line.

use std::path::Path;

use common::robust::Quantiles;
use flexjoint_study::tune::{BoxPoints, SetFigures, Tuned};

pub fn print(doc: &Tuned, out: &Path) {
    let o = &doc.objective;
    println!(
        "bench tune: law {}, {} Nelder-Mead iterations ({} restarts), {} plant runs of a budget of {} in {:.1} s ({:.0} runs/s); training {} plants (box: {}, nominal, Monte Carlo seed {}), held out {} (seed {})",
        doc.law.name(),
        doc.iterations,
        doc.restarts,
        doc.runs,
        doc.budget,
        doc.search_s,
        doc.runs as f64 / doc.search_s.max(1e-9),
        doc.training_plants,
        match doc.box_points {
            BoxPoints::None => "none",
            BoxPoints::Corners => "corners",
            BoxPoints::CornersEdges => "corners and edge midpoints",
        },
        doc.seed,
        doc.held_out_plants,
        doc.held_out_seed,
    );
    println!(
        "  cost = mean(c) + {} · CVaR{}(c) + {} · p{}(steady TV) + {} per diverged or saturated-bound plant ({} where the start fails too) + {} · that tail's excess over the start's; mean, CVaR and tail over the sampled plants; c = RMS(y − yr) + {} · steady TV + {} · max(0, share at u_max − {})",
        o.cvar_weight,
        o.cvar_share,
        o.tail_weight,
        o.tail_quantile * 100.0,
        o.failure_penalty,
        o.shared_failure_penalty,
        o.tail_excess_penalty,
        o.plant.w,
        o.plant.saturation_weight,
        o.plant.saturation_allowed
    );
    println!(
        "  Nelder-Mead began from the best of the start and {} random points {} (cost {:.4})",
        doc.screened, doc.screen_reach, doc.searched_from_cost
    );
    println!(
        "  {:<20} {:>12} {:>13} {:>12}   bounds",
        "gain", "start", "searched from", "tuned"
    );
    for g in &doc.gains {
        println!(
            "  {:<20} {:>12.5} {:>13.5} {:>12.5}   [{:.4e}, {:.4e}]",
            g.name, g.start, g.searched_from, g.tuned, g.lo, g.hi
        );
    }
    println!(
        "  {:<6} {:<9} {:>9} | {:>7} {:>9} {:>5} {:>5} | {:>7} {:>7} {:>7} | {:>7} {:>7} {:>7}",
        "gains",
        "set",
        "cost",
        "tracked",
        "untracked",
        "sat",
        "div",
        "rms p50",
        "p95",
        "max",
        "tv p50",
        "p95",
        "max"
    );
    for c in &doc.compare {
        for (set, f) in [
            ("nominal", &c.nominal),
            ("training", &c.training),
            ("held-out", &c.held_out),
        ] {
            println!("  {:<6} {set:<9} {}", c.gains, row(f));
        }
    }
    println!("  {}", doc.dominance.line());
    println!(
        "  files: {}/{{tune.json,cost.png}}, {}; run it: bench pair --config {}",
        out.display(),
        doc.toml,
        doc.toml
    );
}

fn row(f: &SetFigures) -> String {
    let q = |q: Option<Quantiles>, digits: usize| {
        q.map_or_else(
            || format!("{:>7} {:>7} {:>7}", "-", "-", "-"),
            |q| {
                format!(
                    "{:>7.digits$} {:>7.digits$} {:>7.digits$}",
                    q.p50, q.p95, q.max
                )
            },
        )
    };
    format!(
        "{:>9.4} | {:>7} {:>9} {:>5} {:>5} | {} | {}",
        f.cost,
        f.tracked,
        f.untracked,
        f.saturated_bound,
        f.diverged,
        q(f.track_rms, 3),
        q(f.tv_steady, 1)
    )
}
