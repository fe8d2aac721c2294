//! The plant's cycle under a fake clock and a scripted controller.

use std::cell::RefCell;
use std::collections::{BTreeSet, VecDeque};
use std::rc::Rc;

use flexjoint_control::config::Config;
use flexjoint_control::watchdog::SafeTorque;
use flexjoint_rt::clock::Wake;
use flexjoint_rt::nap::{Hybrid, MarginLearner};
use flexjoint_wire::channel::SendFailure;
use flexjoint_wire::msg::{flags, MissCause, PlantState, SensorSample, Telemetry, TorqueSample};

use crate::fake::{Arrivals, FakeClock, Published};
use crate::plant::{
    classify, PlantPorts, PlantRun, PlantSchedule, PlantTask, ROUND_TRIP, ROUND_TRIP_ALL,
    SENSOR_PUBLISH, TORQUE_RECEIVE, WAKE_JITTER,
};
use crate::sink::{has, Incident, PlantCycle, PlantSink};
use crate::Runner;
use flexjoint_rt::clock::Clock;

const T: u64 = 1_000_000;
const START: u64 = 1_000_000_000;
const LEAD: u64 = 2_000_000;
/// t_0 of every run here.
const T0: u64 = START + LEAD;
/// In a script: the plant is preempted for `d` right after this sample is
/// published (and the answers before it queued).
const PREEMPT: u64 = u64::MAX;
/// The scripted controller answers this long after the sample.
const DELAY: u64 = 10_000;

/// 3 significant digits: a recorded value reads back within 0.1 %.
fn within_histogram_precision(read: u64, recorded: u64) -> bool {
    read.abs_diff(recorded) <= recorded / 1000
}

fn schedule(cycles: u64, warmup: u64) -> PlantSchedule {
    PlantSchedule {
        cycles,
        warmup_cycles: warmup,
        period_ns: T,
        budget_ns: T / 2,
        wake: Wake::Spin,
        lead_ns: LEAD,
        warm_path: true,
        learn_margin: false,
        safe_after: 3,
        resume_after: 2,
        record_rows: 1000,
        lockstep: None,
        late_wake: None,
        skip_publish: None,
    }
}

/// What the scripted controller does with sample k: answer with these
/// (delay, seq, u) samples; by default one answer `u = k` after DELAY.
type Script = Box<dyn FnMut(&SensorSample, &FakeClock) -> Vec<(u64, u64, f64)>>;

fn answer_all() -> Script {
    Box::new(|s, _| vec![(DELAY, s.seq, s.seq as f64)])
}

fn skip(cycles: BTreeSet<u64>) -> Script {
    Box::new(move |s, _| {
        if cycles.contains(&s.seq) {
            vec![]
        } else {
            vec![(DELAY, s.seq, s.seq as f64)]
        }
    })
}

struct Outcome {
    run: PlantRun,
    rows: Vec<PlantState>,
    sensor: Vec<SensorSample>,
    sink: Kept,
    /// Sensor samples loaned before the plant spun to their instant.
    sensor_loaned_ahead: u64,
}

/// A sink that keeps everything it is handed.
#[derive(Default)]
struct Kept {
    cycles: Vec<PlantCycle>,
    incidents: Vec<(u64, Incident, usize)>,
}

impl PlantSink for Kept {
    fn cycle(&mut self, row: &PlantCycle) {
        self.cycles.push(*row);
    }
    fn incident(&mut self, seq: u64, what: Incident) {
        self.incidents.push((seq, what, self.cycles.len()));
    }
}

/// The scripted controller's answer to `s` and its telemetry.
fn answer(s: &SensorSample, at: u64, d: u64, seq: u64, u: f64) -> (TorqueSample, Telemetry) {
    let t = TorqueSample {
        seq,
        t_sample_ns: s.t_sample_ns,
        t_recv_ns: at - d / 2,
        t_send_ns: at - d / 2,
        u,
        flags: 0,
        reserved: 0,
    };
    let tel = Telemetry {
        seq,
        t_recv_ns: t.t_recv_ns,
        t_send_ns: t.t_send_ns,
        u,
        eta: seq as f64,
        ..Telemetry::default()
    };
    (t, tel)
}

