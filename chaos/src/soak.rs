//! A soak: the loop left undisturbed for a long while, judged by the very
//! audit a storm's run gets (a quiet [`crate::Schedule`]), so "memory
//! flat", "every cycle recorded" and "every sample accounted" mean one
//! thing in `bench soak` and `bench chaos`. A quiet run promises a little
//! more than a stormy one, and [`SoakPoint::of`] checks that too: the
//! logger, never killed, misses no cycle while it runs.
//!
//! Pool blocks beyond iceoryx2's one per loan are a figure, not a check:
//! with no peer joining there were none on a quiet machine, and 38 in
//! 51 654 loans in the controller of a 30-second soak beside a build
//! (cause not traced; the blocks come from the pre-faulted pool, no
//! system allocation).

use common::report::summary::Allocations;
use serde::{Deserialize, Serialize};

use crate::audit::{Accounts, Violation};
use crate::lives::Life;
use crate::run::ChaosRun;
use crate::Invariant;

/// The audit's promises that an undisturbed run puts to the test: all
/// but the rogue's refusal (no rogue comes).
pub fn quiet_invariants(slack_kb: u64) -> impl Iterator<Item = Invariant> {
    Invariant::all(slack_kb).filter(|i| *i != Invariant::RogueRefused)
}

/// One point of a soak: its figures, the audit's books and findings, and
/// each check with its outcome. A figure a process did not report (it
/// crashed) is none, and the checks on it fail.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SoakPoint {
    pub rate_hz: f64,
    pub duration_s: f64,
    /// The plant's cycles, misses after warm-up and in it, its longest run
    /// of misses, safe-state entries and late answers (from its report).
    pub cycles: Option<u64>,
    pub deadline_misses: Option<u64>,
    pub warmup_misses: Option<u64>,
    pub longest_miss_run: Option<u64>,
    pub safe_entries: Option<u64>,
    pub late_answers: Option<u64>,
    /// System allocations and pool blocks in each cycle, and the loans.
    pub allocations: Option<Allocations>,
    /// Pool blocks beyond one per loan, plant's and controller's.
    pub pool_beyond_loans: Option<(i64, i64)>,
    /// Where every cycle went: the audit's sums.
    pub accounts: Accounts,
    /// Each process's resources over its life.
    pub lives: Vec<Life>,
    pub violations: Vec<Violation>,
    /// Each check's sentence and whether it held.
    pub checks: Vec<(String, bool)>,
}

impl SoakPoint {
    /// The point a quiet run (`options.quiet`) makes.
    pub fn of(run: &ChaosRun, slack_kb: u64) -> Self {
        let doc = &run.report;
        let plant = run.plants.first().and_then(|p| p.report.as_ref());
        let controller = run.controllers.first().and_then(|c| c.report.as_ref());
        let allocations = plant.map(|p| Allocations::of(p, controller));
        let a = &doc.accounts;
        let mut checks: Vec<(String, bool)> = quiet_invariants(slack_kb)
            .map(|i| {
                (
                    i.to_string(),
                    !doc.violations.iter().any(|v| v.invariant == i),
                )
            })
            .collect();
        checks.push((
            "every cycle accounted (the books' unaccounted = 0)".into(),
            a.unaccounted == 0,
        ));
        checks.push((
            "the logger missed no cycle while it ran".into(),
            a.logged > 0
                && a.logger_counted_missed + a.logger_not_written == 0
                && a.logger_lost_to_kill + a.logger_lost_across_restart == 0,
        ));
        Self {
            rate_hz: doc.rate_hz,
            duration_s: doc.duration_s,
            cycles: plant.map(|p| p.cycles),
            deadline_misses: plant.map(|p| p.deadline_misses),
            warmup_misses: plant.map(|p| p.warmup_misses),
            longest_miss_run: plant.map(|p| p.longest_miss_run),
            safe_entries: plant.map(|p| p.watchdog.safe_entries),
            late_answers: plant.map(|p| p.stale_torques),
            pool_beyond_loans: allocations.as_ref().and_then(|a| {
                let beyond = |pool: u64, loans: u64| pool as i64 - loans as i64;
                Some((
                    beyond(a.plant_pool, a.plant_transport_loans),
                    beyond(a.controller_pool?, a.controller_transport_loans?),
                ))
            }),
            allocations,
            accounts: a.clone(),
            lives: doc.lives.clone(),
            violations: doc.violations.clone(),
            checks,
        }
    }

    /// Every check held.
    pub fn kept(&self) -> bool {
        self.checks.iter().all(|(_, ok)| *ok)
    }
}

/// soak.json: schema 3 is the audit's (2 had its own books, and
/// `rss_every_s`: the audit samples each process once a second).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Soak {
    pub schema_version: u32,
    pub points: Vec<SoakPoint>,
    pub rss_slack_kb: u64,
}

common::report::document!(Soak, "bench soak's soak.json", 3);
