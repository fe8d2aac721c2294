//! Observer-based state feedback: a steady Kalman predictor of the arm's
//! four states from the motor angle, LQR gains on the tracking error,
//! gravity compensated on line and the shared feedforward.
//!
//! ```text
//! x̂⁺ = F(x̂, u) + L (y − x̂3)                       (F: the nominal arm over T, RK4)
//! u  = ff(yr) + M̂gl sin x̂1 − K (x̂ − x_r),  x_r = [q̄1(yr), yr', yr, yr'],   |u| ≤ u_max
//! ```
//!
//! The linear design (Φ, Γ of the gravity-free nominal arm with the torque
//! held over T) gives K (LQR, Bryson's rule: each state and the torque
//! weighted by the inverse square of what it may deviate by) and L (the
//! steady Kalman predictor with a disturbance torque on the input and the
//! encoder's noise on y). Gravity is not linearised at one point, which
//! would be wrong over the reference's range: the prediction runs the
//! nonlinear model, and the torque cancels M̂gl sin x̂1. x_r is the rest
//! state the motor reference implies (the link at `q̄1`, the spring holding
//! gravity, as [`super::pd_gravity`]'s compensation). Textbook sources:
//! Franklin, Powell and Workman, *Digital Control of Dynamic Systems*
//! (3rd ed., 1998), ch. 8-9 (the predictor estimator, discrete LQR);
//! Bryson and Ho, *Applied Optimal Control* (1975) for the weights.
//!
//! In the telemetry: ẑ = T(x̂) (the paper's coordinates, so that its
//! observer error compares), θ = 0, η = 0, S = the LQR's torque `K (x̂ −
//! x_r)` (its feedback, N·m).

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use super::pd_gravity::GravityCompensation;
use super::predictor::{linear_arm, ArmPredictor};
use super::riccati::{self, NoSolution};
use super::Feedforward;
use crate::model::FlexJointCoeffs;
use crate::reference::Reference;
use crate::step::StepOutput;
use crate::Vec4;

/// The design's weights and noises, each the literature default when unset.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqgConfig {
    /// The angle error tolerated, link and motor (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_tolerance: Option<f64>,
    /// The velocity error tolerated, link and motor (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_tolerance: Option<f64>,
    /// The feedback torque tolerated (N·m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_tolerance: Option<f64>,
    /// The disturbance torque's standard deviation the filter assumes (N·m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<f64>,
    /// The motor angle's noise the filter assumes (rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensor_noise: Option<f64>,
}

/// The values the law is designed with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqgWeights {
    pub angle_tolerance: f64,
    pub velocity_tolerance: f64,
    pub torque_tolerance: f64,
    pub disturbance: f64,
    pub sensor_noise: f64,
}

impl LqgWeights {
    /// The literature design: a hundredth of a radian, half a radian a
    /// second, the torque limit's worth of feedback (Bryson's rule); a
    /// newton-metre of disturbance and a milliradian of encoder noise.
    pub const DESIGNED: LqgWeights = LqgWeights {
        angle_tolerance: 0.01,
        velocity_tolerance: 0.5,
        torque_tolerance: crate::config::DEFAULT_U_MAX,
        disturbance: 1.0,
        sensor_noise: 1e-3,
    };

    pub fn from_config(cfg: &LqgConfig) -> Self {
        let d = Self::DESIGNED;
        Self {
            angle_tolerance: cfg.angle_tolerance.unwrap_or(d.angle_tolerance),
            velocity_tolerance: cfg.velocity_tolerance.unwrap_or(d.velocity_tolerance),
            torque_tolerance: cfg.torque_tolerance.unwrap_or(d.torque_tolerance),
            disturbance: cfg.disturbance.unwrap_or(d.disturbance),
            sensor_noise: cfg.sensor_noise.unwrap_or(d.sensor_noise),
        }
    }

