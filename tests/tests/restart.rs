//! Restarting a loop on a prefix whose processes were SIGKILLed: what the
//! dead left behind (nodes, ports, services) must not keep a new loop out,
//! neither without any cleanup (the processes clean dead nodes at start-up)
//! nor after `bench clean` by hand. Outcomes only, never timings.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use common::report;
use integration_tests::bin;

/// What these tests check is that the new loop gets in, not its timing: a
/// slow rate and the event wait (a spinning pair shares its cores with
/// whatever else the machine runs, and on a loaded 2-core VM misses most
/// budgets; woken by events it answers nearly every cycle). The event
/// services also leave their sockets and listeners behind when killed.
const RATE: u64 = 250;
const LOOP: [&str; 4] = ["--rate", "250", "--wait", "event"];

fn controller(prefix: &str, out: Option<&Path>) -> Child {
    let mut c = Command::new(bin("controller-proc"));
    c.args(["--prefix", prefix, "--core", "1", "--plant-timeout", "0.3"])
        .args(LOOP);
    if let Some(dir) = out {
        c.arg("--out").arg(dir);
    }
    c.stderr(Stdio::piped()).spawn().unwrap()
}

fn plant(prefix: &str, duration: &str, out: Option<&Path>) -> Child {
    let mut c = Command::new(bin("plant-proc"));
    c.args(["--prefix", prefix, "--duration", duration, "--core", "0"])
        .args(LOOP);
    if let Some(dir) = out {
        c.arg("--out").arg(dir);
    }
    c.stderr(Stdio::piped()).spawn().unwrap()
}

/// Returns once the loop on `prefix` has answered a cycle past 100 (what
/// a 1.5 s sleep used to hope for).
fn running(prefix: &str) {
    integration_tests::wait_for_plant_state(
        prefix,
        "answered cycle past 100",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(100),
    );
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn bench_clean(args: &[&str]) -> (Output, String) {
    let out = Command::new(bin("bench"))
        .arg("clean")
        .args(args)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "{text}{}", stderr(&out));
    (out, text)
}

/// A fresh pair on `prefix` for `seconds`: both end cleanly, every cycle
/// runs and nearly every one is answered.
fn fresh_pair_runs(prefix: &str, seconds: u64) {
    let dir = tempfile::tempdir().unwrap();
    let c = controller(prefix, Some(dir.path()));
    let p = plant(prefix, &seconds.to_string(), Some(dir.path()));
    let p = p.wait_with_output().unwrap();
    assert!(p.status.success(), "new plant: {}", stderr(&p));
    let c = c.wait_with_output().unwrap();
    let err = stderr(&c);
    assert!(c.status.success(), "new controller: {err}");
    assert!(err.contains("ended: end"), "{err}");

    let cycles = (seconds * RATE) as usize;
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len(), cycles);
    assert!(rows.iter().enumerate().all(|(i, r)| r.seq == i as u64));
    let answered = rows.iter().filter(|r| r.t_torque_ns != 0).count();
    assert!(
        answered * 10 >= cycles * 9,
        "only {answered} of {cycles} cycles answered"
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plant.json")).unwrap())
            .unwrap();
    assert_eq!(rep["cycles"].as_u64(), Some(cycles as u64), "{rep}");
    assert!(
        rep["deadline_misses"].as_u64().unwrap() * 10 <= cycles as u64,
        "{}",
        rep["deadline_misses"]
    );
}

#[test]
fn a_new_loop_runs_on_the_prefix_of_a_killed_plant_without_cleanup() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-restart-plant-{}", std::process::id());
    let c = controller(&prefix, None);
    let mut p = plant(&prefix, "30", None);
    running(&prefix);
    p.kill().unwrap(); // SIGKILL: its node, ports and publishers stay behind
    p.wait().unwrap();
    // The controller notices and ends by itself.
    let c = c.wait_with_output().unwrap();
    let err = stderr(&c);
    assert_eq!(c.status.code(), Some(3), "{err}");
    assert!(err.contains("ended: plant-gone"), "{err}");

    // No `bench clean`: the new pair must get the publisher slots of the
    // dead plant and run to the end. (The dead plant stays registered in
    // the services while the old controller lives; iceoryx2 removes it when
    // the controller's node goes, at the latest when the new nodes are
    // created. The next test restarts with the dead nodes still there.)
    fresh_pair_runs(&prefix, 3);
}

