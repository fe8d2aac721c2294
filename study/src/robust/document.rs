//! What a sweep found: counts by class, quantiles of each figure, the
//! worst cases with the command that re-runs each; `robust.json`,
//! `runs.csv` and `worst-<k>.toml`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use flexjoint_control::robust::{quantiles, Axis, Outcome, Quantiles, RunClass, Thresholds};
use flexjoint_report::Document;
use serde::{Deserialize, Serialize};

use super::RobustOptions;
use crate::{Space, StudyError};

/// `robust.json`.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Robust {
    pub schema_version: u32,
    pub space: Space,
    /// The loop settings every run had.
    pub fixed: BTreeMap<Name, f64>,
    pub thresholds: Thresholds,
    /// Runs done (all of them unless stopped).
    pub runs: u64,
    pub stopped: bool,
    /// Runs by class ([`RunClass::name`]).
    pub verdicts: BTreeMap<Name, u64>,
    /// p5, p50, p95 and max of each figure over the runs that did not diverge.
    pub quantiles: BTreeMap<Name, Quantiles>,
    pub worst: Vec<Worst>,
    pub wall_s: f64,
    pub threads: usize,
    pub runs_per_s: f64,
    /// Each run's simulated length and rate (none: a rate axis moves it).
    pub duration_s: f64,
    pub rate_hz: Option<f64>,
}

flexjoint_report::document!(Robust, "bench robust's robust.json", 1);

/// An axis', a class's or a figure's name: borrowed when written, owned
/// when read back.
pub type Name = Cow<'static, str>;

/// One of the worst runs, and how to see it again.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct Worst {
    pub index: u64,
    pub values: BTreeMap<Name, f64>,
    pub outcome: Outcome,
    pub config: String,
    pub command: String,
}

/// The figures of an outcome, in the CSV's order.
pub const FIGURES: [&str; 7] = [
    "track_rms",
    "track_max",
    "tv_transient",
    "tv_steady",
    "saturated",
    "saturated_steady",
    "observer_link_max",
];

pub fn figures(o: &Outcome) -> [f64; 7] {
    [
        o.track_rms,
        o.track_max,
        o.tv_transient,
        o.tv_steady,
        o.saturated,
        o.saturated_steady,
        o.observer_link_max,
    ]
}

/// Worst first: by class, then the larger tracking RMS.
fn worst_order(outcomes: &[Option<Outcome>]) -> Vec<u64> {
    let mut idx: Vec<u64> = (0..outcomes.len() as u64)
        .filter(|i| outcomes[*i as usize].is_some())
        .collect();
    // Stable: equal keys keep index order, so the list is deterministic.
    idx.sort_by(|a, b| {
        let (oa, ob) = (
            outcomes[*a as usize].as_ref().expect("filtered"),
            outcomes[*b as usize].as_ref().expect("filtered"),
        );
        oa.class
            .cmp(&ob.class)
            .then(ob.track_rms.total_cmp(&oa.track_rms))
    });
    idx
}

impl Robust {
    /// `run`: the wall time, the threads and the results folder.
    pub fn new(
        opts: &RobustOptions,
        outcomes: &[Option<Outcome>],
        run: (Duration, usize, &Path),
    ) -> Self {
        let (wall, threads, out) = run;
        let (base, space) = (&opts.base, &opts.space);
        let done: Vec<&Outcome> = outcomes.iter().flatten().collect();
        let mut verdicts: BTreeMap<Name, u64> =
            RunClass::ALL.iter().map(|v| (v.name().into(), 0)).collect();
        for o in &done {
            *verdicts.entry(o.class.name().into()).or_default() += 1;
        }
        let mut q = BTreeMap::new();
        for (k, name) in FIGURES.iter().enumerate() {
            let values = done
                .iter()
                .filter(|o| o.class != RunClass::Diverged)
                .map(|o| figures(o)[k])
                .collect();
            if let Some(qs) = quantiles(values) {
                q.insert(Cow::Borrowed(*name), qs);
            }
        }
        let worst = worst_order(outcomes)
            .into_iter()
            .take(opts.worst)
            .enumerate()
            .map(|(rank, i)| {
                let p = opts.point(i);
                let file = out.join(format!("worst-{}.toml", rank + 1));
                let png = out.join(format!("worst-{}.png", rank + 1));
                Worst {
                    index: i,
                    values: p.0.iter().map(|(a, v)| (a.name().into(), *v)).collect(),
                    outcome: outcomes[i as usize].clone().expect("a run that ran"),
                    command: format!(
                        "bench sim --config {} --plot {}",
                        file.display(),
                        png.display()
                    ),
                    config: file.display().to_string(),
                }
            })
            .collect();
        Self {
            schema_version: Self::SCHEMA_VERSION,
            space: space.clone(),
            fixed: opts
                .fixed
                .iter()
                .map(|(a, v)| (a.name().into(), *v))
                .collect(),
            thresholds: opts.thresholds,
            runs: done.len() as u64,
            stopped: done.len() < outcomes.len(),
            verdicts,
            quantiles: q,
            worst,
            wall_s: wall.as_secs_f64(),
            threads,
            runs_per_s: done.len() as f64 / wall.as_secs_f64().max(1e-9),
            duration_s: base.sim.duration,
            rate_hz: (!space.axes().contains(&Axis::Rate)).then_some(base.sim.rate),
        }
    }
}

