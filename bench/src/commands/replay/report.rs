//! What a replay says and leaves: the recording it read, and with a whole
//! replay the difference table (`differences.csv`, on screen), the JSON
//! (`replay.json`) and the plot (`replay.png`: recorded and replayed u and ẑ).

use std::path::Path;

use flexjoint_launch::replay::{self as library, Outcome, Point, Stats, SIGNALS};
use flexjoint_recording::Recording;
use plotters::prelude::*;

use crate::render::plot;
use crate::Failure;

pub use flexjoint_launch::replay::ReplayJson;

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

/// The files ([`library::write_files`]), then the table on screen and
/// the plot.
pub fn write(dir: &Path, rec: &Recording, changes: &[String], o: &Outcome) -> Result<(), Failure> {
    let Some(stats) = library::write_files(dir, rec, changes, o)? else {
        return Ok(());
    };
    print_table(stats);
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
    let root = crate::render::canvas::canvas(path, (1400, 1300));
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
        let series = |pick: fn(&Point) -> [f64; 5]| {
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
