//! Real-time set-up as small functions that report what they could and
//! could not do. Nothing here panics on a refusal: the loop runs anyway and
//! the report tells the user what they did not get.

use serde::{Deserialize, Serialize};

use crate::probe::read_trimmed;

/// What one setup step achieved.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RtStep {
    pub step: String,
    pub ok: bool,
    pub detail: String,
}

impl RtStep {
    fn new(step: &'static str, ok: bool, detail: impl Into<String>) -> Self {
        Self {
            step: step.to_string(),
            ok,
            detail: detail.into(),
        }
    }
    fn done(step: &'static str, detail: impl Into<String>) -> Self {
        Self::new(step, true, detail)
    }
    fn failed(step: &'static str, detail: impl Into<String>) -> Self {
        Self::new(step, false, detail)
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

/// The CPUs the calling thread may run on (sched_getaffinity), ascending.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: set is a valid cpu_set_t for the call's size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// Where a loop process's helper threads (the recording writers, the
/// flight recorder's writer, the steal sampler) run: the CPUs it may use
/// less the loop's cores, or all it may use when the loop holds every one
/// of them (a 2-core machine). Call it on the main thread before any
/// helper is spawned: they inherit the mask, at normal priority, and the
/// cycle thread pins itself afterwards ([`RtReport::apply`]).
pub fn keep_helpers_off(loop_cores: &[usize]) -> RtStep {
    let allowed = allowed_cpus();
    let off: Vec<usize> = allowed
        .iter()
        .copied()
        .filter(|c| !loop_cores.contains(c))
        .collect();
    if off.is_empty() {
        return RtStep::done(
            "helpers",
            format!("on cores {allowed:?} with the loop's: no core is free of it"),
        );
    }
    // SAFETY: set is a valid cpu_set_t with CPUs this process may use.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in &off {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        RtStep::done(
            "helpers",
            format!("on cores {off:?}, off the loop's {loop_cores:?}"),
        )
    } else {
        RtStep::failed(
            "helpers",
            format!("sched_setaffinity to {off:?}: {}", errno()),
        )
    }
}

/// Sets the calling thread's nice value (Linux applies `setpriority` to
/// one thread): at 19, whatever it does yields to everything else on its
/// core. Raising it needs no privilege.
pub fn set_nice(nice: i32) -> std::io::Result<()> {
    // SAFETY: setpriority on the calling thread, no pointers.
    if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, nice) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// Puts the calling thread under SCHED_IDLE: it runs only when nothing
/// else on its core wants to, and any other thread that wakes there
/// preempts it at once (a nice value, even 19, still lets it finish its
/// slice first). For an observer's heavy lifting beside a loop that shares
/// its cores. Needs no privilege.
pub fn set_idle() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler on the calling thread with a valid param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) } != 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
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

/// Keeps the heap resident and grows it now: glibc told to hand nothing
/// back (no trim) and to serve large blocks from the heap too (no mmap of
/// their own, which would be faulted in page by page as they fill), then
/// `bytes` allocated, written and freed. Whatever the process later holds at
/// once, up to `bytes`, reuses pages already resident, so its resident size
/// is flat from the first minute, however a stall or a burst moves its
/// high-water mark. The recipe of the Linux Foundation real-time wiki
/// ("Memory for Real-time Applications").
pub fn reserve_heap(bytes: usize) -> RtStep {
    #[cfg(target_env = "gnu")]
    {
        // SAFETY: mallopt only sets glibc's allocator parameters; -1 as the
        // trim threshold is "never" (it is read as unsigned).
        let set = unsafe {
            libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
                && libc::mallopt(libc::M_MMAP_MAX, 0) == 1
        };
        if !set {
            return RtStep::failed(
                "heap reserve",
                "glibc refused M_TRIM_THRESHOLD or M_MMAP_MAX",
            );
        }
        // Not zeros: calloc may leave fresh pages untouched.
        drop(std::hint::black_box(vec![0x5au8; bytes]));
        RtStep::done(
            "heap reserve",
            format!("{} kB resident, kept", bytes / 1024),
        )
    }
    #[cfg(not(target_env = "gnu"))]
    {
        RtStep::failed(
            "heap reserve",
            format!("{bytes} bytes: needs glibc's mallopt"),
        )
    }
}

/// The whole real-time setup of a loop process, as one report.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RtReport {
    pub steps: Vec<RtStep>,
    /// The CPU wake-up latency request, held while this report (or a clone) lives.
    #[serde(skip)]
    pub cpu_latency: Option<std::sync::Arc<crate::pm_qos::CpuLatencyHold>>,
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
        Self {
            steps,
            cpu_latency: None,
        }
    }

    /// Holds the CPU wake-up latency request `setting` for as long as this
    /// report lives (see [`crate::pm_qos`]), reporting the step.
    pub fn hold_cpu_latency(mut self, setting: crate::pm_qos::CpuLatency) -> Self {
        let (hold, outcome) = crate::pm_qos::hold_cpu_latency(setting);
        self.cpu_latency = hold.map(std::sync::Arc::new);
        self.steps.push(match outcome {
            Ok(detail) => RtStep::done("cpu latency", detail),
            Err(why) => RtStep::failed("cpu latency", why.to_string()),
        });
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helpers_keep_every_cpu_when_the_loop_holds_them_all() {
        // On a thread of its own: the test harness's threads keep theirs.
        std::thread::spawn(|| {
            let all = allowed_cpus();
            assert!(!all.is_empty());
            let step = keep_helpers_off(&all);
            assert!(step.ok, "{step}");
            assert_eq!(allowed_cpus(), all, "{step}");
            if all.len() > 1 {
                let step = keep_helpers_off(&all[..1]);
                assert!(step.ok, "{step}");
                assert_eq!(allowed_cpus(), all[1..].to_vec(), "{step}");
            }
        })
        .join()
        .unwrap();
    }

    #[test]
    fn a_core_that_does_not_exist_is_reported_not_fatal() {
        let step = pin_to_core(100_000);
        assert!(!step.ok);
        assert!(step.detail.contains("100000"), "{step}");
        assert!(!core_exists(100_000));
        assert!(core_exists(0));
    }
}
