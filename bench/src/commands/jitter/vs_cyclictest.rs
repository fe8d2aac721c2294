//! `bench jitter --vs-cyclictest`: the yardstick and this tool, alternately,
//! with the same settings, each as a child of an unpinned launcher (neither
//! inherits the other's pinning or policy), then both distributions side by
//! side with their ratios.

use std::path::Path;
use std::process::{Command, Stdio};

use common::report::{self as files, Document};
use common::rt::CpuLatency;
use serde::{Deserialize, Serialize};

use super::JitterArgs;
use crate::failure::ChildProblem;
use crate::render::output;
use crate::Failure;
use flexjoint_measure::cyclictest::{self, Distribution, Settings};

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

pub fn run(args: &JitterArgs) -> Result<(), Failure> {
    super::validate(args)?;
    let settings = Settings {
        rate_hz: args.rate,
        duration_s: args.duration,
        core: args.core.get(),
        fifo: args.rt.then_some(args.priority),
        cpu_latency: args.cpu_latency,
        buckets: args.buckets as u64,
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| flexjoint_launch::fresh_run_dir("vs-cyclictest"));
    std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
    let mut rounds = Vec::new();
    for k in 0..args.rounds {
        let c = cyclictest::run(&settings)?;
        let b = bench_round(args, &out.join(format!("round-{k}")))?;
        eprintln!(
            "round {}: cyclictest p50 {} µs p99 {} µs | bench jitter p50 {} µs p99 {} µs",
            k + 1,
            c.p50_us,
            c.p99_us,
            b.p50_us,
            b.p99_us
        );
        rounds.push(Round {
            cyclictest: c,
            bench: b,
        });
    }
    report(args, &settings, &rounds, &out)
}

/// `bench jitter` with the same flags, as a child; its histogram read back
/// at cyclictest's 1 µs resolution.
fn bench_round(args: &JitterArgs, dir: &Path) -> Result<Distribution, Failure> {
    let exe = common::cli::sibling_binary("bench")?;
    let mut cmd = Command::new(exe);
    cmd.args(["jitter", "--wait", "sleep"])
        .args(["--rate", &args.rate.to_string()])
        .args(["--duration", &args.duration.to_string()])
        .args(["--core", &args.core.to_string()])
        .args(["--cpu-latency", &args.cpu_latency.to_string()])
        .args(["--buckets", &args.buckets.to_string()])
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::null());
    if args.rt {
        cmd.args(["--rt", "--priority", &args.priority.to_string()]);
    }
    let status = cmd.status().map_err(|e| Failure::Child {
        program: "bench jitter",
        why: ChildProblem::Start(e),
    })?;
    if !status.success() {
        return Err(Failure::Child {
            program: "bench jitter",
            why: ChildProblem::Ended(status),
        });
    }
    let path = dir.join(files::JITTER_TEXT);
    let text = std::fs::read_to_string(&path).map_err(|e| Failure::io("read", &path, e))?;
    cyclictest::parse(&text, args.buckets as u64)
        .map_err(|source| Failure::CyclictestOutput { path, source })
}

fn report(args: &JitterArgs, s: &Settings, rounds: &[Round], out: &Path) -> Result<(), Failure> {
    // Nearest rank: with an even count of rounds, the lower middle one.
    let med =
        |f: fn(&Round) -> f64| common::quantile::median(rounds.iter().map(f)).unwrap_or(f64::NAN);
    let (c50, c99) = (med(|r| r.cyclictest.p50_us), med(|r| r.cyclictest.p99_us));
    let (b50, b99) = (med(|r| r.bench.p50_us), med(|r| r.bench.p99_us));
    let (r50, r99) = (b50 / c50.max(1.0), b99 / c99.max(1.0));
    println!(
        "bench jitter vs cyclictest: {} Hz, {} s a run, core {}, {}, PM QoS {}, {} rounds alternated",
        args.rate,
        args.duration,
        args.core,
        s.fifo.map_or("SCHED_OTHER".into(), |p| format!("SCHED_FIFO {p}")),
        args.cpu_latency,
        rounds.len()
    );
    println!(
        "\n  {:<8}{:>22}{:>26}   (µs, 1 µs buckets)",
        "round", "cyclictest p50/p99/max", "bench jitter p50/p99/max"
    );
    for (k, r) in rounds.iter().enumerate() {
        let d = |d: &Distribution| format!("{}/{}/{}", d.p50_us, d.p99_us, d.max_us);
        println!("  {:<8}{:>22}{:>26}", k + 1, d(&r.cyclictest), d(&r.bench));
    }
    println!(
        "\n  medians: cyclictest p50 {c50} p99 {c99}; bench jitter p50 {b50} p99 {b99}; ratio bench/cyclictest p50 {r50:.2}, p99 {r99:.2} (goal: within 10 %)"
    );
    let doc = VsCyclictest {
        schema_version: VsCyclictest::SCHEMA_VERSION,
        rate_hz: args.rate,
        duration_s: args.duration,
        core: args.core.to_string(),
        fifo_priority: s.fifo,
        cpu_latency: args.cpu_latency,
        cyclictest_args: cyclictest::args(s),
        rounds: rounds.to_vec(),
        median: Medians {
            cyclictest: Percentiles {
                p50_us: c50,
                p99_us: c99,
            },
            bench: Percentiles {
                p50_us: b50,
                p99_us: b99,
            },
        },
        ratio: Ratio { p50: r50, p99: r99 },
    };
    let path = out.join(files::VS_CYCLICTEST_REPORT);
    output::write_json(&path, &doc)?;
    println!("  results in {}", out.display());
    Ok(())
}
