//! The plant's cycle: on the absolute schedule `t_k = t_0 + k T`, wake,
//! publish the motor angle, wait for the torque answering it until
//! `t_k + budget`, apply it (or hold the last one; the watchdog's safe torque
//! after too many misses in a row), drive the arm over the period.
//!
//! The ground truth of cycle k is published during cycle k+1, after its
//! wait: a late answer to k can arrive until then, and only with its stamps
//! is the cause of k's miss known ([`classify`]). In lockstep there is no
//! schedule: sample k goes out once the answer to k−1 is applied.

use flexjoint_control::arm::Arm;
use flexjoint_control::config::Config;
use flexjoint_control::guard::{TorqueRejections, TorqueVerdict};
use flexjoint_control::watchdog::{SafeTorque, Watchdog, WatchdogReport};
use flexjoint_report::{PlantReport, PortFailures, PLANT_HISTOGRAMS};
use flexjoint_rt::clock::{Clock, Wake};
use flexjoint_rt::nap::{Hybrid, HybridReport, MarginLearner};
use flexjoint_rt::stats::LatencyHistogram;
use flexjoint_rt::steal;
use flexjoint_wire::msg::{flags, MissCause, PlantState, SensorSample, Telemetry, TorqueSample};
use flexjoint_wire::port::{Inbox, Outbox};
use flexjoint_wire::wait::{Foreign, Waited};

use crate::meter::Measured;
use crate::sink::{has, Incident, PlantCycle, PlantSink, CONTROLLER_SILENT_CYCLES};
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
        self.u = self
            .safe
            .torque(self.arm.state()[3], self.safe_damping, self.u_max);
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
    /// Loan each sensor sample ahead, before spinning to its instant.
    pub warm_path: bool,
    /// A hybrid wake learns its margin from its own wake-ups
    /// ([`flexjoint_rt::nap::MarginLearner`]; the wake's margin is its ceiling).
    pub learn_margin: bool,
    pub safe_after: u32,
    pub resume_after: u32,
    /// Rows of the record (rows past it are counted as dropped).
    pub record_rows: usize,
    /// `Some(timeout)`: no schedule, each sample waits for the previous
    /// answer; no answer within the timeout ends the run (controller gone).
    pub lockstep: Option<u64>,
    /// Test tool: a late wake-up on purpose.
    pub late_wake: Option<LateWake>,
    /// Test tool: the sensor sample of this cycle is not published but
    /// counted as published (the books must find it unaccounted).
    pub skip_publish: Option<u64>,
}

/// Test tool: every `every`-th cycle, the plant busy-waits `delay_ns` after
/// waking and before sampling, as if it had been woken that late.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LateWake {
    pub every: u64,
    pub delay_ns: u64,
}

/// The plant's ends of the wire: what it publishes, the torques it waits
/// for, and the controller's telemetry it keeps for the flight recorder.
pub struct PlantPorts<S, P, T, M> {
    pub sensor: S,
    pub state: P,
    pub torque: T,
    pub telemetry: M,
}

/// Indices of the plant's histograms, in [`PLANT_HISTOGRAMS`] order.
pub(crate) const ROUND_TRIP: usize = 0;
pub(crate) const ROUND_TRIP_ALL: usize = 1;
pub(crate) const TO_CONTROLLER: usize = 2;
pub(crate) const TO_PLANT: usize = 3;
pub(crate) const WAKE_JITTER: usize = 4;
pub(crate) const SENSOR_PUBLISH: usize = 5;
pub(crate) const TORQUE_RECEIVE: usize = 6;

