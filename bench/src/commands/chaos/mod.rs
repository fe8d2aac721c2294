//! `bench chaos`: a loop (plant, controller, logger) under a seeded storm
//! of overlapping faults and load for as long as asked, then its books
//! ([`flexjoint_chaos`]: the schedule, the storm, the audit). This is the
//! command line: the flags made options, one run, its table and its
//! timeline.

mod render;

use std::path::{Path, PathBuf};

use flexjoint_chaos::{ChaosError, ChaosOptions, ChaosRun, Disruption, OptionsError, Progress};

use crate::Failure;

#[derive(clap::Args)]
pub struct ChaosArgs {
    /// How long the storm blows (s), quiet lead-in and tail included.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub duration: f64,
    /// The schedule's seed: the same seed and flags give the same schedule.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The faults to draw from, comma-separated (default: all but stress).
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub faults: Vec<String>,
    /// Faults a minute (at least one of each kind asked for).
    #[arg(long, default_value_t = 8.0, value_name = "N")]
    pub faults_per_minute: f64,
    /// The loop's rate (Hz).
    #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
    pub rate: f64,
    /// The controller gives a silent plant up after this long (s); a plant
    /// is restarted well within it.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub plant_timeout: f64,
    /// The plant goes safe after this many misses in a row.
    #[arg(long, default_value_t = 20, value_name = "N")]
    pub safe_after: u32,
    /// And leaves it after this many valid answers in a row.
    #[arg(long, default_value_t = 10, value_name = "M")]
    pub resume_after: u32,
    /// A process's resident memory may grow by this much over its life (kB).
    #[arg(long, default_value_t = 64, value_name = "KB")]
    pub rss_slack_kb: u64,
    /// Results folder (chaos.json, timeline.png, a folder per process
    /// life), created if missing; default under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the schedule and stop.
    #[arg(long)]
    pub dry_run: bool,
    /// Print chaos.json instead of the tables.
    #[arg(long)]
    pub json: bool,
}

/// The flags as options; each fault named or refused.
fn options(args: &ChaosArgs) -> Result<ChaosOptions, Failure> {
    let kinds = args
        .faults
        .iter()
        .map(|name| {
            name.trim()
                .parse::<Disruption>()
                .map_err(|why| Failure::flag("--faults", name, why.to_string()))
        })
        .collect::<Result<_, _>>()?;
    let bench = std::env::current_exe().map_err(|e| Failure::io("find", Path::new("bench"), e))?;
    Ok(ChaosOptions {
        duration_s: args.duration,
        seed: args.seed,
        kinds,
        faults_per_minute: args.faults_per_minute,
        rate_hz: args.rate,
        plant_timeout_s: args.plant_timeout,
        safe_after: args.safe_after,
        resume_after: args.resume_after,
        rss_slack_kb: args.rss_slack_kb,
        quiet: false,
        out: args.out.clone(),
        prefix: None,
        load_program: Some(bench),
    })
}

/// An option refused, as the flag that set it.
fn refused(e: OptionsError, args: &ChaosArgs) -> Failure {
    let must = e.to_string();
    match e {
        OptionsError::Rate { rate_hz } => Failure::flag("--rate", rate_hz, must),
        OptionsError::FaultsPerMinute { per_minute } => {
            Failure::flag("--faults-per-minute", per_minute, must)
        }
        OptionsError::PlantTimeout { timeout_s } => {
            Failure::flag("--plant-timeout", timeout_s, must)
        }
        OptionsError::Watchdog => Failure::flag("--safe-after/--resume-after", 0, must),
        OptionsError::NoStressNg => Failure::flag("--faults", "stress", must),
        OptionsError::Schedule(_) => Failure::flag("--duration", args.duration, must),
    }
}

fn failure(e: ChaosError, args: &ChaosArgs) -> Failure {
    match e {
        ChaosError::Options(e) => refused(e, args),
        e => Failure::from(e),
    }
}

pub fn run(args: &ChaosArgs) -> Result<(), Failure> {
    let options = options(args)?;
    let schedule = options.schedule().map_err(|e| refused(e, args))?;
    if args.dry_run {
        print!("{schedule}");
        return Ok(());
    }
    eprint!("{schedule}");
    let run = flexjoint_chaos::run(&options, &mut |p| {
        if let Progress::Note(line) = p {
            eprintln!("bench chaos: {line}");
        }
    })
    .map_err(|e| failure(e, args))?;
    let picture = run.out.join("timeline.png");
    if let Err(e) = render::draw_timeline(&picture, &run) {
        eprintln!("bench chaos: warning: {e}");
    }
    if args.json {
        let text = serde_json::to_string_pretty(&run.report).unwrap_or_default();
        println!("{text}");
    } else {
        render::print(&run.report, &run.out);
    }
    verdict(&run)
}

/// Stopped by a signal (exit 130), its books kept (0), or not (1).
fn verdict(run: &ChaosRun) -> Result<(), Failure> {
    let path = run.report_path();
    if run.report.stopped_early {
        return Err(Failure::Stopped {
            then: Some(format!(": the report is in {}", path.display())),
        });
    }
    if run.kept() {
        Ok(())
    } else {
        Err(Failure::Checks {
            failed: format!(
                "{} violations, {} unaccounted cycles",
                run.report.violations.len(),
                run.report.accounts.unaccounted
            ),
            report: path,
        })
    }
}
