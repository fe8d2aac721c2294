//! Every parameter of a run, as one TOML document with the paper's values as
//! defaults.
//!
//! Unknown keys, wrong types, non-finite numbers, non-positive masses or
//! inertias and non-Hurwitz designs are refused with an error naming the key.
//!
//! ```
//! let cfg = flexjoint_control::config::Config::from_toml_str("[controller]\nphi = 5.0\n").unwrap();
//! assert_eq!(cfg.controller.phi, 5.0);
//! let err = flexjoint_control::config::Config::from_toml_str("[plant]\nmotor_inertia = -1.0\n").unwrap_err();
//! assert!(err.to_string().contains("plant.motor_inertia"));
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::adapt::LambdaModification;
use crate::controller::SlidingController;
use crate::design::{self, Design, DesignError, Uncertainty};
use crate::law::adrc::{AdrcConfig, AdrcGains};
use crate::law::composite::{CompositeConfig, CompositeGains};
use crate::law::lqg::{LqgConfig, LqgWeights};
use crate::law::pd_gravity::{GravityCompensation, PdGravityConfig, PdGravityGains};
use crate::law::{Adrc, Composite, Law, LawKind, Lqg, PdGravity};
use crate::model::{FlexJointCoeffs, ParameterTerm, PhysicalParams, Plant, Preset};
use crate::observer::SlidingObserver;
use crate::reference::Reference;
use crate::step::ObserverController;
use crate::switching::{Switching, SwitchingKind};
use crate::Vec4;

/// Highest control rate accepted (Hz): a 1 µs period.
///
/// The loop schedules in whole nanoseconds ([`SimConfig::period_ns`], rounded
/// so that rates such as 3 kHz are accepted) while the physics and the
/// observer integrate over the exact `1 / rate`, as `bench sim` does; up to
/// 1 MHz the two differ by at most 0.05 %, and nothing accumulates. Above it
/// a cycle no longer fits in the period. The processes also refuse a period
/// shorter than the clock's resolution.
pub const MAX_RATE_HZ: f64 = 1.0e6;

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("config {origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{key} = {value}: {why}")]
    Invalid {
        key: &'static str,
        value: String,
        why: &'static str,
    },
    #[error(transparent)]
    Design(#[from] DesignError),
    #[error("faults: {0}")]
    Fault(#[from] crate::fault::FaultError),
}

/// The true plant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// `physical` (Km = k/Jm) or `printed` (Km = 4500).
    pub preset: Preset,
    pub mass: f64,
    pub gravity: f64,
    pub com_length: f64,
    pub stiffness: f64,
    pub link_inertia: f64,
    pub motor_inertia: f64,
    pub motor_friction: f64,
    pub link_friction: f64,
    /// Overrides Km whatever the preset.
    pub km: Option<f64>,
    /// Initial state `[q1, q1', q2, q2']`.
    pub x0: [f64; 4],
    /// π of the parameter term `b βᵀ(y, u) π`, β = [y, u] (0: no term).
    pub pi: [f64; 2],
    /// RK4 sub-steps per control period.
    pub substeps: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        let p = PhysicalParams::default();
        Self {
            preset: Preset::Physical,
            mass: p.mass,
            gravity: p.gravity,
            com_length: p.com_length,
            stiffness: p.stiffness,
            link_inertia: p.link_inertia,
            motor_inertia: p.motor_inertia,
            motor_friction: p.motor_friction,
            link_friction: p.link_friction,
            km: None,
            x0: [0.0; 4],
            pi: [0.0; 2],
            substeps: 4,
        }
    }
}

impl PlantConfig {
    pub fn physical(&self) -> PhysicalParams {
        PhysicalParams {
            mass: self.mass,
            gravity: self.gravity,
            com_length: self.com_length,
            stiffness: self.stiffness,
            link_inertia: self.link_inertia,
            motor_inertia: self.motor_inertia,
            motor_friction: self.motor_friction,
            link_friction: self.link_friction,
        }
    }

