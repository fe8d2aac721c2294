//! The controller law as a choice: the paper's adaptive-gain smooth
//! sliding observer-controller (the default), its ablations, and the
//! baselines a practitioner would use instead on a flexible joint, all
//! behind the same per-period interface.
//!
//! Every law senses what the paper's does, the motor angle `y = q2` only,
//! and splits its period the same way: [`Law::output`] gives the torque at
//! the sample time from the law's own state (advanced over the last
//! period with the last sample), so a real-time caller computes it before
//! the sample arrives and publishes it at once; [`Law::advance`] then
//! integrates the law's estimator over the coming period with the
//! sample's angle and the torque held. Every law shares the reference,
//! the torque limit `controller.u_max` and its feedforward
//! ([`feedforward`]). Nothing here allocates.
//!
//! What a baseline writes in the telemetry's fields of the paper's law
//! (ẑ, θ, η, S) is said by each law's [`StepOutput`] and in
//! docs/wire-contract.md.

pub mod adrc;
pub mod composite;
pub mod kinematic;
pub mod lqg;
pub mod pd_gravity;
pub mod predictor;
pub mod riccati;

use serde::{Deserialize, Serialize};

use crate::reference::RefSample;
use crate::step::{ObserverController, StepOutput};

pub use adrc::Adrc;
pub use composite::Composite;
pub use lqg::Lqg;
pub use pd_gravity::PdGravity;

/// Which law `[controller] law = …` chooses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// The paper's observer-controller, as it is configured.
    #[default]
    Paper,
    /// The paper's law with both adaptations off: θ held at Θ, η at η(0).
    PaperFrozenGains,
    /// The paper's law without its sliding term: η ≡ 0 (the observer's
    /// own sliding and adaptation kept).
    PaperNoSliding,
    /// PD on the motor angle with on-line gravity compensation (De Luca,
    /// Siciliano and Zollo 2005), velocity from a kinematic filter.
    PdGravity,
    /// A steady Kalman predictor of the four states with LQR gains,
    /// gravity compensated on line.
    Lqg,
    /// Linear ADRC (Han 2009, Gao 2003): an extended state observer of
    /// the motor angle's total disturbance, cancelled.
    Adrc,
    /// The singular-perturbation composite law (Spong, Khorasani and
    /// Kokotović 1987) on `lqg`'s predictor.
    SingularPerturbation,
}

/// Every law by its configuration name.
pub const LAWS: [(&str, LawKind); 7] = [
    ("paper", LawKind::Paper),
    ("paper-frozen-gains", LawKind::PaperFrozenGains),
    ("paper-no-sliding", LawKind::PaperNoSliding),
    ("pd-gravity", LawKind::PdGravity),
    ("lqg", LawKind::Lqg),
    ("adrc", LawKind::Adrc),
    ("singular-perturbation", LawKind::SingularPerturbation),
];

impl LawKind {
    /// The default law (its key is left out of a written configuration,
    /// so that the paper's configurations stay byte for byte as they were).
    pub fn is_paper(&self) -> bool {
        *self == LawKind::Paper
    }

    pub fn name(self) -> &'static str {
        crate::names::name_of(&LAWS, self)
    }

    /// Whether the law is the paper's observer-controller (ablated or not).
    pub fn is_papers_own(self) -> bool {
        matches!(
            self,
            LawKind::Paper | LawKind::PaperFrozenGains | LawKind::PaperNoSliding
        )
    }
}

impl std::str::FromStr for LawKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        crate::names::find(&LAWS, s).ok_or_else(|| {
            format!(
                "unknown controller law '{s}' (known: {})",
                crate::names::list(&LAWS)
            )
        })
    }
}

