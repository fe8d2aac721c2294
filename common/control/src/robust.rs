//! How far the true plant may drift from the model: one run of the
//! offline loop per point of a parameter space, each run given one class.
//!
//! A [`Point`] sets some [`Axis`] values on a base configuration
//! ([`Point::apply`]): the physical constants of the true plant as factors
//! of their base values (so that every point is a physical plant and Ma,
//! Ka, Km, Bm follow from it; the controller's model stays the base's),
//! and the loop's imperfections as values (the control rate, a one-period
//! torque delay, dropped torques, an encoder, sensor noise: faults of
//! [`crate::fault`] switched on at 0 s). [`evaluate`] runs the very
//! [`Simulation`] of `bench sim` and gives an [`Outcome`]; [`Cost`] turns
//! its metrics into the one number `bench tune` minimises. A run's class
//! ([`RunClass`]: tracked, untracked, saturated-bound, diverged) is not the
//! first screen's verdict of a live loop (`flexjoint_report::Verdict`).
//!
//! ```
//! use flexjoint_control::config::Config;
//! use flexjoint_control::robust::{evaluate, Axis, Point, RunClass, Thresholds};
//!
//! let mut base = Config::default();
//! base.sim.duration = 2.0;
//! let stiff = Point::new(vec![(Axis::Stiffness, 1.1), (Axis::Mass, 0.9)]);
//! let cfg = stiff.apply(&base).unwrap();
//! assert_eq!(cfg.plant.stiffness, 1.1 * base.plant.stiffness);
//! let out = evaluate(&cfg, &Thresholds::default());
//! assert_ne!(out.class, RunClass::Diverged);
//! ```

use serde::{Deserialize, Serialize};

use crate::compare;
use crate::config::{Config, ConfigError};
use crate::fault::{FaultKind, FaultSpec};
use crate::names;
use crate::sim::{Metrics, Simulation};

/// One dimension of the parameter space.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Axis {
    /// Link mass M: a factor.
    Mass,
    /// Distance to the link's centre of mass l: a factor.
    ComLength,
    /// Joint stiffness k: a factor.
    Stiffness,
    /// Link inertia Ja: a factor.
    LinkInertia,
    /// Motor inertia Jm: a factor.
    MotorInertia,
    /// Motor friction Fm: a factor.
    MotorFriction,
    /// Link friction Fa: a factor (0 in the paper's plant, and a factor
    /// of 0 is 0: set `plant.link_friction` in the base to vary it).
    LinkFriction,
    /// The control rate (Hz).
    Rate,
    /// A one-period torque delay: on when the value is ≥ 0.5.
    Delay,
    /// The probability that a period's torque is lost (hold-last).
    MissRate,
    /// Encoder counts per revolution (0: none).
    Encoder,
    /// Sensor noise σ (rad).
    Noise,
}

impl Axis {
    pub const ALL: [(&'static str, Axis); 12] = [
        ("mass", Axis::Mass),
        ("com-length", Axis::ComLength),
        ("stiffness", Axis::Stiffness),
        ("link-inertia", Axis::LinkInertia),
        ("motor-inertia", Axis::MotorInertia),
        ("motor-friction", Axis::MotorFriction),
        ("link-friction", Axis::LinkFriction),
        ("rate", Axis::Rate),
        ("delay", Axis::Delay),
        ("miss-rate", Axis::MissRate),
        ("encoder", Axis::Encoder),
        ("noise", Axis::Noise),
    ];

    /// The physical constants, the default Monte Carlo's axes.
    pub const PHYSICAL: [Axis; 7] = [
        Axis::Mass,
        Axis::ComLength,
        Axis::Stiffness,
        Axis::LinkInertia,
        Axis::MotorInertia,
        Axis::MotorFriction,
        Axis::LinkFriction,
    ];

    /// What a Monte Carlo varies unless told: the physical constants of
    /// the paper's plant but its link friction, which is 0 there (and a
    /// factor of 0 stays 0).
    pub const VARIED_BY_DEFAULT: &'static [Axis] = Self::PHYSICAL.split_at(6).0;

    pub fn name(self) -> &'static str {
        names::name_of(&Self::ALL, self)
    }

    /// Whether the value is a factor of the base's constant.
    pub fn is_factor(self) -> bool {
        Self::PHYSICAL.contains(&self)
    }

