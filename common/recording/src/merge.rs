//! `bench pair --record`: the plant's and the controller's own streams
//! (spools) merged by seq into one recording, streaming (one row of each
//! in memory), after the run.

use std::path::{Path, PathBuf};

use flexjoint_runtime::sink::{has, ControllerCycle, PlantCycle};
use flexjoint_runtime::spool::{Slot, SpoolError, SpoolReader, SpoolRow};

use crate::format::{Meta, RecordingError, Trailer, Writer};
use crate::row::{parts, Row};

#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error(transparent)]
    Spool(#[from] SpoolError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{}: seq {got} after {after}: a spool's rows must go up", path.display())]
    OutOfOrder { path: PathBuf, got: u64, after: u64 },
    /// A seq the run cannot have reached: merged, it would have the
    /// recording write a row for every seq up to it (a corrupt or foreign
    /// spool's claim of 2^60 would fill the disk).
    #[error("{}: seq {got}, past the {cycles} cycles the run can have had", path.display())]
    PastTheRun {
        path: PathBuf,
        got: u64,
        cycles: u64,
    },
}

/// How one process's stream ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StreamEnd {
    pub rows: u64,
    /// Rows the ring had no room for.
    pub dropped: u64,
    /// The file has its trailer (else the process did not finish it).
    pub closed: bool,
}

/// What the merge wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Merged {
    pub trailer: Trailer,
    pub plant: StreamEnd,
    pub controller: StreamEnd,
    /// Seqs whose sample the plant sent and the controller received differ
    /// (none over shared memory; the controller's is the one kept).
    pub sample_mismatches: u64,
}

/// One stream, one slot ahead.
struct Stream<T: SpoolRow> {
    reader: SpoolReader<T>,
    path: PathBuf,
    next: Option<Slot<T>>,
    last_seq: Option<u64>,
    end: StreamEnd,
    /// Seqs from here on are refused.
    cycles: u64,
}

impl<T: SpoolRow> Stream<T> {
    fn open(path: &Path, cycles: u64) -> Result<Self, MergeError> {
        let reader = SpoolReader::<T>::open(path)?;
        let end = StreamEnd {
            closed: reader.trailer.is_some(),
            dropped: reader.trailer.map_or(0, |t| t.dropped),
            rows: 0,
        };
        let mut s = Self {
            reader,
            path: path.to_path_buf(),
            next: None,
            last_seq: None,
            end,
            cycles,
        };
        s.advance()?;
        Ok(s)
    }

    fn advance(&mut self) -> Result<(), MergeError> {
        self.next = self.reader.next().transpose()?;
        if let Some(slot) = &self.next {
            let seq = slot.row.seq();
            if seq >= self.cycles {
                return Err(MergeError::PastTheRun {
                    path: self.path.clone(),
                    got: seq,
                    cycles: self.cycles,
                });
            }
            if let Some(after) = self.last_seq.filter(|&l| seq <= l) {
                return Err(MergeError::OutOfOrder {
                    path: self.path.clone(),
                    got: seq,
                    after,
                });
            }
            self.last_seq = Some(seq);
            self.end.rows += 1;
        }
        Ok(())
    }

    /// The row for `seq`, if it is the next one.
    fn take(&mut self, seq: u64) -> Result<Option<T>, MergeError> {
        match self.next {
            Some(slot) if slot.row.seq() == seq => {
                self.advance()?;
                Ok(Some(slot.row))
            }
            _ => Ok(None),
        }
    }

    /// Rows of this stream near `seq` may have been dropped: the next slot
    /// says rows were dropped before it, or none comes and the stream
    /// ended with drops or cut short.
    fn unknown_at(&self, tail_unknown: bool) -> bool {
        match &self.next {
            Some(slot) => slot.dropped_before > 0,
            None => tail_unknown,
        }
    }
}

/// Merges `plant` and `controller` (the processes' `--record` spools) into
/// the recording `out`, seq 0 to the last either stream has. A seq where
/// the controller's stream dropped rows, or after its end if it was cut
/// short or dropped its last rows, is marked lost. `cycles` is the most
/// the run can have had (its schedule's, or its time's at its rate): a
/// row of either stream past it is refused, so that the work and the file
/// stay what the run could make, whatever a spool claims.
pub fn merge(
    plant: &Path,
    controller: &Path,
    mut meta: Meta,
    out: &Path,
    cycles: u64,
) -> Result<Merged, MergeError> {
    let mut p = Stream::<PlantCycle>::open(plant, cycles)?;
    let mut c = Stream::<ControllerCycle>::open(controller, cycles)?;
    let c_tail_unknown = c.reader.trailer.is_none_or(|t| t.dropped_at_end > 0);
    for (who, s) in [("plant", p.end), ("controller", c.end)] {
        if !s.closed {
            meta.notes.push(format!(
                "the {who}'s stream was cut short (the process did not finish it)"
            ));
        }
        if s.dropped > 0 {
            meta.notes.push(format!(
                "the {who}'s stream dropped {} rows (its ring was full)",
                s.dropped
            ));
        }
    }
    let mut w = Writer::create(out, &meta)?;
    let mut mismatches = 0;
    let mut seq = 0;
    while p.next.is_some() || c.next.is_some() {
        let mut row = Row::new(seq);
        if let Some(pc) = p.take(seq)? {
            plant_part(&mut row, &pc);
        }
        match c.take(seq)? {
            Some(cc) => mismatches += u64::from(controller_part(&mut row, &cc)),
            None if c.unknown_at(c_tail_unknown) => row.parts |= parts::LOST,
            None => {}
        }
        w.push(&row)?;
        seq += 1;
    }
    let trailer = w.finish()?;
    Ok(Merged {
        trailer,
        plant: p.end,
        controller: c.end,
        sample_mismatches: mismatches,
    })
}

fn plant_part(row: &mut Row, pc: &PlantCycle) {
    row.set_sample(&pc.sample);
    row.set_state(&pc.state);
    let seen = (pc.has & has::ANSWER != 0)
        .then_some((pc.t_answer_seen_ns, pc.has & has::LATE_ANSWER != 0));
    row.set_plant_timing(pc.t_scheduled_ns, seen);
}

/// The controller's part; whether its sample differs from the plant's.
fn controller_part(row: &mut Row, cc: &ControllerCycle) -> bool {
    let differs = row.has(parts::SAMPLE)
        && (row.y.to_bits() != cc.sample.y.to_bits()
            || row.sim_time.to_bits() != cc.sample.sim_time.to_bits());
    // The sample as the controller had it: what replay feeds.
    row.set_sample(&cc.sample);
    row.set_torque(&cc.torque);
    row.set_telemetry(&cc.telemetry);
    row.coasted = cc.coasted.min(u32::MAX as u64) as u32;
    differs
}
