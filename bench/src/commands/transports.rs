//! `bench transports`: the loop's sensor/torque payloads ping-ponged
//! between two pinned processes over each transport a user might pick,
//! interleaved in rounds (A B C … A B C …) so that machine drift favours
//! none, beside the physical floor and bare iceoryx2, and the closed loop
//! itself.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use common::cli::CoreArg;
use common::config::SimConfig;
use common::report::{self, Document};
use common::rt;
use common::stats::{LatencyHistogram, Summary};
use serde::{Deserialize, Serialize};

use crate::render::output;
use crate::Failure;
use flexjoint_launch::{default_spec, Launch};
use flexjoint_measure::transports::{self as measure, Transport, Turn};

#[derive(clap::Args)]
pub struct TransportsArgs {
    /// Round trips per transport (after warm-up), split over the rounds.
    #[arg(long, default_value_t = 20_000)]
    pub trips: u64,
    /// Rounds: each transport runs trips/rounds per round, in turn.
    #[arg(long, default_value_t = 4)]
    pub rounds: u64,
    /// Unrecorded round trips at the start of each turn.
    #[arg(long, default_value_t = 500)]
    pub warmup: u64,
    /// Core of the pinging side.
    #[arg(long, default_value = "0")]
    pub ping_core: CoreArg,
    /// Core of the echoing process.
    #[arg(long, default_value = "1")]
    pub echo_core: CoreArg,
    /// Rate of the closed loop and of the paced iceoryx2 ping-pong (Hz).
    #[arg(long, default_value_t = 1000.0, allow_hyphen_values = true)]
    pub loop_rate: f64,
    /// Transports to run (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub only: Vec<Transport>,
    /// Folder for transports.json, transports.png and one .hgrm per
    /// transport, created if missing.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// One turn of the closed loop: a `bench pair` run of `warmup + trips`
/// cycles; the round trips are rebuilt exactly from the plant's per-cycle
/// record (torque received − sample sent). Cycles whose torque missed the
/// budget have no round trip: they are counted in `unanswered`, so the
/// loop's tail is a lower bound where misses occurred.
fn loop_turn(
    a: &TransportsArgs,
    trips: u64,
    hist: &mut LatencyHistogram,
    unanswered: &mut u64,
) -> Result<(), Failure> {
    let dir = measure::tempfile_dir()?;
    let cycles = a.warmup + trips;
    let prefix = format!("transports-loop-{}", std::process::id());
    let mut spec = default_spec(prefix, a.loop_rate, cycles as f64 / a.loop_rate);
    spec.warmup_cycles = a.warmup;
    spec.wait = common::wait::WaitStrategy::Spin;
    spec.cores.plant = a.ping_core.get();
    spec.cores.controller = a.echo_core.get();
    let result = crate::point::run("transports", &dir, Launch::new(spec))
        .and_then(|_| Ok(report::read_plant_csv(&dir.join(report::PLANT_TRAJECTORY))?));
    let rows = match result {
        Ok(rows) => rows,
        Err(e) => {
            // Keep the folder: its logs say what went wrong.
            return Err(Failure::Step {
                step: "the closed loop's turn",
                why: format!("{e} (folder {})", dir.display()),
            });
        }
    };
    for r in rows
        .iter()
        .filter(|r| r.flags & common::msg::flags::WARMUP == 0)
    {
        if r.t_torque_ns != 0 {
            hist.record(r.t_torque_ns - r.t_sample_ns);
        } else {
            *unanswered += 1;
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

/// A turn of `trips` round trips with the settings of `a`.
fn turn_of(a: &TransportsArgs, trips: u64) -> Turn {
    let sim = SimConfig {
        rate: a.loop_rate,
        ..SimConfig::default()
    };
    Turn {
        warmup: a.warmup,
        trips,
        ping_core: a.ping_core,
        echo_core: a.echo_core,
        loop_period_ns: sim.period_ns(),
    }
}

/// One row of the table and of transports.json.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub transport: Cow<'static, str>,
    pub latency_ns: Summary,
    pub recorded: u64,
    pub unanswered: u64,
    pub p50_over_iceoryx2: Option<f64>,
    pub p99_over_iceoryx2: Option<f64>,
    pub p50_over_floor: Option<f64>,
    pub p99_over_floor: Option<f64>,
}

/// transports.json: the settings and one row per transport.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TransportsReport {
    pub schema_version: u32,
    pub trips: u64,
    pub rounds: u64,
    pub warmup: u64,
    pub loop_rate_hz: f64,
    pub cores: Cores,
    pub transports: Vec<Row>,
    pub environment: rt::Environment,
}

/// The pinging and the echoing side's cores.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cores {
    pub ping: String,
    pub echo: String,
}

common::report::document!(TransportsReport, "bench transports' transports.json", 1);

/// `x / base`, none without a base.
fn ratio(x: u64, base: Option<u64>) -> Option<f64> {
    base.filter(|b| *b > 0).map(|b| x as f64 / b as f64)
}

pub fn run(a: &TransportsArgs) -> Result<(), Failure> {
    if a.trips == 0 || a.rounds == 0 || a.rounds > a.trips {
        return Err(Failure::input(
            format!("--trips {} --rounds {}", a.trips, a.rounds),
            "need trips ≥ rounds ≥ 1",
        ));
    }
    if !(a.loop_rate.is_finite() && a.loop_rate > 0.0 && a.loop_rate <= 100_000.0) {
        return Err(Failure::flag(
            "--loop-rate",
            a.loop_rate,
            "must be in (0, 100000] Hz",
        ));
    }
    let chosen: Vec<Transport> = if a.only.is_empty() {
        Transport::ALL.to_vec()
    } else {
        a.only.clone()
    };
    let (hists, unanswered) = measure_all(a, &chosen)?;
    let sums: Vec<Summary> = hists.iter().map(|h| h.summary()).collect();
    let find = |t: Transport| chosen.iter().position(|c| *c == t).map(|i| sums[i]);
    let (ice, floor) = (find(Transport::Iceoryx2), find(Transport::Floor));
    let rows: Vec<Row> = chosen
        .iter()
        .zip(&sums)
        .zip(&unanswered)
        .map(|((t, s), u)| Row {
            transport: Cow::Borrowed(t.name()),
            latency_ns: *s,
            recorded: s.count,
            unanswered: *u,
            p50_over_iceoryx2: ratio(s.p50, ice.map(|i| i.p50)),
            p99_over_iceoryx2: ratio(s.p99, ice.map(|i| i.p99)),
            p50_over_floor: ratio(s.p50, floor.map(|f| f.p50)),
            p99_over_floor: ratio(s.p99, floor.map(|f| f.p99)),
        })
        .collect();
    print_table(a, &rows);
    if let Some(l) = rows.iter().find(|r| r.transport == Transport::Loop.name()) {
        let paced = find(Transport::Iceoryx2Paced);
        println!(
            "closed loop at {} Hz, spin: p50 {} × bare iceoryx2 back to back, {} × iceoryx2 at the loop's pace; {} of {} cycles missed the budget (no round trip recorded for them)",
            a.loop_rate,
            two(l.p50_over_iceoryx2),
            two(ratio(l.latency_ns.p50, paced.map(|p| p.p50))),
            l.unanswered,
            l.unanswered + l.recorded
        );
    }
    if let Some(dir) = &a.out {
        write(dir, a, &chosen, &hists, &rows)?;
    }
    Ok(())
}

/// Every chosen transport, `a.rounds` times in turn.
fn measure_all(
    a: &TransportsArgs,
    chosen: &[Transport],
) -> Result<(Vec<LatencyHistogram>, Vec<u64>), Failure> {
    let mut hists: Vec<LatencyHistogram> = chosen.iter().map(|_| LatencyHistogram::new()).collect();
    let mut unanswered = vec![0u64; chosen.len()];
    let per_round = a.trips / a.rounds;
    let bar = crate::render::progress::bar(a.rounds * chosen.len() as u64, "bench transports");
    for round in 0..a.rounds {
        let trips = if round + 1 == a.rounds {
            a.trips - per_round * (a.rounds - 1)
        } else {
            per_round
        };
        for ((t, h), u) in chosen.iter().zip(hists.iter_mut()).zip(&mut unanswered) {
            bar.set_message(format!("round {}/{} {}", round + 1, a.rounds, t.name()));
            if *t == Transport::Loop {
                loop_turn(a, trips, h, u)?;
            } else {
                measure::turn(*t, &turn_of(a, trips), h)?;
            }
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    Ok((hists, unanswered))
}

fn two(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

fn print_table(a: &TransportsArgs, rows: &[Row]) {
    let us = |v: u64| format!("{:.2}", v as f64 / 1e3);
    println!(
        "{:<16}{:>9}{:>9}{:>9}{:>10}{:>10}   {:>12}{:>12}{:>12}{:>12}",
        "transport",
        "p50",
        "p99",
        "p99.9",
        "p99.99",
        "max",
        "p50/iox2",
        "p99/iox2",
        "p50/floor",
        "p99/floor"
    );
    for r in rows {
        let s = &r.latency_ns;
        println!(
            "{:<16}{:>9}{:>9}{:>9}{:>10}{:>10}   {:>12}{:>12}{:>12}{:>12}",
            r.transport,
            us(s.p50),
            us(s.p99),
            us(s.p999),
            us(s.p9999),
            us(s.max),
            two(r.p50_over_iceoryx2),
            two(r.p99_over_iceoryx2),
            two(r.p50_over_floor),
            two(r.p99_over_floor)
        );
    }
    println!(
        "(µs; {} round trips each in {} interleaved rounds, ping on core {}, echo on core {})",
        a.trips, a.rounds, a.ping_core, a.echo_core
    );
}

/// transports.json, one .hgrm per transport and transports.png.
fn write(
    dir: &Path,
    a: &TransportsArgs,
    chosen: &[Transport],
    hists: &[LatencyHistogram],
    rows: &[Row],
) -> Result<(), Failure> {
    std::fs::create_dir_all(dir).map_err(|e| Failure::io("create", dir, e))?;
    for (t, h) in chosen.iter().zip(hists) {
        report::write_hgrm(dir, t.name(), h)
            .map_err(|e| Failure::io("write", &dir.join(format!("{}.hgrm", t.name())), e))?;
    }
    let doc = TransportsReport {
        schema_version: TransportsReport::SCHEMA_VERSION,
        trips: a.trips,
        rounds: a.rounds,
        warmup: a.warmup,
        loop_rate_hz: a.loop_rate,
        cores: Cores {
            ping: a.ping_core.to_string(),
            echo: a.echo_core.to_string(),
        },
        transports: rows.to_vec(),
        environment: rt::Environment::probe(),
    };
    output::write_json(&dir.join(report::TRANSPORTS_REPORT), &doc)?;
    let curves: Vec<(&str, Vec<(f64, f64)>)> = chosen
        .iter()
        .zip(hists)
        .map(|(t, h)| {
            let c = h
                .percentile_curve()
                .into_iter()
                .map(|(q, v)| (q, v as f64))
                .collect();
            (t.name(), c)
        })
        .collect();
    crate::render::plot::percentiles(
        &dir.join(report::TRANSPORTS_PLOT),
        "round trip by transport (HdrHistogram percentiles)",
        &curves,
    )
}
