//! One classical Runge-Kutta scheme for every ODE in the project.
//!
//! The plant and the observer both integrate over one control period with
//! the input held (zero-order hold); both call [`rk4`] so that a fix to the
//! scheme reaches every caller.

use crate::Vec4;

/// A state that RK4 can combine: `self + h * d`.
pub trait OdeState: Copy {
    fn axpy(self, h: f64, d: Self) -> Self;
}

impl OdeState for Vec4 {
    #[inline(always)]
    fn axpy(self, h: f64, d: Self) -> Self {
        self + d * h
    }
}

/// One RK4 step of size `h` from `s` at time `t` for `s' = f(t, s)`.
///
/// Local error O(h⁵), global O(h⁴) for a smooth right-hand side.
#[inline(always)]
pub fn rk4<S: OdeState>(f: impl Fn(f64, S) -> S, t: f64, s: S, h: f64) -> S {
    let k1 = f(t, s);
    let k2 = f(t + 0.5 * h, s.axpy(0.5 * h, k1));
    let k3 = f(t + 0.5 * h, s.axpy(0.5 * h, k2));
    let k4 = f(t + h, s.axpy(h, k3));
    s.axpy(h / 6.0, k1)
        .axpy(h / 3.0, k2)
        .axpy(h / 3.0, k3)
        .axpy(h / 6.0, k4)
}

/// `substeps` RK4 steps covering `[t, t + period]`.
#[inline(always)]
pub fn rk4_span<S: OdeState>(
    f: impl Fn(f64, S) -> S,
    t: f64,
    mut s: S,
    period: f64,
    substeps: u32,
) -> S {
    let h = period / f64::from(substeps);
    for i in 0..substeps {
        s = rk4(&f, t + f64::from(i) * h, s, h);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rk4_is_fourth_order_on_a_harmonic_oscillator() {
        // x'' = -x, exact solution cos t; halving h must cut the error ~16x.
        let f = |_t: f64, s: Vec4| Vec4::new(s[1], -s[0], 0.0, 0.0);
        let err = |n: u32| {
            let s = rk4_span(f, 0.0, Vec4::new(1.0, 0.0, 0.0, 0.0), 2.0, n);
            (s[0] - 2.0f64.cos()).abs()
        };
        let ratio = err(20) / err(40);
        assert!((ratio - 16.0).abs() < 1.0, "error ratio {ratio}");
    }
}
