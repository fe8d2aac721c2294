//! The real processes, launched by `bench pair`, on their own prefixes.
//!
//! These tests never assert timing: on a shared VM any cycle can miss. They
//! assert what must hold whatever the machine does: in lockstep the loop's
//! trajectory is the offline simulation's bit for bit, all of it; on the
//! schedule, up to the first miss, every sample is answered at most once in order, misses
//! are counted and answered with the fallback, and the cycle never calls the
//! system allocator (iceoryx2's one shared state per loan comes from the
//! pre-faulted pool).

use integration_tests::{bin, pair, pair_with, Run};
use std::process::Command;

use common::config::Config;
use common::msg::flags;
use common::report::{self, Leg};
use common::sim::Simulation;

fn offline(run: &Run) -> Vec<f64> {
    let cfg = Config::from_file(&run.path().join("config.toml")).unwrap();
    Simulation::new(&cfg)
        .unwrap()
        .run()
        .rows
        .iter()
        .map(|r| r.y)
        .collect()
}

/// Checks the loop against the offline simulation, and the protocol.
fn check_exact_and_protocol(run: &Run) {
    assert!(run.ok, "bench pair failed: {}", run.stderr);
    let s = &run.summary;
    // Each process's report reaches the summary whole, as it wrote it.
    let plant_json: report::PlantReport =
        report::document::read(&run.path().join(report::PLANT_REPORT)).unwrap();
    assert_eq!(s.plant, plant_json);
    let controller_json: report::ControllerReport =
        report::document::read(&run.path().join(report::CONTROLLER_REPORT)).unwrap();
    assert_eq!(s.controller.as_ref(), Some(&controller_json));
    let plant = report::read_plant_csv(&run.path().join("plant-trajectory.csv")).unwrap();
    let tel = report::read_telemetry_csv(&run.path().join("controller-telemetry.csv")).unwrap();
    let cycles = s.plant.cycles;
    assert_eq!(plant.len() as u64, cycles);
    // the plant's sequence is continuous from 0
    assert!(plant.iter().enumerate().all(|(i, p)| p.seq == i as u64));
    // every answer is for a distinct, increasing sample
    assert!(
        tel.windows(2).all(|w| w[0].seq < w[1].seq),
        "telemetry not strictly increasing"
    );
    assert!(tel.len() as u64 <= cycles);

    let y_sim = offline(run);
    let first_miss = plant.iter().position(|p| p.flags & flags::MISS != 0);
    let exact_until = first_miss.map_or(plant.len(), |m| m + 1);
    for (k, p) in plant.iter().take(exact_until).enumerate() {
        assert_eq!(
            p.x[2], y_sim[k],
            "y differs from bench sim at cycle {k} (first miss: {first_miss:?})"
        );
    }
    let misses = s.plant.deadline_misses + s.plant.warmup_misses;
    let flagged = plant.iter().filter(|p| p.flags & flags::MISS != 0).count() as u64;
    assert_eq!(misses, flagged, "the counts are the flags");
    if s.plant.lockstep {
        assert_eq!(misses, 0, "lockstep never misses");
        assert_eq!(exact_until, plant.len());
        assert!(s.same_as_offline(), "{:?}", s.offline_difference);
        assert_eq!(tel.len() as u64, cycles, "every sample answered");
        assert!(tel.iter().enumerate().all(|(i, t)| t.seq == i as u64));
    } else {
        // On the schedule, what noise cannot break: each cycle with an
        // answer applied in time has a torque stamp, each miss none.
        assert!(plant
            .iter()
            .all(|p| (p.flags & flags::MISS == 0) == (p.t_torque_ns != 0)));
    }

    // the cycle never calls the system allocator; iceoryx2's one small
    // shared state per loan comes from the pre-faulted pool, one per loan
    let a = &s.allocations();
    assert_eq!(
        a.plant, 0,
        "plant called the system allocator in the cycle: {a:?}"
    );
    assert_eq!(
        a.controller,
        Some(0),
        "controller called the system allocator in the cycle: {a:?}"
    );
    assert_eq!(a.plant_pool, a.plant_transport_loans, "{a:?}");
    assert_eq!(a.controller_pool, a.controller_transport_loans, "{a:?}");
    assert!(a.plant_pool > 0);

    // the files a user looks at
    for f in [
        "summary.json",
        "trajectory.csv",
        "latency.png",
        "response.png",
        "round_trip.hgrm",
        "compute.hgrm",
    ] {
        assert!(run.path().join(f).is_file(), "{f} missing");
    }
    for leg in Leg::ALL {
        let l = s.leg(leg).unwrap_or_else(|| panic!("{leg} missing"));
        // Lockstep has no schedule: no wake-up to time.
        if s.plant.lockstep && leg == Leg::PlantWakeJitter {
            assert_eq!(l.count, 0, "{leg}");
            continue;
        }
        assert!(l.count > 0, "{leg} empty");
        assert!(
            l.min <= l.p50 && l.p50 <= l.p99 && l.p99 <= l.max,
            "{leg}: {l:?}"
        );
    }
    check_keys(&run.json);
    let header = std::fs::read_to_string(run.path().join("trajectory.csv")).unwrap();
    assert!(header.starts_with("t,y,yr,u,q1,q1_dot,q2,q2_dot,z_hat1"));
}

