//! iceoryx2's own command-line tools see a running loop: `iox2 service list`
//! lists its services, `iox2 service details <prefix>/sensor` shows the
//! sensor service's QoS, payload type and the processes that hold it, and
//! `iox2 service hz <prefix>/sensor` measures its rate. The CLI is
//! `cargo install iceoryx2-cli --version 0.10.0` (`.ci/run` installs it);
//! without it this test fails, saying so.

use integration_tests::{signal, spawn_pair};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};
use std::time::{Duration, Instant};

use common::channel;
use common::msg::SensorSample;
use serde_json::Value;

const RATE_HZ: f64 = 1000.0;

/// `iox2` on PATH or in cargo's bin folder, at the workspace's iceoryx2 version.
fn iox2() -> PathBuf {
    integration_tests::installed_at_0_10("iox2", integration_tests::IOX2_INSTALL)
}

/// `iox2 <args>` with its own folder first on PATH, where `iox2` looks for
/// its subcommands (`iox2-service`).
fn run_iox2(exe: &Path, args: &[&str]) -> Output {
    let dir = exe.parent().unwrap();
    let path = std::env::var_os("PATH").unwrap_or_default();
    let path = std::env::join_paths(
        std::iter::once(dir.to_path_buf()).chain(std::env::split_paths(&path)),
    )
    .unwrap();
    let out = Command::new(exe)
        .args(args)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "iox2 {args:?}: {}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The JSON values `iox2 … -f JSON` printed, one after the other.
fn json_values(out: &Output) -> Vec<Value> {
    serde_json::Deserializer::from_slice(&out.stdout)
        .into_iter::<Value>()
        .collect::<Result<_, _>>()
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

/// The loop under test; stopped (SIGTERM) and reaped however the test ends.
struct Loop(Option<Child>);

impl Loop {
    /// Stops the loop, after checking it was still running.
    fn stop(mut self) -> Output {
        let mut child = self.0.take().unwrap();
        let ended = child.try_wait().unwrap();
        signal(&child, libc::SIGTERM);
        let out = child.wait_with_output().unwrap();
        assert!(
            ended.is_none(),
            "bench pair ended ({ended:?}) before the tools were done: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    }
}

impl Drop for Loop {
    fn drop(&mut self) {
        if let Some(child) = self.0.take() {
            signal(&child, libc::SIGTERM);
            let _ = child.wait_with_output();
        }
    }
}

/// The executables of the live nodes `iox2 service details` lists.
fn live_executables(details: &Value) -> Vec<String> {
    details["nodes"]["details"]
        .as_array()
        .map(|nodes| {
            nodes
                .iter()
                .filter(|n| n["state"] == "Alive")
                .filter_map(|n| n["executable"].as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default()
}

/// `iox2 service details <service>` once the plant and the controller both
/// hold it (they open it at start-up; the loop then runs).
fn details_once_joined(exe: &Path, service: &str) -> Value {
    let give_up = Instant::now() + Duration::from_secs(30);
    loop {
        let out = run_iox2(exe, &["service", "details", "-f", "JSON", service]);
        let values = json_values(&out);
        if let Some(d) = values.into_iter().next() {
            let exes = live_executables(&d);
            if ["plant-proc", "controller-proc"]
                .iter()
                .all(|e| exes.iter().any(|x| x == e))
            {
                return d;
            }
        }
        assert!(
            Instant::now() < give_up,
            "{service}: plant-proc and controller-proc not both in `iox2 service details` after 30 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
#[ignore = "needs iceoryx2-cli 0.10.0 (`iox2`): .ci/run installs it; by hand: cargo install iceoryx2-cli --version 0.10.0"]
fn iox2_lists_details_and_measures_the_running_loop() {
    let _one = integration_tests::one_loop();
    let exe = iox2();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("iox2cli-{}", std::process::id());
    let names = channel::ServiceNames::new(&prefix).unwrap();
    let pair = Loop(Some(spawn_pair(
        dir.path(),
        &["--prefix", &prefix, "--rate", "1000", "--duration", "60"],
    )));

    let sensor = details_once_joined(&exe, names.sensor.as_str());
    assert_eq!(sensor["service_name"], names.sensor.as_str());
    let qos = &sensor["pattern"]["PublishSubscribe"];
    // The loop's own publisher and the link slots the environment asks.
    let slots = channel::link_slots().unwrap();
    assert_eq!(qos["max_publishers"], 1 + slots, "{sensor:#}");
    assert_eq!(
        qos["max_subscribers"],
        channel::MAX_SUBSCRIBERS,
        "{sensor:#}"
    );
    assert_eq!(qos["max_nodes"], channel::MAX_NODES, "{sensor:#}");
    assert_eq!(
        qos["subscriber_max_buffer_size"],
        channel::LOOP_MAX_BUFFER,
        "{sensor:#}"
    );
    let payload = &qos["message_type_details"]["payload"];
    assert_eq!(
        payload["type_name"], "flexjoint::SensorSample",
        "{sensor:#}"
    );
    assert_eq!(payload["size"], std::mem::size_of::<SensorSample>());
    assert_eq!(payload["alignment"], 8);

    // Every publish-subscribe service of the loop is listed.
    let listed: Vec<String> = json_values(&run_iox2(&exe, &["service", "list", "-f", "JSON"]))
        .into_iter()
        .flat_map(|v| v.as_array().cloned().unwrap_or_default())
        .filter_map(|s| s["PublishSubscribe"].as_str().map(str::to_string))
        .collect();
    for service in [
        &names.sensor,
        &names.torque,
        &names.plant_state,
        &names.telemetry,
    ] {
        assert!(
            listed.iter().any(|l| l == service.as_str()),
            "{service} not in `iox2 service list`: {listed:?}"
        );
    }

    // hz runs until killed unless given --timeout (whole seconds); it
    // prints its rolling statistics once a second.
    let hz = run_iox2(
        &exe,
        &[
            "service",
            "hz",
            "-f",
            "JSON",
            "--timeout",
            "3",
            names.sensor.as_str(),
        ],
    );
    let stats = json_values(&hz);
    let last = stats.last().unwrap_or_else(|| {
        panic!(
            "`iox2 service hz` printed nothing: {}",
            String::from_utf8_lossy(&hz.stderr)
        )
    });
    let rate = last["rate_hz"]
        .as_f64()
        .unwrap_or_else(|| panic!("no rate_hz in {last:#}"));
    // A broad factor only: the figure is the VM's, not the test's business.
    assert!(
        rate > RATE_HZ / 5.0 && rate < RATE_HZ * 5.0,
        "hz measured {rate} Hz on a {RATE_HZ} Hz loop: {last:#}"
    );
    assert!(last["window"].as_u64().unwrap() > 0, "{last:#}");

    // The loop ran through all of it (its own exit status is the business
    // of tests/tests/signals.rs).
    let out = pair.stop();
    let err = String::from_utf8_lossy(&out.stderr);
    let summary = common::report::PairSummary::from_json(&out.stdout)
        .unwrap_or_else(|e| panic!("no summary ({e}): {err}"));
    assert!(summary.plant.cycles > 0, "{err}");
}
