//! Hypervisor steal, sampled once a second from `/proc/stat` by a thread of
//! its own; the cycle reads one atomic flag (no I/O, no syscall).
//!
//! A guest's vCPU that the host deschedules shows up as `steal` time: to
//! the loop it looks like a process that stopped running for no reason.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

static STOLEN_LAST_SECOND: AtomicBool = AtomicBool::new(false);
static STOLEN_SECONDS: AtomicU64 = AtomicU64::new(0);
static STOLEN_TICKS: AtomicU64 = AtomicU64::new(0);

/// Whether the last whole second the sampler saw had steal time (false
/// when no sampler runs or the kernel shows none).
#[inline(always)]
pub fn stolen_last_second() -> bool {
    STOLEN_LAST_SECOND.load(Ordering::Relaxed)
}

/// Seconds with steal, and the steal in clock ticks (USER_HZ), since the sampler started.
pub fn stolen_so_far() -> (u64, u64) {
    (
        STOLEN_SECONDS.load(Ordering::Relaxed),
        STOLEN_TICKS.load(Ordering::Relaxed),
    )
}

/// The machine-wide steal column of `/proc/stat`'s `cpu` line (ticks).
pub fn read_steal() -> Option<u64> {
    parse_steal(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// The 8th value of the `cpu ` line: user nice system idle iowait irq softirq steal.
pub fn parse_steal(stat: &str) -> Option<u64> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    line.split_whitespace().nth(8)?.parse().ok()
}

/// What [`start_sampler`] could do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StealSampler {
    Running,
    /// `/proc/stat` shows no steal column (not Linux, or too old a kernel).
    Unavailable,
}

impl std::fmt::Display for StealSampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StealSampler::Running => f.write_str("steal sampler: /proc/stat once a second"),
            StealSampler::Unavailable => {
                f.write_str("steal sampler: unavailable (no steal column in /proc/stat)")
            }
        }
    }
}

/// Starts the once-a-second sampler (a detached thread). It must run where
/// the loop does not: start it before the cycle thread pins itself and
/// takes SCHED_FIFO ([`crate::sched::keep_helpers_off`], then
/// [`crate::sched::RtReport::apply`]), which a thread inherits from the one
/// that spawns it (tests/tests/threads.rs reads where it runs).
pub fn start_sampler() -> StealSampler {
    let Some(mut last) = read_steal() else {
        return StealSampler::Unavailable;
    };
    let spawned = std::thread::Builder::new()
        .name("steal-sampler".into())
        .spawn(move || loop {
            std::thread::sleep(Duration::from_secs(1));
            let Some(now) = read_steal() else { continue };
            let d = now.saturating_sub(last);
            last = now;
            STOLEN_LAST_SECOND.store(d > 0, Ordering::Relaxed);
            if d > 0 {
                STOLEN_SECONDS.fetch_add(1, Ordering::Relaxed);
                STOLEN_TICKS.fetch_add(d, Ordering::Relaxed);
            }
        });
    match spawned {
        Ok(_) => StealSampler::Running,
        Err(_) => StealSampler::Unavailable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steal_column_is_the_eighth_value_of_the_cpu_line() {
        let stat = "cpu  10 20 30 40 50 60 70 88 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n";
        assert_eq!(parse_steal(stat), Some(88));
        assert_eq!(parse_steal("cpu  1 2 3\n"), None);
        assert_eq!(parse_steal("intr 5\n"), None);
    }

    #[test]
    fn this_kernel_shows_a_steal_column() {
        assert!(read_steal().is_some(), "no steal column in /proc/stat");
    }
}
