//! `bench chaos`: a loop (plant, controller, logger) under a seeded storm
//! of overlapping faults and load for as long as asked, then its books:
//! every cycle of every life of every process accounted, the watchdog on
//! time, no foreign torque applied, resources flat, nothing of iceoryx2
//! left behind. Built on the launcher's handles ([`RunningLoop`]): the
//! storm kills, freezes, restarts and starves the processes a launch
//! started, as a supervisor or a bad day would.
//!
//! [`RunningLoop`]: flexjoint_launch::RunningLoop

mod books;
pub mod load;
mod procs;
mod report;
mod schedule;
mod storm;

use std::path::{Path, PathBuf};
use std::time::Instant;

use flexjoint_launch::{default_spec, fresh_run_dir, Launch, Role, Tether};

use crate::Failure;
use books::{Books, End, FaultSpan};
use report::Chaos;
use schedule::{FaultKind, Schedule, Timing};
use storm::{episode_dir, Storm};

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

/// The kinds asked for, each named or refused.
fn kinds(args: &ChaosArgs) -> Result<Vec<FaultKind>, Failure> {
    if args.faults.is_empty() {
        return Ok(FaultKind::defaults());
    }
    let mut kinds = Vec::new();
    for name in &args.faults {
        let k: FaultKind = name
            .trim()
            .parse()
            .map_err(|why| Failure::flag("--faults", name, why))?;
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    if kinds.contains(&FaultKind::Stress) && !on_path("stress-ng") {
        return Err(Failure::flag(
            "--faults",
            "stress",
            "needs stress-ng on PATH (Debian: apt-get install stress-ng)",
        ));
    }
    Ok(kinds)
}

fn on_path(program: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(program).is_file()))
}

fn schedule(args: &ChaosArgs) -> Result<Schedule, Failure> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        return Err(Failure::flag(
            "--rate",
            args.rate,
            "must be in (0, 100000] Hz",
        ));
    }
    if !(args.faults_per_minute.is_finite() && args.faults_per_minute > 0.0) {
        return Err(Failure::flag(
            "--faults-per-minute",
            args.faults_per_minute,
            "must be more than 0",
        ));
    }
    if !(args.plant_timeout.is_finite() && args.plant_timeout >= 1.0) {
        return Err(Failure::flag(
            "--plant-timeout",
            args.plant_timeout,
            "must be at least 1 s (a plant restarts within it)",
        ));
    }
    if args.safe_after == 0 || args.resume_after == 0 {
        return Err(Failure::flag(
            "--safe-after/--resume-after",
            0,
            "must be at least 1: the watchdog is what is checked",
        ));
    }
    let kinds = kinds(args)?;
    let timing = Timing {
        period_s: 1.0 / args.rate,
        safe_after: args.safe_after,
        plant_timeout_s: args.plant_timeout,
    };
    Schedule::draw(
        args.seed,
        args.duration,
        args.faults_per_minute,
        &kinds,
        timing,
    )
    .map_err(|e| Failure::flag("--duration", args.duration, e.to_string()))
}

pub fn run(args: &ChaosArgs) -> Result<(), Failure> {
    let schedule = schedule(args)?;
    if args.dry_run {
        report::print_schedule(&schedule, &mut std::io::stdout());
        return Ok(());
    }
    report::print_schedule(&schedule, &mut std::io::stderr());
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("chaos"));
    let out = std::path::absolute(&out).unwrap_or(out);
    std::fs::create_dir_all(&out).map_err(|e| Failure::io("create", &out, e))?;
    let prefix = format!("chaos-{}", std::process::id());
    let (launch, spec) = launch(args, &out, &prefix);
    let bench = std::env::current_exe().map_err(|e| Failure::io("find", Path::new("bench"), e))?;
    let running = launch.start()?;
    let start = Instant::now();
    let start_ns = common::rt::now_ns();
    let mut storm = Storm::new(running, &schedule, bench, args.rss_slack_kb);
    let stopped = storm.blow(start, &mut |line| eprintln!("bench chaos: {line}"));
    storm.calm();
    let (mut running, done, census) = storm.finish();
    running.stop();
    let finished = running.wait(&mut |_| {});
    let lives = census.lives;
    let spans: Vec<FaultSpan> = done
        .iter()
        .map(|d| FaultSpan {
            id: d.id,
            began_ns: d.began_ns,
            ended_ns: d.ended_ns,
        })
        .collect();
    let (plants, controllers, loggers) = read_lives(&out, &schedule, &done, &lives);
    let first_u = first_torque(&spec.scenario)?;
    let books = Books {
        plants: &plants,
        controllers: &controllers,
        loggers: &loggers,
        faults: &spans,
        safe_after: args.safe_after,
        resume_after: args.resume_after,
        x0: spec.scenario.plant.x0,
        first_u,
    };
    let mut findings = books.check();
    report::check_rogues(&schedule, &done, &mut findings);
    report::check_lives(&lives, args.rss_slack_kb, &mut findings);
    let pids: Vec<u32> = lives
        .iter()
        .map(|l| l.pid)
        .chain(done.iter().filter_map(|d| d.pid))
        .collect();
    report::check_iceoryx2(&prefix, &pids, &mut findings);
    let doc = Chaos::build(
        &schedule, &done, &books, findings, &lives, &finished, stopped, start_ns,
    );
    let path = out.join("chaos.json");
    crate::render::output::write_json(&path, &doc)?;
    let picture = out.join("timeline.png");
    if let Err(e) = report::draw_timeline(&picture, &doc, &plants, &spec.scenario, &done) {
        eprintln!("bench chaos: warning: {e}");
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
    } else {
        report::print(&doc, &out);
    }
    verdict(&doc, stopped, path)
}

