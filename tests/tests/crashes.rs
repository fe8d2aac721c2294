//! SIGKILL under `bench pair`: a peer that crashes is reported by name and
//! signal, what was recorded up to then is still summarised; a logger that
//! crashes does not disturb the loop; a launcher that is killed leaves its
//! children to end the run on their own and write their results.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::msg::flags;
use common::report::{self, EndReason, PairSummary};
use integration_tests::bin;

/// The pid of the running `name` that writes into `dir` (its `--out`: the
/// loop processes take the rest from `dir/spec.toml`).
fn pid_of(name: &str, dir: &Path) -> Option<i32> {
    for entry in std::fs::read_dir("/proc").ok()?.flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        let is_it = args.first().is_some_and(|a| a.ends_with(name))
            && args
                .windows(2)
                .any(|w| w[0] == "--out" && Path::new(&w[1]).starts_with(dir));
        if is_it {
            return Some(pid);
        }
    }
    None
}

fn kill(pid: i32) {
    // SAFETY: kill(2) on a process this test started (through bench pair).
    assert_eq!(unsafe { libc::kill(pid, libc::SIGKILL) }, 0);
}

/// `bench pair` for `seconds` on its own prefix, once its loop has answered
/// past cycle 1000.
fn pair_running(tag: &str, seconds: &str, dir: &Path, logger: bool) -> Child {
    let prefix = format!("test-crash-{tag}-{}", std::process::id());
    let mut cmd = Command::new(bin("bench"));
    cmd.args(["pair", "--json", "--duration", seconds, "--prefix", &prefix])
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if logger {
        cmd.arg("--logger");
    }
    let child = cmd.spawn().unwrap();
    let started = Instant::now();
    while !std::fs::read_to_string(dir.join("plant.log")).is_ok_and(|t| t.contains("pin")) {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the plant never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 1000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(1000),
    );
    child
}

#[test]
fn a_controller_killed_under_bench_pair_is_named_and_the_run_still_summarised() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let pair = pair_running("controller", "3", dir.path(), false);
    kill(pid_of("controller-proc", dir.path()).expect("controller-proc runs"));
    let out = pair.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("controller-proc ended with killed by signal 9"),
        "{err}"
    );
    let s =
        PairSummary::from_json(&out.stdout).unwrap_or_else(|e| panic!("no summary ({e}): {err}"));
    assert_eq!(s.processes["controller-proc"], "killed by signal 9");
    assert_eq!(s.processes["plant-proc"], "exit status 0");
    assert_eq!(s.plant.cycles, 3000, "the plant ran its whole schedule");
    assert!(s.plant.watchdog.safe_entries >= 1);
    // Its report is not there: what it would have said is none, not zero.
    assert_eq!(
        (
            s.controller.as_ref().map(|c| c.end_reason),
            s.controller.as_ref().map(|c| c.answered)
        ),
        (None, None)
    );
    assert!(s.controller.as_ref().map(|c| c.cpu).is_none() && s.allocations().controller.is_none());
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert!(
        rows.last().unwrap().flags & flags::SAFE != 0,
        "safe to the end"
    );
}

#[test]
fn a_logger_killed_under_bench_pair_does_not_disturb_the_loop() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let pair = pair_running("logger", "3", dir.path(), true);
    // Killed once it has flushed rows (it flushes every second of its own
    // clock): what it had written must stay. Waiting for the rows, not for
    // a time, holds on a loaded machine too.
    let csv = dir.path().join("logger.csv");
    let started = Instant::now();
    while !std::fs::read_to_string(&csv).is_ok_and(|t| t.lines().count() > 1) {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the logger flushed no row within 30 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    kill(pid_of("logger-proc", dir.path()).expect("logger-proc runs"));
    let out = pair.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("logger-proc ended with killed by signal 9"),
        "{err}"
    );
    let s =
        PairSummary::from_json(&out.stdout).unwrap_or_else(|e| panic!("no summary ({e}): {err}"));
    // The loop itself ended normally, every cycle run; the logger's CSV
    // holds what it had flushed (it flushes every second).
    assert_eq!(s.processes["plant-proc"], "exit status 0");
    assert_eq!(s.processes["controller-proc"], "exit status 0");
    assert_eq!(
        s.controller.as_ref().map(|c| c.end_reason),
        Some(EndReason::End)
    );
    assert_eq!(s.plant.cycles, 3000);
    let logged = std::fs::read_to_string(dir.path().join("logger.csv")).unwrap();
    assert!(
        logged.lines().count() > 1,
        "the logger had flushed rows before it died"
    );
}

#[test]
fn a_killed_launcher_leaves_its_children_to_finish_and_write_their_results() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let pair = pair_running("launcher", "3", dir.path(), false);
    let plant = pid_of("plant-proc", dir.path()).expect("plant-proc runs");
    kill(pair.id() as i32);
    let out = pair.wait_with_output().unwrap();
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&out.status),
        Some(9)
    );
    // The children are not ours to wait for: watch the plant's pid go.
    let started = Instant::now();
    while Path::new(&format!("/proc/{plant}")).exists() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "plant-proc never ended"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let rep: report::PlantReport =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("plant.json")).unwrap())
            .unwrap();
    assert_eq!(rep.cycles, 3000, "the plant ran its schedule to the end");
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len(), 3000);
    let started = Instant::now();
    while pid_of("controller-proc", dir.path()).is_some() {
        assert!(
            started.elapsed() < Duration::from_secs(10),
            "controller-proc left running"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(dir.path().join("controller.json").is_file());
}
