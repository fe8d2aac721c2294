//! A Perfetto timeline of both processes from a recording: a track for
//! the plant and one for the controller, per cycle a slice for the
//! plant's wake-up (t_k → t_sample), the sensor leg (t_sample → t_recv)
//! and the compute (t_recv → t_send) on the controller's track, and the
//! torque leg (t_send → t_torque) back on the plant's, at their
//! CLOCK_MONOTONIC times; an instant for every miss named by its cause,
//! and for the safe state's entries and exits, lost seqs and the
//! episode's ends; counter tracks for y, yr, u, θ1 and η. The Perfetto UI
//! (ui.perfetto.dev) opens the file as it is.
//!
//! The file is a `perfetto.protos.Trace` streamed packet by packet
//! (field 1, length-delimited), so a long recording never sits in memory.

pub mod proto;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use prost::Message;
use serde::{Deserialize, Serialize};

use flexjoint_recording::{parts, Row};

use crate::cycle::{Incident, Stages};
use crate::facts::Facts;
use crate::walk::Walk;
use crate::ExportError;
use proto::{
    CounterDescriptor, DebugAnnotation, ProcessDescriptor, ThreadDescriptor, TracePacket,
    TrackDescriptor, TrackEvent,
};

/// The tracks, by uuid.
pub mod track {
    pub const PLANT: u64 = 1;
    pub const PLANT_CYCLE: u64 = 2;
    pub const CONTROLLER: u64 = 3;
    pub const CONTROLLER_CYCLE: u64 = 4;
    pub const Y: u64 = 10;
    pub const YR: u64 = 11;
    pub const U: u64 = 12;
    pub const THETA1: u64 = 13;
    pub const ETA: u64 = 14;
}

/// The slices' names.
pub const WAKE: &str = "wake";
pub const SENSOR_LEG: &str = "sensor leg";
pub const COMPUTE: &str = "compute";
pub const TORQUE_LEG: &str = "torque leg";

/// Perfetto's pids for the two processes: the recording does not hold
/// the real ones, and these keep the plant above the controller.
const PLANT_PID: i32 = 1;
const CONTROLLER_PID: i32 = 2;
const SEQUENCE: u32 = 1;

/// What a trace holds.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TraceCounts {
    pub rows: u64,
    /// Slices by name.
    pub slices: BTreeMap<String, u64>,
    /// Instants by name (a miss's is its cause).
    pub instants: BTreeMap<String, u64>,
    /// Counter values written.
    pub counter_values: u64,
}

/// A trace being written.
pub struct TraceOut {
    out: BufWriter<File>,
    path: PathBuf,
    walk: Walk,
    counts: TraceCounts,
    first: bool,
}

impl TraceOut {
    /// Creates `path` (replacing one that exists) and describes the tracks.
    pub fn create(path: &Path, facts: Facts) -> Result<Self, ExportError> {
        let file = File::create(path).map_err(|source| ExportError::Output {
            path: path.to_path_buf(),
            source,
        })?;
        let mut t = Self {
            out: BufWriter::with_capacity(1 << 20, file),
            path: path.to_path_buf(),
            walk: Walk::new(facts),
            counts: TraceCounts::default(),
            first: true,
        };
        for d in tracks() {
            t.packet(TracePacket {
                track_descriptor: Some(d),
                ..packet()
            })?;
        }
        Ok(t)
    }

    /// One row's slices, instants and counter values.
    pub fn push(&mut self, row: &Row) -> Result<(), ExportError> {
        let mut incidents = Vec::with_capacity(4);
        let s = self.walk.row(row, |i, t| incidents.push((i, t)));
        self.counts.rows += 1;
        let legs = s.legs();
        let at = |a: Option<u64>, leg: Option<u64>| a.zip(leg).map(|(a, l)| (a, a + l));
        let sample = Some(s.sample);
        for (name, track, span) in [
            (WAKE, track::PLANT_CYCLE, at(s.due, legs.wake)),
            (SENSOR_LEG, track::CONTROLLER_CYCLE, at(sample, legs.sensor)),
            (
                COMPUTE,
                track::CONTROLLER_CYCLE,
                at(s.received, legs.compute),
            ),
            (TORQUE_LEG, track::PLANT_CYCLE, at(s.sent, legs.torque)),
        ] {
            if let (Some((from, to)), true) = (span, row.has(parts::SAMPLE)) {
                self.slice(name, track, from, to, row.seq)?;
            }
        }
        for (i, t) in incidents {
            self.incident(row.seq, i, t)?;
        }
        self.counters(row, &s)
    }