/// Stopped by a signal (exit 130), its books kept (0), or not (1).
fn verdict(doc: &Chaos, stopped: bool, path: PathBuf) -> Result<(), Failure> {
    if stopped {
        return Err(Failure::Stopped {
            then: Some(format!(": the report is in {}", path.display())),
        });
    }
    if doc.violations.is_empty() && doc.accounts.unaccounted == 0 {
        Ok(())
    } else {
        Err(Failure::Checks {
            failed: format!(
                "{} violations, {} unaccounted cycles",
                doc.violations.len(),
                doc.accounts.unaccounted
            ),
            report: path,
        })
    }
}

/// The loop the storm blows on: until stopped, each process recording
/// its own stream, dying with bench chaos.
fn launch(args: &ChaosArgs, out: &Path, prefix: &str) -> (Launch, common::spec::LoopSpec) {
    let mut spec = default_spec(prefix.to_string(), args.rate, args.duration);
    spec.until_stopped = true;
    spec.watchdog.safe_after = args.safe_after;
    spec.watchdog.resume_after = args.resume_after;
    let record = |name: &str| ["--record".to_string(), out.join(name).display().to_string()];
    let mut controller_flags = record(flexjoint_recording::CONTROLLER_SPOOL).to_vec();
    controller_flags.extend(["--plant-timeout".into(), args.plant_timeout.to_string()]);
    let launch = Launch::new(spec.clone())
        .out(out)
        .label("bench chaos")
        .logger(true)
        .tether(Tether::DiesWithLauncher)
        .plant_flags(record(flexjoint_recording::PLANT_SPOOL))
        .controller_flags(controller_flags)
        // The logger waits for a silent loop as long as the controller
        // does, and then some: with its own 2 s it gave up on a plant
        // frozen for 2.5 s, and no logger ran until the next restart.
        .logger_flags([
            "--loop-timeout".to_string(),
            (args.plant_timeout + 5.0).to_string(),
        ]);
    (launch, spec)
}

/// Every life's records, read back from its folder.
fn read_lives(
    out: &Path,
    schedule: &Schedule,
    done: &[storm::Done],
    lives: &[procs::Life],
) -> (
    Vec<books::PlantEpisode>,
    Vec<books::ControllerEpisode>,
    Vec<books::LoggerEpisode>,
) {
    let out = out.to_path_buf();
    let episodes = |role: Role| {
        lives
            .iter()
            .filter(|l| l.process == role.name())
            .count()
            .max(1)
    };
    let dir_of = |role: Role, n: usize| {
        if n == 1 {
            out.clone()
        } else {
            out.join(episode_dir(role, n))
        }
    };
    let end_of = |role: Role, n: usize| {
        if n == episodes(role) {
            End::Stopped
        } else {
            End::Killed
        }
    };
    let disk_full: Vec<String> = done
        .iter()
        .filter(|d| schedule.injections[d.id].kind == FaultKind::LoggerDiskFull)
        .filter_map(|d| d.restarted_in.as_deref())
        .filter_map(|next| next.strip_prefix("logger-")?.parse::<usize>().ok())
        .map(|n| episode_dir(Role::Logger, n - 1))
        .collect();
    let plants: Vec<_> = (1..=episodes(Role::Plant))
        .map(|n| {
            books::read_plant(
                &episode_dir(Role::Plant, n),
                &dir_of(Role::Plant, n),
                end_of(Role::Plant, n),
            )
        })
        .collect();
    let controllers: Vec<_> = (1..=episodes(Role::Controller))
        .map(|n| {
            books::read_controller(
                &episode_dir(Role::Controller, n),
                &dir_of(Role::Controller, n),
            )
        })
        .collect();
    // A logger life ends at its kill (a disk-full one at its restart).
    let ended_ns = |n: usize| {
        let next = episode_dir(Role::Logger, n + 1);
        done.iter()
            .find(|d| d.restarted_in.as_deref() == Some(next.as_str()))
            .map_or(u64::MAX, |d| match schedule.injections[d.id].kind {
                FaultKind::LoggerDiskFull => d.ended_ns,
                _ => d.began_ns,
            })
    };
    let loggers: Vec<_> = (1..=episodes(Role::Logger))
        .map(|n| {
            let name = episode_dir(Role::Logger, n);
            let full = disk_full.contains(&name);
            let end = end_of(Role::Logger, n);
            books::read_logger(&name, &dir_of(Role::Logger, n), end, full, ended_ns(n))
        })
        .collect();
    (plants, controllers, loggers)
}

/// The offline simulation's first torque: what a controller answers to
/// seq 0 from the configured initial estimate.
fn first_torque(scenario: &common::config::Config) -> Result<f64, Failure> {
    let mut c = scenario.clone();
    c.sim.duration = 2.0 / c.sim.rate;
    let run = common::sim::Simulation::new(&c)?.run();
    Ok(run.rows.first().map_or(f64::NAN, |r| r.u))
}
