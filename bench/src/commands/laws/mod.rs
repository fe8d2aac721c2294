//! `bench laws`: is the paper's controller worth it? Every law (the
//! paper's, its ablations and the baselines of the field), each with its
//! literature gains and with its tuned gains (`docs/tuned-<law>.toml`, all
//! tuned by `bench tune` with the same budget), on the same held-out Monte
//! Carlo plants, fault-free and under each fault of `--fault-rows`, side
//! by side ([`flexjoint_study::laws::run`]), with what a step costs: ns
//! on this machine and, with `--instructions`, callgrind's count.
//!
//! Writes into `--out`: `laws.json`, `runs.csv` (every run), `laws.png`
//! (the quantiles of each figure over the fault-free plants, so that no
//! threshold need be trusted).

mod table;

use std::path::PathBuf;

use common::cli::ParamArgs;
use common::config::{Config, Scenario};
use common::fault::FaultSpec;
use common::law::{LawKind, LAWS};
use common::robust::Thresholds;
use common::sim::Simulation;
use flexjoint_study::laws::{self as study, Condition, Contender, GainsFrom, LawsOptions};
use flexjoint_study::{Dist, Spread};

use crate::render::progress::StudyBars;
use crate::workers::Workers;
use crate::Failure;

/// [`common::robust::Axis::VARIED_BY_DEFAULT`], as the flag's default.
const DEFAULT_VARY: &str = "mass,com-length,stiffness,link-inertia,motor-inertia,motor-friction";

/// The faults of the table's further rows: the sensor (noise of about a
/// 16 384-count encoder's quantisation; a 4 096-count encoder), the joint
/// going soft and the motor losing half its torque half-way, and the loop
/// answering a period late or dropping a tenth of its torques.
const DEFAULT_FAULT_ROWS: &str = "sensor-noise=1e-4@0,encoder=4096@0,stiffness=0.5@5,actuator-gain=0.5@5,torque-delay@0,torque-drop=0.1@0";

#[derive(clap::Args)]
pub struct LawsArgs {
    /// The base scenario of the literature gains (default --scenario fig1)
    /// and the run every contender gets (--rate, --duration, ...).
    #[command(flatten)]
    pub params: ParamArgs,
    /// The laws, comma-separated (default: all).
    #[arg(long, value_delimiter = ',', value_parser = |s: &str| s.parse::<LawKind>())]
    pub laws: Vec<LawKind>,
    /// Which gains of each law: literature, tuned, or both (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "literature,tuned", value_parser = parse_gains)]
    pub gains: Vec<GainsFrom>,
    /// Where the tuned gains are: DIR/tuned-<law>.toml.
    #[arg(long, value_name = "DIR", default_value = "docs")]
    pub tuned_dir: PathBuf,
    /// The further rows, one fault each on every plant (KIND[=VALUE]@START[..END]),
    /// comma-separated; `none` for the fault-free row only.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_FAULT_ROWS)]
    pub fault_rows: Vec<String>,
    /// Monte Carlo axes, comma-separated: AXIS (±--spread) or AXIS=SPREAD.
    #[arg(long, value_delimiter = ',', default_value = DEFAULT_VARY)]
    pub vary: Vec<String>,
    #[arg(long, default_value_t = 0.5)]
    pub spread: f64,
    #[arg(long, value_enum, default_value_t = Dist::Uniform)]
    pub dist: Dist,
    /// Monte Carlo plants of every row.
    #[arg(long, default_value_t = 400)]
    pub samples: u64,
    /// Their seed: 5, which no tuning used (they train on 1, judge on 2).
    #[arg(long, default_value_t = 5)]
    pub seed: u64,
    /// Calls of each contender's step timed on the nominal plant (0: none).
    #[arg(long, default_value_t = 10_000)]
    pub timed_steps: u64,
    /// Count each step's instructions under callgrind (needs valgrind).
    #[arg(long)]
    pub instructions: bool,
    /// Runs FILE's closed loop with the law called through
    /// law::measured_step, and nothing else: what --instructions counts.
    #[arg(long, value_name = "FILE", hide = true)]
    pub count_steps: Option<PathBuf>,
    #[command(flatten)]
    pub workers: Workers,
    /// Print laws.json instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn parse_gains(s: &str) -> Result<GainsFrom, String> {
    match s {
        "literature" => Ok(GainsFrom::Literature),
        "tuned" => Ok(GainsFrom::Tuned),
        o => Err(format!("unknown gains '{o}' (literature or tuned)")),
    }
}

