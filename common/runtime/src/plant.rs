//! The plant's cycle: on the absolute schedule `t_k = t_0 + k T`, wake,
//! publish the motor angle, wait for the torque answering it until
//! `t_k + budget`, apply it (or hold the last one; the watchdog's safe torque
//! after too many misses in a row), drive the arm over the period, publish
//! the ground truth.

use flexjoint_control::arm::Arm;
use flexjoint_control::config::Config;
use flexjoint_control::guard::{TorqueRejections, TorqueVerdict};
use flexjoint_control::watchdog::{SafeTorque, Watchdog, WatchdogReport};
use flexjoint_report::{PlantReport, PortFailures, PLANT_HISTOGRAMS};
use flexjoint_rt::clock::{Clock, Wake};
use flexjoint_rt::stats::LatencyHistogram;
use flexjoint_wire::msg::{flags, PlantState, SensorSample, TorqueSample};
use flexjoint_wire::port::{Inbox, Outbox};
use flexjoint_wire::wait::Waited;

use crate::meter::Measured;
use crate::{Record, Runner};

/// The plant's part of one cycle, free of I/O and of time: the arm, the
/// torque it holds, the judgement of an answer, the safe torque law.
pub struct PlantTask {
    arm: Arm,
    period_s: f64,
    u_max: f64,
    safe: SafeTorque,
    safe_damping: f64,
    /// The torque applied over the coming period (held across misses).
    u: f64,
}

impl PlantTask {
    pub fn new(cfg: &Config, safe: SafeTorque, safe_damping: f64) -> Self {
        Self {
            arm: Arm::new(cfg),
            period_s: cfg.sim.period(),
            u_max: cfg.controller.u_max,
            safe,
            safe_damping,
            u: 0.0,
        }
    }

    /// The plant's clock: k periods, computed from k (never accumulated) as
    /// the offline simulation does.
    #[inline(always)]
    fn sim_time(&self, k: u64) -> f64 {
        k as f64 * self.period_s
    }

    /// Cycle `k`'s sensor sample: the motor angle as the sensor reports it.
    #[inline]
    pub fn sample(&mut self, k: u64, t_sample_ns: u64, warm: bool) -> SensorSample {
        let sim_time = self.sim_time(k);
        SensorSample {
            seq: k,
            t_sample_ns,
            sim_time,
            y: self.arm.measure(sim_time),
            flags: if warm { flags::WARMUP } else { 0 },
            reserved: 0,
        }
    }

    /// Judges the torque of an answer to this cycle; holds it if accepted
    /// (limited to ±u_max) and returns it, `None` if refused (NaN, ∞).
    #[inline]
    pub fn accept(&mut self, u: f64, rejections: &mut TorqueRejections) -> Option<f64> {
        let applied = rejections.count(TorqueVerdict::of(u, self.u_max))?;
        self.u = applied;
        Some(applied)
    }

    /// The watchdog took over: the safe torque law replaces whatever is held.
    #[inline]
    pub fn make_safe(&mut self) {
        self.u = self.safe.torque(self.arm.state()[3], self.safe_damping);
    }

    /// Drives the arm over cycle `k` with the held torque; the record shows
    /// the state at the sample and the torque the motor delivered.
    #[inline]
    pub fn drive(
        &mut self,
        k: u64,
        t_sample_ns: u64,
        t_torque_ns: u64,
        flags: u32,
        miss_run: u64,
    ) -> PlantState {
        let sim_time = self.sim_time(k);
        let x = self.arm.state();
        let delivered = self.arm.drive(sim_time, self.u);
        PlantState {
            seq: k,
            t_sample_ns,
            t_torque_ns,
            sim_time,
            x: x.into(),
            u: delivered,
            flags,
            miss_run: miss_run.min(u32::MAX as u64) as u32,
        }
    }

    /// The END sample after `cycles` cycles (its seq is the number run).
    pub fn end_sample(&self, cycles: u64, t_ns: u64) -> SensorSample {
        SensorSample {
            seq: cycles,
            t_sample_ns: t_ns,
            sim_time: self.sim_time(cycles),
            y: self.arm.output(),
            flags: flags::END,
            reserved: 0,
        }
    }
}

/// The plant's timing and watchdog, resolved before the first cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSchedule {
    /// Cycles to run (`u64::MAX`: until stopped).
    pub cycles: u64,
    pub warmup_cycles: u64,
    pub period_ns: u64,
    /// Deadline of the answer after t_k.
    pub budget_ns: u64,
    /// How to wait for t_k.
    pub wake: Wake,
    /// t_0 is this long after the call (time to settle after set-up).
    pub lead_ns: u64,
    pub safe_after: u32,
    pub resume_after: u32,
    /// Rows of the record (rows past it are counted as dropped).
    pub record_rows: usize,
}

/// The plant's three ends of the wire.
pub struct PlantPorts<S, P, T> {
    pub sensor: S,
    pub state: P,
    pub torque: T,
}

/// Indices of the plant's histograms, in [`PLANT_HISTOGRAMS`] order.
const ROUND_TRIP: usize = 0;
const TO_CONTROLLER: usize = 1;
const TO_PLANT: usize = 2;
const WAKE_JITTER: usize = 3;

/// What a plant run measured.
#[derive(Debug)]
pub struct PlantRun {
    /// Cycles run, warm-up included.
    pub cycles: u64,
    pub stopped_by_signal: bool,
    pub deadline_misses: u64,
    pub warmup_misses: u64,
    pub longest_miss_run: u64,
    pub torque_rejections: TorqueRejections,
    pub watchdog: WatchdogReport,
    /// In [`PLANT_HISTOGRAMS`] order.
    pub histograms: [LatencyHistogram; 4],
    pub record: Record<PlantState>,
    pub measured: Measured,
    pub port_failures: PortFailures,
}