    /// The coefficients of the true plant's equations.
    pub fn coeffs(&self) -> FlexJointCoeffs {
        FlexJointCoeffs::from_physical(&self.physical(), self.km.or(self.preset.km_override()))
    }
}

/// The model the observer and controller assume (the paper's hatted values).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    pub jm: f64,
    pub ma: f64,
    pub ka: f64,
    pub km: f64,
    pub bm: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        let c = FlexJointCoeffs::paper_estimates();
        Self {
            jm: c.jm,
            ma: c.ma,
            ka: c.ka,
            km: c.km,
            bm: c.bm,
        }
    }
}

impl ModelConfig {
    pub fn coeffs(&self) -> FlexJointCoeffs {
        FlexJointCoeffs {
            ma: self.ma,
            ka: self.ka,
            km: self.km,
            bm: self.bm,
            ba: 0.0,
            jm: self.jm,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverConfig {
    /// Hurwitz coefficients `[1, b2, b3, b4]` (eq. 7); also the π term's direction.
    pub b: [f64; 4],
    /// σ of eq. (20).
    pub sigma: f64,
    /// θ of eq. (29).
    pub theta: f64,
    /// θ1 of eq. (29).
    pub theta1: f64,
    pub switching: SwitchingKind,
    /// k_o, slope of the switching function.
    pub k: f64,
    /// λ-modification of θ on or off.
    pub adapt: bool,
    pub lambda: f64,
    pub vartheta: f64,
    /// The observer's estimate π̂ of the parameter term.
    pub pi_hat: [f64; 2],
    /// Initial estimate ẑ(0).
    pub z0: [f64; 4],
    /// RK4 sub-steps per control period.
    pub substeps: u32,
}

impl Default for ObserverConfig {
    fn default() -> Self {
        Self {
            b: [1.0, 3.0, 3.0, 1.0],
            sigma: 10.0,
            theta: 50.0,
            theta1: 1.0,
            switching: SwitchingKind::Tanh,
            k: 0.5,
            adapt: true,
            lambda: 1.0,
            vartheta: 1.0,
            pi_hat: [0.0; 2],
            z0: [0.0; 4],
            substeps: 1,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// ξ of eq. (60).
    pub xi: f64,
    /// φ of eq. (61); not given in the paper.
    pub phi: f64,
    pub switching: SwitchingKind,
    /// k_c, slope of the switching function.
    pub k: f64,
    /// η(0).
    pub eta0: f64,
    /// λ-modification of η on or off.
    pub adapt: bool,
    pub lambda: f64,
    pub vartheta: f64,
    /// Torque limit (N·m); `inf` for none. Not given in the paper. Every
    /// law's.
    pub u_max: f64,
    /// The law (`paper` unless set: then the key is not written, and a
    /// configuration of the paper's law reads and writes as it always did).
    #[serde(skip_serializing_if = "LawKind::is_paper")]
    pub law: LawKind,
    /// `[controller.pd-gravity]`: that law's gains (designed when unset).
    #[serde(rename = "pd-gravity", skip_serializing_if = "Option::is_none")]
    pub pd_gravity: Option<PdGravityConfig>,
    /// `[controller.lqg]`: that law's weights (the literature's when unset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lqg: Option<LqgConfig>,
    /// `[controller.adrc]`: that law's bandwidths (designed when unset).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adrc: Option<AdrcConfig>,
    /// `[controller.singular-perturbation]`: that law's gains (designed when unset).
    #[serde(
        rename = "singular-perturbation",
        skip_serializing_if = "Option::is_none"
    )]
    pub singular_perturbation: Option<CompositeConfig>,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            xi: 10.0,
            phi: DEFAULT_PHI,
            switching: SwitchingKind::Tanh,
            k: 0.25,
            eta0: 50.0,
            adapt: true,
            lambda: 1.0,
            vartheta: 1.0,
            u_max: DEFAULT_U_MAX,
            law: LawKind::Paper,
            pd_gravity: None,
            lqg: None,
            adrc: None,
            singular_perturbation: None,
        }
    }
}

/// φ chosen for the project (docs/reproduction.md shows its effect).
pub const DEFAULT_PHI: f64 = 10.0;
/// u_max chosen for the project (docs/reproduction.md shows its effect).
pub const DEFAULT_U_MAX: f64 = 50.0;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Control rate (Hz).
    pub rate: f64,
    /// Run length (s).
    pub duration: f64,
    /// Start of the steady-state window of the metrics (s); unset: 5 s, or
    /// half the run when that is shorter (see [`SimConfig::settle`]).
    pub settle: Option<f64>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            rate: 1000.0,
            duration: 10.0,
            settle: None,
        }
    }
}

