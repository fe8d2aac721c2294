//! What a whole replay leaves: the difference table (`differences.csv`)
//! and its JSON (`replay.json`).

use std::borrow::Cow;
use std::path::Path;

use common::report::Document;
use flexjoint_recording::Recording;
use serde::{Deserialize, Serialize};

use super::compare::{Divergence, Outcome, SignalStats, Stats, SIGNALS};
use super::ReplayError;

pub const DIFFERENCES: &str = "differences.csv";
pub const REPLAY_JSON: &str = "replay.json";

/// replay.json: what was compared, the first divergence, each signal's.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplayJson {
    pub schema_version: u32,
    pub recording: String,
    pub changes: Vec<String>,
    pub identical: bool,
    pub compared: u64,
    pub skipped_as_live: u64,
    pub stopped_at_lost_seq: Option<u64>,
    pub first_divergence: Option<Divergence>,
    pub cycles_per_s: f64,
    pub signals: Vec<(Cow<'static, str>, SignalStats)>,
}

common::report::document!(ReplayJson, "bench replay's replay.json", 1);

/// Writes [`DIFFERENCES`] and [`REPLAY_JSON`] into `dir` for a whole
/// replay (one with [`Outcome::stats`]); returns its statistics.
pub fn write_files<'o>(
    dir: &Path,
    rec: &Recording,
    changes: &[String],
    o: &'o Outcome,
) -> Result<Option<&'o Stats>, ReplayError> {
    let Some(stats) = &o.stats else {
        return Ok(None);
    };
    let csv = dir.join(DIFFERENCES);
    let mut text = String::from("signal,max_abs,rms,at_seq,differing\n");
    for (name, s) in SIGNALS.iter().zip(&stats.signals) {
        text.push_str(&format!(
            "{name},{:e},{:e},{},{}\n",
            s.max_abs,
            s.rms,
            s.at_seq.map_or(String::new(), |q| q.to_string()),
            s.differing
        ));
    }
    std::fs::write(&csv, text).map_err(ReplayError::io("write", &csv))?;
    let json = ReplayJson {
        schema_version: ReplayJson::SCHEMA_VERSION,
        recording: rec.path.display().to_string(),
        changes: changes.to_vec(),
        identical: o.first.is_none(),
        compared: o.compared,
        skipped_as_live: o.skipped,
        stopped_at_lost_seq: o.stopped_at,
        first_divergence: o.first.clone(),
        cycles_per_s: o.cycles_per_s(),
        signals: SIGNALS
            .iter()
            .map(|s| Cow::Borrowed(*s))
            .zip(stats.signals)
            .collect(),
    };
    let path = dir.join(REPLAY_JSON);
    common::report::write_json(&path, &json).map_err(ReplayError::io("write", &path))?;
    Ok(Some(stats))
}
