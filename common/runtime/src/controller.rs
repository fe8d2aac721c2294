//! The controller's cycle: for each sensor sample, compute the torque with
//! the same `step()` as the offline simulation (the law first, published at
//! once; then the observer's integration over the period, off the critical
//! path), and publish the observer's state.

use flexjoint_control::config::{Config, ConfigError};
use flexjoint_control::guard::SensorRejections;
use flexjoint_control::law::Law;
use flexjoint_control::step::StepOutput;
use flexjoint_report::{ControllerReport, EndReason, PortFailures, CONTROLLER_HISTOGRAMS};
use flexjoint_rt::clock::{Clock, Wake};
use flexjoint_rt::stats::LatencyHistogram;
use flexjoint_wire::msg::{flags, SensorSample, Telemetry, TorqueSample};
use flexjoint_wire::port::{Inbox, Outbox};
use flexjoint_wire::wait::{Foreign, Waited};

use crate::meter::{Measured, Meter};
use crate::sink::{ControllerCycle, ControllerSink};
use crate::{Record, Runner};

/// Bad answers a test can make the controller send, to check the plant's guard.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BadTorque {
    Nan,
    Inf,
    /// 1e6 N·m.
    Huge,
    /// seq + 1000: a peer that does not echo the sequence number.
    WrongSeq,
}

impl BadTorque {
    #[inline(always)]
    fn corrupt(self, t: &mut TorqueSample) {
        match self {
            BadTorque::Nan => t.u = f64::NAN,
            BadTorque::Inf => t.u = f64::INFINITY,
            BadTorque::Huge => t.u = 1e6,
            BadTorque::WrongSeq => t.seq += 1000,
        }
    }
}

/// Test tools: faults of the controller itself, on every `every`-th sample
/// (0 and 1 alike: every sample).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TestTools {
    /// Busy-wait this long before answering (provokes misses).
    pub delay_ns: u64,
    pub every: u64,
    pub bad_torque: Option<BadTorque>,
    /// Drop the sample of this seq once received, counted nowhere else:
    /// the books must find it unaccounted.
    pub discard: Option<u64>,
}

/// Most periods the observer coasts over in one cycle; a longer gap (a
/// frozen controller, a stalled plant) re-synchronises instead.
///
/// Why: coasting runs before the law, on the critical path, at ~0.3 µs a
/// period on the development VM, so 32 periods are ~10 µs, a fifth of the
/// 50 µs budget at 10 kHz (a 3 s stop at 10 kHz coasted whole took 9.5 ms
/// of one cycle). And past a few periods the coasting models an input the
/// plant did not apply: after `--safe-after` misses the plant's watchdog
/// replaces the held torque with its safe torque. Re-synchronising keeps
/// ẑ, θ and η as they were and continues from the current sample's time:
/// the observer then corrects ẑ from the measured angle as after any
/// disturbance.
pub const MAX_COAST_PERIODS: u64 = 32;

/// The controller's part of one cycle: the observer-controller and the
/// last answer, free of I/O and of time.
pub struct ControllerTask {
    oc: Law,
    /// The observer-controller as configured, before any sample: a
    /// restarted plant starts from it again.
    initial: Law,
    period_s: f64,
    /// The last valid sample's angle and answer, to coast over gaps.
    last: Option<(f64, StepOutput)>,
    pub rejections: SensorRejections,
    /// Gaps longer than [`MAX_COAST_PERIODS`], and the periods they skipped.
    pub resyncs: u64,
    pub resynced_periods: u64,
}

impl ControllerTask {
    pub fn new(cfg: &Config) -> Result<Self, ConfigError> {
        let oc = cfg.build_law()?;
        Ok(Self {
            initial: oc.clone(),
            oc,
            period_s: cfg.sim.period(),
            last: None,
            rejections: SensorRejections::default(),
            resyncs: 0,
            resynced_periods: 0,
        })
    }

