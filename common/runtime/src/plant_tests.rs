//! The plant's cycle under a fake clock and a scripted controller.

use std::cell::RefCell;
use std::collections::{BTreeSet, VecDeque};
use std::rc::Rc;

use flexjoint_control::config::Config;
use flexjoint_control::watchdog::SafeTorque;
use flexjoint_rt::clock::Wake;
use flexjoint_wire::channel::SendFailure;
use flexjoint_wire::msg::{flags, PlantState, SensorSample, TorqueSample};

use crate::fake::{Arrivals, FakeClock, Published};
use crate::plant::{PlantPorts, PlantRun, PlantSchedule, PlantTask};
use crate::Runner;
use flexjoint_rt::clock::Clock;

const T: u64 = 1_000_000;
const START: u64 = 1_000_000_000;
const LEAD: u64 = 2_000_000;
/// t_0 of every run here.
const T0: u64 = START + LEAD;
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
        safe_after: 3,
        resume_after: 2,
        record_rows: 1000,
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
    mut script: impl FnMut(&SensorSample, &FakeClock) -> Vec<(u64, u64, f64)> + 'static,
    fail_sensor: Vec<(u64, SendFailure)>,
    safe: SafeTorque,
) -> Outcome {
    let clock = FakeClock::at(START);
    let torque = Arrivals::<TorqueSample>::new(&clock);
    let queue: Rc<RefCell<VecDeque<(u64, TorqueSample)>>> = torque.queue();
    let peer_clock = clock.clone();
    let mut sensor = Published::to(move |s: &SensorSample| {
        if s.flags & flags::END != 0 {
            return;
        }
        let now = peer_clock.now_ns();
        for (d, seq, u) in script(s, &peer_clock) {
            let at = peer_clock.now_ns().max(now) + d;
            let t = TorqueSample {
                seq,
                t_sample_ns: s.t_sample_ns,
                t_recv_ns: at - d / 2,
                t_send_ns: at - d / 2,
                u,
                flags: 0,
                reserved: 0,
            };
            queue.borrow_mut().push_back((at, t));
        }
    });
    sensor.fail = fail_sensor;
    let sent = Rc::clone(&sensor.sent);
    let state = Published::new();
    let states = Rc::clone(&state.sent);
    let mut ports = PlantPorts {
        sensor,
        state,
        torque,
    };
    let cfg = Config::default();
    let mut task = PlantTask::new(&cfg, safe, 0.5);
    let mut runner = Runner::new(clock);
    let run = runner.run_plant(&mut task, &mut ports, &schedule);
    let rows = states.borrow().clone();
    let sensor = sent.borrow().clone();
    assert_eq!(rows, run.record.rows(), "the record is what was published");
    Outcome { run, rows, sensor }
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
    let rt = o.run.histograms[0].summary();
    assert_eq!((rt.count, rt.min), (15, DELAY), "warm-up is left out");
    assert!(within_histogram_precision(rt.max, DELAY), "{}", rt.max);
    // Values are clamped to ≥ 1 ns: no wake jitter on a fake clock.
    assert_eq!(o.run.histograms[3].summary().max, 1);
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
    assert_eq!(o.run.histograms[0].summary().count, 18);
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
    let jitter = o.run.histograms[3].summary();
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
