//! The 30-second soak (`bench soak --points 1000:30`): the books must
//! balance whatever the machine does — no system allocation in either
//! cycle, resident memory flat, every cycle, miss and sample accounted for.
//! Misses themselves are reported, never asserted (a shared VM stalls).

use integration_tests::bin;
use std::process::Command;

#[test]
fn thirty_seconds_at_1_khz_with_the_logger_balance_the_books() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin("bench"))
        .args([
            "soak",
            "--json",
            "--points",
            "1000:30",
            "--rss-every",
            "2",
            "--out",
        ])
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
    let p = &doc["points"][0];
    for check in p["checks"].as_array().unwrap() {
        assert!(check[1].as_bool().unwrap(), "{}: {p:#}", check[0]);
    }
    assert!(out.status.success(), "{stderr}");
    assert_eq!(p["cycles"], 30_000);
    assert_eq!(p["logger_rows"], 30_000);
    // Memory sampled through the run, not once.
    for name in ["plant-proc", "controller-proc", "logger-proc"] {
        assert!(
            p["rss_kb"][name]["samples"].as_u64().unwrap() >= 10,
            "{name}"
        );
    }
    eprintln!(
        "soak 30 s: {} misses, RSS {}",
        p["deadline_misses"], p["rss_kb"]
    );
}
