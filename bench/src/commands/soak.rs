//! `bench soak`: long closed-loop runs with the logger attached, one
//! `bench pair --logger` run per point, and the books balanced afterwards:
//! no system allocation in either cycle, resident memory flat, every
//! sample on every channel either delivered or counted, every miss in the
//! record. Figures, not timing assertions: misses on a shared VM are
//! reported, not judged.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::msg::flags;
use common::report::accounting::SensorBooks;
use common::report::summary::Allocations;
use common::report::{self, Document, PairSummary};
use serde::{Deserialize, Serialize};

use crate::render::output;
use crate::Failure;
use flexjoint_launch::{default_spec, fresh_run_dir, Launch};

#[derive(clap::Args)]
pub struct SoakArgs {
    /// Points as RATE:SECONDS, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "1000:600,10000:60",
          value_parser = parse_point)]
    pub points: Vec<(f64, f64)>,
    /// How often the launcher samples each process's resident memory (s).
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub rss_every: f64,
    /// Resident memory may grow by at most this much between the first and
    /// the last sample (kB) for "flat".
    #[arg(long, default_value_t = 64, value_name = "KB")]
    pub rss_slack_kb: u64,
    /// Results folder (soak.json, one pair-* folder per point), created if
    /// missing; default under runs/.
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

/// What one point's books say. A figure a process did not report (it
/// crashed) is none, and the checks on it fail.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct SoakPoint {
    pub rate_hz: f64,
    pub duration_s: f64,
    pub cycles: u64,
    /// Misses after warm-up, and in warm-up.
    pub deadline_misses: u64,
    pub warmup_misses: u64,
    pub longest_miss_run: u64,
    /// Cycles flagged MISS in the plant's record (must equal the two above).
    pub misses_in_record: u64,
    pub safe_entries: u64,
    /// Every sensor sample: published by the plant, received and answered
    /// by the controller, received by the logger, each counted on its own;
    /// none when the controller did not serve the run to its END.
    pub sensor: Option<SensorBooks>,
    /// Answers that came after their deadline (discarded by the plant).
    pub late_answers: u64,
    /// The logger's rows (must equal cycles) and its losses per stream.
    pub logger_rows: Option<u64>,
    pub logger_missed_plant_state: Option<u64>,
    pub logger_missed_telemetry: Option<u64>,
    /// System allocations in the cycle (must be 0) and pool blocks = loans.
    pub allocations: Allocations,
    /// Resident memory per process (kB): first sample, last sample, growth.
    pub rss_kb: BTreeMap<String, RssGrowth>,
    pub checks: Vec<(String, bool)>,
}

/// One process's resident memory over a point.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct RssGrowth {
    pub first: Option<u64>,
    pub last: Option<u64>,
    /// last − first (kB); 0 without two samples.
    pub growth: i64,
    pub samples: Option<u64>,
}

/// soak.json.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Soak {
    pub schema_version: u32,
    pub points: Vec<SoakPoint>,
    pub rss_every_s: f64,
    pub rss_slack_kb: u64,
}

common::report::document!(Soak, "bench soak's soak.json", 2);

pub fn run(args: &SoakArgs) -> Result<(), Failure> {
    if !(args.rss_every.is_finite() && args.rss_every >= 0.1) {
        return Err(Failure::flag(
            "--rss-every",
            args.rss_every,
            "must be at least 0.1 s",
        ));
    }
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("soak"));
    std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
    let mut points = Vec::new();
    for &(rate, secs) in &args.points {
        let dir = out.join(format!("pair-{rate}hz-{secs}s"));
        eprintln!("bench soak: {rate} Hz for {secs} s with the logger …");
        let prefix = format!("soak-{}-{rate}", std::process::id());
        let launch = Launch::new(default_spec(prefix, rate, secs))
            .logger(true)
            .rss_every(std::time::Duration::from_secs_f64(args.rss_every));
        let summary = crate::point::run("soak", &dir, launch)?;
        points.push(book(rate, secs, &summary, &dir, args.rss_slack_kb)?);
    }
    let doc = Soak {
        schema_version: Soak::SCHEMA_VERSION,
        points,
        rss_every_s: args.rss_every,
        rss_slack_kb: args.rss_slack_kb,
    };
    let path = out.join(report::SOAK_REPORT);
    output::write_json(&path, &doc)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        print_table(&doc.points, &out);
    }
    if doc
        .points
        .iter()
        .all(|p| p.checks.iter().all(|(_, ok)| *ok))
    {
        Ok(())
    } else {
        Err(Failure::Checks {
            failed: "some checks failed".into(),
            report: path,
        })
    }
}

/// Each process's resident memory, and whether every one stayed flat.
fn rss_growth(s: &PairSummary, slack: u64) -> (BTreeMap<String, RssGrowth>, bool) {
    let mut flat = true;
    let mut by_name = BTreeMap::new();
    for name in ["plant-proc", "controller-proc", "logger-proc"] {
        let r = s.rss_kb.get(name);
        let (first, last) = (r.and_then(|r| r.first_kb), r.and_then(|r| r.last_kb));
        let growth = match (first, last) {
            (Some(f), Some(l)) => l as i64 - f as i64,
            _ => 0,
        };
        flat &= first.is_some() && growth <= slack as i64;
        let samples = r.map(|r| r.samples);
        by_name.insert(
            name.to_string(),
            RssGrowth {
                first,
                last,
                growth,
                samples,
            },
        );
    }
    (by_name, flat)
}

