//! `bench sweep`: the closed loop at each rate and wait strategy, one
//! `bench pair` run per point, into one table and one picture — misses
//! against the budget, round-trip percentiles and the CPU each process
//! burns per second, and the highest rate each strategy holds.

use std::path::PathBuf;

use common::cli::CoreArg;
use common::wait::WaitStrategy;
use serde_json::{json, Value};

use crate::commands::pair;
use crate::render::{output, plot};
use crate::Failure;

#[derive(clap::Args)]
pub struct SweepArgs {
    /// Loop rates (Hz), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,2000,5000,10000,20000"
    )]
    pub rates: Vec<f64>,
    /// Wait strategies, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "spin,event,hybrid",
          value_parser = |s: &str| s.parse::<WaitStrategy>())]
    pub waits: Vec<WaitStrategy>,
    /// Seconds of loop per point.
    #[arg(
        long,
        default_value_t = 5.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    pub duration: f64,
    /// Torque deadline as a fraction of the period (0 < f ≤ 1).
    #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
    pub budget_fraction: f64,
    /// A point "holds" when at least this share of measured cycles (%) met the budget.
    #[arg(long, default_value_t = 99.9, value_name = "PCT")]
    pub hold_pct: f64,
    /// Cycles left out of each point's statistics.
    #[arg(long, default_value_t = 200)]
    pub warmup_cycles: u64,
    #[arg(long, default_value = "0")]
    pub plant_core: CoreArg,
    #[arg(long, default_value = "1")]
    pub controller_core: CoreArg,
    /// mlockall and SCHED_FIFO in both processes.
    #[arg(long)]
    pub rt: bool,
    /// Results folder (sweep.json, sweep.png, one pair-* folder per point);
    /// default a fresh folder under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print sweep.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn validate(a: &SweepArgs) -> Result<(), Failure> {
    if a.rates.is_empty() || a.waits.is_empty() {
        return Err(Failure::Usage(
            "--rates and --waits need at least one value".into(),
        ));
    }
    for r in &a.rates {
        if !(r.is_finite() && *r > 0.0 && *r <= 100_000.0) {
            return Err(Failure::Usage(format!(
                "--rates: {r} Hz is not a loop rate (0 < rate ≤ 100000)"
            )));
        }
    }
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Err(Failure::Usage(format!(
            "--duration {}: must be a positive number of seconds",
            a.duration
        )));
    }
    if !(a.budget_fraction > 0.0 && a.budget_fraction <= 1.0) {
        return Err(Failure::Usage(format!(
            "--budget-fraction {}: must be in (0, 1]",
            a.budget_fraction
        )));
    }
    if !(a.hold_pct > 0.0 && a.hold_pct <= 100.0) {
        return Err(Failure::Usage(format!(
            "--hold-pct {}: must be in (0, 100]",
            a.hold_pct
        )));
    }
    Ok(())
}

/// One point of the sweep, from its `bench pair` summary.
fn point(s: &Value, rate: f64, wait: WaitStrategy, dir: &str) -> Value {
    let measured = s["measured_cycles"].as_u64().unwrap_or(0);
    let misses = s["deadline_misses"].as_u64().unwrap_or(0);
    let inside = if measured > 0 {
        100.0 * (measured - misses.min(measured)) as f64 / measured as f64
    } else {
        0.0
    };
    let rtt = &s["latency_ns"]["round_trip"];
    json!({
        "rate_hz": rate,
        "wait": wait.to_string(),
        "budget_ns": s["budget_ns"],
        "measured_cycles": measured,
        "deadline_misses": misses,
        "inside_budget_pct": inside,
        "longest_miss_run": s["longest_miss_run"],
        "controller_gaps": s["controller_gaps"],
        "round_trip_ns": rtt,
        "cpu": s["cpu"],
        "steal_ms_per_s": s["steal_ms_per_s"],
        "allocations_in_cycle": s["allocations_in_cycle"],
        "processes": s["processes"],
        "dir": dir,
    })
}

pub fn run(a: &SweepArgs) -> Result<(), Failure> {
    validate(a)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| pair::fresh_run_dir("sweep"));
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::io("create", &out, e))?;
    // Ctrl-C reaches the running pair too (same process group): it ends
    // cleanly, and the sweep keeps the points it has.
    common::rt::install_stop_handler();
    let total = (a.rates.len() * a.waits.len()) as u64;
    let bar = crate::render::progress::bar(total, "bench sweep");
    let mut points = Vec::new();
    // Rates outside, strategies inside: the strategies at one rate are
    // measured minutes apart at most, so drift does not favour one.
    'outer: for &rate in &a.rates {
        for &wait in &a.waits {
            if common::rt::stop_requested() {
                break 'outer;
            }
            bar.set_message(format!("{rate} Hz {wait}"));
            let leaf = format!("pair-{rate}-{wait}");
            let budget_us = a.budget_fraction * 1e6 / rate;
            let mut args: Vec<String> = [
                "--rate",
                &rate.to_string(),
                "--wait",
                &wait.to_string(),
                "--duration",
                &a.duration.to_string(),
                "--budget-us",
                &budget_us.to_string(),
                "--warmup-cycles",
                &a.warmup_cycles.to_string(),
                "--plant-core",
                &a.plant_core.to_string(),
                "--controller-core",
                &a.controller_core.to_string(),
                "--prefix",
                &format!("sweep-{}-{}", std::process::id(), points.len()),
            ]
            .iter()
            .map(|s| s.to_string())
            .collect();
            if a.rt {
                args.push("--rt".into());
            }
            let s = pair::run_child(&out.join(&leaf), &args)?;
            points.push(point(&s, rate, wait, &leaf));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();

    let held: serde_json::Map<String, Value> = a
        .waits
        .iter()
        .map(|w| {
            let w = w.to_string();
            // The highest rate such that it and every lower rate held.
            let mut best: Option<f64> = None;
            let mut mine: Vec<&Value> = points.iter().filter(|p| p["wait"] == w).collect();
            let rate = |p: &Value| p["rate_hz"].as_f64().unwrap_or(f64::NAN);
            mine.sort_by(|x, y| rate(x).total_cmp(&rate(y)));
            for p in mine {
                if p["inside_budget_pct"].as_f64().unwrap_or(0.0) >= a.hold_pct {
                    best = p["rate_hz"].as_f64();
                } else {
                    break;
                }
            }
            (w, json!(best))
        })
        .collect();
    let doc = json!({
        "duration_s": a.duration,
        "budget_fraction": a.budget_fraction,
        "hold_pct": a.hold_pct,
        "points": points,
        "highest_rate_held": held,
        "environment": common::rt::Environment::probe(),
        "cores": { "plant": a.plant_core.to_string(), "controller": a.controller_core.to_string() },
    });
    output::write_json(&out.join("sweep.json"), &doc)?;
    draw(&out.join("sweep.png"), a, &points)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        print_table(&doc, &out);
    }
    Ok(())
}

