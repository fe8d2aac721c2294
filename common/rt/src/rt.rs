//! Real-time setup as small functions that each say what they could and
//! could not do, a monotonic clock, absolute sleeps, and a stop flag for
//! SIGINT/SIGTERM. Nothing here panics on a refusal: the loop runs anyway
//! and the report tells the user what they did not get.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

/// What one setup step achieved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RtStep {
    pub step: String,
    pub ok: bool,
    pub detail: String,
}

impl RtStep {
    fn done(step: &'static str, detail: impl Into<String>) -> Self {
        Self {
            step: step.to_string(),
            ok: true,
            detail: detail.into(),
        }
    }
    fn failed(step: &'static str, detail: impl Into<String>) -> Self {
        Self {
            step: step.to_string(),
            ok: false,
            detail: detail.into(),
        }
    }
}

impl std::fmt::Display for RtStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mark = if self.ok { "ok  " } else { "FAIL" };
        write!(f, "[{mark}] {}: {}", self.step, self.detail)
    }
}

fn errno() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Pins the calling thread to `core`.
pub fn pin_to_core(core: usize) -> RtStep {
    let ids = core_affinity::get_core_ids().unwrap_or_default();
    match ids.iter().find(|c| c.id == core) {
        None => RtStep::failed(
            "pin",
            format!(
                "core {core} is not available to this process (available: {:?})",
                ids.iter().map(|c| c.id).collect::<Vec<_>>()
            ),
        ),
        Some(id) if core_affinity::set_for_current(*id) => {
            RtStep::done("pin", format!("pinned to core {core}"))
        }
        Some(_) => RtStep::failed(
            "pin",
            format!("sched_setaffinity to core {core}: {}", errno()),
        ),
    }
}

/// Whether `core` exists and may be used by this process.
pub fn core_exists(core: usize) -> bool {
    core_affinity::get_core_ids()
        .unwrap_or_default()
        .iter()
        .any(|c| c.id == core)
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page of the process is swapped out
/// or faulted in lazily later.
pub fn lock_memory() -> RtStep {
    // SAFETY: plain syscall with constant flags.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        RtStep::done("mlockall", "current and future pages locked")
    } else {
        let e = errno();
        let hint = match e.raw_os_error() {
            Some(libc::EPERM) | Some(libc::ENOMEM) => {
                " (needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK: ulimit -l)"
            }
            _ => "",
        };
        RtStep::failed("mlockall", format!("{e}{hint}"))
    }
}

/// SCHED_FIFO at `priority` for the calling thread.
pub fn set_fifo(priority: i32) -> RtStep {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: param is a valid sched_param for the duration of the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        let throttle = read_trimmed("/proc/sys/kernel/sched_rt_runtime_us");
        let note = match throttle.as_deref() {
            Some("-1") => String::new(),
            Some(v) => format!(
                "; RT throttling is on (sched_rt_runtime_us = {v}): a spinning FIFO task is stalled for the rest of each second"
            ),
            None => String::new(),
        };
        RtStep::done("SCHED_FIFO", format!("priority {priority}{note}"))
    } else {
        let e = errno();
        let hint = if e.raw_os_error() == Some(libc::EPERM) {
            " (needs root or CAP_SYS_NICE, or an rtprio limit in limits.conf)"
        } else {
            ""
        };
        RtStep::failed("SCHED_FIFO", format!("priority {priority}: {e}{hint}"))
    }
}

/// Timer slack of the calling thread, so that sleeps end when asked.
pub fn set_timer_slack(ns: u64) -> RtStep {
    // SAFETY: PR_SET_TIMERSLACK takes an unsigned long.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) } == 0 {
        RtStep::done("timer slack", format!("{ns} ns"))
    } else {
        RtStep::failed("timer slack", errno().to_string())
    }
}

/// Touches `bytes` of stack so that the cycle never faults a stack page in.
#[inline(never)]
pub fn prefault_stack(bytes: usize) {
    const CHUNK: usize = 4096;
    fn touch(remaining: usize) {
        let mut page = [0u8; CHUNK];
        std::hint::black_box(&mut page);
        if remaining > CHUNK {
            touch(remaining - CHUNK);
        }
        std::hint::black_box(&page);
    }
    touch(bytes);
}

