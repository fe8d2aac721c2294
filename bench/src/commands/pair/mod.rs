//! `bench pair`: resolves its flags (or `--spec FILE`) once into a
//! [`LoopSpec`], writes it to `<out>/spec.toml`, starts `plant-proc` and
//! `controller-proc` (and `logger-proc`) on that file, waits for them, and
//! turns what they recorded into one [`PairSummary`](common::report::PairSummary).

mod child;
mod live;
mod peers;
mod ready;
mod record;
mod results;
mod summarize;
mod wait;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::cli::{CoreArg, CycleArgs, ParamArgs, SchedArgs, WatchdogArgs};
use common::report::{self, PairSummary};
use common::rt::Environment;
use common::sim::Row;
use common::spec::{Cores, LoopSpec};
use common::stats::Summary;

use crate::measure::pingpong;
use crate::render::{progress, table};
use crate::Failure;
use peers::{Binaries, Peer};
use wait::Ended;

pub use child::{default_spec, fresh_run_dir, run_child};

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
    let (spec, period_ns) = resolve(args)?;
    let bins = Binaries::find(args.logger)?;
    let out = prepare_folder(args, &spec)?;
    record::clear(&out);
    // bench pair's own files that could not be written (why: on stderr).
    let mut unwritten: Vec<String> = Vec::new();
    let pingpong = pingpong(args, &spec, period_ns, &out, &mut unwritten)?;
    common::rt::install_stop_handler();
    let env = Environment::probe();
    let steal_before = common::rt::steal_ms_by_core();
    let started = Instant::now();
    let mut peers = Vec::new();
    if let Some(logger) = &bins.logger {
        peers.push(ready::start_logger(logger, &spec.prefix, &out)?);
    }
    let recording = args.record.then(|| record::meta(&spec));
    // Subscribed before the loop starts; shown only on a terminal.
    let live = live::LiveStatus::start(&spec.prefix, spec.scenario.sim.rate);
    peers.extend(peers::start_loop(
        &bins,
        &out,
        args.controller_extra.as_deref(),
        args.plant_extra.as_deref(),
        args.record.then(|| record::flags(&out)),
    )?);
    // The RSS samples, the progress and the time limit count from the loop's
    // start, not the logger's: the first sample must find every shared-memory
    // slot the logger reads already touched (a waiting logger shifts it).
    let loop_started = Instant::now();
    // Both end on their own: the plant after its cycles, the controller on
    // the plant's end-of-run sample (or when the plant is gone).
    let sim = &spec.scenario.sim;
    let bar = progress::timed(
        Duration::from_secs_f64(sim.duration),
        &format!("bench pair {} Hz {}", sim.rate, spec.wait),
    );
    if let Some(live) = &live {
        live.attach(&bar);
    }
    let limit = if spec.until_stopped {
        Duration::MAX
    } else {
        Duration::from_secs_f64(sim.duration + 60.0)
    };
    wait::wait_for_peers(
        &mut peers,
        loop_started,
        limit,
        Duration::from_secs_f64(args.rss_every),
        &bar,
    );
    drop(live);
    bar.finish_and_clear();
    let ended = Ended::collect(&mut peers, &out, started, &steal_before, &mut unwritten);
    if let Some(meta) = recording {
        record::merge(&out, meta, &mut unwritten);
    }
    let summary = summarize::summarize(&spec, &out, env, &ended, pingpong, args.logger);
    finish(args, &out, summary, &peers, ended, unwritten)
}

/// The loop the flags (or `--spec`) describe, checked as both processes
/// will check it, and its period in ns.
fn resolve(args: &PairArgs) -> Result<(LoopSpec, u64), Failure> {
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
    let timing = spec.check()?;
    if !(args.rss_every.is_finite() && args.rss_every >= 0.01) {
        return Err(Failure::Usage(format!(
            "--rss-every {}: must be at least 0.01 s",
            args.rss_every
        )));
    }
    if let (Some(p), Some(c)) = (spec.cores.plant, spec.cores.controller) {
        if p == c {
            eprintln!("bench pair: warning: plant and controller share core {p}; spin waits will starve each other");
        }
    }
    Ok((spec, timing.period_ns))
}

