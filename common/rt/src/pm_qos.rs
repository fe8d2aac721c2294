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

use crate::sched::RtStep;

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

/// Holds `setting` for as long as the returned value lives, and says what
/// it did; a refusal (no such interface, no permission) is reported, not fatal.
pub fn hold_cpu_latency(setting: CpuLatency) -> (Option<CpuLatencyHold>, RtStep) {
    let CpuLatency::Us(us) = setting else {
        return (
            None,
            RtStep::done("cpu latency", "no PM QoS request (--cpu-latency off)"),
        );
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
            RtStep::done(
                "cpu latency",
                format!("holding a {us} µs PM QoS request on {CPU_DMA_LATENCY}"),
            ),
        ),
        Err(e) => (
            None,
            RtStep::failed(
                "cpu latency",
                format!("cannot hold a {us} µs request on {CPU_DMA_LATENCY}: {e} (idle CPUs may sleep deeply and wake late)"),
            ),
        ),
    }
}

/// The request in force now: the smallest any process holds, in µs
/// (2000000000 when nobody holds one).
pub fn cpu_latency_in_force() -> std::io::Result<i32> {
    let mut buf = [0u8; 4];
    File::open(CPU_DMA_LATENCY)?.read_exact(&mut buf)?;
    Ok(i32::from_ne_bytes(buf))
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
    fn off_holds_nothing_and_says_so() {
        let (hold, step) = hold_cpu_latency(CpuLatency::Off);
        assert!(hold.is_none());
        assert!(step.ok && step.detail.contains("off"), "{step}");
    }
}