    /// The smallest value that makes a valid plant or loop.
    fn valid(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Axis::Rate => v > 0.0,
                Axis::MissRate => (0.0..=1.0).contains(&v),
                Axis::Encoder => v == 0.0 || v >= 1.0,
                Axis::Delay | Axis::Noise => v >= 0.0,
                // Masses, lengths, stiffness, inertias: > 0; frictions ≥ 0.
                Axis::MotorFriction | Axis::LinkFriction => v >= 0.0,
                _ => v > 0.0,
            }
    }
}

impl std::str::FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        names::find(&Self::ALL, s)
            .ok_or_else(|| format!("unknown axis '{s}' (one of {})", names::list(&Self::ALL)))
    }
}

/// Values on some axes; the others keep the base's.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Point(pub Vec<(Axis, f64)>);

impl Point {
    pub fn new(values: Vec<(Axis, f64)>) -> Self {
        Self(values)
    }

    pub fn get(&self, axis: Axis) -> Option<f64> {
        self.0.iter().find(|(a, _)| *a == axis).map(|(_, v)| *v)
    }

    /// The base with this point's values; refused naming the axis when a
    /// value makes no plant (a factor ≤ 0, a probability above 1).
    pub fn apply(&self, base: &Config) -> Result<Config, ConfigError> {
        let mut cfg = base.clone();
        for &(axis, v) in &self.0 {
            if !axis.valid(v) {
                return Err(ConfigError::Invalid {
                    key: axis.name(),
                    value: v.to_string(),
                    why: "is outside the axis' range (factors > 0, frictions ≥ 0, miss-rate in [0, 1], encoder 0 or ≥ 1)",
                });
            }
            let p = &mut cfg.plant;
            let on = |kind, value| FaultSpec {
                kind,
                value,
                at: 0.0,
                until: None,
            };
            match axis {
                Axis::Mass => p.mass *= v,
                Axis::ComLength => p.com_length *= v,
                Axis::Stiffness => p.stiffness *= v,
                Axis::LinkInertia => p.link_inertia *= v,
                Axis::MotorInertia => p.motor_inertia *= v,
                Axis::MotorFriction => p.motor_friction *= v,
                Axis::LinkFriction => p.link_friction *= v,
                Axis::Rate => cfg.sim.rate = v,
                Axis::Delay if v >= 0.5 => cfg.faults.push(on(FaultKind::TorqueDelay, 0.0)),
                Axis::MissRate if v > 0.0 => cfg.faults.push(on(FaultKind::TorqueDrop, v)),
                Axis::Encoder if v > 0.0 => cfg.faults.push(on(FaultKind::Encoder, v)),
                Axis::Noise if v > 0.0 => cfg.faults.push(on(FaultKind::SensorNoise, v)),
                Axis::Delay | Axis::MissRate | Axis::Encoder | Axis::Noise => {}
            }
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

/// What a run is judged by.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Tracked: RMS of `y − yr` after settle at most this (rad).
    pub track_rms: f64,
    /// Diverged: a value not finite, or `|y − yr|` after settle above this (rad).
    pub diverged_max: f64,
    /// Saturated-bound: the torque limit active in more than this share of
    /// the periods after settle.
    pub saturated: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            track_rms: 0.25,
            diverged_max: 10.0,
            saturated: 0.5,
        }
    }
}

/// The class of one run, worst first (written as its `verdict` in
/// `robust.json` and `runs.csv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RunClass {
    Diverged,
    SaturatedBound,
    /// Finite and mostly unsaturated, but outside the tracking threshold.
    Untracked,
    Tracked,
}

impl RunClass {
    pub const ALL: [RunClass; 4] = [
        RunClass::Diverged,
        RunClass::SaturatedBound,
        RunClass::Untracked,
        RunClass::Tracked,
    ];

    pub fn name(self) -> &'static str {
        match self {
            RunClass::Diverged => "diverged",
            RunClass::SaturatedBound => "saturated-bound",
            RunClass::Untracked => "untracked",
            RunClass::Tracked => "tracked",
        }
    }
}

/// One run's figures and class.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    #[serde(rename = "verdict")]
    pub class: RunClass,
    /// RMS and max of `|y − yr|` after settle (rad).
    pub track_rms: f64,
    pub track_max: f64,
    /// TV of u per second on the transient `[0, 2)` s and after settle.
    pub tv_transient: f64,
    pub tv_steady: f64,
    /// Share of the periods after settle with the torque limit active.
    pub saturated_steady: f64,
    /// Share of all periods with the torque limit active.
    pub saturated: f64,
    /// Max of `|q1 − q̂1|` after settle (rad): the observer's link angle.
    pub observer_link_max: f64,
}

