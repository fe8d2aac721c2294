//! `--record FILE`: the plant's finished cycles to a spool (what it
//! sampled, received and applied), for `bench pair --record`.

use std::path::Path;

use flexjoint_runtime::spool::{self, Spool, SpoolError};
use flexjoint_runtime::PlantCycle;

/// The spool, created before the process pins itself and switches to
/// SCHED_FIFO (its writer thread must inherit neither).
pub fn open(path: Option<&Path>, period_ns: u64) -> Result<Option<Spool<PlantCycle>>, SpoolError> {
    path.map(|p| Spool::create(p, spool::ring_rows(period_ns)))
        .transpose()
}

/// Closes the spool and says what it holds; the failure, if any, as the
/// results writer names one.
pub fn close(spool: Option<Spool<PlantCycle>>) -> Option<String> {
    let spool = spool?;
    let path = spool.path().display().to_string();
    match spool.finish() {
        Ok(end) => {
            common::say!(
                "plant-proc: recorded {} cycles to {path} ({} dropped: ring full)",
                end.rows,
                end.dropped
            );
            None
        }
        Err(e) => Some(e.to_string()),
    }
}
