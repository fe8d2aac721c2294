//! What the runner measures about itself: allocations and CPU from the end
//! of warm-up, samples loaned, and publishing that failed.

use flexjoint_report::PortFailures;
use flexjoint_rt::alloc_count::AllocCount;
use flexjoint_rt::cpu::{CpuReport, CpuUsage};
use flexjoint_wire::channel::SendFailure;

/// Counts kept across the run; [`Meter::start`] marks the end of warm-up.
#[derive(Debug, Default)]
pub struct Meter {
    allocs_at_start: Option<AllocCount>,
    cpu_at_start: Option<CpuUsage>,
    /// Samples loaned for publishing since the start of measurement.
    pub loans: u64,
    /// Publishing that failed, by step, over the whole run.
    pub port_failures: PortFailures,
}

/// The meter's figures at the end of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Measured {
    /// Calls into the system allocator while measuring (must be 0).
    pub allocations: u64,
    /// Blocks served by the pre-faulted pool while measuring.
    pub pool_allocations: u64,
    pub loans: u64,
    pub cpu: CpuReport,
}

impl Meter {
    /// The end of warm-up: counts from here on. One getrusage, once, outside
    /// the timed part of the cycle.
    #[inline]
    pub fn start(&mut self) {
        self.allocs_at_start = Some(AllocCount::now());
        self.cpu_at_start = Some(CpuUsage::now());
        self.loans = 0;
    }

    pub fn started(&self) -> bool {
        self.allocs_at_start.is_some()
    }

    /// Counts one publish: a loan was made unless the loan itself failed.
    /// Returns whether it went through.
    #[inline(always)]
    pub fn sent(&mut self, r: Result<(), SendFailure>) -> bool {
        if r != Err(SendFailure::Loan) {
            self.loans += 1;
        }
        self.port_failures.count(r)
    }

    /// Everything since [`Meter::start`] (zeros if it never started).
    pub fn finish(&self) -> Measured {
        let allocated = self.allocs_at_start.map(|a| a.since()).unwrap_or_default();
        Measured {
            allocations: allocated.loop_thread,
            pool_allocations: allocated.pool,
            loans: self.loans,
            cpu: self.cpu_at_start.map(|c| c.since()).unwrap_or_default(),
        }
    }
}