impl LawsArgs {
    fn laws(&self) -> Vec<LawKind> {
        if self.laws.is_empty() {
            LAWS.iter().map(|(_, l)| *l).collect()
        } else {
            self.laws.clone()
        }
    }

    /// The law with the gains asked for, the run's flags on top.
    fn contender(&self, law: LawKind, gains: GainsFrom) -> Result<Contender, Failure> {
        let config = match gains {
            GainsFrom::Literature => ParamArgs {
                scenario: self.params.scenario.or(Some(Scenario::Fig1)),
                law: Some(law),
                ..self.params.clone()
            }
            .resolve()?,
            GainsFrom::Tuned => {
                let path = self.tuned_dir.join(format!("tuned-{}.toml", law.name()));
                if !path.is_file() {
                    return Err(Failure::Input {
                        what: format!("--gains tuned of {}", law.name()),
                        why: format!(
                            "{} does not exist: tune it (bench tune --scenario fig1 --law {} --out DIR, then copy DIR/tuned.toml there), or give --gains literature",
                            path.display(),
                            law.name()
                        ),
                    });
                }
                // The tuned file's own gains: no scenario over them.
                let cfg = ParamArgs {
                    config: Some(path.clone()),
                    scenario: None,
                    law: None,
                    ..self.params.clone()
                }
                .resolve()?;
                if cfg.controller.law != law {
                    return Err(Failure::Input {
                        what: path.display().to_string(),
                        why: format!(
                            "is a configuration of law {}, not {}",
                            cfg.controller.law.name(),
                            law.name()
                        ),
                    });
                }
                cfg
            }
        };
        Ok(Contender { gains, config })
    }

    fn conditions(&self) -> Result<Vec<Condition>, Failure> {
        let mut rows = vec![Condition {
            name: "fault-free".into(),
            faults: Vec::new(),
        }];
        if self.fault_rows.iter().any(|s| s == "none") {
            return Ok(rows);
        }
        for s in &self.fault_rows {
            let fault: FaultSpec = s.parse().map_err(|why: String| Failure::Input {
                what: format!("--fault-rows '{s}'"),
                why,
            })?;
            rows.push(Condition {
                name: s.clone(),
                faults: vec![fault],
            });
        }
        Ok(rows)
    }

    fn options(&self) -> Result<LawsOptions, Failure> {
        if let Some(law) = self.params.law {
            return Err(Failure::flag(
                "--law",
                law.name(),
                "bench laws runs every law: name them with --laws",
            ));
        }
        if !(self.spread.is_finite() && (0.0..1.0).contains(&self.spread)) {
            return Err(Failure::flag("--spread", self.spread, "must be in [0, 1)"));
        }
        let conditions = self.conditions()?;
        let axes = self
            .vary
            .iter()
            .map(|s| Spread::parse(s, self.spread))
            .collect::<Result<Vec<_>, _>>()?;
        let mut contenders = Vec::new();
        for law in self.laws() {
            for &gains in &self.gains {
                contenders.push(self.contender(law, gains)?);
            }
        }
        let counter = if self.instructions {
            Some(
                std::env::current_exe()
                    .map_err(|e| Failure::io("find", std::path::Path::new("bench"), e))?,
            )
        } else {
            None
        };
        Ok(LawsOptions {
            contenders,
            conditions,
            axes,
            plants: self.samples,
            dist: self.dist,
            seed: self.seed,
            thresholds: Thresholds::default(),
            timed_steps: self.timed_steps,
            counter,
            threads: self.workers.threads,
        })
    }
}

pub fn run(a: &LawsArgs) -> Result<(), Failure> {
    if let Some(file) = &a.count_steps {
        let cfg = Config::from_file(file)?;
        Simulation::new(&cfg)?.run_with(common::law::measured_step);
        return Ok(());
    }
    let opts = a.options()?;
    opts.check()?;
    let out = a.workers.out_dir("laws")?;
    let bars = StudyBars::new("bench laws");
    let doc = study::run(&opts, &out, &bars);
    bars.finish();
    let compared = doc?;
    crate::render::laws::quantiles(&out.join("laws.png"), &opts, &compared)?;
    let doc = &compared.report;
    if a.json {
        println!("{}", serde_json::to_string_pretty(doc).expect("serialises"));
    } else {
        table::print(doc, &out);
    }
    Ok(())
}
