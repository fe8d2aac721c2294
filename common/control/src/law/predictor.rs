//! The baselines' estimator of the arm's four states from the motor
//! angle: a steady Kalman predictor on the nonlinear nominal model.
//!
//! ```text
//! x̂⁺ = F(x̂, u) + L (y − x̂3)          (F: the nominal arm over T, RK4, u held)
//! ```
//!
//! L is the steady Kalman predictor gain of the gravity-free nominal arm
//! discretised with the torque held over T, for a disturbance torque of
//! standard deviation `disturbance` on the input and an encoder noise of
//! `sensor_noise` on y (the discrete Riccati equation, [`super::riccati`]).
//! The prediction runs the nonlinear model, gravity included: no single
//! linearisation point, which would be wrong over the reference's range.
//! `lqg` and `singular-perturbation` share it, so that they differ by
//! their law alone.

use nalgebra::Vector4;

use super::riccati::{self, NoSolution};
use crate::integrate::rk4_span;
use crate::model::FlexJointCoeffs;
use crate::step::LastAngle;
use crate::Vec4;

/// The gravity-free nominal arm, `x' = A x + b u`.
pub fn linear_arm(m: &FlexJointCoeffs) -> (nalgebra::Matrix4<f64>, Vector4<f64>) {
    #[rustfmt::skip]
    let a = nalgebra::Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -m.ka, -m.ba, m.ka, 0.0,
        0.0, 0.0, 0.0, 1.0,
        m.km, 0.0, -m.km, -m.bm,
    );
    (a, Vector4::new(0.0, 0.0, 0.0, 1.0 / m.jm))
}

/// The predictor and its estimate.
#[derive(Clone, Debug)]
pub struct ArmPredictor {
    model: FlexJointCoeffs,
    l: Vector4<f64>,
    period: f64,
    substeps: u32,
    /// x̂ at the next sample time.
    x: Vec4,
    last_y: LastAngle,
}

impl ArmPredictor {
    /// The predictor on the nominal model `m` from `x0`.
    pub fn new(
        m: &FlexJointCoeffs,
        disturbance: f64,
        sensor_noise: f64,
        x0: Vec4,
        period: f64,
        substeps: u32,
    ) -> Result<Self, NoSolution> {
        let (a, b) = linear_arm(m);
        let (phi, gamma) = riccati::zoh(&a, &b, period)?;
        // The disturbance torque enters as the input does; a trace of it
        // on every state keeps the covariance full rank.
        let process = gamma * gamma.transpose() * (disturbance * disturbance)
            + nalgebra::Matrix4::identity() * 1e-12;
        let c = Vector4::new(0.0, 0.0, 1.0, 0.0);
        let l = riccati::kalman_predictor_gain(&phi, &c, &process, sensor_noise * sensor_noise)?;
        Ok(Self {
            model: *m,
            l,
            period,
            substeps: substeps.max(1),
            x: x0,
            last_y: LastAngle::default(),
        })
    }

    /// x̂ `[q1, q1', q2, q2']` at the next sample time.
    #[inline(always)]
    pub fn estimate(&self) -> Vec4 {
        self.x
    }

    /// The gain L.
    pub fn gain(&self) -> Vector4<f64> {
        self.l
    }

    /// The nominal model it predicts with.
    pub fn model(&self) -> &FlexJointCoeffs {
        &self.model
    }

    /// One period on with `y` and the applied torque `u` held (a
    /// non-finite `y` refused: the last finite one held; before any, the
    /// prediction's own angle, no innovation). Returns whether `y` was used.
    #[inline(always)]
    pub fn advance(&mut self, y: f64, u: f64) -> bool {
        let (y, valid) = self.last_y.take(y, self.x[2]);
        let m = self.model;
        let innovation = y - self.x[2];
        let predicted = rk4_span(
            |_, x: Vec4| {
                let spring = x[0] - x[2];
                Vec4::new(
                    x[1],
                    -m.ma * x[0].sin() - m.ka * spring - m.ba * x[1],
                    x[3],
                    -m.bm * x[3] + m.km * spring + u / m.jm,
                )
            },
            0.0,
            self.x,
            self.period,
            self.substeps,
        );
        self.x = predicted + self.l * innovation;
        valid
    }

    pub fn period(&self) -> f64 {
        self.period
    }
}
