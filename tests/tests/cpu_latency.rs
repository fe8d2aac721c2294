//! The CPU wake-up latency request (`--cpu-latency`): held while a loop
//! process runs, gone after it ends however it ends, untouched with `off`.
//! `/dev/cpu_dma_latency` reads back the request in force (the smallest
//! any process holds), so each test compares with the value read before.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::rt::cpu_latency_in_force;
use integration_tests::{bin, signal};

fn in_force() -> i32 {
    cpu_latency_in_force().unwrap_or_else(|e| {
        panic!("this test needs a readable /dev/cpu_dma_latency (PM QoS, root): {e}")
    })
}

/// controller-proc alone on a prefix of its own: it sets up (and holds the
/// request) and then waits for a plant that never comes. Returns once it
/// has printed its `cpu latency` step, with that line.
fn waiting_controller(tag: &str, extra: &[&str]) -> (Child, String) {
    let prefix = format!("test-pmqos-{tag}-{}", std::process::id());
    let mut child = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix])
        .args(["--core", "none", "--wait-for-plant", "20"])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let step = lines
        .by_ref()
        .map_while(Result::ok)
        .find(|l| l.contains("cpu latency"))
        .expect("controller-proc reports its cpu latency step");
    // Keep draining, so that the child never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    (child, step)
}

#[test]
#[ignore = "needs root: reads the request in force from /dev/cpu_dma_latency (.ci/run runs it)"]
fn the_request_is_held_while_running_and_released_by_sigterm_and_sigkill() {
    let _one = integration_tests::one_loop();
    let before = in_force();
    assert_ne!(
        before, 0,
        "another process holds a 0 µs request: nothing to compare"
    );
    for (sig, code) in [(libc::SIGTERM, Some(130)), (libc::SIGKILL, None)] {
        let (mut c, step) = waiting_controller("held", &[]);
        assert!(
            step.contains("[ok  ]") && step.contains("holding a 0 µs"),
            "{step}"
        );
        assert_eq!(in_force(), 0, "held while the process lives");
        signal(&c, sig);
        let status = c.wait().unwrap();
        assert_eq!(status.code(), code, "{status:?}");
        assert_eq!(in_force(), before, "released after signal {sig}");
    }
}

#[test]
#[ignore = "needs root: reads the request in force from /dev/cpu_dma_latency (.ci/run runs it)"]
fn a_weaker_request_is_held_as_asked_and_off_holds_none() {
    let _one = integration_tests::one_loop();
    let before = in_force();
    let (mut c, step) = waiting_controller("weak", &["--cpu-latency", "7"]);
    assert!(step.contains("holding a 7 µs"), "{step}");
    assert_eq!(in_force(), before.min(7));
    c.kill().unwrap();
    c.wait().unwrap();
    let (mut c, step) = waiting_controller("off", &["--cpu-latency", "off"]);
    assert!(step.contains("no PM QoS request"), "{step}");
    assert_eq!(in_force(), before, "off leaves the CPUs alone");
    c.kill().unwrap();
    c.wait().unwrap();
}

#[test]
#[ignore = "needs root: reads the request in force from /dev/cpu_dma_latency (.ci/run runs it)"]
fn a_whole_loop_holds_it_and_ends_with_it_released() {
    let _one = integration_tests::one_loop();
    let before = in_force();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-pmqos-loop-{}", std::process::id());
    let mut pair =
        integration_tests::spawn_pair(dir.path(), &["--duration", "3", "--prefix", &prefix]);
    // Sampled from outside while the loop runs: 0 at some point.
    let started = Instant::now();
    let mut seen = Vec::new();
    while started.elapsed() < Duration::from_secs(3) && pair.try_wait().unwrap().is_none() {
        seen.push(in_force());
        std::thread::sleep(Duration::from_millis(100));
    }
    let out = pair.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(seen.contains(&0), "never held while running: {seen:?}");
    assert_eq!(in_force(), before, "released at the end");
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for who in ["plant", "controller"] {
        let steps = summary[who]["rt"].as_array().unwrap();
        assert!(
            steps
                .iter()
                .any(|s| s["step"] == "cpu latency" && s["ok"] == true),
            "{who}: {steps:?}"
        );
    }
}

#[test]
fn a_bad_value_is_refused_by_name() {
    for prog in ["plant-proc", "controller-proc"] {
        for bad in ["-5", "on", "2.5"] {
            let out = Command::new(bin(prog))
                .args(["--cpu-latency", bad])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{prog} {bad}: {err}");
            assert!(err.contains(&format!("'{bad}'")), "{prog} {bad}: {err}");
        }
    }
}
