//! PD on the motor angle with on-line gravity compensation: the
//! industrial default for an elastic joint sensed on the motor side.
//!
//! ```text
//! u = ff(yr) + g(q̄1(q̂2)) − Kp (q̂2 − yr) − Kd (v̂2 − yr'),   |u| ≤ u_max
//! ```
//!
//! De Luca, Siciliano and Zollo, "PD control with on-line gravity
//! compensation for robots with elastic joints: theory and experiments",
//! Automatica 41 (2005): the gravity torque is evaluated at the link angle
//! `q̄1` that the motor angle implies at rest, the solution of
//! `θ = q + (M̂gl / k̂) sin q` (a contraction while k̂ > M̂gl, the paper's
//! condition; solved by a fixed number of iterations). With a set point
//! and `Kp > 0, Kd > 0` it is globally asymptotically stable (Tomei 1991
//! for the constant-compensation case); here it tracks the paper's motor
//! reference with the rigid-body feedforward every baseline shares
//! ([`super::Feedforward`]). q̂2 and v̂2 are the kinematic filter's
//! ([`super::kinematic`]), predicted to the sample time.
//!
//! In the telemetry: ẑ = [q̂2, v̂2, 0, 0] (the law estimates no more),
//! θ = 0, η = 0, S = (v̂2 − yr') + (Kp/Kd)(q̂2 − yr), the PD's own error
//! combination.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::kinematic::KinematicFilter;
use super::riccati::NoSolution;
use super::Feedforward;
use crate::model::FlexJointCoeffs;
use crate::reference::Reference;
use crate::step::{LastAngle, StepOutput};
use crate::Vec4;

/// Iterations of the gravity compensation's fixed point: with the
/// nominal M̂gl/k̂ = 0.1 the error after 6 is 1e-6 of the first.
const GRAVITY_ITERATIONS: usize = 6;

/// The law's gains, each designed on the nominal model when unset.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdGravityConfig {
    /// Kp (N·m/rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp: Option<f64>,
    /// Kd (N·m·s/rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd: Option<f64>,
    /// The kinematic filter's bandwidth (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bandwidth: Option<f64>,
}

/// The gains the law runs with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PdGravityGains {
    pub kp: f64,
    pub kd: f64,
    pub bandwidth: f64,
}

impl PdGravityGains {
    /// The literature design on the nominal model `m`: the rigid arm
    /// (`Ĵm + Ĵa`, `F̂m`) closed at ωn, a quarter of the free joint's
    /// resonance `√(k̂ (1/Ĵm + 1/Ĵa))`, critically damped, so that the PD
    /// leaves the flexible mode alone. The filter at twice `Kd / Ĵm`: the
    /// damping acts on the light motor alone, whose velocity loop is that
    /// fast, and a velocity estimate slower than the loop it closes makes
    /// it oscillate (at 5 ωn, 87 rad/s, the torque beat between its limits).
    pub fn designed(m: &FlexJointCoeffs) -> Self {
        let wn = Self::natural_frequency(m);
        let j = m.jm + super::link_inertia(m);
        let kd = (2.0 * j * wn - m.bm * m.jm).max(0.0);
        Self {
            kp: j * wn * wn,
            kd,
            bandwidth: (2.0 * kd / m.jm).max(wn),
        }
    }

    /// ωn: a quarter of the free joint's resonance `√(k̂ (1/Ĵm + 1/Ĵa))`.
    pub fn natural_frequency(m: &FlexJointCoeffs) -> f64 {
        let k = m.km * m.jm;
        (k * (1.0 / m.jm + 1.0 / super::link_inertia(m))).sqrt() / 4.0
    }

    pub fn entries(&self) -> [(&'static str, f64); 3] {
        [
            ("controller.pd-gravity.kp", self.kp),
            ("controller.pd-gravity.kd", self.kd),
            ("controller.pd-gravity.bandwidth", self.bandwidth),
        ]
    }

    /// `cfg`'s gains, the designed ones where it leaves them unset.
    pub fn from_config(cfg: &PdGravityConfig, m: &FlexJointCoeffs) -> Self {
        let d = Self::designed(m);
        Self {
            kp: cfg.kp.unwrap_or(d.kp),
            kd: cfg.kd.unwrap_or(d.kd),
            bandwidth: cfg.bandwidth.unwrap_or(d.bandwidth),
        }
    }
}

/// The gravity torque at the link angle a motor angle implies at rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GravityCompensation {
    /// M̂gl (N·m).
    pub mgl: f64,
    /// M̂gl / k̂ (< 1).
    pub ratio: f64,
}

impl GravityCompensation {
    pub fn new(m: &FlexJointCoeffs) -> Self {
        let mgl = m.ma * super::link_inertia(m);
        Self {
            mgl,
            ratio: mgl / (m.km * m.jm),
        }
    }

    /// `q̄1` with `θ = q̄1 + (M̂gl/k̂) sin q̄1`.
    #[inline(always)]
    pub fn link_angle(&self, motor: f64) -> f64 {
        let mut q = motor;
        for _ in 0..GRAVITY_ITERATIONS {
            q = motor - self.ratio * q.sin();
        }
        q
    }