    /// A new plant on the same services (a restarted one): its episode
    /// starts from the configured initial estimate, θ and η, as the
    /// offline simulation does, not from what the last plant left.
    pub fn restart(&mut self) {
        self.oc.clone_from(&self.initial);
        self.last = None;
    }

    /// The sample's time, or `None` if the plant runs at another rate (the
    /// observer would integrate over the wrong period). A non-finite time
    /// is replaced by seq·T and counted.
    #[inline]
    pub fn sim_time(&mut self, s: &SensorSample) -> Option<f64> {
        let expected = s.seq as f64 * self.period_s;
        let t = if s.sim_time.is_finite() {
            s.sim_time
        } else {
            self.rejections.non_finite_time += 1;
            expected
        };
        ((t - expected).abs() <= 0.5 * self.period_s).then_some(t)
    }

    /// Periods the controller never saw: the plant held the last torque
    /// over them (its fallback), so the observer coasts the same way, up to
    /// [`MAX_COAST_PERIODS`]; a longer gap re-synchronises (counted).
    #[inline]
    pub fn coast(&mut self, periods: u64) {
        if periods > MAX_COAST_PERIODS {
            self.resyncs += 1;
            // Saturating: a corrupt or rogue seq may claim any gap.
            self.resynced_periods = self.resynced_periods.saturating_add(periods);
            return;
        }
        if let Some((y, out)) = &self.last {
            for _ in 0..periods {
                let _ = self.oc.advance(*y, out);
            }
        }
    }

    /// The control law at `t`: needs only the estimate.
    #[inline(always)]
    pub fn law(&self, t: f64) -> StepOutput {
        self.oc.output(t)
    }

    /// Integrates the observer over the period with the sample's angle
    /// (a non-finite one is refused, the last valid one held, and counted).
    #[inline]
    pub fn advance(&mut self, y: f64, out: &StepOutput) {
        if !self.oc.advance(y, out) {
            self.rejections.non_finite_y += 1;
        }
        self.last = Some((y, *out));
    }
}

/// The next sample, the answer's path run ahead while it is awaited: the
/// loan the torque will take and the law at the next sample's time (pure:
/// it reads the estimate, changes nothing). Every sample is taken: whether
/// an old seq is a restarted plant or a stale sample depends on its
/// publisher.
#[inline]
fn await_sample<S, T, M>(
    task: &ControllerTask,
    ports: &mut ControllerPorts<S, T, M>,
    schedule: &ControllerSchedule,
    meter: &mut Meter,
    at: &Cursor,
    first_deadline: u64,
) -> Waited<SensorSample>
where
    S: Inbox<SensorSample>,
    T: Outbox<TorqueSample>,
{
    let (deadline, expected) = match at.next_seq {
        None => (first_deadline, 0),
        // The next sample is due one period after the last one was sent.
        Some(_) => (
            at.last_recv + schedule.plant_timeout_ns,
            at.last_sample_ns + schedule.period_ns,
        ),
    };
    let law_at = at.next_seq.map(|k| k as f64 * task.period_s);
    let torque = &mut ports.torque;
    ports.sensor.wait_warm(
        deadline,
        expected,
        |_| true,
        || {
            if schedule.warm_path {
                meter.loaned_ahead(torque.prepare());
                if let Some(t) = law_at {
                    std::hint::black_box(task.law(std::hint::black_box(t)));
                }
            }
        },
    )
}

/// The controller's waits, resolved before the first cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerSchedule {
    /// The plant's period (for the arrival jitter and the hybrid wait).
    pub period_ns: u64,
    /// How long to wait for the first sample.
    pub first_sample_ns: u64,
    /// The plant counts as gone after this long without a sample.
    pub plant_timeout_ns: u64,
    pub record_rows: usize,
    pub tools: TestTools,
    /// Loan the next torque and run the law ahead while waiting (after the
    /// hybrid wait's sleep): see [`flexjoint_wire::wait::Receiver::wait_warm`].
    pub warm_path: bool,
}