    /// The episode's end, then flushes: only now is the file whole.
    pub fn finish(mut self) -> Result<TraceCounts, ExportError> {
        if let Some((seq, t)) = self.walk.end() {
            self.incident(seq, crate::cycle::Incident::EpisodeEnd, t)?;
        }
        self.out.flush().map_err(|source| ExportError::Output {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.counts)
    }

    fn slice(
        &mut self,
        name: &'static str,
        track: u64,
        from: u64,
        to: u64,
        seq: u64,
    ) -> Result<(), ExportError> {
        let begin = TrackEvent {
            r#type: Some(proto::SLICE_BEGIN),
            track_uuid: Some(track),
            name: Some(name.to_string()),
            categories: vec!["cycle".into()],
            debug_annotations: vec![seq_arg(seq)],
            ..TrackEvent::default()
        };
        let end = TrackEvent {
            r#type: Some(proto::SLICE_END),
            track_uuid: Some(track),
            ..TrackEvent::default()
        };
        self.event(from, begin)?;
        self.event(to, end)?;
        *self.counts.slices.entry(name.to_string()).or_default() += 1;
        Ok(())
    }

    fn incident(&mut self, seq: u64, i: Incident, t: u64) -> Result<(), ExportError> {
        let (name, category) = match i.cause() {
            Some(cause) => (cause, "miss"),
            None => (i.kind(), "incident"),
        };
        let mut args = vec![seq_arg(seq)];
        if category == "miss" {
            args.push(DebugAnnotation {
                name: Some("cause".into()),
                string_value: Some(name.into()),
                ..DebugAnnotation::default()
            });
        }
        self.event(
            t,
            TrackEvent {
                r#type: Some(proto::INSTANT),
                track_uuid: Some(track::PLANT_CYCLE),
                name: Some(name.to_string()),
                categories: vec![category.into()],
                debug_annotations: args,
                ..TrackEvent::default()
            },
        )?;
        *self.counts.instants.entry(name.to_string()).or_default() += 1;
        Ok(())
    }

    fn counters(&mut self, row: &Row, s: &Stages) -> Result<(), ExportError> {
        let answered_at = s.sent.unwrap_or(s.sample);
        let yr = row
            .has(parts::SAMPLE)
            .then(|| self.walk.facts.yr(row.sim_time))
            .flatten();
        let values = [
            (track::Y, s.sample, row.has(parts::SAMPLE).then_some(row.y)),
            (track::YR, s.sample, yr),
            (
                track::U,
                answered_at,
                row.has(parts::TORQUE).then_some(row.u),
            ),
            (
                track::THETA1,
                answered_at,
                row.has(parts::TELEMETRY).then_some(row.theta[0]),
            ),
            (
                track::ETA,
                answered_at,
                row.has(parts::TELEMETRY).then_some(row.eta),
            ),
        ];
        for (track, t, v) in values {
            // A NaN has no place on a counter track (a refused torque).
            if let Some(v) = v.filter(|v| v.is_finite()) {
                self.event(
                    t,
                    TrackEvent {
                        r#type: Some(proto::COUNTER),
                        track_uuid: Some(track),
                        double_counter_value: Some(v),
                        ..TrackEvent::default()
                    },
                )?;
                self.counts.counter_values += 1;
            }
        }
        Ok(())
    }

    fn event(&mut self, t: u64, e: TrackEvent) -> Result<(), ExportError> {
        self.packet(TracePacket {
            timestamp: Some(t),
            track_event: Some(e),
            ..packet()
        })
    }

    /// Field 1 of `Trace`, length-delimited: a packet appended.
    fn packet(&mut self, mut p: TracePacket) -> Result<(), ExportError> {
        if std::mem::take(&mut self.first) {
            p.sequence_flags = Some(proto::SEQ_INCREMENTAL_STATE_CLEARED);
        }
        let mut buf = Vec::with_capacity(64);
        buf.push(0x0a);
        p.encode_length_delimited(&mut buf)
            .expect("a Vec grows as needed");
        self.out
            .write_all(&buf)
            .map_err(|source| ExportError::Output {
                path: self.path.clone(),
                source,
            })
    }
}

/// A packet on the one sequence, stamped on CLOCK_MONOTONIC.
fn packet() -> TracePacket {
    TracePacket {
        timestamp_clock_id: Some(proto::CLOCK_MONOTONIC),
        trusted_packet_sequence_id: Some(SEQUENCE),
        ..TracePacket::default()
    }
}

fn seq_arg(seq: u64) -> DebugAnnotation {
    DebugAnnotation {
        name: Some("seq".into()),
        uint_value: Some(seq),
        ..DebugAnnotation::default()
    }
}

/// The two processes, their cycle threads, and the counters under them.
fn tracks() -> Vec<TrackDescriptor> {
    let process = |uuid, pid, name: &str| TrackDescriptor {
        uuid: Some(uuid),
        process: Some(ProcessDescriptor {
            pid: Some(pid),
            process_name: Some(name.into()),
        }),
        ..TrackDescriptor::default()
    };
    let thread = |uuid, parent, pid, name: &str| TrackDescriptor {
        uuid: Some(uuid),
        parent_uuid: Some(parent),
        thread: Some(ThreadDescriptor {
            pid: Some(pid),
            tid: Some(pid),
            thread_name: Some(name.into()),
        }),
        ..TrackDescriptor::default()
    };
    let counter = |uuid, parent, name: &str, unit: &str| TrackDescriptor {
        uuid: Some(uuid),
        parent_uuid: Some(parent),
        name: Some(name.into()),
        counter: Some(CounterDescriptor {
            unit_name: Some(unit.into()),
        }),
        ..TrackDescriptor::default()
    };
    vec![
        process(track::PLANT, PLANT_PID, "plant"),
        thread(track::PLANT_CYCLE, track::PLANT, PLANT_PID, "plant cycle"),
        process(track::CONTROLLER, CONTROLLER_PID, "controller"),
        thread(
            track::CONTROLLER_CYCLE,
            track::CONTROLLER,
            CONTROLLER_PID,
            "controller cycle",
        ),
        counter(track::Y, track::PLANT, "y (motor angle)", "rad"),
        counter(track::YR, track::PLANT, "yr (reference)", "rad"),
        counter(track::U, track::CONTROLLER, "u (torque)", "N m"),
        counter(track::THETA1, track::CONTROLLER, "theta1", ""),
        counter(track::ETA, track::CONTROLLER, "eta", ""),
    ]
}
