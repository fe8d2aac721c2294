//! Faults switched on in the plant at a given time, to see how the
//! observer-controller reacts (model.md §3's parameter term and beyond).
//!
//! A fault is part of the scenario (`[[faults]]` in the configuration, or
//! `--fault KIND[=VALUE]@START[..END]` on any command that runs a plant), so
//! `bench sim` and `plant-proc` apply the very same faults with the same
//! code: [`FaultSchedule`]. The observer-controller is not told: it sees
//! only the motor angle, and its adaptive gains θ and η are what should
//! show that something changed.
//!
//! ```
//! use flexjoint_control::fault::FaultSpec;
//! let f: FaultSpec = "stiffness=0.5@5..8".parse().unwrap();
//! assert_eq!((f.value, f.at, f.until), (0.5, 5.0, Some(8.0)));
//! assert!("stiffness=-1@5".parse::<FaultSpec>().is_err());
//! ```

use serde::{Deserialize, Serialize};

use crate::model::FlexJointCoeffs;

/// What goes wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// The link's gravity load `M g l / Ja` times `value` (a payload picked
    /// up; the link inertia taken as unchanged).
    LinkMass,
    /// The joint stiffness k times `value` (both `k/Ja` and `k/Jm`).
    Stiffness,
    /// The motor delivers `value` times the commanded torque (0.5: half
    /// lost). The plant-state record shows the torque delivered.
    ActuatorGain,
    /// Gaussian noise of standard deviation `value` (rad) on the motor angle.
    SensorNoise,
    /// The motor angle stays at its value when the fault starts.
    SensorFrozen,
    /// The motor angle is NaN (a broken encoder read): the controller must
    /// refuse it.
    SensorNan,
    /// An encoder of `value` counts per revolution: the motor angle rounded
    /// to a multiple of 2π/`value` (after any noise).
    Encoder,
    /// The motor applies the torque commanded one period earlier (a loop
    /// that answers in the next period instead of within this one).
    TorqueDelay,
    /// Each period with probability `value` the commanded torque is lost
    /// and the motor holds the torque it delivered last (a deadline miss,
    /// hold-last; the draws are the same in every run).
    TorqueDrop,
}

impl FaultKind {
    const ALL: [(&'static str, FaultKind); 9] = [
        ("link-mass", FaultKind::LinkMass),
        ("stiffness", FaultKind::Stiffness),
        ("actuator-gain", FaultKind::ActuatorGain),
        ("sensor-noise", FaultKind::SensorNoise),
        ("sensor-frozen", FaultKind::SensorFrozen),
        ("sensor-nan", FaultKind::SensorNan),
        ("encoder", FaultKind::Encoder),
        ("torque-delay", FaultKind::TorqueDelay),
        ("torque-drop", FaultKind::TorqueDrop),
    ];

    pub fn name(self) -> &'static str {
        crate::names::name_of(&Self::ALL, self)
    }

    /// Whether the kind takes a value (`=VALUE`).
    fn takes_value(self) -> bool {
        !matches!(
            self,
            FaultKind::SensorFrozen | FaultKind::SensorNan | FaultKind::TorqueDelay
        )
    }
}

/// One fault: its kind, value, and when it is on.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    pub kind: FaultKind,
    /// Factor (link-mass, stiffness, actuator-gain), σ in rad
    /// (sensor-noise), counts per revolution (encoder) or a probability
    /// (torque-drop); unused by the other kinds.
    #[serde(default)]
    pub value: f64,
    /// When it starts (s of simulated time).
    pub at: f64,
    /// When it ends (s); none: to the end of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until: Option<f64>,
}

/// A fault whose numbers are refused; the message names the fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FaultError {
    #[error("fault {name}: value {value} must be {must}")]
    Value {
        name: &'static str,
        value: f64,
        must: &'static str,
    },
    #[error("fault {name}: start {at} must be a time ≥ 0 (s)")]
    Start { name: &'static str, at: f64 },
    #[error("fault {name}: end {until} must come after its start {at}")]
    End {
        name: &'static str,
        at: f64,
        until: f64,
    },
    /// It would never act: the run is over by then.
    #[error("fault {fault} starts at or after the end of the run (sim.duration = {duration} s)")]
    AfterTheEnd { fault: String, duration: f64 },
}

