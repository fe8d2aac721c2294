//! `bench chaos` for about a minute with the built-in load only: its
//! schedule is the seeded one `--dry-run` prints, every fault kind is
//! injected, and its books hold (no violation, no cycle unaccounted).
//! Counts and invariants, never a time.

use std::process::Command;

use integration_tests::bin;

fn schedule_lines(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.trim_start().starts_with('#'))
        .map(|l| l.trim().to_string())
        .collect()
}

#[test]
fn a_seeded_minute_of_chaos_keeps_every_invariant_and_accounts_every_cycle() {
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
    assert_eq!(run.status.code(), Some(0), "{out}\n{err}");
    // The schedule printed before the run is the seeded one.
    assert_eq!(schedule_lines(&err), planned);
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("chaos.json")).unwrap())
            .unwrap();
    assert_eq!(doc["schema_version"], 1);
    assert_eq!(
        doc["schedule"]["injections"].as_array().unwrap().len(),
        planned.len()
    );
    assert_eq!(doc["violations"].as_array().unwrap().len(), 0, "{out}");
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
