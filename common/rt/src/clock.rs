//! The loop's notion of time, injected: CLOCK_MONOTONIC in a process, a
//! hand-driven clock in the runner's tests.

use crate::{signals, time};

/// How the plant waits for the start of its next cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wake {
    /// Busy-wait to the instant.
    Spin,
    /// Sleep to the instant (clock_nanosleep, absolute).
    Sleep,
    /// Sleep to `margin_ns` before it, then spin.
    Hybrid { margin_ns: u64 },
}

/// A monotonic clock in nanoseconds that can wait for an instant and tells
/// whether the run was asked to stop.
pub trait Clock {
    fn now_ns(&self) -> u64;
    /// Returns at or after `t_ns` (or earlier on a stop request, when sleeping).
    fn wait_until(&self, t_ns: u64, how: Wake);
    fn stop_requested(&self) -> bool;

    /// [`Self::wait_until`], running `warm` once before it spins or sleeps
    /// to `t_ns`; a hybrid wait sleeps first, then warms, then spins, so
    /// that what runs at `t_ns` (the sample's loan) is hot after the sleep.
    #[inline]
    fn wait_until_warm(&self, t_ns: u64, how: Wake, warm: impl FnOnce()) {
        match how {
            Wake::Hybrid { margin_ns } => {
                self.wait_until(t_ns.saturating_sub(margin_ns), Wake::Sleep);
                warm();
                self.wait_until(t_ns, Wake::Spin);
            }
            _ => {
                warm();
                self.wait_until(t_ns, how);
            }
        }
    }
}

/// CLOCK_MONOTONIC and the process's SIGINT/SIGTERM flag.
#[derive(Clone, Copy, Debug, Default)]
pub struct Monotonic;

impl Clock for Monotonic {
    #[inline(always)]
    fn now_ns(&self) -> u64 {
        time::now_ns()
    }

    #[inline]
    fn wait_until(&self, t_ns: u64, how: Wake) {
        match how {
            Wake::Spin => time::spin_until_ns(t_ns),
            Wake::Sleep => time::sleep_until_ns(t_ns),
            Wake::Hybrid { margin_ns } => {
                time::sleep_until_ns(t_ns.saturating_sub(margin_ns));
                time::spin_until_ns(t_ns);
            }
        }
    }

    #[inline(always)]
    fn stop_requested(&self) -> bool {
        signals::stop_requested()
    }
}
