//! The logger's CSV (`logger.csv`): its columns, one home for them. One
//! row per plant cycle, the plant's state joined with the controller's
//! telemetry of the same seq. logger-proc writes [`HEADER`]; a reader
//! parses a line into a [`LoggerRow`], or is told which column was wrong.
//!
//! ```
//! use flexjoint_report::logger_csv::{column, LoggerRow, HEADER};
//!
//! assert!(HEADER.starts_with("seq,t,y,yr,u,"));
//! let j = column("t_sample_ns").unwrap();
//! let mut cells = vec!["0"; flexjoint_report::logger_csv::COLUMNS.len()];
//! cells[j] = "1000";
//! let row = LoggerRow::parse(&cells.join(",")).unwrap();
//! assert_eq!(row.t_sample_ns, 1000);
//! cells[j] = "soon";
//! let err = LoggerRow::parse(&cells.join(",")).unwrap_err();
//! assert_eq!(err.to_string(), "column t_sample_ns: 'soon' is not a number");
//! ```

/// The columns, in order.
pub const COLUMNS: [&str; 26] = [
    "seq",
    "t",
    "y",
    "yr",
    "u",
    "q1",
    "q1_dot",
    "q2",
    "q2_dot",
    "z_hat1",
    "z_hat2",
    "z_hat3",
    "z_hat4",
    "theta1",
    "theta2",
    "theta3",
    "theta4",
    "eta",
    "s",
    "flags",
    "miss_run",
    "t_sample_ns",
    "t_recv_ns",
    "t_send_ns",
    "t_torque_ns",
    "compute_ns",
];

/// The header line ([`COLUMNS`] joined by commas, no newline).
pub const HEADER: &str = "seq,t,y,yr,u,q1,q1_dot,q2,q2_dot,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,flags,miss_run,t_sample_ns,t_recv_ns,t_send_ns,t_torque_ns,compute_ns";

/// The index of column `name`.
pub fn column(name: &str) -> Option<usize> {
    COLUMNS.iter().position(|c| *c == name)
}

/// One row. A cycle the controller did not answer has NaN estimates and
/// 0 for the controller's times.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoggerRow {
    pub seq: u64,
    /// The plant's simulated time (s).
    pub t: f64,
    /// The output, q2.
    pub y: f64,
    /// The reference the controller tracked.
    pub yr: f64,
    pub u: f64,
    /// `[q1, q1_dot, q2, q2_dot]`.
    pub x: [f64; 4],
    pub z_hat: [f64; 4],
    pub theta: [f64; 4],
    pub eta: f64,
    pub s: f64,
    pub flags: u32,
    pub miss_run: u32,
    pub t_sample_ns: u64,
    pub t_recv_ns: u64,
    pub t_send_ns: u64,
    pub t_torque_ns: u64,
    pub compute_ns: u64,
}

/// Why a line is no row.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RowError {
    #[error("{found} columns, the header has {}", COLUMNS.len())]
    Columns { found: usize },
    #[error("column {column}: '{text}' is not a number")]
    Cell { column: &'static str, text: String },
}

impl LoggerRow {
    /// One line (without its newline).
    pub fn parse(line: &str) -> Result<Self, RowError> {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != COLUMNS.len() {
            return Err(RowError::Columns { found: cells.len() });
        }
        let cell = |j: usize| Cell(COLUMNS[j], cells[j]);
        let four = |j: usize| -> Result<[f64; 4], RowError> {
            Ok([
                cell(j).f()?,
                cell(j + 1).f()?,
                cell(j + 2).f()?,
                cell(j + 3).f()?,
            ])
        };
        Ok(Self {
            seq: cell(0).n()?,
            t: cell(1).f()?,
            y: cell(2).f()?,
            yr: cell(3).f()?,
            u: cell(4).f()?,
            x: four(5)?,
            z_hat: four(9)?,
            theta: four(13)?,
            eta: cell(17).f()?,
            s: cell(18).f()?,
            flags: cell(19).n()?,
            miss_run: cell(20).n()?,
            t_sample_ns: cell(21).n()?,
            t_recv_ns: cell(22).n()?,
            t_send_ns: cell(23).n()?,
            t_torque_ns: cell(24).n()?,
            compute_ns: cell(25).n()?,
        })
    }
}

/// A cell and its column's name.
struct Cell<'a>(&'static str, &'a str);

impl Cell<'_> {
    fn n<T: std::str::FromStr>(&self) -> Result<T, RowError> {
        self.1.parse().map_err(|_| self.error())
    }
    fn f(&self) -> Result<f64, RowError> {
        self.n()
    }
    fn error(&self) -> RowError {
        RowError::Cell {
            column: self.0,
            text: self.1.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_header_is_the_columns_and_a_row_reads_by_name() {
        assert_eq!(HEADER, COLUMNS.join(","));
        let cells: Vec<String> = (0..COLUMNS.len()).map(|j| j.to_string()).collect();
        let r = LoggerRow::parse(&cells.join(",")).unwrap();
        let by_name = |name: &str| column(name).unwrap() as f64;
        assert_eq!(r.y, by_name("y"));
        assert_eq!(r.u, by_name("u"));
        assert_eq!(r.x[3], by_name("q2_dot"));
        assert_eq!(r.theta[0], by_name("theta1"));
        assert_eq!(f64::from(r.flags), by_name("flags"));
        assert_eq!(r.t_sample_ns as f64, by_name("t_sample_ns"));
        assert_eq!(r.compute_ns as f64, by_name("compute_ns"));
        assert_eq!(
            LoggerRow::parse("1,2,3"),
            Err(RowError::Columns { found: 3 })
        );
        let mut nan = cells.clone();
        nan[column("eta").unwrap()] = "NaN".into();
        assert!(LoggerRow::parse(&nan.join(",")).unwrap().eta.is_nan());
    }
}
