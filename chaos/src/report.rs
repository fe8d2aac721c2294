//! What a chaos run reports: chaos.json (schema 1), the tables on stdout,
//! and the timeline picture. Also the checks that need more than the
//! records: the rogues' verdicts, each life's resources, and what iceoryx2
//! holds after the run.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use common::config::Config;
use common::report::Document;
use flexjoint_launch::Finished;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::books::{self, Accounts, Books, Findings, PhaseMisses, PlantEpisode, Violation};
use super::procs::Life;
use super::schedule::{FaultKind, Schedule, Target};
use super::storm::Done;

/// p50 / p99 / max of one recovery measure (s), over `n` injections.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub n: usize,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Quantiles {
    /// Nearest rank ([`common::quantile`]), as every set's quantile.
    fn of(v: Vec<f64>) -> Option<Self> {
        let v = common::quantile::sorted_finite(v);
        if v.is_empty() {
            return None;
        }
        let q = |p: f64| common::quantile::nearest_rank(&v, p);
        Some(Self {
            n: v.len(),
            p50: q(0.5),
            p99: q(0.99),
            max: v[v.len() - 1],
        })
    }
}

/// One fault kind's line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KindRow {
    pub kind: FaultKind,
    pub injected: usize,
    /// Injected without an error and no violation blamed on it.
    pub survived: usize,
    pub violations: usize,
    /// Recovery measures by name (s): `safe_entered`, `safe_left`,
    /// `first_answer`, `first_logged_row`.
    pub recovery: BTreeMap<String, Quantiles>,
}

/// chaos.json.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Chaos {
    pub schema_version: u32,
    pub seed: u64,
    pub duration_s: f64,
    pub rate_hz: f64,
    /// Ended by SIGINT/SIGTERM before the schedule's end.
    pub stopped_early: bool,
    /// CLOCK_MONOTONIC (ns) of the storm's 0 s.
    pub start_ns: u64,
    pub overlapping_pairs: usize,
    pub kinds: Vec<KindRow>,
    pub misses_by_phase: BTreeMap<String, PhaseMisses>,
    pub accounts: Accounts,
    pub lives: Vec<Life>,
    /// How each process of the loop ended at the run's end.
    pub processes: Vec<(String, String)>,
    pub violations: Vec<Violation>,
    pub schedule: Schedule,
    pub done: Vec<Done>,
}

common::report::document!(Chaos, "bench chaos's chaos.json", 1);

impl Chaos {
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        schedule: &Schedule,
        done: &[Done],
        books: &Books,
        findings: Findings,
        lives: &[Life],
        finished: &Finished,
        stopped_early: bool,
        start_ns: u64,
    ) -> Self {
        let spans = |kind: FaultKind| -> Vec<(u64, u64)> {
            done.iter()
                .filter(|d| schedule.injections[d.id].kind == kind && d.began_ns != 0)
                .map(|d| {
                    (
                        d.began_ns,
                        if d.ended_ns == 0 {
                            u64::MAX
                        } else {
                            d.ended_ns
                        },
                    )
                })
                .collect()
        };
        let misses_by_phase = books::misses_by_phase(
            books.plants,
            &spans(FaultKind::Load),
            &spans(FaultKind::Stress),
        );
        let kinds = schedule
            .kinds
            .iter()
            .map(|&k| kind_row(k, schedule, done, books, &findings.violations))
            .collect();
        Self {
            schema_version: Self::SCHEMA_VERSION,
            seed: schedule.seed,
            duration_s: schedule.duration_s,
            rate_hz: 1.0 / schedule.timing.period_s,
            stopped_early,
            start_ns,
            overlapping_pairs: schedule.overlapping_pairs(),
            kinds,
            misses_by_phase,
            accounts: findings.accounts,
            lives: lives.to_vec(),
            processes: finished
                .logs
                .iter()
                .map(|l| (l.name.to_string(), l.status.clone()))
                .collect(),
            violations: findings.violations,
            schedule: schedule.clone(),
            done: done.to_vec(),
        }
    }
}

fn kind_row(
    kind: FaultKind,
    schedule: &Schedule,
    done: &[Done],
    books: &Books,
    violations: &[Violation],
) -> KindRow {
    let mine: Vec<&Done> = done
        .iter()
        .filter(|d| schedule.injections[d.id].kind == kind && d.began_ns != 0)
        .collect();
    let blamed = |d: &Done| violations.iter().filter(|v| v.fault == Some(d.id)).count();
    let mut recovery: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for d in &mine {
        for (name, s) in recovered(kind, d, books) {
            recovery.entry(name.into()).or_default().push(s);
        }
    }
    KindRow {
        kind,
        injected: mine.len(),
        survived: mine
            .iter()
            .filter(|d| d.error.is_none() && blamed(d) == 0)
            .count(),
        violations: mine.iter().map(|d| blamed(d)).sum(),
        recovery: recovery
            .into_iter()
            .filter_map(|(k, v)| Quantiles::of(v).map(|q| (k, q)))
            .collect(),
    }
}