/// Runs `cfg` offline and judges it.
pub fn evaluate(cfg: &Config, th: &Thresholds) -> Outcome {
    evaluate_in_detail(cfg, th).0
}

/// What a user of the arm reads of a run beyond its [`Outcome`], which
/// judges the motor angle the paper tracks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Detail {
    /// RMS of the link's error `q1 − yr` after settle (rad): the arm's
    /// tracking, its spring's deflection under gravity included.
    pub link_rms: f64,
    /// Max of `|u|` over the whole run, the start-up included (N·m).
    pub u_peak: f64,
}

impl Detail {
    /// A run that diverged or could not be made.
    pub const DIVERGED: Detail = Detail {
        link_rms: f64::INFINITY,
        u_peak: f64::INFINITY,
    };
}

/// [`evaluate`] with the run's [`Detail`].
pub fn evaluate_in_detail(cfg: &Config, th: &Thresholds) -> (Outcome, Detail) {
    match Simulation::new(cfg) {
        Ok(sim) => {
            let run = sim.run();
            let steady = crate::sim::steady(&run.rows, cfg.sim.settle());
            let (mut n, mut at_limit, mut link_sq) = (0u64, 0u64, 0.0);
            for r in steady {
                n += 1;
                at_limit += u64::from(r.saturated);
                link_sq += (r.q[0] - r.yr).powi(2);
            }
            let saturated_steady = at_limit as f64 / n.max(1) as f64;
            let outcome = judge(&run.metrics, saturated_steady, th);
            if outcome.class == RunClass::Diverged {
                return (outcome, Detail::DIVERGED);
            }
            let u_peak = run
                .rows
                .iter()
                .map(|r| r.u.abs())
                .fold(0.0, compare::nan_max);
            let link_rms = (link_sq / n.max(1) as f64).sqrt();
            (outcome, Detail { link_rms, u_peak })
        }
        // A point whose design fails (a non-Hurwitz observer) tracks nothing.
        Err(_) => (Outcome::diverged(), Detail::DIVERGED),
    }
}

impl Outcome {
    /// What a run that diverged (or could not be made) is judged as.
    pub fn diverged() -> Self {
        Self {
            class: RunClass::Diverged,
            track_rms: f64::INFINITY,
            track_max: f64::INFINITY,
            tv_transient: f64::INFINITY,
            tv_steady: f64::INFINITY,
            saturated_steady: 1.0,
            saturated: 1.0,
            observer_link_max: f64::INFINITY,
        }
    }
}

fn judge(m: &Metrics, saturated_steady: f64, th: &Thresholds) -> Outcome {
    let finite = m.finite && m.tracking.rms.is_finite();
    if !finite || m.tracking.max > th.diverged_max {
        return Outcome {
            track_rms: if finite {
                m.tracking.rms
            } else {
                f64::INFINITY
            },
            track_max: if finite {
                m.tracking.max
            } else {
                f64::INFINITY
            },
            ..Outcome::diverged()
        };
    }
    let class = if saturated_steady > th.saturated {
        RunClass::SaturatedBound
    } else if m.tracking.rms <= th.track_rms {
        RunClass::Tracked
    } else {
        RunClass::Untracked
    };
    Outcome {
        class,
        track_rms: m.tracking.rms,
        track_max: m.tracking.max,
        tv_transient: m.chattering.transient,
        tv_steady: m.chattering.steady,
        saturated_steady,
        saturated: m.saturated_fraction,
        observer_link_max: m.observer_error.link_angle_max,
    }
}

/// p5, p50, p95 and max of a figure over a set of runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    pub p5: f64,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

pub use crate::quantile::nearest_rank;

/// Nearest-rank quantiles of the finite values ([`crate::quantile`]).
pub fn quantiles(v: Vec<f64>) -> Option<Quantiles> {
    let v = crate::quantile::sorted_finite(v);
    let at = |q: f64| nearest_rank(&v, q);
    (!v.is_empty()).then(|| Quantiles {
        p5: at(0.05),
        p50: at(0.5),
        p95: at(0.95),
        max: v[v.len() - 1],
    })
}

