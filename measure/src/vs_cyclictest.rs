//! The comparison of `bench jitter --vs-cyclictest`: rounds of the
//! yardstick (cyclictest) and of this project's timer alternated with the
//! same [`Settings`], their medians over the rounds (nearest rank,
//! `common::quantile::median`: with an even count, the lower middle one)
//! and the ratios of this tool's over cyclictest's.

use common::rt::CpuLatency;
use serde::{Deserialize, Serialize};

use crate::cyclictest::{self, Distribution, Settings};

/// One round: cyclictest, then bench jitter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Round {
    pub cyclictest: Distribution,
    pub bench: Distribution,
}

/// vs-cyclictest.json: the settings, every round, the medians and ratios.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VsCyclictest {
    pub schema_version: u32,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub core: String,
    pub fifo_priority: Option<i32>,
    pub cpu_latency: CpuLatency,
    pub cyclictest_args: Vec<String>,
    pub rounds: Vec<Round>,
    pub median: Medians,
    pub ratio: Ratio,
}

/// The medians over the rounds, by tool.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Medians {
    pub cyclictest: Percentiles,
    pub bench: Percentiles,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
}

/// bench jitter's median over cyclictest's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ratio {
    pub p50: f64,
    pub p99: f64,
}

common::report::document!(
    VsCyclictest,
    "bench jitter --vs-cyclictest's vs_cyclictest.json",
    1
);

impl VsCyclictest {
    /// The rounds run with `s` on the core named `core`, compared: each
    /// tool's median p50 and p99, and this tool's over cyclictest's (a
    /// median under 1 µs counts as 1 µs).
    pub fn compare(s: &Settings, core: String, rounds: Vec<Round>) -> Self {
        use common::report::Document;
        let med = |f: fn(&Round) -> f64| {
            common::quantile::median(rounds.iter().map(f)).unwrap_or(f64::NAN)
        };
        let cyclictest = Percentiles {
            p50_us: med(|r| r.cyclictest.p50_us),
            p99_us: med(|r| r.cyclictest.p99_us),
        };
        let bench = Percentiles {
            p50_us: med(|r| r.bench.p50_us),
            p99_us: med(|r| r.bench.p99_us),
        };
        let ratio = Ratio {
            p50: bench.p50_us / cyclictest.p50_us.max(1.0),
            p99: bench.p99_us / cyclictest.p99_us.max(1.0),
        };
        Self {
            schema_version: Self::SCHEMA_VERSION,
            rate_hz: s.rate_hz,
            duration_s: s.duration_s,
            core,
            fifo_priority: s.fifo,
            cpu_latency: s.cpu_latency,
            cyclictest_args: cyclictest::args(s),
            rounds,
            median: Medians { cyclictest, bench },
            ratio,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dist(p50_us: f64, p99_us: f64) -> Distribution {
        Distribution {
            p50_us,
            p99_us,
            ..Default::default()
        }
    }

    #[test]
    fn medians_are_nearest_rank_and_ratios_floor_cyclictest_at_one_us() {
        let s = Settings {
            rate_hz: 1000.0,
            duration_s: 1.0,
            core: None,
            fifo: None,
            cpu_latency: CpuLatency::Off,
            buckets: 100,
        };
        let rounds = vec![
            Round {
                cyclictest: dist(0.0, 4.0),
                bench: dist(3.0, 8.0),
            },
            Round {
                cyclictest: dist(0.0, 6.0),
                bench: dist(5.0, 10.0),
            },
        ];
        let v = VsCyclictest::compare(&s, "none".into(), rounds);
        // Two rounds: the lower middle one.
        assert_eq!((v.median.bench.p50_us, v.median.bench.p99_us), (3.0, 8.0));
        assert_eq!(v.median.cyclictest.p99_us, 4.0);
        assert_eq!((v.ratio.p50, v.ratio.p99), (3.0, 2.0));
        assert_eq!(v.rounds.len(), 2);
    }
}