/// The controller's three ends of the wire.
pub struct ControllerPorts<S, T, M> {
    pub sensor: S,
    pub torque: T,
    pub telemetry: M,
}

/// No sample came before the first deadline.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NoPlant;

/// What a controller run measured.
#[derive(Debug)]
pub struct ControllerRun {
    /// Samples the inbox handed over, END included, counted as they came
    /// (not derived from seqs): each is answered, refused or an END.
    pub received: u64,
    /// END samples received (one per plant episode that ended well).
    pub end_samples: u64,
    pub answered: u64,
    /// Plants served one after the other (a restarted plant is a new one).
    pub plant_episodes: u64,
    pub gaps: u64,
    /// Gaps too long to coast over, and the periods they skipped.
    pub resyncs: u64,
    pub resynced_periods: u64,
    pub end: EndReason,
    /// The sample that showed another rate: (seq, sim_time).
    pub mismatch: Option<(u64, f64)>,
    pub sensor_rejections: SensorRejections,
    /// Sensor samples set aside as not the plant's.
    pub foreign_sensors: Foreign,
    /// In [`CONTROLLER_HISTOGRAMS`] order.
    pub histograms: [LatencyHistogram; 4],
    pub record: Record<Telemetry>,
    pub measured: Measured,
    pub port_failures: PortFailures,
}

impl ControllerRun {
    /// Fills the measured part of the controller's report.
    pub fn fill(&self, rep: &mut ControllerReport) {
        rep.schema_version = <ControllerReport as flexjoint_report::Document>::SCHEMA_VERSION;
        rep.received = self.received;
        rep.end_samples = self.end_samples;
        rep.answered = self.answered;
        rep.plant_episodes = self.plant_episodes;
        rep.gaps = self.gaps;
        rep.resyncs = self.resyncs;
        rep.resynced_periods = self.resynced_periods;
        rep.end_reason = self.end;
        rep.stopped_by_signal = self.end == EndReason::Signal;
        rep.sensor_rejections = self.sensor_rejections;
        rep.foreign_sensors = self.foreign_sensors;
        fill_counts!(self, rep, CONTROLLER_HISTOGRAMS);
    }
}

/// One answer's stamps: when the poll that found its sample began (if the
/// inbox tells), the sample's, the torque's and when its send returned (if
/// it went out).
struct Stamps {
    polled: Option<u64>,
    recv: u64,
    send: u64,
    sent: Option<u64>,
}

impl ControllerRun {
    /// Counts `s`, an episode's first or its END, and the periods never
    /// seen before it: before the first sample (a late start) and, at END
    /// (whose seq is the number of cycles), after the last one; between
    /// two samples they are coasted over instead. Whether `s` is the END.
    #[inline]
    fn arrived(&mut self, s: &SensorSample, next_seq: Option<u64>) -> bool {
        let end = s.flags & flags::END != 0;
        match next_seq {
            None => {
                self.plant_episodes += 1;
                self.gaps = self.gaps.saturating_add(s.seq);
            }
            Some(expect) if end => {
                self.gaps = self.gaps.saturating_add(s.seq.saturating_sub(expect));
            }
            _ => {}
        }
        if end {
            self.end_samples += 1;
        }
        end
    }

    /// Times one measured answer into the histograms; `jitter`, its
    /// inter-arrival time off the period, when it followed the last one.
    #[inline]
    fn time(&mut self, s: &Stamps, jitter: Option<u64>) {
        let h = &mut self.histograms;
        h[COMPUTE].record(s.send - s.recv);
        if let Some(p) = s.polled {
            h[SENSOR_RECEIVE].record(s.recv.saturating_sub(p));
        }
        if let Some(sent) = s.sent {
            h[TORQUE_PUBLISH].record(sent - s.send);
        }
        if let Some(j) = jitter {
            h[JITTER].record(j);
        }
    }
}