fn run_with(
    schedule: PlantSchedule,
    mut script: Script,
    fail_sensor: Vec<(u64, SendFailure)>,
) -> Outcome {
    run_custom(
        schedule,
        move |s, c| script(s, c),
        fail_sensor,
        SafeTorque::Zero,
    )
}

/// A run of `cycles` without warm-up against `script`, zero safe torque.
fn scripted(
    cycles: u64,
    script: impl FnMut(&SensorSample, &FakeClock) -> Vec<(u64, u64, f64)> + 'static,
) -> Outcome {
    run_custom(schedule(cycles, 0), script, vec![], SafeTorque::Zero)
}

fn run_custom(
    schedule: PlantSchedule,
    script: impl FnMut(&SensorSample, &FakeClock) -> Vec<(u64, u64, f64)> + 'static,
    fail_sensor: Vec<(u64, SendFailure)>,
    safe: SafeTorque,
) -> Outcome {
    run_costing(schedule, script, fail_sensor, safe, Costs::default())
}

/// How long the plant's sensor send and its torque receive take.
#[derive(Clone, Copy, Default)]
struct Costs {
    publish_ns: u64,
    receive_ns: u64,
}

fn run_costing(
    schedule: PlantSchedule,
    mut script: impl FnMut(&SensorSample, &FakeClock) -> Vec<(u64, u64, f64)> + 'static,
    fail_sensor: Vec<(u64, SendFailure)>,
    safe: SafeTorque,
    costs: Costs,
) -> Outcome {
    let clock = FakeClock::at(START);
    let mut torque = Arrivals::<TorqueSample>::new(&clock);
    torque.receive_ns = costs.receive_ns;
    let telemetry = Arrivals::<Telemetry>::new(&clock);
    let queue: Rc<RefCell<VecDeque<(u64, TorqueSample)>>> = torque.queue();
    let tel_queue = telemetry.queue();
    let peer_clock = clock.clone();
    let mut sensor = Published::to(move |s: &SensorSample| {
        if s.flags & flags::END != 0 {
            return;
        }
        let now = peer_clock.now_ns();
        for (d, seq, u) in script(s, &peer_clock) {
            if seq == PREEMPT {
                peer_clock.advance(d);
                continue;
            }
            let at = peer_clock.now_ns().max(now) + d;
            let (t, tel) = answer(s, at, d, seq, u);
            queue.borrow_mut().push_back((at, t));
            tel_queue.borrow_mut().push_back((at + 1, tel));
        }
    });
    sensor.fail = fail_sensor;
    let sensor = sensor.taking(&clock, costs.publish_ns);
    let sent = Rc::clone(&sensor.sent);
    let loaned_ahead = Rc::clone(&sensor.sent_prepared);
    let state = Published::new();
    let states = Rc::clone(&state.sent);
    let mut ports = PlantPorts {
        sensor,
        state,
        torque,
        telemetry,
    };
    let cfg = Config::default();
    let mut task = PlantTask::new(&cfg, safe, 0.5);
    let mut runner = Runner::new(clock);
    let mut sink = Kept::default();
    let run = runner.run_plant(&mut task, &mut ports, &schedule, &mut sink);
    let rows = states.borrow().clone();
    let sensor = sent.borrow().clone();
    assert_eq!(rows, run.record.rows(), "the record is what was published");
    let handed: Vec<PlantState> = sink.cycles.iter().map(|c| c.state).collect();
    assert_eq!(handed, rows, "the sink gets every published row, in order");
    Outcome {
        run,
        rows,
        sensor,
        sink,
        sensor_loaned_ahead: loaned_ahead.get(),
    }
}

#[test]
fn each_sensor_sample_is_loaned_before_its_instant_unless_the_path_is_cold() {
    // Hybrid: the loan comes after the sleep, before the spin.
    let hybrid = PlantSchedule {
        wake: Wake::Hybrid {
            margin_ns: T / 5,
            slice_ns: 0,
        },
        ..schedule(20, 5)
    };
    let warm = run_with(hybrid, answer_all(), vec![]);
    // Every cycle's sample; END is sent after the loop, not loaned ahead.
    assert_eq!(warm.sensor.len(), 21);
    assert_eq!(warm.sensor_loaned_ahead, 20);
    let cold = run_with(
        PlantSchedule {
            warm_path: false,
            ..hybrid
        },
        answer_all(),
        vec![],
    );
    assert_eq!(cold.sensor_loaned_ahead, 0);
    assert_eq!(warm.rows, cold.rows, "the same loop either way");
}

