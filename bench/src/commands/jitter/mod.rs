//! `bench jitter`: cyclictest-style wake-up latency of the plant's periodic
//! timer alone, so that a user can tell the machine's jitter from the loop's.

pub mod vs_cyclictest;

use std::path::{Path, PathBuf};

use common::cli::CoreArg;
use common::config::SimConfig;
use common::report as files;
use common::report::Document;
use common::rt::RtStep;
use common::rt::{self, RtReport};
use common::stats::Summary;
use serde::{Deserialize, Serialize};

use crate::render::{output, plot, progress};
use crate::Failure;
use flexjoint_measure::jitter::{self, JitterWait, Plan, Wakeups};

#[derive(clap::Args)]
pub struct JitterArgs {
    /// Timer rate (Hz).
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Run length (s).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Core to pin to, or none.
    #[arg(long, default_value = "0")]
    pub core: CoreArg,
    /// mlockall and SCHED_FIFO (each step reports what it could do).
    #[arg(long)]
    pub rt: bool,
    #[arg(long, default_value_t = 80, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub priority: i32,
    /// Hold a PM QoS CPU wake-up latency request of this many µs while
    /// measuring (as cyclictest does by default), or off (cyclictest's --laptop).
    #[arg(long, default_value = "0", value_name = "US|off", value_parser = |s: &str| s.parse::<rt::CpuLatency>())]
    pub cpu_latency: rt::CpuLatency,
    /// How to wait for each period: `sleep` (clock_nanosleep, cyclictest) or
    /// `spin` (busy-read the clock, as the loop's spin wait does; also
    /// counts every time the CPU was taken away for longer than --gap-us).
    #[arg(long, value_enum, default_value = "sleep")]
    pub wait: JitterWait,
    /// Spin mode: a gap between two consecutive clock reads longer than
    /// this (µs) is counted as the CPU taken away (interrupt, preemption,
    /// hypervisor).
    #[arg(long, default_value_t = 10.0, value_name = "US")]
    pub gap_us: f64,
    /// Histogram buckets of 1 µs; longer wake-ups count as overflow.
    #[arg(long, default_value_t = 10_000)]
    pub buckets: usize,
    /// Run cyclictest and bench jitter alternately, --rounds times each, with
    /// the same settings (rate, core, policy, priority, duration, PM QoS
    /// request), and print both distributions and their ratios.
    #[arg(long)]
    pub vs_cyclictest: bool,
    /// Rounds of each tool with --vs-cyclictest.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub rounds: u32,
    /// Folder for jitter.json, jitter.hgrm, histogram.txt and jitter.png,
    /// created if missing.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn validate(args: &JitterArgs) -> Result<(), Failure> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        return Err(Failure::flag(
            "--rate",
            args.rate,
            "must be in (0, 100000] Hz",
        ));
    }
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(Failure::flag(
            "--duration",
            args.duration,
            "must be positive",
        ));
    }
    if !(args.gap_us.is_finite() && args.gap_us > 0.0) {
        return Err(Failure::flag("--gap-us", args.gap_us, "must be positive"));
    }
    if args.vs_cyclictest && args.wait != JitterWait::Sleep {
        return Err(Failure::input(
            "--vs-cyclictest",
            "cyclictest sleeps; it compares with --wait sleep only",
        ));
    }
    if args.buckets == 0 || args.buckets > 10_000_000 {
        return Err(Failure::flag(
            "--buckets",
            args.buckets,
            "must be in 1..=10000000",
        ));
    }
    Ok(())
}

pub fn run(args: &JitterArgs) -> Result<(), Failure> {
    if args.vs_cyclictest {
        return vs_cyclictest::run(args);
    }
    validate(args)?;
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).map_err(|e| Failure::io("create", dir, e))?;
    }
    let sim = SimConfig {
        rate: args.rate,
        ..SimConfig::default()
    };
    let plan = Plan {
        period_ns: sim.period_ns(),
        cycles: (args.duration * args.rate).round().max(1.0) as u64,
        wait: args.wait,
        gap_ns: (args.gap_us * 1e3) as u64,
        buckets: args.buckets,
        core: args.core,
    };
    let report =
        RtReport::apply(args.core.get(), args.rt, args.priority).hold_cpu_latency(args.cpu_latency);
    for s in &report.steps {
        eprintln!("bench jitter: {s}");
    }
    rt::install_stop_handler();
    let bar = progress::bar(plan.cycles, "bench jitter");
    let w = jitter::measure(&plan, &|done| bar.set_position(done));
    bar.finish_and_clear();
    print(args, &w);
    if let Some(dir) = &args.out {
        write(dir, args, &plan, &w, &report)?;
    }
    Ok(())
}

