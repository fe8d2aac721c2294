//! `bench jitter`'s timed loop: wake-ups of the periodic timer alone
//! (clock_nanosleep TIMER_ABSTIME on CLOCK_MONOTONIC), or a spinning
//! thread and the times the CPU was taken from it.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::cli::CoreArg;
use common::rt;
use common::stats::LatencyHistogram;

#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum JitterWait {
    Sleep,
    Spin,
}

/// Times the CPU was away from a spinning thread (hwlatdetect's question).
pub struct Gaps {
    pub count: u64,
    pub total_ns: u64,
    pub longest_ns: u64,
    pub lengths: LatencyHistogram,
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

/// What a run of wake-ups measured.
pub struct Wakeups {
    /// Wake-ups done (fewer than asked after a signal).
    pub done: u64,
    /// Lateness per bucket of 1 µs; later ones count in `overflow`.
    pub bins: Vec<u64>,
    pub overflow: u64,
    pub hist: LatencyHistogram,
    pub min: u64,
    pub max: u64,
    /// Mean lateness (ns).
    pub avg: f64,
    /// Spin mode: the CPU taken away for longer than the gap threshold.
    pub gaps: Gaps,
}

impl Wakeups {
    /// The histogram in cyclictest's format (`<µs> <count>` for the
    /// non-empty buckets, then its summary lines), so that what reads
    /// cyclictest's output reads this tool's too.
    pub fn cyclictest_text(&self) -> String {
        let mut text = String::from("# latency (µs)  count\n");
        for (us, n) in self.bins.iter().enumerate().filter(|(_, n)| **n > 0) {
            text.push_str(&format!("{us:06} {n}\n"));
        }
        text.push_str(&format!("# Min Latencies: {:05}\n", self.min / 1000));
        text.push_str(&format!(
            "# Avg Latencies: {:05}\n",
            (self.avg / 1000.0) as u64
        ));
        text.push_str(&format!("# Max Latencies: {:05}\n", self.max / 1000));
        text.push_str(&format!("# Histogram Overflows: {:05}\n", self.overflow));
        text
    }
}

/// What to time.
pub struct Plan {
    pub period_ns: u64,
    pub cycles: u64,
    pub wait: JitterWait,
    pub gap_ns: u64,
    pub buckets: usize,
    /// The measured core: the progress bar keeps off it where it can.
    pub core: CoreArg,
}

/// `plan.cycles` wake-ups on an absolute schedule, each one's lateness
/// recorded. `progress` is told the wake-ups done four times a second, from
/// a thread of its own off the measured core (the timed loop only stores a
/// counter), and once more at the end.
pub fn measure(plan: &Plan, progress: &(dyn Fn(u64) + Sync)) -> Wakeups {
    // Everything allocated and touched before the first wake-up.
    let mut w = Wakeups {
        done: 0,
        bins: vec![0u64; plan.buckets],
        overflow: 0,
        hist: LatencyHistogram::new(),
        min: u64::MAX,
        max: 0,
        avg: 0.0,
        gaps: Gaps {
            count: 0,
            total_ns: 0,
            longest_ns: 0,
            lengths: LatencyHistogram::new(),
        },
    };
    let mut sum = 0u128;
    let t0 = rt::now_ns() + 1_000_000;
    // Progress is told by a thread of its own, away from the measured core
    // where there is another; the loop only stores a counter.
    let done = AtomicU64::new(0);
    let finished = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            let other = (0..rt::cores_online()).find(|c| Some(*c) != plan.core.get());
            if let Some(c) = other {
                rt::pin_to_core(c);
            }
            while !finished.load(Ordering::Relaxed) {
                progress(done.load(Ordering::Relaxed));
                std::thread::sleep(std::time::Duration::from_millis(250));
            }
            progress(done.load(Ordering::Relaxed));
        });
        for k in 0..plan.cycles {
            if rt::stop_requested() {
                break;
            }
            let t_k = t0 + k * plan.period_ns;
            match plan.wait {
                JitterWait::Sleep => rt::sleep_until_ns(t_k),
                JitterWait::Spin => spin_until_counting(t_k, plan.gap_ns, &mut w.gaps),
            }
            let late = rt::now_ns().saturating_sub(t_k);
            w.hist.record(late);
            match w.bins.get_mut((late / 1000) as usize) {
                Some(b) => *b += 1,
                None => w.overflow += 1,
            }
            w.min = w.min.min(late);
            w.max = w.max.max(late);
            sum += late as u128;
            w.done += 1;
            done.store(w.done, Ordering::Relaxed);
        }
        finished.store(true, Ordering::Relaxed);
    });
    if w.done > 0 {
        w.avg = sum as f64 / w.done as f64;
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cyclictest_text_reads_back_as_cyclictest_output() {
        let mut bins = vec![0u64; 100];
        (bins[3], bins[7]) = (98, 2);
        let w = Wakeups {
            done: 101,
            bins,
            overflow: 1,
            hist: LatencyHistogram::new(),
            min: 3_200,
            max: 150_000,
            avg: 3_900.0,
            gaps: Gaps {
                count: 0,
                total_ns: 0,
                longest_ns: 0,
                lengths: LatencyHistogram::new(),
            },
        };
        let text = w.cyclictest_text();
        assert!(text.contains("000003 98\n000007 2\n"), "{text}");
        assert!(text.ends_with("# Histogram Overflows: 00001\n"), "{text}");
        let d = crate::cyclictest::parse(&text, 100).unwrap();
        assert_eq!((d.count, d.overflow), (101, 1));
        assert_eq!((d.p50_us, d.p99_us, d.max_us), (3.0, 7.0, 150.0));
    }
}
