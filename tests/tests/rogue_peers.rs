//! Rogue peers on the loop's own services, as real processes (`bench
//! chaos-flood`): forged samples published as fast as a process can on
//! sensor, torque, plant-state and telemetry, each claiming the seq after
//! the latest real one; a subscriber that never releases what it took;
//! publishers opened and closed in a loop. Any process of the same user
//! may do this (iceoryx2 admits four publishers a service, for links'
//! relays). The loop must take none of it for its own: every forged
//! sample set aside and counted in each process's report, no restart
//! seen where there was none, nothing forged in what the logger wrote or
//! the plant applied. The misses beside them, with --rt, are a benchmark
//! (docs/reliability.md §12), not asserted here.

use std::process::{Child, Command, Stdio};
use std::time::Duration;

use flexjoint_launch::{Launch, LoopSpec};
use integration_tests::{bin, read_logger_rows};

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

#[test]
fn forged_samples_on_every_service_are_set_aside_counted_and_reach_nothing() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let mut spec = LoopSpec {
        prefix: format!("test-rogue-peers-{}", std::process::id()),
        warmup_cycles: 0,
        ..LoopSpec::default()
    };
    spec.scenario.sim.duration = 5.0;
    let prefix = spec.prefix.clone();
    let run = Launch::new(spec)
        .out(dir.path())
        .logger(true)
        .start()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // At nice 19 beside the loop, as chaos-load is not: the point is what
    // their samples do, not the CPU they take.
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
    let done = run.wait(&mut |_| {});
    let summary = done.summary.as_ref().unwrap_or_else(|e| panic!("{e:?}"));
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
    // No rogue was taken for a restarted peer.
    assert_eq!(
        (controller.plant_episodes, plant.controller_episodes),
        (1, 1)
    );
    assert_eq!(
        plant.torque_rejections.saturated, 0,
        "a forged torque of 1000 N·m was applied"
    );
    nothing_forged_in_the_logger(
        summary.logger.as_ref().unwrap(),
        &dir.path().join("logger.csv"),
    );
}

/// Every stream's forged samples counted, and none of them in a row.
fn nothing_forged_in_the_logger(logger: &common::report::LoggerReport, csv: &std::path::Path) {
    for (name, s) in [
        ("sensor", &logger.sensor),
        ("torque", &logger.torque),
        ("plant-state", &logger.plant_state),
        ("telemetry", &logger.telemetry),
    ] {
        assert!(s.foreign > 0, "the logger's {name}: {s:?}");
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
    let plant = LoopServices::open(Role::Plant, &prefix, |n| &n.plant_state).unwrap();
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
