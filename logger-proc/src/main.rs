//! `logger-proc`: records a running loop without slowing it.
//!
//! Subscribes to `<prefix>/sensor`, `torque`, `plant-state` and `telemetry`
//! as an ordinary subscriber (the loop never waits for it: when its buffers
//! are full the oldest samples are overwritten, and it counts the sequence
//! gaps as missed), joins plant-state and telemetry by sequence number and
//! writes one CSV row per cycle. It may be started and stopped while the
//! loop runs; it ends on the plant's END sample, on Ctrl-C / SIGTERM, after
//! `--duration`, or when the plant has been gone for `--loop-timeout`, and
//! in every case flushes what it has and writes its counts. After a signal
//! it drains on (up to 0.5 s) until the plant's END or 50 ms of silence, so
//! the last row a plant signalled with it publishes is not lost.

mod args;
mod csv_out;
mod error;
mod fjr;
mod recording;
mod report;
mod views;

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

/// The heap kept resident from the start: more than the logger ever held
/// at once after a stall (its high-water mark rose by 390 kB after stops of
/// 0.5 to 3 s without it, `bench chaos`), so its resident size stays flat.
const HEAP_RESERVE: usize = 8 << 20;

/// Check, create the CSV, subscribe, record, report.
fn run(args: &Args) -> Result<ExitCode, Failure> {
    let names = args.check()?;
    // Before the first buffer: the CSV's and the recordings' too.
    let heap = rt::reserve_heap(HEAP_RESERVE);
    if !heap.ok {
        common::say!("logger-proc: {heap}");
    }
    let csv = LoggerCsv::create(&args.out)?;
    let fjr = (args.record.is_some() || args.mcap.is_some() || args.rosbag2.is_some())
        .then(|| {
            fjr::FjrOut::create(
                fjr::Outputs {
                    record: args.record.clone(),
                    mcap: args.mcap.clone(),
                    rosbag2: args.rosbag2.clone(),
                },
                &args.prefix,
                args.config.as_deref(),
            )
        })
        .transpose()?;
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
