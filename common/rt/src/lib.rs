//! Real-time practice as small functions that report what they could do:
//! the injected loop clock ([`clock`]); sleeps that fit the machine and the
//! learned spin margin ([`nap`]); scheduling, pinning, `mlockall` and
//! the stack prefault and the heap reserve ([`sched`]); the CPU wake-up latency request
//! ([`pm_qos`]); the monotonic clock and absolute-time
//! waits ([`time`]); the stop flag of SIGINT/SIGTERM ([`signals`]); what
//! the machine offers ([`probe`]) and what the loop cost it ([`cpu`]); the
//! counting allocator that proves the cycle allocates nothing
//! ([`alloc_count`]); every syscall of the cycle thread counted
//! ([`syscall_audit`]); latency histograms ([`stats`]).

pub mod alloc_count;
pub mod clock;
pub mod cpu;
pub mod nap;
pub mod pm_qos;
pub mod probe;
pub mod sched;
pub mod signals;
pub mod stats;
pub mod steal;
pub mod syscall_audit;
pub mod time;

/// `eprintln!` that never panics: a loop process whose stderr is gone (its
/// launcher was killed, the pipe closed) must still write its results.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}
