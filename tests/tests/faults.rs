//! Faults that really happen: the controller process killed mid-run.

use std::process::{Command, Stdio};
use std::time::Duration;

use common::msg::flags;
use common::report;
use integration_tests::bin;

#[test]
fn a_killed_controller_puts_the_plant_in_its_safe_state_within_n_plus_1_cycles() {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-kill-controller-{}", std::process::id());
    let mut controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            "--duration",
            "3",
            "--core",
            "0",
            "--safe-after",
            "3",
        ])
        .args(["--out", dir.path().to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    controller.kill().unwrap(); // SIGKILL: no goodbye
    controller.wait().unwrap();
    let plant = plant.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&plant.stderr);
    assert!(plant.status.success(), "{err}");

    // The plant kept its schedule: every cycle ran, in order.
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len(), 3000);
    assert!(rows.iter().enumerate().all(|(i, r)| r.seq == i as u64));
    let last_answer = rows
        .iter()
        .rposition(|r| r.t_torque_ns != 0)
        .expect("the controller answered before it was killed");
    assert!(last_answer > 1000 && last_answer < 2990, "{last_answer}");
    let after = &rows[last_answer + 1..];
    assert!(
        after.iter().all(|r| r.flags & flags::MISS != 0),
        "every later cycle is a miss"
    );
    // Safe by the third miss (N = 3, so within N + 1 cycles of the last
    // answer), and zero torque from then on to the end.
    let first_safe = after
        .iter()
        .position(|r| r.flags & flags::SAFE != 0)
        .expect("the plant entered its safe state");
    assert!(
        first_safe <= 2,
        "safe only at the {}th miss",
        first_safe + 1
    );
    assert!(after[first_safe..]
        .iter()
        .all(|r| r.flags & flags::SAFE != 0 && r.u == 0.0));
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plant.json")).unwrap())
            .unwrap();
    let w = &rep["watchdog"];
    assert!(w["safe_entries"].as_u64().unwrap() >= 1, "{w}");
    assert!(
        w["safe_cycles"].as_u64().unwrap() >= (after.len() - first_safe) as u64,
        "{w}"
    );
    assert_eq!(rep["safe_torque"], "zero");
}
