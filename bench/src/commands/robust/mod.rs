//! `bench robust`: where the loop holds when the true plant drifts from the
//! model. Monte Carlo (`--samples`, `--seed`, `--vary`, `--dist`) or a grid
//! of one or two axes (`--grid`), every point one offline run of the very
//! loop `bench sim` runs: [`flexjoint_study::robust::run`], in parallel on
//! every core, the same files for a seed whatever the thread count.
//!
//! Writes into `--out`: `robust.json` (counts by class, quantiles, the
//! worst cases), `runs.csv` (every run), `worst-<k>.toml` (each worst case
//! as a configuration `bench sim --config` re-runs) and `robust.png` (a
//! heat map for a 2-D grid, a curve for 1-D, histograms for Monte Carlo).

mod table;

use common::cli::ParamArgs;
use common::robust::Thresholds;
use flexjoint_study::robust::{self as study, RobustOptions};
use flexjoint_study::{Dist, GridAxis, Space, Spread};

use crate::render::progress::StudyBars;
use crate::render::robustness;
use crate::workers::Workers;
use crate::Failure;

/// [`common::robust::Axis::VARIED_BY_DEFAULT`], as the flag's default.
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
    #[arg(long, value_parser = str::parse::<GridAxis>)]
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

impl RobustArgs {
    fn options(&self) -> Result<RobustOptions, Failure> {
        let base = self.params.resolve()?;
        let space = if self.grid.is_empty() {
            let axes = self
                .vary
                .iter()
                .map(|s| Spread::parse(s, self.spread))
                .collect::<Result<Vec<_>, _>>()?;
            Space::monte_carlo(axes, self.dist, self.samples, self.seed)?
        } else {
            Space::grid(self.grid.clone())?
        };
        Ok(RobustOptions {
            base,
            space,
            fixed: RobustOptions::loop_settings(
                self.delay,
                self.miss_rate,
                self.encoder,
                self.noise,
            ),
            thresholds: Thresholds {
                track_rms: self.track_rms,
                diverged_max: self.diverged_max,
                saturated: self.saturated,
            },
            worst: self.worst,
            threads: self.workers.threads,
        })
    }
}

pub fn run(a: &RobustArgs) -> Result<(), Failure> {
    let opts = a.options()?;
    opts.check()?;
    let out = a.workers.out_dir("robust")?;
    common::rt::install_stop_handler();
    let bars = StudyBars::new("bench robust");
    let swept = study::run(&opts, &out, &bars);
    bars.finish();
    let swept = swept?;
    let runs = robustness::Runs {
        opts: &opts,
        outcomes: &swept.outcomes,
    };
    robustness::draw(&out.join("robust.png"), &runs)?;
    let doc = &swept.report;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(doc).expect("the report serialises")
        );
    } else {
        table::print(doc, &out);
    }
    if doc.stopped {
        return Err(Failure::Stopped {
            then: Some(format!(
                " after {} of {} runs; {} holds them",
                doc.runs,
                opts.space.len(),
                out.display()
            )),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::robust::Axis;

    #[test]
    fn the_flag_default_is_the_default_axes() {
        let axes: Vec<Axis> = DEFAULT_VARY
            .split(',')
            .map(|a| a.parse().unwrap())
            .collect();
        assert_eq!(axes, Axis::VARIED_BY_DEFAULT);
    }
}
