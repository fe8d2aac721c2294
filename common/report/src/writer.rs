//! Writing results files: whole or not at all, each failure named.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use flexjoint_rt::stats::LatencyHistogram;
use flexjoint_wire::msg::{PlantState, Telemetry};

use crate::file::write_file;
use crate::records::csv_body;

/// Writes `value` as pretty JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> std::io::Result<()> {
    write_file(path, |f| json_body(f, value)).map_err(|(_, e)| e)
}

pub(crate) fn json_body<T: Serialize>(f: &mut impl Write, value: &T) -> std::io::Result<()> {
    serde_json::to_writer_pretty(&mut *f, value)?;
    f.write_all(b"\n")
}

/// Writes `hist` to `dir/<name>.hgrm`.
pub fn write_hgrm(dir: &Path, name: &str, hist: &LatencyHistogram) -> std::io::Result<()> {
    write_file(&dir.join(format!("{name}.hgrm")), |f| hist.write_hgrm(f)).map_err(|(_, e)| e)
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
        self.file(name, |f| csv_body(f, rows));
    }

    pub fn telemetry_csv(&mut self, name: &str, rows: &[Telemetry]) {
        self.file(name, |f| csv_body(f, rows));
    }
}