/// `robust.json`, `runs.csv` and the worst cases' TOML into `out`.
pub(super) fn write(
    out: &Path,
    opts: &RobustOptions,
    outcomes: &[Option<Outcome>],
    doc: &Robust,
) -> Result<(), StudyError> {
    let json = out.join("robust.json");
    flexjoint_report::write_json(&json, doc).map_err(StudyError::io("write", &json))?;
    let path = out.join("runs.csv");
    let fail = |source: csv::Error| StudyError::Csv {
        path: path.clone(),
        source,
    };
    let mut w = csv::Writer::from_path(&path).map_err(fail)?;
    let axes = opts.space.axes();
    let mut header: Vec<&str> = vec!["index"];
    header.extend(axes.iter().map(|a| a.name()));
    header.push("verdict");
    header.extend(FIGURES);
    w.write_record(&header).map_err(fail)?;
    for (i, o) in outcomes.iter().enumerate() {
        let Some(o) = o else { continue };
        let p = opts.point(i as u64);
        let mut row = vec![i.to_string()];
        row.extend(p.0.iter().take(axes.len()).map(|(_, v)| v.to_string()));
        row.push(o.class.name().to_string());
        row.extend(figures(o).map(|v| v.to_string()));
        w.write_record(&row).map_err(fail)?;
    }
    w.flush().map_err(StudyError::io("write", &path))?;
    for wc in &doc.worst {
        let cfg =
            opts.point(wc.index)
                .apply(&opts.base)
                .map_err(|source| StudyError::WorstCase {
                    index: wc.index,
                    source,
                })?;
        let path = Path::new(&wc.config);
        std::fs::write(path, cfg.to_toml()).map_err(StudyError::io("write", path))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dummy() -> Outcome {
        Outcome {
            class: RunClass::Tracked,
            track_rms: 0.0,
            track_max: 0.0,
            tv_transient: 0.0,
            tv_steady: 0.0,
            saturated_steady: 0.0,
            saturated: 0.0,
            observer_link_max: 0.0,
        }
    }

    #[test]
    fn quantiles_are_nearest_rank_over_the_finite_values() {
        let v: Vec<f64> = (1..=100).map(f64::from).chain([f64::INFINITY]).collect();
        let q = quantiles(v).unwrap();
        assert_eq!((q.p5, q.p50, q.p95, q.max), (5.0, 50.0, 95.0, 100.0));
        assert!(quantiles(vec![f64::NAN]).is_none());
    }

    #[test]
    fn the_worst_come_first_by_class_then_rms() {
        let o = |class, track_rms| {
            Some(Outcome {
                class,
                track_rms,
                ..dummy()
            })
        };
        let outcomes = [
            o(RunClass::Tracked, 0.1),
            o(RunClass::Untracked, 0.3),
            None,
            o(RunClass::Diverged, f64::INFINITY),
            o(RunClass::Untracked, 0.5),
        ];
        assert_eq!(worst_order(&outcomes), [3, 4, 1, 0]);
    }
}
