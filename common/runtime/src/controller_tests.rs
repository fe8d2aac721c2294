//! The controller's cycle under a fake clock and a scripted plant.

use std::rc::Rc;

use flexjoint_control::config::Config;
use flexjoint_report::EndReason;
use flexjoint_wire::msg::{flags, SensorSample, Telemetry, TorqueSample};

use crate::controller::{
    ControllerPorts, ControllerRun, ControllerSchedule, ControllerTask, NoPlant, TestTools,
    COMPUTE, SENSOR_RECEIVE, TORQUE_PUBLISH,
};
use crate::fake::{Arrivals, FakeClock, Published};
use crate::Runner;

const T: u64 = 1_000_000;
const START: u64 = 1_000_000_000;

fn sample(seq: u64, y: f64) -> SensorSample {
    SensorSample {
        seq,
        t_sample_ns: START + seq * T,
        sim_time: seq as f64 * 1e-3,
        y,
        flags: 0,
        reserved: 0,
    }
}

fn end(seq: u64) -> SensorSample {
    SensorSample {
        flags: flags::END,
        ..sample(seq, 0.0)
    }
}

struct Outcome {
    run: Result<ControllerRun, NoPlant>,
    torques: Vec<TorqueSample>,
    telemetry: Vec<Telemetry>,
    /// Torques whose sample was loaned while waiting for their sensor sample.
    torques_loaned_ahead: u64,
}

/// Feeds `samples`, each arriving 1 µs after its t_sample (in order).
fn run(samples: &[SensorSample], fail_on_wait: Option<u64>) -> Outcome {
    run_with_publishers(samples, fail_on_wait, &[])
}

/// As [`run`], with a new publisher (a restarted plant) sending from each
/// of `new_publisher_from` (fake-clock instants) on.
fn run_with_publishers(
    samples: &[SensorSample],
    fail_on_wait: Option<u64>,
    new_publisher_from: &[u64],
) -> Outcome {
    run_with(samples, fail_on_wait, new_publisher_from, true, (0, 0))
}

/// `(receive_ns, publish_ns)`: how long the sensor receive and the
/// torque's send take.
fn run_with(
    samples: &[SensorSample],
    fail_on_wait: Option<u64>,
    new_publisher_from: &[u64],
    warm_path: bool,
    (receive_ns, publish_ns): (u64, u64),
) -> Outcome {
    let clock = FakeClock::at(START);
    let mut sensor = Arrivals::new(&clock);
    sensor.fail_on_wait = fail_on_wait;
    sensor.receive_ns = receive_ns;
    for &at in new_publisher_from {
        sensor.new_publisher_from(at);
    }
    for s in samples {
        sensor.push(s.t_sample_ns + 1_000, *s);
    }
    let torque = Published::new().taking(&clock, publish_ns);
    let telemetry = Published::new();
    let (torques, tel) = (Rc::clone(&torque.sent), Rc::clone(&telemetry.sent));
    let loaned_ahead = Rc::clone(&torque.sent_prepared);
    let mut ports = ControllerPorts {
        sensor,
        torque,
        telemetry,
    };
    let schedule = ControllerSchedule {
        period_ns: T,
        first_sample_ns: 100 * T,
        plant_timeout_ns: 50 * T,
        record_rows: 1000,
        tools: TestTools::default(),
        warm_path,
    };
    let mut task = ControllerTask::new(&Config::default()).unwrap();
    let run = Runner::new(clock).run_controller(&mut task, &mut ports, &schedule, &mut ());
    let (torques, telemetry) = (torques.borrow().clone(), tel.borrow().clone());
    Outcome {
        run,
        torques,
        telemetry,
        torques_loaned_ahead: loaned_ahead.get(),
    }
}

/// The plant's true motor angle is irrelevant here: a slow ramp.
fn y(k: u64) -> f64 {
    0.001 * k as f64
}

