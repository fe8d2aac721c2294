//! Typed results of the loop processes ([`process`]), the names of their
//! files ([`files`]), their per-cycle records ([`records`]) and how they are
//! written ([`writer`]). `bench pair` reads them back with the same types.

pub mod accounting;
pub mod document;
mod file;
pub mod files;
pub mod join;
pub mod lines;
pub mod logger_csv;
pub mod process;
pub mod records;
pub mod summary;
pub mod verdict;
pub mod writer;

pub use document::{Document, DocumentError};
pub use files::*;
pub use process::{
    BlackboxDump, BlackboxReport, ControllerReport, EndReason, LoggerEnd, LoggerReport,
    PlantReport, PortFailures, StreamCount,
};
pub use records::{
    read_plant_csv, read_telemetry_csv, write_plant_csv, write_telemetry_csv, write_trajectory_csv,
    Cells, RecordWriter, RecordsError, PLANT_CSV_HEADER, TELEMETRY_CSV_HEADER,
};
pub use summary::{write_whole, PairSummary};
pub use verdict::Verdict;
pub use writer::{write_hgrm, write_json, ResultsWriter};

#[cfg(test)]
mod tests {
    use super::*;
    use flexjoint_rt::stats::LatencyHistogram;
    use flexjoint_wire::msg::{PlantState, Telemetry};
    use std::path::Path;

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
        assert!(
            matches!(err, RecordsError::Malformed { line: 2, .. }),
            "{err}"
        );
        assert!(
            err.to_string().ends_with("bad.csv: line 2 is malformed"),
            "{err}"
        );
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