#[test]
fn the_sensor_publish_and_the_torque_receive_are_timed_apart_from_their_legs() {
    let costs = Costs {
        publish_ns: 700,
        receive_ns: 300,
    };
    let o = run_costing(
        schedule(20, 5),
        answer_all(),
        vec![],
        SafeTorque::Zero,
        costs,
    );
    let h = |i: usize| o.run.histograms[i].summary();
    for (part, ns) in [(SENSOR_PUBLISH, 700), (TORQUE_RECEIVE, 300)] {
        assert_eq!(h(part).count, 15, "warm-up is left out");
        assert!(within_histogram_precision(h(part).min, ns), "{:?}", h(part));
        assert!(within_histogram_precision(h(part).max, ns), "{:?}", h(part));
    }
    // The receive ends the round trip; the publish runs inside the wait.
    assert!(
        within_histogram_precision(h(ROUND_TRIP).min, DELAY + 300),
        "{:?}",
        h(ROUND_TRIP)
    );
    assert_eq!(o.rows[7].t_torque_ns, T0 + 7 * T + DELAY + 300);
    // Not sent, not timed: the skipped sample and a failed send.
    let skipped = run_costing(
        PlantSchedule {
            skip_publish: Some(9),
            ..schedule(20, 5)
        },
        answer_all(),
        vec![(12, SendFailure::Send)],
        SafeTorque::Zero,
        costs,
    );
    assert_eq!(skipped.run.histograms[SENSOR_PUBLISH].summary().count, 13);
}

#[test]
fn a_learned_margin_follows_the_wake_ups_and_leaves_the_loop_as_it_was() {
    // The fake clock wakes on the instant: the margin falls to its floor
    // after one window, and every cycle is the same as with the fixed one.
    let cycles = MarginLearner::WINDOW as u64 + 20;
    let fixed = PlantSchedule {
        wake: Wake::Hybrid {
            margin_ns: T / 5,
            slice_ns: T / 10,
        },
        ..schedule(cycles, 5)
    };
    let learning = PlantSchedule {
        learn_margin: true,
        ..fixed
    };
    let (a, b) = (
        run_with(fixed, answer_all(), vec![]),
        run_with(learning, answer_all(), vec![]),
    );
    assert_eq!(a.rows, b.rows, "the same loop either way");
    let report = |o: &Outcome| o.run.hybrid.expect("a hybrid wake reports itself");
    assert_eq!(report(&a).learned, None);
    assert_eq!(
        (report(&a).margin_ns, report(&a).sleep_slice_ns),
        (T / 5, T / 10)
    );
    let learned = report(&b).learned.expect("it learned");
    assert_eq!(learned.windows, 1);
    assert_eq!(learned.wake_late_p99_ns, 0);
    assert_eq!(learned.margin_ns, Hybrid::FLOOR_NS);
    assert_eq!(
        run_with(schedule(5, 0), answer_all(), vec![]).run.hybrid,
        None
    );
}

#[test]
fn a_prompt_controller_meets_every_deadline_on_the_absolute_schedule() {
    let o = run_with(schedule(20, 5), answer_all(), vec![]);
    assert_eq!(
        (o.run.cycles, o.run.deadline_misses, o.run.warmup_misses),
        (20, 0, 0)
    );
    assert_eq!(o.rows.len(), 20);
    for (k, r) in o.rows.iter().enumerate() {
        let k = k as u64;
        assert_eq!(r.seq, k);
        assert_eq!(r.t_sample_ns, T0 + k * T, "cycle {k} sampled at t_k");
        assert_eq!(r.t_torque_ns, T0 + k * T + DELAY);
        assert_eq!(r.flags & flags::MISS, 0);
        assert_eq!(r.flags & flags::WARMUP != 0, k < 5);
    }
    // Torque k is applied over cycle k.
    assert_eq!(o.rows[7].u, 7.0);
    let rt = o.run.histograms[ROUND_TRIP].summary();
    assert_eq!((rt.count, rt.min), (15, DELAY), "warm-up is left out");
    assert!(within_histogram_precision(rt.max, DELAY), "{}", rt.max);
    // Values are clamped to ≥ 1 ns: no wake jitter on a fake clock.
    assert_eq!(o.run.histograms[WAKE_JITTER].summary().max, 1);
    // END after the last cycle, its seq the number run.
    let end = o.sensor.last().unwrap();
    assert_eq!((end.seq, end.flags), (20, flags::END));
}