impl FaultSpec {
    /// Checks the values; the error names the fault.
    pub fn validate(&self) -> Result<(), FaultError> {
        let name = self.kind.name();
        let ok_value = match self.kind {
            FaultKind::LinkMass | FaultKind::Stiffness => {
                self.value.is_finite() && self.value > 0.0
            }
            FaultKind::ActuatorGain | FaultKind::SensorNoise => {
                self.value.is_finite() && self.value >= 0.0
            }
            FaultKind::Encoder => self.value.is_finite() && self.value >= 1.0,
            FaultKind::TorqueDrop => (0.0..=1.0).contains(&self.value),
            FaultKind::SensorFrozen | FaultKind::SensorNan | FaultKind::TorqueDelay => true,
        };
        if !ok_value {
            let why = match self.kind {
                FaultKind::LinkMass | FaultKind::Stiffness => "a factor > 0",
                FaultKind::ActuatorGain => "a gain ≥ 0",
                FaultKind::Encoder => "a number of counts per revolution ≥ 1",
                FaultKind::TorqueDrop => "a probability in [0, 1]",
                _ => "a standard deviation ≥ 0 (rad)",
            };
            return Err(FaultError::Value {
                name,
                value: self.value,
                must: why,
            });
        }
        if !(self.at.is_finite() && self.at >= 0.0) {
            return Err(FaultError::Start { name, at: self.at });
        }
        if let Some(until) = self.until {
            if !(until.is_finite() && until > self.at) {
                return Err(FaultError::End {
                    name,
                    at: self.at,
                    until,
                });
            }
        }
        Ok(())
    }

    #[inline(always)]
    fn active(&self, t: f64) -> bool {
        t >= self.at && !matches!(self.until, Some(end) if t >= end)
    }
}

impl std::str::FromStr for FaultSpec {
    type Err = String;

    /// `KIND[=VALUE]@START[..END]`, e.g. `actuator-gain=0.5@5`, `sensor-frozen@4..4.5`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let usage = || {
            format!(
                "'{s}': expected KIND[=VALUE]@START[..END] with KIND one of {}",
                crate::names::list(&FaultKind::ALL)
            )
        };
        let (what, when) = s.split_once('@').ok_or_else(usage)?;
        let (name, value) = match what.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (what, None),
        };
        let kind = crate::names::find(&FaultKind::ALL, name).ok_or_else(usage)?;
        let number = |t: &str| -> Result<f64, String> {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{s}': '{t}' is not a number"))
        };
        let value = match (kind.takes_value(), value) {
            (true, Some(v)) => number(v)?,
            (true, None) => return Err(format!("'{s}': {name} needs a value ({name}=VALUE)")),
            (false, None) => 0.0,
            (false, Some(_)) => return Err(format!("'{s}': {name} takes no value")),
        };
        let (at, until) = match when.split_once("..") {
            Some((a, b)) => (number(a)?, Some(number(b)?)),
            None => (number(when)?, None),
        };
        let spec = FaultSpec {
            kind,
            value,
            at,
            until,
        };
        spec.validate().map_err(|e| format!("'{s}': {e}"))?;
        Ok(spec)
    }
}

impl std::fmt::Display for FaultSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.kind.name())?;
        if self.kind.takes_value() {
            write!(f, "={}", self.value)?;
        }
        write!(f, "@{}", self.at)?;
        if let Some(end) = self.until {
            write!(f, "..{end}")?;
        }
        Ok(())
    }
}

/// The faults of a run, applied period by period. Nothing here allocates
/// once built.
#[derive(Clone, Debug)]
pub struct FaultSchedule {
    faults: Vec<FaultSpec>,
    nominal: FlexJointCoeffs,
    rng: XorShift,
    frozen_y: Option<f64>,
    torque: TorquePath,
}

/// What the faults make of one period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Faulted {
    /// The plant's coefficients over the period.
    pub coeffs: FlexJointCoeffs,
    /// Factor on the commanded torque.
    pub actuator_gain: f64,
}

/// What reaches the motor of the torques commanded: a one-period delay,
/// dropped periods. Its own draws, so that adding a sensor fault does not
/// move them.
#[derive(Clone, Copy, Debug)]
struct TorquePath {
    rng: XorShift,
    /// The torque commanded in the period before.
    previous: f64,
    /// The torque delivered in the period before.
    held: f64,
}

impl FaultSchedule {
    pub fn new(faults: &[FaultSpec], nominal: FlexJointCoeffs) -> Self {
        Self {
            faults: faults.to_vec(),
            nominal,
            rng: XorShift(0x9E37_79B9_7F4A_7C15),
            frozen_y: None,
            torque: TorquePath {
                rng: XorShift(0xD1B5_4A32_D192_ED03),
                previous: 0.0,
                held: 0.0,
            },
        }
    }

    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// Coefficients and actuator gain at time `t`.
    #[inline]
    pub fn plant_at(&self, t: f64) -> Faulted {
        let mut c = self.nominal;
        let mut gain = 1.0;
        for f in self.faults.iter().filter(|f| f.active(t)) {
            match f.kind {
                FaultKind::LinkMass => c.ma *= f.value,
                FaultKind::Stiffness => {
                    c.ka *= f.value;
                    c.km *= f.value;
                }
                FaultKind::ActuatorGain => gain *= f.value,
                _ => {}
            }
        }
        Faulted {
            coeffs: c,
            actuator_gain: gain,
        }
    }

