//! The flexible-joint, single-link arm of the paper's eq. (52).
//!
//! ```text
//! Ja q1'' + Fa q1' + k (q1 - q2) + M g l sin q1 = 0
//! Jm q2'' + Fm q2' - k (q1 - q2)               = u,     y = q2
//! ```
//!
//! State `x = [q1, q1', q2, q2']`; in the paper's derived coefficients
//! (`Ma = Mgl/Ja`, `Ka = k/Ja`, `Km = k/Jm`, `Bm = Fm/Jm`, `Ba = Fa/Ja`):
//!
//! ```text
//! x1' = x2
//! x2' = -Ma sin x1 - Ka (x1 - x3) - Ba x2
//! x3' = x4
//! x4' = -Bm x4 + Km (x1 - x3) + u / Jm
//! ```
//!
//! plus the optional parameter term `b βᵀ(y, u) π` of eq. (55).

use serde::{Deserialize, Serialize};

use crate::integrate::rk4_span;
use crate::Vec4;

/// Physical constants of the arm (SI units). Defaults are the paper's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicalParams {
    /// Link mass M (kg).
    pub mass: f64,
    /// Gravity g (m/s²).
    pub gravity: f64,
    /// Distance from the joint to the link's centre of mass l (m).
    pub com_length: f64,
    /// Joint stiffness k (N·m/rad).
    pub stiffness: f64,
    /// Link inertia Ja (kg·m²).
    pub link_inertia: f64,
    /// Motor rotor inertia Jm (kg·m²).
    pub motor_inertia: f64,
    /// Motor viscous friction Fm (N·m·s/rad).
    pub motor_friction: f64,
    /// Link viscous friction Fa (N·m·s/rad); the paper neglects it.
    pub link_friction: f64,
}

impl Default for PhysicalParams {
    fn default() -> Self {
        Self {
            mass: 5.0,
            gravity: 10.0,
            com_length: 0.5,
            stiffness: 200.0,
            link_inertia: 1.0,
            motor_inertia: 0.05,
            motor_friction: 0.1,
            link_friction: 0.0,
        }
    }
}

/// Which value of `Km` the true plant uses.
///
/// The paper prints `Km = 4500` beside `k = 200`, `Jm = 0.05`, which gives
/// `k/Jm = 4000`. Both readings are kept so that results can be shown for
/// each (model.md §1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// `Km = k / Jm` (4000 with the paper's constants).
    #[default]
    Physical,
    /// `Km = 4500` as printed, whatever `k / Jm` is.
    Printed,
}

impl Preset {
    /// The `Km` this preset forces, if any.
    pub fn km_override(self) -> Option<f64> {
        match self {
            Preset::Physical => None,
            Preset::Printed => Some(4500.0),
        }
    }
}

/// Coefficients of the state equations: the true plant's, or the model the
/// observer and controller assume (the paper's hatted values).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlexJointCoeffs {
    /// `Mgl / Ja` (1/s²).
    pub ma: f64,
    /// `k / Ja` (1/s²).
    pub ka: f64,
    /// `k / Jm` (1/s²).
    pub km: f64,
    /// `Fm / Jm` (1/s).
    pub bm: f64,
    /// `Fa / Ja` (1/s); the observer model has none.
    #[serde(default)]
    pub ba: f64,
    /// Motor inertia `Jm` (kg·m²).
    pub jm: f64,
}

impl FlexJointCoeffs {
    /// Derived coefficients of a physical arm; `km_override` replaces `k/Jm`.
    pub fn from_physical(p: &PhysicalParams, km_override: Option<f64>) -> Self {
        Self {
            ma: p.mass * p.gravity * p.com_length / p.link_inertia,
            ka: p.stiffness / p.link_inertia,
            km: km_override.unwrap_or(p.stiffness / p.motor_inertia),
            bm: p.motor_friction / p.motor_inertia,
            ba: p.link_friction / p.link_inertia,
            jm: p.motor_inertia,
        }
    }

