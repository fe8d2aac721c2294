//! The plant's watchdog: after `safe_after` consecutive deadline misses the
//! plant stops trusting the controller and applies its safe torque law; it
//! trusts it again only after `resume_after` consecutive valid answers.
//!
//! One miss or two (a VM stall, a late answer) are bridged by holding the
//! last torque — the loop's normal fallback; a controller that is gone or
//! hung must not leave the last torque on the arm for ever.

use serde::{Deserialize, Serialize};

/// What the plant applies while in its safe state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeTorque {
    /// u = 0: the motor is let go; the arm swings down under gravity and
    /// friction.
    Zero,
    /// u = −D q2': motor-side viscous damping, brakes the motor without
    /// pushing the arm anywhere.
    Damping,
}

impl SafeTorque {
    /// The safe torque for motor velocity `q2_dot` (rad/s), damping `d`
    /// (N·m·s/rad), within the actuator's ±`u_max` like any other torque
    /// (a fast motor and a large D would ask for more than it delivers).
    #[inline(always)]
    pub fn torque(self, q2_dot: f64, d: f64, u_max: f64) -> f64 {
        match self {
            SafeTorque::Zero => 0.0,
            // 0 − (not −): a motor at rest gets +0, not −0, in the records.
            SafeTorque::Damping => (0.0 - d * q2_dot).clamp(-u_max, u_max),
        }
    }
}

impl std::str::FromStr for SafeTorque {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "zero" => Ok(Self::Zero),
            "damping" => Ok(Self::Damping),
            o => Err(format!(
                "unknown safe torque law '{o}' (expected zero or damping)"
            )),
        }
    }
}

impl std::fmt::Display for SafeTorque {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            SafeTorque::Zero => "zero",
            SafeTorque::Damping => "damping",
        })
    }
}

/// Counts of the watchdog, for the plant's report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WatchdogReport {
    pub safe_after: u32,
    pub resume_after: u32,
    /// Times the plant entered the safe state.
    pub safe_entries: u64,
    /// Times it left it (answers resumed).
    pub safe_exits: u64,
    /// Cycles spent in it.
    pub safe_cycles: u64,
    /// Cycle of the first entry.
    pub first_safe_seq: Option<u64>,
}

/// The state machine, one call per cycle, no allocation. The run of
/// misses is the plant's own count (it is also on the wire, `miss_run`).
#[derive(Clone, Debug)]
pub struct Watchdog {
    ok_run: u32,
    safe: bool,
    pub report: WatchdogReport,
}

impl Watchdog {
    /// `safe_after = 0` disables the safe state (hold the last torque for ever).
    pub fn new(safe_after: u32, resume_after: u32) -> Self {
        Self {
            ok_run: 0,
            safe: false,
            report: WatchdogReport {
                safe_after,
                resume_after: resume_after.max(1),
                ..Default::default()
            },
        }
    }

    /// Records cycle `seq`, whose run of consecutive misses up to and
    /// including it is `miss_run` (0: a valid torque arrived in time), and
    /// says whether the plant is in its safe state for this cycle.
    #[inline]
    pub fn cycle(&mut self, seq: u64, miss_run: u64) -> bool {
        let r = &mut self.report;
        if miss_run == 0 {
            if self.safe {
                self.ok_run += 1;
                if self.ok_run >= r.resume_after {
                    self.safe = false;
                    r.safe_exits += 1;
                }
            }
        } else {
            self.ok_run = 0;
            if !self.safe && r.safe_after > 0 && miss_run >= u64::from(r.safe_after) {
                self.safe = true;
                r.safe_entries += 1;
                r.first_safe_seq.get_or_insert(seq);
            }
        }
        if self.safe {
            r.safe_cycles += 1;
        }
        self.safe
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(w: &mut Watchdog, answers: &str) -> String {
        let mut miss_run = 0;
        answers
            .chars()
            .enumerate()
            .map(|(k, c)| {
                miss_run = if c == '+' { 0 } else { miss_run + 1 };
                if w.cycle(k as u64, miss_run) {
                    'S'
                } else {
                    '.'
                }
            })
            .collect()
    }

    #[test]
    fn enters_after_n_misses_and_leaves_after_m_answers() {
        let mut w = Watchdog::new(3, 2);
        // + answered, - missed; S: safe in that cycle.
        assert_eq!(run(&mut w, "++--+---+-++++"), ".......SSSS...");
        assert_eq!(w.report.safe_entries, 1);
        assert_eq!(w.report.safe_exits, 1);
        assert_eq!(w.report.safe_cycles, 4);
        assert_eq!(w.report.first_safe_seq, Some(7));
    }

    #[test]
    fn a_miss_while_resuming_starts_the_count_again() {
        let mut w = Watchdog::new(1, 3);
        assert_eq!(run(&mut w, "-++-+++"), "SSSSSS.");
        assert_eq!(w.report.safe_exits, 1);
    }

    #[test]
    fn zero_disables_it() {
        let mut w = Watchdog::new(0, 3);
        assert_eq!(run(&mut w, "----------"), "..........");
        assert_eq!(w.report.safe_entries, 0);
    }

    #[test]
    fn the_safe_laws() {
        assert_eq!(SafeTorque::Zero.torque(3.0, 2.0, 50.0), 0.0);
        assert_eq!(SafeTorque::Damping.torque(3.0, 2.0, 50.0), -6.0);
        assert_eq!(SafeTorque::Damping.torque(3.0, 2.0, f64::INFINITY), -6.0);
        // Limited like the controller's torques.
        assert_eq!(SafeTorque::Damping.torque(30.0, 2.0, 50.0), -50.0);
        assert_eq!(SafeTorque::Damping.torque(-30.0, 2.0, 50.0), 50.0);
    }
}
