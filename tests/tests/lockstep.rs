//! Lockstep: no schedule, no budget; sample k goes out once the answer to
//! k−1 is applied. The loop is then `bench sim` bit for bit on any machine,
//! however noisy: these checks are never relaxed after a miss, as there is
//! no miss to relax them for.

use std::process::{Command, Stdio};

use common::config::Config;
use common::msg::flags;
use common::report;
use common::sim::Simulation;
use integration_tests::{answered_at_or_after, bin, pair, signal, wait_for_plant_state};

#[test]
fn a_lockstep_loop_equals_the_offline_simulation_bit_for_bit() {
    let _one = integration_tests::one_loop();
    for wait in ["spin", "hybrid", "event"] {
        equals_offline(&format!("lockstep-{wait}"), &["--wait", wait]);
    }
}

/// Every other law of `[controller] law`, through the same processes.
#[test]
fn every_law_in_lockstep_equals_its_offline_simulation_bit_for_bit() {
    let _one = integration_tests::one_loop();
    for (name, law) in common::law::LAWS {
        if law.is_paper() {
            continue;
        }
        let cfg = equals_offline(
            &format!("lockstep-{name}"),
            &["--wait", "spin", "--law", name],
        );
        assert_eq!(cfg.controller.law, law);
    }
}

/// `bench pair --lockstep` at 1 kHz for 1 s with `extra`: every cycle
/// is the offline run's, bit for bit; its configuration.
fn equals_offline(tag: &str, extra: &[&str]) -> Config {
    let mut args = vec!["--lockstep", "--rate", "1000", "--duration", "1"];
    args.extend(extra);
    let run = pair(tag, &args);
    assert!(run.ok, "{tag}: {}", run.stderr);
    let s = &run.summary;
    assert!(s.plant.lockstep);
    assert_eq!(
        (s.plant.deadline_misses, s.plant.warmup_misses),
        (0, 0),
        "{tag}"
    );
    assert!(s.same_as_offline(), "{tag}: {:?}", s.offline_difference);
    let plant = report::read_plant_csv(&run.path().join(report::PLANT_TRAJECTORY)).unwrap();
    let tel = report::read_telemetry_csv(&run.path().join(report::CONTROLLER_TELEMETRY)).unwrap();
    assert_eq!(plant.len(), 1000, "{tag}");
    assert_eq!(tel.len(), 1000, "{tag}: every sample answered");
    let cfg = Config::from_file(&run.path().join(report::CONFIG)).unwrap();
    let sim = Simulation::new(&cfg).unwrap().run();
    for (k, (p, t)) in plant.iter().zip(&tel).enumerate() {
        assert_eq!((p.seq, t.seq), (k as u64, k as u64), "{tag}");
        assert_eq!(p.flags & flags::MISS, 0, "{tag}: cycle {k}");
        assert_eq!(p.x[2], sim.rows[k].y, "{tag}: y at cycle {k}");
        assert_eq!(t.u, sim.rows[k].u, "{tag}: u at cycle {k}");
        assert_eq!(p.u, sim.rows[k].u, "{tag}: applied u at cycle {k}");
        assert_eq!(t.eta, sim.rows[k].eta, "{tag}: η at cycle {k}");
    }
    // The counting allocator covers lockstep too.
    let a = &s.allocations();
    assert_eq!((a.plant, a.controller), (0, Some(0)), "{tag}: {a:?}");
    // Sample k+1 after answer k: the plant's own stamps say so.
    for w in plant.windows(2) {
        assert!(
            w[1].t_sample_ns >= w[0].t_torque_ns,
            "{tag}: seq {}",
            w[1].seq
        );
    }
    cfg
}

#[test]
fn a_lockstep_plant_ends_when_the_controller_stops_answering() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-lockstep-gone-{}", std::process::id());
    let mut controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--plant-timeout", "30"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Long enough that only the controller's silence can end it.
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "600", "--core", "0"])
        .args(["--lockstep", "--controller-timeout", "0.5"])
        .args(["--out", dir.path().to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Frozen, not killed, once the loop runs: its ports stay, only its
    // answers stop.
    wait_for_plant_state(
        &prefix,
        "answered cycle past 100",
        std::time::Duration::from_secs(30),
        answered_at_or_after(100),
    );
    signal(&controller, libc::SIGSTOP);
    let out = plant.wait_with_output().unwrap();
    signal(&controller, libc::SIGCONT);
    let _ = controller.kill();
    let _ = controller.wait();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("the controller is gone"), "{err}");
    let rep: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join(report::PLANT_REPORT)).unwrap(),
    )
    .unwrap();
    let gone = rep["controller_gone"]
        .as_u64()
        .expect("controller_gone set");
    assert_eq!(rep["cycles"].as_u64(), Some(gone), "{rep}");
    assert_eq!(rep["deadline_misses"], 0);
    let rows = report::read_plant_csv(&dir.path().join(report::PLANT_TRAJECTORY)).unwrap();
    assert_eq!(rows.len() as u64, gone, "every answered cycle recorded");
}