impl SimConfig {
    pub fn period(&self) -> f64 {
        1.0 / self.rate
    }

    /// The period of the loop's wall-clock schedule, in whole nanoseconds
    /// (within 0.05 % of [`SimConfig::period`]: see [`MAX_RATE_HZ`]).
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate).round() as u64
    }

    /// The steady window's start: as set, else 5 s or half a shorter run.
    pub fn settle(&self) -> f64 {
        self.settle
            .unwrap_or(DEFAULT_SETTLE.min(self.duration / 2.0))
    }

    /// Number of control periods in the run.
    pub fn cycles(&self) -> u64 {
        (self.duration * self.rate).round() as u64
    }
}

/// Default start of the steady window (s).
pub const DEFAULT_SETTLE: f64 = 5.0;

/// Uncertainty bounds α, ε, φ of (16)-(17) and μ of (37), for `bench design`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoundsConfig {
    pub alpha: f64,
    pub epsilon: f64,
    pub phi: f64,
    pub mu: f64,
}

impl Default for BoundsConfig {
    fn default() -> Self {
        Self {
            alpha: 1.0,
            epsilon: 0.1,
            phi: 1.0,
            mu: 1.0,
        }
    }
}

/// One run's parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub plant: PlantConfig,
    pub model: ModelConfig,
    pub observer: ObserverConfig,
    pub controller: ControllerConfig,
    pub reference: Reference,
    pub sim: SimConfig,
    pub bounds: BoundsConfig,
    /// Faults switched on in the plant during the run (`[[faults]]`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<crate::fault::FaultSpec>,
}

/// The paper's two figures (model.md §5).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// k_o = 0.5, k_c = 0.25: "response without chattering".
    Fig1,
    /// k_o = k_c = 50: "chattering during the transient time of the observer".
    Fig2,
}

impl std::str::FromStr for Scenario {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fig1" => Ok(Self::Fig1),
            "fig2" => Ok(Self::Fig2),
            o => Err(format!("unknown scenario '{o}' (expected fig1 or fig2)")),
        }
    }
}

impl Scenario {
    /// The figure's gains, all of those `bench tune` may move: so that
    /// `--config tuned.toml --scenario fig1` (a plant of a tuned run's
    /// worst case, say) runs the paper's gains, not a mix of the two.
    pub fn apply(self, cfg: &mut Config) {
        let paper = Config::default();
        cfg.controller.xi = paper.controller.xi;
        cfg.controller.phi = paper.controller.phi;
        cfg.observer.sigma = paper.observer.sigma;
        cfg.observer.b = paper.observer.b;
        let (ko, kc) = match self {
            Scenario::Fig1 => (0.5, 0.25),
            Scenario::Fig2 => (50.0, 50.0),
        };
        cfg.observer.k = ko;
        cfg.controller.k = kc;
        cfg.observer.lambda = 1.0;
        cfg.observer.vartheta = 1.0;
        cfg.controller.lambda = 1.0;
        cfg.controller.vartheta = 1.0;
    }
}

