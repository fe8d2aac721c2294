//! The per-cycle records as CSV: the plant's trajectory and the
//! controller's telemetry, written and read back exactly, and
//! [`RecordWriter`], which logger-proc writes its CSV with too.

use std::fmt::{Display, Write as _};
use std::fs::File;
use std::io::{self, Write};
use std::path::Path;
use std::str::FromStr;

use csv::{ReaderBuilder, StringRecord};
use flexjoint_wire::msg::{PlantState, Telemetry};

use crate::file::write_file;

pub const PLANT_CSV_HEADER: &str =
    "seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns";
pub const TELEMETRY_CSV_HEADER: &str =
    "seq,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,yr,u,t_recv_ns,t_send_ns,compute_ns";

/// A CSV of numbers, one row at a time. Each cell is its value's `{}`: for
/// an f64 the shortest decimal that reads back to the same value, never in
/// exponent form (what the files held before they went through the csv
/// crate). A row takes no allocation once the first has been written.
pub struct RecordWriter<W: Write> {
    csv: csv::Writer<W>,
    cell: String,
}

impl<W: Write> RecordWriter<W> {
    pub fn new(out: W) -> Self {
        Self {
            csv: csv::Writer::from_writer(out),
            cell: String::new(),
        }
    }

    /// The first row: `header`'s comma-separated names.
    pub fn header(&mut self, header: &str) -> io::Result<()> {
        self.csv.write_record(header.split(',')).map_err(into_io)
    }

    /// Writes one row; its values must make as many cells as the header.
    pub fn row(&mut self, values: &[&dyn Cells]) -> io::Result<()> {
        for v in values {
            v.cells(&mut |c| {
                self.cell.clear();
                // Writing into a String cannot fail.
                let _ = write!(self.cell, "{c}");
                self.csv.write_field(&self.cell).map_err(into_io)
            })?;
        }
        self.csv.write_record(None::<&[u8]>).map_err(into_io)
    }

    /// Hands everything written so far to the file (and flushes it).
    pub fn flush(&mut self) -> io::Result<()> {
        self.csv.flush()
    }
}

/// A value of a row: one cell, or an array's, one per element.
pub trait Cells {
    /// Hands each cell to `cell`, in order.
    fn cells(&self, cell: &mut dyn FnMut(&dyn Display) -> io::Result<()>) -> io::Result<()>;
}

macro_rules! one_cell {
    ($($t:ty),*) => {$(
        impl Cells for $t {
            fn cells(&self, cell: &mut dyn FnMut(&dyn Display) -> io::Result<()>) -> io::Result<()> {
                cell(self)
            }
        }
    )*};
}
one_cell!(f64, u64, u32);

impl<T: Cells, const N: usize> Cells for [T; N] {
    fn cells(&self, cell: &mut dyn FnMut(&dyn Display) -> io::Result<()>) -> io::Result<()> {
        self.iter().try_for_each(|v| v.cells(cell))
    }
}

/// The I/O error itself when there is one (its OS message is what callers
/// print); a CSV error otherwise (a row of the wrong length).
fn into_io(e: csv::Error) -> io::Error {
    if e.is_io_error() {
        if let csv::ErrorKind::Io(e) = e.into_kind() {
            return e;
        }
        unreachable!("is_io_error");
    }
    io::Error::other(e)
}

/// A per-cycle record type and its CSV columns.
pub(crate) trait CsvRow {
    const HEADER: &'static str;
    fn write(&self, w: &mut RecordWriter<&mut dyn Write>) -> io::Result<()>;
}

impl CsvRow for PlantState {
    const HEADER: &'static str = PLANT_CSV_HEADER;
    fn write(&self, w: &mut RecordWriter<&mut dyn Write>) -> io::Result<()> {
        let r = self;
        w.row(&[
            &r.seq,
            &r.sim_time,
            &r.x,
            &r.u,
            &r.flags,
            &r.miss_run,
            &r.t_sample_ns,
            &r.t_torque_ns,
        ])
    }
}

impl CsvRow for Telemetry {
    const HEADER: &'static str = TELEMETRY_CSV_HEADER;
    fn write(&self, w: &mut RecordWriter<&mut dyn Write>) -> io::Result<()> {
        let r = self;
        w.row(&[
            &r.seq,
            &r.z_hat,
            &r.theta,
            &r.eta,
            &r.s,
            &r.yr,
            &r.u,
            &r.t_recv_ns,
            &r.t_send_ns,
            &r.compute_ns,
        ])
    }
}

/// A header line, then one line per row.
pub(crate) fn csv_body<T: CsvRow>(f: &mut dyn Write, rows: &[T]) -> io::Result<()> {
    let mut w = RecordWriter::new(f);
    w.header(T::HEADER)?;
    for r in rows {
        r.write(&mut w)?;
    }
    w.flush()
}

/// The plant's record, one line per cycle.
pub fn write_plant_csv(path: &Path, rows: &[PlantState]) -> io::Result<()> {
    write_file(path, |f| csv_body(f, rows)).map_err(|(_, e)| e)
}

