//! The linear algebra of the baselines' design, done once before the
//! first cycle: the zero-order-hold discretisation of a linear model and
//! the discrete algebraic Riccati equation of an LQR or a Kalman filter.

use nalgebra::{Const, DimMin, Matrix4, Matrix5, SMatrix, Vector4};

/// Largest one-norm of `A T` a design exponentiates: past it the model
/// moves far more in one period than the loop can follow, and nalgebra's
/// scaling and squaring would take ever more squarings (for an infinite
/// norm, without end).
pub const MAX_EXP_NORM: f64 = 1e6;

/// `e^m`, or why not: `m`'s one-norm is not finite or above [`MAX_EXP_NORM`].
pub fn bounded_exp<const N: usize>(m: &SMatrix<f64, N, N>) -> Result<SMatrix<f64, N, N>, NoSolution>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let norm = m.abs().row_sum().max();
    if norm.is_finite() && norm <= MAX_EXP_NORM {
        Ok(m.exp())
    } else {
        Err(NoSolution {
            what: "discretisation (a gain, a bandwidth or the model far past the sampling rate: ‖A T‖₁ above 10⁶)",
        })
    }
}

/// `(Φ, Γ)` of `x' = A x + b u` with `u` held over `period`: the
/// exponential of the augmented matrix `[[A, b], [0, 0]] T`.
pub fn zoh(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    period: f64,
) -> Result<(Matrix4<f64>, Vector4<f64>), NoSolution> {
    let mut m = Matrix5::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(a);
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(b);
    let e = bounded_exp(&(m * period))?;
    Ok((
        e.fixed_view::<4, 4>(0, 0).into_owned(),
        e.fixed_view::<4, 1>(0, 4).into_owned(),
    ))
}

/// Why a baseline's design has no usable solution here: its Riccati
/// equation, or its discretisation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no {what}")]
pub struct NoSolution {
    pub what: &'static str,
}

/// The stabilising solution P of the discrete algebraic Riccati equation
/// `P = Aᵀ P A − Aᵀ P b (r + bᵀ P b)⁻¹ bᵀ P A + Q` for one input, by the
/// structured doubling algorithm (quadratic convergence: a few dozen
/// iterations where the plain recursion takes thousands at kHz rates).
pub fn dare(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    q: &Matrix4<f64>,
    r: f64,
    what: &'static str,
) -> Result<Matrix4<f64>, NoSolution> {
    let _ = what;
    let fail = NoSolution {
        what: "stabilising solution of the Riccati equation (its iteration did not converge: a weight of 0 on a mode the law cannot see or move?)",
    };
    let (mut ak, mut gk, mut hk) = (*a, b * b.transpose() / r, *q);
    let id = Matrix4::identity();
    for _ in 0..200 {
        let w = (id + gk * hk).try_inverse().ok_or(fail.clone())?;
        let next_a = ak * w * ak;
        let next_g = gk + ak * w * gk * ak.transpose();
        let next_h = hk + ak.transpose() * hk * w * ak;
        let change = (next_h - hk).norm() / next_h.norm().max(f64::MIN_POSITIVE);
        (ak, gk, hk) = (next_a, next_g, next_h);
        if !hk.iter().all(|v| v.is_finite()) {
            return Err(fail);
        }
        if change < 1e-13 {
            return Ok((hk + hk.transpose()) * 0.5);
        }
    }
    Err(fail)
}

/// The LQR gain `k = (r + bᵀ P b)⁻¹ bᵀ P A` (`u = −k x`).
pub fn lqr_gain(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    q: &Matrix4<f64>,
    r: f64,
) -> Result<Vector4<f64>, NoSolution> {
    let p = dare(a, b, q, r, "LQR")?;
    let den = r + (b.transpose() * p * b)[0];
    Ok((b.transpose() * p * a).transpose() / den)
}

