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
    let args = ["chaos", "--duration", "56", "--seed", "3"];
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
        duration_s: 56.0,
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
        err.contains("--duration 20: too short for one fault of each of the 14 kinds"),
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

/// The children of `parent` whose command line names `needle`.
fn children_naming(parent: u32, needle: &str) -> Vec<u32> {
    processes_naming(needle, 0)
        .into_iter()
        .filter(|(pid, _)| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            // pid (comm) state ppid ...: comm may hold spaces, not ')'.
            let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
            after.split_whitespace().nth(1) == Some(parent.to_string().as_str())
        })
        .map(|(pid, _)| pid)
        .collect()
}

/// Whether `pid` still runs (a zombie waiting for its parent does not).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
        after.split_whitespace().next() != Some("Z")
    })
}

/// `bench chaos` for 56 s, stopped by `sig` once its loop runs and its
/// first fault (the load, 5.1 s in) has started its helper: the outputs,
/// the folder, the prefix and the helper's pid.
fn stopped_by(sig: libc::c_int) -> (std::process::Output, tempfile::TempDir, String, u32) {
    let dir = tempfile::tempdir().unwrap();
    let child = Command::new(bin("bench"))
        .args(["chaos", "--duration", "56", "--seed", "3", "--out"])
        .arg(dir.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let prefix = format!("chaos-{}", child.id());
    let started = std::time::Instant::now();
    let helper = loop {
        if let Some(&pid) = children_naming(child.id(), "chaos-load").first() {
            break pid;
        }
        assert!(
            started.elapsed() < std::time::Duration::from_secs(30),
            "no load helper 30 s after the start"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let folder = dir.path().display().to_string();
    assert!(
        !processes_naming(&folder, child.id()).is_empty(),
        "the loop runs before the signal"
    );
    integration_tests::signal(&child, sig);
    let out = child.wait_with_output().unwrap();
    (out, dir, prefix, helper)
}

/// Nothing of the run is left: no process names its folder or prefix, and
/// its load helper is gone (given a moment for the kernel to deliver the
/// parent-death signals).
fn nothing_left(folder: &str, prefix: &str, helper: u32) {
    let mut left = Vec::new();
    for _ in 0..50 {
        left = processes_naming(folder, 0);
        left.extend(processes_naming(prefix, 0));
        if left.is_empty() && !alive(helper) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!(
        "left running: {left:?}, the load helper {helper} alive: {}",
        alive(helper)
    );
}

#[test]
fn sigint_or_sigterm_ends_the_storm_with_its_report_and_no_child_left() {
    let _one = one_loop();
    for sig in [libc::SIGINT, libc::SIGTERM] {
        let (out, dir, prefix, helper) = stopped_by(sig);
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
        nothing_left(&dir.path().display().to_string(), &prefix, helper);
    }
}

#[test]
fn a_sigkilled_storm_takes_its_loop_and_helpers_with_it() {
    let _one = one_loop();
    let (out, dir, prefix, helper) = stopped_by(libc::SIGKILL);
    assert_eq!(out.status.code(), None);
    nothing_left(&dir.path().display().to_string(), &prefix, helper);
}
