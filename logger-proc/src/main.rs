//! `logger-proc`: records a running loop without slowing it.
//!
//! Subscribes to `<prefix>/sensor`, `torque`, `plant-state` and `telemetry`
//! as an ordinary subscriber (the loop never waits for it: when its buffers
//! are full the oldest samples are overwritten, and it counts the sequence
//! gaps as missed), joins plant-state and telemetry by sequence number and
//! writes one CSV row per cycle. It may be started and stopped while the
//! loop runs; it ends on the plant's END sample, on Ctrl-C / SIGTERM, after
//! `--duration`, or when the plant has been gone for `--loop-timeout`, and
//! in every case flushes what it has and writes its counts.

mod args;
mod csv_out;
mod error;
mod fjr;
mod recording;
mod report;

use std::process::ExitCode;

use clap::Parser;
use common::rt;

use crate::args::Args;
use crate::csv_out::LoggerCsv;
use crate::error::Failure;
use common::observe::LoopTaps;

fn main() -> ExitCode {
    let args = Args::parse();
    run(&args).unwrap_or_else(|e| {
        common::say!("logger-proc: error: {e}");
        ExitCode::from(e.exit_code())
    })
}

/// Memory freed after a stall stays with the process (glibc would hand the
/// top of the heap back and take it again): the resident size stays flat
/// once the joiner's window was prefaulted.
fn keep_the_heap() {
    #[cfg(target_env = "gnu")]
    // SAFETY: mallopt only sets glibc's trim threshold.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
    }
}

/// Check, create the CSV, subscribe, record, report.
fn run(args: &Args) -> Result<ExitCode, Failure> {
    let names = args.check()?;
    let csv = LoggerCsv::create(&args.out)?;
    let fjr = (args.record.is_some() || args.mcap.is_some())
        .then(|| {
            fjr::FjrOut::create(
                args.record.as_deref(),
                args.mcap.as_deref(),
                &args.prefix,
                args.config.as_deref(),
            )
        })
        .transpose()?;
    keep_the_heap();
    rt::install_stop_handler();
    if let Some(core) = args.core.get() {
        common::say!("logger-proc: {}", rt::pin_to_core(core));
    }
    let ports = LoopTaps::open(&names, "logger")?;
    // bench pair --logger starts the plant only after this line.
    common::say!(
        "logger-proc: subscribed to {}/{{sensor,torque,plant-state,telemetry}}",
        args.prefix
    );
    let recorded = recording::record(args, &names, &ports, csv, fjr)?;
    Ok(report::finish(args, recorded))
}