fn draw(path: &std::path::Path, a: &SweepArgs, points: &[Value]) -> Result<(), Failure> {
    let names: Vec<String> = a.waits.iter().map(|w| w.to_string()).collect();
    let series = |f: &dyn Fn(&Value) -> f64| -> Vec<plot::SweepSeries> {
        names
            .iter()
            .map(|w| {
                let pts = points
                    .iter()
                    .filter(|p| p["wait"] == w.as_str())
                    .map(|p| (p["rate_hz"].as_f64().unwrap_or(f64::NAN), f(p)))
                    .collect();
                (w.as_str(), pts)
            })
            .collect()
    };
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let mut p99 = series(&|p| num(&p["round_trip_ns"]["p99"]) / 1e3);
    // The budget on the same axes: where a p99 line crosses it, ≥ 1 % miss.
    let mut budget: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (num(&p["rate_hz"]), num(&p["budget_ns"]) / 1e3))
        .collect();
    budget.sort_by(|x, y| x.0.total_cmp(&y.0));
    budget.dedup_by(|x, y| x.0 == y.0);
    p99.push(("budget", budget));
    plot::sweep(
        path,
        &series(&|p| 100.0 - num(&p["inside_budget_pct"])),
        &p99,
        &series(&|p| {
            num(&p["cpu"]["plant"]["cpu_per_s"]) + num(&p["cpu"]["controller"]["cpu_per_s"])
        }),
    )
}

fn print_table(doc: &Value, out: &std::path::Path) {
    let us = |v: &Value| v.as_f64().map_or("-".into(), |x| format!("{:.2}", x / 1e3));
    let f2 = |v: &Value| v.as_f64().map_or("-".into(), |x| format!("{x:.2}"));
    println!(
        "{:>8} {:<7}{:>9}{:>15}{:>10}{:>9}{:>9}{:>9}{:>10}{:>8}{:>8}{:>8}{:>7}",
        "rate",
        "wait",
        "budget",
        "misses",
        "inside%",
        "p50",
        "p99",
        "p99.9",
        "max",
        "cpu_p",
        "cpu_c",
        "preempt",
        "steal"
    );
    for p in doc["points"].as_array().into_iter().flatten() {
        let rtt = &p["round_trip_ns"];
        let pre = p["cpu"]["plant"]["involuntary_switches"]
            .as_u64()
            .unwrap_or(0)
            + p["cpu"]["controller"]["involuntary_switches"]
                .as_u64()
                .unwrap_or(0);
        let steal: f64 = p["steal_ms_per_s"]
            .as_object()
            .map_or(0.0, |m| m.values().filter_map(Value::as_f64).sum());
        println!(
            "{:>8} {:<7}{:>9}{:>15}{:>10}{:>9}{:>9}{:>9}{:>10}{:>8}{:>8}{:>8}{:>7.1}",
            p["rate_hz"].as_f64().unwrap_or(f64::NAN),
            p["wait"].as_str().unwrap_or(""),
            us(&p["budget_ns"]),
            format!("{}/{}", p["deadline_misses"], p["measured_cycles"]),
            format!("{:.3}", p["inside_budget_pct"].as_f64().unwrap_or(0.0)),
            us(&rtt["p50"]),
            us(&rtt["p99"]),
            us(&rtt["p999"]),
            us(&rtt["max"]),
            f2(&p["cpu"]["plant"]["cpu_per_s"]),
            f2(&p["cpu"]["controller"]["cpu_per_s"]),
            pre,
            steal
        );
    }
    println!(
        "(rate Hz; budget and latencies µs; cpu_p / cpu_c: CPU seconds per second of loop, plant / controller; preempt: involuntary context switches, both; steal: ms per s the hypervisor took, all cores)"
    );
    let held = &doc["highest_rate_held"];
    if let Some(m) = held.as_object() {
        let text: Vec<String> = m
            .iter()
            .map(|(w, r)| match r.as_f64() {
                Some(r) => format!("{w} {r} Hz"),
                None => format!("{w} none"),
            })
            .collect();
        println!(
            "highest rate held (≥ {} % of cycles inside the budget, and every lower rate too): {}",
            doc["hold_pct"],
            text.join(", ")
        );
    }
    println!("results in {}", out.display());
}
