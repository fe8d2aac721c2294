//! What the loop cost the machine: CPU time and context switches.

use serde::{Deserialize, Serialize};

use crate::time::now_ns;

/// The calling thread's CPU time and context switches (getrusage
/// RUSAGE_THREAD), read on the loop thread before the first cycle and after
/// the last: what the loop cost the machine. The process's other threads
/// (the flight recorder's writer, the recording spool, the steal sampler)
/// sleep and wake on their own and are not the loop's.
#[derive(Clone, Copy, Debug, Default)]
pub struct CpuUsage {
    user_ns: u64,
    sys_ns: u64,
    voluntary_switches: u64,
    involuntary_switches: u64,
    wall_ns: u64,
}

/// CPU used over an interval, per second of wall time.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct CpuReport {
    pub wall_s: f64,
    pub user_s: f64,
    pub sys_s: f64,
    /// (user + sys) / wall: 1.0 is one core busy all the time (a spin wait).
    pub cpu_per_s: f64,
    /// Times the process gave up the CPU (sleeps, blocking waits).
    pub voluntary_switches: u64,
    /// Times the scheduler took the CPU away (preemption: the loop's enemy).
    pub involuntary_switches: u64,
}

impl CpuUsage {
    pub fn now() -> Self {
        // SAFETY: ru is a valid out-pointer for getrusage.
        let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
        unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
        let ns = |t: libc::timeval| t.tv_sec as u64 * 1_000_000_000 + t.tv_usec as u64 * 1_000;
        Self {
            user_ns: ns(ru.ru_utime),
            sys_ns: ns(ru.ru_stime),
            voluntary_switches: ru.ru_nvcsw as u64,
            involuntary_switches: ru.ru_nivcsw as u64,
            wall_ns: now_ns(),
        }
    }

    /// What was used between `self` and now.
    pub fn since(&self) -> CpuReport {
        let end = Self::now();
        let wall_s = end.wall_ns.saturating_sub(self.wall_ns) as f64 / 1e9;
        let user_s = end.user_ns.saturating_sub(self.user_ns) as f64 / 1e9;
        let sys_s = end.sys_ns.saturating_sub(self.sys_ns) as f64 / 1e9;
        CpuReport {
            wall_s,
            user_s,
            sys_s,
            cpu_per_s: if wall_s > 0.0 {
                (user_s + sys_s) / wall_s
            } else {
                0.0
            },
            voluntary_switches: end
                .voluntary_switches
                .saturating_sub(self.voluntary_switches),
            involuntary_switches: end
                .involuntary_switches
                .saturating_sub(self.involuntary_switches),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::{sleep_until_ns, spin_until_ns};

    #[test]
    fn cpu_usage_counts_a_busy_wait_and_a_sleep() {
        let before = CpuUsage::now();
        spin_until_ns(now_ns() + 30_000_000);
        let busy = before.since();
        assert!(busy.user_s + busy.sys_s > 0.0, "{busy:?}");
        assert!(busy.wall_s >= 0.03, "{busy:?}");
        let before = CpuUsage::now();
        for _ in 0..5 {
            sleep_until_ns(now_ns() + 2_000_000);
        }
        // Each sleep gives the CPU up: at least one voluntary switch per sleep.
        assert!(before.since().voluntary_switches >= 5);
    }
}

#[cfg(test)]
mod thread_tests {
    use super::*;
    use crate::time::sleep_until_ns;

    #[test]
    fn another_threads_sleeps_are_not_this_threads_switches() {
        let before = CpuUsage::now();
        std::thread::spawn(|| {
            for _ in 0..20 {
                sleep_until_ns(now_ns() + 1_000_000);
            }
        })
        .join()
        .unwrap();
        // join() itself may block once or twice; 20 sleeps would show.
        assert!(before.since().voluntary_switches < 20);
    }
}