/// The controller's telemetry, one line per answered sample.
pub fn write_telemetry_csv(path: &Path, rows: &[Telemetry]) -> io::Result<()> {
    write_file(path, |f| csv_body(f, rows)).map_err(|(_, e)| e)
}

/// A joined trajectory (`bench sim`'s CSV, `bench pair`'s trajectory.csv),
/// one line per period in [`flexjoint_control::sim::CSV_HEADER`]'s columns;
/// `{}` of an f64 is the shortest text that reads back to the same value.
pub fn write_trajectory_csv(path: &Path, rows: &[flexjoint_control::sim::Row]) -> io::Result<()> {
    let file = File::create(path)?;
    let mut w = csv::Writer::from_writer(io::BufWriter::new(file));
    w.write_record(flexjoint_control::sim::CSV_HEADER)?;
    for r in rows {
        w.write_record(r.csv_values().iter().map(f64::to_string))?;
    }
    w.flush()
}

/// One row read back: its fields parsed by index.
struct Fields<'a>(&'a StringRecord);

impl Fields<'_> {
    fn get<T: FromStr>(&self, j: usize) -> Option<T> {
        self.0.get(j)?.parse().ok()
    }
    fn f64x4(&self, j: usize) -> Option<[f64; 4]> {
        Some([
            self.get(j)?,
            self.get(j + 1)?,
            self.get(j + 2)?,
            self.get(j + 3)?,
        ])
    }
}

/// A CSV of this module's that could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum RecordsError {
    #[error("{}: {source}", path.display())]
    Open {
        path: std::path::PathBuf,
        #[source]
        source: io::Error,
    },
    /// A row of another length, or a cell that does not parse.
    #[error("{}: line {line} is malformed", path.display())]
    Malformed { path: std::path::PathBuf, line: u64 },
    #[error("{}: {source}", path.display())]
    Csv {
        path: std::path::PathBuf,
        #[source]
        source: csv::Error,
    },
}

/// Reads a CSV written by this module: a header, then rows of `n` cells.
/// A row that is not (or cannot be parsed) is an error naming its line.
fn read_rows<T>(
    path: &Path,
    n: usize,
    row: impl Fn(&Fields) -> Option<T>,
) -> Result<Vec<T>, RecordsError> {
    let file = File::open(path).map_err(|source| RecordsError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let malformed = |line: u64| RecordsError::Malformed {
        path: path.to_path_buf(),
        line,
    };
    let mut csv = ReaderBuilder::new().flexible(true).from_reader(file);
    let mut record = StringRecord::new();
    let mut rows = Vec::new();
    loop {
        match csv.read_record(&mut record) {
            Ok(false) => return Ok(rows),
            Ok(true) => {
                let line = record.position().map_or(0, |p| p.line());
                let parsed = (record.len() == n).then(|| row(&Fields(&record)));
                rows.push(parsed.flatten().ok_or_else(|| malformed(line))?);
            }
            Err(e) => {
                return Err(match e.position() {
                    Some(p) => malformed(p.line()),
                    None => RecordsError::Csv {
                        path: path.to_path_buf(),
                        source: e,
                    },
                })
            }
        }
    }
}

/// Reads back [`write_plant_csv`].
pub fn read_plant_csv(path: &Path) -> Result<Vec<PlantState>, RecordsError> {
    read_rows(path, 11, |c| {
        Some(PlantState {
            seq: c.get(0)?,
            sim_time: c.get(1)?,
            x: c.f64x4(2)?,
            u: c.get(6)?,
            flags: c.get(7)?,
            miss_run: c.get(8)?,
            t_sample_ns: c.get(9)?,
            t_torque_ns: c.get(10)?,
        })
    })
}

/// Reads back [`write_telemetry_csv`].
pub fn read_telemetry_csv(path: &Path) -> Result<Vec<Telemetry>, RecordsError> {
    read_rows(path, 16, |c| {
        Some(Telemetry {
            seq: c.get(0)?,
            z_hat: c.f64x4(1)?,
            theta: c.f64x4(5)?,
            eta: c.get(9)?,
            s: c.get(10)?,
            yr: c.get(11)?,
            u: c.get(12)?,
            t_recv_ns: c.get(13)?,
            t_send_ns: c.get(14)?,
            compute_ns: c.get(15)?,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_the_values_display_never_an_exponent() {
        let mut w = RecordWriter::new(Vec::new());
        w.header("a,b,c,d").unwrap();
        w.row(&[&1u64, &[1e-17, 1.0], &f64::NAN]).unwrap();
        w.flush().unwrap();
        let text = String::from_utf8(w.csv.into_inner().unwrap()).unwrap();
        assert_eq!(text, "a,b,c,d\n1,0.00000000000000001,1,NaN\n");
        let mut w = RecordWriter::new(Vec::new());
        w.header("a,b").unwrap();
        assert!(w.row(&[&1u64]).is_err(), "a row shorter than the header");
    }
}