fn check(key: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), ConfigError> {
    if value.is_nan() || !ok {
        Err(ConfigError::Invalid {
            key,
            value: format!("{value}"),
            why,
        })
    } else {
        Ok(())
    }
}

fn positive(key: &'static str, v: f64) -> Result<(), ConfigError> {
    check(
        key,
        v,
        v.is_finite() && v > 0.0,
        "must be a positive finite number",
    )
}

fn non_negative(key: &'static str, v: f64) -> Result<(), ConfigError> {
    check(
        key,
        v,
        v.is_finite() && v >= 0.0,
        "must be a finite number ≥ 0",
    )
}

fn finite(key: &'static str, v: f64) -> Result<(), ConfigError> {
    check(key, v, v.is_finite(), "must be a finite number")
}

fn finite_all(key: &'static str, vs: &[f64]) -> Result<(), ConfigError> {
    match vs.iter().find(|v| !v.is_finite()) {
        Some(_) => Err(ConfigError::Invalid {
            key,
            value: format!("{vs:?}"),
            why: "every element must be a finite number",
        }),
        None => Ok(()),
    }
}

fn substeps(key: &'static str, n: u32) -> Result<(), ConfigError> {
    if (1..=10_000).contains(&n) {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key,
            value: n.to_string(),
            why: "must be between 1 and 10000",
        })
    }
}