/// The recovery measures of one injection (s), from the records' stamps.
fn recovered(kind: FaultKind, d: &Done, books: &Books) -> Vec<(&'static str, f64)> {
    use FaultKind::*;
    let s = |from: u64, to: u64| to.saturating_sub(from) as f64 * 1e-9;
    let rows = || books.plants.iter().flat_map(|p| &p.rows);
    let mut out = Vec::new();
    match kind {
        ControllerKill | ControllerStopLong | ControllerStopShort => {
            let entered = rows()
                .filter(|r| r.t_sample_ns >= d.began_ns && r.t_sample_ns <= d.ended_ns)
                .find(|r| r.safe());
            if let Some(e) = entered {
                out.push(("safe_entered", s(d.began_ns, e.t_sample_ns)));
            }
            let after = rows().filter(|r| r.t_sample_ns >= d.ended_ns);
            let first = after.clone().find(|r| !r.missed());
            if let Some(a) = first {
                out.push(("first_answer", s(d.ended_ns, a.t_sample_ns)));
            }
            if entered.is_some() {
                if let Some(l) = after.clone().find(|r| !r.safe() && !r.missed()) {
                    out.push(("safe_left", s(d.ended_ns, l.t_sample_ns)));
                }
            }
        }
        PlantKill | PlantStop => {
            if let Some(a) = rows().find(|r| r.t_sample_ns >= d.ended_ns && !r.missed()) {
                out.push(("first_answer", s(d.ended_ns, a.t_sample_ns)));
            }
        }
        LoggerKill | LoggerDiskFull => {
            let next = d.restarted_in.as_deref();
            let logger = books.loggers.iter().find(|l| Some(l.name.as_str()) == next);
            if let Some(r) = logger.and_then(|l| l.rows.first()) {
                out.push(("first_logged_row", s(d.ended_ns, r.t_sample_ns)));
            }
        }
        _ => {}
    }
    out
}

/// A rogue controller or plant must have been refused by name within its
/// hold: an exit of its own that is not 0, the refusal on its stderr.
pub fn check_rogues(schedule: &Schedule, done: &[Done], f: &mut Findings) {
    for d in done {
        let kind = schedule.injections[d.id].kind;
        if !matches!(kind, FaultKind::RogueController | FaultKind::RoguePlant) || d.began_ns == 0 {
            continue;
        }
        let exit = d.rogue_exit.as_deref().unwrap_or("not seen");
        let said = d.rogue_said.as_deref().unwrap_or("");
        let refused =
            exit.starts_with("exit status ") && exit != "exit status 0" && said.contains("another");
        if !refused {
            f.violations.push(Violation {
                invariant: "a second controller or plant is refused".into(),
                episode: kind.to_string(),
                seq: None,
                fault: Some(d.id),
                what: format!("{exit}; it said: {said}"),
            });
        }
    }
}

/// Each life's memory, descriptors and threads stayed flat.
pub fn check_lives(lives: &[Life], slack_kb: u64, f: &mut Findings) {
    for l in lives {
        if l.flat(slack_kb) == Some(false) {
            let (kb, fds, th) = l.growth().unwrap_or_default();
            f.violations.push(Violation {
                invariant: format!("resources flat over a life (private resident ≤ +{slack_kb} kB, descriptors and threads +0)"),
                episode: format!("{} life {}", l.process, l.episode),
                seq: None,
                fault: None,
                what: format!("pid {}: {kb:+} kB resident, {fds:+} descriptors, {th:+} threads", l.pid),
            });
        }
    }
}

/// After the run no service under the prefix is left and no dead node of
/// a process this run started: iceoryx2 is as clean as before it
/// (no `bench clean` ran).
pub fn check_iceoryx2(prefix: &str, pids: &[u32], f: &mut Findings) {
    const WHAT: &str = "no iceoryx2 node or service left";
    let mut left = |what: String| {
        f.violations.push(Violation {
            invariant: WHAT.into(),
            episode: prefix.into(),
            seq: None,
            fault: None,
            what,
        })
    };
    match common::census::services_under(prefix) {
        Ok(services) => {
            for s in services {
                left(format!(
                    "service '{}' ({}) with {} node(s)",
                    s.name,
                    s.pattern,
                    s.nodes.len()
                ));
            }
        }
        Err(e) => left(format!("cannot list services: {e}")),
    }
    match common::census::dead_nodes() {
        Ok(dead) => {
            for d in dead
                .iter()
                .filter(|d| d.pid().is_some_and(|p| pids.contains(&p)))
            {
                left(format!("dead node {}", d.who()));
            }
        }
        Err(e) => left(format!("cannot list nodes: {e}")),
    }
}

