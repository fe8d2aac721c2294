//! Rows in seq order, as an export walks them: each row's stages (a
//! stand-in on the schedule for a row whose sample was lost), and its
//! incidents with their times.

use flexjoint_recording::Row;

use crate::cycle::{incident_time, Incident, Incidents, Stages};
use crate::facts::Facts;

/// The state an export carries from row to row.
#[derive(Debug)]
pub struct Walk {
    pub facts: Facts,
    incidents: Incidents,
    /// The last row with a sample: (seq, t_sample_ns).
    last_sample: Option<(u64, u64)>,
    /// The last row: (seq, the latest of its sample and its incidents).
    last: Option<(u64, u64)>,
}

impl Walk {
    pub fn new(facts: Facts) -> Self {
        Self {
            facts,
            incidents: Incidents::default(),
            last_sample: None,
            last: None,
        }
    }

    /// `row`'s stages and incidents (each with its CLOCK_MONOTONIC time).
    pub fn row(&mut self, row: &Row, mut each: impl FnMut(Incident, u64)) -> Stages {
        let stages = match Stages::of(row) {
            Some(s) => {
                self.last_sample = Some((row.seq, row.t_sample_ns));
                s
            }
            None => self.stand_in(row.seq),
        };
        let budget = self.facts.budget_ns;
        let mut latest = stages.sample;
        self.incidents.of(row, |i| {
            let t = incident_time(i, &stages, budget);
            latest = latest.max(t);
            each(i, t)
        });
        self.last = Some((row.seq, latest));
        stages
    }

    /// After the last row: the episode's end, at that row's sample or, if
    /// it missed, at its miss (its deadline): never before an incident of
    /// its own, so the incidents' times stay monotonic to the end.
    pub fn end(&self) -> Option<(u64, u64)> {
        self.last
    }

    /// A lost sample's time: on the schedule from the last one seen.
    fn stand_in(&self, seq: u64) -> Stages {
        let sample = self
            .last_sample
            .map_or(0, |(s, t)| t + seq.saturating_sub(s) * self.facts.period_ns);
        Stages {
            sample,
            ..Stages::default()
        }
    }
}

/// Log times held monotonic per channel: a message stamped before the
/// one before it on its channel (none on one machine's clock) is logged
/// at that one's time, and counted.
#[derive(Debug)]
pub struct LogTimes<const N: usize> {
    last: [u64; N],
    pub held_back: u64,
}

impl<const N: usize> Default for LogTimes<N> {
    fn default() -> Self {
        Self {
            last: [0; N],
            held_back: 0,
        }
    }
}

impl<const N: usize> LogTimes<N> {
    /// The log time of a message of channel `i` stamped `unix_ns`.
    pub fn at(&mut self, i: usize, unix_ns: u64) -> u64 {
        if unix_ns < self.last[i] {
            self.held_back += 1;
        }
        self.last[i] = self.last[i].max(unix_ns);
        self.last[i]
    }
}

#[cfg(test)]
mod tests {
    use common::msg::{flags, MissCause};
    use flexjoint_recording::parts;

    use super::*;
    use crate::facts::WallClock;

    fn facts() -> Facts {
        Facts {
            reference: None,
            model: None,
            period_ns: 1_000_000,
            budget_ns: Some(500_000),
            wall: WallClock::new(0, 0),
            notes: Vec::new(),
        }
    }

    fn row(seq: u64) -> Row {
        let mut r = Row::new(seq);
        r.parts = parts::SAMPLE | parts::STATE | parts::PLANT_WAKE;
        r.t_sample_ns = 1_000_000 * (seq + 1) + 20_000;
        r.wake_ns = 20_000;
        r
    }

    /// Issue 27's CI: a last cycle unanswered (as an END sample often is
    /// on a loaded machine) put the episode's end at its sample, 480 µs
    /// before the miss at its deadline; the MCAP export held it back.
    #[test]
    fn the_episode_ends_at_its_last_rows_miss_not_before_it() {
        let mut walk = Walk::new(facts());
        let mut times = Vec::new();
        let mut unanswered = row(1);
        unanswered.state_flags = flags::MISS | MissCause::NoAnswer.bits();
        for r in [row(0), unanswered] {
            walk.row(&r, |i, t| times.push((r.seq, i, t)));
        }
        let miss = times.last().unwrap().2;
        assert_eq!(miss, 2_000_000 + 500_000, "the deadline: {times:?}");
        assert_eq!(walk.end(), Some((1, miss)));
        // Without a miss, the end is the last row's sample.
        let mut walk = Walk::new(facts());
        walk.row(&row(0), |_, _| {});
        assert_eq!(walk.end(), Some((0, row(0).t_sample_ns)));
        assert_eq!(Walk::new(facts()).end(), None);
    }
}
