//! What each loop process reports at the end of a run (its `--out` JSON),
//! and the files it writes beside it. `bench pair` reads these back.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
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
    /// Torque samples received for an earlier cycle (late answers);
    /// `torque_rejections.late`, kept under its first name.
    pub stale_torques: u64,
    /// Torque samples not applied as sent, by kind.
    #[serde(default)]
    pub torque_rejections: crate::guard::TorqueRejections,
    /// Calls into the system allocator between the end of warm-up and the
    /// end of the loop (must be 0).
    pub allocations_in_cycle: u64,
    /// Blocks served by the pre-faulted pool in that time (iceoryx2 0.10's
    /// one shared state per loan: equals `transport_loans_in_cycle`).
    pub pool_allocations_in_cycle: u64,
    /// Samples loaned for publishing in that time.
    pub transport_loans_in_cycle: u64,
    /// The run ended on SIGINT/SIGTERM.
    pub stopped_by_signal: bool,
    /// Trajectory rows not kept because the record was full.
    pub rows_dropped: u64,
    pub rt: Vec<crate::rt::RtStep>,
    /// CPU used from the end of warm-up to the end of the loop.
    #[serde(default)]
    pub cpu: crate::rt::CpuReport,
    /// The watchdog's safe-state counts.
    #[serde(default)]
    pub watchdog: crate::watchdog::WatchdogReport,
    /// The safe torque law.
    #[serde(default)]
    pub safe_torque: String,
    /// Histogram summaries by name (ns).
    pub latency_ns: BTreeMap<String, Summary>,
}

/// The controller process's results.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Sensor samples answered.
    pub answered: u64,
    /// Periods the controller never saw (latest-wins overwrote them, or
    /// before its first / after its last sample); between two samples the
    /// observer coasted over them with the last torque.
    pub gaps: u64,
    /// Sensor samples not used as sent, by kind.
    #[serde(default)]
    pub sensor_rejections: crate::guard::SensorRejections,
    pub allocations_in_cycle: u64,
    pub pool_allocations_in_cycle: u64,
    pub transport_loans_in_cycle: u64,
    pub stopped_by_signal: bool,
    /// Why the run ended: "end" (plant said so), "signal", "plant-gone".
    pub end_reason: String,
    pub rows_dropped: u64,
    pub rt: Vec<crate::rt::RtStep>,
    /// CPU used from the first sample after warm-up to the end of the loop.
    #[serde(default)]
    pub cpu: crate::rt::CpuReport,
    pub latency_ns: BTreeMap<String, Summary>,
}

/// Creates `path` and writes `body` into it through a buffer. The error
/// says whether the file could not be created (nothing was touched) or a
/// write failed after it was (a partial file is left).
fn write_file(
    path: &Path,
    body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), (bool, std::io::Error)> {
    let mut f = BufWriter::new(File::create(path).map_err(|e| (false, e))?);
    body(&mut f).and_then(|_| f.flush()).map_err(|e| (true, e))
}

/// What plant-proc writes into its `--out` folder (and `bench pair` reads back).
pub const PLANT_REPORT: &str = "plant.json";
pub const PLANT_TRAJECTORY: &str = "plant-trajectory.csv";
/// plant-proc's histograms, each in `<name>.hgrm` and under its name in `latency_ns`.
pub const PLANT_HISTOGRAMS: [&str; 4] = [
    "round_trip",
    "plant_to_controller",
    "controller_to_plant",
    "plant_wake_jitter",
];
/// What controller-proc writes into its `--out` folder.
pub const CONTROLLER_REPORT: &str = "controller.json";
pub const CONTROLLER_TELEMETRY: &str = "controller-telemetry.csv";
pub const CONTROLLER_HISTOGRAMS: [&str; 2] = ["compute", "controller_jitter"];

fn files(report: &str, histograms: &[&str], csv: &str) -> Vec<String> {
    std::iter::once(report.to_string())
        .chain(histograms.iter().map(|h| format!("{h}.hgrm")))
        .chain(std::iter::once(csv.to_string()))
        .collect()
}

/// Every file plant-proc writes into `--out`.
pub fn plant_files() -> Vec<String> {
    files(PLANT_REPORT, &PLANT_HISTOGRAMS, PLANT_TRAJECTORY)
}

/// Every file controller-proc writes into `--out`.
pub fn controller_files() -> Vec<String> {
    files(
        CONTROLLER_REPORT,
        &CONTROLLER_HISTOGRAMS,
        CONTROLLER_TELEMETRY,
    )
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    write_file(path, |f| json_body(f, value)).map_err(|(_, e)| e)
}

fn json_body<T: Serialize>(f: &mut impl Write, value: &T) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *f, value)?;
    f.write_all(b"\n")
}

/// Writes `hist` to `dir/<name>.hgrm`.
pub fn write_hgrm(dir: &Path, name: &str, hist: &LatencyHistogram) -> std::io::Result<()> {
    write_file(&dir.join(format!("{name}.hgrm")), |f| hist.write_hgrm(f)).map_err(|(_, e)| e)
}

