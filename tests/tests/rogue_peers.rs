//! Rogue peers on the loop's own services, as real processes (`bench
//! chaos-flood`): forged samples published as fast as a process can on
//! sensor, torque, plant-state and telemetry, each claiming the seq after
//! the latest real one; a subscriber that never releases what it took;
//! publishers opened and closed in a loop. Any process of the same user
//! may do this (iceoryx2 admits four publishers a service, for links'
//! relays). The loop must take none of it for its own: every forged
//! sample set aside and counted in each process's report, no restart
//! seen where there was none, nothing forged in what the logger wrote or
//! the plant applied. That is the defence where a deployment leaves room
//! for iceoryx2 links' relays (`FLEXJOINT_LINK_SLOTS`); by default a
//! data service admits the loop's one publisher and the rogues are
//! refused theirs. The misses beside them, with --rt, are a benchmark
//! (docs/reliability.md §12), not asserted here.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use integration_tests::{bin, read_logger_rows};

use common::channel::LINK_SLOTS_VAR;
use common::report::PairSummary;

fn rogue(prefix: &str, service: &str, mode: &str, seconds: f64) -> Child {
    Command::new(bin("bench"))
        .args([
            "chaos-flood",
            "--prefix",
            prefix,
            "--service",
            service,
            "--mode",
            mode,
        ])
        .args(["--seconds", &seconds.to_string()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// What a rogue said it did (`bench chaos-flood` prints it as JSON).
fn did(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `bench pair --logger` for 5 s with `slots` link slots (None: the
/// variable unset, the default), and the six rogues of the module's doc
/// from 1.5 s in for 2 s: what each rogue said it did, and the summary.
fn loop_beside_rogues(
    tag: &str,
    slots: Option<&str>,
) -> (Vec<serde_json::Value>, PairSummary, tempfile::TempDir) {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-rogue-{tag}-{}", std::process::id());
    let mut pair = Command::new(bin("bench"));
    pair.args([
        "pair",
        "--prefix",
        &prefix,
        "--duration",
        "5",
        "--warmup-cycles",
        "0",
    ])
    .args(["--logger", "--json", "--out"])
    .arg(dir.path())
    .env_remove(LINK_SLOTS_VAR)
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    if let Some(n) = slots {
        pair.env(LINK_SLOTS_VAR, n);
    }
    let pair = pair.spawn().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let rogues: Vec<Child> = [
        ("sensor", "flood"),
        ("torque", "flood"),
        ("plant-state", "flood"),
        ("telemetry", "flood"),
        ("sensor", "churn"),
        ("torque", "hoard"),
    ]
    .iter()
    .map(|(service, mode)| rogue(&prefix, service, mode, 2.0))
    .collect();
    let said: Vec<serde_json::Value> = rogues.into_iter().map(did).collect();
    let out = pair.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = PairSummary::read(&dir.path().join(common::report::PAIR_SUMMARY)).unwrap();
    (said, summary, dir)
}

#[test]
fn forged_samples_on_every_service_are_set_aside_counted_and_reach_nothing() {
    let (said, summary, dir) = loop_beside_rogues("slots", Some("3"));
    for s in &said[..5] {
        assert!(s["sent"].as_u64().unwrap() > 0, "{said:?}");
    }
    assert!(
        said[4]["publishers"].as_u64().unwrap() > 1,
        "the churn: {said:?}"
    );
    let (plant, controller) = (&summary.plant, summary.controller.as_ref().unwrap());
    assert!(
        controller.foreign_sensors.samples > 0,
        "{:?}",
        controller.foreign_sensors
    );
    // (A churned publisher is mostly gone before the controller's
    // subscriber connects to it: its one sample never comes.)
    assert!(
        controller.foreign_sensors.publishers >= 1,
        "{:?}",
        controller.foreign_sensors
    );
    assert!(
        plant.foreign_torques.samples > 0,
        "{:?}",
        plant.foreign_torques
    );
    assert!(
        plant.foreign_telemetry.samples > 0,
        "{:?}",
        plant.foreign_telemetry
    );
    no_restart_and_nothing_applied(&summary);
    nothing_forged_in_the_logger(
        summary.logger.as_ref().unwrap(),
        &dir.path().join("logger.csv"),
        true,
    );
}

/// The default: no slot for anyone but the loop's own publisher, so every
/// rogue publisher is refused (over and over: a flood asks again each
/// millisecond, a churn as fast as it can) and nothing forged arrives.
#[test]
fn without_link_slots_no_rogue_gets_a_publisher_on_the_loops_services() {
    let (said, summary, dir) = loop_beside_rogues("closed", None);
    for s in &said[..5] {
        assert_eq!(
            (s["sent"].as_u64(), s["publishers"].as_u64()),
            (Some(0), Some(0)),
            "a rogue published: {said:?}"
        );
        assert!(s["refused"].as_u64().unwrap() > 0, "{said:?}");
    }
    // The hoarder is a subscriber: a subscriber has room (loggers, views).
    assert!(said[5]["held"].as_u64().unwrap() > 0, "{said:?}");
    let (plant, controller) = (&summary.plant, summary.controller.as_ref().unwrap());
    assert_eq!(
        (
            controller.foreign_sensors.samples,
            plant.foreign_torques.samples,
            plant.foreign_telemetry.samples
        ),
        (0, 0, 0)
    );
    no_restart_and_nothing_applied(&summary);
    nothing_forged_in_the_logger(
        summary.logger.as_ref().unwrap(),
        &dir.path().join("logger.csv"),
        false,
    );
}

/// No rogue was taken for a restarted peer, nor its torque applied.
fn no_restart_and_nothing_applied(summary: &PairSummary) {
    let (plant, controller) = (&summary.plant, summary.controller.as_ref().unwrap());
    assert_eq!(
        (controller.plant_episodes, plant.controller_episodes),
        (1, 1)
    );
    assert_eq!(
        plant.torque_rejections.saturated, 0,
        "a forged torque of 1000 N·m was applied"
    );
}

/// Every stream's forged samples counted (`sent`: there were some), and
/// none of them in a row.
fn nothing_forged_in_the_logger(
    logger: &common::report::LoggerReport,
    csv: &std::path::Path,
    sent: bool,
) {
    for (name, s) in [
        ("sensor", &logger.sensor),
        ("torque", &logger.torque),
        ("plant-state", &logger.plant_state),
        ("telemetry", &logger.telemetry),
    ] {
        assert_eq!(s.foreign > 0, sent, "the logger's {name}: {s:?}");
    }
    let rows = read_logger_rows(csv);
    assert!(rows.len() >= 4900, "{} rows", rows.len());
    let forged = |v: f64| (v - 1.0e3).abs() < 1e-9;
    for r in &rows {
        assert!(
            !(forged(r.y) || forged(r.u) || r.x.iter().any(|&x| forged(x)) || forged(r.eta)),
            "a forged value in the logger's row {r:?}"
        );
    }
    assert!(
        rows.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "the logger's rows skip or repeat a seq"
    );
}

/// The controller's receiver, in this process beside a plant of this
/// process (which holds the plant's claim), with a rogue process flooding
/// the sensor service: a wait with nothing of the plant's to take ends at
/// its deadline however fast the rogue sends, and each sample taken is
/// the plant's. (iceoryx2 tells a publisher's process from its id, so the
/// rogue must be another process: one inside the plant's is the plant.)
#[test]
fn a_wait_beside_a_flooding_rogue_ends_at_its_deadline_and_takes_only_the_plants_samples() {
    use common::channel::{self, LoopServices, Role};
    use common::msg::SensorSample;
    use common::wait::{Receiver, WaitStrategy, Waited};

    // The rogue spins a core for 3 s: no loop of another test beside it.
    let _one = integration_tests::one_loop();
    let prefix = format!("test-rogue-wait-{}", std::process::id());
    // Room for the rogue: a deployment with iceoryx2 links.
    let plant =
        LoopServices::open_with_link_slots(Role::Plant, &prefix, |n| &n.plant_state, 3).unwrap();
    let plant_out = channel::publisher(&plant.sensor).unwrap();
    let _claim = plant.claim().unwrap();
    let ctl = LoopServices::open(Role::Controller, &prefix, |n| &n.telemetry).unwrap();
    let hybrid = common::rt::nap::Hybrid::default();
    let (node, event) = (&ctl.node, &ctl.names.sensor_event);
    let mut rx = Receiver::open(node, &ctl.sensor, event, WaitStrategy::Spin, hybrid)
        .unwrap()
        .only_from(ctl.peer_publishers().unwrap());
    let flood = rogue(&prefix, "sensor", "flood", 3.0);
    // Until the rogue's samples come.
    let t = common::rt::now_ns();
    assert_eq!(rx.wait(t + 2_000_000_000, t, |_| true), Waited::Timeout);
    assert!(
        rx.foreign().samples > 0,
        "no rogue sample came: {:?}",
        rx.foreign()
    );

    let t0 = common::rt::now_ns();
    assert_eq!(rx.wait(t0 + 2_000_000, t0, |_| true), Waited::Timeout);
    for seq in 0..200 {
        let sample = SensorSample {
            seq,
            y: 0.5,
            ..SensorSample::default()
        };
        channel::publish(&plant_out, sample).unwrap();
        let t = common::rt::now_ns();
        match rx.wait(t + 100_000_000, t, |s| s.seq == seq) {
            Waited::Got(s) => assert_eq!(s, sample),
            other => panic!("the plant's seq {seq}: {other:?}, {:?}", rx.foreign()),
        }
    }
    let f = rx.foreign();
    let said = did(flood);
    assert!(
        f.samples > 0 && f.publishers == 1,
        "{f:?}, the rogue: {said}"
    );
    assert_eq!(
        rx.publishers_seen(),
        1,
        "the rogue taken for a restarted plant"
    );
    assert_eq!(rx.discarded, 0);
}
