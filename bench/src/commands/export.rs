//! `bench export RECORDING --mcap FILE --perfetto FILE`: a recording
//! (`bench pair --record`, `logger-proc --record`) in the viewers people
//! already run: MCAP for Foxglove, a Perfetto timeline of both processes
//! (docs/viewers.md). Each file is written under `FILE.partial` and
//! renamed once whole; a recording that is not whole (its writer was
//! killed) or an output that cannot be written is refused by name (exit 2).

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use common::report::Document;
use flexjoint_export::{ExportError, McapCounts, TraceCounts};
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
    /// What the recording's header lacked (no scenario: no yr, …).
    pub notes: Vec<String>,
}
common::report::document!(ExportReport, "bench export --json", 1);

/// One file and what it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Written<C> {
    pub path: PathBuf,
    pub counts: C,
}

pub fn run(args: &ExportArgs) -> Result<(), Failure> {
    if args.mcap.is_none() && args.perfetto.is_none() {
        return Err(Failure::input(
            "bench export",
            "nothing to write: give --mcap FILE, --perfetto FILE or both",
        ));
    }
    let rec = Recording::open(&args.recording).map_err(ExportError::from)?;
    let notes = flexjoint_export::facts_of(&rec)?.notes;
    for n in &notes {
        eprintln!("bench export: note: {n}");
    }
    let mcap = args
        .mcap
        .as_ref()
        .map(|path| {
            let counts = flexjoint_export::to_mcap(&rec, path)?;
            eprintln!(
                "bench export: {}: {} rows as {} sensor, {} torque, {} plant-state, {} telemetry messages and {} incidents",
                path.display(),
                counts.rows,
                counts.sensor,
                counts.torque,
                counts.plant_state,
                counts.telemetry,
                counts.incidents
            );
            Ok::<_, ExportError>(Written {
                path: path.clone(),
                counts,
            })
        })
        .transpose()?;
    let perfetto = args
        .perfetto
        .as_ref()
        .map(|path| {
            let counts = flexjoint_export::to_perfetto(&rec, path)?;
            let misses: u64 = counts.instants.iter().filter(|(k, _)| is_cause(k)).map(|(_, n)| n).sum();
            eprintln!(
                "bench export: {}: {} rows as {} slices, {} instants ({misses} misses by cause) and {} counter values",
                path.display(),
                counts.rows,
                counts.slices.values().sum::<u64>(),
                counts.instants.values().sum::<u64>(),
                counts.counter_values
            );
            Ok::<_, ExportError>(Written {
                path: path.clone(),
                counts,
            })
        })
        .transpose()?;
    if args.json {
        let report = ExportReport {
            schema_version: ExportReport::SCHEMA_VERSION,
            recording: args.recording.clone(),
            rows: rec.trailer.rows,
            lost: rec.trailer.lost,
            mcap,
            perfetto,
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

fn is_cause(name: &str) -> bool {
    name == "unknown" || common::msg::MissCause::ALL.iter().any(|c| c.name() == name)
}