/// The cause of a miss that had no refused answer: `late` is the answer to
/// it that came after the deadline (before the end of the next cycle's
/// wait), if any.
///
/// An answer sent before the deadline was delayed on its way back; one sent
/// after it is blamed on the largest of the plant's own wake-up, the
/// sensor leg (the controller's wake-up included) and the compute. With no
/// answer, a sample published after the deadline could not be answered in
/// time; anything else is a silent controller.
pub fn classify(t_k: u64, budget_ns: u64, t_sample: u64, late: Option<&TorqueSample>) -> MissCause {
    let deadline = t_k + budget_ns;
    let Some(a) = late else {
        return if t_sample >= deadline {
            MissCause::PlantWokeLate
        } else {
            MissCause::NoAnswer
        };
    };
    if a.t_send_ns < deadline {
        return MissCause::TorqueLate;
    }
    let wake = t_sample.saturating_sub(t_k);
    let sensor = a.t_recv_ns.saturating_sub(t_sample);
    let compute = a.t_send_ns.saturating_sub(a.t_recv_ns);
    if wake >= sensor && wake >= compute {
        MissCause::PlantWokeLate
    } else if sensor >= compute {
        MissCause::SensorLate
    } else {
        MissCause::ComputeLong
    }
}

/// What a plant run measured.
#[derive(Debug)]
pub struct PlantRun {
    /// Cycles run, warm-up included.
    pub cycles: u64,
    /// Sensor samples published (the send went through), END excluded:
    /// counted as sent, one by one.
    pub sensor_published: u64,
    pub stopped_by_signal: bool,
    /// Lockstep: no answer came within the timeout (the seq it waited for).
    pub controller_gone: Option<u64>,
    /// Controllers whose answers came one after the other (by publisher).
    pub controller_episodes: u64,
    pub deadline_misses: u64,
    pub warmup_misses: u64,
    pub longest_miss_run: u64,
    /// Misses after warm-up by cause, in [`MissCause::ALL`] order (they add
    /// up to `deadline_misses`).
    pub misses_by_cause: [u64; 6],
    /// Misses after warm-up in a second with hypervisor steal.
    pub misses_with_steal: u64,
    pub torque_rejections: TorqueRejections,
    /// Torques and telemetry set aside as not the controller's.
    pub foreign_torques: Foreign,
    pub foreign_telemetry: Foreign,
    pub watchdog: WatchdogReport,
    /// In [`PLANT_HISTOGRAMS`] order.
    pub histograms: [LatencyHistogram; 7],
    pub record: Record<PlantState>,
    pub measured: Measured,
    pub port_failures: PortFailures,
    /// What the hybrid wake did (none for the other wakes).
    pub hybrid: Option<HybridReport>,
}

impl PlantRun {
    /// Fills the measured part of the plant's report.
    pub fn fill(&self, rep: &mut PlantReport) {
        rep.schema_version = <PlantReport as flexjoint_report::Document>::SCHEMA_VERSION;
        rep.cycles = self.cycles;
        rep.sensor_published = self.sensor_published;
        rep.stopped_by_signal = self.stopped_by_signal;
        rep.controller_gone = self.controller_gone;
        rep.controller_episodes = self.controller_episodes;
        rep.foreign_torques = self.foreign_torques;
        rep.foreign_telemetry = self.foreign_telemetry;
        rep.deadline_misses = self.deadline_misses;
        rep.warmup_misses = self.warmup_misses;
        rep.longest_miss_run = self.longest_miss_run;
        rep.misses_by_cause = MissCause::ALL
            .into_iter()
            .zip(self.misses_by_cause)
            .collect();
        rep.misses_with_steal = self.misses_with_steal;
        rep.torque_rejections = self.torque_rejections;
        rep.stale_torques = self.torque_rejections.late;
        rep.watchdog = self.watchdog;
        rep.hybrid = self.hybrid;
        fill_counts!(self, rep, PLANT_HISTOGRAMS);
    }
}

/// The last telemetry samples by seq (the plant drains them each cycle and
/// one may run ahead of the row it belongs to).
const TELEMETRY_SLOTS: usize = 4;

/// Per-cycle state of the plant loop that is neither the task's nor the meter's.
struct Cycle {
    miss_run: u64,
    run: PlantRun,
    watchdog: Watchdog,
    was_safe: bool,
    /// The previous cycle's row, published once its miss cause is final.
    pending: Option<PlantCycle>,
    /// Misses in a row with no answer at all (ControllerSilent at the threshold).
    silent_run: u64,
    telemetry: [Telemetry; TELEMETRY_SLOTS],
    /// The learned margin of a hybrid wake with `learn_margin`.
    margin: Option<MarginLearner>,
}

