//! The adaptive-gain smooth sliding observer (eq. 18, 20, 29, 42, 59).
//!
//! With `e = y - ẑ1` and the model's z-dynamics `f̂_z` ([`z_dynamics`]):
//!
//! ```text
//! ẑ' = f̂_z(ẑ, u) + l e + θ s_o(e) + b βᵀ(y, u) π̂
//! θ' = -λo θ + ϑo |e|                  (each component, θ(0) = design Θ)
//! ```
//!
//! `l = -Γ` is the stable reading of the paper's (18)/(20) (model.md §3).

use crate::adapt::LambdaModification;
use crate::integrate::{rk4_span, OdeState};
use crate::model::{FlexJointCoeffs, ParameterTerm};
use crate::switching::Switching;
use crate::transform::ZDynamics;
use crate::Vec4;

/// The observer's state: the estimate ẑ and the switching gains θ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverState {
    pub z: Vec4,
    pub theta: Vec4,
}

impl OdeState for ObserverState {
    #[inline(always)]
    fn axpy(self, h: f64, d: Self) -> Self {
        Self {
            z: self.z + d.z * h,
            theta: self.theta + d.theta * h,
        }
    }
}

/// The observer's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlidingObserver {
    /// The model it assumes (the paper's hatted values).
    pub model: FlexJointCoeffs,
    /// `model`'s z-dynamics, precomputed.
    pub dynamics: ZDynamics,
    /// Linear output-injection gain `l = -Γ`.
    pub l: Vec4,
    /// Initial switching gains Θ (eq. 29).
    pub theta0: Vec4,
    pub switching: Switching,
    pub adapt: LambdaModification,
    /// `b βᵀ π̂`: the observer's copy of the parameter term.
    pub term: ParameterTerm,
}

impl SlidingObserver {
    pub fn initial_state(&self, z0: Vec4) -> ObserverState {
        ObserverState {
            z: z0,
            theta: self.theta0,
        }
    }

    /// Right-hand side for measured `y` and applied `u`.
    #[inline(always)]
    pub fn derivative(&self, s: ObserverState, y: f64, u: f64) -> ObserverState {
        let e = y - s.z[0];
        let sw = self.switching.eval(e);
        let z = self.dynamics.eval(s.z, u) + self.l * e + s.theta * sw + self.term.value(y, u);
        let theta = if self.adapt.enabled {
            s.theta * -self.adapt.lambda + Vec4::repeat(self.adapt.vartheta * e.abs())
        } else {
            Vec4::zeros()
        };
        ObserverState { z, theta }
    }

    /// Advances the state over one period with `y` and `u` held (sample and
    /// zero-order hold, as the sampled loop sees them).
    #[inline(always)]
    pub fn propagate(
        &self,
        s: ObserverState,
        y: f64,
        u: f64,
        period: f64,
        substeps: u32,
    ) -> ObserverState {
        rk4_span(|_, s| self.derivative(s, y, u), 0.0, s, period, substeps)
    }
}
