//! Real-time practice as small functions that report what they could do:
//! the injected loop clock ([`clock`]);
//! scheduling, pinning, `mlockall`, the monotonic clock and absolute-time
//! waits, stop signals and the environment probe ([`rt`]); the counting
//! allocator that proves the cycle allocates nothing ([`alloc_count`]);
//! latency histograms ([`stats`]).

pub mod alloc_count;
pub mod clock;
pub mod rt;
pub mod stats;

/// `eprintln!` that never panics: a loop process whose stderr is gone (its
/// launcher was killed, the pipe closed) must still write its results.
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}
