//! Gain design and the paper's bounds (eq. 20, 22, 29, 32-34, 40-41, 47, 50).
//!
//! Design-time code: it may allocate, and is never called inside the cycle.

use nalgebra::{DMatrix, Matrix4, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Order of the plant (n) and its relative degree (ρ).
pub const N: usize = 4;
pub const RHO: usize = 2;

/// Why a design was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error("observer.b[0] = {0}: must be 1 (b is the monic [1, b2, b3, b4])")]
    BLeading(f64),
    #[error(
        "observer.b = {b:?}: s³ + {b2} s² + {b3} s + {b4} is not Hurwitz (roots {roots})",
        b2 = b[1], b3 = b[2], b4 = b[3]
    )]
    NotHurwitz { b: [f64; 4], roots: String },
    #[error("{key} = {value}: must be a positive finite number")]
    NotPositive { key: &'static str, value: f64 },
    #[error(transparent)]
    NoBound(#[from] NoBound),
}

/// θ too small for the paper's bounds to exist. Kept in [`Design::bounds`]
/// (and so in `design.json`) as its two numbers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error(
    "bounds: θ = {theta} must exceed 2 ε ‖Pn‖ + μ = {needed:.4} for the bounds (41), (47), (50) to exist"
)]
pub struct NoBound {
    pub theta: f64,
    pub needed: f64,
}

/// A complex number for printing poles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pole {
    pub re: f64,
    pub im: f64,
}

impl std::fmt::Display for Pole {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.im.abs() < 1e-4 * self.re.abs().max(1.0) {
            write!(f, "{:.4}", self.re)
        } else {
            write!(f, "{:.4}{:+.4}i", self.re, self.im)
        }
    }
}

/// Roots of the monic polynomial `s^m + a[0] s^(m-1) + ... + a[m-1]`.
pub fn roots(a: &[f64]) -> Vec<Pole> {
    let m = a.len();
    if m == 0 {
        return Vec::new();
    }
    let mut companion = DMatrix::<f64>::zeros(m, m);
    for (j, &c) in a.iter().enumerate() {
        companion[(0, j)] = -c;
    }
    for i in 1..m {
        companion[(i, i - 1)] = 1.0;
    }
    let mut poles: Vec<Pole> = companion
        .complex_eigenvalues()
        .iter()
        .map(|c| Pole { re: c.re, im: c.im })
        .collect();
    poles.sort_by(|p, q| q.re.total_cmp(&p.re).then(p.im.total_cmp(&q.im)));
    poles
}

/// Whether every root of the monic polynomial has a negative real part.
pub fn is_hurwitz(a: &[f64]) -> bool {
    a.iter().all(|c| c.is_finite()) && roots(a).iter().all(|p| p.re < 0.0)
}

/// Product of two polynomials given by coefficients, highest power first.
fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; p.len() + q.len() - 1];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// The paper's Γ = -A_c b - σ b (eq. 20), printed as it is.
pub fn gamma(b: &[f64; 4], sigma: f64) -> [f64; 4] {
    // A_c shifts up: (A_c b)_i = b_{i+1}.
    std::array::from_fn(|i| -(if i + 1 < N { b[i + 1] } else { 0.0 }) - sigma * b[i])
}

/// The output-injection gain `l = -Γ`: coefficients of
/// `(s + σ)(s³ + b2 s² + b3 s + b4)` after the leading 1 (eq. 22).
pub fn observer_gain(b: &[f64; 4], sigma: f64) -> [f64; 4] {
    let p = poly_mul(&[1.0, sigma], b);
    [p[1], p[2], p[3], p[4]]
}

/// Θ from θ and θ1: `θi / θ1` are the coefficients of `(s + θ)^(n-1)` (eq. 29).
pub fn switching_gains(theta: f64, theta1: f64) -> [f64; 4] {
    std::array::from_fn(|i| theta1 * binomial(N - 1, i) * theta.powi(i as i32))
}

/// `D` of eq. (32): first column `-C(n-1, i)`, ones on the superdiagonal.
pub fn d_matrix(n: usize) -> DMatrix<f64> {
    let m = n - 1;
    let mut d = DMatrix::zeros(m, m);
    for i in 0..m {
        d[(i, 0)] = -binomial(m, i + 1);
        if i + 1 < m {
            d[(i, i + 1)] = 1.0;
        }
    }
    d
}

/// Solves `P D + Dᵀ P = -I` (eq. 34) by vectorisation.
pub fn lyapunov(d: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let m = d.nrows();
    let eye = DMatrix::<f64>::identity(m, m);
    let dt = d.transpose();
    // vec(P D) = (Dᵀ ⊗ I) vec P, vec(Dᵀ P) = (I ⊗ Dᵀ) vec P.
    let a = dt.kronecker(&eye) + eye.kronecker(&dt);
    let rhs = -DMatrix::<f64>::identity(m, m).reshape_generic(nalgebra::Dyn(m * m), nalgebra::U1);
    let x = a.lu().solve(&rhs)?;
    let p = x.reshape_generic(nalgebra::Dyn(m), nalgebra::Dyn(m));
    Some((&p + p.transpose()) * 0.5)
}