#[test]
fn misses_at_chosen_cycles_hold_the_last_torque_and_are_counted() {
    let o = run_with(schedule(20, 0), skip(BTreeSet::from([7, 8])), vec![]);
    assert_eq!((o.run.deadline_misses, o.run.longest_miss_run), (2, 2));
    for k in [7, 8] {
        assert_eq!(o.rows[k].flags & flags::MISS, flags::MISS);
        assert_eq!(o.rows[k].u, 6.0, "cycle {k} holds the torque of cycle 6");
        assert_eq!(o.rows[k].t_torque_ns, 0);
    }
    assert_eq!((o.rows[8].miss_run, o.rows[9].miss_run), (2, 0));
    assert_eq!(o.rows[9].u, 9.0);
    assert_eq!(o.run.histograms[ROUND_TRIP].summary().count, 18);
}

#[test]
fn too_many_misses_engage_the_safe_state_until_answers_resume() {
    let o = run_with(schedule(30, 0), skip((10..=14).collect()), vec![]);
    let safe: Vec<u64> = o
        .rows
        .iter()
        .filter(|r| r.flags & flags::SAFE != 0)
        .map(|r| r.seq)
        .collect();
    // Safe from the 3rd miss in a row; two valid answers end it.
    assert_eq!(safe, vec![12, 13, 14, 15]);
    assert_eq!(
        (o.rows[10].u, o.rows[11].u),
        (9.0, 9.0),
        "held before the safe state"
    );
    assert_eq!(o.rows[12].u, 0.0, "zero torque in the safe state");
    assert_eq!(o.rows[15].u, 0.0, "one valid answer is not enough");
    assert_eq!(o.rows[16].u, 16.0);
    let w = o.run.watchdog;
    assert_eq!(
        (
            w.safe_entries,
            w.safe_exits,
            w.safe_cycles,
            w.first_safe_seq
        ),
        (1, 1, 4, Some(12))
    );
}

#[test]
fn the_damping_law_brakes_the_motor_in_the_safe_state() {
    let o = run_custom(
        schedule(30, 0),
        |s, _| {
            if s.seq < 10 {
                vec![(DELAY, s.seq, 40.0)]
            } else {
                vec![]
            }
        },
        vec![],
        SafeTorque::Damping,
    );
    let r = o.rows[12];
    assert_eq!(r.flags & flags::SAFE, flags::SAFE);
    assert_eq!(r.u, 0.0 - 0.5 * r.x[3], "u = -D q2' at the sample");
    assert!(
        r.x[3] > 0.0,
        "the motor was moving: the law is not trivially 0"
    );
}

#[test]
fn a_stall_of_n_periods_misses_n_cycles_and_the_schedule_catches_up_without_drift() {
    let o = scripted(30, |s, clock| {
        if s.seq == 10 {
            clock.advance(5 * T); // the process was descheduled
        }
        vec![(DELAY, s.seq, s.seq as f64)]
    });
    let missed: Vec<u64> = o
        .rows
        .iter()
        .filter(|r| r.flags & flags::MISS != 0)
        .map(|r| r.seq)
        .collect();
    assert_eq!(missed, (10..15).collect::<Vec<_>>());
    // The answers to the stalled cycles arrive late and are discarded as such.
    assert_eq!(o.run.torque_rejections.late, 5);
    // Late cycles run back to back, then the schedule is t_0 + kT again.
    for r in &o.rows {
        assert!(r.t_sample_ns >= T0 + r.seq * T);
    }
    for r in &o.rows[16..] {
        assert_eq!(r.t_sample_ns, T0 + r.seq * T, "no drift after the stall");
    }
    let jitter = o.run.histograms[WAKE_JITTER].summary();
    assert!(
        within_histogram_precision(jitter.max, 4 * T),
        "cycle 11 woke 4 periods late: {}",
        jitter.max
    );
}