/// One line per injection: when, what, how long, what it overlaps.
pub fn print_schedule(s: &Schedule, out: &mut dyn Write) {
    let _ = writeln!(
        out,
        "bench chaos: seed {}, {} s at {} Hz, {} faults ({} overlapping pairs):",
        s.seed,
        s.duration_s,
        1.0 / s.timing.period_s,
        s.injections.len(),
        s.overlapping_pairs()
    );
    for i in &s.injections {
        let _ = writeln!(
            out,
            "  #{:<4} {:>8.3} s  {:<22} for {:>6.3} s{}",
            i.id,
            i.at_s,
            i.kind.name(),
            i.hold_s,
            i.overlaps
                .map_or(String::new(), |o| format!("  (during #{o})"))
        );
    }
}

pub fn print(doc: &Chaos, out: &Path) {
    println!(
        "bench chaos: seed {}, {} s at {} Hz{}: {} faults, {} overlapping pairs",
        doc.seed,
        doc.duration_s,
        doc.rate_hz,
        if doc.stopped_early {
            " (stopped early)"
        } else {
            ""
        },
        doc.done.iter().filter(|d| d.began_ns != 0).count(),
        doc.overlapping_pairs
    );
    println!(
        "  {:<22} {:>8} {:>8} {:>10}  recovery p50 / p99 / max (ms)",
        "fault", "injected", "survived", "violations"
    );
    for k in &doc.kinds {
        let rec: Vec<String> = k
            .recovery
            .iter()
            .map(|(n, q)| {
                format!(
                    "{n} {:.1} / {:.1} / {:.1}",
                    q.p50 * 1e3,
                    q.p99 * 1e3,
                    q.max * 1e3
                )
            })
            .collect();
        println!(
            "  {:<22} {:>8} {:>8} {:>10}  {}",
            k.kind.name(),
            k.injected,
            k.survived,
            k.violations,
            rec.join(", ")
        );
    }
    print_books(doc);
    let judged = doc.lives.iter().filter(|l| l.settled.is_some()).count();
    println!(
        "  lives: {} ({} long enough to judge their resources)",
        doc.lives.len(),
        judged
    );
    if doc.violations.is_empty() {
        println!("  violations: none");
    } else {
        println!("  violations: {}", doc.violations.len());
        for v in doc.violations.iter().take(20) {
            println!(
                "    [{}] {}{}{}: {}",
                v.invariant,
                v.episode,
                v.seq.map_or(String::new(), |s| format!(" seq {s}")),
                v.fault.map_or(String::new(), |f| format!(
                    " (fault #{f} {})",
                    doc.schedule.injections[f].kind
                )),
                v.what
            );
        }
    }
    println!("  results in {}", out.display());
}

/// Misses by phase and where every cycle went.
fn print_books(doc: &Chaos) {
    for (phase, m) in &doc.misses_by_phase {
        let causes: Vec<String> = m.by_cause.iter().map(|(c, n)| format!("{c} {n}")).collect();
        println!(
            "  misses while {phase:<6} {} of {} cycles ({:.3} %): {}",
            m.misses,
            m.cycles,
            100.0 * m.misses as f64 / m.cycles.max(1) as f64,
            causes.join(", ")
        );
    }
    let a = &doc.accounts;
    println!(
        "  plant: {} cycles recorded, {} dropped by its ring, {} lost with a kill after the last written row",
        a.plant_rows, a.plant_ring_dropped, a.plant_lost_to_kill
    );
    println!(
        "  logger: {} logged, {} counted missed, {} lost with a killed logger, {} of a killed plant's tail never received, {} not written (disk full), {} with no logger running",
        a.logged,
        a.logger_counted_missed,
        a.logger_lost_to_kill,
        a.logger_lost_across_restart,
        a.logger_not_written,
        a.no_logger
    );
    println!(
        "  torques: {} matched to our controller's answers, {} in a stretch its record lacks; unaccounted cycles: {}",
        a.torques_matched, a.torques_unverified, a.unaccounted
    );
}

