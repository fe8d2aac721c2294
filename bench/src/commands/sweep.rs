//! `bench sweep`: the closed loop at each rate and wait strategy, one
//! `bench pair` run per point, into one table and one picture — misses
//! against the budget, round-trip percentiles and the CPU each process
//! burns per second, and the highest rate each strategy holds.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::cli::CoreArg;
use common::report::summary::{Allocations, ByProcess, PinnedCores};
use common::report::{self, Document, PairSummary};
use common::rt::{CpuReport, Environment};
use common::stats::Summary;
use common::wait::WaitStrategy;
use serde::{Deserialize, Serialize};

use crate::render::{output, plot};
use crate::Failure;
use flexjoint_launch::{default_spec, fresh_run_dir, Launch};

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
    /// The PM QoS CPU wake-up latency request each process holds (µs), or off.
    #[arg(long, default_value = "0", value_name = "US|off", value_parser = |s: &str| s.parse::<common::rt::CpuLatency>())]
    pub cpu_latency: common::rt::CpuLatency,
    /// Results folder (sweep.json, sweep.png, one pair-* folder per point),
    /// created if missing; default a fresh folder under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print sweep.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn validate(a: &SweepArgs) -> Result<(), Failure> {
    if a.rates.is_empty() || a.waits.is_empty() {
        return Err(Failure::input(
            "--rates and --waits",
            "need at least one value",
        ));
    }
    for r in &a.rates {
        if !(r.is_finite() && *r > 0.0 && *r <= 100_000.0) {
            return Err(Failure::input(
                "--rates",
                format!("{r} Hz is not a loop rate (0 < rate ≤ 100000)"),
            ));
        }
    }
    if !(a.duration.is_finite() && a.duration > 0.0) {
        return Err(Failure::flag(
            "--duration",
            a.duration,
            "must be a positive number of seconds",
        ));
    }
    if !(a.budget_fraction > 0.0 && a.budget_fraction <= 1.0) {
        return Err(Failure::flag(
            "--budget-fraction",
            a.budget_fraction,
            "must be in (0, 1]",
        ));
    }
    if !(a.hold_pct > 0.0 && a.hold_pct <= 100.0) {
        return Err(Failure::flag(
            "--hold-pct",
            a.hold_pct,
            "must be in (0, 100]",
        ));
    }
    Ok(())
}

/// One point of the sweep (a row of sweep.json), from its `bench pair` summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub rate_hz: f64,
    pub wait: WaitStrategy,
    pub budget_ns: u64,
    pub measured_cycles: u64,
    pub deadline_misses: u64,
    pub inside_budget_pct: f64,
    pub longest_miss_run: u64,
    pub controller_gaps: Option<u64>,
    pub round_trip_ns: Option<Summary>,
    pub cpu: ByProcess<CpuReport>,
    pub steal_ms_per_s: BTreeMap<String, f64>,
    pub allocations_in_cycle: Allocations,
    pub processes: BTreeMap<String, String>,
    pub dir: String,
}

impl Point {
    fn new(s: PairSummary, rate: f64, wait: WaitStrategy, dir: &str) -> Self {
        let measured = s.measured_cycles();
        let inside = if measured > 0 {
            100.0 * (measured - s.plant.deadline_misses.min(measured)) as f64 / measured as f64
        } else {
            0.0
        };
        Self {
            rate_hz: rate,
            wait,
            budget_ns: s.plant.budget_ns,
            measured_cycles: measured,
            deadline_misses: s.plant.deadline_misses,
            inside_budget_pct: inside,
            longest_miss_run: s.plant.longest_miss_run,
            controller_gaps: s.controller.as_ref().map(|c| c.gaps),
            round_trip_ns: s.round_trip().copied(),
            cpu: s.cpu(),
            allocations_in_cycle: s.allocations(),
            steal_ms_per_s: s.steal_ms_per_s,
            processes: s.processes,
            dir: dir.to_string(),
        }
    }

    /// CPU seconds per second of loop of both processes.
    fn cpu_per_s(&self) -> f64 {
        self.cpu.plant.cpu_per_s + self.cpu.controller.map_or(f64::NAN, |c| c.cpu_per_s)
    }
}

/// sweep.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    pub schema_version: u32,
    pub duration_s: f64,
    pub rt: bool,
    pub cpu_latency: common::rt::CpuLatency,
    pub budget_fraction: f64,
    pub hold_pct: f64,
    pub points: Vec<Point>,
    pub highest_rate_held: BTreeMap<String, Option<f64>>,
    pub environment: Environment,
    pub cores: PinnedCores,
}

common::report::document!(Sweep, "bench sweep's sweep.json", 1);

pub fn run(a: &SweepArgs) -> Result<(), Failure> {
    validate(a)?;
    let out = a.out.clone().unwrap_or_else(|| fresh_run_dir("sweep"));
    std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
    // Ctrl-C reaches the running pair too (same process group): it ends
    // cleanly, and the sweep keeps the points it has.
    common::rt::install_stop_handler();
    let points = measure(a, &out)?;
    let doc = Sweep {
        schema_version: Sweep::SCHEMA_VERSION,
        duration_s: a.duration,
        rt: a.rt,
        cpu_latency: a.cpu_latency,
        budget_fraction: a.budget_fraction,
        hold_pct: a.hold_pct,
        highest_rate_held: highest_rates_held(a, &points),
        points,
        environment: Environment::probe(),
        cores: PinnedCores {
            plant: a.plant_core.to_string(),
            controller: a.controller_core.to_string(),
        },
    };
    output::write_json(&out.join(report::SWEEP_REPORT), &doc)?;
    draw(&out.join(report::SWEEP_PLOT), a, &doc.points)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        print_table(&doc, &out);
    }
    Ok(())
}

