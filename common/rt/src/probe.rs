//! What the machine offers a real-time loop, and what it did to one: the
//! kernel and its settings, cores, a process's resident memory, the
//! hypervisor's steal time.

use serde::{Deserialize, Serialize};

/// Whether this process runs as root (effective user 0): then
/// `mlockall()` is not bound by the memlock limit (CAP_IPC_LOCK).
pub fn running_as_root() -> bool {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() == 0 }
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

/// Resident memory of process `pid` (kB, VmRSS: shared segments
/// included); read from outside the loop (the launcher samples its
/// children). The same reading as [`Resources::of`]'s `vm_rss_kb`.
pub fn rss_kb(pid: u32) -> Option<u64> {
    status_kb(&read_status(pid)?, "VmRSS:")
}

/// One reading of /proc/<pid>: its resident memory, open descriptors and
/// threads. Read from outside, once a second or so (a directory listing
/// and a file read: never from a loop's cycle).
///
/// Private memory (RssAnon) beside all of it (VmRSS): a process that maps
/// a new peer's shared-memory segment and touches its pages grows in
/// VmRSS by hundreds of kB a peer, which is no leak; a leak is in the
/// heap, and RssAnon is the heap and the stacks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Resources {
    /// RssAnon: private resident memory (kB).
    #[serde(rename = "rss_kb")]
    pub rss_anon_kb: u64,
    /// VmRSS: all resident memory, shared segments included (kB).
    pub vm_rss_kb: u64,
    pub fds: u64,
    pub threads: u64,
}

impl Resources {
    /// Process `pid`'s reading; none for a process gone or a zombie.
    pub fn of(pid: u32) -> Option<Self> {
        let status = read_status(pid)?;
        let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).ok()?.count() as u64;
        Some(Self {
            rss_anon_kb: status_kb(&status, "RssAnon:")?,
            vm_rss_kb: status_kb(&status, "VmRSS:")?,
            fds,
            threads: status_kb(&status, "Threads:")?,
        })
    }
}

fn read_status(pid: u32) -> Option<String> {
    std::fs::read_to_string(format!("/proc/{pid}/status")).ok()
}

/// The number after `name` in a /proc status text (kB for memory, a count
/// for threads).
fn status_kb(status: &str, name: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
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

/// A one-line file of /proc or /sys, trimmed; `None` where it is absent.
pub(crate) fn read_trimmed(path: &str) -> Option<String> {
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
        let (shm_total_bytes, shm_free_bytes) = shm_space();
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
            shm_total_bytes,
            shm_free_bytes,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn environment_reads_the_kernel() {
        let env = Environment::probe();
        assert!(!env.kernel.is_empty());
        assert!(env.cores_online >= 1);
    }

    #[test]
    fn this_process_reads_as_alive_with_its_threads_and_a_gone_one_as_none() {
        let me = Resources::of(std::process::id()).expect("/proc/self");
        assert!(
            me.rss_anon_kb > 0 && me.vm_rss_kb >= me.rss_anon_kb && me.fds >= 3 && me.threads >= 1,
            "{me:?}"
        );
        assert_eq!(rss_kb(std::process::id()).map(|kb| kb > 0), Some(true));
        assert_eq!(Resources::of(u32::MAX), None);
        assert_eq!(rss_kb(u32::MAX), None);
    }

    #[test]
    fn steal_is_read_for_every_core() {
        let steal = steal_ms_by_core();
        assert_eq!(steal.len(), cores_online());
        assert!(steal.iter().all(|s| s.is_finite() && *s >= 0.0));
    }
}
