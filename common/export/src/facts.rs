//! What an export knows of the run beyond the rows: the reference the
//! controller tracked (for `yr`), the period and the budget, and where
//! CLOCK_MONOTONIC was on the wall clock. All from the recording's header.

use common::config::{Config, ModelConfig};
use common::reference::Reference;
use common::spec::LoopSpec;
use flexjoint_recording::Meta;

/// The run around the rows.
#[derive(Clone, Debug)]
pub struct Facts {
    /// The scenario's reference, if the recording names its scenario.
    pub reference: Option<Reference>,
    /// The controller's model (its hatted coefficients), from the same scenario.
    pub model: Option<ModelConfig>,
    /// The schedule's period (ns).
    pub period_ns: u64,
    /// The plant's budget (ns), if the recording holds the loop's spec.
    pub budget_ns: Option<u64>,
    /// Unix ns = monotonic ns + this.
    pub wall: WallClock,
    /// What the header lacked, said once to whoever exports.
    pub notes: Vec<String>,
}

/// CLOCK_MONOTONIC on the wall clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WallClock {
    unix_at: u64,
    monotonic_at: u64,
}

impl WallClock {
    /// `monotonic_at` on CLOCK_MONOTONIC was `unix_at` in Unix ns.
    pub fn new(unix_at: u64, monotonic_at: u64) -> Self {
        Self {
            unix_at,
            monotonic_at,
        }
    }

    /// Unix ns of a CLOCK_MONOTONIC stamp.
    pub fn unix_ns(&self, monotonic_ns: u64) -> u64 {
        (self.unix_at as i128 + monotonic_ns as i128 - self.monotonic_at as i128).max(0) as u64
    }
}

impl Facts {
    /// From a recording's header; `first_stamp` is its first row's
    /// `t_sample_ns`, the fallback anchor of the wall clock.
    pub fn of(meta: &Meta, first_stamp: Option<u64>) -> Self {
        let mut notes = Vec::new();
        let scenario = meta
            .scenario_toml
            .as_deref()
            .map(Config::from_toml_str)
            .transpose();
        let (reference, model) = match scenario {
            Ok(Some(cfg)) => (Some(cfg.reference), Some(cfg.model)),
            Ok(None) => {
                notes.push("the recording names no scenario: no yr".to_string());
                (None, None)
            }
            Err(e) => {
                notes.push(format!("its scenario does not parse ({e}): no yr"));
                (None, None)
            }
        };
        let budget_ns = meta
            .spec_toml
            .as_deref()
            .and_then(|t| LoopSpec::from_toml_str(t, "the recording's spec").ok())
            .and_then(|s| s.check().ok())
            .map(|t| t.budget_ns);
        if budget_ns.is_none() {
            notes.push(
                "the recording holds no loop spec: a miss is marked when the plant saw it, not at its deadline"
                    .to_string(),
            );
        }
        let wall = match (meta.started_monotonic_ns, first_stamp) {
            (Some(mono), _) => WallClock::new(meta.started_unix_ns, mono),
            (None, Some(first)) => {
                notes.push(
                    "the recording predates its monotonic start stamp: its first sample is put at its start time"
                        .to_string(),
                );
                WallClock::new(meta.started_unix_ns, first)
            }
            (None, None) => WallClock::new(meta.started_unix_ns, 0),
        };
        Self {
            reference,
            model,
            // 0 when the rate is unknown: a lost sample is then put at the last one.
            period_ns: if meta.rate_hz > 0.0 {
                (1e9 / meta.rate_hz).round() as u64
            } else {
                0
            },
            budget_ns,
            wall,
            notes,
        }
    }

    /// The reference at `sim_time`.
    pub fn yr(&self, sim_time: f64) -> Option<f64> {
        self.reference.as_ref().map(|r| r.sample(sim_time).r)
    }
}
