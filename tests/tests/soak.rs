//! A 12-second soak (`bench soak --points 1000:12`; docs/soak.json's are
//! 600 s at 1 kHz and 60 s at 10 kHz): the chaos audit of
//! an undisturbed run must pass whatever the machine does — no system
//! allocation in either cycle, resources flat, every cycle, miss and
//! sample accounted for, a logged row per cycle. Misses themselves are
//! reported, never asserted (a shared VM stalls).

use integration_tests::bin;
use std::process::Command;

#[test]
fn twelve_seconds_at_1_khz_with_the_logger_keep_every_promise_of_the_audit() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin("bench"))
        .args(["soak", "--json", "--points", "1000:12", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("no soak.json on stdout ({e}): {stderr}"));
    // What it printed is its soak.json, and both read as the type.
    let typed: bench::commands::soak::Soak =
        common::report::document::read(&dir.path().join("soak.json")).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), doc);
    let p = &typed.points[0];
    for (check, ok) in &p.checks {
        assert!(ok, "{check}: {:#}", doc["points"][0]);
    }
    assert!(out.status.success(), "{stderr}");
    // The audit's own promises are the checks, each by its sentence.
    for i in flexjoint_chaos::soak::quiet_invariants(typed.rss_slack_kb) {
        assert!(p.checks.iter().any(|(c, _)| *c == i.to_string()), "{i}");
    }
    assert_eq!(p.violations, vec![]);
    // 12 s at 1 kHz, stopped after the schedule's end: every cycle is in
    // the record, and logged.
    let cycles = p.cycles.unwrap();

    let a = &p.accounts;
    assert_eq!(a.plant_rows + a.plant_ring_dropped, cycles);
    // Logged, or run after the logger was signalled to stop (a cycle the
    // plant's ring dropped may be logged all the same).
    let seen = a.logged + a.no_logger;
    assert!(
        (a.plant_rows..=a.plant_rows + a.plant_ring_dropped).contains(&seen),
        "{a:?}"
    );
    assert_eq!(a.unaccounted, 0);
    // One life each, sampled through the run, not once.
    for name in ["plant-proc", "controller-proc", "logger-proc"] {
        let lives: Vec<_> = p.lives.iter().filter(|l| l.process == name).collect();
        assert_eq!(lives.len(), 1, "{name}: {lives:?}");
        assert!(lives[0].samples >= 10, "{name}: {lives:?}");
    }
    eprintln!(
        "soak 12 s: {:?} misses, lives {:#?}",
        p.deadline_misses, p.lives
    );
}