/// Indices of the controller's histograms, in [`CONTROLLER_HISTOGRAMS`] order.
pub(crate) const COMPUTE: usize = 0;
pub(crate) const JITTER: usize = 1;
pub(crate) const SENSOR_RECEIVE: usize = 2;
pub(crate) const TORQUE_PUBLISH: usize = 3;

/// Where the controller stands between two samples.
struct Cursor {
    /// The seq the next sample should have; `None` before an episode's first.
    next_seq: Option<u64>,
    /// The sensor inbox's publishers seen by the last sample.
    publishers: u64,
    last_recv: u64,
    last_sample_ns: u64,
}

impl Cursor {
    /// Whether `s` (received when its inbox had seen `publishers`) is to be
    /// answered. A new publisher is a restarted plant: the task restarts
    /// and a new episode begins with `s`, whatever its seq. From the same
    /// publisher, a seq older than the next expected one is stale (END
    /// excepted: its seq is the number of cycles run, which may equal the
    /// last sample's when the plant stopped while waiting for its answer).
    #[inline]
    fn follows(&mut self, s: &SensorSample, publishers: u64, task: &mut ControllerTask) -> bool {
        let restarted = self.next_seq.is_some() && publishers != self.publishers;
        self.publishers = publishers;
        if restarted {
            task.restart();
            self.next_seq = None;
            return true;
        }
        match self.next_seq {
            Some(expect) if s.seq < expect && s.flags & flags::END == 0 => {
                task.rejections.stale += 1;
                false
            }
            _ => true,
        }
    }
}

impl<C: Clock> Runner<C> {
    /// Answers sensor samples until the plant's END, a stop request, a
    /// plant gone quiet, a plant at another rate or a failed transport.
    pub fn run_controller<S, T, M>(
        &mut self,
        task: &mut ControllerTask,
        ports: &mut ControllerPorts<S, T, M>,
        schedule: &ControllerSchedule,
        sink: &mut impl ControllerSink,
    ) -> Result<ControllerRun, NoPlant>
    where
        S: Inbox<SensorSample>,
        T: Outbox<TorqueSample>,
        M: Outbox<Telemetry>,
    {
        let mut run = ControllerRun {
            received: 0,
            end_samples: 0,
            answered: 0,
            plant_episodes: 0,
            gaps: 0,
            resyncs: 0,
            resynced_periods: 0,
            end: EndReason::End,
            mismatch: None,
            sensor_rejections: SensorRejections::default(),
            foreign_sensors: Foreign::default(),
            histograms: std::array::from_fn(|_| LatencyHistogram::new()),
            record: Record::with_capacity(schedule.record_rows),
            measured: Measured::default(),
            port_failures: PortFailures::default(),
        };
        let mut at = Cursor {
            next_seq: None,
            publishers: 0,
            last_recv: 0,
            last_sample_ns: 0,
        };
        // Without warm-up, the counts start with the wait for the first sample.
        self.meter.start();
        let first_deadline = self.clock.now_ns() + schedule.first_sample_ns;
        loop {
            let s = match await_sample(task, ports, schedule, &mut self.meter, &at, first_deadline)
            {
                Waited::Got(s) => s,
                Waited::Timeout if at.next_seq.is_none() => return Err(NoPlant),
                Waited::Stopped => {
                    run.end = EndReason::Signal;
                    break;
                }
                Waited::Timeout => {
                    run.end = EndReason::PlantGone;
                    break;
                }
                Waited::Failed => {
                    self.meter.port_failures.receive += 1;
                    run.end = EndReason::TransportFailed;
                    break;
                }
            };
            run.received += 1;
            if schedule.tools.discard == Some(s.seq) {
                continue;
            }
            if !at.follows(&s, ports.sensor.publishers_seen(), task) {
                continue;
            }
            if let Some(end) =
                self.controller_cycle(task, ports, schedule, sink, &mut run, &mut at, s)
            {
                run.end = end;
                break;
            }
        }
        run.sensor_rejections = task.rejections;
        run.foreign_sensors = ports.sensor.foreign();
        run.resyncs = task.resyncs;
        run.resynced_periods = task.resynced_periods;
        run.measured = self.meter.finish();
        let rows = run.record.rows();
        run.measured.tally_syscalls(
            rows.iter().map(|t| (t.seq, t.t_recv_ns)),
            rows.iter().map(|t| (t.seq, t.t_recv_ns, t.t_send_ns)),
        );
        run.port_failures = self.meter.port_failures;
        Ok(run)
    }

