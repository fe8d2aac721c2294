//! `bench replay RECORDING`: the recorded sensor samples, exactly those the
//! live controller answered, fed in lockstep to a real `controller-proc`
//! on a private prefix (or, `--offline`, to the same `ControllerTask` in
//! this process), and every answer compared bit for bit with the
//! recording. `--config` and the parameter flags change the replayed
//! controller: what new gains would have done on the recorded samples (the
//! plant does not answer them: open loop), with a difference table and a
//! plot. docs/replay.md.

pub mod report;

use std::path::PathBuf;
use std::time::Duration;

use common::cli::ParamArgs;
use common::config::Config;
use flexjoint_launch::replay::{self as library, Controller, Outcome, ReplayOptions};
use flexjoint_recording::{Recording, RecordingError};

use crate::failure::Difference;
use crate::Failure;

#[derive(clap::Args)]
pub struct ReplayArgs {
    /// The recording: `<out>/recording.fjr` of `bench pair --record`, or
    /// the file of `logger-proc --record`.
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// Replay through the controller's step() in this process instead of
    /// a real controller-proc.
    #[arg(long)]
    pub offline: bool,
    /// The replayed controller: the recording's scenario, or `--config
    /// FILE`, with these flags on top; a change shows what it would have done.
    #[command(flatten)]
    pub params: ParamArgs,
    /// Folder for the difference table and the plot, created if missing
    /// (with a changed controller, default a fresh folder under runs/); given, the whole
    /// recording is replayed even past the first difference.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// How long to wait for controller-proc's answer to one sample (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub answer_timeout: f64,
}

pub fn run(args: &ReplayArgs) -> Result<(), Failure> {
    let rec = Recording::open(&args.recording).map_err(refused)?;
    let (cfg, changes) = scenario(args, &rec)?;
    let opts = options(args, &changes)?;
    report::say_recording(&rec, &changes, args.offline);
    let outcome = library::replay(&rec, &cfg, &opts)?;
    if let Some(dir) = &opts.out {
        report::write(dir, &rec, &changes, &outcome)?;
    }
    verdict(&outcome, &changes)
}

/// What to replay to, and where a whole replay's files go.
fn options(args: &ReplayArgs, changes: &[String]) -> Result<ReplayOptions, Failure> {
    if !(args.answer_timeout.is_finite() && args.answer_timeout > 0.0) {
        return Err(Failure::flag(
            "--answer-timeout",
            args.answer_timeout,
            "must be a positive number of seconds",
        ));
    }
    let whole = !changes.is_empty() || args.out.is_some();
    let controller = if args.offline {
        Controller::InProcess
    } else {
        Controller::Process {
            answer_timeout: Duration::from_secs_f64(args.answer_timeout),
            binary: None,
        }
    };
    Ok(ReplayOptions {
        controller,
        whole,
        out: whole.then(|| {
            args.out
                .clone()
                .unwrap_or_else(|| flexjoint_launch::fresh_run_dir("replay"))
        }),
    })
}

/// A recording refused as what it is (exit 2), or one that could not be read (1).
fn refused(e: RecordingError) -> Failure {
    match e {
        RecordingError::Read { .. } | RecordingError::Write { .. } => Failure::Recording(e),
        _ => Failure::RecordingRefused(e),
    }
}

/// The replayed controller's scenario and how it differs from the
/// recorded one (`key: recorded → replayed`).
fn scenario(args: &ReplayArgs, rec: &Recording) -> Result<(Config, Vec<String>), Failure> {
    let p = &args.params;
    for (flag, given) in [
        ("--rate", p.rate.is_some()),
        ("--duration", p.duration.is_some()),
    ] {
        if given {
            return Err(Failure::input(
                flag,
                format!(
                    "a recording's rate and length are its own ({} Hz, {} rows)",
                    rec.meta.rate_hz, rec.trailer.rows
                ),
            ));
        }
    }
    let recorded = rec
        .meta
        .scenario_toml
        .as_deref()
        .map(Config::from_toml_str)
        .transpose()
        .map_err(|e| {
            Failure::input(
                rec.path.display().to_string(),
                format!("its scenario is refused: {e}"),
            )
        })?;
    let base = match (&p.config, &recorded) {
        (Some(path), _) => Config::from_file(path)?,
        (None, Some(cfg)) => cfg.clone(),
        (None, None) => {
            return Err(Failure::input(
                rec.path.display().to_string(),
                "the recording carries no scenario (logger-proc --record without --config): give the controller's with --config FILE",
            ))
        }
    };
    let cfg = p.resolve_on(base)?;
    if cfg.sim.rate != rec.meta.rate_hz {
        return Err(Failure::input(
            format!("sim.rate = {}", cfg.sim.rate),
            format!("the recording runs at {} Hz", rec.meta.rate_hz),
        ));
    }
    let changes = recorded.map_or_else(Vec::new, |r| library::changes(&r, &cfg));
    Ok((cfg, changes))
}

/// Prints the verdict; a difference is exit 1.
fn verdict(outcome: &Outcome, changes: &[String]) -> Result<(), Failure> {
    println!("{}", outcome.verdict());
    match &outcome.first {
        None => Ok(()),
        Some(_) if !changes.is_empty() => {
            Err(Failure::Differs(Difference::Controller(changes.to_vec())))
        }
        Some(_) => Err(Failure::Differs(Difference::Answers)),
    }
}