fn print(args: &JitterArgs, w: &Wakeups) {
    let s = w.hist.summary();
    let wall_s = w.done as f64 / args.rate;
    let (gaps, g) = (&w.gaps, w.gaps.lengths.summary());
    if args.wait == JitterWait::Spin {
        println!(
            "bench jitter: the CPU was taken from the spinning thread {} times for more than {} µs ({:.1} per s), {:.3} ms per s in all; gap p50 {:.1} µs, p99 {:.1} µs, longest {:.1} µs",
            gaps.count,
            args.gap_us,
            gaps.count as f64 / wall_s.max(1e-9),
            gaps.total_ns as f64 / 1e6 / wall_s.max(1e-9),
            g.p50 as f64 / 1e3,
            g.p99 as f64 / 1e3,
            gaps.longest_ns as f64 / 1e3
        );
    }
    println!(
        "bench jitter: {} wake-ups at {} Hz: min {:.2} µs, avg {:.2} µs, max {:.2} µs; p50 {:.2} p99 {:.2} p99.9 {:.2} µs; {} over {} µs",
        w.done,
        args.rate,
        w.min as f64 / 1e3,
        w.avg / 1e3,
        w.max as f64 / 1e3,
        s.p50 as f64 / 1e3,
        s.p99 as f64 / 1e3,
        s.p999 as f64 / 1e3,
        w.overflow,
        args.buckets
    );
}

/// jitter.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JitterReport {
    pub schema_version: u32,
    pub rate_hz: f64,
    pub wait: JitterWait,
    pub wakeups: u64,
    /// With `--wait spin`: the times the CPU was taken from the thread.
    pub cpu_gaps: Option<CpuGaps>,
    pub min_ns: u64,
    pub avg_ns: f64,
    pub max_ns: u64,
    /// Wake-ups later than the last bucket.
    pub overflow: u64,
    pub bucket_us: u64,
    pub buckets: usize,
    pub latency_ns: Summary,
    pub rt: Vec<RtStep>,
    pub environment: rt::Environment,
}

/// The CPU taken from a spinning thread, longer than `threshold_ns` a time.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CpuGaps {
    pub threshold_ns: u64,
    pub count: u64,
    pub per_s: f64,
    pub total_ns: u64,
    pub ms_per_s: f64,
    pub longest_ns: u64,
    pub length_ns: Summary,
}

common::report::document!(JitterReport, "bench jitter's jitter.json", 1);

impl JitterReport {
    fn new(args: &JitterArgs, plan: &Plan, w: &Wakeups, report: &RtReport) -> Self {
        let wall_s = (w.done as f64 / args.rate).max(1e-9);
        let gaps = &w.gaps;
        Self {
            schema_version: Self::SCHEMA_VERSION,
            rate_hz: args.rate,
            wait: args.wait,
            wakeups: w.done,
            cpu_gaps: (args.wait == JitterWait::Spin).then(|| CpuGaps {
                threshold_ns: plan.gap_ns,
                count: gaps.count,
                per_s: gaps.count as f64 / wall_s,
                total_ns: gaps.total_ns,
                ms_per_s: gaps.total_ns as f64 / 1e6 / wall_s,
                longest_ns: gaps.longest_ns,
                length_ns: gaps.lengths.summary(),
            }),
            min_ns: w.min,
            avg_ns: w.avg,
            max_ns: w.max,
            overflow: w.overflow,
            bucket_us: 1,
            buckets: args.buckets,
            latency_ns: w.hist.summary(),
            rt: report.steps.clone(),
            environment: rt::Environment::probe(),
        }
    }
}

/// jitter.json, the histograms, histogram.txt and jitter.png.
fn write(
    dir: &Path,
    args: &JitterArgs,
    plan: &Plan,
    w: &Wakeups,
    report: &RtReport,
) -> Result<(), Failure> {
    let gaps = &w.gaps;
    let doc = JitterReport::new(args, plan, w, report);
    output::write_json(&dir.join(files::JITTER_REPORT), &doc)?;
    let hgrm = |name: &str, h| {
        files::write_hgrm(dir, name, h)
            .map_err(|e| Failure::io("write", &dir.join(format!("{name}.hgrm")), e))
    };
    hgrm(files::JITTER_HISTOGRAM, &w.hist)?;
    if args.wait == JitterWait::Spin {
        hgrm(files::CPU_GAPS_HISTOGRAM, &gaps.lengths)?;
    }
    let text = dir.join(files::JITTER_TEXT);
    std::fs::write(&text, w.cyclictest_text()).map_err(|e| Failure::io("write", &text, e))?;
    plot::wakeup_histogram(
        &dir.join(files::JITTER_PLOT),
        &format!(
            "timer wake-up latency at {} Hz ({} wake-ups, {} over {} µs)",
            args.rate, w.done, w.overflow, args.buckets
        ),
        &w.bins,
    )
}
