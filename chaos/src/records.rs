//! Each life's records read back from its folder: the plant's and the
//! controller's streams, the logger's CSV, and the reports of the lives
//! that ended well (a killed life wrote none; a report there that does not
//! read as its kind is an error that names it, never "no report").

use std::collections::HashMap;
use std::path::Path;

use common::report::logger_csv::LoggerRow;
use common::report::{document, Document, DocumentError};
use flexjoint_runtime::spool::SpoolReader;
use flexjoint_runtime::{ControllerCycle, PlantCycle};

use crate::audit::{ControllerEpisode, End, LoggedRow, LoggerEpisode, PlantEpisode, PlantRow};

/// The report in `path`; none if the life wrote none.
fn report<D: Document>(path: &Path) -> Result<Option<D>, DocumentError> {
    if path.exists() {
        document::read(path).map(Some)
    } else {
        Ok(None)
    }
}

/// A plant life's stream and report from `dir`.
pub fn read_plant(name: &str, dir: &Path, end: End) -> Result<PlantEpisode, DocumentError> {
    let mut ep = PlantEpisode {
        name: name.into(),
        end,
        rows: Vec::new(),
        dropped_before: Vec::new(),
        dropped_at_end: 0,
        whole: false,
        report: report(&dir.join(common::report::PLANT_REPORT))?,
        unreadable: None,
    };
    let path = dir.join(flexjoint_recording::PLANT_SPOOL);
    match SpoolReader::<PlantCycle>::open(&path) {
        Err(e) => ep.unreadable = Some(e.to_string()),
        Ok(mut reader) => {
            for slot in reader.by_ref() {
                match slot {
                    Ok(s) => {
                        let (p, smp) = (s.row.state, s.row.sample);
                        ep.rows.push(PlantRow {
                            seq: p.seq,
                            t_sample_ns: smp.t_sample_ns,
                            flags: p.flags,
                            u: p.u,
                            x: p.x,
                            sim_time: smp.sim_time,
                        });
                        ep.dropped_before.push(s.dropped_before);
                    }
                    Err(e) => {
                        ep.unreadable = Some(e.to_string());
                        break;
                    }
                }
            }
            ep.whole = reader.trailer.is_some();
            ep.dropped_at_end = reader.trailer.map_or(0, |t| t.dropped_at_end);
        }
    }
    Ok(ep)
}

/// A controller life's answers and report from `dir`.
pub fn read_controller(name: &str, dir: &Path) -> Result<ControllerEpisode, DocumentError> {
    let mut ep = ControllerEpisode {
        name: name.into(),
        answers: HashMap::new(),
        span_ns: None,
        complete: false,
        report: report(&dir.join(common::report::CONTROLLER_REPORT))?,
        unreadable: None,
    };
    let path = dir.join(flexjoint_recording::CONTROLLER_SPOOL);
    match SpoolReader::<ControllerCycle>::open(&path) {
        Err(e) => ep.unreadable = Some(e.to_string()),
        Ok(mut reader) => {
            let mut dropped = 0;
            for slot in reader.by_ref() {
                match slot {
                    Ok(s) => {
                        let t = s.row.torque;
                        ep.answers.insert((t.seq, t.t_sample_ns), t.u.to_bits());
                        let span = ep.span_ns.get_or_insert((t.t_sample_ns, t.t_sample_ns));
                        span.1 = span.1.max(t.t_sample_ns);
                        span.0 = span.0.min(t.t_sample_ns);
                        dropped += s.dropped_before;
                    }
                    Err(e) => {
                        ep.unreadable = Some(e.to_string());
                        break;
                    }
                }
            }
            ep.complete = reader.trailer.is_some_and(|t| t.dropped == 0) && dropped == 0;
        }
    }
    Ok(ep)
}

/// A logger life's CSV (whole rows; a torn tail kept apart) and report.
pub fn read_logger(
    name: &str,
    dir: &Path,
    end: End,
    disk_full: bool,
    ended_ns: u64,
) -> Result<LoggerEpisode, DocumentError> {
    let csv = dir.join(common::report::LOGGER_CSV);
    let mut ep = LoggerEpisode {
        name: name.into(),
        end,
        rows: Vec::new(),
        torn_tail: None,
        disk_full,
        ended_ns,
        report: report(&dir.join(common::report::LOGGER_REPORT))?,
        unreadable: None,
    };
    match std::fs::read_to_string(&csv) {
        Err(e) => ep.unreadable = Some(format!("{}: {e}", csv.display())),
        Ok(text) => {
            let (rows, torn) = parse_logger_csv(&text);
            match rows {
                Ok(rows) => ep.rows = rows,
                Err(e) => ep.unreadable = Some(format!("{}: {e}", csv.display())),
            }
            ep.torn_tail = torn;
        }
    }
    Ok(ep)
}

/// The whole rows of a logger CSV, and its torn last line (no newline, or
/// not a whole row) if it has one. A malformed row before the last line
/// is an error naming its line and column: that is no cut, it is a misread.
pub fn parse_logger_csv(text: &str) -> (Result<Vec<LoggedRow>, String>, Option<String>) {
    let mut rows = Vec::new();
    let mut torn = None;
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    for (i, line) in lines.iter().enumerate().skip(1) {
        let last = i + 1 == lines.len();
        let whole = line.ends_with('\n');
        let parsed = LoggerRow::parse(line.trim_end_matches('\n')).map(|r| LoggedRow {
            seq: r.seq,
            t_sample_ns: r.t_sample_ns,
            y: r.y,
            u: r.u,
            flags: r.flags,
        });
        match parsed {
            Ok(r) if whole => rows.push(r),
            _ if last => torn = Some(line.chars().take(60).collect()),
            // Only the last line can lack its newline: this one is no row.
            other => {
                let why = other.err().map_or(String::new(), |e| format!(" ({e})"));
                let line = line.trim_end();
                return (
                    Err(format!("line {}: not a row{why}: '{line}'", i + 1)),
                    None,
                );
            }
        }
    }
    (Ok(rows), torn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_torn_last_row_is_a_cut_and_a_torn_middle_row_a_misread() {
        let head = format!("{}\n", common::report::logger_csv::HEADER);
        let row = |seq: u64| {
            format!(
                "{seq},0,0.5,0,1.5,0,0,0,0,0,0,0,0,0,0,0,0,0,0,4,1,{},0,0,0,0\n",
                1000 + seq
            )
        };
        let text = format!("{head}{}{}{}", row(0), row(1), &row(2)[..9]);
        let (rows, torn) = parse_logger_csv(&text);
        let rows = rows.unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            rows[1],
            LoggedRow {
                seq: 1,
                t_sample_ns: 1001,
                y: 0.5,
                u: 1.5,
                flags: 4
            }
        );
        assert_eq!(torn.as_deref(), Some("2,0,0.5,0"));
        let text = format!("{head}{}{}{}", row(0), &row(1)[..9], "\n");
        let (rows, _) = parse_logger_csv(&format!("{text}{}", row(2)));
        let err = rows.unwrap_err();
        assert!(
            err.contains("line 3: not a row (4 columns, the header has 26)"),
            "{err}"
        );
    }
}
