//! Faults that really happen: the controller process killed mid-run.

use std::process::{Command, Stdio};
use std::time::Duration;

use common::msg::flags;
use common::report;
use integration_tests::{
    answered_at_or_after, bin, kill_the_controller_mid_run, safe_to_the_end_after_the_last_answer,
    signal, wait_for_plant_state, KilledController,
};

#[test]
fn a_killed_controller_puts_the_plant_in_its_safe_state_within_n_plus_1_cycles() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-kill-controller-{}", std::process::id());
    let KilledController {
        rows,
        report: rep,
        stderr: err,
    } = kill_the_controller_mid_run(&prefix, &[]);
    // Every later cycle a miss, safe by the third (N = 3, so within N + 1
    // cycles of the last answer), and zero torque from then on to the end.
    let (after, first_safe) = safe_to_the_end_after_the_last_answer(&rows, 3);
    assert!(rows.len() - after.len() > 1000, "answered past 1000");
    assert!(after[first_safe..].iter().all(|r| r.u == 0.0));
    let w = &rep["watchdog"];
    assert!(w["safe_entries"].as_u64().unwrap() >= 1, "{w}");
    assert!(
        w["safe_cycles"].as_u64().unwrap() >= (after.len() - first_safe) as u64,
        "{w}"
    );
    assert_eq!(rep["safe_torque"], "zero");
    // Run alone, the plant still says so at its end, with its report's counts.
    let said = format!(
        "plant-proc: safe state (zero torque) entered {} times after 3 misses in a row (first at seq {}), {} cycles in it",
        w["safe_entries"], w["first_safe_seq"], w["safe_cycles"]
    );
    assert!(err.contains(&said), "{said}\n{err}");
    assert!(
        err.contains("plant-proc: torque answers refused: 0 NaN, 0 infinite"),
        "{err}"
    );
}

#[test]
fn a_new_controller_on_the_same_prefix_rejoins_after_a_kill() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-rejoin-{}", std::process::id());
    let controller = || {
        Command::new(bin("controller-proc"))
            .args(["--prefix", &prefix, "--core", "1"])
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let mut first = controller();
    // Until stopped: each step below waits for what it needs, however long
    // a loaded machine takes, instead of racing a fixed run length.
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "0", "--core", "0"])
        .args(["--out", dir.path().to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_plant_state(
        &prefix,
        "answered cycle past 500",
        Duration::from_secs(30),
        answered_at_or_after(500),
    );
    first.kill().unwrap();
    first.wait().unwrap();
    // The new controller comes once the plant has gone safe without one.
    let safe = wait_for_plant_state(&prefix, "safe cycle", Duration::from_secs(30), |s| {
        s.flags & flags::SAFE != 0
    });
    // No manual cleanup: the new controller removes what the dead one left.
    let second = controller();
    wait_for_plant_state(
        &prefix,
        "a cycle out of the safe state, answered by the new controller",
        Duration::from_secs(60),
        |s| s.seq > safe.seq && s.flags & flags::SAFE == 0,
    );
    signal(&plant, libc::SIGINT);
    let plant = plant.wait_with_output().unwrap();
    let perr = String::from_utf8_lossy(&plant.stderr);
    assert_eq!(plant.status.code(), Some(130), "stopped by SIGINT: {perr}");
    let second = second.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(second.status.success(), "{err}");
    assert!(err.contains("ended: end"), "{err}");

    let w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plant.json")).unwrap())
            .unwrap();
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(Some(rows.len() as u64), w["cycles"].as_u64(), "{w}");
    // Answers came from two controllers, one after the other (by their
    // torque publisher), and the second one's ended the safe state.
    assert_eq!(w["controller_episodes"], 2, "{w}");
    let w = &w["watchdog"];
    assert!(w["safe_entries"].as_u64().unwrap() >= 1, "{w}");
    assert!(
        w["safe_exits"].as_u64().unwrap() >= 1,
        "the loop resumed: {w}"
    );
    let first_safe = w["first_safe_seq"].as_u64().unwrap() as usize;
    assert!(
        rows[first_safe..]
            .iter()
            .any(|r| r.flags & flags::SAFE == 0),
        "a cycle after the safe state was not safe"
    );
}
