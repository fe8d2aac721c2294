//! Linear active disturbance rejection control (ADRC) of the motor angle:
//! an extended state observer estimates the angle, its velocity and the
//! "total disturbance" (everything but `b0 u`: the spring, gravity, the
//! model's errors), and the torque cancels it.
//!
//! ```text
//! y'' = f + b0 u                         (the arm seen from the motor)
//! ESO:  ẑ1' = ẑ2 + β1 e,  ẑ2' = ẑ3 + b0 u + β2 e,  ẑ3' = β3 e,   e = y − ẑ1
//!       β = [3ωo, 3ωo², ωo³]
//! u = (ωc² (yr − ẑ1) + 2ωc (yr' − ẑ2) + yr'' − ẑ3) / b0,   |u| ≤ u_max
//! ```
//!
//! The reference's feedforward is ADRC's own, `yr'' / b0`, not the rigid
//! arm's `(Ĵm + Ĵa) yr'' + F̂m yr'` the other baselines share: the ESO
//! already estimates the spring's torque (which carries the link's
//! inertia) and the friction as part of f, and cancels them, so the
//! rigid arm's term would count them twice (the motor driven to
//! (Ĵm + Ĵa)/Ĵm = 16 times the reference's acceleration, which the
//! feedback must then undo with an error; see docs/reproduction.md §8).
//!
//! Han, "From PID to active disturbance rejection control", *IEEE Trans.
//! Industrial Electronics* 56 (2009) 900-906; the linear form and its
//! tuning by two bandwidths, Gao, "Scaling and bandwidth-parameterization
//! based controller tuning", *Proc. American Control Conference* (2003).
//! The ESO is driven by the torque applied (after the limit): no windup.
//! Discretised exactly with `y` and `u` held over the period.
//!
//! In the telemetry: ẑ = [ẑ1, ẑ2, 0, 0], θ = 0, η = 0, S = ẑ3 (the total
//! disturbance, rad/s²).

use nalgebra::{Matrix3, Matrix5, Vector3};
use serde::{Deserialize, Serialize};

use super::riccati::{bounded_exp, NoSolution};
use crate::model::FlexJointCoeffs;
use crate::reference::Reference;
use crate::step::{LastAngle, StepOutput};
use crate::Vec4;

/// The law's bandwidths and gain, each designed on the model when unset.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdrcConfig {
    /// The closed loop's bandwidth ωc (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller_bandwidth: Option<f64>,
    /// The observer's bandwidth ωo (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observer_bandwidth: Option<f64>,
    /// b0 (1/(kg·m²)).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub b0: Option<f64>,
}

/// The values the law runs with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdrcGains {
    pub controller_bandwidth: f64,
    pub observer_bandwidth: f64,
    pub b0: f64,
}

impl AdrcGains {
    /// On the nominal model: b0 = 1/Ĵm, the input's gain at high
    /// frequency (the arm above its resonance is the motor alone; an
    /// ADRC whose b0 is below the plant's gain there is unstable: with
    /// the rigid arm's 1/(Ĵm + Ĵa) the torque beat between its limits on
    /// every plant tried, even one 100 times stiffer); ωc as pd-gravity's
    /// ωn (a quarter of the free joint's resonance), and ωo four times the
    /// resonance, so that the spring's torque is in the total disturbance
    /// the observer estimates (Gao's 3-5 ωc would leave it out).
    pub fn designed(m: &FlexJointCoeffs) -> Self {
        let wn = super::pd_gravity::PdGravityGains::natural_frequency(m);
        Self {
            controller_bandwidth: wn,
            observer_bandwidth: 16.0 * wn,
            b0: 1.0 / m.jm,
        }
    }

    pub fn from_config(cfg: &AdrcConfig, m: &FlexJointCoeffs) -> Self {
        let d = Self::designed(m);
        Self {
            controller_bandwidth: cfg.controller_bandwidth.unwrap_or(d.controller_bandwidth),
            observer_bandwidth: cfg.observer_bandwidth.unwrap_or(d.observer_bandwidth),
            b0: cfg.b0.unwrap_or(d.b0),
        }
    }

