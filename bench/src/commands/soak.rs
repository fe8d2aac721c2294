//! `bench soak`: long closed-loop runs with the logger attached, one per
//! point, each judged by the chaos audit with no disruption
//! ([`flexjoint_chaos::soak`]): no system allocation in either cycle,
//! each process's resources flat, every cycle and sensor sample
//! accounted, a logged row per cycle. Figures, not timing assertions:
//! misses on a shared VM are reported, not judged.

use std::path::{Path, PathBuf};

use flexjoint_chaos::{ChaosError, ChaosOptions, Progress};
use flexjoint_launch::fresh_run_dir;

pub use flexjoint_chaos::{Soak, SoakPoint};

use crate::render::output;
use crate::Failure;

#[derive(clap::Args)]
pub struct SoakArgs {
    /// Points as RATE:SECONDS, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1000:600,10000:60",
          value_parser = parse_point)]
    pub points: Vec<(f64, f64)>,
    /// A process's private resident memory may grow by at most this much
    /// from the first half of its life to the second (kB) for "flat".
    #[arg(long, default_value_t = 64, value_name = "KB")]
    pub rss_slack_kb: u64,
    /// Results folder (soak.json, one folder per point with its chaos.json
    /// and every process's records), created if missing; default under
    /// runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print soak.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn parse_point(s: &str) -> Result<(f64, f64), String> {
    let (r, d) = s
        .split_once(':')
        .ok_or_else(|| format!("'{s}': expected RATE:SECONDS, as in 1000:600"))?;
    let num = |t: &str| {
        t.parse::<f64>()
            .map_err(|_| format!("'{s}': '{t}' is not a number"))
    };
    let (rate, secs) = (num(r)?, num(d)?);
    if !(rate.is_finite() && rate > 0.0 && rate <= 100_000.0) {
        return Err(format!("'{s}': rate {rate} Hz must be in (0, 100000]"));
    }
    if !(secs.is_finite() && secs >= 1.0) {
        return Err(format!("'{s}': {secs} s must be at least 1 s"));
    }
    Ok((rate, secs))
}

pub fn run(args: &SoakArgs) -> Result<(), Failure> {
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("soak"));
    std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
    let mut points = Vec::new();
    for &(rate, secs) in &args.points {
        eprintln!("bench soak: {rate} Hz for {secs} s with the logger …");
        // The loop as `bench pair` runs it: its watchdog, not the storm's.
        let watchdog = common::spec::WatchdogSpec::default();
        let options = ChaosOptions {
            quiet: true,
            duration_s: secs,
            rate_hz: rate,
            safe_after: watchdog.safe_after,
            resume_after: watchdog.resume_after,
            rss_slack_kb: args.rss_slack_kb,
            out: Some(out.join(format!("point-{rate}hz-{secs}s"))),
            prefix: Some(format!("soak-{}-{rate}", std::process::id())),
            ..ChaosOptions::default()
        };
        let run = flexjoint_chaos::run(&options, &mut |p| {
            if let Progress::Note(line) = p {
                eprintln!("bench soak: {line}");
            }
        })
        .map_err(|e| match e {
            ChaosError::Options(why) => Failure::Input {
                what: format!("point {rate}:{secs}"),
                why: why.to_string(),
            },
            e => Failure::from(e),
        })?;
        if run.report.stopped_early {
            return Err(Failure::Stopped {
                then: Some(format!(
                    ": the point's report is in {}",
                    run.report_path().display()
                )),
            });
        }
        points.push(SoakPoint::of(&run, args.rss_slack_kb));
    }
    let doc = Soak {
        schema_version: <Soak as common::report::Document>::SCHEMA_VERSION,
        points,
        rss_slack_kb: args.rss_slack_kb,
    };
    let path = out.join(common::report::SOAK_REPORT);
    output::write_json(&path, &doc)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        print_table(&doc.points, &out);
    }
    if doc.points.iter().all(SoakPoint::kept) {
        Ok(())
    } else {
        Err(Failure::Checks {
            failed: "some checks failed".into(),
            report: path,
        })
    }
}

/// A count, or "-" for one not reported.
fn count<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

/// Where the cycles went, in two lines.
fn print_accounts(p: &SoakPoint) {
    let a = &p.accounts;
    println!(
        "  cycles: {} in the plant's record, {} dropped by its ring (counted); {} logged, {} the logger counted as missed; {} unaccounted",
        a.plant_rows, a.plant_ring_dropped, a.logged, a.logger_counted_missed, a.unaccounted
    );
    println!(
        "  torques: {} matched to the controller's answers, {} unverified; {} late answers discarded",
        a.torques_matched,
        a.torques_unverified,
        count(p.late_answers)
    );
    println!(
        "  after the stop, no logger: {} cycles; pool blocks beyond one per loan (plant, controller): {}",
        a.no_logger,
        count(p.pool_beyond_loans.map(|(p, c)| format!("{p}, {c}")))
    );
}

/// Each process's resources over its life.
fn print_lives(p: &SoakPoint) {
    for l in &p.lives {
        let (kb, fds, threads) = l
            .growth()
            .map_or(("-".into(), "-".into(), "-".into()), |g| {
                (
                    format!("{:+}", g.0),
                    format!("{:+}", g.1),
                    format!("{:+}", g.2),
                )
            });
        println!(
            "  {:<16} private resident {} kB → {} kB ({kb} kB), descriptors {fds}, threads {threads}; {} samples",
            l.process, l.first_half_rss_kb, l.second_half_rss_kb, l.samples
        );
    }
}

fn print_table(points: &[SoakPoint], out: &Path) {
    for p in points {
        let cycles = p.cycles.unwrap_or(0).max(1) as f64;
        println!(
            "bench soak: {} Hz for {} s — {} cycles, {} misses ({:.4} %, longest run {}), {} safe-state entries",
            p.rate_hz,
            p.duration_s,
            count(p.cycles),
            count(p.deadline_misses),
            100.0 * p.deadline_misses.unwrap_or(0) as f64 / cycles,
            count(p.longest_miss_run),
            count(p.safe_entries)
        );
        print_accounts(p);
        print_lives(p);
        for (what, ok) in &p.checks {
            println!("  [{}] {what}", if *ok { "ok  " } else { "FAIL" });
        }
        for v in p.violations.iter().take(10) {
            println!("  violation: {}: {}: {}", v.invariant, v.episode, v.what);
        }
    }
    println!("  results in {}", out.display());
}
