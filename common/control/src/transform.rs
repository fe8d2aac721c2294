//! The observer coordinates `z = T(x) = [h, Lf h, Lf² h, Lf³ h]` (eq. 56-58).
//!
//! For this arm T happens to be linear in x (its coefficients depend only on
//! the model), so T⁻¹ (eq. 57) is exact and cheap.

use nalgebra::Matrix4;

use crate::model::FlexJointCoeffs;
use crate::Vec4;

/// `z = T(x)` (eq. 56).
#[inline(always)]
pub fn to_z(c: &FlexJointCoeffs, x: Vec4) -> Vec4 {
    let spring = x[0] - x[2];
    Vec4::new(
        x[2],
        x[3],
        -c.bm * x[3] + c.km * spring,
        (c.bm * c.bm - c.km) * x[3] - c.bm * c.km * spring + c.km * x[1],
    )
}

/// `x = T⁻¹(z)` (eq. 57).
#[inline(always)]
pub fn to_x(c: &FlexJointCoeffs, z: Vec4) -> Vec4 {
    Vec4::new(
        link_angle(c, z),
        (z[3] + c.bm * z[2] + c.km * z[1]) / c.km,
        z[0],
        z[1],
    )
}

/// `x1 = (z3 + Bm z2 + Km z1) / Km`, the link angle the observer needs.
#[inline(always)]
pub fn link_angle(c: &FlexJointCoeffs, z: Vec4) -> f64 {
    (z[2] + c.bm * z[1] + c.km * z[0]) / c.km
}

/// The Jacobian `∂T/∂x` (constant for this arm).
pub fn jacobian(c: &FlexJointCoeffs) -> Matrix4<f64> {
    let (bm, km) = (c.bm, c.km);
    Matrix4::new(
        0.0,
        0.0,
        1.0,
        0.0, //
        0.0,
        0.0,
        0.0,
        1.0, //
        km,
        0.0,
        -km,
        -bm, //
        -bm * km,
        km,
        bm * km,
        bm * bm - km,
    )
}

/// The nominal z-dynamics of the model `c` with torque `u` (eq. 58 with the
/// print's typos fixed, model.md §2; no friction on the link, no π term).
pub fn z_dynamics(c: &FlexJointCoeffs, z: Vec4, u: f64) -> Vec4 {
    ZDynamics::new(c).eval(z, u)
}

/// [`z_dynamics`] with its products and quotients computed once, for the
/// cycle (the observer evaluates it four times a period).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZDynamics {
    inv_jm: f64,
    bm_over_jm: f64,
    ma_km: f64,
    bm_ka: f64,
    ka_plus_km: f64,
    bm: f64,
    u_gain4: f64,
    bm_over_km: f64,
    inv_km: f64,
}

impl ZDynamics {
    pub fn new(c: &FlexJointCoeffs) -> Self {
        Self {
            inv_jm: 1.0 / c.jm,
            bm_over_jm: c.bm / c.jm,
            ma_km: c.ma * c.km,
            bm_ka: c.bm * c.ka,
            ka_plus_km: c.ka + c.km,
            bm: c.bm,
            u_gain4: (c.bm * c.bm - c.km) / c.jm,
            bm_over_km: c.bm / c.km,
            inv_km: 1.0 / c.km,
        }
    }

    #[inline(always)]
    pub fn eval(&self, z: Vec4, u: f64) -> Vec4 {
        // x1 = (z3 + Bm z2 + Km z1) / Km, as in `link_angle`.
        let x1 = z[0] + self.bm_over_km * z[1] + self.inv_km * z[2];
        Vec4::new(
            z[1],
            z[2] + self.inv_jm * u,
            z[3] - self.bm_over_jm * u,
            -self.ma_km * x1.sin() - self.bm_ka * z[1] - self.ka_plus_km * z[2] - self.bm * z[3]
                + self.u_gain4 * u,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ParameterTerm, PhysicalParams, Plant};

    /// A small deterministic generator, so the tests need no extra crate.
    pub(crate) struct Lcg(u64);
    impl Lcg {
        pub(crate) fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    fn models() -> [FlexJointCoeffs; 3] {
        [
            FlexJointCoeffs::from_physical(&PhysicalParams::default(), None),
            FlexJointCoeffs::from_physical(&PhysicalParams::default(), Some(4500.0)),
            FlexJointCoeffs::paper_estimates(),
        ]
    }

    #[test]
    fn inverse_transform_is_the_identity() {
        let mut rng = Lcg(7);
        for c in models() {
            for _ in 0..1000 {
                let x = Vec4::from_fn(|_, _| rng.uniform(-3.0, 3.0));
                let back = to_x(&c, to_z(&c, x));
                assert!((back - x).amax() < 1e-9, "T⁻¹(T(x)) = {back} for x = {x}");
                let z = Vec4::from_fn(|_, _| rng.uniform(-1e3, 1e3));
                let again = to_z(&c, to_x(&c, z));
                assert!((again - z).amax() < 1e-9 * z.amax().max(1.0));
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = Lcg(11);
        let c = models()[0];
        let x = Vec4::from_fn(|_, _| rng.uniform(-1.0, 1.0));
        let j = jacobian(&c);
        for k in 0..4 {
            let mut dx = Vec4::zeros();
            dx[k] = 1e-6;
            let fd = (to_z(&c, x + dx) - to_z(&c, x - dx)) / 2e-6;
            assert!((fd - j.column(k)).amax() < 1e-4);
        }
    }

    #[test]
    fn z_dynamics_equal_the_jacobian_times_the_x_dynamics() {
        let mut rng = Lcg(3);
        for c in models() {
            let plant = Plant::new(
                c,
                ParameterTerm {
                    b: Vec4::zeros(),
                    pi: [0.0; 2],
                },
                Vec4::zeros(),
                1,
            );
            let j = jacobian(&c);
            for _ in 0..1000 {
                let x = Vec4::from_fn(|_, _| rng.uniform(-3.0, 3.0));
                let u = rng.uniform(-50.0, 50.0);
                let lhs = z_dynamics(&c, to_z(&c, x), u);
                let rhs = j * plant.derivative(x, u);
                let scale = rhs.amax().max(1.0);
                assert!(
                    (lhs - rhs).amax() < 1e-9 * scale,
                    "ż = {lhs}, J ẋ = {rhs} at x = {x}, u = {u}"
                );
            }
        }
    }
}
