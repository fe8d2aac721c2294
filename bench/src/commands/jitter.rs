//! `bench jitter`: cyclictest-style wake-up latency of the plant's periodic
//! timer alone (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC), so that a
//! user can tell the machine's jitter from the loop's.

use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::cli::CoreArg;
use common::rt::{self, RtReport};
use common::stats::LatencyHistogram;
use serde_json::json;

use crate::render::output;
use crate::Failure;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum JitterWait {
    Sleep,
    Spin,
}

/// Times the CPU was away from a spinning thread (hwlatdetect's question).
struct Gaps {
    count: u64,
    total_ns: u64,
    longest_ns: u64,
    lengths: LatencyHistogram,
}

/// Busy-waits until `t_ns` like `rt::spin_until_ns`, and records every gap
/// between consecutive clock reads longer than `gap_ns`.
#[inline]
fn spin_until_counting(t_ns: u64, gap_ns: u64, gaps: &mut Gaps) {
    let mut last = rt::now_ns();
    while last < t_ns {
        std::hint::spin_loop();
        let now = rt::now_ns();
        let d = now - last;
        if d > gap_ns {
            gaps.count += 1;
            gaps.total_ns += d;
            gaps.longest_ns = gaps.longest_ns.max(d);
            gaps.lengths.record(d);
        }
        last = now;
    }
}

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
    /// Folder for jitter.json, jitter.hgrm, histogram.txt and jitter.png.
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
    if !(args.gap_us.is_finite() && args.gap_us > 0.0) {
        return Err(Failure::Usage(format!(
            "--gap-us {}: must be positive",
            args.gap_us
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
            .map_err(|e| Failure::io("create", dir, e))?;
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
    let gap_ns = (args.gap_us * 1e3) as u64;
    let mut gaps = Gaps {
        count: 0,
        total_ns: 0,
        longest_ns: 0,
        lengths: LatencyHistogram::new(),
    };
    let t0 = rt::now_ns() + 1_000_000;
    let mut done = 0u64;
    // The bar is drawn by a thread of its own, away from the measured core
    // where there is another; the loop only stores a counter.
    let progress = AtomicU64::new(0);
    let finished = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let other = (0..rt::cores_online()).find(|c| Some(*c) != args.core.get());
            if let Some(c) = other {
                rt::pin_to_core(c);
            }
            let bar = crate::render::progress::bar(cycles, "bench jitter");
            while !finished.load(Ordering::Relaxed) {
                bar.set_position(progress.load(Ordering::Relaxed));
                std::thread::sleep(std::time::Duration::from_millis(250));
            }
            bar.finish_and_clear();
        });
        for k in 0..cycles {
            if rt::stop_requested() {
                break;
            }
            let t_k = t0 + k * period_ns;
            match args.wait {
                JitterWait::Sleep => rt::sleep_until_ns(t_k),
                JitterWait::Spin => spin_until_counting(t_k, gap_ns, &mut gaps),
            }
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
            progress.store(done, Ordering::Relaxed);
        }
        finished.store(true, Ordering::Relaxed);
    });
    let avg = if done > 0 {
        sum as f64 / done as f64
    } else {
        0.0
    };
    let s = hist.summary();
    let wall_s = done as f64 / args.rate;
    let g = gaps.lengths.summary();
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
            "wait": format!("{:?}", args.wait).to_lowercase(),
            "wakeups": done,
            "cpu_gaps": (args.wait == JitterWait::Spin).then(|| json!({
                "threshold_ns": gap_ns,
                "count": gaps.count,
                "per_s": gaps.count as f64 / wall_s.max(1e-9),
                "total_ns": gaps.total_ns,
                "ms_per_s": gaps.total_ns as f64 / 1e6 / wall_s.max(1e-9),
                "longest_ns": gaps.longest_ns,
                "length_ns": g,
            })),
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
            .map_err(|e| Failure::io("write", dir, e))?;
        if args.wait == JitterWait::Spin {
            common::report::write_hgrm(dir, "cpu_gaps", &gaps.lengths)
                .map_err(|e| Failure::io("write", dir, e))?;
        }
        // cyclictest's histogram format: "<µs> <count>", non-empty buckets.
        let path = dir.join("histogram.txt");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&path)
                .map_err(|e| Failure::io("create", &path, e))?,
        );
        let w = |f: &mut std::io::BufWriter<std::fs::File>, line: String| {
            writeln!(f, "{line}")
                .map_err(|e| Failure::io("write", &path, e))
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
            .map_err(|e| Failure::io("write", &path, e))?;
        crate::render::plot::wakeup_histogram(
            &dir.join("jitter.png"),
            &format!(
                "timer wake-up latency at {} Hz ({done} wake-ups, {overflow} over {} µs)",
                args.rate, args.buckets
            ),
            &bins,
        )?;
    }
    Ok(())
}