/// `json[within]` has each of `keys`.
fn has_keys(json: &serde_json::Value, within: &str, keys: &[&str]) {
    for key in keys {
        assert!(
            json[within].get(key).is_some(),
            "summary.json's {within} has no {key}"
        );
    }
}

/// summary.json's keys, as users and scripts read them: every one is there,
/// under its name (the JSON on purpose, not the struct).
fn check_keys(json: &serde_json::Value) {
    // The launcher's own keys, then each process's report nested whole.
    for key in [
        "schema_version",
        "plant",
        "controller",
        "logger",
        "tracking",
        "offline_tracking",
        "observer_error",
        "offline_difference",
        "faults",
        "pingpong",
        "processes",
        "environment",
        "cores",
        "steal_ms_per_s",
        "files_missing",
        "rss_kb",
    ] {
        assert!(json.get(key).is_some(), "summary.json has no {key}");
    }
    has_keys(
        json,
        "offline_difference",
        &[
            "rows",
            "against_rows",
            "max_abs_diff",
            "first_nan",
            "against_first_nan",
        ],
    );
    has_keys(
        json,
        "plant",
        &[
            "rate_hz",
            "cycles",
            "warmup_cycles",
            "budget_ns",
            "wait",
            "deadline_misses",
            "misses_by_cause",
            "watchdog",
            "latency_ns",
            "allocations_in_cycle",
            "cpu",
            "rt",
            "blackbox",
        ],
    );
    has_keys(
        json,
        "controller",
        &[
            "answered",
            "gaps",
            "sensor_rejections",
            "end_reason",
            "latency_ns",
        ],
    );
    assert_eq!(json["schema_version"], 3);
    for leg in [
        "round_trip",
        "round_trip_all_cycles",
        "plant_to_controller",
        "compute",
        "controller_to_plant",
        "plant_wake_jitter",
        "controller_jitter",
    ] {
        // Each leg under the process that measured it.
        let by = |who: &str| json[who]["latency_ns"][leg]["p9999"].is_u64();
        assert!(by("plant") ^ by("controller"), "{leg}");
    }
    for side in ["plant", "controller"] {
        for step in ["loan", "send", "notify", "receive"] {
            assert!(json[side]["port_failures"][step].is_u64(), "{side} {step}");
        }
    }
    assert!(json["tracking"]["rms"].is_f64() && json["cores"]["plant"].is_string());
}

/// A short lockstep run, checked against `bench sim` whole.
fn exact_run(wait: &str, rate: &str) {
    let run = pair(
        wait,
        &[
            "--lockstep",
            "--wait",
            wait,
            "--rate",
            rate,
            "--duration",
            "1.5",
        ],
    );
    check_exact_and_protocol(&run);
}

#[test]
fn spin_loop_equals_the_offline_simulation() {
    let _one = integration_tests::one_loop();
    exact_run("spin", "1000");
}

#[test]
fn event_loop_equals_the_offline_simulation() {
    let _one = integration_tests::one_loop();
    exact_run("event", "500");
}

#[test]
fn hybrid_loop_equals_the_offline_simulation() {
    let _one = integration_tests::one_loop();
    exact_run("hybrid", "1000");
}

