//! A second plant, or a second controller, on a prefix that already has one
//! is refused, naming the service and why, instead of two fighting over the
//! loop; the running loop goes on undisturbed.

use integration_tests::bin;
use std::process::{Command, Stdio};
use std::time::Duration;

#[test]
fn a_second_plant_on_the_same_prefix_is_refused() {
    let _one = integration_tests::one_loop();
    let prefix = format!("test-two-plants-{}", std::process::id());
    let first = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            // Long enough for the second to be refused (at once) meanwhile.
            "--wait-for-controller",
            "2",
            "--core",
            "none",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first one holds the sensor service's one publisher slot.
    let names = common::channel::ServiceNames::new(&prefix).unwrap();
    integration_tests::wait_for_ports::<common::msg::SensorSample>(
        &names.sensor,
        "publisher of the first plant",
        Duration::from_secs(10),
        |publishers, _| publishers >= 1,
    );
    let second = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &prefix,
            "--wait-for-controller",
            "1",
            "--core",
            "none",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "another plant already runs on prefix '{prefix}': service '{prefix}/owner/plant' admits one publisher"
        )),
        "{err}"
    );
    // The first one is unharmed: it still waits for its controller, then
    // says so by name.
    let first = first.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&first.stderr);
    assert_eq!(first.status.code(), Some(1), "{err}");
    assert!(err.contains("no controller on prefix"), "{err}");
}

#[test]
fn controller_waits_for_a_plant_and_notices_when_it_goes() {
    let _one = integration_tests::one_loop();
    // No plant at all: a clear error naming the service, after the wait.
    let prefix = format!("test-no-plant-{}", std::process::id());
    let c = Command::new(bin("controller-proc"))
        .args([
            "--prefix",
            &prefix,
            "--wait-for-plant",
            "0.3",
            "--core",
            "none",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&c.stderr);
    assert_eq!(c.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "no plant published on '{prefix}/sensor' within 0.3 s"
        )),
        "{err}"
    );

    // A plant that dies mid-run (SIGKILL: no END sample): the controller
    // ends on its own with "plant-gone" and writes what it recorded.
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-plant-goes-{}", std::process::id());
    let controller = Command::new(bin("controller-proc"))
        .args([
            "--prefix",
            &prefix,
            "--plant-timeout",
            "0.5",
            "--core",
            "none",
            "--out",
        ])
        .arg(dir.path())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "30", "--core", "none"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Killed once the controller has answered well past the 100 asserted below.
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 1000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(1000),
    );
    plant.kill().unwrap();
    plant.wait().unwrap();
    let out = controller.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("ended: plant-gone"), "{err}");
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("controller.json")).unwrap())
            .unwrap();
    assert_eq!(rep["end_reason"], "plant-gone");
    assert!(rep["answered"].as_u64().unwrap() > 100, "{rep}");
}

#[test]
fn a_second_controller_on_a_running_prefix_is_refused_and_the_loop_undisturbed() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let (p_out, c_out) = (dir.path().join("p"), dir.path().join("c"));
    std::fs::create_dir_all(&p_out).unwrap();
    std::fs::create_dir_all(&c_out).unwrap();
    let prefix = format!("test-two-controllers-{}", std::process::id());
    let first = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "none", "--out"])
        .arg(&c_out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "2", "--core", "none"])
        .args(["--blackbox-s", "0", "--out"])
        .arg(&p_out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 200",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(200),
    );
    let second = Command::new(bin("controller-proc"))
        .args([
            "--prefix",
            &prefix,
            "--core",
            "none",
            "--wait-for-plant",
            "1",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "another controller already runs on prefix '{prefix}': service '{prefix}/owner/controller' admits one publisher"
        )),
        "{err}"
    );
    // The running loop ran to its end: every cycle, the controller ended
    // on the plant's END, nobody's publishing failed.
    let plant = plant.wait_with_output().unwrap();
    assert!(
        plant.status.success(),
        "{}",
        String::from_utf8_lossy(&plant.stderr)
    );
    let first = first.wait_with_output().unwrap();
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let rows =
        common::report::read_plant_csv(&p_out.join(common::report::PLANT_TRAJECTORY)).unwrap();
    assert_eq!(rows.len(), 2000);
    let rep: common::report::ControllerReport = serde_json::from_str(
        &std::fs::read_to_string(c_out.join(common::report::CONTROLLER_REPORT)).unwrap(),
    )
    .unwrap();
    assert_eq!(rep.end_reason, common::report::EndReason::End);
    assert_eq!(rep.port_failures, common::report::PortFailures::default());
}