/// Per bucket of the run: the largest |e|, any miss, any safe cycle.
fn buckets(
    doc: &Chaos,
    plants: &[PlantEpisode],
    scenario: &Config,
    bucket: f64,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let t = |ns: u64| (ns as f64 - doc.start_ns as f64) * 1e-9;
    // Per bucket: the largest |e|, and the share of its cycles missed and safe.
    let n = (doc.duration_s / bucket).ceil() as usize + 1;
    let mut err = vec![f64::NAN; n];
    let (mut cycles, mut miss, mut safe) = (vec![0u32; n], vec![0u32; n], vec![0u32; n]);
    for r in plants.iter().flat_map(|p| &p.rows) {
        let x = t(r.t_sample_ns);
        if !(0.0..=doc.duration_s).contains(&x) {
            continue;
        }
        let i = (x / bucket) as usize;
        let e = (r.x[2] - scenario.reference.sample(r.sim_time).r).abs();
        err[i] = if err[i].is_nan() { e } else { err[i].max(e) };
        cycles[i] += 1;
        miss[i] += u32::from(r.missed());
        safe[i] += u32::from(r.safe());
    }
    let share = |k: &[u32]| -> Vec<f64> {
        k.iter()
            .zip(&cycles)
            .map(|(&k, &n)| {
                if n == 0 {
                    0.0
                } else {
                    100.0 * f64::from(k) / f64::from(n)
                }
            })
            .collect()
    };
    (err, share(&miss), share(&safe))
}

/// The strip under the timeline: the share of each bucket's cycles that
/// missed their deadline and that the plant spent in its safe state. At an
/// hour's scale every bucket holds some miss, so marks alone would be one
/// solid line; the share tells a storm from a quiet stretch.
fn marks_strip(
    bottom: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    duration_s: f64,
    bucket: f64,
    miss: &[f64],
    safe: &[f64],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut m = ChartBuilder::on(bottom)
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..duration_s, 0.0..100.0)?;
    m.configure_mesh()
        .y_labels(5)
        .y_desc("% of cycles")
        .x_desc("t (s)")
        .draw()?;
    let at = |v: &[f64]| {
        v.iter()
            .enumerate()
            .map(|(i, &p)| (i as f64 * bucket, p))
            .collect::<Vec<_>>()
    };
    m.draw_series(AreaSeries::new(at(miss), 0.0, RED.mix(0.35)).border_style(RED))?
        .label("missed")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], RED.filled()));
    let orange = RGBColor(255, 127, 14);
    m.draw_series(LineSeries::new(at(safe), orange.stroke_width(2)))?
        .label("in the safe state")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 12, y)], orange.stroke_width(2)));
    m.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Colour of a target's bands.
fn band(t: Target) -> RGBColor {
    match t {
        Target::Controller => RGBColor(214, 39, 40),
        Target::Plant => RGBColor(31, 119, 180),
        Target::Logger => RGBColor(44, 160, 44),
        Target::Outside => RGBColor(148, 103, 189),
    }
}

/// The timeline: tracking error over the run with each fault as a band
/// (red controller, blue plant, green logger, purple load and rogues),
/// and below it the misses and the safe state as marks.
pub fn draw_timeline(
    path: &Path,
    doc: &Chaos,
    plants: &[PlantEpisode],
    scenario: &Config,
    done: &[Done],
) -> Result<(), String> {
    let t = |ns: u64| (ns as f64 - doc.start_ns as f64) * 1e-9;
    let bucket = (doc.duration_s / 1500.0).max(1e-3);
    let (err, miss, safe) = buckets(doc, plants, scenario, bucket);
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(path, (1600, 800)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(600);
        let y_max = err
            .iter()
            .copied()
            .filter(|e| e.is_finite())
            .fold(1e-6, f64::max)
            * 1.1;
        let mut c = ChartBuilder::on(&top)
            .caption(
                format!(
                    "bench chaos: seed {}, {} faults at {} Hz: |tracking error| (rad), faults as bands",
                    doc.seed,
                    done.iter().filter(|d| d.began_ns != 0).count(),
                    doc.rate_hz
                ),
                ("sans-serif", 18),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..doc.duration_s, 0.0..y_max)?;
        c.configure_mesh()
            .x_desc("t (s)")
            .y_desc("|y − r| (rad)")
            .draw()?;
        for d in done.iter().filter(|d| d.began_ns != 0) {
            let kind = doc.schedule.injections[d.id].kind;
            let (a, b) = (
                t(d.began_ns),
                t(d.ended_ns.max(d.began_ns)).max(t(d.began_ns) + bucket),
            );
            c.draw_series(std::iter::once(Rectangle::new(
                [(a, 0.0), (b, y_max)],
                band(kind.target()).mix(0.25).filled(),
            )))?;
        }
        let pts = err
            .iter()
            .enumerate()
            .filter(|(_, e)| e.is_finite())
            .map(|(i, e)| (i as f64 * bucket, *e));
        c.draw_series(LineSeries::new(pts, BLACK.stroke_width(1)))?;
        marks_strip(&bottom, doc.duration_s, bucket, &miss, &safe)?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| format!("cannot draw {}: {e}", path.display()))
}