/// What `bench tune` minimises over a set of plants: per run
/// `track_rms + w · tv_steady + saturation_weight · max(0, saturated −
/// saturation_allowed)`, a diverged run costing [`Cost::DIVERGED`]; the
/// set's cost is the mean.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Cost {
    /// rad per N·m/s of steady TV of u: 10⁻³ makes the paper's Fig. 1
    /// chattering (≈ 18 N·m/s) worth 0.018 rad of RMS.
    pub w: f64,
    pub saturation_weight: f64,
    /// Share of the periods at the torque limit that costs nothing (the
    /// start-up transient saturates).
    pub saturation_allowed: f64,
}

impl Default for Cost {
    fn default() -> Self {
        Self {
            w: 1e-3,
            saturation_weight: 10.0,
            saturation_allowed: 0.02,
        }
    }
}

impl Cost {
    /// What a diverged run costs: far above any tracked one.
    pub const DIVERGED: f64 = 100.0;

    pub fn of(&self, o: &Outcome) -> f64 {
        if o.class == RunClass::Diverged {
            return Self::DIVERGED;
        }
        o.track_rms
            + self.w * o.tv_steady
            + self.saturation_weight * (o.saturated - self.saturation_allowed).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn short() -> Config {
        let mut c = Config::default();
        c.sim.duration = 4.0;
        c
    }

    #[test]
    fn a_point_scales_the_physical_constants_and_switches_the_loop_faults_on() {
        let base = short();
        let p = Point::new(vec![
            (Axis::MotorInertia, 1.2),
            (Axis::Rate, 2000.0),
            (Axis::Delay, 1.0),
            (Axis::MissRate, 0.01),
            (Axis::Encoder, 4096.0),
            (Axis::Noise, 0.0),
        ]);
        let c = p.apply(&base).unwrap();
        assert_eq!(c.plant.motor_inertia, 1.2 * base.plant.motor_inertia);
        // Km = k / Jm follows; the controller's model does not move.
        assert_eq!(c.plant.coeffs().km, base.plant.coeffs().km / 1.2);
        assert_eq!(c.model, base.model);
        assert_eq!(c.sim.rate, 2000.0);
        let kinds: Vec<FaultKind> = c.faults.iter().map(|f| f.kind).collect();
        assert_eq!(
            kinds,
            [
                FaultKind::TorqueDelay,
                FaultKind::TorqueDrop,
                FaultKind::Encoder
            ]
        );
    }

    #[test]
    fn a_value_outside_an_axis_is_refused_by_name() {
        for (axis, v) in [
            (Axis::Stiffness, 0.0),
            (Axis::MissRate, 1.5),
            (Axis::Encoder, 0.5),
        ] {
            let e = Point::new(vec![(axis, v)]).apply(&short()).unwrap_err();
            assert!(e.to_string().starts_with(axis.name()), "{e}");
        }
        assert!("stifness"
            .parse::<Axis>()
            .unwrap_err()
            .contains("stiffness"));
    }

    #[test]
    fn the_classes_follow_the_thresholds() {
        let base = short();
        let nominal = evaluate(&base, &Thresholds::default());
        assert!(nominal.track_rms.is_finite());
        let strict = Thresholds {
            track_rms: nominal.track_rms / 2.0,
            ..Thresholds::default()
        };
        assert_eq!(evaluate(&base, &strict).class, RunClass::Untracked);
        let loose = Thresholds {
            track_rms: nominal.track_rms * 2.0,
            ..Thresholds::default()
        };
        assert_eq!(evaluate(&base, &loose).class, RunClass::Tracked);
        // A torque limit far below gravity's load holds the limit throughout.
        let mut weak = base.clone();
        weak.controller.u_max = 0.5;
        assert_eq!(
            evaluate(&weak, &Thresholds::default()).class,
            RunClass::SaturatedBound
        );
    }

    #[test]
    fn the_cost_adds_chattering_and_saturation_and_caps_divergence() {
        let o = Outcome {
            class: RunClass::Tracked,
            track_rms: 0.1,
            track_max: 0.2,
            tv_transient: 300.0,
            tv_steady: 20.0,
            saturated_steady: 0.0,
            saturated: 0.12,
            observer_link_max: 0.01,
        };
        let c = Cost::default();
        assert!((c.of(&o) - (0.1 + 0.02 + 10.0 * 0.1)).abs() < 1e-12);
        assert_eq!(c.of(&Outcome::diverged()), Cost::DIVERGED);
    }
}
