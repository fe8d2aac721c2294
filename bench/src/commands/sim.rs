//! `bench sim`: the offline closed loop.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use common::cli::ParamArgs;
use common::config::Config;
use common::report::Document;
use common::sim::{Chattering, FaultResponse, ObserverError, SimRun, Simulation, Tracking};
use serde::{Deserialize, Serialize};

use crate::render::{output, plot, table};
use crate::Failure;

/// `bench sim --json FILE`: the run's figures and the scenario it ran.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimSummary {
    pub schema_version: u32,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub periods: usize,
    pub wall_time_s: f64,
    pub plant_km: f64,
    pub tracking: Tracking,
    pub observer_error: ObserverError,
    pub chattering: Chattering,
    pub saturated_fraction: f64,
    pub finite: bool,
    pub faults: Vec<FaultResponse>,
    pub config: Config,
}

common::report::document!(SimSummary, "bench sim's --json file", 1);

impl SimSummary {
    fn new(cfg: &Config, run: &SimRun, faults: Vec<FaultResponse>, elapsed: Duration) -> Self {
        let m = &run.metrics;
        Self {
            schema_version: Self::SCHEMA_VERSION,
            rate_hz: cfg.sim.rate,
            duration_s: cfg.sim.duration,
            periods: run.rows.len(),
            wall_time_s: elapsed.as_secs_f64(),
            plant_km: cfg.plant.coeffs().km,
            tracking: m.tracking.clone(),
            observer_error: m.observer_error.clone(),
            chattering: m.chattering.clone(),
            saturated_fraction: m.saturated_fraction,
            finite: m.finite,
            faults,
            config: cfg.clone(),
        }
    }
}

#[derive(clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Trajectory, one row per control period.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Summary figures (tracking, observer error, chattering) as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Figure in the style of the paper's: y and yr, u, observer errors, gains.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(clap::Args)]
pub struct ConfigArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    /// Print the true plant as a MuJoCo model (MJCF) instead, for
    /// examples/mujoco/plant.py (docs/mujoco.md); what MJCF cannot say
    /// (the printed Km, π, faults) is refused by name.
    #[arg(long)]
    pub mjcf: bool,
}

pub fn print_config(args: &ConfigArgs) -> Result<(), Failure> {
    let cfg = args.params.resolve()?;
    if args.mjcf {
        let xml = common::mjcf::arm(&cfg).map_err(|e| Failure::Input {
            what: "bench config --mjcf".into(),
            why: e.to_string(),
        })?;
        print!("{xml}");
    } else {
        print!("{}", cfg.to_toml());
        let gains = cfg.baseline_gains();
        if !gains.is_empty() {
            println!(
                "\n# controller.law = {} runs with these gains (a key its table leaves unset takes its design on [model]):",
                cfg.controller.law.name()
            );
            for (key, v) in gains {
                println!("#   {key} = {v}");
            }
        }
    }
    Ok(())
}

pub fn run(args: &SimArgs) -> Result<(), Failure> {
    let cfg = args.params.resolve()?;
    // Check every output path before the run, so a typo costs no time.
    for path in [&args.csv, &args.json, &args.plot].into_iter().flatten() {
        output::check_writable(path)?;
    }
    let started = Instant::now();
    let run = Simulation::new(&cfg)?.run();
    let elapsed = started.elapsed();
    let faults = common::sim::fault_responses(&cfg, &run.rows)?;
    let m = &run.metrics;
    if !args.quiet {
        println!(
            "bench sim: {} periods at {} Hz ({} s simulated) in {:.1} ms ({:.0} ns/period)",
            run.rows.len(),
            cfg.sim.rate,
            cfg.sim.duration,
            elapsed.as_secs_f64() * 1e3,
            elapsed.as_secs_f64() * 1e9 / run.rows.len() as f64
        );
        println!(
            "  plant Km = {}  k_o = {}  k_c = {}  φ = {}  u_max = {}  π = {:?}",
            cfg.plant.coeffs().km,
            cfg.observer.k,
            cfg.controller.k,
            cfg.controller.phi,
            cfg.controller.u_max,
            cfg.plant.pi
        );
        println!(
            "  tracking |y - yr| on [{} s, end]: rms {:.3e} rad, max {:.3e} rad",
            m.tracking.settle, m.tracking.rms, m.tracking.max
        );
        println!(
            "  observer |z - ẑ| max on [settle, end]: [{:.2e}, {:.2e}, {:.2e}, {:.2e}]; link angle {:.2e} rad",
            m.observer_error.max[0],
            m.observer_error.max[1],
            m.observer_error.max[2],
            m.observer_error.max[3],
            m.observer_error.link_angle_max
        );
        println!(
            "  chattering (TV of u per second): transient [0, 2) s {:.1} N·m/s, steady {:.1} N·m/s; saturated {:.1} % of periods",
            m.chattering.transient,
            m.chattering.steady,
            100.0 * m.saturated_fraction
        );
        if !m.finite {
            println!("  the run diverged: some values are not finite");
        }
        table::print_fault_responses(&faults);
    }
    if let Some(path) = &args.csv {
        output::write_csv(path, &run.rows)?;
    }
    if let Some(path) = &args.json {
        output::write_json(path, &SimSummary::new(&cfg, &run, faults.clone(), elapsed))?;
    }
    if let Some(path) = &args.plot {
        plot::response(path, &run.rows, &plot_title(&cfg))?;
    }
    Ok(())
}

fn plot_title(cfg: &common::config::Config) -> String {
    format!(
        "Km = {}, k_o = {}, k_c = {}, φ = {}, u_max = {}, {} Hz",
        cfg.plant.coeffs().km,
        cfg.observer.k,
        cfg.controller.k,
        cfg.controller.phi,
        cfg.controller.u_max,
        cfg.sim.rate
    )
}