    #[inline(always)]
    pub fn torque(&self, motor: f64) -> f64 {
        self.mgl * self.link_angle(motor).sin()
    }
}

/// The law with its filter's state.
#[derive(Clone, Debug)]
pub struct PdGravity {
    pub gains: PdGravityGains,
    feedforward: Feedforward,
    gravity: GravityCompensation,
    reference: Reference,
    u_max: f64,
    period: f64,
    filter: KinematicFilter,
    /// [q̂2, v̂2] at the next sample time.
    x: Vector2<f64>,
    last_y: LastAngle,
}

impl PdGravity {
    /// The law on the nominal model `m`, starting from the estimate
    /// `[z0_1, z0_2]` (the observer's configured ẑ(0)).
    pub fn new(
        gains: PdGravityGains,
        m: &FlexJointCoeffs,
        reference: Reference,
        u_max: f64,
        z0: Vec4,
        period: f64,
    ) -> Result<Self, NoSolution> {
        Ok(Self {
            feedforward: super::feedforward(m),
            gravity: GravityCompensation::new(m),
            filter: KinematicFilter::new(gains.bandwidth, period)?,
            gains,
            reference,
            u_max,
            period,
            x: Vector2::new(z0[0], z0[1]),
            last_y: LastAngle::default(),
        })
    }

    #[inline(always)]
    pub fn output(&self, t: f64) -> StepOutput {
        let r = self.reference.sample(t);
        let (p, v) = (self.x[0], self.x[1]);
        let (e, ed) = (p - r.r, v - r.rd);
        let g = &self.gains;
        let raw = self.feedforward.torque(&r) + self.gravity.torque(p) - g.kp * e - g.kd * ed;
        super::baseline_output(
            raw,
            self.u_max,
            if g.kd > 0.0 { ed + g.kp / g.kd * e } else { e },
            r,
            Vec4::new(p, v, 0.0, 0.0),
        )
    }

    /// The filter over the period with `y` held (a non-finite `y`
    /// refused, the last finite one held; before any, q̂2 itself).
    #[inline(always)]
    pub fn advance(&mut self, y: f64, _out: &StepOutput) -> bool {
        let (y, valid) = self.last_y.take(y, self.x[0]);
        self.x = self.filter.advance(self.x, y);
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
    fn the_gravity_compensation_inverts_the_springs_rest_deflection() {
        let g = GravityCompensation::new(&FlexJointCoeffs::paper_estimates());
        // M̂a Ĵa = 30 · 0.9, k̂ = 4500 · 0.06.
        assert!((g.mgl - 27.0).abs() < 1e-12 && (g.ratio - 0.1).abs() < 1e-12);
        for q1 in [-2.0, -0.3, 0.0, 0.8, 1.5, 3.0] {
            let motor = q1 + g.ratio * f64::sin(q1);
            assert!((g.link_angle(motor) - q1).abs() < 1e-5, "{q1}");
        }
    }

    #[test]
    fn the_designed_gains_close_the_rigid_arm_below_the_joints_resonance() {
        let m = FlexJointCoeffs::paper_estimates();
        let g = PdGravityGains::designed(&m);
        // √(270 (1/0.06 + 1/0.9)) = √4800; ωn a quarter of it.
        let wn = 4800f64.sqrt() / 4.0;
        assert!((g.kp - 0.96 * wn * wn).abs() < 1e-9, "{g:?}");
        assert!((g.kd - (2.0 * 0.96 * wn - 0.09)).abs() < 1e-9, "{g:?}");
        assert!((g.bandwidth - 2.0 * g.kd / 0.06).abs() < 1e-9);
        let set = PdGravityGains::from_config(
            &PdGravityConfig {
                kp: Some(100.0),
                ..PdGravityConfig::default()
            },
            &m,
        );
        assert_eq!((set.kp, set.kd), (100.0, g.kd));
    }

    #[test]
    fn the_torque_at_rest_on_the_reference_is_gravity_and_the_feedforward() {
        let m = FlexJointCoeffs::paper_estimates();
        let reference = Reference::default();
        let gains = PdGravityGains::designed(&m);
        let t = 0.3;
        let r = reference.sample(t);
        // The estimate on the reference: only feedforward and gravity.
        let pd = PdGravity::new(
            gains,
            &m,
            reference,
            f64::INFINITY,
            Vec4::new(r.r, r.rd, 0.0, 0.0),
            1e-3,
        )
        .unwrap();
        let out = pd.output(t);
        let want =
            super::super::feedforward(&m).torque(&r) + GravityCompensation::new(&m).torque(r.r);
        assert!((out.u - want).abs() < 1e-12, "{} vs {want}", out.u);
        assert_eq!((out.s, out.eta), (0.0, 0.0));
        // Off the reference, the PD pulls back, and the limit holds.
        let low = PdGravity::new(
            gains,
            &m,
            reference,
            5.0,
            Vec4::new(r.r - 1.0, r.rd, 0.0, 0.0),
            1e-3,
        )
        .unwrap();
        let o = low.output(t);
        assert!(o.u == 5.0 && o.saturated, "{o:?}");
    }
}