/// How one cycle ended.
enum Step {
    Next,
    Stopped,
    /// Lockstep: no answer within the timeout.
    ControllerGone,
}

/// The watchdog's verdict on cycle k (it overrides whatever the
/// controller said, or did not) and the miss counts; the SAFE flag if so.
#[inline]
fn judge(task: &mut PlantTask, c: &mut Cycle, k: u64, warm: bool) -> u32 {
    let safe = c.watchdog.cycle(k, c.miss_run);
    if safe {
        task.make_safe();
    }
    if c.miss_run > 0 {
        if warm {
            c.run.warmup_misses += 1;
        } else {
            c.run.deadline_misses += 1;
            c.run.longest_miss_run = c.run.longest_miss_run.max(c.miss_run);
        }
    }
    if safe {
        flags::SAFE
    } else {
        0
    }
}

impl<C: Clock> Runner<C> {
    /// Runs the plant's cycles until `schedule.cycles` or a stop request,
    /// then publishes END. Allocates nothing after its first lines.
    pub fn run_plant<S, P, T, M>(
        &mut self,
        task: &mut PlantTask,
        ports: &mut PlantPorts<S, P, T, M>,
        schedule: &PlantSchedule,
        sink: &mut impl PlantSink,
    ) -> PlantRun
    where
        S: Outbox<SensorSample>,
        P: Outbox<PlantState>,
        T: Inbox<TorqueSample>,
        M: Inbox<Telemetry>,
    {
        let mut c = Cycle {
            miss_run: 0,
            watchdog: Watchdog::new(schedule.safe_after, schedule.resume_after),
            was_safe: false,
            pending: None,
            silent_run: 0,
            telemetry: [Telemetry::default(); TELEMETRY_SLOTS],
            run: PlantRun {
                cycles: 0,
                sensor_published: 0,
                stopped_by_signal: false,
                controller_gone: None,
                controller_episodes: 0,
                deadline_misses: 0,
                warmup_misses: 0,
                longest_miss_run: 0,
                misses_by_cause: [0; 6],
                misses_with_steal: 0,
                torque_rejections: TorqueRejections::default(),
                foreign_torques: Foreign::default(),
                foreign_telemetry: Foreign::default(),
                watchdog: WatchdogReport::default(),
                histograms: std::array::from_fn(|_| LatencyHistogram::new()),
                record: Record::with_capacity(schedule.record_rows),
                measured: Measured::default(),
                port_failures: PortFailures::default(),
                hybrid: None,
            },
            margin: match schedule.wake {
                Wake::Hybrid { margin_ns, .. } if schedule.learn_margin => {
                    Some(MarginLearner::new(margin_ns, Hybrid::FLOOR_NS))
                }
                _ => None,
            },
        };
        let t0 = self.clock.now_ns() + schedule.lead_ns;
        let mut k = 0;
        while k < schedule.cycles {
            if self.clock.stop_requested() {
                c.run.stopped_by_signal = true;
                break;
            }
            match self.plant_cycle(task, ports, schedule, sink, &mut c, t0, k) {
                Step::Next => k += 1,
                Step::Stopped => {
                    c.run.stopped_by_signal = true;
                    break;
                }
                Step::ControllerGone => {
                    c.run.controller_gone = Some(k);
                    break;
                }
            }
        }
        // The last row has no next cycle: what came by now is all there is.
        self.drain_telemetry(ports, &mut c);
        let now = self.clock.now_ns();
        self.publish_pending(ports, schedule, sink, &mut c, now, None);
        c.run.cycles = k;
        self.tally(ports, schedule, &mut c);
        // After the count: the cycle is over. The controller may be gone
        // already, so END is best effort.
        let end = task.end_sample(k, self.clock.now_ns());
        let _ = ports.sensor.send(end);
        c.run
    }

