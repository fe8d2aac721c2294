//! The counts of a run: written as JSON (even when the CSV could not be,
//! since that is what they report), summed up on stderr.

use std::process::ExitCode;

use std::path::PathBuf;

use flexjoint_recording::{RecordingError, Trailer};
use serde::Serialize;

use crate::args::Args;
use crate::error::{CsvError, JsonError};

#[derive(Debug, Default, Serialize, Clone, Copy)]
pub struct StreamCount {
    pub received: u64,
    /// Sequence numbers skipped between two received samples: lost to a
    /// full buffer (or never sent, e.g. torques for missed cycles).
    pub missed: u64,
    pub first_seq: Option<u64>,
    pub last_seq: Option<u64>,
}

impl StreamCount {
    pub fn saw(&mut self, seq: u64) {
        self.received += 1;
        if let Some(last) = self.last_seq {
            if seq > last + 1 {
                self.missed += seq - last - 1;
            }
        } else {
            self.first_seq = Some(seq);
        }
        self.last_seq = Some(seq);
    }
}

/// Why the recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EndReason {
    /// The plant's END sample.
    End,
    Duration,
    Signal,
    LoopGone,
}

impl EndReason {
    fn as_str(self) -> &'static str {
        match self {
            Self::End => "end",
            Self::Duration => "duration",
            Self::Signal => "signal",
            Self::LoopGone => "loop-gone",
        }
    }
}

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

/// `<out>.json`.
#[derive(Debug, Serialize)]
struct LoggerReport {
    prefix: String,
    csv: String,
    sensor: StreamCount,
    torque: StreamCount,
    plant_state: StreamCount,
    telemetry: StreamCount,
    rows_written: u64,
    rows_without_telemetry: u64,
    telemetry_unmatched: u64,
    end_reason: EndReason,
    write_error: Option<String>,
}

/// A recording that ran to its end: what it counted and wrote.
pub struct Recorded {
    pub counts: Counts,
    pub end: EndReason,
    pub rows_written: u64,
    pub csv_error: Option<CsvError>,
    /// `--record`: the recording and its counts, or why it failed.
    pub fjr: Option<Result<(PathBuf, Trailer), RecordingError>>,
}

/// Says what was recorded, writes the JSON; the exit code: 1 when a file
/// could not be written, 130 after a signal, else 0.
pub fn finish(args: &Args, run: Recorded) -> ExitCode {
    let c = &run.counts;
    let rep = LoggerReport {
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
    let fjr_failed = match &run.fjr {
        Some(Ok((path, t))) => {
            common::say!(
                "logger-proc: recording {}: seq {}..{}, {} answered, {} lost",
                path.display(),
                t.first_seq,
                t.last_seq().map_or("-".into(), |s| s.to_string()),
                t.answered,
                t.lost
            );
            false
        }
        Some(Err(e)) => {
            common::say!("logger-proc: error: recording: {e}");
            true
        }
        None => false,
    };
    if run.csv_error.is_some() || json_error.is_some() || fjr_failed {
        ExitCode::FAILURE
    } else if run.end == EndReason::Signal {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    }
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
        rep.end_reason.as_str()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_count_counts_the_gaps_between_received_samples() {
        let mut c = StreamCount::default();
        for seq in [3, 4, 7, 8, 10] {
            c.saw(seq);
        }
        assert_eq!((c.received, c.missed), (5, 3));
        assert_eq!((c.first_seq, c.last_seq), (Some(3), Some(10)));
    }

    #[test]
    fn end_reasons_are_written_as_before() {
        for (r, s) in [
            (EndReason::End, "end"),
            (EndReason::Duration, "duration"),
            (EndReason::Signal, "signal"),
            (EndReason::LoopGone, "loop-gone"),
        ] {
            assert_eq!(serde_json::to_value(r).unwrap(), s);
            assert_eq!(r.as_str(), s);
        }
    }
}
