//! What a replay says and leaves: the recording it read, and with a whole
//! replay the difference table (`differences.csv`, on screen), the JSON
//! (`replay.json`) and the plot (`replay.png`: recorded and replayed u and ẑ).

use std::borrow::Cow;
use std::path::Path;

use common::report::Document;
use flexjoint_recording::Recording;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::compare::{Divergence, Outcome, SignalStats, Stats, SIGNALS};
use crate::render::{output, plot};
use crate::Failure;

pub const DIFFERENCES: &str = "differences.csv";
pub const REPLAY_JSON: &str = "replay.json";
pub const REPLAY_PLOT: &str = "replay.png";

/// One line about the recording, and what the replay changes, on stderr.
pub fn say_recording(rec: &Recording, changes: &[String], offline: bool) {
    let (m, t) = (&rec.meta, &rec.trailer);
    eprintln!(
        "bench replay: {} from {} at {} ({} Hz, prefix {}, build {} {}): seq {}..{}, {} answered, {} lost",
        rec.path.display(),
        m.source,
        m.started_utc,
        m.rate_hz,
        m.prefix,
        m.version,
        m.git_commit.as_deref().unwrap_or("(commit unknown)"),
        t.first_seq,
        t.last_seq().map_or("-".into(), |s| s.to_string()),
        t.answered,
        t.lost,
    );
    for note in &m.notes {
        eprintln!("bench replay: recorder's note: {note}");
    }
    eprintln!(
        "bench replay: replaying to {}{}",
        if offline {
            "the controller's step() in this process"
        } else {
            "a controller-proc on a private prefix, in lockstep"
        },
        if changes.is_empty() {
            String::new()
        } else {
            format!(", changed: {}", changes.join(", "))
        }
    );
}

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

/// The table on screen, then the files.
pub fn write(dir: &Path, rec: &Recording, changes: &[String], o: &Outcome) -> Result<(), Failure> {
    let Some(stats) = &o.stats else {
        return Ok(());
    };
    print_table(stats);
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
    std::fs::write(&csv, text).map_err(|e| Failure::io("write", &csv, e))?;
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
    output::write_json(&dir.join(REPLAY_JSON), &json)?;
    let plot = dir.join(REPLAY_PLOT);
    draw(&plot, stats, changes).map_err(Failure::draw(&plot))?;
    println!("  table, plot and JSON in {}", dir.display());
    Ok(())
}

fn print_table(stats: &Stats) {
    println!(
        "  {:<9}{:>14}{:>14}{:>10}{:>11}",
        "signal", "max |Δ|", "RMS Δ", "at seq", "differing"
    );
    for (name, s) in SIGNALS.iter().zip(&stats.signals) {
        println!(
            "  {:<9}{:>14.4e}{:>14.4e}{:>10}{:>11}",
            name,
            s.max_abs,
            s.rms,
            s.at_seq.map_or("-".into(), |q| q.to_string()),
            s.differing
        );
    }
}

/// Five panels: u and ẑ1..ẑ4, recorded against replayed.
fn draw(path: &Path, stats: &Stats, changes: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::new(path, (1400, 1300)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(36);
    let title = if changes.is_empty() {
        "recorded and replayed".to_string()
    } else {
        format!("recorded and replayed with {}", changes.join(", "))
    };
    head.titled(&title, ("sans-serif", 20))?;
    let (top, rest) = body.split_vertically(420);
    let panels = rest.split_evenly((2, 2));
    let areas = std::iter::once(&top).chain(panels.iter());
    let names = ["torque u (N·m)", "ẑ1", "ẑ2", "ẑ3", "ẑ4"];
    for (i, area) in areas.enumerate() {
        let series = |pick: fn(&super::compare::Point) -> [f64; 5]| {
            stats
                .points
                .iter()
                .map(|p| (p.t, pick(p)[i]))
                .collect::<Vec<_>>()
        };
        plot::panel(
            area,
            names[i],
            "",
            vec![
                ("recorded", series(|p| p.recorded), plot::COLORS[0]),
                ("replayed", series(|p| p.replayed), plot::COLORS[1]),
            ],
            false,
        )?;
    }
    root.present()?;
    Ok(())
}