    /// The model the paper's observer and controller assume:
    /// `Ĵm = 0.06, M̂a = 30, K̂a = 300, K̂m = 4500, B̂m = 1.5`.
    pub fn paper_estimates() -> Self {
        Self {
            ma: 30.0,
            ka: 300.0,
            km: 4500.0,
            bm: 1.5,
            ba: 0.0,
            jm: 0.06,
        }
    }
}

/// The parameter term `b βᵀ(y, u) π` with `β(y, u) = [y, u]` (eq. 53).
///
/// Zero unless `π` is set; the paper's example uses `π = [1, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParameterTerm {
    pub b: Vec4,
    pub pi: [f64; 2],
}

impl ParameterTerm {
    /// The term's value for output `y` and torque `u`.
    #[inline(always)]
    pub fn value(&self, y: f64, u: f64) -> Vec4 {
        self.b * (self.pi[0] * y + self.pi[1] * u)
    }
}

/// The simulated arm: state, coefficients, and its integrator.
#[derive(Clone, Debug)]
pub struct Plant {
    pub coeffs: FlexJointCoeffs,
    pub term: ParameterTerm,
    /// RK4 sub-steps per call of [`Plant::step`].
    pub substeps: u32,
    x: Vec4,
}

impl Plant {
    pub fn new(coeffs: FlexJointCoeffs, term: ParameterTerm, x0: Vec4, substeps: u32) -> Self {
        Self {
            coeffs,
            term,
            substeps: substeps.max(1),
            x: x0,
        }
    }

    /// `x' = f(x) + g u + b βᵀ π` (eq. 55 with the friction of eq. 52).
    #[inline(always)]
    pub fn derivative(&self, x: Vec4, u: f64) -> Vec4 {
        let c = &self.coeffs;
        let spring = x[0] - x[2];
        Vec4::new(
            x[1],
            -c.ma * x[0].sin() - c.ka * spring - c.ba * x[1],
            x[3],
            -c.bm * x[3] + c.km * spring + u / c.jm,
        ) + self.term.value(x[2], u)
    }

    /// Advances the arm by `dt` with the torque `u` held over it.
    #[inline]
    pub fn step(&mut self, u: f64, dt: f64) {
        self.x = rk4_span(|_, x| self.derivative(x, u), 0.0, self.x, dt, self.substeps);
    }

    /// Ground-truth state `[q1, q1', q2, q2']`.
    pub fn state(&self) -> Vec4 {
        self.x
    }

    /// The measured output `y = q2`.
    pub fn output(&self) -> f64 {
        self.x[2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_constants_give_the_paper_coefficients() {
        let c = FlexJointCoeffs::from_physical(&PhysicalParams::default(), None);
        assert_eq!(
            (c.ma, c.ka, c.km, c.bm, c.ba),
            (25.0, 200.0, 4000.0, 2.0, 0.0)
        );
        let printed = FlexJointCoeffs::from_physical(
            &PhysicalParams::default(),
            Preset::Printed.km_override(),
        );
        assert_eq!(printed.km, 4500.0);
    }

    #[test]
    fn free_arm_conserves_energy_without_friction() {
        // No friction, no input: the arm's energy must stay constant.
        let p = PhysicalParams {
            motor_friction: 0.0,
            ..PhysicalParams::default()
        };
        let c = FlexJointCoeffs::from_physical(&p, None);
        let term = ParameterTerm {
            b: Vec4::zeros(),
            pi: [0.0; 2],
        };
        let energy = |x: Vec4| {
            0.5 * p.link_inertia * x[1].powi(2)
                + 0.5 * p.motor_inertia * x[3].powi(2)
                + 0.5 * p.stiffness * (x[0] - x[2]).powi(2)
                + p.mass * p.gravity * p.com_length * (1.0 - x[0].cos())
        };
        let x0 = Vec4::new(0.8, 0.0, 0.3, 0.0);
        let mut plant = Plant::new(c, term, x0, 10);
        for _ in 0..5000 {
            plant.step(0.0, 1e-3);
        }
        let drift = (energy(plant.state()) - energy(x0)).abs() / energy(x0);
        assert!(drift < 1e-6, "relative energy drift {drift}");
    }
}