/// The steady Kalman predictor's gain for `y = c x + v`: `l = A P cᵀ (c P
/// cᵀ + r)⁻¹` with P of the dual Riccati equation (process noise
/// covariance `w`, measurement variance `r`), so that `x̂⁺ = Φ x̂ + Γ u + l
/// (y − c x̂)`.
pub fn kalman_predictor_gain(
    a: &Matrix4<f64>,
    c: &Vector4<f64>,
    w: &Matrix4<f64>,
    r: f64,
) -> Result<Vector4<f64>, NoSolution> {
    let p = dare(&a.transpose(), c, w, r, "Kalman filter")?;
    let den = r + (c.transpose() * p * c)[0];
    Ok(a * p * c / den)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lightly damped fourth-order system, as the arm's.
    fn system() -> (Matrix4<f64>, Vector4<f64>) {
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0, -300.0, 0.0, 300.0, 0.0, 0.0, 0.0, 0.0, 1.0, 4500.0, 0.0, -4500.0,
            -1.5,
        );
        zoh(&a, &Vector4::new(0.0, 0.0, 0.0, 1.0 / 0.06), 1e-3).unwrap()
    }

    #[test]
    fn the_zoh_model_matches_a_fine_integration() {
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0, -300.0, 0.0, 300.0, 0.0, 0.0, 0.0, 0.0, 1.0, 4500.0, 0.0, -4500.0,
            -1.5,
        );
        let b = Vector4::new(0.0, 0.0, 0.0, 1.0 / 0.06);
        let (phi, gamma) = zoh(&a, &b, 1e-3).unwrap();
        let (x0, u) = (Vector4::new(0.1, -0.2, 0.3, 0.5), 2.0);
        let mut x = x0;
        let n = 20_000;
        let h = 1e-3 / n as f64;
        for _ in 0..n {
            let f = |x: Vector4<f64>| a * x + b * u;
            let (k1, k2) = (f(x), f(x + f(x) * (h / 2.0)));
            let k3 = f(x + k2 * (h / 2.0));
            let k4 = f(x + k3 * h);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        assert!((phi * x0 + gamma * u - x).norm() < 1e-10);
    }

    #[test]
    fn the_riccati_solution_satisfies_its_equation_and_stabilises() {
        let (phi, gamma) = system();
        let q = Matrix4::from_diagonal(&Vector4::new(1e4, 1.0, 1e4, 1.0));
        let r = 1e-3;
        let p = dare(&phi, &gamma, &q, r, "LQR").unwrap();
        let pb = p * gamma;
        let residual = phi.transpose() * p * phi
            - phi.transpose() * pb * (pb.transpose() * phi) / (r + (gamma.transpose() * pb)[0])
            + q
            - p;
        assert!(residual.norm() / p.norm() < 1e-9, "{}", residual.norm());
        let k = lqr_gain(&phi, &gamma, &q, r).unwrap();
        let closed = phi - gamma * k.transpose();
        let radius = closed
            .complex_eigenvalues()
            .iter()
            .map(|e| e.norm())
            .fold(0.0, crate::compare::nan_max);
        assert!(radius < 1.0, "spectral radius {radius}");
        let c = Vector4::new(0.0, 0.0, 1.0, 0.0);
        let l = kalman_predictor_gain(&phi, &c, &(gamma * gamma.transpose()), 1e-6).unwrap();
        let estimator = phi - l * c.transpose();
        let radius = estimator
            .complex_eigenvalues()
            .iter()
            .map(|e| e.norm())
            .fold(0.0, crate::compare::nan_max);
        assert!(radius < 1.0, "estimator spectral radius {radius}");
    }

    #[test]
    fn a_model_far_past_the_sampling_rate_is_refused_not_exponentiated() {
        let a = Matrix4::from_element(1e300);
        let b = Vector4::zeros();
        assert!(zoh(&a, &b, 1e-3)
            .unwrap_err()
            .to_string()
            .contains("far past the sampling rate"));
        assert!(zoh(&(a * f64::INFINITY), &b, 1e-3).is_err());
    }
}
