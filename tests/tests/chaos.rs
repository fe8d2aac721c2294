//! `bench chaos` for about a minute with the built-in load only: its
//! schedule is the seeded one `--dry-run` prints, every fault kind is
//! injected, and its books hold (no violation, no cycle unaccounted).
//! Counts and invariants, never a time.

use std::process::Command;

use integration_tests::{bin, one_loop};

fn schedule_lines(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.trim_start().starts_with('#'))
        .map(|l| l.trim().to_string())
        .collect()
}

#[test]
fn a_seeded_minute_of_chaos_keeps_every_invariant_and_accounts_every_cycle() {
    let _one = one_loop();
    let dir = tempfile::tempdir().unwrap();
    let args = ["chaos", "--duration", "50", "--seed", "3"];
    let dry = Command::new(bin("bench"))
        .args(args)
        .arg("--dry-run")
        .output()
        .unwrap();
    assert!(
        dry.status.success(),
        "{}",
        String::from_utf8_lossy(&dry.stderr)
    );
    let planned = schedule_lines(&String::from_utf8_lossy(&dry.stdout));
    let run = Command::new(bin("bench"))
        .args(args)
        .arg("--out")
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    let out = String::from_utf8_lossy(&run.stdout);
    // The schedule printed before the run is the seeded one.
    assert_eq!(schedule_lines(&err), planned);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("chaos.json")).unwrap())
            .unwrap();
    assert_eq!(doc["schema_version"], 2);
    assert_eq!(
        doc["schedule"]["injections"].as_array().unwrap().len(),
        planned.len()
    );
    // chaos.json reads as the library's report, and its schedule is the
    // one the same options draw.
    let typed: flexjoint_chaos::ChaosReport =
        common::report::document::read(&dir.path().join(flexjoint_chaos::CHAOS_REPORT)).unwrap();
    let options = flexjoint_chaos::ChaosOptions {
        duration_s: 50.0,
        seed: 3,
        ..Default::default()
    };
    assert_eq!(typed.schedule, options.schedule().unwrap());
    assert!(typed
        .done
        .iter()
        .all(|d| d.kind == typed.schedule.injections[d.id].kind));
    // Every invariant holds.
    assert_eq!(doc["violations"], serde_json::json!([]), "{out}");
    assert_eq!(run.status.code(), Some(0), "{out}\n{err}");
    assert_eq!(doc["accounts"]["unaccounted"], 0, "{out}");
    for k in doc["kinds"].as_array().unwrap() {
        assert!(k["injected"].as_u64().unwrap() >= 1, "{k}");
        assert_eq!(k["injected"], k["survived"], "{k}");
    }
    // Each restart's life was read back, and the plant's records hold cycles.
    assert!(
        doc["accounts"]["plant_rows"].as_u64().unwrap() > 10_000,
        "{out}"
    );
    assert!(
        doc["accounts"]["torques_matched"].as_u64().unwrap() > 10_000,
        "{out}"
    );
    assert!(dir.path().join("timeline.png").is_file());
}

#[test]
fn an_unknown_fault_or_a_run_too_short_is_refused_by_name() {
    let o = Command::new(bin("bench"))
        .args(["chaos", "--faults", "plant-kill,disk-full", "--dry-run"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("unknown fault 'disk-full'"), "{err}");
    let o = Command::new(bin("bench"))
        .args(["chaos", "--duration", "20", "--dry-run"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--duration 20: too short for one fault of each of the 12 kinds"),
        "{err}"
    );
}

/// Processes whose command line names `needle` (the run's folder or its
/// prefix), but not `except`.
fn processes_naming(needle: &str, except: u32) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(cmd) = std::fs::read(entry.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&cmd).replace('\0', " ");
        if pid != except && pid != std::process::id() && cmd.contains(needle) {
            found.push((pid, cmd));
        }
    }
    found
}

/// `bench chaos` for 50 s, stopped by `sig` once its loop runs and a
/// fault or two are done.
fn stopped_by(sig: libc::c_int) -> (std::process::Output, tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let child = Command::new(bin("bench"))
        .args(["chaos", "--duration", "50", "--seed", "3", "--out"])
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let prefix = format!("chaos-{}", child.id());
    // Past the first fault (5.4 s: load) and into the second.
    let names = common::channel::ServiceNames::new(&prefix).unwrap();
    integration_tests::wait_for_ports::<common::msg::SensorSample>(
        &names.sensor,
        "the chaos loop's plant",
        std::time::Duration::from_secs(30),
        |publishers, _| publishers >= 1,
    );
    std::thread::sleep(std::time::Duration::from_secs(9));
    let folder = dir.path().display().to_string();
    assert!(
        !processes_naming(&folder, child.id()).is_empty(),
        "the loop runs before the signal"
    );
    integration_tests::signal(&child, sig);
    let out = child.wait_with_output().unwrap();
    (out, dir, prefix)
}

/// Nothing of the run is left: no process names its folder or prefix
/// (given a moment for the kernel to deliver the parent-death signals).
fn nothing_left(folder: &str, prefix: &str) {
    let mut left = Vec::new();
    for _ in 0..50 {
        left = processes_naming(folder, 0);
        left.extend(processes_naming(prefix, 0));
        if left.is_empty() {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("left running: {left:?}");
}

#[test]
fn sigint_or_sigterm_ends_the_storm_with_its_report_and_no_child_left() {
    let _one = one_loop();
    for sig in [libc::SIGINT, libc::SIGTERM] {
        let (out, dir, prefix) = stopped_by(sig);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "signal {sig}: {err}");
        assert!(err.contains("stopped by a signal"), "{err}");
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join("chaos.json")).unwrap())
                .unwrap();
        assert_eq!(doc["stopped_early"], true);
        assert!(
            doc["accounts"]["plant_rows"].as_u64().unwrap() > 1000,
            "{doc}"
        );
        nothing_left(&dir.path().display().to_string(), &prefix);
    }
}

#[test]
fn a_sigkilled_storm_takes_its_loop_and_helpers_with_it() {
    let _one = one_loop();
    let (out, dir, prefix) = stopped_by(libc::SIGKILL);
    assert_eq!(out.status.code(), None);
    nothing_left(&dir.path().display().to_string(), &prefix);
}