#[test]
fn each_torque_is_loaned_while_its_sample_is_awaited_unless_the_path_is_cold() {
    let mut s: Vec<_> = (0..10).map(|k| sample(k, y(k))).collect();
    s.push(end(10));
    let warm = run_with(&s, None, &[], true, (0, 0));
    assert_eq!((warm.torques.len(), warm.torques_loaned_ahead), (10, 10));
    let cold = run_with(&s, None, &[], false, (0, 0));
    assert_eq!((cold.torques.len(), cold.torques_loaned_ahead), (10, 0));
    // The law run ahead is pure: the answers are the same.
    assert_eq!(warm.torques, cold.torques);
    assert_eq!(warm.telemetry, cold.telemetry);
}

#[test]
fn the_sensor_receive_and_the_torque_publish_are_timed_apart_from_the_compute() {
    let mut s: Vec<_> = (0..10).map(|k| sample(k, y(k))).collect();
    s.push(end(10));
    let o = run_with(&s, None, &[], true, (400, 250));
    let run = o.run.unwrap();
    let h = |i: usize| run.histograms[i].summary();
    for (part, ns) in [(SENSOR_RECEIVE, 400), (TORQUE_PUBLISH, 250)] {
        assert_eq!(h(part).count, 10, "END is not answered");
        assert_eq!((h(part).min, h(part).max), (ns, ns), "{:?}", h(part));
    }
    // The receive ends at the sample's stamp; the publish after t_send.
    for (k, t) in o.torques.iter().enumerate() {
        assert_eq!(t.t_recv_ns, START + k as u64 * T + 1_000 + 400, "seq {k}");
        assert_eq!(t.t_send_ns, t.t_recv_ns, "no compute on a fake clock");
    }
    assert_eq!(h(COMPUTE).max, 1, "the publish is not in the compute");
}

#[test]
fn every_sample_is_answered_in_order_until_end() {
    let mut s: Vec<_> = (0..10).map(|k| sample(k, y(k))).collect();
    s.push(end(10));
    let o = run(&s, None);
    let r = o.run.unwrap();
    assert_eq!((r.answered, r.gaps, r.end), (10, 0, EndReason::End));
    assert_eq!(
        o.torques.iter().map(|t| t.seq).collect::<Vec<_>>(),
        (0..10).collect::<Vec<_>>()
    );
    for t in &o.torques {
        assert_eq!(t.t_recv_ns, START + t.seq * T + 1_000);
        assert_eq!(
            t.t_send_ns, t.t_recv_ns,
            "a fake clock does not move while computing"
        );
    }
    assert_eq!(r.record.rows(), &o.telemetry[..]);
    // Inter-arrival jitter is 0 on a perfect schedule; 9 consecutive pairs.
    let j = r.histograms[1].summary();
    assert_eq!(j.count, 9);
    assert!(j.max <= 1, "{}", j.max);
}

#[test]
fn the_answers_are_the_offline_step_with_a_seq_jump_coasted_over() {
    let seqs: Vec<u64> = (0..5).chain(8..12).collect();
    let mut s: Vec<_> = seqs.iter().map(|&k| sample(k, y(k))).collect();
    s.push(end(12));
    let o = run(&s, None);
    let r = o.run.unwrap();
    assert_eq!((r.answered, r.gaps), (9, 3));
    // By hand: the same step(), with the last angle and torque held over 5, 6, 7.
    let mut oc = Config::default().build_observer_controller().unwrap();
    let mut last = None;
    let mut expected = Vec::new();
    for k in 0..12u64 {
        if (5..8).contains(&k) {
            let (yk, out) = last.unwrap();
            oc.advance(yk, &out);
            continue;
        }
        let out = oc.output(k as f64 * 1e-3);
        expected.push(out.u);
        oc.advance(y(k), &out);
        last = Some((y(k), out));
    }
    let got: Vec<f64> = o.torques.iter().map(|t| t.u).collect();
    assert_eq!(got, expected, "bit for bit");
    assert!(expected.iter().any(|u| *u != 0.0));
}

