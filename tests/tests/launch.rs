//! The launcher library as a supervisor uses it: a loop until stopped, its
//! controller killed and restarted through `RunningLoop`, then stopped.

use std::time::Duration;

use common::msg::flags;
use flexjoint_launch::{Launch, LaunchError, LoopSpec, Role};
use integration_tests::{answered_at_or_after, wait_for_plant_state};

#[test]
fn a_restarted_controller_takes_the_loop_back_and_a_stop_ends_it_cleanly() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-launch-restart-{}", std::process::id());
    let spec = LoopSpec {
        prefix: prefix.clone(),
        until_stopped: true,
        ..LoopSpec::default()
    };
    let mut run = Launch::new(spec).out(dir.path()).start().unwrap();
    let first = run.pid(Role::Controller).unwrap();
    wait_for_plant_state(
        &prefix,
        "answered cycle past 500",
        Duration::from_secs(30),
        answered_at_or_after(500),
    );
    run.kill(Role::Controller).unwrap();
    let safe = wait_for_plant_state(&prefix, "safe cycle", Duration::from_secs(30), |s| {
        s.flags & flags::SAFE != 0
    });
    let second = run.restart(Role::Controller).unwrap();
    assert_ne!(first, second);
    wait_for_plant_state(
        &prefix,
        "a cycle out of the safe state, answered by the new controller",
        Duration::from_secs(60),
        |s| s.seq > safe.seq && s.flags & flags::SAFE == 0,
    );
    // A logger was not asked for: naming it is an error, not a panic.
    assert!(matches!(
        run.kill(Role::Logger),
        Err(LaunchError::NotInRun("logger-proc"))
    ));
    run.stop();
    let mut done = run.wait(&mut |_| {});
    // Stopped as asked: the processes' exit 130 is no failure.
    assert!(
        matches!(done.outcome(), Err(LaunchError::Stopped { .. })),
        "{:?}",
        done.outcome()
    );
    done.write_files();
    let summary = done.summary.as_ref().unwrap();
    assert!(
        summary.plant.watchdog.safe_entries >= 1,
        "{:?}",
        summary.plant.watchdog
    );
    assert!(summary.plant.watchdog.safe_exits >= 1, "the loop resumed");
    // The first controller's end is kept; its log goes on after a marker.
    let controller = done
        .logs
        .iter()
        .find(|l| l.name == "controller-proc")
        .unwrap();
    assert_eq!(controller.earlier.len(), 1);
    assert_eq!(controller.earlier[0].0, "killed by signal 9");
    let log = std::fs::read_to_string(dir.path().join("controller.log")).unwrap();
    assert!(log.contains("--- restarted by the launcher ---"), "{log}");
    assert!(dir.path().join("summary.json").is_file());
}
