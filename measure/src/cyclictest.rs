//! cyclictest (rt-tests), the yardstick for timer wake-up latency, run with
//! the settings of a `bench jitter` run, and its histogram read back.

use std::process::Command;

use common::rt::CpuLatency;

use crate::MeasureError;

/// One wake-up latency distribution at 1 µs resolution (cyclictest's).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Distribution {
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
    /// Wake-ups beyond the histogram (counted, not placed).
    pub overflow: u64,
}

impl Distribution {
    /// From `(µs, count)` buckets plus the overflow; percentiles are the
    /// bucket holding that rank (an overflowed rank reads as the limit).
    pub fn from_buckets(buckets: &[(u64, u64)], overflow: u64, max_us: f64, limit_us: u64) -> Self {
        let count = buckets.iter().map(|b| b.1).sum::<u64>() + overflow;
        let rank = |q: f64| {
            let want = (q * count as f64).ceil().max(1.0) as u64;
            let mut seen = 0;
            for (us, n) in buckets {
                seen += n;
                if seen >= want {
                    return *us as f64;
                }
            }
            limit_us as f64
        };
        Self {
            count,
            p50_us: rank(0.5),
            p99_us: rank(0.99),
            max_us,
            overflow,
        }
    }
}

/// The settings both tools run with.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    pub rate_hz: f64,
    pub duration_s: f64,
    pub core: Option<usize>,
    /// SCHED_FIFO at this priority (and mlockall), or SCHED_OTHER.
    pub fifo: Option<i32>,
    pub cpu_latency: CpuLatency,
    /// Histogram limit (µs).
    pub buckets: u64,
}

/// cyclictest's arguments for `s`: one thread, absolute sleeps (its default).
pub fn args(s: &Settings) -> Vec<String> {
    let interval_us = (1e6 / s.rate_hz).round().max(1.0) as u64;
    let loops = (s.duration_s * s.rate_hz).round().max(1.0) as u64;
    let mut a = vec![
        "-q".to_string(),
        "-t1".into(),
        format!("-i{interval_us}"),
        format!("-l{loops}"),
        format!("-h{}", s.buckets),
    ];
    if let Some(c) = s.core {
        a.push(format!("-a{c}"));
    }
    match s.fifo {
        Some(p) => a.extend(["-m".to_string(), format!("-p{p}"), "--policy=fifo".into()]),
        None => a.push("--policy=other".into()),
    }
    match s.cpu_latency {
        CpuLatency::Off => a.push("--laptop".into()),
        CpuLatency::Us(us) => a.push(format!("--latency={us}")),
    }
    a
}

/// Reads cyclictest's `-h` output: `<µs> <count>` lines, then `# Max Latencies:` and
/// `# Histogram Overflows:`.
/// What cyclictest's output lacked.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub enum OutputError {
    #[error("no '# Max Latencies:' line in cyclictest's output")]
    NoMax,
    #[error("no histogram in cyclictest's output")]
    NoHistogram,
}

pub fn parse(text: &str, limit_us: u64) -> Result<Distribution, OutputError> {
    let mut buckets = Vec::new();
    let (mut max, mut overflow) = (None, 0);
    for line in text.lines() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if let [us, n] = fields[..] {
            if let (Ok(us), Ok(n)) = (us.parse::<u64>(), n.parse::<u64>()) {
                buckets.push((us, n));
                continue;
            }
        }
        let value = |tag: &str| {
            line.strip_prefix(tag)
                .and_then(|v| v.split_whitespace().next())
                .and_then(|v| v.parse::<u64>().ok())
        };
        if let Some(v) = value("# Max Latencies:") {
            max = Some(v);
        }
        if let Some(v) = value("# Histogram Overflows:") {
            overflow = v;
        }
    }
    let max = max.ok_or(OutputError::NoMax)?;
    if buckets.is_empty() {
        return Err(OutputError::NoHistogram);
    }
    Ok(Distribution::from_buckets(
        &buckets, overflow, max as f64, limit_us,
    ))
}

/// Runs cyclictest once with `s`.
pub fn run(s: &Settings) -> Result<Distribution, MeasureError> {
    let out = Command::new("cyclictest")
        .args(args(s))
        .output()
        .map_err(MeasureError::NoCyclictest)?;
    if !out.status.success() {
        return Err(MeasureError::Cyclictest {
            args: args(s).join(" "),
            status: out.status,
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        });
    }
    Ok(parse(&String::from_utf8_lossy(&out.stdout), s.buckets)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictests_histogram_reads_back_with_its_percentiles() {
        let text = "# Histogram\n000000 000000\n000001 000050\n000002 000040\n000003 000009\n\
                    # Total: 000000100\n# Min Latencies: 00001\n# Avg Latencies: 00001\n\
                    # Max Latencies: 00250\n# Histogram Overflows: 00001\n";
        let d = parse(text, 3).unwrap();
        assert_eq!((d.count, d.overflow), (100, 1));
        assert_eq!((d.p50_us, d.p99_us, d.max_us), (1.0, 3.0, 250.0));
        assert!(parse("nothing here", 3).is_err());
    }

    #[test]
    fn the_settings_become_cyclictests_flags() {
        let s = Settings {
            rate_hz: 1000.0,
            duration_s: 2.0,
            core: Some(0),
            fifo: Some(80),
            cpu_latency: CpuLatency::Off,
            buckets: 500,
        };
        assert_eq!(
            args(&s),
            [
                "-q",
                "-t1",
                "-i1000",
                "-l2000",
                "-h500",
                "-a0",
                "-m",
                "-p80",
                "--policy=fifo",
                "--laptop"
            ]
        );
        let s = Settings {
            fifo: None,
            core: None,
            cpu_latency: CpuLatency::Us(0),
            ..s
        };
        assert!(args(&s).ends_with(&["--policy=other".to_string(), "--latency=0".to_string()]));
    }
}
