//! `bench pair`: resolves its flags (or `--spec FILE`) once into a
//! [`LoopSpec`], hands it to the launcher ([`flexjoint_launch::Launch`]),
//! and shows what it summarised: the table (or JSON), and two pictures.

mod live;

use std::path::PathBuf;
use std::time::Duration;

use common::cli::{CoreArg, CycleArgs, ParamArgs, SchedArgs, WatchdogArgs};
use common::spec::{Cores, LoopSpec};
use flexjoint_launch::{fresh_run_dir, Finished, Launch};

use crate::render::{pictures, progress, table};
use crate::Failure;

#[derive(clap::Args)]
pub struct PairArgs {
    /// The whole loop as one file (the `spec.toml` a run leaves; `-`: standard
    /// input) instead of the scenario, loop, cycle, watchdog and core flags.
    #[arg(long, value_name = "FILE", conflicts_with_all = spec_replaces())]
    pub spec: Option<PathBuf>,
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub sched: SchedArgs,
    /// Prefix of the services.
    #[arg(long, default_value = common::channel::DEFAULT_PREFIX)]
    pub prefix: String,
    #[command(flatten)]
    pub cycle: CycleArgs,
    #[command(flatten)]
    pub watchdog: WatchdogArgs,
    /// Core of the plant process (or none).
    #[arg(long, default_value = "0")]
    pub plant_core: CoreArg,
    /// Core of the controller process (or none).
    #[arg(long, default_value = "1")]
    pub controller_core: CoreArg,
    /// Results folder, created if missing; default a fresh folder under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Extra flags for controller-proc (testing), e.g. "--inject-delay-us 800".
    #[arg(long, value_name = "FLAGS", allow_hyphen_values = true, hide = true)]
    pub controller_extra: Option<String>,
    /// Extra flags for plant-proc (testing), e.g. "--inject-late-wake-us 900".
    #[arg(long, value_name = "FLAGS", allow_hyphen_values = true, hide = true)]
    pub plant_extra: Option<String>,
    /// Before the loop, time this many round trips of a bare iceoryx2
    /// ping-pong of the same payloads on the same cores (0: none).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub pingpong: u64,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also start logger-proc, recording the run to <out>/logger.csv.
    #[arg(long)]
    pub logger: bool,
    /// Record every cycle into <out>/recording.fjr for `bench replay`: each
    /// process writes its own stream, merged by seq after the run.
    #[arg(long)]
    pub record: bool,
    /// Also write the loop as MCAP into FILE while it runs, for Foxglove
    /// (docs/viewers.md): logger-proc writes it, so a logger is started;
    /// the file grows a chunk a second.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Also write the loop as a ROS 2 bag into the folder DIR (new, or
    /// empty) while it runs: rosbag2's MCAP storage and metadata.yaml,
    /// standard messages under /flexjoint (docs/viewers.md); logger-proc
    /// writes it, so a logger is started.
    #[arg(long, value_name = "DIR")]
    pub rosbag2: Option<PathBuf>,
    /// Sample each process's resident memory this often (s), from outside:
    /// one wake-up of the launcher each time.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub rss_every: f64,
}

/// The flags `--spec` replaces (clap ids): the loop processes' and the
/// pair's own cores.
fn spec_replaces() -> impl Iterator<Item = &'static &'static str> {
    common::cli::SPEC_REPLACES
        .iter()
        .filter(|id| **id != "core")
        .chain(&common::cli::SPEC_REPLACES_TOO)
        .chain(&["plant_core", "controller_core"])
}

pub fn run(args: &PairArgs) -> Result<(), Failure> {
    let spec = resolve(args)?;
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("pair"));
    let folder = if args.out.is_some() {
        "--out"
    } else {
        "results folder"
    };
    pictures::clear(&out);
    let mut launch = Launch::new(spec.clone())
        .out_as(folder, &out)
        .label("bench pair")
        .logger(args.logger)
        .record(args.record);
    if let Some(file) = &args.mcap {
        launch = launch.mcap(file);
    }
    if let Some(dir) = &args.rosbag2 {
        launch = launch.rosbag2(dir);
    }
    let launch = launch
        .rss_every(Duration::from_secs_f64(args.rss_every))
        .pingpong(args.pingpong)
        .controller_flags(split(args.controller_extra.as_deref()))
        .plant_flags(split(args.plant_extra.as_deref()));
    // Subscribed before the loop starts; shown only on a terminal.
    let live = live::LiveStatus::start(&spec.prefix, spec.scenario.sim.rate);
    let running = launch.start()?;
    let sim = &spec.scenario.sim;
    let bar = progress::timed(
        Duration::from_secs_f64(sim.duration),
        &format!("bench pair {} Hz {}", sim.rate, spec.wait),
    );
    if let Some(live) = &live {
        live.attach(&bar);
    }
    let finished = running.wait(&mut |t| bar.set_position((t.as_secs_f64() * 10.0) as u64));
    drop(live);
    bar.finish_and_clear();
    finish(args, finished)
}

/// `--plant-extra "--a 1 --b"`: its words.
fn split(flags: Option<&str>) -> Vec<String> {
    flags
        .into_iter()
        .flat_map(str::split_whitespace)
        .map(String::from)
        .collect()
}

/// The loop the flags (or `--spec`) describe, checked as both processes
/// will check it.
fn resolve(args: &PairArgs) -> Result<LoopSpec, Failure> {
    let spec = match &args.spec {
        Some(path) => LoopSpec::from_file(path)?,
        None => LoopSpec::from_flags(
            &args.params,
            &args.prefix,
            &args.sched,
            &args.cycle,
            &args.watchdog,
            Cores {
                plant: args.plant_core.get(),
                controller: args.controller_core.get(),
            },
        )?,
    };
    spec.check()?;
    if !(args.rss_every.is_finite() && args.rss_every >= 0.01) {
        return Err(Failure::flag(
            "--rss-every",
            args.rss_every,
            "must be at least 0.01 s",
        ));
    }
    if let (Some(p), Some(c)) = (spec.cores.plant, spec.cores.controller) {
        if p == c {
            eprintln!("bench pair: warning: plant and controller share core {p}; spin waits will starve each other");
        }
    }
    Ok(spec)
}

/// Shows the summary, writes the run's files and pictures, and says what
/// went wrong, if anything did.
fn finish(args: &PairArgs, mut run: Finished) -> Result<(), Failure> {
    match &run.summary {
        // On screen first: the run's results do not depend on the disk.
        Ok(summary) if args.json => println!(
            "{}",
            serde_json::to_string_pretty(summary).unwrap_or_default()
        ),
        Ok(summary) => table::print_pair_summary(summary, &run.out),
        Err(e) => eprintln!("bench pair: no summary: {e}"),
    }
    run.write_files();
    pictures::draw(&mut run);
    if run.went_wrong() {
        // Each process's own account, from memory: its log in the folder
        // may be missing too.
        for p in &run.logs {
            eprintln!("--- {} ({}) ---\n{}", p.name, p.status, p.stderr.trim_end());
        }
    }
    Ok(run.outcome()?)
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_flag_a_spec_replaces_exists() {
        use clap::{Args, Command};
        let cmd = super::PairArgs::augment_args(Command::new("pair"));
        let ids: Vec<&str> = cmd.get_arguments().map(|a| a.get_id().as_str()).collect();
        for id in super::spec_replaces() {
            assert!(
                ids.contains(id),
                "--spec conflicts with '{id}', which is no flag: {ids:?}"
            );
        }
    }
}
