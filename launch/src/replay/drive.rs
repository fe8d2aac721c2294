//! The replay itself: the recorded samples, in seq order, exactly those the
//! live controller answered, each answer compared.

use std::time::Instant;

use common::config::Config;
use flexjoint_recording::{Recording, Row};
use flexjoint_runtime::ControllerTask;

use super::compare::{first_difference, Answer, Outcome, Stats};
use super::ReplayError;

/// A controller that answers one recorded sample at a time: [`Offline`],
/// [`super::Live`], or one of your own.
pub trait Replayed {
    fn answer(&mut self, row: &Row) -> Result<Answer, ReplayError>;
}

/// Feeds `rec` to `ctl`. Stops at the first difference, unless `whole`;
/// always at the first row the recording lost.
pub(crate) fn replay(
    rec: &Recording,
    ctl: &mut impl Replayed,
    whole: bool,
) -> Result<Outcome, ReplayError> {
    let started = Instant::now();
    let mut o = Outcome {
        compared: 0,
        skipped: 0,
        first: None,
        stopped_at: None,
        stats: whole.then(|| Stats::new(rec.trailer.answered)),
        seconds: 0.0,
    };
    let rows = rec.rows()?;
    for row in rows {
        let row = row?;
        if row.lost() || (row.answered() && !row.complete_answer()) {
            o.stopped_at = Some(row.seq);
            break;
        }
        if !row.answered() {
            o.skipped += 1;
            continue;
        }
        let a = ctl.answer(&row)?;
        if let Some(stats) = &mut o.stats {
            stats.add(o.compared, &row, &a);
        }
        o.compared += 1;
        if o.first.is_none() {
            o.first = first_difference(&row, &a);
            if o.first.is_some() && !whole {
                break;
            }
        }
    }
    o.seconds = started.elapsed().as_secs_f64();
    if let Some(stats) = &mut o.stats {
        stats.close(o.compared);
    }
    Ok(o)
}

/// `--offline`: the controller-proc's own task, in this process, with the
/// runner's rule for the samples it never saw (coast over them).
pub struct Offline {
    task: ControllerTask,
    next_seq: Option<u64>,
}

impl Offline {
    /// The task of `cfg`'s controller, before its first sample.
    pub fn new(cfg: &Config) -> Result<Self, ReplayError> {
        Ok(Self {
            task: ControllerTask::new(cfg)?,
            next_seq: None,
        })
    }
}

impl Replayed for Offline {
    fn answer(&mut self, row: &Row) -> Result<Answer, ReplayError> {
        let sample = row.sample();
        let t = self.task.sim_time(&sample).ok_or(ReplayError::SimTime {
            seq: row.seq,
            sim_time: sample.sim_time,
        })?;
        // As Runner::run_controller: coast over the gap, the law, then the observer.
        let coasted = self.next_seq.map_or(0, |expect| sample.seq - expect);
        self.task.coast(coasted);
        let out = self.task.law(t);
        self.task.advance(sample.y, &out);
        self.next_seq = Some(sample.seq + 1);
        Ok(Answer {
            u: out.u,
            u_law: out.u,
            z_hat: out.z_hat.into(),
            theta: out.theta.into(),
            eta: out.eta,
            s: out.s,
            coasted,
        })
    }
}
