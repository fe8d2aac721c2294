//! The simulated arm as a loop drives it: the true plant with its faults,
//! sampled at the start of each period and driven over it with one torque.
//! The offline simulation and the plant process both advance it this way.

use crate::config::Config;
use crate::fault::FaultSchedule;
use crate::model::Plant;
use crate::Vec4;

/// The true plant plus its fault schedule, one period at a time.
#[derive(Clone, Debug)]
pub struct Arm {
    plant: Plant,
    faults: FaultSchedule,
    period: f64,
}

impl Arm {
    pub fn new(cfg: &Config) -> Self {
        Self {
            plant: cfg.build_plant(),
            faults: FaultSchedule::new(&cfg.faults, cfg.plant.coeffs()),
            period: cfg.sim.period(),
        }
    }

    /// The true state `[q1, q1', q2, q2']` now.
    #[inline(always)]
    pub fn state(&self) -> Vec4 {
        self.plant.state()
    }

    /// The true motor angle now.
    #[inline(always)]
    pub fn output(&self) -> f64 {
        self.plant.output()
    }

    /// What the sensor reports at `t` (faults aside, the motor angle).
    #[inline]
    pub fn measure(&mut self, t: f64) -> f64 {
        self.faults.measure(t, self.plant.output())
    }

    /// Drives the arm over the period from `t` with the commanded torque
    /// `u`; returns the torque the motor delivered (a torque fault delays
    /// or drops it, an actuator fault scales it).
    #[inline]
    pub fn drive(&mut self, t: f64, u: f64) -> f64 {
        let faulted = self.faults.plant_at(t);
        self.plant.coeffs = faulted.coeffs;
        let delivered = self.faults.torque(t, u) * faulted.actuator_gain;
        self.plant.step(delivered, self.period);
        delivered
    }
}