impl PlantRun {
    /// Fills the measured part of the plant's report.
    pub fn fill(&self, rep: &mut PlantReport) {
        rep.cycles = self.cycles;
        rep.stopped_by_signal = self.stopped_by_signal;
        rep.deadline_misses = self.deadline_misses;
        rep.warmup_misses = self.warmup_misses;
        rep.longest_miss_run = self.longest_miss_run;
        rep.torque_rejections = self.torque_rejections;
        rep.stale_torques = self.torque_rejections.late;
        rep.watchdog = self.watchdog;
        fill_counts!(self, rep, PLANT_HISTOGRAMS);
    }
}

/// Per-cycle state of the plant loop that is neither the task's nor the meter's.
struct Cycle {
    miss_run: u64,
    run: PlantRun,
    watchdog: Watchdog,
}

impl<C: Clock> Runner<C> {
    /// Runs the plant's cycles until `schedule.cycles` or a stop request,
    /// then publishes END. Allocates nothing after its first lines.
    pub fn run_plant<S, P, T>(
        &mut self,
        task: &mut PlantTask,
        ports: &mut PlantPorts<S, P, T>,
        schedule: &PlantSchedule,
    ) -> PlantRun
    where
        S: Outbox<SensorSample>,
        P: Outbox<PlantState>,
        T: Inbox<TorqueSample>,
    {
        let mut c = Cycle {
            miss_run: 0,
            watchdog: Watchdog::new(schedule.safe_after, schedule.resume_after),
            run: PlantRun {
                cycles: 0,
                stopped_by_signal: false,
                deadline_misses: 0,
                warmup_misses: 0,
                longest_miss_run: 0,
                torque_rejections: TorqueRejections::default(),
                watchdog: WatchdogReport::default(),
                histograms: std::array::from_fn(|_| LatencyHistogram::new()),
                record: Record::with_capacity(schedule.record_rows),
                measured: Measured::default(),
                port_failures: PortFailures::default(),
            },
        };
        let t0 = self.clock.now_ns() + schedule.lead_ns;
        let mut k = 0;
        while k < schedule.cycles {
            if self.clock.stop_requested()
                || !self.plant_cycle(task, ports, schedule, &mut c, t0, k)
            {
                c.run.stopped_by_signal = true;
                break;
            }
            k += 1;
        }
        c.run.cycles = k;
        c.run.measured = self.meter.finish();
        c.run.port_failures = self.meter.port_failures;
        c.run.watchdog = c.watchdog.report;
        // After the count: the cycle is over. The controller may be gone
        // already, so END is best effort.
        let end = task.end_sample(k, self.clock.now_ns());
        let _ = ports.sensor.send(end);
        c.run
    }

    /// One cycle; false if a stop request ended it.
    #[inline]
    fn plant_cycle<S, P, T>(
        &mut self,
        task: &mut PlantTask,
        ports: &mut PlantPorts<S, P, T>,
        schedule: &PlantSchedule,
        c: &mut Cycle,
        t0: u64,
        k: u64,
    ) -> bool
    where
        S: Outbox<SensorSample>,
        P: Outbox<PlantState>,
        T: Inbox<TorqueSample>,
    {
        let warm = k < schedule.warmup_cycles;
        if k == schedule.warmup_cycles {
            self.meter.start();
        }
        let t_k = t0 + k * schedule.period_ns;
        self.clock.wait_until(t_k, schedule.wake);
        let woke = self.clock.now_ns();
        let t_sample = self.clock.now_ns();
        let sample = task.sample(k, t_sample, warm);
        self.meter.sent(ports.sensor.send(sample));

        let mut state_flags = if warm { flags::WARMUP } else { 0 };
        let mut t_torque = 0;
        let rejections = &mut c.run.torque_rejections;
        match ports.torque.wait(t_k + schedule.budget_ns, t_sample, |t| {
            rejections.answers(t.seq, k)
        }) {
            Waited::Got(t) => match task.accept(t.u, rejections) {
                Some(applied) => {
                    t_torque = self.clock.now_ns();
                    if applied != t.u {
                        state_flags |= flags::SATURATED;
                    }
                    c.miss_run = 0;
                    if !warm {
                        let h = &mut c.run.histograms;
                        h[ROUND_TRIP].record(t_torque - t_sample);
                        h[TO_CONTROLLER].record(t.t_recv_ns.saturating_sub(t_sample));
                        h[TO_PLANT].record(t_torque.saturating_sub(t.t_send_ns));
                    }
                }
                None => {
                    state_flags |= flags::REJECTED | flags::MISS;
                    c.miss_run += 1;
                }
            },
            Waited::Stopped => return false,
            Waited::Timeout => {
                state_flags |= flags::MISS;
                c.miss_run += 1;
            }
            Waited::Failed => {
                self.meter.port_failures.receive += 1;
                state_flags |= flags::MISS;
                c.miss_run += 1;
            }
        }
        // The watchdog overrides whatever the controller said (or did not).
        if c.watchdog.cycle(k, c.miss_run) {
            task.make_safe();
            state_flags |= flags::SAFE;
        }
        if c.miss_run > 0 {
            if warm {
                c.run.warmup_misses += 1;
            } else {
                c.run.deadline_misses += 1;
                c.run.longest_miss_run = c.run.longest_miss_run.max(c.miss_run);
            }
        }
        if !warm {
            c.run.histograms[WAKE_JITTER].record(woke.saturating_sub(t_k));
        }
        let state = task.drive(k, t_sample, t_torque, state_flags, c.miss_run);
        self.meter.sent(ports.state.send(state));
        c.run.record.push(state);
        true
    }
}
