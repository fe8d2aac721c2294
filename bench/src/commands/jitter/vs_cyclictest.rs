//! `bench jitter --vs-cyclictest`: the yardstick and this tool, alternately,
//! with the same settings, each as a child of an unpinned launcher (neither
//! inherits the other's pinning or policy), then both distributions side by
//! side with their ratios.

use std::path::Path;
use std::process::{Command, Stdio};

use common::report as files;

use super::JitterArgs;
use crate::failure::ChildProblem;
use crate::render::output;
use crate::Failure;
use flexjoint_measure::cyclictest::{self, Distribution, Settings};
pub use flexjoint_measure::vs_cyclictest::{Round, VsCyclictest};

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
    let doc = VsCyclictest::compare(s, args.core.to_string(), rounds.to_vec());
    let (c, b, r) = (&doc.median.cyclictest, &doc.median.bench, &doc.ratio);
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
        "\n  medians: cyclictest p50 {} p99 {}; bench jitter p50 {} p99 {}; ratio bench/cyclictest p50 {:.2}, p99 {:.2} (goal: within 10 %)",
        c.p50_us, c.p99_us, b.p50_us, b.p99_us, r.p50, r.p99
    );
    let path = out.join(files::VS_CYCLICTEST_REPORT);
    output::write_json(&path, &doc)?;
    println!("  results in {}", out.display());
    Ok(())
}
