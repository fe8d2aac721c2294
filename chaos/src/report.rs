//! What a chaos run reports: chaos.json (schema 2), a line per
//! disruption with its recovery times, the books' sums and every
//! violation.

use std::collections::BTreeMap;

use common::report::Document;
use flexjoint_launch::Finished;
use serde::{Deserialize, Serialize};

use crate::audit::{self, Accounts, Books, Findings, PhaseMisses, Violation};
use crate::lives::Life;
use crate::schedule::{Disruption, Schedule};
use crate::storm::Done;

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
    pub kind: Disruption,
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
pub struct ChaosReport {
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

// 2: a violation's fault is the injection's id, kind and restart's life,
// not its id alone.
common::report::document!(ChaosReport, "bench chaos's chaos.json", 2);

impl ChaosReport {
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
        let spans = |kind: Disruption| -> Vec<(u64, u64)> {
            done.iter()
                .filter(|d| d.kind == kind && d.began())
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
        let misses_by_phase = audit::misses_by_phase(
            books.plants,
            &spans(Disruption::Load),
            &spans(Disruption::Stress),
        );
        let kinds = schedule
            .kinds
            .iter()
            .map(|&k| kind_row(k, done, books, &findings.violations))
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

fn kind_row(kind: Disruption, done: &[Done], books: &Books, violations: &[Violation]) -> KindRow {
    let mine: Vec<&Done> = done
        .iter()
        .filter(|d| d.kind == kind && d.began())
        .collect();
    let blamed = |d: &Done| {
        violations
            .iter()
            .filter(|v| v.fault.is_some_and(|b| b.id == d.id))
            .count()
    };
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
fn recovered(kind: Disruption, d: &Done, books: &Books) -> Vec<(&'static str, f64)> {
    use Disruption::*;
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
            let next = d.restarted_in.map(|e| e.dir_name());
            let logger = books
                .loggers
                .iter()
                .find(|l| Some(&l.name) == next.as_ref());
            if let Some(r) = logger.and_then(|l| l.rows.first()) {
                out.push(("first_logged_row", s(d.ended_ns, r.t_sample_ns)));
            }
        }
        _ => {}
    }
    out
}
