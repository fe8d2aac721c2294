//! `bench robust`: where the loop holds when the true plant drifts from the
//! model. Monte Carlo (`--samples`, `--seed`, `--vary`, `--dist`) or a grid
//! of one or two axes (`--grid`), every point one offline run of the very
//! loop `bench sim` runs ([`common::robust::evaluate`]), in parallel on
//! every core; results are collected in index order and reduced serially,
//! so a seed gives the same files whatever the thread count.
//!
//! Writes into `--out`: `robust.json` (counts by verdict, quantiles, the
//! worst cases), `runs.csv` (every run), `worst-<k>.toml` (each worst case
//! as a configuration `bench sim --config` re-runs) and `robust.png` (a
//! heat map for a 2-D grid, a curve for 1-D, histograms for Monte Carlo).

pub mod plot;
pub mod report;

use std::time::Instant;

use common::cli::ParamArgs;
use common::config::Config;
use common::robust::{evaluate, Axis, Outcome, Point, Thresholds};
use rayon::prelude::*;

use crate::render::progress;
use crate::space::{self, Dist, GridAxis, Spread};
use crate::workers::Workers;
use crate::Failure;

/// [`Axis::VARIED_BY_DEFAULT`], as the flag's default.
const DEFAULT_VARY: &str = "mass,com-length,stiffness,link-inertia,motor-inertia,motor-friction";

#[derive(clap::Args)]
pub struct RobustArgs {
    /// The base scenario: the nominal plant and the controller's model and gains.
    #[command(flatten)]
    pub params: ParamArgs,
    /// Monte Carlo axes, comma-separated: AXIS (±--spread) or AXIS=SPREAD;
    /// physical constants (and rate) as factors of the base's.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_VARY)]
    pub vary: Vec<String>,
    /// The spread of a bare --vary axis (0.2: factors in [0.8, 1.2]).
    #[arg(long, default_value_t = 0.2)]
    pub spread: f64,
    #[arg(long, value_enum, default_value_t = Dist::Uniform)]
    pub dist: Dist,
    /// Monte Carlo runs.
    #[arg(long, default_value_t = 1000)]
    pub samples: u64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A grid axis AXIS=LO..HI:N instead of Monte Carlo; once or twice.
    #[arg(long, value_parser = space::parse_grid)]
    pub grid: Vec<GridAxis>,
    /// Every run with a one-period torque delay.
    #[arg(long)]
    pub delay: bool,
    /// Every run drops each period's torque with this probability (hold-last).
    #[arg(long, value_name = "P")]
    pub miss_rate: Option<f64>,
    /// Every run reads the motor angle from an encoder of this many counts per revolution.
    #[arg(long, value_name = "COUNTS")]
    pub encoder: Option<f64>,
    /// Every run adds Gaussian noise of this σ (rad) to the motor angle.
    #[arg(long, value_name = "RAD")]
    pub noise: Option<f64>,
    /// Tracked: RMS of y − yr after settle at most this (rad).
    #[arg(long, default_value_t = Thresholds::default().track_rms)]
    pub track_rms: f64,
    /// Diverged: not finite, or |y − yr| after settle above this (rad).
    #[arg(long, default_value_t = Thresholds::default().diverged_max)]
    pub diverged_max: f64,
    /// Saturated-bound: the torque limit active in more than this share of the steady periods.
    #[arg(long, default_value_t = Thresholds::default().saturated)]
    pub saturated: f64,
    /// How many worst cases to list (and write as TOML).
    #[arg(long, default_value_t = 5)]
    pub worst: usize,
    #[command(flatten)]
    pub workers: Workers,
    /// Print robust.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// What the points are made of.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Space {
    MonteCarlo {
        axes: Vec<Spread>,
        dist: Dist,
        samples: u64,
        seed: u64,
    },
    Grid {
        axes: Vec<GridAxis>,
    },
}

