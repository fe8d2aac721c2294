//! One recorded cycle as a timeline: when each of its stages happened on
//! CLOCK_MONOTONIC, its latency legs, and the incidents it holds. Both
//! exports read a row through this, so MCAP and Perfetto agree.

use common::msg::{flags, MissCause};
use flexjoint_recording::{parts, Row};

/// The stages of cycle k, in CLOCK_MONOTONIC ns, as far as the row knows them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stages {
    /// When the plant was due to wake (t_k): the plant's own stream only.
    pub due: Option<u64>,
    /// When the plant published the sample.
    pub sample: u64,
    /// When the controller received it.
    pub received: Option<u64>,
    /// When the controller sent its answer.
    pub sent: Option<u64>,
    /// When the plant had the answer in time.
    pub torque: Option<u64>,
    /// When the plant saw an answer, in time or late (the plant's own stream).
    pub answer_seen: Option<u64>,
}

impl Stages {
    /// The row's stages; none without its sensor sample (the stamps hang on it).
    pub fn of(row: &Row) -> Option<Self> {
        if !row.has(parts::SAMPLE) {
            return None;
        }
        let t = row.t_sample_ns;
        let received = row.has(parts::TORQUE).then(|| t + u64::from(row.recv_ns));
        Some(Self {
            due: row
                .has(parts::PLANT_WAKE)
                .then(|| t.saturating_sub(u64::from(row.wake_ns))),
            sample: t,
            received,
            sent: received.map(|r| r + u64::from(row.compute_ns)),
            torque: (row.has(parts::STATE) && row.torque_ns > 0)
                .then(|| t + u64::from(row.torque_ns)),
            answer_seen: row
                .has(parts::PLANT_SAW_ANSWER)
                .then(|| t + u64::from(row.answer_ns)),
        })
    }

    /// t_k + the budget, when both are known.
    pub fn deadline(&self, budget_ns: Option<u64>) -> Option<u64> {
        self.due.zip(budget_ns).map(|(due, b)| due + b)
    }

    /// The cycle's legs in ns.
    pub fn legs(&self) -> Legs {
        let span = |a: Option<u64>, b: Option<u64>| match (a, b) {
            (Some(a), Some(b)) if b >= a => Some(b - a),
            _ => None,
        };
        let sample = Some(self.sample);
        Legs {
            wake: span(self.due, sample),
            sensor: span(sample, self.received),
            compute: span(self.received, self.sent),
            torque: span(self.sent, self.torque),
            round_trip: span(sample, self.torque),
        }
    }
}

/// The latency legs of one cycle (ns), as `bench pair`'s table names them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Legs {
    /// t_sample − t_k: the plant's own wake-up.
    pub wake: Option<u64>,
    /// t_recv − t_sample.
    pub sensor: Option<u64>,
    /// t_send − t_recv.
    pub compute: Option<u64>,
    /// t_torque − t_send.
    pub torque: Option<u64>,
    /// t_torque − t_sample.
    pub round_trip: Option<u64>,
}

/// What happened to the loop at one seq, beyond its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Incident {
    /// The recording's first row: the plant episode (or what the recorder saw of it) begins.
    EpisodeStart,
    /// Its last row.
    EpisodeEnd,
    /// No valid torque by the deadline, and why.
    Miss(Option<MissCause>),
    /// The plant entered its safe state.
    SafeEnter,
    /// It left it.
    SafeExit,
    /// The recorder lost part of this seq (logger-proc's recordings).
    Lost,
}

impl Incident {
    /// Its name in exports.
    pub fn kind(&self) -> &'static str {
        match self {
            Incident::EpisodeStart => "episode_start",
            Incident::EpisodeEnd => "episode_end",
            Incident::Miss(_) => "miss",
            Incident::SafeEnter => "safe_enter",
            Incident::SafeExit => "safe_exit",
            Incident::Lost => "lost",
        }
    }

    /// A miss's cause by name; `unknown` for a miss without one.
    pub fn cause(&self) -> Option<&'static str> {
        match self {
            Incident::Miss(c) => Some(c.map_or("unknown", MissCause::name)),
            _ => None,
        }
    }
}

/// Finds the incidents of consecutive rows (a safe-state change needs the
/// row before).
#[derive(Debug, Default)]
pub struct Incidents {
    started: bool,
    safe: bool,
}