    /// The torque the motor receives at `t` when `u` is commanded (before
    /// the actuator gain): the one of the period before under a delay, the
    /// last delivered one in a dropped period.
    #[inline]
    pub fn torque(&mut self, t: f64, u: f64) -> f64 {
        // The delay first, then the drops, whatever order the faults were
        // given in: a dropped period holds what the motor had.
        let active = |kind| {
            self.faults
                .iter()
                .any(move |f| f.kind == kind && f.active(t))
        };
        let mut out = if active(FaultKind::TorqueDelay) {
            self.torque.previous
        } else {
            u
        };
        for i in 0..self.faults.len() {
            let f = self.faults[i];
            // next_unit is in (0, 1]: a probability 0 never drops.
            if f.kind == FaultKind::TorqueDrop
                && f.active(t)
                && self.torque.rng.next_unit() <= f.value
            {
                out = self.torque.held;
            }
        }
        self.torque.previous = u;
        self.torque.held = out;
        out
    }

    /// The motor angle the sensor reports at `t` for the true angle `y`.
    #[inline]
    pub fn measure(&mut self, t: f64, y: f64) -> f64 {
        let mut out = y;
        let mut frozen = false;
        for i in 0..self.faults.len() {
            let f = self.faults[i];
            if !f.active(t) {
                continue;
            }
            match f.kind {
                FaultKind::SensorNoise => out += f.value * self.rng.gaussian(),
                FaultKind::SensorFrozen => {
                    frozen = true;
                    out = *self.frozen_y.get_or_insert(y);
                }
                FaultKind::SensorNan => out = f64::NAN,
                _ => {}
            }
        }
        if !frozen {
            self.frozen_y = None;
        }
        // The encoder's rounding last: it reads the (noisy) angle.
        for f in self.faults.iter().filter(|f| f.active(t)) {
            if f.kind == FaultKind::Encoder {
                let count = std::f64::consts::TAU / f.value;
                out = (out / count).round() * count;
            }
        }
        out
    }
}

/// Marsaglia's xorshift64 with Box-Muller: reproducible noise without a
/// dependency or an allocation.
#[derive(Clone, Copy, Debug)]
struct XorShift(u64);

impl XorShift {
    #[inline]
    fn next_unit(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        // 53 random bits in (0, 1]: never 0, so ln is finite.
        ((x >> 11) + 1) as f64 / (1u64 << 53) as f64
    }

