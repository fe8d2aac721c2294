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
    /// Sleep to `margin_ns` before it (in sleeps of at most `slice_ns`; 0:
    /// one sleep, see [`crate::nap`]), then spin.
    Hybrid { margin_ns: u64, slice_ns: u64 },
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
    /// `warm` is told how late the hybrid's sleep woke (none when it did
    /// not sleep: the instant less the margin had passed), for a learned
    /// margin: what it does with it is done before the spin, off the path.
    #[inline]
    fn wait_until_warm(&self, t_ns: u64, how: Wake, warm: impl FnOnce(Option<u64>)) {
        match how {
            Wake::Hybrid {
                margin_ns,
                slice_ns,
            } => {
                let wake = t_ns.saturating_sub(margin_ns);
                let mut late = None;
                if self.now_ns() < wake {
                    self.wait_until(
                        wake,
                        Wake::Hybrid {
                            margin_ns: 0,
                            slice_ns,
                        },
                    );
                    late = Some(self.now_ns().saturating_sub(wake));
                }
                warm(late);
                self.wait_until(t_ns, Wake::Spin);
            }
            _ => {
                warm(None);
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
            Wake::Hybrid {
                margin_ns,
                slice_ns,
            } => {
                crate::nap::nap_until_ns(t_ns.saturating_sub(margin_ns), slice_ns);
                time::spin_until_ns(t_ns);
            }
        }
    }

    #[inline(always)]
    fn stop_requested(&self) -> bool {
        signals::stop_requested()
    }
}
