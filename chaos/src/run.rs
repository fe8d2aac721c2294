//! A chaos run from its options to its report: the loop launched, the
//! storm blown on it, every life read back and audited, chaos.json
//! written.

use std::path::{Path, PathBuf};
use std::time::Instant;

use common::config::Config;
use flexjoint_launch::{default_spec, fresh_run_dir, Launch, LaunchError, Role, Tether};

use crate::audit::{Books, ControllerEpisode, End, FaultSpan, LoggerEpisode, PlantEpisode};
use crate::lives::Life;
use crate::options::{ChaosOptions, OptionsError};
use crate::report::ChaosReport;
use crate::schedule::Disruption;
use crate::storm::{Done, Episode, Storm};
use crate::{judge, records};

/// chaos.json's name in the results folder.
pub const CHAOS_REPORT: &str = "chaos.json";

/// What went on during a run, as it happens.
#[derive(Clone, Copy, Debug)]
pub enum Progress<'a> {
    /// The loop runs: the storm begins (its 0 s).
    Started { out: &'a Path },
    /// A fault that could not be injected, a life growing past its
    /// bounds for now: a line for whoever watches.
    Note(&'a str),
}

/// Why a run has no report.
#[derive(Debug, thiserror::Error)]
pub enum ChaosError {
    #[error(transparent)]
    Options(#[from] OptionsError),
    #[error("cannot {what} {}: {source}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Launch(#[from] LaunchError),
    /// A life's report that is there but does not read as its kind.
    #[error(transparent)]
    Report(#[from] common::report::DocumentError),
    /// The scenario's offline run (the first torque) was refused.
    #[error(transparent)]
    Config(#[from] common::config::ConfigError),
}

/// A run's results: its report (also in `out`/chaos.json), and what the
/// timeline is drawn from.
#[derive(Debug)]
pub struct ChaosRun {
    pub report: ChaosReport,
    /// The results folder, absolute.
    pub out: PathBuf,
    /// Every plant life's records, in order.
    pub plants: Vec<PlantEpisode>,
    /// Every controller life's, in order.
    pub controllers: Vec<ControllerEpisode>,
    /// The scenario the loop ran.
    pub scenario: Config,
}

/// A run in buckets of time ([`ChaosRun::timeline`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// The largest |y − r| (rad); NaN in a bucket without a cycle.
    pub error: Vec<f64>,
    pub missed_pct: Vec<f64>,
    pub safe_pct: Vec<f64>,
}

impl ChaosRun {
    /// chaos.json's path.
    pub fn report_path(&self) -> PathBuf {
        self.out.join(CHAOS_REPORT)
    }

    /// The run cut into buckets of `bucket_s` seconds from its 0 s: in
    /// each, the largest tracking error, and the share of its cycles
    /// missed and spent safe (%).
    pub fn timeline(&self, bucket_s: f64) -> Timeline {
        let doc = &self.report;
        let t = |ns: u64| (ns as f64 - doc.start_ns as f64) * 1e-9;
        let n = (doc.duration_s / bucket_s).ceil() as usize + 1;
        let mut error = vec![f64::NAN; n];
        let (mut cycles, mut miss, mut safe) = (vec![0u32; n], vec![0u32; n], vec![0u32; n]);
        for r in self.plants.iter().flat_map(|p| &p.rows) {
            let x = t(r.t_sample_ns);
            if !(0.0..=doc.duration_s).contains(&x) {
                continue;
            }
            let i = (x / bucket_s) as usize;
            let e = (r.x[2] - self.scenario.reference.sample(r.sim_time).r).abs();
            error[i] = if error[i].is_nan() {
                e
            } else {
                error[i].max(e)
            };
            cycles[i] += 1;
            miss[i] += u32::from(r.missed());
            safe[i] += u32::from(r.safe());
        }
        let share = |k: &[u32]| -> Vec<f64> {
            k.iter()
                .zip(&cycles)
                .map(|(&k, &n)| {
                    if n == 0 {
                        0.0
                    } else {
                        100.0 * f64::from(k) / f64::from(n)
                    }
                })
                .collect()
        };
        Timeline {
            error,
            missed_pct: share(&miss),
            safe_pct: share(&safe),
        }
    }

    /// Every promise kept and every cycle accounted.
    pub fn kept(&self) -> bool {
        self.report.violations.is_empty() && self.report.accounts.unaccounted == 0
    }
}

/// Runs the storm `options` ask for (until its end or SIGINT/SIGTERM,
/// [`ChaosReport::stopped_early`]), then audits and writes chaos.json;
/// `on_progress` hears of it as it goes.
pub fn run(
    options: &ChaosOptions,
    on_progress: &mut dyn FnMut(Progress),
) -> Result<ChaosRun, ChaosError> {
    let schedule = options.schedule()?;
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| fresh_run_dir("chaos"));
    let out = std::path::absolute(&out).unwrap_or(out);
    std::fs::create_dir_all(&out).map_err(|source| ChaosError::Io {
        what: "create",
        path: out.clone(),
        source,
    })?;
    let prefix = options
        .prefix
        .clone()
        .unwrap_or_else(|| format!("chaos-{}", std::process::id()));
    let load_program = match &options.load_program {
        Some(p) => p.clone(),
        None => common::cli::binary_dir()
            .map_err(LaunchError::from)?
            .join("bench"),
    };
    let (launch, spec) = launch(options, &out, &prefix);
    let running = launch.start()?;
    let start = Instant::now();
    let start_ns = common::rt::now_ns();
    on_progress(Progress::Started { out: &out });
    let mut storm = Storm::new(running, &schedule, load_program, options.rss_slack_kb);
    let stopped = storm.blow(start, &mut |line| on_progress(Progress::Note(line)));
    storm.calm();
    let (mut running, done, watch) = storm.finish();
    // The living logger's span ends here: it is signalled with the plant
    // and may go before the plant's last cycles, which are then no one's.
    let stop_ns = common::rt::now_ns();
    running.stop();
    let finished = running.wait(&mut |_| {});
    let lives = watch.lives;
    let (plants, controllers, loggers) = read_lives(&out, &done, &lives, stop_ns)?;
    let spans: Vec<FaultSpan> = done.iter().map(FaultSpan::of).collect();
    let books = Books {
        plants: &plants,
        controllers: &controllers,
        loggers: &loggers,
        faults: &spans,
        safe_after: options.safe_after,
        resume_after: options.resume_after,
        x0: spec.scenario.plant.x0,
        first_u: first_torque(&spec.scenario)?,
    };
    let mut findings = books.check();
    judge::check_rogues(&done, &mut findings);
    judge::check_lives(&lives, options.rss_slack_kb, &mut findings);
    let pids: Vec<u32> = lives
        .iter()
        .map(|l| l.pid)
        .chain(done.iter().filter_map(|d| d.pid))
        .collect();
    judge::check_iceoryx2(&prefix, &pids, &mut findings);
    let report = ChaosReport::build(
        &schedule, &done, &books, findings, &lives, &finished, stopped, start_ns,
    );
    let path = out.join(CHAOS_REPORT);
    common::report::write_json(&path, &report).map_err(|source| ChaosError::Io {
        what: "write",
        path,
        source,
    })?;
    Ok(ChaosRun {
        report,
        out,
        plants,
        controllers,
        scenario: spec.scenario,
    })
}

/// The loop the storm blows on: until stopped, each process recording
/// its own stream, dying with its launcher.
fn launch(o: &ChaosOptions, out: &Path, prefix: &str) -> (Launch, common::spec::LoopSpec) {
    let mut spec = default_spec(prefix.to_string(), o.rate_hz, o.duration_s);
    spec.until_stopped = true;
    spec.watchdog.safe_after = o.safe_after;
    spec.watchdog.resume_after = o.resume_after;
    let record = |name: &str| ["--record".to_string(), out.join(name).display().to_string()];
    let mut controller_flags = record(flexjoint_recording::CONTROLLER_SPOOL).to_vec();
    controller_flags.extend(["--plant-timeout".into(), o.plant_timeout_s.to_string()]);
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
            (o.plant_timeout_s + 5.0).to_string(),
        ]);
    (launch, spec)
}