#[test]
fn an_answer_sent_twice_is_applied_once_and_its_copy_discarded_as_late() {
    let o = scripted(10, |s, _| {
        vec![(DELAY, s.seq, 1.0), (2 * DELAY, s.seq, 2.0)]
    });
    assert_eq!(o.run.deadline_misses, 0);
    assert!(
        o.rows.iter().all(|r| r.u == 1.0),
        "the first copy is applied"
    );
    // Each copy is seen at the next cycle, answering an earlier one.
    assert_eq!(o.run.torque_rejections.late, 9);
}

#[test]
fn a_peer_that_answers_another_seq_is_refused_and_the_cycle_missed() {
    let o = scripted(10, |s, _| {
        let seq = if s.seq == 3 { s.seq + 1000 } else { s.seq };
        vec![(DELAY, seq, 1.0)]
    });
    assert_eq!(o.run.torque_rejections.foreign_seq, 1);
    assert_eq!(o.run.deadline_misses, 1);
    assert_eq!(o.rows[3].flags & flags::MISS, flags::MISS);
}

#[test]
fn non_finite_and_excessive_torques_are_refused_or_limited() {
    let o = scripted(10, |s, _| {
        let u = match s.seq {
            2 => f64::NAN,
            3 => f64::NEG_INFINITY,
            4 => 1e6,
            _ => 1.0,
        };
        vec![(DELAY, s.seq, u)]
    });
    let r = o.run.torque_rejections;
    assert_eq!((r.nan, r.infinite, r.saturated), (1, 1, 1));
    assert_eq!(
        o.rows[2].flags & (flags::REJECTED | flags::MISS),
        flags::REJECTED | flags::MISS
    );
    assert_eq!(
        (o.rows[2].u, o.rows[3].u),
        (1.0, 1.0),
        "refused: the last torque held"
    );
    let u_max = Config::default().controller.u_max;
    assert_eq!(o.rows[4].u, u_max);
    assert_eq!(o.rows[4].flags & flags::SATURATED, flags::SATURATED);
    assert_eq!(o.run.deadline_misses, 2);
}

#[test]
fn an_unsent_sensor_sample_is_counted_as_the_plants_failure() {
    let o = run_with(
        schedule(10, 0),
        answer_all(),
        vec![(5, SendFailure::Loan), (8, SendFailure::Send)],
    );
    let f = o.run.port_failures;
    assert_eq!((f.loan, f.send, f.notify, f.receive), (1, 1, 0, 0));
    // The controller never saw samples 4 and 7: those cycles are misses.
    assert_eq!(o.run.deadline_misses, 2);
    assert_eq!(o.rows[4].flags & flags::MISS, flags::MISS);
    assert_eq!(o.rows[7].flags & flags::MISS, flags::MISS);
}

#[test]
fn a_stop_request_ends_the_run_at_a_cycle_boundary_and_sends_end() {
    let o = scripted(100, |s, clock| {
        if s.seq == 5 {
            clock.request_stop();
        }
        vec![(DELAY, s.seq, 1.0)]
    });
    assert!(o.run.stopped_by_signal);
    assert_eq!(o.run.cycles, 5, "cycle 5 was interrupted while waiting");
    assert_eq!(o.rows.len(), 5);
    let end = o.sensor.last().unwrap();
    assert_eq!((end.seq, end.flags), (5, flags::END));
}

fn causes(o: &Outcome) -> Vec<(u64, MissCause)> {
    o.rows
        .iter()
        .filter(|r| r.flags & flags::MISS != 0)
        .map(|r| {
            (
                r.seq,
                MissCause::of_flags(r.flags).expect("a miss has a cause"),
            )
        })
        .collect()
}