impl Config {
    /// Parses and validates a TOML document.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        Self::parse(text, "<string>")
    }

    /// Reads, parses and validates a TOML file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_string(),
            message: e.to_string(),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("every field of Config serialises")
    }

    /// Checks every value; the error names the first bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_plant()?;
        self.validate_law()?;
        self.validate_reference()?;
        self.validate_run()
    }

    fn validate_plant(&self) -> Result<(), ConfigError> {
        // Masses, lengths, stiffness and inertias must be > 0 (the model
        // divides by them, or the plant is not a flexible joint); gravity and
        // frictions may be 0 (a horizontal arm, a frictionless joint: the
        // paper's link has no friction) but never negative.
        let p = &self.plant;
        positive("plant.mass", p.mass)?;
        non_negative("plant.gravity", p.gravity)?;
        positive("plant.com_length", p.com_length)?;
        positive("plant.stiffness", p.stiffness)?;
        positive("plant.link_inertia", p.link_inertia)?;
        positive("plant.motor_inertia", p.motor_inertia)?;
        non_negative("plant.motor_friction", p.motor_friction)?;
        non_negative("plant.link_friction", p.link_friction)?;
        if let Some(km) = p.km {
            positive("plant.km", km)?;
        }
        finite_all("plant.x0", &p.x0)?;
        finite_all("plant.pi", &p.pi)?;
        substeps("plant.substeps", p.substeps)?;
        Ok(())
    }

    /// The model, observer and controller.
    fn validate_law(&self) -> Result<(), ConfigError> {
        let m = &self.model;
        positive("model.jm", m.jm)?;
        non_negative("model.ma", m.ma)?;
        positive("model.ka", m.ka)?;
        positive("model.km", m.km)?;
        non_negative("model.bm", m.bm)?;

        let o = &self.observer;
        finite_all("observer.b", &o.b)?;
        design::validate_observer(&o.b, o.sigma, o.theta, o.theta1)?;
        positive("observer.k", o.k)?;
        non_negative("observer.lambda", o.lambda)?;
        non_negative("observer.vartheta", o.vartheta)?;
        finite_all("observer.pi_hat", &o.pi_hat)?;
        finite_all("observer.z0", &o.z0)?;
        substeps("observer.substeps", o.substeps)?;

        let c = &self.controller;
        positive("controller.xi", c.xi)?;
        non_negative("controller.phi", c.phi)?;
        positive("controller.k", c.k)?;
        non_negative("controller.eta0", c.eta0)?;
        non_negative("controller.lambda", c.lambda)?;
        non_negative("controller.vartheta", c.vartheta)?;
        check(
            "controller.u_max",
            c.u_max,
            c.u_max > 0.0,
            "must be a positive number (inf for no limit)",
        )?;
        self.validate_baselines()
    }

    /// Each baseline's table: refused when it is not the law's, so that a
    /// gain set for another law is not silently unused; the law's gains
    /// checked as they will run (designed ones too).
    fn validate_baselines(&self) -> Result<(), ConfigError> {
        let c = &self.controller;
        for (table, key, law) in [
            (
                c.pd_gravity.is_some(),
                "controller.pd-gravity",
                LawKind::PdGravity,
            ),
            (c.lqg.is_some(), "controller.lqg", LawKind::Lqg),
            (c.adrc.is_some(), "controller.adrc", LawKind::Adrc),
            (
                c.singular_perturbation.is_some(),
                "controller.singular-perturbation",
                LawKind::SingularPerturbation,
            ),
        ] {
            if table && c.law != law {
                return Err(ConfigError::Invalid {
                    key,
                    value: format!("(a table, with controller.law = {})", c.law.name()),
                    why: "is another law's table: set controller.law to its law or leave it out",
                });
            }
        }
        if c.law == LawKind::Lqg {
            for (key, v) in LqgWeights::from_config(&c.lqg.unwrap_or_default()).entries() {
                positive(key, v)?;
            }
        }
        if c.law == LawKind::Adrc {
            let g = AdrcGains::from_config(&c.adrc.unwrap_or_default(), &self.model.coeffs());
            for (key, v) in g.entries() {
                positive(key, v)?;
            }
        }
        if c.law == LawKind::SingularPerturbation {
            let g = CompositeGains::from_config(
                &c.singular_perturbation.unwrap_or_default(),
                &self.model.coeffs(),
            );
            for (key, v) in g.entries() {
                positive(key, v)?;
            }
        }
        if c.law == LawKind::PdGravity {
            let g = PdGravityGains::from_config(
                &c.pd_gravity.unwrap_or_default(),
                &self.model.coeffs(),
            );
            let [kp, kd, bandwidth] = g.entries();
            positive(kp.0, kp.1)?;
            non_negative(kd.0, kd.1)?;
            positive(bandwidth.0, bandwidth.1)?;
            let ratio = GravityCompensation::new(&self.model.coeffs()).ratio;
            check(
                "model (M̂a Ĵa / k̂ of pd-gravity's compensation)",
                ratio,
                ratio < 1.0,
                "must be < 1: the on-line gravity compensation needs a joint stiffer than gravity (k̂ > M̂gl)",
            )?;
        }
        Ok(())
    }

    fn validate_reference(&self) -> Result<(), ConfigError> {
        match self.reference {
            Reference::Cosine {
                offset,
                amplitude,
                omega,
            } => {
                finite("reference.offset", offset)?;
                finite("reference.amplitude", amplitude)?;
                finite("reference.omega", omega)?;
            }
            Reference::Step {
                initial,
                final_value,
                at,
            } => {
                finite("reference.initial", initial)?;
                finite("reference.final", final_value)?;
                non_negative("reference.at", at)?;
            }
            Reference::Chirp {
                offset,
                amplitude,
                f0,
                f1,
                sweep,
            } => {
                finite("reference.offset", offset)?;
                finite("reference.amplitude", amplitude)?;
                non_negative("reference.f0", f0)?;
                non_negative("reference.f1", f1)?;
                positive("reference.sweep", sweep)?;
            }
        }
        Ok(())
    }

    /// The run: rate, duration, settle, bounds, faults.
    fn validate_run(&self) -> Result<(), ConfigError> {
        let s = &self.sim;
        check(
            "sim.rate",
            s.rate,
            s.rate.is_finite() && s.rate > 0.0 && s.rate <= MAX_RATE_HZ,
            "must be a positive rate in Hz, at most 1000000",
        )?;
        check(
            "sim.duration",
            s.duration,
            s.duration.is_finite() && s.duration >= s.period(),
            "must be finite and at least one control period",
        )?;
        if let Some(settle) = s.settle {
            check(
                "sim.settle",
                settle,
                settle.is_finite() && settle >= 0.0 && settle < s.duration,
                "must be ≥ 0 and shorter than sim.duration",
            )?;
        }

        let b = &self.bounds;
        non_negative("bounds.alpha", b.alpha)?;
        non_negative("bounds.epsilon", b.epsilon)?;
        non_negative("bounds.phi", b.phi)?;
        positive("bounds.mu", b.mu)?;
        for f in &self.faults {
            f.validate()?;
            if f.at >= s.duration {
                return Err(crate::fault::FaultError::AfterTheEnd {
                    fault: f.to_string(),
                    duration: s.duration,
                }
                .into());
            }
        }
        Ok(())
    }

    /// The gain design these parameters give.
    pub fn design(&self) -> Result<Design, ConfigError> {
        let o = &self.observer;
        let b = &self.bounds;
        Ok(Design::new(
            o.b,
            o.sigma,
            o.theta,
            o.theta1,
            self.controller.xi,
            Uncertainty {
                alpha: b.alpha,
                epsilon: b.epsilon,
                phi: b.phi,
                mu: b.mu,
            },
        )?)
    }

    /// The true plant, at its initial state.
    pub fn build_plant(&self) -> Plant {
        let p = &self.plant;
        Plant::new(
            p.coeffs(),
            ParameterTerm {
                b: Vec4::from(self.observer.b),
                pi: p.pi,
            },
            Vec4::from(p.x0),
            p.substeps,
        )
    }

    pub fn build_observer(&self) -> SlidingObserver {
        let o = &self.observer;
        SlidingObserver {
            model: self.model.coeffs(),
            dynamics: crate::transform::ZDynamics::new(&self.model.coeffs()),
            l: Vec4::from(design::observer_gain(&o.b, o.sigma)),
            theta0: Vec4::from(design::switching_gains(o.theta, o.theta1)),
            switching: Switching {
                kind: o.switching,
                k: o.k,
            },
            adapt: LambdaModification {
                lambda: o.lambda,
                vartheta: o.vartheta,
                enabled: o.adapt,
            },
            term: ParameterTerm {
                b: Vec4::from(o.b),
                pi: o.pi_hat,
            },
        }
    }

    pub fn build_controller(&self) -> SlidingController {
        let c = &self.controller;
        SlidingController {
            jm: self.model.jm,
            xi: c.xi,
            phi: c.phi,
            switching: Switching {
                kind: c.switching,
                k: c.k,
            },
            adapt: LambdaModification {
                lambda: c.lambda,
                vartheta: c.vartheta,
                enabled: c.adapt,
            },
            eta0: c.eta0,
            u_max: c.u_max,
        }
    }

    /// A baseline's gains as its law runs them, `(key, value)`: its
    /// table's, the design on the model where the table leaves a key
    /// unset; empty for the paper's law and its ablations.
    pub fn baseline_gains(&self) -> Vec<(&'static str, f64)> {
        let (c, m) = (&self.controller, self.model.coeffs());
        match c.law {
            LawKind::PdGravity => {
                PdGravityGains::from_config(&c.pd_gravity.unwrap_or_default(), &m)
                    .entries()
                    .to_vec()
            }
            LawKind::Lqg => LqgWeights::from_config(&c.lqg.unwrap_or_default())
                .entries()
                .to_vec(),
            LawKind::Adrc => AdrcGains::from_config(&c.adrc.unwrap_or_default(), &m)
                .entries()
                .to_vec(),
            LawKind::SingularPerturbation => {
                CompositeGains::from_config(&c.singular_perturbation.unwrap_or_default(), &m)
                    .entries()
                    .to_vec()
            }
            LawKind::Paper | LawKind::PaperFrozenGains | LawKind::PaperNoSliding => Vec::new(),
        }
    }

    /// The law `[controller] law` chooses, the one the controller process
    /// and `bench sim` run.
    pub fn build_law(&self) -> Result<Law, ConfigError> {
        self.validate()?;
        match self.controller.law {
            LawKind::Paper | LawKind::PaperFrozenGains | LawKind::PaperNoSliding => {
                Ok(self.papers_law())
            }
            _ => self.build_baseline(),
        }
    }

    /// The paper's law, its adaptations or sliding term taken out as the
    /// ablation `[controller] law` names says.
    fn papers_law(&self) -> Law {
        let mut observer = self.build_observer();
        let mut controller = self.build_controller();
        if self.controller.law == LawKind::PaperFrozenGains {
            observer.adapt.enabled = false;
            controller.adapt.enabled = false;
        }
        if self.controller.law == LawKind::PaperNoSliding {
            controller.eta0 = 0.0;
            controller.adapt.enabled = false;
        }
        Law::Paper(ObserverController::new(
            observer,
            controller,
            self.reference,
            Vec4::from(self.observer.z0),
            self.sim.period(),
            self.observer.substeps,
        ))
    }

    /// A law that is not the paper's, on the model, from ẑ(0).
    fn build_baseline(&self) -> Result<Law, ConfigError> {
        let c = &self.controller;
        let z0 = Vec4::from(self.observer.z0);
        match c.law {
            LawKind::PdGravity => {
                let m = self.model.coeffs();
                let gains = PdGravityGains::from_config(&c.pd_gravity.unwrap_or_default(), &m);
                let law = PdGravity::new(gains, &m, self.reference, c.u_max, z0, self.sim.period())
                    .map_err(|_| ConfigError::Invalid {
                        key: "controller.pd-gravity.bandwidth",
                        value: gains.bandwidth.to_string(),
                        why: "is far past the sampling rate: its filter cannot be discretised",
                    })?;
                Ok(Law::PdGravity(law))
            }
            LawKind::Lqg => {
                let weights = LqgWeights::from_config(&c.lqg.unwrap_or_default());
                let m = self.model.coeffs();
                let lqg = Lqg::new(
                    &weights,
                    &m,
                    self.reference,
                    c.u_max,
                    z0,
                    self.sim.period(),
                    self.observer.substeps,
                )
                .map_err(|_| ConfigError::Invalid {
                    key: "controller.lqg",
                    value: format!("{weights:?}"),
                    why: "gives no design on the model (its Riccati iteration did not converge, or the model is far past the sampling rate)",
                })?;
                Ok(Law::Lqg(lqg))
            }
            LawKind::SingularPerturbation => {
                let m = self.model.coeffs();
                let gains =
                    CompositeGains::from_config(&c.singular_perturbation.unwrap_or_default(), &m);
                let law = Composite::new(
                    gains,
                    &m,
                    self.reference,
                    c.u_max,
                    z0,
                    self.sim.period(),
                    self.observer.substeps,
                )
                .map_err(|_| ConfigError::Invalid {
                    key: "controller.singular-perturbation",
                    value: format!("{gains:?}"),
                    why: "gives no predictor on the model (its Riccati iteration did not converge, or the model is far past the sampling rate)",
                })?;
                Ok(Law::SingularPerturbation(law))
            }
            LawKind::Adrc => {
                let m = self.model.coeffs();
                let gains = AdrcGains::from_config(&c.adrc.unwrap_or_default(), &m);
                let law = Adrc::new(gains, self.reference, c.u_max, z0, self.sim.period())
                    .map_err(|_| ConfigError::Invalid {
                        key: "controller.adrc",
                        value: format!("{gains:?}"),
                        why: "is far past the sampling rate: its observer cannot be discretised",
                    })?;
                Ok(Law::Adrc(law))
            }
            LawKind::Paper | LawKind::PaperFrozenGains | LawKind::PaperNoSliding => {
                Ok(self.papers_law())
            }
        }
    }

    /// The paper's observer-controller as configured, whatever the law.
    pub fn build_observer_controller(&self) -> Result<ObserverController, ConfigError> {
        self.validate()?;
        Ok(ObserverController::new(
            self.build_observer(),
            self.build_controller(),
            self.reference,
            Vec4::from(self.observer.z0),
            self.sim.period(),
            self.observer.substeps,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Config::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn defaults_round_trip_through_toml() {
        let cfg = Config::default();
        cfg.validate().unwrap();
        let back = Config::from_toml_str(&cfg.to_toml()).unwrap();
        assert_eq!(back, cfg);
    }

    #[test]
    fn a_scenario_sets_every_gain_on_a_tuned_configuration_and_leaves_the_plant() {
        let mut tuned = Config::default();
        tuned.controller.phi = 23.9;
        tuned.controller.xi = 16.2;
        tuned.observer.sigma = 20.0;
        tuned.observer.b = [1.0, 600.0, 120_000.0, 8e6];
        tuned.controller.lambda = 10.0;
        tuned.plant.stiffness = 100.0;
        let mut fig1 = Config::default();
        Scenario::Fig1.apply(&mut fig1);
        Scenario::Fig1.apply(&mut tuned);
        assert_eq!(tuned.controller, fig1.controller);
        assert_eq!(tuned.observer, fig1.observer);
        assert_eq!(tuned.plant.stiffness, 100.0);
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_named() {
        assert!(err("[plant]\nmas = 5.0\n").contains("mas"));
        assert!(err("[plantt]\n").contains("plantt"));
        assert!(err("[controller]\nphi = \"ten\"\n").contains("phi"));
        assert!(err("[reference]\nkind = \"cosine\"\noffset = 1.0\namplitude = 1.0\nomega = 2.0\nextra = 1\n").contains("extra"));
    }

    #[test]
    fn bad_values_are_named() {
        assert!(err("[plant]\nmass = nan\n").contains("plant.mass"));
        assert!(err("[plant]\nlink_inertia = 0.0\n").contains("plant.link_inertia"));
        assert!(err("[model]\njm = -0.06\n").contains("model.jm"));
        assert!(err("[sim]\nrate = 0.0\n").contains("sim.rate"));
        assert!(err("[sim]\nsettle = 20.0\n").contains("sim.settle"));
        assert!(err("[controller]\nu_max = nan\n").contains("controller.u_max"));
        assert!(err("[observer]\nb = [1.0, -1.0, 3.0, 1.0]\n").contains("observer.b"));
        assert!(err("[observer]\nsigma = -2.0\n").contains("observer.sigma"));
        assert!(err("[plant]\nx0 = [0.0, inf, 0.0, 0.0]\n").contains("plant.x0"));
        assert!(err("[plant]\nsubsteps = 0\n").contains("plant.substeps"));
    }

    #[test]
    fn presets_choose_km() {
        let mut cfg = Config::default();
        assert_eq!(cfg.plant.coeffs().km, 4000.0);
        cfg.plant.preset = Preset::Printed;
        assert_eq!(cfg.plant.coeffs().km, 4500.0);
        cfg.plant.km = Some(3000.0);
        assert_eq!(cfg.plant.coeffs().km, 3000.0);
        let parsed = Config::from_toml_str("[plant]\npreset = \"printed\"\n").unwrap();
        assert_eq!(parsed.plant.coeffs().km, 4500.0);
    }

    #[test]
    fn references_parse_by_kind() {
        let cfg = Config::from_toml_str(
            "[reference]\nkind = \"step\"\ninitial = 0.0\nfinal = 1.0\nat = 0.5\n",
        )
        .unwrap();
        assert_eq!(cfg.reference, Reference::default_step());
    }
}