/// One `bench pair` run per point: rates outside, strategies inside, so
/// that the strategies at one rate are measured minutes apart at most and
/// drift favours none.
fn measure(a: &SweepArgs, out: &Path) -> Result<Vec<Point>, Failure> {
    let total = (a.rates.len() * a.waits.len()) as u64;
    let bar = crate::render::progress::bar(total, "bench sweep");
    let mut points = Vec::new();
    'outer: for &rate in &a.rates {
        for &wait in &a.waits {
            if common::rt::stop_requested() {
                break 'outer;
            }
            bar.set_message(format!("{rate} Hz {wait}"));
            let leaf = format!("pair-{rate}-{wait}");
            let prefix = format!("sweep-{}-{}", std::process::id(), points.len());
            let mut spec = default_spec(prefix, rate, a.duration);
            spec.wait = wait;
            spec.budget_us = Some(a.budget_fraction * 1e6 / rate);
            spec.warmup_cycles = a.warmup_cycles;
            spec.cores.plant = a.plant_core.get();
            spec.cores.controller = a.controller_core.get();
            spec.rt = a.rt;
            spec.cpu_latency = a.cpu_latency;
            let s = crate::point::run("sweep", &out.join(&leaf), Launch::new(spec))?;
            points.push(Point::new(s, rate, wait, &leaf));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok(points)
}

/// For each strategy, the highest rate such that it and every lower rate held.
fn highest_rates_held(a: &SweepArgs, points: &[Point]) -> BTreeMap<String, Option<f64>> {
    a.waits
        .iter()
        .map(|&w| {
            let mut mine: Vec<&Point> = points.iter().filter(|p| p.wait == w).collect();
            mine.sort_by(|x, y| x.rate_hz.total_cmp(&y.rate_hz));
            let best = mine
                .iter()
                .take_while(|p| p.inside_budget_pct >= a.hold_pct)
                .last()
                .map(|p| p.rate_hz);
            (w.to_string(), best)
        })
        .collect()
}

fn draw(path: &Path, a: &SweepArgs, points: &[Point]) -> Result<(), Failure> {
    let names: Vec<String> = a.waits.iter().map(|w| w.to_string()).collect();
    let series = |f: &dyn Fn(&Point) -> f64| -> Vec<plot::SweepSeries> {
        names
            .iter()
            .zip(&a.waits)
            .map(|(name, &w)| {
                let pts = points
                    .iter()
                    .filter(|p| p.wait == w)
                    .map(|p| (p.rate_hz, f(p)))
                    .collect();
                (name.as_str(), pts)
            })
            .collect()
    };
    let p99_us = |p: &Point| p.round_trip_ns.map_or(f64::NAN, |r| r.p99 as f64 / 1e3);
    let mut p99 = series(&p99_us);
    // The budget on the same axes: where a p99 line crosses it, ≥ 1 % miss.
    let mut budget: Vec<(f64, f64)> = points
        .iter()
        .map(|p| (p.rate_hz, p.budget_ns as f64 / 1e3))
        .collect();
    budget.sort_by(|x, y| x.0.total_cmp(&y.0));
    budget.dedup_by(|x, y| x.0 == y.0);
    p99.push(("budget", budget));
    plot::sweep(
        path,
        &series(&|p| 100.0 - p.inside_budget_pct),
        &p99,
        &series(&Point::cpu_per_s),
    )
}

fn print_table(doc: &Sweep, out: &Path) {
    let us = |v: Option<u64>| v.map_or("-".into(), |x| format!("{:.2}", x as f64 / 1e3));
    let f2 = |v: Option<f64>| v.map_or("-".into(), |x| format!("{x:.2}"));
    println!(
        "bench sweep: {} s a point, {}, PM QoS request {}",
        doc.duration_s,
        if doc.rt { "SCHED_FIFO" } else { "SCHED_OTHER" },
        doc.cpu_latency
    );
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
    for p in &doc.points {
        let rtt = |f: fn(&Summary) -> u64| us(p.round_trip_ns.as_ref().map(f));
        let controller = p.cpu.controller.as_ref();
        let pre = controller.map_or("-".into(), |c| {
            (p.cpu.plant.involuntary_switches + c.involuntary_switches).to_string()
        });
        let steal: f64 = p.steal_ms_per_s.values().sum();
        println!(
            "{:>8} {:<7}{:>9}{:>15}{:>10}{:>9}{:>9}{:>9}{:>10}{:>8}{:>8}{:>8}{:>7.1}",
            p.rate_hz,
            p.wait.to_string(),
            us(Some(p.budget_ns)),
            format!("{}/{}", p.deadline_misses, p.measured_cycles),
            format!("{:.3}", p.inside_budget_pct),
            rtt(|s| s.p50),
            rtt(|s| s.p99),
            rtt(|s| s.p999),
            rtt(|s| s.max),
            f2(Some(p.cpu.plant.cpu_per_s)),
            f2(controller.map(|c| c.cpu_per_s)),
            pre,
            steal
        );
    }
    println!(
        "(rate Hz; budget and latencies µs; cpu_p / cpu_c: CPU seconds per second of loop, plant / controller; preempt: involuntary context switches, both; steal: ms per s the hypervisor took, all cores)"
    );
    let text: Vec<String> = doc
        .highest_rate_held
        .iter()
        .map(|(w, r)| match r {
            Some(r) => format!("{w} {r} Hz"),
            None => format!("{w} none"),
        })
        .collect();
    println!(
        "highest rate held (≥ {} % of cycles inside the budget, and every lower rate too): {}",
        serde_json::to_string(&doc.hold_pct).unwrap_or_default(),
        text.join(", ")
    );
    println!("results in {}", out.display());
}