#[test]
fn a_scheduled_loop_keeps_its_protocol_and_is_exact_up_to_its_first_miss() {
    let _one = integration_tests::one_loop();
    let run = pair(
        "scheduled",
        &["--rate", "1000", "--duration", "1.5", "--budget-us", "1000"],
    );
    check_exact_and_protocol(&run);
}

#[test]
fn a_slowed_controller_produces_counted_misses_and_the_fallback() {
    let _one = integration_tests::one_loop();
    // Every 25th answer comes 900 µs late against a 300 µs budget.
    let run = pair(
        "slow",
        &[
            "--rate",
            "1000",
            "--duration",
            "1",
            "--budget-us",
            "300",
            "--warmup-cycles",
            "0",
            "--controller-extra",
            "--inject-delay-us 900 --inject-every 25",
        ],
    );
    assert!(run.ok, "{}", run.stderr);
    let s = &run.summary;
    let plant = report::read_plant_csv(&run.path().join("plant-trajectory.csv")).unwrap();
    let injected: Vec<usize> = (0..plant.len()).filter(|k| k % 25 == 0).collect();
    for &k in &injected {
        let p = &plant[k];
        assert!(p.flags & flags::MISS != 0, "cycle {k} should be a miss");
        if p.flags & flags::SAFE != 0 {
            // A VM stall made this the third miss in a row: the watchdog's zero torque.
            assert_eq!(p.u, 0.0, "cycle {k}: safe state applies zero torque");
        } else if k > 0 {
            assert_eq!(
                p.u,
                plant[k - 1].u,
                "cycle {k}: the fallback holds the last torque"
            );
        }
    }
    let misses = s.plant.deadline_misses;
    assert!(
        misses >= injected.len() as u64,
        "{misses} misses, {} injected",
        injected.len()
    );
    assert_eq!(
        misses,
        plant.iter().filter(|p| p.flags & flags::MISS != 0).count() as u64
    );
    // late answers arrive afterwards and are discarded, not applied
    assert!(s.plant.stale_torques > 0);
    assert!(s.offline_difference.unwrap().max_abs_diff > 0.0);
}

#[test]
fn a_missing_binary_is_explained() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let lonely = dir.path().join("bench");
    std::fs::copy(bin("bench"), &lonely).unwrap();
    let out = Command::new(&lonely)
        .args(["pair", "--duration", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("plant-proc not found") && err.contains("cargo build --release --workspace"),
        "{err}"
    );
}

#[test]
fn a_run_s_spec_file_runs_the_same_loop_again_and_bad_ones_are_refused() {
    let _one = integration_tests::one_loop();
    let first = pair(
        "spec",
        &["--rate", "1000", "--duration", "1", "--budget-us", "1000"],
    );
    check_exact_and_protocol(&first);
    let spec = first.path().join("spec.toml");
    let text = std::fs::read_to_string(&spec).unwrap();
    assert!(text.contains("budget_us = 1000.0"), "{text}");
    let again = pair_with(&["--spec", spec.to_str().unwrap()]);
    assert!(again.ok, "{}", again.stderr);
    let s = &again.summary;
    assert_eq!((s.plant.cycles, s.plant.budget_ns), (1000, 1_000_000));
    assert_eq!(
        std::fs::read_to_string(again.path().join("spec.toml")).unwrap(),
        text,
        "the spec the processes read is the one given"
    );
    if s.plant.deadline_misses + s.plant.warmup_misses == 0 {
        assert!(s.same_as_offline(), "{:?}", s.offline_difference);
    }

    let bad = again.path().join("bad.toml");
    std::fs::write(
        &bad,
        text.replace("warmup_cycles = 200", "warmup_cycles = -1"),
    )
    .unwrap();
    for (args, needle) in [
        (
            vec!["--spec", "/no/such/spec.toml"],
            "/no/such/spec.toml".to_string(),
        ),
        (
            vec!["--spec", bad.to_str().unwrap()],
            bad.display().to_string(),
        ),
        (
            vec!["--spec", spec.to_str().unwrap(), "--rate", "500"],
            "--rate".into(),
        ),
        (
            vec!["--spec", spec.to_str().unwrap(), "--prefix", "x"],
            "--prefix".into(),
        ),
    ] {
        let out = Command::new(bin("bench"))
            .arg("pair")
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(&needle), "{args:?}: {err}");
    }
}