/// `--core` of a spec's core.
fn core_arg(core: Option<usize>) -> CoreArg {
    core.map_or(CoreArg::None, CoreArg::Core)
}

/// Creates the results folder with the spec the processes will read and
/// the scenario alone (`config.toml`, for people and `bench sim`), and
/// clears what an earlier run left there. A folder that cannot take them
/// (read-only, not creatable) is refused before anything starts.
fn prepare_folder(args: &PairArgs, spec: &LoopSpec) -> Result<PathBuf, Failure> {
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("pair"));
    let folder = if args.out.is_some() {
        "--out"
    } else {
        "results folder"
    };
    let refuse = |what: String, e: std::io::Error| {
        Failure::Usage(format!("{folder} {}: {what}: {e}", out.display()))
    };
    common::cli::create_folder(folder, &out).map_err(Failure::Usage)?;
    for (name, text) in [
        (report::CONFIG, spec.scenario.to_toml()),
        (report::SPEC, spec.to_toml()),
    ] {
        std::fs::write(out.join(name), text)
            .map_err(|e| refuse(format!("cannot write {name} there"), e))?;
    }
    for name in peers::expected_files(true)
        .into_iter()
        .chain(results::own_files())
    {
        let _ = std::fs::remove_file(out.join(name));
    }
    Ok(out)
}

/// `--pingpong N`: the bare iceoryx2 ping-pong on the loop's cores, paced
/// like the loop and back to back.
fn pingpong(
    args: &PairArgs,
    spec: &LoopSpec,
    period_ns: u64,
    out: &Path,
    unwritten: &mut Vec<String>,
) -> Result<Option<(Summary, Summary)>, Failure> {
    if args.pingpong == 0 {
        return Ok(None);
    }
    let mut both = Vec::new();
    for (name, pace) in report::PINGPONG_HISTOGRAMS.into_iter().zip([period_ns, 0]) {
        let h = pingpong::measure(
            &spec.prefix,
            core_arg(spec.cores.plant),
            core_arg(spec.cores.controller),
            spec.warmup_cycles,
            args.pingpong,
            pace,
            spec.wait,
        )?;
        let path = out.join(format!("{name}.hgrm"));
        results::attempt(&path, unwritten, || {
            report::write_hgrm(out, name, &h).map_err(|e| Failure::io("write", &path, e))
        });
        both.push(h.summary());
    }
    Ok(Some((both[0], both[1])))
}

/// Shows the summary, writes bench pair's own files, and says what went
/// wrong, if anything did.
fn finish(
    args: &PairArgs,
    out: &Path,
    summary: Result<(PairSummary, Vec<Row>), String>,
    peers: &[Peer],
    ended: Ended,
    mut unwritten: Vec<String>,
) -> Result<(), Failure> {
    let no_summary = summary.is_err();
    match summary {
        Ok((summary, rows)) => {
            // On screen first: the run's results do not depend on the disk.
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&summary).unwrap_or_default()
                );
            } else {
                table::print_pair_summary(&summary, out);
            }
            results::write(out, &summary, &rows, &mut unwritten);
        }
        Err(e) => eprintln!("bench pair: no summary: {e}"),
    }
    if no_summary || !ended.failed.is_empty() || !ended.missing.is_empty() || !unwritten.is_empty()
    {
        // Each process's own account, from memory: its log in the folder
        // may be missing too.
        for p in peers {
            eprintln!(
                "--- {} ({}) ---\n{}",
                p.name,
                p.status_text(),
                p.stderr().trim_end()
            );
        }
    }
    verdict(out, ended, unwritten)
}

fn verdict(out: &Path, ended: Ended, unwritten: Vec<String>) -> Result<(), Failure> {
    let mut problems = ended.failed;
    let not_written: Vec<String> = ended.missing.into_iter().chain(unwritten).collect();
    if !not_written.is_empty() {
        problems.push(format!("files not written: {}", not_written.join(", ")));
    }
    if problems.is_empty() && ended.stopped {
        Err(Failure::Stopped(format!(
            "stopped by a signal; what the loop recorded up to then is in {}",
            out.display()
        )))
    } else if problems.is_empty() {
        Ok(())
    } else {
        Err(Failure::Run(format!(
            "{} (results in {})",
            problems.join("; "),
            out.display()
        )))
    }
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
