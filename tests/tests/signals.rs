//! SIGTERM (what systemd, docker and kill send) on each process of the loop
//! and on the launcher: each ends cleanly with what it recorded written,
//! the peers carry on or end as designed. SIGINT (Ctrl-C) takes the same
//! path (one handler for both, `common::rt::install_stop_handler`); it is
//! exercised by tests/tests/logger.rs and below through `bench pair`.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::msg::flags;
use common::report::{self, ControllerReport, PlantReport};
use integration_tests::{bin, signal};

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} not written: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// controller-proc and plant-proc (for `seconds`) on their own prefix and folders.
fn start_loop(tag: &str, seconds: &str, plant_dir: &Path, controller_dir: &Path) -> (Child, Child) {
    let prefix = format!("test-sig-{tag}-{}", std::process::id());
    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--out"])
        .arg(controller_dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", seconds, "--core", "0"])
        .arg("--out")
        .arg(plant_dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (plant, controller)
}

/// logger-proc on start_loop's prefix for `tag`, writing `csv`.
fn start_logger(tag: &str, csv: &Path) -> Child {
    let prefix = format!("test-sig-{tag}-{}", std::process::id());
    Command::new(bin("logger-proc"))
        .args(["--prefix", &prefix, "--out"])
        .arg(csv)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Returns once start_loop's loop for `tag` has answered past cycle 1000
/// (what the tests' 1.5 s sleep used to hope for).
fn running(tag: &str) {
    let prefix = format!("test-sig-{tag}-{}", std::process::id());
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 1000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(1000),
    );
}

fn code(out: &std::process::Output) -> Option<i32> {
    out.status.code()
}

/// A loop of `seconds` whose plant (or controller) gets SIGTERM once it has
/// answered past cycle 1000: both outputs, and their results folders.
struct Stopped {
    plant: std::process::Output,
    controller: std::process::Output,
    p: tempfile::TempDir,
    c: tempfile::TempDir,
}

fn sigterm_on(who: &str, seconds: &str) -> Stopped {
    let (p, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (plant, controller) = start_loop(who, seconds, p.path(), c.path());
    running(who);
    signal(
        if who == "plant" { &plant } else { &controller },
        libc::SIGTERM,
    );
    Stopped {
        plant: plant.wait_with_output().unwrap(),
        controller: controller.wait_with_output().unwrap(),
        p,
        c,
    }
}

#[test]
fn sigterm_on_the_plant_ends_both_cleanly_with_everything_written() {
    let _one = integration_tests::one_loop();
    let run = sigterm_on("plant", "10");
    let (plant, controller, p, c) = (run.plant, run.controller, run.p, run.c);
    let err = String::from_utf8_lossy(&plant.stderr);
    assert_eq!(code(&plant), Some(130), "{err}");
    assert!(err.contains("cycles at"), "summary printed: {err}");
    let rep: PlantReport = read(&p.path().join("plant.json"));
    assert!(rep.stopped_by_signal);
    assert!(rep.cycles > 500 && rep.cycles < 10_000, "{}", rep.cycles);
    let rows = report::read_plant_csv(&p.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(
        rows.len() as u64,
        rep.cycles,
        "every cycle run is in the record"
    );
    for h in report::PLANT_HISTOGRAMS {
        assert!(p.path().join(format!("{h}.hgrm")).is_file(), "{h}.hgrm");
    }
    // The plant said END on its way out: the controller ends normally.
    assert_eq!(
        code(&controller),
        Some(0),
        "{}",
        String::from_utf8_lossy(&controller.stderr)
    );
    let crep: ControllerReport = read(&c.path().join("controller.json"));
    assert_eq!(crep.end_reason, common::report::EndReason::End);
}

#[test]
fn sigterm_on_the_controller_writes_its_record_and_the_plant_goes_safe() {
    let _one = integration_tests::one_loop();
    let run = sigterm_on("controller", "3");
    let (plant, controller, p, c) = (run.plant, run.controller, run.p, run.c);
    assert_eq!(
        code(&controller),
        Some(130),
        "{}",
        String::from_utf8_lossy(&controller.stderr)
    );
    let crep: ControllerReport = read(&c.path().join("controller.json"));
    assert_eq!(crep.end_reason, common::report::EndReason::Signal);
    assert!(crep.stopped_by_signal);
    let tel = report::read_telemetry_csv(&c.path().join("controller-telemetry.csv")).unwrap();
    assert_eq!(tel.len() as u64, crep.answered);
    assert!(c.path().join("compute.hgrm").is_file());
    // The plant ran its 3 s and ended in its safe state.
    assert!(plant.status.success());
    let rows = report::read_plant_csv(&p.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len(), 3000);
    assert!(rows.last().unwrap().flags & flags::SAFE != 0);
}

#[test]
fn sigterm_on_the_logger_flushes_every_row_it_received() {
    let _one = integration_tests::one_loop();
    let (p, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let l = tempfile::tempdir().unwrap();
    let csv = l.path().join("log.csv");
    let logger = start_logger("logger", &csv);
    let (plant, controller) = start_loop("logger", "3", p.path(), c.path());
    running("logger");
    signal(&logger, libc::SIGTERM);
    let logger = logger.wait_with_output().unwrap();
    assert_eq!(
        code(&logger),
        Some(130),
        "{}",
        String::from_utf8_lossy(&logger.stderr)
    );
    let meta: serde_json::Value = read(&l.path().join("log.csv.json"));
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count() as u64 - 1;
    assert_eq!(meta["rows_written"].as_u64().unwrap(), rows);
    assert!(rows > 100, "{rows}");
    // The loop did not notice.
    assert!(plant.wait_with_output().unwrap().status.success());
    assert!(controller.wait_with_output().unwrap().status.success());
}

#[test]
fn a_logger_signalled_just_before_its_plant_still_logs_the_plants_last_row() {
    // What Ctrl-C on a terminal or a launcher's stop does, with the logger
    // a little ahead: the plant publishes its last row after its loop, so
    // a logger that went at once lost the rows after its signal (and, with
    // both signalled at once, the last row in a few soak runs of 30 s).
    let _one = integration_tests::one_loop();
    let (p, c) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let l = tempfile::tempdir().unwrap();
    let csv = l.path().join("log.csv");
    let logger = start_logger("last", &csv);
    let (plant, controller) = start_loop("last", "20", p.path(), c.path());
    running("last");
    signal(&logger, libc::SIGTERM);
    std::thread::sleep(Duration::from_millis(20));
    signal(&plant, libc::SIGTERM);
    let logger = logger.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&logger.stderr);
    assert_eq!(code(&logger), Some(130), "{err}");
    assert_eq!(code(&plant.wait_with_output().unwrap()), Some(130));
    assert!(controller.wait_with_output().unwrap().status.success());
    let plant_rows = report::read_plant_csv(&p.path().join("plant-trajectory.csv")).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let logged: Vec<_> = text
        .lines()
        .skip(1)
        .map(|line| report::logger_csv::LoggerRow::parse(line).unwrap())
        .collect();
    let last = plant_rows.last().unwrap();
    assert_eq!(
        logged.last().map(|r| (r.seq, r.t_sample_ns)),
        Some((last.seq, last.t_sample_ns)),
        "the logger's last row is the plant's last cycle ({} rows logged of {}): {err}",
        logged.len(),
        plant_rows.len()
    );
    // From its first row (its subscription may catch the loop a few
    // cycles in) to the plant's last, every cycle.
    let first = plant_rows
        .iter()
        .position(|r| r.seq == logged[0].seq)
        .unwrap();
    assert_eq!(logged.len(), plant_rows.len() - first, "{err}");
}

#[test]
fn sigterm_on_bench_pair_stops_the_loop_and_still_prints_the_summary() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-sig-pair-{}", std::process::id());
    let pair = integration_tests::spawn_pair(
        dir.path(),
        &["--logger", "--duration", "20", "--prefix", &prefix],
    );
    // Signal once the loop has answered past the 500 cycles asserted below
    // (bench pair starts the loop only once its logger has subscribed).
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 1000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(1000),
    );
    signal(&pair, libc::SIGTERM);
    let out = pair.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(code(&out), Some(130), "{err}");
    assert!(err.contains("stopped by a signal"), "{err}");
    let s = common::report::PairSummary::from_json(&out.stdout)
        .unwrap_or_else(|e| panic!("no summary ({e}): {err}"));
    let cycles = s.plant.cycles;
    assert!(cycles > 500 && cycles < 20_000, "{cycles}");
    assert_eq!(s.processes["plant-proc"], "exit status 130", "{s:?}");
    // The launcher forwards the signal to each child in turn: the plant
    // stops and sends END, and a peer may read that END before its own
    // signal lands. Either way it ended as its report says.
    let controller_end = s
        .controller
        .as_ref()
        .map(|c| c.end_reason)
        .expect("the controller's report");
    let expected = match controller_end {
        common::report::EndReason::Signal => "exit status 130",
        common::report::EndReason::End => "exit status 0",
        other => panic!("controller ended {other}: {err}"),
    };
    assert_eq!(s.processes["controller-proc"], expected, "{s:?}");
    let logger_end = &s.logger.as_ref().expect("the logger's counts").end_reason;
    let expected = match logger_end.name() {
        "signal" => "exit status 130",
        "end" => "exit status 0",
        other => panic!("logger ended {other}: {err}"),
    };
    assert_eq!(s.processes["logger-proc"], expected, "{s:?}");
    for f in [
        "summary.json",
        "round_trip.hgrm",
        "compute.hgrm",
        "trajectory.csv",
        "logger.csv",
    ] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let rows = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len() as u64, cycles);
}
