//! `bench export RECORDING --mcap FILE --perfetto FILE --rosbag2 DIR`: a
//! recording (`bench pair --record`, `logger-proc --record`) in the
//! viewers and tools people already run: MCAP for Foxglove, a Perfetto
//! timeline of both processes, a ROS 2 bag (docs/viewers.md). Each is
//! written under `FILE.partial` and renamed once whole; a recording that
//! is not whole (its writer was killed) or an output that cannot be
//! written is refused by name (exit 2).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use common::report::Document;
use flexjoint_export::{BagCounts, ExportError, McapCounts, TraceCounts};
use flexjoint_recording::Recording;

use crate::Failure;

#[derive(clap::Args)]
pub struct ExportArgs {
    /// The recording: `<out>/recording.fjr` of `bench pair --record`, or
    /// the file of `logger-proc --record`.
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// Write MCAP here: sensor, torque, plant-state, telemetry and the
    /// incidents, one channel each (Foxglove opens it; docs/foxglove/ has a layout).
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Write a Perfetto trace here: both processes on one timeline, every
    /// miss named by its cause (ui.perfetto.dev opens it).
    #[arg(long, value_name = "FILE")]
    pub perfetto: Option<PathBuf>,
    /// Write a ROS 2 bag into the folder DIR (new, or empty): rosbag2's MCAP
    /// storage and its metadata.yaml, standard messages under /flexjoint
    /// (`ros2 bag play` and PlotJuggler read it; docs/viewers.md).
    #[arg(long, value_name = "DIR")]
    pub rosbag2: Option<PathBuf>,
    /// Print what was written as JSON (an export report) on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `bench export --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExportReport {
    pub schema_version: u32,
    pub recording: PathBuf,
    /// The recording's rows, and those marked lost.
    pub rows: u64,
    pub lost: u64,
    pub mcap: Option<Written<McapCounts>>,
    pub perfetto: Option<Written<TraceCounts>>,
    pub rosbag2: Option<Written<BagCounts>>,
    /// What the recording's header lacked (no scenario: no yr, …).
    pub notes: Vec<String>,
}
common::report::document!(ExportReport, "bench export --json", 2);

/// One file and what it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Written<C> {
    pub path: PathBuf,
    pub counts: C,
}

pub fn run(args: &ExportArgs) -> Result<(), Failure> {
    if args.mcap.is_none() && args.perfetto.is_none() && args.rosbag2.is_none() {
        return Err(Failure::input(
            "bench export",
            "nothing to write: give --mcap FILE, --perfetto FILE, --rosbag2 DIR or more",
        ));
    }
    let rec = Recording::open(&args.recording).map_err(ExportError::from)?;
    let notes = flexjoint_export::facts_of(&rec)?.notes;
    for n in &notes {
        eprintln!("bench export: note: {n}");
    }
    let mcap = written(
        args.mcap.as_ref(),
        |p| flexjoint_export::to_mcap(&rec, p),
        |c| {
            format!(
            "{} rows as {} sensor, {} torque, {} plant-state, {} telemetry messages and {} incidents",
            c.rows, c.sensor, c.torque, c.plant_state, c.telemetry, c.incidents
        )
        },
    )?;
    let perfetto = written(
        args.perfetto.as_ref(),
        |p| flexjoint_export::to_perfetto(&rec, p),
        |c| {
            let misses: u64 = c
                .instants
                .iter()
                .filter(|(k, _)| is_cause(k))
                .map(|(_, n)| n)
                .sum();
            format!(
            "{} rows as {} slices, {} instants ({misses} misses by cause) and {} counter values",
            c.rows,
            c.slices.values().sum::<u64>(),
            c.instants.values().sum::<u64>(),
            c.counter_values
        )
        },
    )?;
    let rosbag2 = written(
        args.rosbag2.as_ref(),
        |p| flexjoint_export::to_rosbag2(&rec, p),
        |c| {
            format!(
                "{} rows as {} messages on {} topics (rosbag2, metadata.yaml version {})",
                c.rows,
                c.messages.values().sum::<u64>(),
                c.messages.values().filter(|n| **n > 0).count(),
                flexjoint_export::rosbag2::metadata::VERSION
            )
        },
    )?;
    if args.json {
        let report = ExportReport {
            schema_version: ExportReport::SCHEMA_VERSION,
            recording: args.recording.clone(),
            rows: rec.trailer.rows,
            lost: rec.trailer.lost,
            mcap,
            perfetto,
            rosbag2,
            notes,
        };
        let json = serde_json::to_string_pretty(&report).map_err(|source| Failure::Json {
            what: "the export report",
            source,
        })?;
        println!("{json}");
    }
    Ok(())
}

/// One output, if asked for: written by `write`, said by `holds`.
fn written<C>(
    path: Option<&PathBuf>,
    write: impl FnOnce(&std::path::Path) -> Result<C, ExportError>,
    holds: impl FnOnce(&C) -> String,
) -> Result<Option<Written<C>>, ExportError> {
    path.map(|path| {
        let counts = write(path)?;
        eprintln!("bench export: {}: {}", path.display(), holds(&counts));
        Ok(Written {
            path: path.clone(),
            counts,
        })
    })
    .transpose()
}

fn is_cause(name: &str) -> bool {
    name == "unknown" || common::msg::MissCause::ALL.iter().any(|c| c.name() == name)
}
