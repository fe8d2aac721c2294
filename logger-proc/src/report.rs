//! The counts of a run: written as JSON (even when the CSV could not be,
//! since that is what they report), summed up on stderr.

use std::process::ExitCode;

use std::path::PathBuf;

use flexjoint_export::{BagCounts, ExportError, McapCounts};
use flexjoint_recording::{RecordingError, Trailer};

use crate::args::Args;
use crate::error::{CsvError, JsonError};

use common::report::{Document, LoggerReport};
pub use common::report::{LoggerEnd as EndReason, StreamCount};

/// What the loop counted; [`LoggerReport`] adds the rest at the end.
#[derive(Debug, Default)]
pub struct Counts {
    pub sensor: StreamCount,
    pub torque: StreamCount,
    pub plant_state: StreamCount,
    pub telemetry: StreamCount,
    pub rows_without_telemetry: u64,
    pub telemetry_unmatched: u64,
}

/// A recording that ran to its end: what it counted and wrote.
pub struct Recorded {
    pub counts: Counts,
    pub end: EndReason,
    pub rows_written: u64,
    pub csv_error: Option<CsvError>,
    /// `--record`: each plant episode's recording and its counts, or why it failed.
    pub fjr: Vec<Result<(PathBuf, Trailer), RecordingError>>,
    /// `--mcap`: each plant episode's file and its counts, or why it failed.
    pub mcap: Vec<Result<(PathBuf, McapCounts), ExportError>>,
    /// `--rosbag2`: each plant episode's bag and its counts, or why it failed.
    pub rosbag2: Vec<Result<(PathBuf, BagCounts), ExportError>>,
    /// `--mcap`, `--rosbag2`: rows their thread had no room for, and its scheduling.
    pub views: Option<(u64, String)>,
}

/// Says what was recorded, writes the JSON; the exit code: 1 when a file
/// could not be written, 130 after a signal, else 0.
pub fn finish(args: &Args, run: Recorded) -> ExitCode {
    let c = &run.counts;
    let rep = LoggerReport {
        schema_version: LoggerReport::SCHEMA_VERSION,
        prefix: args.prefix.clone(),
        csv: args.out.display().to_string(),
        sensor: c.sensor,
        torque: c.torque,
        plant_state: c.plant_state,
        telemetry: c.telemetry,
        rows_written: run.rows_written,
        rows_without_telemetry: c.rows_without_telemetry,
        telemetry_unmatched: c.telemetry_unmatched,
        end_reason: run.end,
        write_error: run.csv_error.as_ref().map(ToString::to_string),
    };
    say_summary(args, &rep);
    let path = args.json_path();
    let json_error = common::report::write_json(&path, &rep)
        .map_err(|source| JsonError { path, source })
        .err();
    if let Some(e) = &run.csv_error {
        common::say!(
            "logger-proc: error: {e} ({} rows written before it)",
            rep.rows_written
        );
    }
    if let Some(e) = &json_error {
        common::say!("logger-proc: error: {e}");
    }
    let fjr_failed = said(&run.fjr, "recording", |path, t| {
        format!(
            "recording {}: seq {}..{}, {} answered, {} lost",
            path.display(),
            t.first_seq,
            t.last_seq().map_or("-".into(), |s| s.to_string()),
            t.answered,
            t.lost
        )
    });
    let mcap_failed = said(&run.mcap, "mcap", |path, c| {
        format!(
            "mcap {}: {} rows as {} sensor, {} torque, {} plant-state, {} telemetry messages and {} incidents",
            path.display(),
            c.rows,
            c.sensor,
            c.torque,
            c.plant_state,
            c.telemetry,
            c.incidents
        )
    });
    let bag_failed = said(&run.rosbag2, "rosbag2", |path, c| {
        format!(
            "rosbag2 {}: {} rows as {} messages",
            path.display(),
            c.rows,
            c.messages.values().sum::<u64>()
        )
    });
    if let Some((dropped, sched)) = &run.views {
        common::say!(
            "logger-proc: live views (--mcap, --rosbag2): thread {sched}; {dropped} rows had no room in its queue (marked lost there)"
        );
    }
    if run.csv_error.is_some() || json_error.is_some() || fjr_failed || mcap_failed || bag_failed {
        ExitCode::FAILURE
    } else if run.end == EndReason::Signal {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    }
}

/// Says what each episode's file of one output holds, or why it failed;
/// whether one did.
fn said<T, E: std::fmt::Display>(
    files: &[Result<(PathBuf, T), E>],
    what: &str,
    holds: impl Fn(&std::path::Path, &T) -> String,
) -> bool {
    files.iter().fold(false, |failed, r| match r {
        Ok((path, t)) => {
            common::say!("logger-proc: {}", holds(path, t));
            failed
        }
        Err(e) => {
            common::say!("logger-proc: error: {what}: {e}");
            true
        }
    })
}

fn say_summary(args: &Args, rep: &LoggerReport) {
    common::say!(
        "logger-proc: {} rows to {} ({} without telemetry); received sensor {} torque {} plant-state {} telemetry {}; missed {} / {} / {} / {}; ended: {}",
        rep.rows_written,
        args.out.display(),
        rep.rows_without_telemetry,
        rep.sensor.received,
        rep.torque.received,
        rep.plant_state.received,
        rep.telemetry.received,
        rep.sensor.missed,
        rep.torque.missed,
        rep.plant_state.missed,
        rep.telemetry.missed,
        rep.end_reason
    );
    let foreign = [&rep.sensor, &rep.torque, &rep.plant_state, &rep.telemetry].map(|s| s.foreign);
    if foreign.iter().any(|&n| n > 0) {
        common::say!(
            "logger-proc: set aside as not the loop's (a publisher not of the plant's or controller's process): sensor {} torque {} plant-state {} telemetry {}",
            foreign[0], foreign[1], foreign[2], foreign[3]
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn end_reasons_are_written_as_before() {
        for (r, s) in [
            (EndReason::End, "end"),
            (EndReason::Duration, "duration"),
            (EndReason::Signal, "signal"),
            (EndReason::LoopGone, "loop-gone"),
        ] {
            assert_eq!(serde_json::to_value(r).unwrap(), s);
            assert_eq!(r.to_string(), s);
        }
    }
}