/// The whole real-time setup of a loop process, as one report.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RtReport {
    pub steps: Vec<RtStep>,
}

impl RtReport {
    /// Pins to `core` (if any), sets the timer slack to 1 ns (unprivileged;
    /// the default 50 µs would make every sleep of the event and hybrid
    /// waits end up to 50 µs late) and, with `rt`, locks memory and switches
    /// to SCHED_FIFO at `priority`.
    pub fn apply(core: Option<usize>, rt: bool, priority: i32) -> Self {
        let mut steps = Vec::new();
        if let Some(c) = core {
            steps.push(pin_to_core(c));
        }
        steps.push(set_timer_slack(1));
        if rt {
            steps.push(lock_memory());
            steps.push(set_fifo(priority));
        }
        prefault_stack(256 * 1024);
        Self { steps }
    }
}

/// Cores the kernel has online (not only those this thread may run on).
pub fn cores_online() -> usize {
    // SAFETY: sysconf has no memory effects.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    if n > 0 {
        n as usize
    } else {
        1
    }
}

/// Resident memory of process `pid` (kB), from /proc/<pid>/statm; read from
/// outside the loop (the launcher samples its children).
pub fn rss_kb(pid: u32) -> Option<u64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let pages: u64 = text.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) }.max(1) as u64;
    Some(pages * page / 1024)
}

/// Time the hypervisor ran something else while each core had work
/// ("steal" in /proc/stat), in ms since boot, indexed by core; empty where
/// the kernel does not report it. Read before and after a run, the
/// difference says how much of the run's tail a VM host took.
pub fn steal_ms_by_core() -> Vec<f64> {
    // SAFETY: sysconf has no memory effects.
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    let ms_per_tick = if tick > 0 { 1000.0 / tick as f64 } else { 10.0 };
    let Ok(stat) = std::fs::read_to_string("/proc/stat") else {
        return Vec::new();
    };
    stat.lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| {
            // cpuN user nice system idle iowait irq softirq steal ...
            l.split_whitespace()
                .nth(8)
                .and_then(|v| v.parse::<u64>().ok())
                .map_or(0.0, |t| t as f64 * ms_per_tick)
        })
        .collect()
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
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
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
    (ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64).max(1)
}

/// Sleeps until CLOCK_MONOTONIC reaches `t_ns` (clock_nanosleep, TIMER_ABSTIME:
/// no drift, and an interrupted sleep resumes towards the same instant).
#[inline]
pub fn sleep_until_ns(t_ns: u64) {
    // Already there (a hybrid margin longer than the period, a late cycle):
    // no syscall. On the development VM a clock_nanosleep for a time in the
    // past still costs ~23 µs (it arms a timer: a VM exit; getppid costs
    // 0.07 µs), which dragged a 50 kHz hybrid plant off its schedule.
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

/// The process's CPU time and context switches (getrusage RUSAGE_SELF), read
/// before the first cycle and after the last: what the loop cost the machine.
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
        unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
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

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Relaxed);
}

/// Installs SIGINT and SIGTERM handlers that only raise the stop flag, so the
/// loop ends at a cycle boundary and writes what it recorded.
pub fn install_stop_handler() {
    // SAFETY: the handler is async-signal-safe (one relaxed atomic store).
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_signal as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGINT, &action, std::ptr::null_mut());
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
    }
}

/// Whether SIGINT or SIGTERM arrived.
#[inline(always)]
pub fn stop_requested() -> bool {
    STOP.load(Ordering::Relaxed)
}