/// Uncertainty bounds of assumptions (16)-(17) and the margin μ of (37).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    pub alpha: f64,
    pub epsilon: f64,
    pub phi: f64,
    pub mu: f64,
}

/// The bounds the paper derives for given uncertainty.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// δ of (41): bound on the first ρ transformed estimation errors.
    pub delta: f64,
    /// The least η satisfying (47).
    pub eta_min: f64,
    /// Tracking bound (50) on |y - yr|.
    pub tracking: f64,
}

/// Everything the design command prints.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Design {
    pub b: [f64; 4],
    pub sigma: f64,
    pub gamma: [f64; 4],
    pub l: [f64; 4],
    pub theta: f64,
    pub theta1: f64,
    pub switching_gains: [f64; 4],
    pub xi: f64,
    /// Poles of the linear error dynamics `A_c - l cᵀ`.
    pub observer_poles: Vec<Pole>,
    /// Poles of the equivalent sliding dynamics `θ D` (eq. 31): all at -θ.
    pub sliding_poles: Vec<Pole>,
    pub p: Vec<Vec<f64>>,
    pub lambda_max_p: f64,
    pub lambda_min_p: f64,
    pub pn_norm: f64,
    pub uncertainty: Uncertainty,
    pub bounds: Result<Bounds, NoBound>,
}

impl Design {
    pub fn new(
        b: [f64; 4],
        sigma: f64,
        theta: f64,
        theta1: f64,
        xi: f64,
        unc: Uncertainty,
    ) -> Result<Self, DesignError> {
        validate_observer(&b, sigma, theta, theta1)?;
        positive("controller.xi", xi)?;
        let l = observer_gain(&b, sigma);
        let d = d_matrix(N);
        let p = lyapunov(&d).expect("D is Hurwitz, so the Lyapunov equation has a solution");
        let eig = SymmetricEigen::new(p.clone()).eigenvalues;
        let lambda_max_p = eig.max();
        let lambda_min_p = eig.min();
        let pn_norm = p.column(N - 2).norm();
        let sliding_poles = (&d * theta)
            .complex_eigenvalues()
            .iter()
            .map(|c| Pole { re: c.re, im: c.im })
            .collect();
        let bounds = paper_bounds(theta, xi, lambda_max_p, lambda_min_p, pn_norm, &unc);
        Ok(Self {
            b,
            sigma,
            gamma: gamma(&b, sigma),
            l,
            theta,
            theta1,
            switching_gains: switching_gains(theta, theta1),
            xi,
            observer_poles: roots(&l),
            sliding_poles,
            p: (0..p.nrows())
                .map(|i| p.row(i).iter().copied().collect())
                .collect(),
            lambda_max_p,
            lambda_min_p,
            pn_norm,
            uncertainty: unc,
            bounds,
        })
    }

    /// `A_c - l cᵀ`, the linear error dynamics' matrix.
    pub fn error_matrix(&self) -> Matrix4<f64> {
        let mut a = Matrix4::zeros();
        for i in 0..N {
            a[(i, 0)] = -self.l[i];
            if i + 1 < N {
                a[(i, i + 1)] = 1.0;
            }
        }
        a
    }
}

fn positive(key: &'static str, value: f64) -> Result<(), DesignError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(DesignError::NotPositive { key, value })
    }
}