#[test]
fn a_duplicate_or_older_sample_is_not_answered_again() {
    let s = [
        sample(0, 0.0),
        sample(1, 0.0),
        sample(1, 0.0),
        sample(0, 0.0),
        sample(2, 0.0),
        end(3),
    ];
    let o = run(&s, None);
    assert_eq!(
        o.torques.iter().map(|t| t.seq).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    let r = o.run.unwrap();
    assert_eq!((r.gaps, r.sensor_rejections.stale), (0, 2));
    assert_eq!(r.plant_episodes, 1);
}

#[test]
fn a_restarted_plant_is_a_new_episode_served_from_the_initial_estimate() {
    // The first plant runs 0..30 and dies without END; a new publisher
    // starts again from seq 0 at a later instant.
    let restart_at = START + 40 * T;
    let second = |k: u64| SensorSample {
        t_sample_ns: restart_at + k * T,
        ..sample(k, y(k))
    };
    let mut s: Vec<_> = (0..30).map(|k| sample(k, y(k))).collect();
    s.extend((0..20).map(second));
    s.push(SensorSample {
        flags: flags::END,
        ..second(20)
    });
    let o = run_with_publishers(&s, None, &[restart_at]);
    let r = o.run.unwrap();
    assert_eq!((r.plant_episodes, r.end), (2, EndReason::End));
    assert_eq!((r.answered, r.gaps, r.resyncs), (50, 0, 0));
    assert_eq!(r.sensor_rejections.stale, 0, "seq 0 again is not stale");
    // Same angles from seq 0: the same answers as the first episode's,
    // bit for bit, so θ, η and ẑ were reset, not carried over.
    let (first, again) = o.torques.split_at(30);
    assert_eq!(
        again.iter().map(|t| t.seq).collect::<Vec<_>>(),
        (0..20).collect::<Vec<_>>()
    );
    for (a, b) in first.iter().zip(again) {
        assert_eq!(a.u, b.u, "u at seq {}", a.seq);
    }
    let (tel1, tel2) = o.telemetry.split_at(30);
    assert_eq!(
        tel1[..20]
            .iter()
            .map(|t| (t.theta, t.eta))
            .collect::<Vec<_>>(),
        tel2.iter().map(|t| (t.theta, t.eta)).collect::<Vec<_>>()
    );
    // And the gains had moved in the first episode (a reset is visible).
    assert_ne!(tel1[29].eta, tel1[0].eta);
}

#[test]
fn a_late_start_and_a_missing_tail_count_as_gaps() {
    let o = run(&[sample(4, 0.0), sample(5, 0.0), end(9)], None);
    let r = o.run.unwrap();
    // 0..4 before the first sample seen, 6..9 after the last.
    assert_eq!((r.answered, r.gaps), (2, 4 + 3));
}

#[test]
fn a_plant_at_another_rate_ends_the_run_naming_the_sample() {
    let mut s: Vec<_> = (0..5).map(|k| sample(k, 0.0)).collect();
    s[2].sim_time = 2.0 * 2e-3;
    let r = run(&s, None).run.unwrap();
    assert_eq!(r.end, EndReason::RateMismatch);
    assert_eq!(r.mismatch, Some((2, 4e-3)));
    assert_eq!(r.answered, 2);
}

#[test]
fn a_non_finite_time_is_replaced_and_a_non_finite_angle_refused_and_counted() {
    let mut s: Vec<_> = (0..6).map(|k| sample(k, y(k))).collect();
    s[2].sim_time = f64::NAN;
    s[3].y = f64::NAN;
    s.push(end(6));
    let o = run(&s, None);
    let r = o.run.unwrap();
    assert_eq!(
        (
            r.sensor_rejections.non_finite_time,
            r.sensor_rejections.non_finite_y
        ),
        (1, 1)
    );
    assert_eq!(r.answered, 6);
    assert!(
        o.torques.iter().all(|t| t.u.is_finite()),
        "one NaN does not poison the estimate"
    );
}

#[test]
fn silence_is_plant_gone_none_at_all_is_no_plant_and_a_broken_wait_is_a_transport_failure() {
    let r = run(&[sample(0, 0.0), sample(1, 0.0)], None).run.unwrap();
    assert_eq!((r.end, r.answered), (EndReason::PlantGone, 2));
    assert_eq!(r.port_failures.receive, 0);
    assert_eq!(run(&[], None).run.unwrap_err(), NoPlant);
    let r = run(&[sample(0, 0.0), sample(1, 0.0), end(2)], Some(2))
        .run
        .unwrap();
    assert_eq!((r.end, r.answered), (EndReason::TransportFailed, 1));
    assert_eq!(r.port_failures.receive, 1);
}

#[test]
fn a_gap_past_the_coasting_bound_resynchronises_keeping_the_estimate() {
    use crate::controller::MAX_COAST_PERIODS;
    // A gap of exactly the bound is coasted; one longer is not.
    let long = MAX_COAST_PERIODS + 1;
    let second = 5 + MAX_COAST_PERIODS;
    let third = second + 1 + long;
    let seqs: Vec<u64> = (0..5).chain([second, third]).collect();
    let mut s: Vec<_> = seqs.iter().map(|&k| sample(k, y(k))).collect();
    s.push(end(third + 1));
    let o = run(&s, None);
    let r = o.run.unwrap();
    assert_eq!((r.answered, r.resyncs, r.resynced_periods), (7, 1, long));
    assert_eq!(r.gaps, MAX_COAST_PERIODS + long);
    // By hand: coasted over the first gap, nothing over the second: ẑ, θ,
    // η as after `second`, the law at the current sample's time.
    let mut oc = Config::default().build_observer_controller().unwrap();
    let mut expected = Vec::new();
    let mut last = None;
    for &k in &seqs {
        if k == second {
            let (yk, out) = last.unwrap();
            for _ in 0..MAX_COAST_PERIODS {
                oc.advance(yk, &out);
            }
        }
        let out = oc.output(k as f64 * 1e-3);
        expected.push(out.u);
        oc.advance(y(k), &out);
        last = Some((y(k), out));
    }
    let got: Vec<f64> = o.torques.iter().map(|t| t.u).collect();
    assert_eq!(got, expected, "bit for bit");
}

#[test]
fn gaps_that_a_rogue_seq_claims_saturate_instead_of_wrapping() {
    // Found by the fuzz target `tasks`: two episodes whose seqs jump by
    // 2^63 each overflowed the resynchronised periods (in a release build,
    // a count wrapped to a small wrong number).
    let big = |seq: u64, k: u64| SensorSample {
        seq,
        t_sample_ns: START + k * T,
        sim_time: seq as f64 * 1e-3,
        ..sample(0, 0.0)
    };
    let samples = [big(0, 0), big(1 << 63, 1), big(0, 2), big((1 << 63) + 5, 3)];
    let clock = FakeClock::at(START);
    let sensor = Arrivals::new(&clock);
    for (k, s) in samples.iter().enumerate() {
        sensor.push(START + k as u64 * T + 1_000, *s);
    }
    let mut sensor = sensor;
    sensor.new_publisher_from(START + 2 * T);
    let mut ports = ControllerPorts {
        sensor,
        torque: Published::new(),
        telemetry: Published::new(),
    };
    let schedule = ControllerSchedule {
        period_ns: T,
        first_sample_ns: 100 * T,
        plant_timeout_ns: 50 * T,
        record_rows: 16,
        tools: TestTools::default(),
        warm_path: true,
    };
    let mut task = ControllerTask::new(&Config::default()).unwrap();
    let run = Runner::new(clock)
        .run_controller(&mut task, &mut ports, &schedule, &mut ())
        .unwrap();
    assert_eq!((run.plant_episodes, run.resyncs, run.answered), (2, 2, 4));
    assert_eq!(run.resynced_periods, u64::MAX);
    assert_eq!(run.gaps, u64::MAX);
}