    /// Every value as `(key, value)`, for the configuration's checks.
    pub fn entries(&self) -> [(&'static str, f64); 5] {
        [
            ("controller.lqg.angle_tolerance", self.angle_tolerance),
            ("controller.lqg.velocity_tolerance", self.velocity_tolerance),
            ("controller.lqg.torque_tolerance", self.torque_tolerance),
            ("controller.lqg.disturbance", self.disturbance),
            ("controller.lqg.sensor_noise", self.sensor_noise),
        ]
    }
}

/// The LQR gain of the design (`u = −k (x − x_r)`).
pub fn lqr(w: &LqgWeights, m: &FlexJointCoeffs, period: f64) -> Result<Vector4<f64>, NoSolution> {
    let (a, b) = linear_arm(m);
    let (phi, gamma) = riccati::zoh(&a, &b, period)?;
    let (e, v) = (w.angle_tolerance, w.velocity_tolerance);
    let q = nalgebra::Matrix4::from_diagonal(&Vector4::new(
        1.0 / (e * e),
        1.0 / (v * v),
        1.0 / (e * e),
        1.0 / (v * v),
    ));
    let r = 1.0 / (w.torque_tolerance * w.torque_tolerance);
    riccati::lqr_gain(&phi, &gamma, &q, r)
}

/// The law with its estimate.
#[derive(Clone, Debug)]
pub struct Lqg {
    k: Vector4<f64>,
    predictor: ArmPredictor,
    feedforward: Feedforward,
    gravity: GravityCompensation,
    reference: Reference,
    u_max: f64,
}

impl Lqg {
    /// The law on the nominal model `m`, from the estimate `T⁻¹(z0)`.
    pub fn new(
        weights: &LqgWeights,
        m: &FlexJointCoeffs,
        reference: Reference,
        u_max: f64,
        z0: Vec4,
        period: f64,
        substeps: u32,
    ) -> Result<Self, NoSolution> {
        let x0 = crate::transform::to_x(m, z0);
        Ok(Self {
            k: lqr(weights, m, period)?,
            predictor: ArmPredictor::new(
                m,
                weights.disturbance,
                weights.sensor_noise,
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

    /// The design's gains: LQR, predictor.
    pub fn gains(&self) -> (Vector4<f64>, Vector4<f64>) {
        (self.k, self.predictor.gain())
    }

    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        let r = self.reference.sample(t);
        let x = self.predictor.estimate();
        let x_r = Vec4::new(self.gravity.link_angle(r.r), r.rd, r.r, r.rd);
        let feedback = self.k.dot(&(x - x_r));
        let raw = self.feedforward.torque(&r) + self.gravity.mgl * x[0].sin() - feedback;
        super::baseline_output(
            raw,
            self.u_max,
            feedback,
            r,
            crate::transform::to_z(self.predictor.model(), x),
        )
    }

    /// The predictor over the period with `y` and the applied torque held.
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
    fn the_designed_loop_and_estimator_are_stable_on_the_nominal_arm() {
        let m = FlexJointCoeffs::paper_estimates();
        let w = LqgWeights::DESIGNED;
        let k = lqr(&w, &m, 1e-3).unwrap();
        let p =
            ArmPredictor::new(&m, w.disturbance, w.sensor_noise, Vec4::zeros(), 1e-3, 1).unwrap();
        let (a, b) = linear_arm(&m);
        let (phi, gamma) = riccati::zoh(&a, &b, 1e-3).unwrap();
        let c = Vector4::new(0.0, 0.0, 1.0, 0.0);
        for (what, closed) in [
            ("loop", phi - gamma * k.transpose()),
            ("estimator", phi - p.gain() * c.transpose()),
        ] {
            let radius = closed
                .complex_eigenvalues()
                .iter()
                .map(|e| e.norm())
                .fold(0.0, crate::compare::nan_max);
            assert!(radius < 1.0, "{what}: spectral radius {radius}");
        }
    }
}