/// One law with its state. An enum, not a trait object: the cycle calls
/// it without a pointer to chase, and every variant is `Clone` for a
/// restarted plant's fresh start.
// One `Law` per process, built before the first cycle: its size does not
// matter, and boxing the paper's law would put a pointer in the cycle.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Law {
    /// The paper's law and its ablations (their constants changed).
    Paper(ObserverController),
    PdGravity(PdGravity),
    Lqg(Lqg),
    Adrc(Adrc),
    SingularPerturbation(Composite),
}

impl Law {
    /// One period: law, then propagation.
    #[inline]
    pub fn step(&mut self, t: f64, y: f64) -> StepOutput {
        let out = self.output(t);
        self.advance(y, &out);
        out
    }

    /// The torque at sample time `t`, from the law's state alone.
    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        match self {
            Law::Paper(oc) => oc.output(t),
            Law::PdGravity(pd) => pd.output(t),
            Law::Lqg(lqg) => lqg.output(t),
            Law::Adrc(adrc) => adrc.output(t),
            Law::SingularPerturbation(sp) => sp.output(t),
        }
    }

    /// Integrates the law's estimator over the period after `output`
    /// with the sample's angle `y`; a non-finite `y` is refused and the
    /// last finite one held. Returns whether `y` was used.
    #[inline(always)]
    pub fn advance(&mut self, y: f64, out: &StepOutput) -> bool {
        match self {
            Law::Paper(oc) => oc.advance(y, out),
            Law::PdGravity(pd) => pd.advance(y, out),
            Law::Lqg(lqg) => lqg.advance(y, out),
            Law::Adrc(adrc) => adrc.advance(y, out),
            Law::SingularPerturbation(sp) => sp.advance(y, out),
        }
    }

    pub fn period(&self) -> f64 {
        match self {
            Law::Paper(oc) => oc.period(),
            Law::PdGravity(pd) => pd.period(),
            Law::Lqg(lqg) => lqg.period(),
            Law::Adrc(adrc) => adrc.period(),
            Law::SingularPerturbation(sp) => sp.period(),
        }
    }
}

/// The nominal rigid-body feedforward every baseline adds along the
/// reference: `(Ĵm + Ĵa) yr'' + F̂m yr'` with `Ĵa = K̂m Ĵm / K̂a` (the
/// link's inertia the model implies) and `F̂m = B̂m Ĵm`. Gravity is each
/// law's own compensation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedforward {
    pub inertia: f64,
    pub friction: f64,
}

impl Feedforward {
    #[inline(always)]
    pub fn torque(&self, r: &RefSample) -> f64 {
        self.inertia * r.rdd + self.friction * r.rd
    }
}

/// What a baseline answers: its torque `raw` limited to ±`u_max`, `s` and
/// `z_hat` in the paper's fields (docs/wire-contract.md), no θ or η.
#[inline(always)]
pub(crate) fn baseline_output(
    raw: f64,
    u_max: f64,
    s: f64,
    r: RefSample,
    z_hat: crate::Vec4,
) -> StepOutput {
    let u = raw.clamp(-u_max, u_max);
    StepOutput {
        u,
        saturated: u != raw,
        s,
        r,
        z_hat,
        theta: crate::Vec4::zeros(),
        eta: 0.0,
    }
}

/// [`Law::step`] as a function of its own, never inlined: the unit whose
/// instructions `bench laws` counts under callgrind
/// (`--toggle-collect=*measured_step*`), one call a period.
#[inline(never)]
pub fn measured_step(law: &mut Law, t: f64, y: f64) -> StepOutput {
    law.step(t, y)
}

/// [`Feedforward`] of the nominal model `m`.
pub fn feedforward(m: &crate::model::FlexJointCoeffs) -> Feedforward {
    Feedforward {
        inertia: m.jm + link_inertia(m),
        friction: m.bm * m.jm,
    }
}

/// The link inertia `Ĵa = k̂ / K̂a` with `k̂ = K̂m Ĵm`.
pub fn link_inertia(m: &crate::model::FlexJointCoeffs) -> f64 {
    m.km * m.jm / m.ka
}
