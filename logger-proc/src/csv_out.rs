//! The logger's CSV: one row per cycle, plant-state joined with telemetry.

use std::fs::File;
use std::path::{Path, PathBuf};

use common::msg::{PlantState, Telemetry};
use common::report::logger_csv::HEADER;
use common::report::RecordWriter;

use crate::error::CsvError;

/// After its first write error it writes nothing more and keeps the error:
/// the counts are still written, and say so.
pub struct LoggerCsv {
    path: PathBuf,
    out: RecordWriter<File>,
    pub rows_written: u64,
    error: Option<std::io::Error>,
}

impl LoggerCsv {
    /// Creates the file (before anything is subscribed to: an unwritable
    /// one is refused up front) and starts it with the header.
    pub fn create(path: &Path) -> Result<Self, CsvError> {
        let file = File::create(path).map_err(|source| CsvError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mut out = RecordWriter::new(file);
        let error = out.header(HEADER).err();
        Ok(Self {
            path: path.to_path_buf(),
            out,
            rows_written: 0,
            error,
        })
    }

    /// One row; without telemetry its estimates are NaN and its times 0.
    pub fn write(&mut self, p: &PlantState, t: Option<&Telemetry>) {
        if self.error.is_some() {
            return;
        }
        let nan = f64::NAN;
        let tel = |f: fn(&Telemetry) -> f64| t.map_or(nan, f);
        let ns = |f: fn(&Telemetry) -> u64| t.map_or(0, f);
        let z = t.map_or([nan; 4], |t| t.z_hat);
        let th = t.map_or([nan; 4], |t| t.theta);
        let row = self.out.row(&[
            &p.seq,
            &p.sim_time,
            &p.x[2],
            &tel(|t| t.yr),
            &p.u,
            &p.x,
            &z,
            &th,
            &tel(|t| t.eta),
            &tel(|t| t.s),
            &p.flags,
            &p.miss_run,
            &p.t_sample_ns,
            &ns(|t| t.t_recv_ns),
            &ns(|t| t.t_send_ns),
            &p.t_torque_ns,
            &ns(|t| t.compute_ns),
        ]);
        match row {
            Ok(()) => self.rows_written += 1,
            Err(e) => self.error = Some(e),
        }
    }

    /// Hands the rows written so far to the file (unless it failed before).
    pub fn flush(&mut self) {
        if self.error.is_none() {
            self.error = self.out.flush().err();
        }
    }

    /// Flushes what is left; the first error, if any.
    pub fn finish(mut self) -> (u64, Option<CsvError>) {
        self.flush();
        let error = self.error.map(|source| CsvError::Write {
            path: self.path,
            source,
        });
        (self.rows_written, error)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cycle's plant state and its telemetry, every field its own value.
    fn cycle() -> (PlantState, Telemetry) {
        let p = PlantState {
            seq: 7,
            sim_time: 0.007,
            x: [1.0 / 3.0, -1e-17, f64::MAX, 2.5],
            u: -0.1,
            flags: 5,
            miss_run: 1,
            t_sample_ns: 11,
            t_torque_ns: 12,
        };
        let t = Telemetry {
            seq: 7,
            z_hat: [0.1, 0.2, 0.3, 1.0 / 7.0],
            theta: [4.0; 4],
            eta: 0.3,
            s: -2.0,
            yr: 1.25,
            t_recv_ns: 21,
            t_send_ns: 22,
            compute_ns: 23,
            ..Default::default()
        };
        (p, t)
    }

    #[test]
    fn rows_read_back_exactly_and_nan_without_telemetry() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.csv");
        let (p, t) = cycle();
        let mut csv = LoggerCsv::create(&path).unwrap();
        csv.write(&p, Some(&t));
        csv.write(&PlantState { seq: 8, ..p }, None);
        let (rows, error) = csv.finish();
        assert_eq!((rows, error.is_none()), (2, true));

        let mut r = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header.join(","), HEADER);
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        let cell = |row: usize, name: &str| -> f64 {
            let j = header.iter().position(|h| h == name).unwrap();
            rows[row][j].parse().unwrap()
        };
        for (name, v) in [
            ("t", p.sim_time),
            ("y", p.x[2]),
            ("q1", p.x[0]),
            ("q1_dot", p.x[1]),
            ("q2", p.x[2]),
            ("u", p.u),
            ("z_hat4", t.z_hat[3]),
            ("yr", t.yr),
            ("eta", t.eta),
            ("compute_ns", 23.0),
        ] {
            assert_eq!(cell(0, name), v, "{name}");
        }
        for name in ["yr", "z_hat1", "theta4", "eta", "s"] {
            assert!(cell(1, name).is_nan(), "{name}");
        }
        assert_eq!((cell(1, "seq"), cell(1, "t_send_ns")), (8.0, 0.0));
    }

    #[test]
    fn every_line_reads_back_through_the_report_crates_row() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("l.csv");
        let (p, t) = cycle();
        let mut csv = LoggerCsv::create(&path).unwrap();
        csv.write(&p, Some(&t));
        csv.write(&PlantState { seq: 8, ..p }, None);
        assert!(csv.finish().1.is_none());

        // The report crate's definition reads every line back as written.
        use common::report::logger_csv::{LoggerRow, COLUMNS};
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], COLUMNS.join(","));
        let row = LoggerRow::parse(lines[1]).unwrap();
        let want = LoggerRow {
            seq: 7,
            t: p.sim_time,
            y: p.x[2],
            yr: t.yr,
            u: p.u,
            x: p.x,
            z_hat: t.z_hat,
            theta: t.theta,
            eta: t.eta,
            s: t.s,
            flags: p.flags,
            miss_run: p.miss_run,
            t_sample_ns: p.t_sample_ns,
            t_recv_ns: t.t_recv_ns,
            t_send_ns: t.t_send_ns,
            t_torque_ns: p.t_torque_ns,
            compute_ns: t.compute_ns,
        };
        assert_eq!(row, want);
        let untold = LoggerRow::parse(lines[2]).unwrap();
        assert_eq!((untold.seq, untold.t_recv_ns), (8, 0));
        assert!(untold.z_hat.iter().all(|z| z.is_nan()));
    }
}