impl Space {
    /// Points in the space.
    pub fn len(&self) -> u64 {
        match self {
            Space::MonteCarlo { samples, .. } => *samples,
            Space::Grid { axes } => axes.iter().map(|g| g.n as u64).product(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axes a run's point sets, in column order.
    pub fn axes(&self) -> Vec<Axis> {
        match self {
            Space::MonteCarlo { axes, .. } => axes.iter().map(|s| s.axis).collect(),
            Space::Grid { axes } => axes.iter().map(|g| g.axis).collect(),
        }
    }
}

/// The loop settings every point gets.
pub fn fixed_settings(a: &RobustArgs) -> Vec<(Axis, f64)> {
    let mut v = Vec::new();
    if a.delay {
        v.push((Axis::Delay, 1.0));
    }
    for (axis, value) in [
        (Axis::MissRate, a.miss_rate),
        (Axis::Encoder, a.encoder),
        (Axis::Noise, a.noise),
    ] {
        if let Some(x) = value {
            v.push((axis, x));
        }
    }
    v
}

fn space_of(a: &RobustArgs) -> Result<Space, Failure> {
    if a.grid.len() > 2 {
        return Err(Failure::input(
            "--grid",
            format!("{} axes given; a grid has one or two", a.grid.len()),
        ));
    }
    if let [g1, g2] = a.grid.as_slice() {
        if g1.axis == g2.axis {
            return Err(Failure::input(
                "--grid",
                format!("{} given twice", g1.axis.name()),
            ));
        }
    }
    if !a.grid.is_empty() {
        return Ok(Space::Grid {
            axes: a.grid.clone(),
        });
    }
    if !(1..=10_000_000).contains(&a.samples) {
        return Err(Failure::flag(
            "--samples",
            a.samples,
            "must be in [1, 10000000]",
        ));
    }
    let axes = a
        .vary
        .iter()
        .map(|s| space::parse_spread(s, a.spread))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Space::MonteCarlo {
        axes,
        dist: a.dist,
        samples: a.samples,
        seed: a.seed,
    })
}

/// Point `index` of `space`, with `fixed` appended.
pub fn point(space: &Space, fixed: &[(Axis, f64)], base: &Config, index: u64) -> Point {
    let mut p = match space {
        Space::MonteCarlo {
            axes, dist, seed, ..
        } => space::monte_carlo_point(axes, *dist, *seed, index, base.sim.rate),
        Space::Grid { axes } => {
            // Mixed radix, the first axis slowest (as space::grid_points).
            let mut rest = index;
            let mut values = vec![(Axis::Mass, 0.0); axes.len()];
            for (k, g) in axes.iter().enumerate().rev() {
                values[k] = (g.axis, g.value((rest % g.n as u64) as usize));
                rest /= g.n as u64;
            }
            Point::new(values)
        }
    };
    p.0.extend_from_slice(fixed);
    p
}

/// Runs every point of `space` on `pool`; the outcomes in index order
/// (None: not run, stopped by a signal).
pub fn run_all(
    base: &Config,
    space: &Space,
    fixed: &[(Axis, f64)],
    th: &Thresholds,
    pool: &rayon::ThreadPool,
) -> Result<Vec<Option<Outcome>>, Failure> {
    let n = space.len();
    // Every grid point checked before the first run: a bad value names its
    // axis. Monte Carlo factors are within (0, 2): valid if the first is.
    let checked = match space {
        Space::Grid { .. } => n,
        Space::MonteCarlo { .. } => n.min(1),
    };
    for i in 0..checked {
        point(space, fixed, base, i)
            .apply(base)
            .map_err(|e| Failure::input(format!("point {i}"), e.to_string()))?;
    }
    let bar = progress::bar(n, "bench robust");
    let outcomes = pool.install(|| {
        (0..n)
            .into_par_iter()
            .map(|i| {
                if common::rt::stop_requested() {
                    return None;
                }
                let cfg = point(space, fixed, base, i).apply(base).ok()?;
                let o = evaluate(&cfg, th);
                bar.inc(1);
                Some(o)
            })
            .collect()
    });
    bar.finish_and_clear();
    Ok(outcomes)
}

pub fn run(a: &RobustArgs) -> Result<(), Failure> {
    let base = a.params.resolve()?;
    let space = space_of(a)?;
    let fixed = fixed_settings(a);
    let th = Thresholds {
        track_rms: a.track_rms,
        diverged_max: a.diverged_max,
        saturated: a.saturated,
    };
    for (flag, v) in [
        ("--track-rms", th.track_rms),
        ("--diverged-max", th.diverged_max),
        ("--saturated", th.saturated),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Failure::flag(flag, v, "must be > 0"));
        }
    }
    // A loop setting that makes no loop (a miss rate of 2) is refused here.
    Point::new(fixed.clone())
        .apply(&base)
        .map_err(|e| Failure::input("the loop settings", e.to_string()))?;
    let pool = a.workers.pool()?;
    let out = a.workers.out_dir("robust")?;
    common::rt::install_stop_handler();
    let started = Instant::now();
    let outcomes = run_all(&base, &space, &fixed, &th, &pool)?;
    let wall = started.elapsed();
    let threads = pool.current_num_threads();
    let doc = report::Robust::new(
        &base,
        &space,
        &fixed,
        &th,
        &outcomes,
        a.worst,
        (wall, threads, &out),
    );
    report::write(&out, &base, &space, &fixed, &outcomes, &doc)?;
    let runs = plot::Runs {
        space: &space,
        fixed: &fixed,
        base: &base,
        outcomes: &outcomes,
        th: &th,
    };
    plot::draw(&out.join("robust.png"), &runs)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).expect("the report serialises")
        );
    } else {
        report::print(&doc, &out);
    }
    if doc.stopped {
        return Err(Failure::Stopped {
            then: Some(format!(
                " after {} of {} runs; {} holds them",
                doc.runs,
                space.len(),
                out.display()
            )),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grid_has_every_pair_first_axis_slowest_with_the_fixed_settings_after() {
        let space = Space::Grid {
            axes: vec![
                space::parse_grid("stiffness=0.5..1.5:3").unwrap(),
                space::parse_grid("miss-rate=0..0.1:2").unwrap(),
            ],
        };
        assert_eq!(space.len(), 6);
        let base = Config::default();
        let fixed = [(Axis::Delay, 1.0)];
        let p = |i| point(&space, &fixed, &base, i).0;
        assert_eq!(
            p(1),
            [
                (Axis::Stiffness, 0.5),
                (Axis::MissRate, 0.1),
                (Axis::Delay, 1.0)
            ]
        );
        assert_eq!(p(2)[..2], [(Axis::Stiffness, 1.0), (Axis::MissRate, 0.0)]);
        assert_eq!(p(5)[..2], [(Axis::Stiffness, 1.5), (Axis::MissRate, 0.1)]);
    }

    #[test]
    fn the_flag_default_is_the_default_axes() {
        let axes: Vec<Axis> = DEFAULT_VARY
            .split(',')
            .map(|a| a.parse().unwrap())
            .collect();
        assert_eq!(axes, Axis::VARIED_BY_DEFAULT);
    }
}
