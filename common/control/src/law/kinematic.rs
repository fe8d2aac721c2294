//! A kinematic filter of the motor angle: position and velocity from the
//! angle alone, what a practitioner's "filtered derivative" is when it
//! must also predict the next sample (every law here computes its torque
//! before the sample comes, as the paper's observer does).
//!
//! ```text
//! p' = v + 2ω (y - p)
//! v' = ω² (y - p)
//! ```
//!
//! A critically damped second-order tracking differentiator of bandwidth
//! ω: a constant angle is followed with v = 0, a ramp with no lag in p
//! nor error in v. Discretised exactly with `y` held over the period
//! (`x⁺ = Φ x + Γ y`, Φ and Γ computed once).

use nalgebra::{Matrix2, Vector2};

use super::riccati::{bounded_exp, NoSolution};

/// The filter's constants for one period.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinematicFilter {
    phi: Matrix2<f64>,
    gamma: Vector2<f64>,
    /// Bandwidth ω (rad/s).
    pub bandwidth: f64,
}

impl KinematicFilter {
    /// The filter of bandwidth `bandwidth` (rad/s, > 0) over `period`
    /// (s), or why not (a bandwidth far past the sampling rate).
    pub fn new(bandwidth: f64, period: f64) -> Result<Self, NoSolution> {
        let (l1, l2) = (2.0 * bandwidth, bandwidth * bandwidth);
        let a = Matrix2::new(-l1, 1.0, -l2, 0.0);
        let b = Vector2::new(l1, l2);
        let phi = bounded_exp(&(a * period))?;
        // Γ = A⁻¹ (Φ − I) b, with A⁻¹ = [[0, −1], [ω², −2ω]] / ω².
        let a_inv = Matrix2::new(0.0, -1.0, l2, -l1) / l2;
        let gamma = a_inv * (phi - Matrix2::identity()) * b;
        Ok(Self {
            phi,
            gamma,
            bandwidth,
        })
    }

    /// The state one period on, with `y` held.
    #[inline(always)]
    pub fn advance(&self, x: Vector2<f64>, y: f64) -> Vector2<f64> {
        self.phi * x + self.gamma * y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_angle_is_held_and_a_ramp_followed_with_its_slope() {
        let f = KinematicFilter::new(100.0, 1e-3).unwrap();
        let mut x = Vector2::new(0.0, 0.0);
        for _ in 0..2000 {
            x = f.advance(x, 0.7);
        }
        assert!((x[0] - 0.7).abs() < 1e-12 && x[1].abs() < 1e-9, "{x:?}");
        // A ramp sampled and held: on average p lags half a period behind
        // the samples (the hold's delay) and v is the slope; at the sample
        // instants the staircase's ripple is left, a relative (ωT)²/12 on
        // v (8.3e-4 here) and a fraction of cT on p.
        let (c, t) = (2.0, 1e-3);
        let mut x = Vector2::new(0.0, c);
        for k in 0..5000 {
            x = f.advance(x, c * k as f64 * t);
        }
        let at = 5000.0 * t;
        let ripple = (100.0 * t) * (100.0 * t) / 12.0;
        assert!((x[1] / c - 1.0).abs() < 1.1 * ripple, "{x:?}");
        assert!((x[1] / c - 1.0).abs() > 0.9 * ripple, "{x:?}");
        assert!(
            (x[0] - c * (at - 0.5 * t)).abs() < 0.1 * c * t,
            "{x:?} at {at}"
        );
    }

    #[test]
    fn the_exact_discretisation_matches_a_fine_integration() {
        let (w, t) = (80.0, 1e-3);
        let f = KinematicFilter::new(w, t).unwrap();
        let (x0, y) = (Vector2::new(0.3, -1.0), 1.1);
        let mut x = x0;
        let n = 100_000;
        let h = t / n as f64;
        for _ in 0..n {
            let e = y - x[0];
            x += Vector2::new(x[1] + 2.0 * w * e, w * w * e) * h;
        }
        let exact = f.advance(x0, y);
        assert!((exact - x).norm() < 1e-5, "{exact:?} vs {x:?}");
    }
}
