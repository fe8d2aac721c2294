//! One control period: the piece of code that the offline simulation and the
//! real-time controller process both run.
//!
//! At sample time `t_k`, with the measurement `y_k`:
//!
//! 1. the law computes `u_k` from the current estimate `ẑ_k` and `η_k`;
//! 2. observer and θ are integrated over `[t_k, t_k + T]` with `y_k` and `u_k`
//!    held (RK4, `substeps` steps); `η` is advanced by the exact solution of
//!    its law with `|S_k|` held.
//!
//! Integration: RK4's own error is O(h⁴) and negligible at kHz rates (the
//! fastest observer pole is about 70 rad/s, h λ ≈ 0.07 at 1 kHz). What
//! dominates is the sample-and-hold of `y` and `u`, which is first order in
//! the period T: the trajectory converges to the continuous-time one as O(T)
//! (checked by `simulations_converge_as_the_rate_rises`).
//!
//! [`ObserverController::output`] and [`ObserverController::advance`] are the
//! two halves of [`ObserverController::step`]: a real-time caller can publish
//! the torque between them, so that integration is off the critical path.
//! Nothing here allocates.

use crate::adapt::ExactHold;
use crate::controller::SlidingController;
use crate::observer::{ObserverState, SlidingObserver};
use crate::reference::{RefSample, Reference};
use crate::Vec4;

/// Everything one period produced, for the wire and the logs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepOutput {
    /// Torque to apply over the coming period (saturated).
    pub u: f64,
    /// Whether the saturation limited `u`.
    pub saturated: bool,
    /// Sliding variable S at `t_k`.
    pub s: f64,
    /// Reference at `t_k`.
    pub r: RefSample,
    /// Estimate ẑ_k the law used.
    pub z_hat: Vec4,
    /// Observer switching gains θ_k.
    pub theta: Vec4,
    /// Controller switching gain η_k.
    pub eta: f64,
}

/// The last finite motor angle an estimator was given. A non-finite one
/// (a broken sensor read, a bad peer) would make an estimate NaN for
/// ever: it is refused and the last finite one held instead, as over a
/// lost sample. Every law's estimator holds one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LastAngle(Option<f64>);

impl LastAngle {
    /// `y` if it is finite (and kept), else the last finite angle, else
    /// `before_any`; and whether `y` was used.
    #[inline(always)]
    pub fn take(&mut self, y: f64, before_any: f64) -> (f64, bool) {
        if y.is_finite() {
            self.0 = Some(y);
            (y, true)
        } else {
            (self.0.unwrap_or(before_any), false)
        }
    }
}

/// Observer, controller and reference, with their state.
#[derive(Clone, Debug)]
pub struct ObserverController {
    observer: SlidingObserver,
    controller: SlidingController,
    reference: Reference,
    period: f64,
    substeps: u32,
    eta_hold: ExactHold,
    state: ObserverState,
    eta: f64,
    /// The last finite motor angle the observer was given.
    last_y: LastAngle,
}

impl ObserverController {
    pub fn new(
        observer: SlidingObserver,
        controller: SlidingController,
        reference: Reference,
        z0: Vec4,
        period: f64,
        substeps: u32,
    ) -> Self {
        Self {
            eta_hold: ExactHold::new(&controller.adapt, period),
            state: observer.initial_state(z0),
            eta: controller.eta0,
            last_y: LastAngle::default(),
            observer,
            controller,
            reference,
            period,
            substeps: substeps.max(1),
        }
    }

    /// One period: law, then propagation. Returns what the law produced.
    #[inline]
    pub fn step(&mut self, t: f64, y: f64) -> StepOutput {
        let out = self.output(t);
        self.advance(y, &out);
        out
    }

    /// The torque for sample time `t` (no state change; the law uses ẑ, not y).
    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        let r = self.reference.sample(t);
        let c = self.controller.torque(&self.state.z, &r, self.eta);
        StepOutput {
            u: c.u,
            saturated: c.u != c.u_unsaturated,
            s: c.s,
            r,
            z_hat: self.state.z,
            theta: self.state.theta,
            eta: self.eta,
        }
    }

    /// Integrates observer and gains over the period after `output`.
    ///
    /// A motor angle that is not finite (a broken sensor read, a bad peer)
    /// would make the estimate NaN for ever: it is refused, and the last
    /// finite angle held instead, as over a lost sample (before any, the
    /// estimate's own ẑ1: no innovation). Returns whether `y` was used.
    #[inline(always)]
    pub fn advance(&mut self, y: f64, out: &StepOutput) -> bool {
        let (y, valid) = self.last_y.take(y, out.z_hat[0]);
        self.state = self
            .observer
            .propagate(self.state, y, out.u, self.period, self.substeps);
        self.eta = self.controller.adapt.held(self.eta, out.s, self.eta_hold);
        valid
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    pub fn observer(&self) -> &SlidingObserver {
        &self.observer
    }

    pub fn controller(&self) -> &SlidingController {
        &self.controller
    }

    pub fn estimate(&self) -> ObserverState {
        self.state
    }
}
