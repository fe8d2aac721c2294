//! A CPU wake-up latency request (PM QoS), held as cyclictest holds it:
//! `/dev/cpu_dma_latency` opened, the limit written as a 4-byte binary
//! integer (µs), the descriptor kept open. While it is held the idle CPUs
//! stay out of deep idle states (a guest's `haltpoll` driver polls instead of
//! halting the vCPU), so a sleeping loop wakes about as fast as a spinning
//! one answers. The kernel drops the request when the descriptor closes, so
//! every exit, SIGKILL included, releases it.
//!
//! The per-CPU `power/pm_qos_resume_latency_us` files are not used: they are
//! not tied to a descriptor and would outlive a killed process.

use std::fs::{File, OpenOptions};
use std::io::{Read, Write};

use serde::{Deserialize, Serialize};

/// The kernel's interface.
pub const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";

/// `--cpu-latency`: hold a request of this many µs, or leave the CPUs alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum CpuLatency {
    /// No request (cyclictest's `--laptop`).
    Off,
    /// Hold a request of at most this many µs of wake-up latency.
    Us(u32),
}

impl Default for CpuLatency {
    /// 0 µs, as cyclictest: the shallowest idle state only.
    fn default() -> Self {
        CpuLatency::Us(0)
    }
}

impl std::str::FromStr for CpuLatency {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "off" {
            return Ok(Self::Off);
        }
        match s.parse::<u32>() {
            Ok(us) if us <= i32::MAX as u32 => Ok(Self::Us(us)),
            _ => Err(format!(
                "'{s}': expected off or a whole number of µs from 0 to {}",
                i32::MAX
            )),
        }
    }
}

impl std::fmt::Display for CpuLatency {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Off => f.write_str("off"),
            Self::Us(us) => write!(f, "{us}"),
        }
    }
}

impl From<CpuLatency> for String {
    fn from(c: CpuLatency) -> Self {
        c.to_string()
    }
}

impl TryFrom<String> for CpuLatency {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

/// A held request: dropping it (or the process ending) releases it.
#[derive(Debug)]
pub struct CpuLatencyHold {
    _file: File,
    pub us: u32,
}

/// What holding a request did: `Ok(detail)` or why not.
pub type HoldOutcome = Result<String, HoldRefused>;

/// A request the kernel did not take (no such interface, no permission).
#[derive(Debug)]
pub struct HoldRefused {
    /// The request asked for, µs.
    pub us: u32,
    pub source: std::io::Error,
}

impl std::fmt::Display for HoldRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "cannot hold a {} µs request on {CPU_DMA_LATENCY}: {} (idle CPUs may sleep deeply and wake late)",
            self.us, self.source
        )
    }
}

impl std::error::Error for HoldRefused {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// Holds `setting` for as long as the returned value lives, and says what
/// it did; a refusal (no such interface, no permission) is reported, not fatal.
pub fn hold_cpu_latency(setting: CpuLatency) -> (Option<CpuLatencyHold>, HoldOutcome) {
    let CpuLatency::Us(us) = setting else {
        return (None, Ok("no PM QoS request (--cpu-latency off)".into()));
    };
    let opened = OpenOptions::new().write(true).open(CPU_DMA_LATENCY);
    let written = opened.and_then(|mut f| {
        // Binary: the kernel reads text as hex.
        f.write_all(&(us as i32).to_ne_bytes())?;
        Ok(f)
    });
    match written {
        Ok(file) => (
            Some(CpuLatencyHold { _file: file, us }),
            Ok(format!(
                "holding a {us} µs PM QoS request on {CPU_DMA_LATENCY}"
            )),
        ),
        Err(e) => (None, Err(HoldRefused { us, source: e })),
    }
}

/// The request in force now: the smallest any process holds, in µs
/// (2000000000 when nobody holds one).
pub fn cpu_latency_in_force() -> std::io::Result<i32> {
    let mut buf = [0u8; 4];
    File::open(CPU_DMA_LATENCY)?.read_exact(&mut buf)?;
    Ok(i32::from_ne_bytes(buf))
}

/// One idle state of one CPU (`/sys/devices/system/cpu/cpuN/cpuidle/stateM`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdleState {
    pub cpu: usize,
    pub name: String,
    pub desc: String,
    /// Exit latency (µs): what a wake-up from it costs.
    pub latency_us: u64,
    pub residency_us: u64,
    pub disabled: bool,
    /// Times entered since boot.
    pub usage: u64,
}

/// What decides how deeply idle CPUs sleep, and so how late a sleeping
/// loop wakes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdleReport {
    pub driver: Option<String>,
    pub governor: Option<String>,
    pub states: Vec<IdleState>,
    /// The PM QoS request in force (µs); `None` if it cannot be read.
    pub request_in_force: Option<i32>,
    /// Per-CPU `power/pm_qos_resume_latency_us` values that are set (not 0):
    /// they outlive the process that set them.
    pub resume_latency_us: Vec<(usize, String)>,
}