#[test]
fn each_miss_is_blamed_on_the_leg_that_made_it_late() {
    // Budget T/2. The scripted peer stamps receive and send at half its
    // delay: cycle 3's answer is sent at 3T/8 (in time) and arrives at
    // 3T/4; 5 is sent at 5T/8 and arrives after the next cycle's wait;
    // 7 is never answered. The legs it cannot stage are staged by hand below.
    let o = scripted(10, |s, _| {
        let at = |d| (d, s.seq, 1.0);
        match s.seq {
            3 => vec![at(T * 3 / 4)],
            5 => vec![at(T * 5 / 4)],
            7 => vec![],
            _ => vec![at(DELAY)],
        }
    });
    assert_eq!(
        causes(&o),
        vec![
            (3, MissCause::TorqueLate),
            (5, MissCause::SensorLate),
            (7, MissCause::NoAnswer),
        ]
    );
    let t_k = 1_000;
    let budget = 500;
    let late = |recv, send| TorqueSample {
        t_recv_ns: recv,
        t_send_ns: send,
        ..TorqueSample::default()
    };
    let c = |t_sample, a: Option<TorqueSample>| classify(t_k, budget, t_sample, a.as_ref());
    assert_eq!(c(1_010, Some(late(1_020, 1_700))), MissCause::ComputeLong);
    assert_eq!(c(1_010, Some(late(1_020, 1_400))), MissCause::TorqueLate);
    assert_eq!(c(1_010, Some(late(1_600, 1_610))), MissCause::SensorLate);
    assert_eq!(c(1_600, Some(late(1_610, 1_620))), MissCause::PlantWokeLate);
    assert_eq!(c(1_600, None), MissCause::PlantWokeLate);
    assert_eq!(c(1_010, None), MissCause::NoAnswer);
}

#[test]
fn a_refused_answer_is_a_bad_answer_and_causes_add_up_to_the_misses() {
    let o = scripted(12, |s, _| match s.seq {
        4 => vec![(DELAY, 4, f64::NAN)],
        6 => vec![(T * 5 / 4, 6, 1.0)],
        _ => vec![(DELAY, s.seq, 1.0)],
    });
    assert_eq!(
        causes(&o),
        vec![(4, MissCause::BadAnswer), (6, MissCause::SensorLate)]
    );
    let by_cause = o.run.misses_by_cause;
    assert_eq!(by_cause.iter().sum::<u64>(), o.run.deadline_misses);
    assert_eq!(by_cause[MissCause::BadAnswer as usize - 1], 1);
    assert_eq!(by_cause[MissCause::SensorLate as usize - 1], 1);
    // The late answer to 6 is kept with its row, marked late.
    let row6 = o.sink.cycles[6];
    assert_eq!(
        row6.has & (has::ANSWER | has::LATE_ANSWER),
        has::ANSWER | has::LATE_ANSWER
    );
    assert_eq!(row6.answer.seq, 6);
    assert!(row6.t_answer_seen_ns >= T0 + 6 * T + T * 5 / 4);
}

#[test]
fn a_late_plant_wake_up_is_the_plants_own_miss() {
    // The machine stalls for 3 periods right after sample 10: the answer to
    // 10 comes after cycle 11's wait (no answer in time to tell), and
    // cycles 11 and 12 publish their samples after their deadlines.
    let o = scripted(20, |s, clock| {
        if s.seq == 10 {
            clock.advance(3 * T);
        }
        vec![(DELAY, s.seq, 1.0)]
    });
    let c = causes(&o);
    assert_eq!(c[0], (10, MissCause::NoAnswer), "{c:?}");
    assert!(
        c[1..].iter().all(|(_, m)| *m == MissCause::PlantWokeLate),
        "{c:?}"
    );
    assert_eq!(c.len(), 3, "{c:?}");
}

#[test]
fn the_all_cycles_histogram_keeps_the_misses_that_the_round_trip_leaves_out() {
    let o = scripted(20, |s, _| match s.seq {
        5 => vec![(T * 3 / 4, 5, 1.0)],
        9 => vec![],
        _ => vec![(DELAY, s.seq, 1.0)],
    });
    let in_time = o.run.histograms[ROUND_TRIP].summary();
    let all = o.run.histograms[ROUND_TRIP_ALL].summary();
    assert_eq!((in_time.count, all.count), (18, 20));
    assert!(within_histogram_precision(in_time.max, DELAY));
    // The unanswered cycle counts at least until the next sample (one
    // period); the late one at when the plant had it (its next wake-up).
    assert!(all.max >= T, "{}", all.max);
}