impl Incidents {
    /// The incidents of `row`, in the order they happened, into `each`.
    pub fn of(&mut self, row: &Row, mut each: impl FnMut(Incident)) {
        if !self.started {
            self.started = true;
            each(Incident::EpisodeStart);
        }
        if row.lost() {
            each(Incident::Lost);
        }
        if row.has(parts::STATE) {
            let safe = row.state_flags & flags::SAFE != 0;
            if safe != self.safe {
                each(if safe {
                    Incident::SafeEnter
                } else {
                    Incident::SafeExit
                });
                self.safe = safe;
            }
            if row.state_flags & flags::MISS != 0 {
                each(Incident::Miss(MissCause::of_flags(row.state_flags)));
            }
        }
    }
}

/// When an incident of a row happened. A miss: when the plant knew it,
/// at its deadline, or at its own wake-up when it woke after the deadline
/// (a stalled plant catching up); at the sample when the budget or the
/// plant's schedule is unknown. The rest: at the sample. So a row's
/// incidents never come before the previous row's.
pub fn incident_time(incident: Incident, stages: &Stages, budget_ns: Option<u64>) -> u64 {
    match (incident, stages.deadline(budget_ns)) {
        (Incident::Miss(_), Some(deadline)) => deadline.max(stages.sample),
        _ => stages.sample,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seq: u64) -> Row {
        let mut r = Row::new(seq);
        r.parts =
            parts::SAMPLE | parts::STATE | parts::TORQUE | parts::ANSWERED | parts::PLANT_WAKE;
        r.t_sample_ns = 1_000_000 * (seq + 1) + 20_000;
        r.wake_ns = 20_000;
        r.recv_ns = 3_000;
        r.compute_ns = 1_000;
        r.torque_ns = 6_000;
        r
    }

    #[test]
    fn the_legs_add_up_to_the_round_trip() {
        let s = Stages::of(&row(4)).unwrap();
        assert_eq!(s.due, Some(5_000_000));
        let l = s.legs();
        assert_eq!(
            (l.wake, l.sensor, l.compute, l.torque, l.round_trip),
            (
                Some(20_000),
                Some(3_000),
                Some(1_000),
                Some(2_000),
                Some(6_000)
            )
        );
    }

    #[test]
    fn a_row_without_its_sample_has_no_stages_and_a_late_answer_no_torque() {
        let mut r = row(1);
        r.parts &= !parts::SAMPLE;
        assert_eq!(Stages::of(&r), None);
        let mut late = row(2);
        late.torque_ns = 0;
        let l = Stages::of(&late).unwrap().legs();
        assert_eq!(
            (l.torque, l.round_trip, l.compute),
            (None, None, Some(1_000))
        );
    }

    #[test]
    fn incidents_follow_the_safe_state_and_name_the_cause() {
        let mut inc = Incidents::default();
        let mut seen = Vec::new();
        let mut miss = row(0);
        miss.state_flags = flags::MISS | MissCause::NoAnswer.bits();
        let mut safe = row(1);
        safe.state_flags = flags::SAFE | flags::MISS | MissCause::NoAnswer.bits();
        let mut lost = row(3);
        lost.parts |= parts::LOST;
        for r in [miss, safe, row(2), lost] {
            inc.of(&r, |i| seen.push((r.seq, i)));
        }
        use Incident::*;
        let nope = Some(MissCause::NoAnswer);
        assert_eq!(
            seen,
            [
                (0, EpisodeStart),
                (0, Miss(nope)),
                (1, SafeEnter),
                (1, Miss(nope)),
                (2, SafeExit),
                (3, Lost)
            ]
        );
        assert_eq!(Miss(nope).cause(), Some("no_answer"));
        let s = Stages::of(&miss).unwrap();
        assert_eq!(incident_time(Miss(nope), &s, Some(500_000)), 1_500_000);
        assert_eq!(incident_time(Miss(nope), &s, None), s.sample);
        // A plant that woke after its deadline knew of the miss then.
        let mut late = row(5);
        late.wake_ns = 700_000;
        let s = Stages::of(&late).unwrap();
        assert_eq!(incident_time(Miss(nope), &s, Some(500_000)), s.sample);
    }
}
