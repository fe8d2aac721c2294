//! What the runner measures about itself: allocations, CPU and (with
//! `--audit-syscalls`) every syscall from the end of warm-up, samples
//! loaned, and publishing that failed.

use flexjoint_report::PortFailures;
use flexjoint_rt::alloc_count::AllocCount;
use flexjoint_rt::cpu::{CpuReport, CpuUsage};
use flexjoint_rt::syscall_audit::{self, SyscallTally};
use flexjoint_wire::channel::SendFailure;

/// Counts kept across the run; [`Meter::start`] marks the end of warm-up.
#[derive(Debug, Default)]
pub struct Meter {
    allocs_at_start: Option<AllocCount>,
    cpu_at_start: Option<CpuUsage>,
    /// The first measured cycle began: [`Meter::start`] is final.
    measuring: bool,
    /// Samples loaned for publishing since the start of measurement.
    pub loans: u64,
    /// The outbox loaned ahead holds a loan taken ahead (counted then).
    held_ahead: bool,
    /// Publishing that failed, by step, over the whole run.
    pub port_failures: PortFailures,
}

/// The meter's figures at the end of the run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Measured {
    /// Calls into the system allocator while measuring (must be 0).
    pub allocations: u64,
    /// Blocks the pre-faulted pool served the cycle thread while measuring.
    pub pool_allocations: u64,
    pub loans: u64,
    pub cpu: CpuReport,
    /// Every syscall of the cycle thread by cycle (`--audit-syscalls`).
    pub syscalls: Option<SyscallTally>,
}

impl Meter {
    /// The end of warm-up: counts from here on, until the first measured
    /// cycle begins ([`Meter::first_measured_cycle`]); a later call starts
    /// them again (the controller calls it after each warm-up answer, as
    /// it cannot know which is the last). One getrusage, outside the timed
    /// legs of the cycle (the syscall audit, armed first, sees it there).
    #[inline]
    pub fn start(&mut self) {
        if self.measuring {
            return;
        }
        syscall_audit::arm();
        self.allocs_at_start = Some(AllocCount::now());
        self.cpu_at_start = Some(CpuUsage::now());
        self.loans = 0;
    }

    /// The first cycle after warm-up began: the counts run from the last
    /// [`Meter::start`] to [`Meter::finish`].
    #[inline(always)]
    pub fn first_measured_cycle(&mut self) {
        self.measuring = true;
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

    /// The process's one outbox loaned ahead ([`Outbox::prepare`]):
    /// `took_now`, a loan was made now (none if one was held already).
    ///
    /// [`Outbox::prepare`]: flexjoint_wire::port::Outbox::prepare
    #[inline(always)]
    pub fn loaned_ahead(&mut self, took_now: bool) {
        if took_now {
            self.loans += 1;
            self.held_ahead = true;
        }
    }

    /// [`Self::sent`] for that outbox: its loan was counted when it was
    /// taken ahead, if it was.
    #[inline(always)]
    pub fn sent_ahead(&mut self, r: Result<(), SendFailure>) -> bool {
        if std::mem::take(&mut self.held_ahead) {
            self.port_failures.count(r)
        } else {
            self.sent(r)
        }
    }

    /// Everything since [`Meter::start`] (zeros if it never started); the
    /// syscall audit is disarmed first, and tallied by [`Measured::tally_syscalls`].
    pub fn finish(&self) -> Measured {
        syscall_audit::disarm();
        let allocated = self.allocs_at_start.map(|a| a.since()).unwrap_or_default();
        Measured {
            allocations: allocated.loop_thread,
            pool_allocations: allocated.loop_pool,
            loans: self.loans,
            cpu: self.cpu_at_start.map(|c| c.since()).unwrap_or_default(),
            syscalls: None,
        }
    }
}

impl Measured {
    /// The audit's calls by cycle, if it ran: `stamps` are each cycle's
    /// `(seq, t_ns)` (those before the arming are warm-up's and left out),
    /// `legs` the `(seq, from, to)` spans that must make no call.
    pub fn tally_syscalls(
        &mut self,
        stamps: impl Iterator<Item = (u64, u64)>,
        legs: impl Iterator<Item = (u64, u64, u64)>,
    ) {
        let Some(log) = syscall_audit::log() else {
            return;
        };
        let from = log.armed_at_ns;
        let stamps: Vec<_> = stamps.filter(|s| s.1 >= from).collect();
        let legs: Vec<_> = legs.filter(|l| l.1 >= from).collect();
        self.syscalls = Some(syscall_audit::tally(&log, &stamps, &legs));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_loan_taken_ahead_is_counted_once_when_taken_not_again_when_sent() {
        let mut m = Meter::default();
        m.loaned_ahead(true);
        assert!(m.sent_ahead(Ok(())));
        assert_eq!(m.loans, 1);
        // Nothing held: the send loaned its own.
        assert!(m.sent_ahead(Ok(())));
        assert_eq!(m.loans, 2);
        // Taken ahead, then held over a cycle that sent nothing: one loan.
        m.loaned_ahead(true);
        m.loaned_ahead(false);
        assert!(!m.sent_ahead(Err(SendFailure::Send)));
        assert_eq!(m.loans, 3);
        // A send whose own loan failed made none.
        assert!(!m.sent_ahead(Err(SendFailure::Loan)));
        assert_eq!(
            (m.loans, m.port_failures.loan, m.port_failures.send),
            (3, 1, 1)
        );
    }
}
