//! The offline closed loop: the plant and the observer-controller in one
//! process, as fast as the CPU goes, with the very `step()` the controller
//! process runs.

mod response;

pub use response::{
    fault_responses, responses, FaultResponse, Versus, WindowResponse, RESPONSE_WINDOW_S,
};

use serde::{Deserialize, Serialize};

use crate::arm::Arm;
use crate::compare::nan_max;
use crate::config::{Config, ConfigError};
use crate::law::Law;
use crate::model::FlexJointCoeffs;
use crate::step::StepOutput;
use crate::transform;

/// One control period of a run (the CSV's row, plus the observer error).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Row {
    pub t: f64,
    pub y: f64,
    pub yr: f64,
    pub u: f64,
    /// True state `[q1, q1', q2, q2']` at `t`.
    pub q: [f64; 4],
    pub z_hat: [f64; 4],
    pub theta: [f64; 4],
    pub eta: f64,
    pub s: f64,
    /// `z - ẑ`, with z = T(x) in the true plant's coordinates.
    pub z_err: [f64; 4],
    pub saturated: bool,
}

/// The CSV header of a trajectory (one row per control period).
pub const CSV_HEADER: [&str; 18] = [
    "t", "y", "yr", "u", "q1", "q1_dot", "q2", "q2_dot", "z_hat1", "z_hat2", "z_hat3", "z_hat4",
    "theta1", "theta2", "theta3", "theta4", "eta", "s",
];

impl Row {
    /// The row's values in [`CSV_HEADER`] order.
    pub fn csv_values(&self) -> [f64; 18] {
        let (q, z, th) = (self.q, self.z_hat, self.theta);
        [
            self.t, self.y, self.yr, self.u, q[0], q[1], q[2], q[3], z[0], z[1], z[2], z[3], th[0],
            th[1], th[2], th[3], self.eta, self.s,
        ]
    }
}

/// Summary figures of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub tracking: Tracking,
    pub observer_error: ObserverError,
    pub chattering: Chattering,
    /// Fraction of periods in which the torque limit was active.
    pub saturated_fraction: f64,
    /// Whether every recorded value stayed finite.
    pub finite: bool,
}

/// `|y - yr|` on `[settle, end]`; a NaN row makes both NaN.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub rms: f64,
    pub max: f64,
    pub settle: f64,
}

/// `|z_i - ẑ_i|` per state; each maximum NaN if a row of it is.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObserverError {
    /// Max on `[settle, end]`.
    pub max: [f64; 4],
    /// Max over the whole run (the transient included).
    pub max_overall: [f64; 4],
    /// Max of `|q1 - q̂1|` (link angle, rad) on `[settle, end]`.
    pub link_angle_max: f64,
}

/// Total variation of u per second: a chattering index.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chattering {
    /// On `[0, 2)` s: the transient.
    pub transient: f64,
    /// On `[settle, end]`.
    pub steady: f64,
}

/// A finished run.
#[derive(Clone, Debug)]
pub struct SimRun {
    pub rows: Vec<Row>,
    pub metrics: Metrics,
}

/// Plant and observer-controller, ready to run.
pub struct Simulation {
    arm: Arm,
    oc: Law,
    true_coeffs: FlexJointCoeffs,
    model_coeffs: FlexJointCoeffs,
    cycles: u64,
    settle: f64,
}

impl Simulation {
    pub fn new(cfg: &Config) -> Result<Self, ConfigError> {
        Ok(Self {
            oc: cfg.build_law()?,
            arm: Arm::new(cfg),
            true_coeffs: cfg.plant.coeffs(),
            model_coeffs: cfg.model.coeffs(),
            cycles: cfg.sim.cycles(),
            settle: cfg.sim.settle(),
        })
    }

    /// Runs the closed loop; one [`Row`] per control period.
    pub fn run(self) -> SimRun {
        self.run_with(|law, t, y| law.step(t, y))
    }

    /// [`Simulation::run`] with each period's law called through `step`
    /// (a timer around it, or [`crate::law::measured_step`] for callgrind):
    /// the same loop, so what is measured is what runs.
    pub fn run_with(mut self, mut step: impl FnMut(&mut Law, f64, f64) -> StepOutput) -> SimRun {
        let period = self.oc.period();
        let mut rows = Vec::with_capacity(self.cycles as usize);
        for k in 0..self.cycles {
            // t from k, not accumulated, so that every process computes the same t.
            let t = k as f64 * period;
            let y = self.arm.output();
            let out = step(&mut self.oc, t, self.arm.measure(t));
            let x = self.arm.state();
            let u = self.arm.drive(t, out.u);
            let z = transform::to_z(&self.true_coeffs, x);
            rows.push(Row {
                t,
                y,
                yr: out.r.r,
                u,
                q: x.into(),
                z_hat: out.z_hat.into(),
                theta: out.theta.into(),
                eta: out.eta,
                s: out.s,
                z_err: (z - out.z_hat).into(),
                saturated: out.saturated,
            });
        }
        let metrics = metrics(&rows, period, self.settle, &self.model_coeffs);
        SimRun { rows, metrics }
    }
}