#[test]
fn a_new_loop_runs_where_a_killed_loop_left_everything_behind() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-restart-both-{}", std::process::id());
    let mut c = controller(&prefix, None);
    let mut p = plant(&prefix, "30", None);
    running(&prefix);
    c.kill().unwrap();
    p.kill().unwrap();
    c.wait().unwrap();
    p.wait().unwrap();
    // Nobody ended cleanly: both dead nodes hold the prefix's services
    // (and their publisher slots).
    let (_, dry) = bench_clean(&["--prefix", &prefix, "--dry-run"]);
    for pid in [p.id(), c.id()] {
        assert!(
            dry.lines()
                .any(|l| l.starts_with("would remove dead node")
                    && l.contains(&format!("pid {pid},"))),
            "the dead pid {pid} is not there:\n{dry}"
        );
    }
    // No cleanup by hand.
    fresh_pair_runs(&prefix, 3);
    let (_, after) = bench_clean(&["--prefix", &prefix, "--dry-run"]);
    assert!(
        !after
            .lines()
            .any(|l| l.contains(&format!("service {prefix}/"))),
        "{after}"
    );
}

#[test]
fn bench_clean_removes_a_killed_loops_nodes_and_a_fresh_pair_runs() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-restart-clean-{}", std::process::id());
    let mut c = controller(&prefix, None);
    let mut p = plant(&prefix, "30", None);
    running(&prefix);

    // While the loop runs, nothing of it is removed: every service is left
    // with its live owners named by pid.
    let (_, live) = bench_clean(&["--prefix", &prefix]);
    assert!(
        !live
            .lines()
            .any(|l| l.starts_with("removed") && l.contains(&prefix)),
        "{live}"
    );
    for (who, pid) in [("plant", p.id()), ("controller", c.id())] {
        assert!(
            live.lines().any(
                |l| l.starts_with(&format!("left     service {prefix}/torque"))
                    && l.contains("live node")
                    && l.contains(&format!("pid {pid},"))
                    && l.contains(&format!("node '{who}'"))
            ),
            "{who} (pid {pid}) not listed as a live user of {prefix}/torque:\n{live}"
        );
    }

    c.kill().unwrap();
    p.kill().unwrap();
    c.wait().unwrap();
    p.wait().unwrap();

    // Dry run: both dead nodes listed, nothing removed.
    let (_, dry) = bench_clean(&["--prefix", &prefix, "--dry-run"]);
    let (_, cleaned) = bench_clean(&["--prefix", &prefix]);
    for (text, verb) in [(&dry, "would remove"), (&cleaned, "removed ")] {
        for (who, pid) in [("plant", p.id()), ("controller", c.id())] {
            assert!(
                text.lines()
                    .any(|l| l.starts_with(&format!("{verb} dead node"))
                        && l.contains(&format!("pid {pid},"))
                        && l.contains(&format!("node '{who}'"))
                        && l.contains(&format!("{prefix}/torque"))),
                "the dead {who} (pid {pid}) is not reported as '{verb}':\n{text}"
            );
        }
        for svc in [
            "sensor",
            "torque",
            "plant-state",
            "telemetry",
            "sensor-event",
            "torque-event",
        ] {
            assert!(
                text.lines()
                    .any(|l| l.starts_with(&format!("{verb} service {prefix}/{svc} "))),
                "{prefix}/{svc} not reported as '{verb}':\n{text}"
            );
        }
        assert!(
            !text.lines().any(|l| l.contains("live node")),
            "a live node after the kill:\n{text}"
        );
    }

    // A second clean finds nothing of the prefix.
    let (_, again) = bench_clean(&["--prefix", &prefix]);
    assert!(
        !again
            .lines()
            .any(|l| l.starts_with("removed") || l.contains(&format!("service {prefix}/"))),
        "{again}"
    );
    assert!(
        again.contains(&format!(
            "prefix '{prefix}': removed 0 dead node(s) and 0 service(s); 0 service(s) in use"
        )),
        "{again}"
    );

    fresh_pair_runs(&prefix, 2);
}
