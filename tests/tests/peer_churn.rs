//! A subscriber that joins and leaves a running loop, as a logger restarted
//! by a supervisor does: the loop's cycles must still allocate nothing.
//! `bench chaos` found that they did: iceoryx2 0.10 sets up a new
//! connection inside the publisher's send, in the cycle, with seven system
//! allocations of up to 182 bytes per publisher (42 for these three joins).
//! The loop allocator's large blocks serve them now (`alloc_count`).

use std::process::{Command, Stdio};
use std::time::Duration;

use common::report::{self, ControllerReport, PlantReport};
use integration_tests::{answered_at_or_after, bin, wait_for_plant_state};

#[test]
fn loggers_joining_and_leaving_a_running_loop_cost_its_cycles_no_allocation() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-churn-{}", std::process::id());
    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--out"])
        .arg(dir.path())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            "--core",
            "0",
            "--duration",
            // 1 s to warm up, three loggers of 0.8 s and up to 0.5 s to go
            // each (a logger signalled beside a running loop drains on).
            "7",
            "--out",
        ])
        .arg(dir.path())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_plant_state(
        &prefix,
        "an answered cycle past 1000 (warm-up over)",
        Duration::from_secs(30),
        answered_at_or_after(1000),
    );
    for i in 0..3 {
        let mut logger = Command::new(bin("logger-proc"))
            .args(["--prefix", &prefix, "--out"])
            .arg(dir.path().join(format!("logger-{i}.csv")))
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(800));
        integration_tests::signal(&logger, libc::SIGTERM);
        let code = logger.wait().unwrap().code();
        assert!(matches!(code, Some(0 | 130)), "logger-proc: {code:?}");
    }
    let p = plant.wait_with_output().unwrap();
    assert!(p.status.success(), "{}", String::from_utf8_lossy(&p.stderr));
    let c = controller.wait_with_output().unwrap();
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let read = |name: &str| std::fs::read_to_string(dir.path().join(name)).unwrap();
    let pr: PlantReport = serde_json::from_str(&read(report::PLANT_REPORT)).unwrap();
    let cr: ControllerReport = serde_json::from_str(&read(report::CONTROLLER_REPORT)).unwrap();
    assert_eq!(
        (pr.allocations_in_cycle, cr.allocations_in_cycle),
        (0, 0),
        "system allocations in the plant's and the controller's cycles"
    );
}