fn read(path: &str) -> Option<String> {
    std::fs::read_to_string(path)
        .ok()
        .map(|s| s.trim().to_string())
}

/// Reads the cpuidle driver, governor and every CPU's idle states.
pub fn probe_idle() -> IdleReport {
    let base = "/sys/devices/system/cpu";
    let mut states = Vec::new();
    let mut resume = Vec::new();
    for cpu in 0..crate::probe::cores_online() {
        for m in 0.. {
            let dir = format!("{base}/cpu{cpu}/cpuidle/state{m}");
            let Some(name) = read(&format!("{dir}/name")) else {
                break;
            };
            let num = |f: &str| read(&format!("{dir}/{f}")).and_then(|v| v.parse().ok());
            states.push(IdleState {
                cpu,
                name,
                desc: read(&format!("{dir}/desc")).unwrap_or_default(),
                latency_us: num("latency").unwrap_or(0),
                residency_us: num("residency").unwrap_or(0),
                disabled: num("disable").unwrap_or(0) != 0,
                usage: num("usage").unwrap_or(0),
            });
        }
        if let Some(v) = read(&format!("{base}/cpu{cpu}/power/pm_qos_resume_latency_us")) {
            if v != "0" {
                resume.push((cpu, v));
            }
        }
    }
    IdleReport {
        driver: read(&format!("{base}/cpuidle/current_driver")),
        governor: read(&format!("{base}/cpuidle/current_governor"))
            .or_else(|| read(&format!("{base}/cpuidle/current_governor_ro"))),
        states,
        request_in_force: cpu_latency_in_force().ok(),
        resume_latency_us: resume,
    }
}

impl IdleReport {
    /// What these settings mean for a loop that sleeps between cycles.
    pub fn meaning(&self) -> Vec<String> {
        let mut m = Vec::new();
        let deepest = self
            .states
            .iter()
            .filter(|s| !s.disabled)
            .map(|s| s.latency_us)
            .max();
        match (&self.driver, deepest) {
            (None, _) | (_, None) => m.push(
                "no cpuidle states visible: the idle CPU's wake-up cost is the hypervisor's or firmware's, not measurable here".into(),
            ),
            (Some(d), Some(l)) => m.push(format!(
                "driver {d}: the deepest enabled idle state exits in {l} µs by its own account{}",
                if d == "haltpoll" {
                    "; a guest halt lets the host deschedule the vCPU, so the real wake-up is the host's (tens of µs), far above it"
                } else {
                    ""
                }
            )),
        }
        match self.request_in_force {
            Some(0) => m.push("a 0 µs PM QoS request is held: idle CPUs poll (fast wake-ups, no power saved)".into()),
            Some(v) if v < 2_000_000_000 => m.push(format!(
                "a {v} µs PM QoS request is held: idle states slower than that are skipped"
            )),
            Some(_) => m.push(
                "no PM QoS request is held: idle CPUs may enter any state; the loop processes hold one by default (--cpu-latency 0)".into(),
            ),
            None => m.push(format!(
                "{CPU_DMA_LATENCY} cannot be read (root only): the request in force is unknown"
            )),
        }
        for (cpu, v) in &self.resume_latency_us {
            m.push(format!(
                "cpu{cpu} has pm_qos_resume_latency_us = {v}: set by hand, it outlives whoever set it"
            ));
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_and_print_back() {
        for (text, v) in [
            ("off", CpuLatency::Off),
            ("0", CpuLatency::Us(0)),
            ("25", CpuLatency::Us(25)),
        ] {
            assert_eq!(text.parse::<CpuLatency>(), Ok(v));
            assert_eq!(v.to_string(), text);
        }
        for bad in ["-1", "on", "", "1.5", "3000000000"] {
            let e = bad.parse::<CpuLatency>().unwrap_err();
            assert!(e.contains(&format!("'{bad}'")), "{e}");
        }
    }

    #[test]
    fn the_idle_probe_reads_this_machine_and_explains_it() {
        let r = probe_idle();
        let m = r.meaning();
        assert!(m.len() >= 2, "{m:?}");
        // Every state found belongs to an online CPU, and its name is read.
        for s in &r.states {
            assert!(
                s.cpu < crate::probe::cores_online() && !s.name.is_empty(),
                "{s:?}"
            );
        }
    }

    #[test]
    fn off_holds_nothing_and_says_so() {
        let (hold, step) = hold_cpu_latency(CpuLatency::Off);
        assert!(hold.is_none());
        assert!(step.as_ref().is_ok_and(|d| d.contains("off")), "{step:?}");
    }
}