    #[inline]
    fn gaussian(&mut self) -> f64 {
        let (u1, u2) = (self.next_unit(), self.next_unit());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_print_and_refuse_bad_values_by_name() {
        for s in [
            "link-mass=2@5",
            "stiffness=0.5@5..8",
            "actuator-gain=0@1",
            "sensor-noise=0.01@3",
            "sensor-frozen@4..4.5",
            "sensor-nan@2..2.01",
        ] {
            let f: FaultSpec = s.parse().unwrap();
            assert_eq!(f.to_string(), s);
        }
        for (bad, names) in [
            ("stiffness=0@5", "value 0"),
            ("link-mass=nan@5", "value NaN"),
            ("sensor-noise=-1@5", "value -1"),
            ("stiffness=2@-1", "start -1"),
            ("stiffness=2@5..4", "end 4"),
            ("stiffness@5", "needs a value"),
            ("sensor-nan=1@5", "takes no value"),
            ("gravity=2@5", "KIND one of"),
            ("stiffness=2", "KIND one of"),
            ("stiffness=x@5", "'x' is not a number"),
        ] {
            let e = bad.parse::<FaultSpec>().unwrap_err();
            assert!(e.contains(names), "{bad}: {e}");
        }
    }

    #[test]
    fn parameter_faults_scale_the_coefficients_only_while_on() {
        let nominal = FlexJointCoeffs::paper_estimates();
        let faults = [
            "stiffness=0.5@1..2".parse().unwrap(),
            "link-mass=3@1.5".parse().unwrap(),
            "actuator-gain=0.25@0.5..1".parse().unwrap(),
        ];
        let s = FaultSchedule::new(&faults, nominal);
        assert_eq!(s.plant_at(0.0).coeffs, nominal);
        assert_eq!(s.plant_at(0.5).actuator_gain, 0.25);
        assert_eq!(s.plant_at(1.0).actuator_gain, 1.0);
        let c = s.plant_at(1.7).coeffs;
        assert_eq!((c.ka, c.km, c.ma), (150.0, 2250.0, 90.0));
        let c = s.plant_at(2.0).coeffs;
        assert_eq!((c.ka, c.km, c.ma), (300.0, 4500.0, 90.0));
    }

    #[test]
    fn sensor_faults_freeze_add_noise_or_break_the_reading() {
        let nominal = FlexJointCoeffs::paper_estimates();
        let faults = [
            "sensor-frozen@1..2".parse().unwrap(),
            "sensor-nan@3..4".parse().unwrap(),
            "sensor-noise=0.1@5".parse().unwrap(),
        ];
        let mut s = FaultSchedule::new(&faults, nominal);
        assert_eq!(s.measure(0.5, 0.3), 0.3);
        assert_eq!(s.measure(1.0, 0.4), 0.4);
        assert_eq!(s.measure(1.5, 0.9), 0.4, "frozen at its value at the start");
        assert_eq!(s.measure(2.0, 1.1), 1.1);
        assert!(s.measure(3.5, 1.0).is_nan());
        let noisy: Vec<f64> = (0..20_000)
            .map(|i| s.measure(5.0 + i as f64, 1.0) - 1.0)
            .collect();
        let mean = noisy.iter().sum::<f64>() / noisy.len() as f64;
        let sd =
            (noisy.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / noisy.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.005 && (sd - 0.1).abs() < 0.005,
            "{mean} {sd}"
        );
    }

    #[test]
    fn an_encoder_rounds_to_its_counts_and_torque_faults_delay_or_hold() {
        let specs: Vec<FaultSpec> = ["encoder=4@0..1", "torque-delay@1..2", "torque-drop=1@2..3"]
            .iter()
            .map(|t| t.parse().unwrap())
            .collect();
        let mut s = FaultSchedule::new(&specs, FlexJointCoeffs::paper_estimates());
        // A quarter turn a count: 1.0 rad reads as π/2, 0.7 as 0.
        assert_eq!(s.measure(0.5, 1.0), std::f64::consts::FRAC_PI_2);
        assert_eq!(s.measure(0.5, 0.7), 0.0);
        assert_eq!(s.measure(1.5, 0.7), 0.7, "off after 1 s");
        // Delayed: each period gets the torque of the one before.
        assert_eq!(s.torque(0.5, 3.0), 3.0);
        assert_eq!(s.torque(1.0, 5.0), 3.0);
        assert_eq!(s.torque(1.1, 7.0), 5.0);
        // Dropped with probability 1: the last delivered torque, held.
        assert_eq!(s.torque(2.0, 9.0), 5.0);
        assert_eq!(s.torque(2.5, 11.0), 5.0);
        assert_eq!(s.torque(3.0, 13.0), 13.0, "off after 3 s");
        // Both at once, in either order: delayed, and a drop holds.
        for specs in [
            ["torque-drop=1@1..2", "torque-delay@0"],
            ["torque-delay@0", "torque-drop=1@1..2"],
        ] {
            let specs: Vec<FaultSpec> = specs.iter().map(|t| t.parse().unwrap()).collect();
            let mut s = FaultSchedule::new(&specs, FlexJointCoeffs::paper_estimates());
            assert_eq!(s.torque(0.0, 3.0), 0.0);
            assert_eq!(s.torque(0.5, 5.0), 3.0);
            assert_eq!(s.torque(1.0, 7.0), 3.0, "dropped: held");
            assert_eq!(s.torque(2.0, 9.0), 7.0, "delayed again");
        }
        for bad in ["encoder=0.5@0", "torque-drop=1.5@0", "torque-delay=1@0"] {
            assert!(bad.parse::<FaultSpec>().is_err(), "{bad}");
        }
    }

    #[test]
    fn dropped_periods_come_at_their_rate() {
        let spec: FaultSpec = "torque-drop=0.1@0".parse().unwrap();
        let mut s = FaultSchedule::new(&[spec], FlexJointCoeffs::paper_estimates());
        let n = 100_000;
        // Each commanded torque is new (k), so a held one shows as a repeat.
        let held = (1..=n)
            .filter(|k| s.torque(0.0, *k as f64) != *k as f64)
            .count();
        let rate = held as f64 / n as f64;
        assert!((rate - 0.1).abs() < 0.005, "{rate}");
    }
}
