//! The per-cycle records as CSV: the plant's trajectory and the
//! controller's telemetry, written and read back exactly.

use std::io::Write;
use std::path::Path;

use flexjoint_wire::msg::{PlantState, Telemetry};

use crate::writer::write_file;

pub const PLANT_CSV_HEADER: &str =
    "seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns";
pub const TELEMETRY_CSV_HEADER: &str =
    "seq,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,yr,u,t_recv_ns,t_send_ns,compute_ns";

/// The plant's record, one line per cycle (`{}` of f64 reads back exactly).
pub fn write_plant_csv(path: &Path, rows: &[PlantState]) -> std::io::Result<()> {
    write_file(path, |f| plant_csv_body(f, rows)).map_err(|(_, e)| e)
}

pub(crate) fn plant_csv_body(f: &mut impl Write, rows: &[PlantState]) -> std::io::Result<()> {
    writeln!(f, "{PLANT_CSV_HEADER}")?;
    for r in rows {
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{},{},{}",
            r.seq,
            r.sim_time,
            r.x[0],
            r.x[1],
            r.x[2],
            r.x[3],
            r.u,
            r.flags,
            r.miss_run,
            r.t_sample_ns,
            r.t_torque_ns
        )?;
    }
    Ok(())
}

pub fn write_telemetry_csv(path: &Path, rows: &[Telemetry]) -> std::io::Result<()> {
    write_file(path, |f| telemetry_csv_body(f, rows)).map_err(|(_, e)| e)
}

pub(crate) fn telemetry_csv_body(f: &mut impl Write, rows: &[Telemetry]) -> std::io::Result<()> {
    writeln!(f, "{TELEMETRY_CSV_HEADER}")?;
    for r in rows {
        let (z, th) = (r.z_hat, r.theta);
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.seq,
            z[0],
            z[1],
            z[2],
            z[3],
            th[0],
            th[1],
            th[2],
            th[3],
            r.eta,
            r.s,
            r.yr,
            r.u,
            r.t_recv_ns,
            r.t_send_ns,
            r.compute_ns
        )?;
    }
    Ok(())
}

/// One parsed CSV line: typed access to its fields by index.
struct Fields<'a> {
    values: Vec<&'a str>,
}

impl Fields<'_> {
    fn f64(&self, j: usize) -> Result<f64, ()> {
        self.values[j].parse().map_err(|_| ())
    }
    fn u64(&self, j: usize) -> Result<u64, ()> {
        self.values[j].parse().map_err(|_| ())
    }
    fn f64x4(&self, j: usize) -> Result<[f64; 4], ()> {
        Ok([
            self.f64(j)?,
            self.f64(j + 1)?,
            self.f64(j + 2)?,
            self.f64(j + 3)?,
        ])
    }
}

/// Reads a CSV written by this module: a header, then lines of `n` fields.
fn read_rows<T>(
    path: &Path,
    n: usize,
    row: impl Fn(&Fields) -> Result<T, ()>,
) -> Result<Vec<T>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let values: Vec<&str> = l.split(',').collect();
            let fields = Fields { values };
            if fields.values.len() == n {
                row(&fields).ok()
            } else {
                None
            }
            .ok_or_else(|| format!("{}: line {} is malformed", path.display(), i + 1))
        })
        .collect()
}

/// Reads back [`write_plant_csv`].
pub fn read_plant_csv(path: &Path) -> Result<Vec<PlantState>, String> {
    read_rows(path, 11, |v| {
        Ok(PlantState {
            seq: v.u64(0)?,
            sim_time: v.f64(1)?,
            x: v.f64x4(2)?,
            u: v.f64(6)?,
            flags: v.u64(7)? as u32,
            miss_run: v.u64(8)? as u32,
            t_sample_ns: v.u64(9)?,
            t_torque_ns: v.u64(10)?,
        })
    })
}

/// Reads back [`write_telemetry_csv`].
pub fn read_telemetry_csv(path: &Path) -> Result<Vec<Telemetry>, String> {
    read_rows(path, 16, |v| {
        Ok(Telemetry {
            seq: v.u64(0)?,
            z_hat: v.f64x4(1)?,
            theta: v.f64x4(5)?,
            eta: v.f64(9)?,
            s: v.f64(10)?,
            yr: v.f64(11)?,
            u: v.f64(12)?,
            t_recv_ns: v.u64(13)?,
            t_send_ns: v.u64(14)?,
            compute_ns: v.u64(15)?,
        })
    })
}