    /// Answers one sample; `Some` if the run ends with it.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn controller_cycle<S, T, M>(
        &mut self,
        task: &mut ControllerTask,
        ports: &mut ControllerPorts<S, T, M>,
        schedule: &ControllerSchedule,
        sink: &mut impl ControllerSink,
        run: &mut ControllerRun,
        at: &mut Cursor,
        s: SensorSample,
    ) -> Option<EndReason>
    where
        S: Inbox<SensorSample>,
        T: Outbox<TorqueSample>,
        M: Outbox<Telemetry>,
    {
        let t_recv = self.clock.now_ns();
        if run.arrived(&s, at.next_seq) {
            return Some(EndReason::End);
        }
        let Some(sim_time) = task.sim_time(&s) else {
            run.mismatch = Some((s.seq, s.sim_time));
            return Some(EndReason::RateMismatch);
        };
        let warm = s.flags & flags::WARMUP != 0;
        let coasted = at.next_seq.map_or(0, |expect| s.seq - expect);
        task.coast(coasted);
        run.gaps = run.gaps.saturating_add(coasted);
        let consecutive = at.next_seq == Some(s.seq);
        let out = task.law(sim_time);
        let tools = &schedule.tools;
        let tooled = s.seq.is_multiple_of(tools.every.max(1));
        if tools.delay_ns > 0 && tooled {
            self.clock.wait_until(t_recv + tools.delay_ns, Wake::Spin);
        }
        let t_send = self.clock.now_ns();
        let mut torque = TorqueSample {
            seq: s.seq,
            t_sample_ns: s.t_sample_ns,
            t_recv_ns: t_recv,
            t_send_ns: t_send,
            u: out.u,
            flags: 0,
            reserved: 0,
        };
        if let (Some(bad), true) = (tools.bad_torque, tooled) {
            bad.corrupt(&mut torque);
        }
        let sent = self.meter.sent_ahead(ports.torque.send(torque));
        let stamps = Stamps {
            polled: ports.sensor.polled_at_ns(),
            recv: t_recv,
            send: t_send,
            sent: sent.then(|| self.clock.now_ns()),
        };
        task.advance(s.y, &out);
        let tel = Telemetry {
            seq: s.seq,
            t_recv_ns: t_recv,
            t_send_ns: t_send,
            z_hat: out.z_hat.into(),
            theta: out.theta.into(),
            eta: out.eta,
            s: out.s,
            yr: out.r.r,
            u: out.u,
            compute_ns: t_send - t_recv,
        };
        self.meter.sent(ports.telemetry.send(tel));
        sink.answered(&ControllerCycle {
            sample: s,
            torque,
            telemetry: tel,
            coasted,
        });
        if !warm {
            let jitter = consecutive.then(|| (t_recv - at.last_recv).abs_diff(schedule.period_ns));
            run.time(&stamps, jitter);
        }
        run.record.push(tel);
        // After the answer, outside the timed legs: the counts start
        // again after each warm-up answer, for good at the first other.
        if warm {
            self.meter.start();
        } else {
            self.meter.first_measured_cycle();
        }
        run.answered += 1;
        at.last_recv = t_recv;
        at.last_sample_ns = s.t_sample_ns;
        at.next_seq = Some(s.seq.saturating_add(1));
        None
    }
}