    /// What the run measured, once its cycles are over: the hybrid wake's
    /// report, the controllers seen, what was set aside as not theirs, the
    /// meter's counts.
    fn tally<S, P, T: Inbox<TorqueSample>, M: Inbox<Telemetry>>(
        &mut self,
        ports: &PlantPorts<S, P, T, M>,
        schedule: &PlantSchedule,
        c: &mut Cycle,
    ) {
        if let Wake::Hybrid {
            margin_ns,
            slice_ns,
        } = schedule.wake
        {
            let h = Hybrid {
                margin_ns,
                slice_ns,
                learn: c.margin.is_some(),
            };
            c.run.hybrid = Some(HybridReport::of(&h, c.margin.as_ref()));
        }
        c.run.controller_episodes = ports.torque.publishers_seen();
        c.run.foreign_torques = ports.torque.foreign();
        c.run.foreign_telemetry = ports.telemetry.foreign();
        c.run.measured = self.meter.finish();
        c.run.measured.tally_syscalls(
            c.run.record.rows().iter().map(|s| (s.seq, s.t_sample_ns)),
            std::iter::empty(),
        );
        c.run.port_failures = self.meter.port_failures;
        c.run.watchdog = c.watchdog.report;
    }

    /// Waits for `t_k`, the sample's loan taken ahead and the wake-up's
    /// lateness learned from (after a hybrid sleep, before the spin); `t_k`.
    #[inline]
    fn wait_for_instant(
        &mut self,
        sensor: &mut impl Outbox<SensorSample>,
        schedule: &PlantSchedule,
        margin: &mut Option<MarginLearner>,
        t_k: u64,
    ) -> u64 {
        let meter = &mut self.meter;
        let wake = match (schedule.wake, margin.as_ref()) {
            (Wake::Hybrid { slice_ns, .. }, Some(m)) => Wake::Hybrid {
                margin_ns: m.margin_ns(),
                slice_ns,
            },
            (w, _) => w,
        };
        self.clock.wait_until_warm(t_k, wake, |late| {
            if let (Some(late), Some(m)) = (late, margin.as_mut()) {
                m.record(late);
            }
            if schedule.warm_path {
                meter.loaned_ahead(sensor.prepare());
            }
        });
        t_k
    }