fn read_trimmed(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

/// What the machine offers a real-time loop, read once, for the report.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Environment {
    pub kernel: String,
    /// `PREEMPT_RT`, `PREEMPT`, `PREEMPT_DYNAMIC`, `voluntary/none`, from uname -v.
    pub preemption: String,
    /// `/proc/sys/kernel/sched_rt_runtime_us` (-1: no RT throttling).
    pub sched_rt_runtime_us: Option<String>,
    pub cores_online: usize,
    /// `/sys/devices/system/cpu/isolated` (empty: none).
    pub isolated_cores: Option<String>,
    pub clocksource: Option<String>,
    pub governor: Option<String>,
    pub hostname: Option<String>,
    /// This process's timer slack (`/proc/self/timerslack_ns`).
    #[serde(default)]
    pub timer_slack_ns: Option<u64>,
    /// RLIMIT_MEMLOCK soft limit in bytes (`None`: unlimited).
    #[serde(default)]
    pub memlock_limit_bytes: Option<u64>,
    /// `/dev/shm` size and free space in bytes (iceoryx2's segments live there).
    #[serde(default)]
    pub shm_total_bytes: Option<u64>,
    #[serde(default)]
    pub shm_free_bytes: Option<u64>,
}

fn memlock_limit() -> Option<u64> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: r is a valid out-pointer.
    if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut r) } != 0
        || r.rlim_cur == libc::RLIM_INFINITY
    {
        None
    } else {
        Some(r.rlim_cur)
    }
}

fn shm_space() -> (Option<u64>, Option<u64>) {
    // SAFETY: statvfs fills the struct; the path is a valid C string.
    unsafe {
        let mut st: libc::statvfs = std::mem::zeroed();
        if libc::statvfs(c"/dev/shm".as_ptr(), &mut st) != 0 {
            return (None, None);
        }
        let f = st.f_frsize as u64;
        (Some(st.f_blocks as u64 * f), Some(st.f_bavail as u64 * f))
    }
}

impl Environment {
    pub fn probe() -> Self {
        // SAFETY: uname fills the struct it is given.
        let (release, version, node) = unsafe {
            let mut u: libc::utsname = std::mem::zeroed();
            libc::uname(&mut u);
            let s = |f: &[libc::c_char]| {
                std::ffi::CStr::from_ptr(f.as_ptr())
                    .to_string_lossy()
                    .into_owned()
            };
            (s(&u.release), s(&u.version), s(&u.nodename))
        };
        let preemption = if std::path::Path::new("/sys/kernel/realtime").exists()
            || version.contains("PREEMPT_RT")
        {
            "PREEMPT_RT"
        } else if version.contains("PREEMPT_DYNAMIC") {
            "PREEMPT_DYNAMIC (not RT)"
        } else if version.contains("PREEMPT") {
            "PREEMPT (not RT)"
        } else {
            "voluntary or none (not RT)"
        };
        Self {
            kernel: format!("{release} {version}"),
            preemption: preemption.to_string(),
            sched_rt_runtime_us: read_trimmed("/proc/sys/kernel/sched_rt_runtime_us"),
            cores_online: std::thread::available_parallelism().map_or(1, |n| n.get()),
            isolated_cores: read_trimmed("/sys/devices/system/cpu/isolated"),
            clocksource: read_trimmed(
                "/sys/devices/system/clocksource/clocksource0/current_clocksource",
            ),
            governor: read_trimmed("/sys/devices/system/cpu/cpu0/cpufreq/scaling_governor"),
            hostname: Some(node),
            timer_slack_ns: read_trimmed("/proc/self/timerslack_ns").and_then(|v| v.parse().ok()),
            memlock_limit_bytes: memlock_limit(),
            shm_total_bytes: shm_space().0,
            shm_free_bytes: shm_space().1,
        }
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

    #[test]
    fn a_core_that_does_not_exist_is_reported_not_fatal() {
        let step = pin_to_core(100_000);
        assert!(!step.ok);
        assert!(step.detail.contains("100000"), "{step}");
        assert!(!core_exists(100_000));
        assert!(core_exists(0));
    }

    #[test]
    fn environment_reads_the_kernel() {
        let env = Environment::probe();
        assert!(!env.kernel.is_empty());
        assert!(env.cores_online >= 1);
    }

    #[test]
    fn steal_is_read_for_every_core() {
        let steal = steal_ms_by_core();
        assert_eq!(steal.len(), cores_online());
        assert!(steal.iter().all(|s| s.is_finite() && *s >= 0.0));
    }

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
