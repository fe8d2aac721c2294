//! The singular-perturbation (composite) design for elastic joints: a
//! computed torque on the rigid arm the joint would be if it were stiff
//! (the slow law), plus a damping of the joint's deflection rate (the fast
//! law), on the same Kalman predictor as `lqg`.
//!
//! ```text
//! u = u_s + u_f,   |u| ≤ u_max
//! u_s = ff(yr) + M̂gl sin q̂1 − (Ĵm + Ĵa) (ωn² (q̂2 − yr) + 2ωn (q̂2' − yr'))
//! u_f = Kf (q̂1' − q̂2'),   Kf = 2 ζf √(k̂ Ĵm Ĵa / (Ĵm + Ĵa))
//! ```
//!
//! Spong, Khorasani and Kokotović, "An integral manifold approach to the
//! feedback control of flexible joint robots", *IEEE J. Robotics and
//! Automation* 3 (1987) 291-300: with the stiffness large, the slow law
//! controls the rigid model on its manifold and the fast term
//! `Kf (q1' − q2')` stabilises the boundary layer, the elastic oscillation
//! about it. The slow law tracks the paper's motor reference, as every law
//! here does. x̂ is [`super::predictor::ArmPredictor`]'s, the same
//! estimator as `lqg`'s, so that the two differ by their law alone.
//!
//! In the telemetry: ẑ = T(x̂), θ = 0, η = 0, S = u_f (the fast term, N·m).

use serde::{Deserialize, Serialize};

use super::pd_gravity::{GravityCompensation, PdGravityGains};
use super::predictor::ArmPredictor;
use super::riccati::NoSolution;
use super::Feedforward;
use crate::model::FlexJointCoeffs;
use crate::reference::Reference;
use crate::step::StepOutput;
use crate::Vec4;

/// The law's gains, each designed on the model when unset.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompositeConfig {
    /// The slow law's bandwidth ωn (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth: Option<f64>,
    /// The fast law's damping ratio ζf of the joint's oscillation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joint_damping: Option<f64>,
    /// The predictor's disturbance torque (N·m), as `lqg`'s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<f64>,
    /// The predictor's motor angle noise (rad), as `lqg`'s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor_noise: Option<f64>,
}

/// The values the law runs with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompositeGains {
    pub bandwidth: f64,
    pub joint_damping: f64,
    pub disturbance: f64,
    pub sensor_noise: f64,
}

impl CompositeGains {
    /// pd-gravity's ωn (a quarter of the free joint's resonance); ζf =
    /// 0.7; the predictor as `lqg`'s literature design.
    pub fn designed(m: &FlexJointCoeffs) -> Self {
        let lqg = super::lqg::LqgWeights::DESIGNED;
        Self {
            bandwidth: PdGravityGains::natural_frequency(m),
            joint_damping: 0.7,
            disturbance: lqg.disturbance,
            sensor_noise: lqg.sensor_noise,
        }
    }

    pub fn from_config(cfg: &CompositeConfig, m: &FlexJointCoeffs) -> Self {
        let d = Self::designed(m);
        Self {
            bandwidth: cfg.bandwidth.unwrap_or(d.bandwidth),
            joint_damping: cfg.joint_damping.unwrap_or(d.joint_damping),
            disturbance: cfg.disturbance.unwrap_or(d.disturbance),
            sensor_noise: cfg.sensor_noise.unwrap_or(d.sensor_noise),
        }
    }

    pub fn entries(&self) -> [(&'static str, f64); 4] {
        [
            ("controller.singular-perturbation.bandwidth", self.bandwidth),
            (
                "controller.singular-perturbation.joint_damping",
                self.joint_damping,
            ),
            (
                "controller.singular-perturbation.disturbance",
                self.disturbance,
            ),
            (
                "controller.singular-perturbation.sensor_noise",
                self.sensor_noise,
            ),
        ]
    }
}

/// The law with its estimate.
#[derive(Clone, Debug)]
pub struct Composite {
    pub gains: CompositeGains,
    /// `Ĵm + Ĵa`.
    inertia: f64,
    /// Kf (N·m·s/rad).
    fast: f64,
    predictor: ArmPredictor,
    feedforward: Feedforward,
    gravity: GravityCompensation,
    reference: Reference,
    u_max: f64,
}

impl Composite {
    /// The law on the nominal model `m`, from the estimate `T⁻¹(z0)`.
    pub fn new(
        gains: CompositeGains,
        m: &FlexJointCoeffs,
        reference: Reference,
        u_max: f64,
        z0: Vec4,
        period: f64,
        substeps: u32,
    ) -> Result<Self, NoSolution> {
        let ja = super::link_inertia(m);
        let k = m.km * m.jm;
        let x0 = crate::transform::to_x(m, z0);
        Ok(Self {
            gains,
            inertia: m.jm + ja,
            fast: 2.0 * gains.joint_damping * (k * m.jm * ja / (m.jm + ja)).sqrt(),
            predictor: ArmPredictor::new(
                m,
                gains.disturbance,
                gains.sensor_noise,
                x0,
                period,
                substeps,
            )?,
            feedforward: super::feedforward(m),
            gravity: GravityCompensation::new(m),
            reference,
            u_max,
        })
    }

    /// Kf, the fast law's damping (N·m·s/rad).
    pub fn fast_damping(&self) -> f64 {
        self.fast
    }

    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        let r = self.reference.sample(t);
        let x = self.predictor.estimate();
        let w = self.gains.bandwidth;
        let (e, ed) = (x[2] - r.r, x[3] - r.rd);
        let slow = self.feedforward.torque(&r) + self.gravity.mgl * x[0].sin()
            - self.inertia * (w * w * e + 2.0 * w * ed);
        let fast = self.fast * (x[1] - x[3]);
        let raw = slow + fast;
        super::baseline_output(
            raw,
            self.u_max,
            fast,
            r,
            crate::transform::to_z(self.predictor.model(), x),
        )
    }

    #[inline(always)]
    pub fn advance(&mut self, y: f64, out: &StepOutput) -> bool {
        self.predictor.advance(y, out.u)
    }

    pub fn period(&self) -> f64 {
        self.predictor.period()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_term_damps_the_deflection_rate_and_vanishes_without_one() {
        let m = FlexJointCoeffs::paper_estimates();
        let g = CompositeGains::designed(&m);
        let law = Composite::new(
            g,
            &m,
            Reference::default(),
            f64::INFINITY,
            Vec4::zeros(),
            1e-3,
            1,
        )
        .unwrap();
        // 2 · 0.7 · √(270 · 0.06 · 0.9 / 0.96).
        let want = 1.4 * (270.0f64 * 0.06 * 0.9 / 0.96).sqrt();
        assert!(
            (law.fast_damping() - want).abs() < 1e-9,
            "{}",
            law.fast_damping()
        );
        // From rest at ẑ = 0, no deflection rate: no fast term.
        assert_eq!(law.output(0.0).s, 0.0);
    }
}