type Lives = (
    Vec<PlantEpisode>,
    Vec<ControllerEpisode>,
    Vec<LoggerEpisode>,
);

/// Every life's records, read back from its folder (the first life's is
/// the run's folder, the n-th's `<process>-n`).
fn read_lives(
    out: &Path,
    done: &[Done],
    lives: &[Life],
    stop_ns: u64,
) -> Result<Lives, common::report::DocumentError> {
    let episodes = |role: Role| {
        lives
            .iter()
            .filter(|l| l.process == role.name())
            .count()
            .max(1)
    };
    let dir_of = |e: Episode| {
        if e.n == 1 {
            out.to_path_buf()
        } else {
            out.join(e.dir_name())
        }
    };
    let end_of = |e: Episode| {
        if e.n == episodes(e.role) {
            End::Stopped
        } else {
            End::Killed
        }
    };
    let each = |role: Role| (1..=episodes(role)).map(move |n| Episode::new(role, n));
    let plants = each(Role::Plant)
        .map(|e| records::read_plant(&e.dir_name(), &dir_of(e), end_of(e)))
        .collect::<Result<_, _>>()?;
    let controllers = each(Role::Controller)
        .map(|e| records::read_controller(&e.dir_name(), &dir_of(e)))
        .collect::<Result<_, _>>()?;
    // A logger life ends at its kill (a disk-full one at its restart):
    // the fault that began the next life says which, and when; the last
    // at the stop.
    let ender = |e: Episode| {
        let next = Episode::new(e.role, e.n + 1);
        done.iter().find(|d| d.restarted_in == Some(next))
    };
    let loggers = each(Role::Logger)
        .map(|e| {
            let ender = ender(e);
            let full = ender.is_some_and(|d| d.kind == Disruption::LoggerDiskFull);
            let ended_ns = ender.map_or(stop_ns, |d| match d.kind {
                Disruption::LoggerDiskFull => d.ended_ns,
                _ => d.began_ns,
            });
            records::read_logger(&e.dir_name(), &dir_of(e), end_of(e), full, ended_ns)
        })
        .collect::<Result<_, _>>()?;
    Ok((plants, controllers, loggers))
}

/// The offline simulation's first torque: what a controller answers to
/// seq 0 from the configured initial estimate.
fn first_torque(scenario: &Config) -> Result<f64, common::config::ConfigError> {
    let mut c = scenario.clone();
    c.sim.duration = 2.0 / c.sim.rate;
    let run = common::sim::Simulation::new(&c)?.run();
    Ok(run.rows.first().map_or(f64::NAN, |r| r.u))
}
