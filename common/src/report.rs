//! What each loop process reports at the end of a run (its `--out` JSON),
//! and the files it writes beside it. `bench pair` reads these back.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::msg::{PlantState, Telemetry};
use crate::stats::{LatencyHistogram, Summary};

/// The plant process's results.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PlantReport {
    pub rate_hz: f64,
    /// Cycles run, warm-up included.
    pub cycles: u64,
    pub warmup_cycles: u64,
    pub budget_ns: u64,
    pub wait: String,
    /// Cycles without a valid torque by the deadline (after warm-up).
    pub deadline_misses: u64,
    /// Misses during warm-up (not in the statistics).
    pub warmup_misses: u64,
    /// Longest run of consecutive misses.
    pub longest_miss_run: u64,
    /// Torque samples received for another cycle (late answers).
    pub stale_torques: u64,
    /// Heap allocations between the end of warm-up and the end of the loop.
    pub allocations_in_cycle: u64,
    /// Loans made in that time: iceoryx2 0.10 allocates once per loan, so
    /// `allocations_in_cycle - transport_loans_in_cycle` is this process's own.
    pub transport_loans_in_cycle: u64,
    /// The run ended on SIGINT/SIGTERM.
    pub stopped_by_signal: bool,
    /// Trajectory rows not kept because the record was full.
    pub rows_dropped: u64,
    pub rt: Vec<crate::rt::RtStep>,
    /// Histogram summaries by name (ns).
    pub latency_ns: BTreeMap<String, Summary>,
}

/// The controller process's results.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Sensor samples answered.
    pub answered: u64,
    /// Periods the controller never saw (latest-wins overwrote them); the
    /// observer coasted over them with the last torque.
    pub gaps: u64,
    pub allocations_in_cycle: u64,
    pub transport_loans_in_cycle: u64,
    pub stopped_by_signal: bool,
    /// Why the run ended: "end" (plant said so), "signal", "plant-gone".
    pub end_reason: String,
    pub rows_dropped: u64,
    pub rt: Vec<crate::rt::RtStep>,
    pub latency_ns: BTreeMap<String, Summary>,
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    serde_json::to_writer_pretty(&mut f, value)?;
    f.write_all(b"\n")?;
    f.flush()
}

/// Writes `hist` to `dir/<name>.hgrm`.
pub fn write_hgrm(dir: &Path, name: &str, hist: &LatencyHistogram) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(dir.join(format!("{name}.hgrm")))?);
    hist.write_hgrm(&mut f)?;
    f.flush()
}

pub const PLANT_CSV_HEADER: &str =
    "seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns";
pub const TELEMETRY_CSV_HEADER: &str =
    "seq,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,yr,u,t_recv_ns,t_send_ns,compute_ns";

/// The plant's record, one line per cycle (`{}` of f64 reads back exactly).
pub fn write_plant_csv(path: &Path, rows: &[PlantState]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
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
    f.flush()
}

pub fn write_telemetry_csv(path: &Path, rows: &[Telemetry]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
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
    f.flush()
}

fn parse_fields(line: &str, n: usize) -> Option<Vec<&str>> {
    let v: Vec<&str> = line.split(',').collect();
    (v.len() == n).then_some(v)
}

/// Reads back [`write_plant_csv`].
pub fn read_plant_csv(path: &Path) -> Result<Vec<PlantState>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |i: usize| format!("{}: line {} is malformed", path.display(), i + 1);
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let v = parse_fields(l, 11).ok_or_else(|| bad(i))?;
            let f = |j: usize| v[j].parse::<f64>().map_err(|_| bad(i));
            let n = |j: usize| v[j].parse::<u64>().map_err(|_| bad(i));
            Ok(PlantState {
                seq: n(0)?,
                sim_time: f(1)?,
                x: [f(2)?, f(3)?, f(4)?, f(5)?],
                u: f(6)?,
                flags: n(7)? as u32,
                miss_run: n(8)? as u32,
                t_sample_ns: n(9)?,
                t_torque_ns: n(10)?,
            })
        })
        .collect()
}

/// Reads back [`write_telemetry_csv`].
pub fn read_telemetry_csv(path: &Path) -> Result<Vec<Telemetry>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |i: usize| format!("{}: line {} is malformed", path.display(), i + 1);
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            let v = parse_fields(l, 16).ok_or_else(|| bad(i))?;
            let f = |j: usize| v[j].parse::<f64>().map_err(|_| bad(i));
            let n = |j: usize| v[j].parse::<u64>().map_err(|_| bad(i));
            Ok(Telemetry {
                seq: n(0)?,
                z_hat: [f(1)?, f(2)?, f(3)?, f(4)?],
                theta: [f(5)?, f(6)?, f(7)?, f(8)?],
                eta: f(9)?,
                s: f(10)?,
                yr: f(11)?,
                u: f(12)?,
                t_recv_ns: n(13)?,
                t_send_ns: n(14)?,
                compute_ns: n(15)?,
            })
        })
        .collect()
}
