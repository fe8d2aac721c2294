//! The suite runs the workspace's binaries from `target/<profile>/`, and
//! the README's test command (`cargo test --workspace --release`) builds
//! a package's binaries only when that package has an integration test of
//! its own: cargo builds them for its own tests, not for another crate's.
//! Lose the last test under a package's `tests/` and its binary is no
//! longer built (a fresh clone's suite then fails on "missing") or, worse,
//! no longer rebuilt (an old binary is tested). This keeps that from
//! happening silently.

use std::process::Command;

use serde_json::Value;

/// (package, its binaries, its integration tests) for every workspace
/// package with a binary, from `cargo metadata`.
fn packages_with_binaries() -> Vec<(String, Vec<String>, Vec<String>)> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = integration_tests::workspace().join("Cargo.toml");
    let out = Command::new(cargo)
        .args(["metadata", "--no-deps", "--format-version", "1"])
        .arg("--manifest-path")
        .arg(&manifest)
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let names = |p: &Value, kind: &str| -> Vec<String> {
        p["targets"]
            .as_array()
            .expect("targets")
            .iter()
            .filter(|t| t["kind"].as_array().unwrap().iter().any(|k| k == kind))
            .map(|t| t["name"].as_str().unwrap().to_string())
            .collect()
    };
    meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| {
            let name = p["name"].as_str().unwrap().to_string();
            (name, names(p, "bin"), names(p, "test"))
        })
        .filter(|(_, bins, _)| !bins.is_empty())
        .collect()
}

#[test]
fn every_package_with_a_binary_has_an_integration_test_so_the_test_command_builds_it() {
    let packages = packages_with_binaries();
    // The loop's three processes and bench at least: a metadata reading
    // that found none would pass the check below on nothing.
    let bins: Vec<&str> = packages
        .iter()
        .flat_map(|(_, b, _)| b.iter().map(String::as_str))
        .collect();
    for needed in ["plant-proc", "controller-proc", "logger-proc", "bench"] {
        assert!(bins.contains(&needed), "{needed} not among {bins:?}");
    }
    let untested: Vec<String> = packages
        .iter()
        .filter(|(_, _, tests)| tests.is_empty())
        .map(|(p, bins, _)| format!("{p} (binaries {bins:?})"))
        .collect();
    assert!(
        untested.is_empty(),
        "no integration test under tests/, so `cargo test --workspace` does not build their binaries: {untested:?}"
    );
}

#[test]
fn every_binary_of_the_workspace_is_there_for_the_suite() {
    for (_, bins, _) in packages_with_binaries() {
        for b in bins {
            // bin() fails naming the path when it is not a file.
            integration_tests::bin(&b);
        }
    }
}
