//! The adaptive-gain smooth sliding controller (eq. 43, 44, 51, 60, 61).
//!
//! ```text
//! S = (ẑ2 - yr') + ξ (ẑ1 - yr)
//! u = Ĵm [ -ẑ3 + yr'' - ξ (ẑ2 - yr') - φ S - η s_c(S) ],  |u| ≤ u_max
//! η' = -λc η + ϑc |S|,   η(0) = η0
//! ```
//!
//! The sign of the η term is the one that makes `S S' < 0` with η > 0
//! (the paper's (61) writes `+η` with `η(0) = -50`: the same law).

use crate::adapt::LambdaModification;
use crate::reference::RefSample;
use crate::switching::Switching;
use crate::Vec4;

/// The controller's constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlidingController {
    /// The motor inertia the model assumes, Ĵm.
    pub jm: f64,
    /// Surface slope ξ (ξ1 of eq. 43; ξ2 = 1).
    pub xi: f64,
    /// Linear surface gain φ (not given in the paper).
    pub phi: f64,
    pub switching: Switching,
    pub adapt: LambdaModification,
    /// Initial switching gain η(0).
    pub eta0: f64,
    /// Torque limit (N·m); `f64::INFINITY` for none.
    pub u_max: f64,
}

/// What the law produced for one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlOutput {
    /// The torque to apply, after saturation.
    pub u: f64,
    /// The law's torque before saturation.
    pub u_unsaturated: f64,
    /// The sliding variable S.
    pub s: f64,
}

impl SlidingController {
    #[inline(always)]
    pub fn surface(&self, z: &Vec4, r: &RefSample) -> f64 {
        (z[1] - r.rd) + self.xi * (z[0] - r.r)
    }

    #[inline(always)]
    pub fn torque(&self, z: &Vec4, r: &RefSample, eta: f64) -> ControlOutput {
        let s = self.surface(z, r);
        let v =
            -z[2] + r.rdd - self.xi * (z[1] - r.rd) - self.phi * s - eta * self.switching.eval(s);
        let u_unsaturated = self.jm * v;
        ControlOutput {
            u: u_unsaturated.clamp(-self.u_max, self.u_max),
            u_unsaturated,
            s,
        }
    }
}
