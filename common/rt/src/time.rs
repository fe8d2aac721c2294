//! CLOCK_MONOTONIC, its resolution, and waits for an absolute instant on it.

use crate::signals::stop_requested;

#[inline(always)]
fn timespec_ns(ts: &libc::timespec) -> u64 {
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// CLOCK_MONOTONIC in nanoseconds: the clock every timestamp on the wire uses.
#[inline(always)]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid out-pointer; CLOCK_MONOTONIC always exists (vDSO, no syscall).
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    timespec_ns(&ts)
}

/// CLOCK_MONOTONIC's resolution (clock_getres) in nanoseconds: 1 with
/// high-resolution timers, a jiffy (1-10 ms) without them.
pub fn clock_resolution_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: ts is a valid out-pointer.
    if unsafe { libc::clock_getres(libc::CLOCK_MONOTONIC, &mut ts) } != 0 {
        return 1;
    }
    timespec_ns(&ts).max(1)
}

/// Sleeps until CLOCK_MONOTONIC reaches `t_ns` (clock_nanosleep, TIMER_ABSTIME:
/// no drift, and an interrupted sleep resumes towards the same instant).
#[inline]
pub fn sleep_until_ns(t_ns: u64) {
    // A clock_nanosleep for a past instant still arms a timer (a VM exit).
    if now_ns() >= t_ns {
        return;
    }
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: ts is valid; the remainder pointer may be null with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR || stop_requested() {
            return;
        }
    }
}

/// Busy-waits until CLOCK_MONOTONIC reaches `t_ns`.
#[inline]
pub fn spin_until_ns(t_ns: u64) {
    while now_ns() < t_ns {
        std::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_never_ends_early() {
        for _ in 0..20 {
            let target = now_ns() + 200_000;
            sleep_until_ns(target);
            assert!(now_ns() >= target);
        }
    }
}