#[test]
fn the_sink_gets_the_telemetry_of_each_row_and_the_safe_state_as_an_incident() {
    let o = run_with(schedule(30, 0), skip((10..=14).collect()), vec![]);
    let with_tel: Vec<u64> = o
        .sink
        .cycles
        .iter()
        .filter(|c| c.has & has::TELEMETRY != 0)
        .map(|c| c.telemetry.seq)
        .collect();
    // The last row's telemetry (1 ns after its answer) comes after the
    // plant's final drain: best effort there, as in a process.
    let answered: Vec<u64> = (0..29).filter(|k| !(10..=14).contains(k)).collect();
    assert_eq!(with_tel, answered);
    assert!(o
        .sink
        .cycles
        .iter()
        .all(|c| c.has & has::TELEMETRY == 0 || c.telemetry.seq == c.sample.seq));
    // Safe from cycle 12; handed over before row 12.
    assert_eq!(o.sink.incidents, vec![(12, Incident::SafeState, 12)]);
}

fn lockstep(cycles: u64) -> PlantSchedule {
    PlantSchedule {
        lockstep: Some(50 * T),
        ..schedule(cycles, 0)
    }
}

#[test]
fn lockstep_waits_for_every_answer_however_late_and_never_misses() {
    // Answers from 1 µs to 3 periods after their sample.
    let o = run_custom(
        lockstep(12),
        |s, _| vec![(1_000 + (s.seq % 4) * T, s.seq, s.seq as f64)],
        vec![],
        SafeTorque::Zero,
    );
    assert_eq!(
        (o.run.cycles, o.run.deadline_misses, o.run.controller_gone),
        (12, 0, None)
    );
    for w in o.rows.windows(2) {
        assert!(
            w[1].t_sample_ns >= w[0].t_torque_ns,
            "sample k+1 after answer k"
        );
        assert_eq!(w[1].u, w[1].seq as f64);
    }
    assert_eq!(
        o.run.histograms[WAKE_JITTER].summary().count,
        0,
        "no schedule"
    );
}

#[test]
fn lockstep_ends_when_the_controller_stays_silent_for_the_timeout() {
    let o = run_custom(
        lockstep(20),
        |s, _| {
            if s.seq < 6 {
                vec![(DELAY, s.seq, 1.0)]
            } else {
                vec![]
            }
        },
        vec![],
        SafeTorque::Zero,
    );
    assert_eq!(o.run.controller_gone, Some(6));
    assert_eq!((o.run.cycles, o.run.deadline_misses), (6, 0));
    assert_eq!(o.rows.len(), 6, "every answered cycle published");
    let end = o.sensor.last().unwrap();
    assert_eq!((end.seq, end.flags), (6, flags::END));
}

#[test]
fn an_answer_the_plant_sees_only_after_its_deadline_is_a_late_one_not_applied() {
    // The answer to 4 arrives after DELAY, in time, but the plant is
    // preempted right after publishing sample 4 and looks at 3T/4.
    let o = scripted(8, |s, _| {
        let mut a = vec![(DELAY, s.seq, s.seq as f64)];
        if s.seq == 4 {
            a.push((T * 3 / 4, PREEMPT, 0.0));
        }
        a
    });
    assert_eq!(causes(&o), vec![(4, MissCause::TorqueLate)]);
    assert_eq!(o.rows[4].u, 3.0, "the torque of cycle 3 is held");
    assert_eq!(o.rows[4].t_torque_ns, 0);
    assert_eq!(o.run.torque_rejections.late, 1);
    let row = o.sink.cycles[4];
    assert_eq!(row.has & has::LATE_ANSWER, has::LATE_ANSWER);
    assert_eq!(row.t_answer_seen_ns, T0 + 4 * T + T * 3 / 4);
    assert_eq!(o.run.histograms[ROUND_TRIP].summary().count, 7);
}