pub const PLANT_CSV_HEADER: &str =
    "seq,t,q1,q1_dot,q2,q2_dot,u,flags,miss_run,t_sample_ns,t_torque_ns";
pub const TELEMETRY_CSV_HEADER: &str =
    "seq,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,yr,u,t_recv_ns,t_send_ns,compute_ns";

/// The plant's record, one line per cycle (`{}` of f64 reads back exactly).
pub fn write_plant_csv(path: &Path, rows: &[PlantState]) -> std::io::Result<()> {
    write_file(path, |f| plant_csv_body(f, rows)).map_err(|(_, e)| e)
}

fn plant_csv_body(f: &mut impl Write, rows: &[PlantState]) -> std::io::Result<()> {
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

fn telemetry_csv_body(f: &mut impl Write, rows: &[Telemetry]) -> std::io::Result<()> {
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

/// Writes a loop process's results into its `--out` folder one file at a
/// time, going on after a failure (a full disk may still take the small
/// files, so callers write them first: JSON report, histograms, then the big
/// CSV). A file whose write failed half-way is removed: a results file that
/// is there is complete (`bench pair` reads them back). Each failure is kept
/// as `cannot write <path>: <OS error>`.
pub struct ResultsWriter<'a> {
    dir: &'a Path,
    pub failed: Vec<String>,
}

impl<'a> ResultsWriter<'a> {
    pub fn new(dir: &'a Path) -> Self {
        Self {
            dir,
            failed: Vec::new(),
        }
    }

    fn file(&mut self, name: &str, body: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>) {
        let path = self.dir.join(name);
        if let Err((created, e)) = write_file(&path, body) {
            let removed = created && std::fs::remove_file(&path).is_ok();
            self.failed.push(format!(
                "cannot write {}: {e}{}",
                path.display(),
                if removed {
                    " (the incomplete file was removed)"
                } else {
                    ""
                }
            ));
        }
    }

    pub fn json<T: Serialize>(&mut self, name: &str, value: &T) {
        self.file(name, |f| json_body(f, value));
    }

    /// `<name>.hgrm`.
    pub fn hgrm(&mut self, name: &str, hist: &LatencyHistogram) {
        self.file(&format!("{name}.hgrm"), |f| hist.write_hgrm(f));
    }

    pub fn plant_csv(&mut self, name: &str, rows: &[PlantState]) {
        self.file(name, |f| plant_csv_body(f, rows));
    }

    pub fn telemetry_csv(&mut self, name: &str, rows: &[Telemetry]) {
        self.file(name, |f| telemetry_csv_body(f, rows));
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_read_back_exactly() {
        let dir = std::env::temp_dir().join(format!("report-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plant: Vec<PlantState> = (0..5u64)
            .map(|k| PlantState {
                seq: k,
                t_sample_ns: 1_000 + k,
                t_torque_ns: 2_000 + k,
                sim_time: k as f64 * 1e-3,
                x: [0.1 * k as f64, -1.0 / 3.0, 1e-17, f64::MAX],
                u: -2.5 + k as f64,
                flags: 5,
                miss_run: 2,
            })
            .collect();
        let tel: Vec<Telemetry> = (0..5u64)
            .map(|k| Telemetry {
                seq: k,
                z_hat: [1.0 / 7.0; 4],
                theta: [k as f64; 4],
                eta: 0.3,
                compute_ns: 99,
                ..Default::default()
            })
            .collect();
        write_plant_csv(&dir.join("p.csv"), &plant).unwrap();
        write_telemetry_csv(&dir.join("t.csv"), &tel).unwrap();
        assert_eq!(read_plant_csv(&dir.join("p.csv")).unwrap(), plant);
        assert_eq!(read_telemetry_csv(&dir.join("t.csv")).unwrap(), tel);
        std::fs::write(dir.join("bad.csv"), format!("{PLANT_CSV_HEADER}\n1,2,3\n")).unwrap();
        let err = read_plant_csv(&dir.join("bad.csv")).unwrap_err();
        assert!(err.contains("line 2 is malformed"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn results_writer_goes_on_past_a_failure_and_names_each_file() {
        let dir = std::env::temp_dir().join(format!("report-writer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A folder where a file should be: that one fails, the others are written.
        std::fs::create_dir_all(dir.join("b.hgrm")).unwrap();
        let mut w = ResultsWriter::new(&dir);
        w.json("a.json", &ControllerReport::default());
        w.hgrm("b", &LatencyHistogram::new());
        w.plant_csv("c.csv", &[PlantState::default()]);
        assert_eq!(w.failed.len(), 1, "{:?}", w.failed);
        assert!(
            w.failed[0].starts_with(&format!("cannot write {}: ", dir.join("b.hgrm").display())),
            "{:?}",
            w.failed
        );
        assert!(dir.join("a.json").is_file() && dir.join("c.csv").is_file());
        let missing = Path::new("/no/such/dir");
        let mut w = ResultsWriter::new(missing);
        w.json("a.json", &ControllerReport::default());
        w.telemetry_csv("t.csv", &[]);
        assert_eq!(w.failed.len(), 2);
        assert!(w.failed[1].starts_with("cannot write /no/such/dir/t.csv: No such file"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
