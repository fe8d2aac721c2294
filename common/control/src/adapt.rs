//! λ-modification adaptation of a switching-gain magnitude (eq. 42, 51).
//!
//! `g' = -λ g + ϑ |e|`. The paper writes the gains negative with the sign of
//! the term flipped (Remark 3.1); on magnitudes it is the same law.

use serde::{Deserialize, Serialize};

/// The law's constants; `enabled = false` freezes the gain at its start value.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LambdaModification {
    pub lambda: f64,
    pub vartheta: f64,
    pub enabled: bool,
}

impl LambdaModification {
    /// `g'` for the current gain `g` and error `e`.
    #[inline(always)]
    pub fn rate(&self, gain: f64, error: f64) -> f64 {
        if self.enabled {
            -self.lambda * gain + self.vartheta * error.abs()
        } else {
            0.0
        }
    }

    /// Exact solution after `t` with `|e| = e_abs` held: the ZOH discretisation.
    ///
    /// `g(t) = g0 e^{-λt} + (ϑ |e| / λ)(1 - e^{-λt})`, and `g0 + ϑ|e| t` for λ = 0.
    pub fn held_solution(&self, g0: f64, error: f64, t: f64) -> f64 {
        self.held(g0, error, ExactHold::new(self, t))
    }

    /// [`Self::held_solution`] with the period's constants precomputed.
    #[inline(always)]
    pub fn held(&self, g0: f64, error: f64, hold: ExactHold) -> f64 {
        g0 * hold.decay + hold.gain * error.abs()
    }
}

/// `e^{-λT}` and `ϑ(1 - e^{-λT})/λ` for one period T, computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactHold {
    decay: f64,
    gain: f64,
}

impl ExactHold {
    pub fn new(law: &LambdaModification, period: f64) -> Self {
        if !law.enabled {
            return Self {
                decay: 1.0,
                gain: 0.0,
            };
        }
        let decay = (-law.lambda * period).exp();
        let gain = if law.lambda == 0.0 {
            law.vartheta * period
        } else {
            law.vartheta * (1.0 - decay) / law.lambda
        };
        Self { decay, gain }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrate::rk4_span;
    use crate::Vec4;

    #[test]
    fn integrated_law_matches_the_closed_form() {
        let law = LambdaModification {
            lambda: 1.5,
            vartheta: 0.7,
            enabled: true,
        };
        let (g0, e) = (125_000.0, -0.3);
        let f = |_t: f64, s: Vec4| Vec4::new(law.rate(s[0], e), 0.0, 0.0, 0.0);
        for t in [0.01, 0.5, 2.0, 7.0] {
            let numeric = rk4_span(f, 0.0, Vec4::new(g0, 0.0, 0.0, 0.0), t, 2000)[0];
            let exact = g0 * (-1.5 * t).exp() + 0.7 * 0.3 / 1.5 * (1.0 - (-1.5 * t).exp());
            assert!(
                (numeric - exact).abs() < 1e-6 * g0,
                "t={t}: {numeric} vs {exact}"
            );
            assert!((law.held_solution(g0, e, t) - exact).abs() < 1e-9 * g0);
        }
        // The gain tends to ϑ|e|/λ whatever it started from.
        assert!((law.held_solution(g0, e, 40.0) - 0.14).abs() < 1e-9);
    }

    #[test]
    fn disabled_law_and_zero_lambda() {
        let off = LambdaModification {
            lambda: 1.0,
            vartheta: 1.0,
            enabled: false,
        };
        assert_eq!(off.rate(50.0, 3.0), 0.0);
        assert_eq!(off.held_solution(50.0, 3.0, 10.0), 50.0);
        let integrator = LambdaModification {
            lambda: 0.0,
            vartheta: 2.0,
            enabled: true,
        };
        assert!((integrator.held_solution(1.0, -0.5, 3.0) - 4.0).abs() < 1e-12);
    }
}
