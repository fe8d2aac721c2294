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
    last: Option<(u64, Stages)>,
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
        self.incidents
            .of(row, |i| each(i, incident_time(i, &stages, budget)));
        self.last = Some((row.seq, stages));
        stages
    }

    /// After the last row: the episode's end, at that row's sample.
    pub fn end(&self) -> Option<(u64, u64)> {
        self.last.map(|(seq, s)| (seq, s.sample))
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