    pub fn entries(&self) -> [(&'static str, f64); 3] {
        [
            (
                "controller.adrc.controller_bandwidth",
                self.controller_bandwidth,
            ),
            (
                "controller.adrc.observer_bandwidth",
                self.observer_bandwidth,
            ),
            ("controller.adrc.b0", self.b0),
        ]
    }
}

/// The law with its observer's state.
#[derive(Clone, Debug)]
pub struct Adrc {
    pub gains: AdrcGains,
    reference: Reference,
    u_max: f64,
    period: f64,
    /// ẑ⁺ = Φ ẑ + γy y + γu u.
    phi: Matrix3<f64>,
    gamma_y: Vector3<f64>,
    gamma_u: Vector3<f64>,
    z: Vector3<f64>,
    last_y: LastAngle,
}

impl Adrc {
    pub fn new(
        gains: AdrcGains,
        reference: Reference,
        u_max: f64,
        z0: Vec4,
        period: f64,
    ) -> Result<Self, NoSolution> {
        let w = gains.observer_bandwidth;
        let beta = Vector3::new(3.0 * w, 3.0 * w * w, w * w * w);
        let mut a = Matrix5::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&Matrix3::new(
            -beta[0], 1.0, 0.0, -beta[1], 0.0, 1.0, -beta[2], 0.0, 0.0,
        ));
        a.fixed_view_mut::<3, 1>(0, 3).copy_from(&beta);
        a[(1, 4)] = gains.b0;
        let e = bounded_exp(&(a * period))?;
        Ok(Self {
            gains,
            reference,
            u_max,
            period,
            phi: e.fixed_view::<3, 3>(0, 0).into_owned(),
            gamma_y: e.fixed_view::<3, 1>(0, 3).into_owned(),
            gamma_u: e.fixed_view::<3, 1>(0, 4).into_owned(),
            z: Vector3::new(z0[0], z0[1], 0.0),
            last_y: LastAngle::default(),
        })
    }

    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        let r = self.reference.sample(t);
        let g = &self.gains;
        let wc = g.controller_bandwidth;
        let (e, ed) = (r.r - self.z[0], r.rd - self.z[1]);
        let raw = (wc * wc * e + 2.0 * wc * ed + r.rdd - self.z[2]) / g.b0;
        super::baseline_output(
            raw,
            self.u_max,
            self.z[2],
            r,
            Vec4::new(self.z[0], self.z[1], 0.0, 0.0),
        )
    }

    /// The ESO over the period with `y` and the applied torque held (a
    /// non-finite `y` refused: the last finite one held; before any, ẑ1).
    #[inline(always)]
    pub fn advance(&mut self, y: f64, out: &StepOutput) -> bool {
        let (y, valid) = self.last_y.take(y, self.z[0]);
        self.z = self.phi * self.z + self.gamma_y * y + self.gamma_u * out.u;
        valid
    }

    pub fn period(&self) -> f64 {
        self.period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eso_finds_the_disturbance_that_holds_the_angle_still() {
        let m = FlexJointCoeffs::paper_estimates();
        let g = AdrcGains::designed(&m);
        let mut adrc =
            Adrc::new(g, Reference::default(), f64::INFINITY, Vec4::zeros(), 1e-3).unwrap();
        // y held at 0.4 against u = 1: y'' = 0 = f + b0 u, so f = −b0.
        let out = StepOutput {
            u: 1.0,
            ..StepOutput::default()
        };
        for _ in 0..5000 {
            adrc.advance(0.4, &out);
        }
        let z = adrc.z;
        assert!((z[0] - 0.4).abs() < 1e-9 && z[1].abs() < 1e-9, "{z:?}");
        assert!((z[2] + g.b0).abs() < 1e-9, "{z:?}");
    }

    #[test]
    fn on_the_reference_with_no_disturbance_the_torque_is_the_references_acceleration_over_b0() {
        let m = FlexJointCoeffs::paper_estimates();
        let g = AdrcGains::designed(&m);
        let reference = Reference::default();
        let mut adrc = Adrc::new(g, reference, f64::INFINITY, Vec4::zeros(), 1e-3).unwrap();
        let t = 0.3;
        let r = reference.sample(t);
        adrc.z = Vector3::new(r.r, r.rd, 0.0);
        let u = adrc.output(t).u;
        assert!(
            (u - r.rdd / g.b0).abs() < 1e-12,
            "{u} against {}",
            r.rdd / g.b0
        );
        // The disturbance estimated is cancelled, one for one.
        adrc.z[2] = 3.0;
        let cancelled = adrc.output(t).u;
        assert!((cancelled - (r.rdd - 3.0) / g.b0).abs() < 1e-12);
    }

    #[test]
    fn the_exact_discretisation_matches_a_fine_integration() {
        let m = FlexJointCoeffs::paper_estimates();
        let g = AdrcGains::designed(&m);
        let mut adrc =
            Adrc::new(g, Reference::default(), f64::INFINITY, Vec4::zeros(), 1e-3).unwrap();
        adrc.z = Vector3::new(0.1, -0.5, 2.0);
        let (y, u) = (0.3, -4.0);
        let w = g.observer_bandwidth;
        let beta = [3.0 * w, 3.0 * w * w, w * w * w];
        let mut z = adrc.z;
        let n = 200_000;
        let h = 1e-3 / n as f64;
        for _ in 0..n {
            let e = y - z[0];
            let d = Vector3::new(
                z[1] + beta[0] * e,
                z[2] + g.b0 * u + beta[1] * e,
                beta[2] * e,
            );
            z += d * h;
        }
        adrc.advance(
            y,
            &StepOutput {
                u,
                ..StepOutput::default()
            },
        );
        assert!(
            (adrc.z - z).norm() < 1e-3 * z.norm(),
            "{:?} vs {z:?}",
            adrc.z
        );
    }
}