/// The rows of the steady window `[settle, end]`.
pub fn steady(rows: &[Row], settle: f64) -> impl Iterator<Item = &Row> {
    rows.iter().filter(move |r| r.t >= settle - 1e-12)
}

/// The summary figures of a trajectory sampled every `period`.
pub fn metrics(rows: &[Row], period: f64, settle: f64, model: &FlexJointCoeffs) -> Metrics {
    let steady: Vec<&Row> = steady(rows, settle).collect();
    // Maxima that a NaN row cannot fall out of (compare::nan_max).
    let (mut sq, mut max) = (0.0, 0.0f64);
    for r in &steady {
        let e = r.y - r.yr;
        sq += e * e;
        max = nan_max(max, e.abs());
    }
    let rms = if steady.is_empty() {
        f64::NAN
    } else {
        (sq / steady.len() as f64).sqrt()
    };
    let max_err = |rs: &mut dyn Iterator<Item = &Row>| {
        rs.fold([0.0f64; 4], |m, r| {
            std::array::from_fn(|i| nan_max(m[i], r.z_err[i].abs()))
        })
    };
    let link_angle_max = steady
        .iter()
        .map(|r| (r.q[0] - transform::link_angle(model, r.z_hat.into())).abs())
        .fold(0.0, nan_max);
    let tv = |from: f64, to: f64| {
        let span: Vec<&Row> = rows
            .iter()
            .filter(|r| r.t >= from - 1e-12 && r.t < to)
            .collect();
        let var: f64 = span.windows(2).map(|w| (w[1].u - w[0].u).abs()).sum();
        let seconds = (span.len().saturating_sub(1)) as f64 * period;
        if seconds > 0.0 {
            var / seconds
        } else {
            0.0
        }
    };
    let end = rows.last().map_or(0.0, |r| r.t + period);
    Metrics {
        tracking: Tracking { rms, max, settle },
        observer_error: ObserverError {
            max: max_err(&mut steady.iter().copied()),
            max_overall: max_err(&mut rows.iter()),
            link_angle_max,
        },
        chattering: Chattering {
            transient: tv(0.0, 2.0),
            steady: tv(settle, end),
        },
        saturated_fraction: rows.iter().filter(|r| r.saturated).count() as f64
            / rows.len().max(1) as f64,
        finite: rows
            .iter()
            .all(|r| r.csv_values().iter().all(|v| v.is_finite())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fault::FaultSpec;

    fn one_second() -> (Config, Vec<Row>) {
        let mut cfg = Config::default();
        cfg.sim.duration = 1.0;
        cfg.sim.settle = Some(0.5);
        let rows = Simulation::new(&cfg).unwrap().run().rows;
        (cfg, rows)
    }

    #[test]
    fn a_nan_row_makes_each_maximum_nan_not_the_largest_of_the_others() {
        let (cfg, mut rows) = one_second();
        let of = |rows: &[Row]| metrics(rows, cfg.sim.period(), 0.5, &cfg.model.coeffs());
        let m = of(&rows);
        assert!(m.finite && m.tracking.max.is_finite(), "{m:?}");
        assert!(m.observer_error.link_angle_max.is_finite(), "{m:?}");
        // One row of the steady window broken: y, one state's error, the link angle.
        let k = rows.len() - 10;
        rows[k].y = f64::NAN;
        rows[k].z_err[1] = f64::NAN;
        rows[k].q[0] = f64::NAN;
        let m = of(&rows);
        assert!(!m.finite);
        assert!(m.tracking.rms.is_nan() && m.tracking.max.is_nan(), "{m:?}");
        let e = &m.observer_error;
        assert!(e.max[1].is_nan() && e.max_overall[1].is_nan(), "{e:?}");
        assert!(e.link_angle_max.is_nan(), "{e:?}");
        assert!(
            e.max[0].is_finite(),
            "the other states keep their figures: {e:?}"
        );
    }

    #[test]
    fn a_nan_row_in_a_fault_s_window_makes_its_maxima_nan() {
        let (_, without) = one_second();
        let mut with = without.clone();
        let k = with.len() / 2 + 10;
        with[k].z_err[0] = f64::NAN;
        with[k].eta = f64::NAN;
        with[k].theta[2] = f64::NAN;
        let fault: FaultSpec = "stiffness=0.5@0.5".parse().unwrap();
        let r = &responses(&with, &without, &[fault], 0.2)[0].first;
        assert!(r.motor_angle_error_max.with_fault.is_nan(), "{r:?}");
        assert!(r.eta_max.with_fault.is_nan(), "{r:?}");
        assert!(r.theta_max.with_fault[2].is_nan(), "{r:?}");
        assert!(r.theta_max.with_fault[0].is_finite(), "{r:?}");
        assert!(r.motor_angle_error_max.without.is_finite(), "{r:?}");
    }
}
