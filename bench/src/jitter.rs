//! `bench jitter`: cyclictest-style wake-up latency of the plant's periodic
//! timer alone (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC), so that a
//! user can tell the machine's jitter from the loop's.

use std::io::Write;
use std::path::PathBuf;

use common::cli::CoreArg;
use common::rt::{self, RtReport};
use common::stats::LatencyHistogram;
use serde_json::json;

use crate::{output, Failure};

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
    /// Histogram buckets of 1 µs; longer wake-ups count as overflow.
    #[arg(long, default_value_t = 10_000)]
    pub buckets: usize,
    /// Folder for jitter.json, jitter.hgrm and histogram.txt.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

pub fn run(args: &JitterArgs) -> Result<(), Failure> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        return Err(Failure::Usage(format!(
            "--rate {}: must be in (0, 100000] Hz",
            args.rate
        )));
    }
    if !(args.duration.is_finite() && args.duration > 0.0) {
        return Err(Failure::Usage(format!(
            "--duration {}: must be positive",
            args.duration
        )));
    }
    if args.buckets == 0 || args.buckets > 10_000_000 {
        return Err(Failure::Usage(format!(
            "--buckets {}: must be in 1..=10000000",
            args.buckets
        )));
    }
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::Run(format!("cannot create {}: {e}", dir.display())))?;
    }
    let period_ns = (1e9 / args.rate).round() as u64;
    let cycles = (args.duration * args.rate).round().max(1.0) as u64;
    let report = RtReport::apply(args.core.get(), args.rt, args.priority);
    for s in &report.steps {
        eprintln!("bench jitter: {s}");
    }
    rt::install_stop_handler();
    // Everything allocated and touched before the first wake-up.
    let mut bins = vec![0u64; args.buckets];
    let mut overflow = 0u64;
    let mut hist = LatencyHistogram::new();
    let (mut min, mut max, mut sum) = (u64::MAX, 0u64, 0u128);
    let t0 = rt::now_ns() + 1_000_000;
    let mut done = 0u64;
    for k in 0..cycles {
        if rt::stop_requested() {
            break;
        }
        let t_k = t0 + k * period_ns;
        rt::sleep_until_ns(t_k);
        let late = rt::now_ns().saturating_sub(t_k);
        hist.record(late);
        let us = (late / 1000) as usize;
        match bins.get_mut(us) {
            Some(b) => *b += 1,
            None => overflow += 1,
        }
        min = min.min(late);
        max = max.max(late);
        sum += late as u128;
        done += 1;
    }
    let avg = if done > 0 {
        sum as f64 / done as f64
    } else {
        0.0
    };
    let s = hist.summary();
    println!(
        "bench jitter: {done} wake-ups at {} Hz: min {:.2} µs, avg {:.2} µs, max {:.2} µs; p50 {:.2} p99 {:.2} p99.9 {:.2} µs; {overflow} over {} µs",
        args.rate,
        min as f64 / 1e3,
        avg / 1e3,
        max as f64 / 1e3,
        s.p50 as f64 / 1e3,
        s.p99 as f64 / 1e3,
        s.p999 as f64 / 1e3,
        args.buckets
    );
    if let Some(dir) = &args.out {
        let doc = json!({
            "rate_hz": args.rate,
            "wakeups": done,
            "min_ns": min,
            "avg_ns": avg,
            "max_ns": max,
            "overflow": overflow,
            "bucket_us": 1,
            "buckets": args.buckets,
            "latency_ns": s,
            "rt": report.steps,
            "environment": rt::Environment::probe(),
        });
        output::write_json(&dir.join("jitter.json"), &doc)?;
        common::report::write_hgrm(dir, "jitter", &hist)
            .map_err(|e| Failure::Run(format!("cannot write {}: {e}", dir.display())))?;
        // cyclictest's histogram format: "<µs> <count>", non-empty buckets.
        let path = dir.join("histogram.txt");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&path)
                .map_err(|e| Failure::Run(format!("cannot create {}: {e}", path.display())))?,
        );
        let w = |f: &mut std::io::BufWriter<std::fs::File>, line: String| {
            writeln!(f, "{line}")
                .map_err(|e| Failure::Run(format!("cannot write {}: {e}", path.display())))
        };
        w(&mut f, "# latency (µs)  count".into())?;
        for (us, n) in bins.iter().enumerate().filter(|(_, n)| **n > 0) {
            w(&mut f, format!("{us:06} {n}"))?;
        }
        w(&mut f, format!("# Min Latencies: {:05}", min / 1000))?;
        w(
            &mut f,
            format!("# Avg Latencies: {:05}", (avg / 1000.0) as u64),
        )?;
        w(&mut f, format!("# Max Latencies: {:05}", max / 1000))?;
        w(&mut f, format!("# Histogram Overflows: {overflow:05}"))?;
        f.flush()
            .map_err(|e| Failure::Run(format!("cannot write {}: {e}", path.display())))?;
    }
    Ok(())
}