fn book(
    rate: f64,
    secs: f64,
    s: &PairSummary,
    dir: &Path,
    slack: u64,
) -> Result<SoakPoint, Failure> {
    let rows = report::read_plant_csv(&dir.join(report::PLANT_TRAJECTORY))?;
    let cycles = s.plant.cycles;
    let misses_in_record = rows.iter().filter(|r| r.flags & flags::MISS != 0).count() as u64;
    let lg = s.logger.as_ref();
    let sensor = s
        .controller
        .as_ref()
        .filter(|c| c.end_reason == common::report::EndReason::End)
        .map(|c| SensorBooks::of(&s.plant, c, lg));
    let logger_rows = lg.map(|l| l.rows_written);
    let missed_plant_state = lg.map(|l| l.plant_state.missed);
    let a = &s.allocations();
    let (rss_kb, rss_flat) = rss_growth(s, slack);
    let checks = vec![
        (
            "no system allocation in either cycle".to_string(),
            a.plant == 0 && a.controller == Some(0),
        ),
        (
            "pool blocks = transport loans (iceoryx2's per-loan state only)".into(),
            a.plant_pool == a.plant_transport_loans
                && a.controller_pool == a.controller_transport_loans,
        ),
        (
            format!("resident memory flat (growth ≤ {slack} kB)"),
            rss_flat,
        ),
        (
            "every cycle in the plant's record".into(),
            rows.len() as u64 == cycles,
        ),
        (
            "every miss in the record".into(),
            misses_in_record == s.plant.deadline_misses + s.plant.warmup_misses,
        ),
        (
            "every sensor sample accounted: the plant's, the controller's and the logger's counts agree".into(),
            sensor.as_ref().is_some_and(|b| b.unaccounted == 0 && b.logger.is_some()),
        ),
        (
            "the logger wrote a row per cycle".into(),
            logger_rows == Some(cycles),
        ),
        (
            "the logger lost no plant-state sample".into(),
            missed_plant_state == Some(0),
        ),
    ];
    Ok(SoakPoint {
        rate_hz: rate,
        duration_s: secs,
        cycles,
        deadline_misses: s.plant.deadline_misses,
        warmup_misses: s.plant.warmup_misses,
        longest_miss_run: s.plant.longest_miss_run,
        misses_in_record,
        safe_entries: s.plant.watchdog.safe_entries,
        sensor,
        late_answers: s.plant.stale_torques,
        logger_rows,
        logger_missed_plant_state: missed_plant_state,
        logger_missed_telemetry: lg.map(|l| l.telemetry.missed),
        allocations: a.clone(),
        rss_kb,
        checks,
    })
}

/// The sensor samples' books in two lines, and what did not add up.
fn print_sensor(p: &SoakPoint) {
    let Some(b) = &p.sensor else {
        println!("  sensor: not accounted (the controller did not serve the run to its END)");
        return;
    };
    println!(
        "  sensor: {} published; the controller received {} ({} answered, {} refused), {} overwritten before it saw them; {} unaccounted; {} late answers discarded",
        b.published, b.received, b.answered, b.refused, b.overwritten, b.unaccounted, p.late_answers
    );
    if let Some(l) = &b.logger {
        println!(
            "  sensor at the logger: {} received, {} lost to its full buffer, {} never published",
            l.received, l.lost_to_full_buffer, l.never_published
        );
    }
    for f in &b.findings {
        println!("  sensor: {f}");
    }
}

/// A count, or "-" for one not reported.
fn count<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map_or("-".into(), |v| v.to_string())
}

fn print_table(points: &[SoakPoint], out: &Path) {
    for p in points {
        println!(
            "bench soak: {} Hz for {} s — {} cycles, {} misses ({:.4} %, longest run {}), {} safe-state entries",
            p.rate_hz,
            p.duration_s,
            p.cycles,
            p.deadline_misses,
            100.0 * p.deadline_misses as f64 / p.cycles.max(1) as f64,
            p.longest_miss_run,
            p.safe_entries
        );
        print_sensor(p);
        println!(
            "  logger: {} rows; missed plant-state {}, telemetry {} (cycles the controller did not answer)",
            count(p.logger_rows),
            count(p.logger_missed_plant_state),
            count(p.logger_missed_telemetry)
        );
        for (name, r) in &p.rss_kb {
            let kb = |v: Option<u64>| serde_json::to_string(&v).unwrap_or_default();
            println!(
                "  {name:<16} resident {} kB → {} kB ({:+} kB, {} samples)",
                kb(r.first),
                kb(r.last),
                r.growth,
                kb(r.samples)
            );
        }
        for (what, ok) in &p.checks {
            println!("  [{}] {what}", if *ok { "ok  " } else { "FAIL" });
        }
    }
    println!("  results in {}", out.display());
}