/// Checks the observer's design constants: b monic Hurwitz, σ, θ, θ1 > 0.
pub fn validate_observer(
    b: &[f64; 4],
    sigma: f64,
    theta: f64,
    theta1: f64,
) -> Result<(), DesignError> {
    if b[0] != 1.0 {
        return Err(DesignError::BLeading(b[0]));
    }
    if !is_hurwitz(&b[1..]) {
        let roots = roots(&b[1..])
            .iter()
            .map(|p| p.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(DesignError::NotHurwitz { b: *b, roots });
    }
    positive("observer.sigma", sigma)?;
    positive("observer.theta", theta)?;
    positive("observer.theta1", theta1)?;
    Ok(())
}

/// δ (41), η (47) and the tracking bound (50), literally as printed, for
/// n = 4, ρ = 2, ξ1 = ξ, ξ2 = 1.
pub fn paper_bounds(
    theta: f64,
    xi: f64,
    lambda_max: f64,
    lambda_min: f64,
    pn_norm: f64,
    u: &Uncertainty,
) -> Result<Bounds, NoBound> {
    let (n, rho) = (N as i32, RHO as i32);
    let needed = 2.0 * u.epsilon * pn_norm + u.mu;
    if theta <= needed {
        return Err(NoBound { theta, needed });
    }
    let core = (u.phi * pn_norm + lambda_max * u.alpha * theta.powi(n - rho))
        / ((theta - needed) * theta.powi(n - rho));
    let root = (lambda_max / lambda_min).sqrt();
    let delta = 2.0 / theta.powi(rho - 2) * root * core;
    let xis = [xi, 1.0];
    let eta_sum: f64 = (1..=RHO)
        .map(|i| xis[i - 1] * binomial(N - 1, i - 1) * theta.powi(i as i32 - 1))
        .sum();
    let track_sum: f64 = (1..=RHO).map(|i| xis[i - 1] * theta.powi(i as i32)).sum();
    Ok(Bounds {
        delta,
        eta_min: delta * eta_sum.abs(),
        tracking: 2.0 / (xi * theta.powi(rho)) * root * core * track_sum,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Design {
        let unc = Uncertainty {
            alpha: 1.0,
            epsilon: 0.1,
            phi: 1.0,
            mu: 1.0,
        };
        Design::new([1.0, 3.0, 3.0, 1.0], 10.0, 50.0, 1.0, 10.0, unc).unwrap()
    }

    #[test]
    fn paper_values_give_the_paper_gains() {
        let d = paper();
        assert_eq!(d.gamma, [-13.0, -33.0, -31.0, -10.0]);
        assert_eq!(d.l, [13.0, 33.0, 31.0, 10.0]);
        assert_eq!(d.switching_gains, [1.0, 150.0, 7500.0, 125000.0]);
    }

    #[test]
    fn observer_poles_are_sigma_and_the_roots_of_b() {
        // (s + 10)(s + 1)³: one pole at -10, three at -1.
        let d = paper();
        let mut re: Vec<f64> = d.observer_poles.iter().map(|p| p.re).collect();
        re.sort_by(f64::total_cmp);
        assert!((re[0] + 10.0).abs() < 1e-6);
        for r in &re[1..] {
            assert!((r + 1.0).abs() < 1e-3, "{re:?}");
        }
        // and they are the eigenvalues of A_c - l cᵀ
        let eig = d.error_matrix().complex_eigenvalues();
        assert!(eig.iter().all(|c| c.re < 0.0));
        // sliding dynamics θ D: triple pole at -θ
        for p in &d.sliding_poles {
            assert!((p.re + 50.0).abs() < 0.5, "{p}");
        }
    }

    #[test]
    fn lyapunov_solution_satisfies_its_equation() {
        let d = d_matrix(4);
        let p = lyapunov(&d).unwrap();
        let res = &p * &d + d.transpose() * &p + DMatrix::identity(3, 3);
        assert!(res.amax() < 1e-10, "residual {res}");
        let eig = SymmetricEigen::new(p).eigenvalues;
        assert!(eig.min() > 0.0, "P must be positive definite");
    }

    #[test]
    fn bounds_shrink_as_theta_grows_and_fail_when_it_is_too_small() {
        let unc = Uncertainty {
            alpha: 1.0,
            epsilon: 0.1,
            phi: 1.0,
            mu: 1.0,
        };
        let b = [1.0, 3.0, 3.0, 1.0];
        let small = Design::new(b, 10.0, 50.0, 1.0, 10.0, unc)
            .unwrap()
            .bounds
            .unwrap();
        let large = Design::new(b, 10.0, 200.0, 1.0, 10.0, unc)
            .unwrap()
            .bounds
            .unwrap();
        assert!(large.delta < small.delta);
        assert!(small.eta_min > small.delta);
        let too_small = Design::new(b, 10.0, 0.5, 1.0, 10.0, unc).unwrap().bounds;
        let e = too_small.unwrap_err();
        assert!(e.needed > e.theta, "{e:?}");
        assert!(e.to_string().contains("must exceed"), "{e}");
    }

    #[test]
    fn non_hurwitz_designs_are_refused() {
        let err = validate_observer(&[1.0, -3.0, 3.0, 1.0], 10.0, 50.0, 1.0).unwrap_err();
        assert!(matches!(err, DesignError::NotHurwitz { .. }), "{err}");
        assert!(err.to_string().contains("observer.b"));
        // s³ + s² + s + 5: a1 a2 < a3, unstable although all coefficients are positive.
        assert!(validate_observer(&[1.0, 1.0, 1.0, 5.0], 10.0, 50.0, 1.0).is_err());
        assert!(validate_observer(&[1.0, 3.0, 3.0, 1.0], -1.0, 50.0, 1.0).is_err());
        assert!(validate_observer(&[2.0, 3.0, 3.0, 1.0], 1.0, 50.0, 1.0).is_err());
    }
}