    /// One cycle.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn plant_cycle<S, P, T, M>(
        &mut self,
        task: &mut PlantTask,
        ports: &mut PlantPorts<S, P, T, M>,
        schedule: &PlantSchedule,
        sink: &mut impl PlantSink,
        c: &mut Cycle,
        t0: u64,
        k: u64,
    ) -> Step
    where
        S: Outbox<SensorSample>,
        P: Outbox<PlantState>,
        T: Inbox<TorqueSample>,
        M: Inbox<Telemetry>,
    {
        let warm = k < schedule.warmup_cycles;
        if k == schedule.warmup_cycles {
            self.meter.start();
            self.meter.first_measured_cycle();
        }
        let t_k = match schedule.lockstep {
            Some(_) => self.clock.now_ns(),
            None => {
                let t_k = t0 + k * schedule.period_ns;
                self.wait_for_instant(&mut ports.sensor, schedule, &mut c.margin, t_k)
            }
        };
        if let Some(w) = schedule.late_wake.filter(|w| k.is_multiple_of(w.every)) {
            self.clock
                .wait_until(self.clock.now_ns() + w.delay_ns, Wake::Spin);
        }
        let woke = self.clock.now_ns();
        let t_sample = self.clock.now_ns();
        let sample = task.sample(k, t_sample, warm);
        self.publish_sample(&mut ports.sensor, schedule, c, sample, warm);
        let mut row = PlantCycle {
            t_scheduled_ns: t_k,
            sample,
            ..PlantCycle::default()
        };

        let mut state_flags = if warm { flags::WARMUP } else { 0 };
        let deadline = match schedule.lockstep {
            Some(timeout) => t_sample + timeout,
            None => t_k + schedule.budget_ns,
        };
        // A late answer to the previous cycle's miss explains it.
        let late_for = c
            .pending
            .as_ref()
            .filter(|p| p.state.flags & flags::MISS != 0 && p.has & has::ANSWER == 0)
            .map(|p| p.sample.seq);
        let mut late = None;
        let rejections = &mut c.run.torque_rejections;
        let clock = &self.clock;
        let waited = ports.torque.wait(deadline, t_sample, |t| {
            if Some(t.seq) == late_for && late.is_none() {
                late = Some((*t, clock.now_ns()));
            }
            rejections.answers(t.seq, k)
        });
        let (t_torque, all_cycles_ns) = match waited {
            Waited::Got(t) if schedule.lockstep.is_none() && self.clock.now_ns() > deadline => {
                state_flags |= self.seen_too_late(c, &mut row, t, schedule.budget_ns);
                (0, None)
            }
            Waited::Got(t) => {
                let found = (t, ports.torque.polled_at_ns());
                self.take_answer(task, c, &mut row, &mut state_flags, found, warm)
            }
            Waited::Stopped => return Step::Stopped,
            Waited::Timeout if schedule.lockstep.is_some() => return Step::ControllerGone,
            Waited::Timeout => {
                state_flags |= flags::MISS;
                c.miss_run += 1;
                (0, None)
            }
            Waited::Failed => {
                self.meter.port_failures.receive += 1;
                state_flags |= flags::MISS;
                c.miss_run += 1;
                (0, None)
            }
        };
        state_flags |= judge(task, c, k, warm);
        if !warm && schedule.lockstep.is_none() {
            c.run.histograms[WAKE_JITTER].record(woke.saturating_sub(t_k));
        }
        self.drain_telemetry(ports, c);
        self.publish_pending(ports, schedule, sink, c, t_sample, late);
        row.state = task.drive(k, t_sample, t_torque, state_flags, c.miss_run);
        if let Some(ns) = all_cycles_ns.filter(|_| !warm) {
            c.run.histograms[ROUND_TRIP_ALL].record(ns);
        }
        c.pending = Some(row);
        Step::Next
    }

    /// The answer to this cycle was seen only after the deadline (the
    /// plant itself was preempted in its wait): a late answer, not
    /// applied, classified like one. Returns the flags of the miss.
    #[inline]
    fn seen_too_late(
        &mut self,
        c: &mut Cycle,
        row: &mut PlantCycle,
        t: TorqueSample,
        budget_ns: u64,
    ) -> u32 {
        row.answer = t;
        row.t_answer_seen_ns = self.clock.now_ns();
        row.has |= has::ANSWER | has::LATE_ANSWER;
        c.run.torque_rejections.late += 1;
        c.miss_run += 1;
        let cause = classify(
            row.t_scheduled_ns,
            budget_ns,
            row.sample.t_sample_ns,
            Some(&t),
        );
        flags::MISS | cause.bits()
    }

    /// Publishes the cycle's sample (or skips it, a test tool), timing the
    /// send from the sample's stamp.
    #[inline]
    fn publish_sample(
        &mut self,
        sensor: &mut impl Outbox<SensorSample>,
        schedule: &PlantSchedule,
        c: &mut Cycle,
        sample: SensorSample,
        warm: bool,
    ) {
        if schedule.skip_publish == Some(sample.seq) {
            c.run.sensor_published += 1;
        } else if self.meter.sent_ahead(sensor.send(sample)) {
            c.run.sensor_published += 1;
            if !warm {
                let published = self.clock.now_ns();
                c.run.histograms[SENSOR_PUBLISH].record(published - sample.t_sample_ns);
            }
        }
    }

    /// The answer to this cycle came (`found`: it, and when the poll that
    /// found it began, if the inbox tells): applied (timed into the
    /// histograms) or refused. Returns when it was applied (0: refused)
    /// and its round trip for the all-cycles histogram.
    #[inline]
    fn take_answer(
        &mut self,
        task: &mut PlantTask,
        c: &mut Cycle,
        row: &mut PlantCycle,
        state_flags: &mut u32,
        (t, polled): (TorqueSample, Option<u64>),
        warm: bool,
    ) -> (u64, Option<u64>) {
        row.answer = t;
        row.has |= has::ANSWER;
        row.t_answer_seen_ns = self.clock.now_ns();
        let t_sample = row.sample.t_sample_ns;
        let Some(applied) = task.accept(t.u, &mut c.run.torque_rejections) else {
            *state_flags |= flags::REJECTED | flags::MISS | MissCause::BadAnswer.bits();
            c.miss_run += 1;
            return (0, None);
        };
        let t_torque = row.t_answer_seen_ns;
        if applied != t.u {
            *state_flags |= flags::SATURATED;
        }
        c.miss_run = 0;
        if !warm {
            let h = &mut c.run.histograms;
            h[ROUND_TRIP].record(t_torque - t_sample);
            h[TO_CONTROLLER].record(t.t_recv_ns.saturating_sub(t_sample));
            h[TO_PLANT].record(t_torque.saturating_sub(t.t_send_ns));
            if let Some(p) = polled {
                h[TORQUE_RECEIVE].record(t_torque.saturating_sub(p));
            }
        }
        (t_torque, Some(t_torque - t_sample))
    }

    /// Keeps the controller's telemetry by seq until its row is published.
    #[inline]
    fn drain_telemetry<S, P, T, M: Inbox<Telemetry>>(
        &mut self,
        ports: &mut PlantPorts<S, P, T, M>,
        c: &mut Cycle,
    ) {
        let slots = &mut c.telemetry;
        let _ = ports.telemetry.wait(0, 0, |t| {
            slots[t.seq as usize % TELEMETRY_SLOTS] = *t;
            false
        });
    }

    /// Finishes the previous cycle's row: its miss cause, its place in the
    /// all-cycles histogram, its telemetry; then publishes and records it.
    /// `next_sample` is when the following sample went out (or now).
    #[inline]
    fn publish_pending<S, P: Outbox<PlantState>, T, M>(
        &mut self,
        ports: &mut PlantPorts<S, P, T, M>,
        schedule: &PlantSchedule,
        sink: &mut impl PlantSink,
        c: &mut Cycle,
        next_sample: u64,
        late: Option<(TorqueSample, u64)>,
    ) {
        let Some(mut row) = c.pending.take() else {
            return;
        };
        let f = &mut row.state.flags;
        let warm = *f & flags::WARMUP != 0;
        if steal::stolen_last_second() {
            *f |= flags::STEAL;
        }
        if *f & flags::MISS != 0 {
            if *f & flags::CAUSE_MASK == 0 {
                let cause = classify(
                    row.t_scheduled_ns,
                    schedule.budget_ns,
                    row.sample.t_sample_ns,
                    late.as_ref().map(|(t, _)| t),
                );
                *f |= cause.bits();
                if let Some((t, seen)) = late {
                    row.answer = t;
                    row.t_answer_seen_ns = seen;
                    row.has |= has::ANSWER | has::LATE_ANSWER;
                }
            }
            let cause = MissCause::of_flags(*f).unwrap_or(MissCause::NoAnswer);
            c.silent_run = if cause == MissCause::NoAnswer {
                c.silent_run + 1
            } else {
                0
            };
            if !warm {
                c.run.misses_by_cause[cause as usize - 1] += 1;
                if *f & flags::STEAL != 0 {
                    c.run.misses_with_steal += 1;
                }
                let seen = if row.has & has::LATE_ANSWER != 0 {
                    row.t_answer_seen_ns
                } else {
                    next_sample
                };
                c.run.histograms[ROUND_TRIP_ALL]
                    .record(seen.saturating_sub(row.sample.t_sample_ns));
            }
        } else {
            c.silent_run = 0;
        }
        let seq = row.sample.seq;
        let tel = c.telemetry[seq as usize % TELEMETRY_SLOTS];
        if tel.seq == seq && tel.t_send_ns != 0 {
            row.telemetry = tel;
            row.has |= has::TELEMETRY;
        }
        let safe = row.state.flags & flags::SAFE != 0;
        if safe && !c.was_safe {
            sink.incident(seq, Incident::SafeState);
        }
        c.was_safe = safe;
        if c.silent_run == CONTROLLER_SILENT_CYCLES {
            sink.incident(seq, Incident::ControllerSilent);
        }
        self.meter.sent(ports.state.send(row.state));
        c.run.record.push(row.state);
        sink.cycle(&row);
    }
}
