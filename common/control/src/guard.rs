//! What a loop process accepts from the wire, and counts of what it refused.
//!
//! Any process may be plugged in as a peer (docs/wire-contract.md), so
//! neither side trusts the other's numbers: the plant refuses a torque that
//! is not finite or answers another cycle, and limits a finite one to
//! `u_max`; the controller refuses a motor angle that is not finite rather
//! than let one NaN poison the observer's state for ever (every later
//! estimate would be NaN).

use serde::{Deserialize, Serialize};

/// What the plant does with a torque sample answering its cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TorqueVerdict {
    /// Apply it as it is.
    Apply(f64),
    /// Apply it limited to ±u_max.
    Saturated(f64),
    /// Refuse it: NaN.
    NaN,
    /// Refuse it: ±∞.
    Infinite,
}

impl TorqueVerdict {
    #[inline(always)]
    pub fn of(u: f64, u_max: f64) -> Self {
        if u.is_nan() {
            Self::NaN
        } else if u.is_infinite() {
            Self::Infinite
        } else if u.abs() > u_max {
            Self::Saturated(u.clamp(-u_max, u_max))
        } else {
            Self::Apply(u)
        }
    }
}

/// The plant's counts of torque samples it did not apply as sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TorqueRejections {
    /// NaN torques refused (the cycle counts as a miss; the fallback applied).
    pub nan: u64,
    /// Infinite torques refused (likewise).
    pub infinite: u64,
    /// Answers seen after their deadline (discarded): answers to an earlier
    /// cycle, and answers to this one the plant saw only past the deadline.
    pub late: u64,
    /// Answers naming a cycle not yet sampled: a peer that does not echo the
    /// sequence number (discarded).
    pub foreign_seq: u64,
    /// Finite torques beyond u_max, applied limited to ±u_max.
    pub saturated: u64,
}

impl TorqueRejections {
    /// Counts a verdict; returns the torque to apply, if any.
    #[inline(always)]
    pub fn count(&mut self, v: TorqueVerdict) -> Option<f64> {
        match v {
            TorqueVerdict::Apply(u) => Some(u),
            TorqueVerdict::Saturated(u) => {
                self.saturated += 1;
                Some(u)
            }
            TorqueVerdict::NaN => {
                self.nan += 1;
                None
            }
            TorqueVerdict::Infinite => {
                self.infinite += 1;
                None
            }
        }
    }

    /// Whether a sample for cycle `seq` answers cycle `k`; counts it if not.
    #[inline(always)]
    pub fn answers(&mut self, seq: u64, k: u64) -> bool {
        if seq == k {
            return true;
        }
        if seq < k {
            self.late += 1;
        } else {
            self.foreign_seq += 1;
        }
        false
    }
}

/// The controller's counts of sensor samples it did not use as sent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensorRejections {
    /// Motor angles that were NaN or ±∞: answered from the estimate, and
    /// the observer propagated with the last valid angle held (as over a gap).
    pub non_finite_y: u64,
    /// Samples whose sim_time was not finite: the time seq·T was used.
    pub non_finite_time: u64,
    /// Samples from the same plant with a seq older than one already
    /// answered: not answered.
    pub stale: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torques_are_applied_limited_or_refused_and_counted_by_kind() {
        let mut c = TorqueRejections::default();
        let u_max = 10.0;
        assert_eq!(c.count(TorqueVerdict::of(3.0, u_max)), Some(3.0));
        assert_eq!(c.count(TorqueVerdict::of(-25.0, u_max)), Some(-10.0));
        assert_eq!(c.count(TorqueVerdict::of(f64::NAN, u_max)), None);
        assert_eq!(c.count(TorqueVerdict::of(f64::INFINITY, u_max)), None);
        assert_eq!(c.count(TorqueVerdict::of(f64::NEG_INFINITY, u_max)), None);
        // No limit: any finite torque passes, ∞ still does not.
        assert_eq!(
            c.count(TorqueVerdict::of(1e300, f64::INFINITY)),
            Some(1e300)
        );
        assert_eq!(
            c.count(TorqueVerdict::of(f64::INFINITY, f64::INFINITY)),
            None
        );
        assert_eq!(
            c,
            TorqueRejections {
                nan: 1,
                infinite: 3,
                saturated: 1,
                ..Default::default()
            }
        );
    }

    #[test]
    fn answers_to_other_cycles_are_told_apart() {
        let mut c = TorqueRejections::default();
        assert!(c.answers(7, 7));
        assert!(!c.answers(6, 7));
        assert!(!c.answers(8, 7));
        assert!(!c.answers(u64::MAX, 7));
        assert_eq!((c.late, c.foreign_seq), (1, 2));
    }
}
