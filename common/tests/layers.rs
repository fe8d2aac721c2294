//! The layers of `common/` as cargo resolves them (`cargo metadata`, not a
//! grep of the sources): the control crate reaches no IPC, CLI or OS crate,
//! and every arrow between the layer crates points down.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

use serde_json::Value;

/// The resolved graph: package name -> names of its normal and build dependencies.
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--manifest-path",
            manifest,
        ])
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: Value = serde_json::from_slice(&out.stdout).expect("cargo metadata prints JSON");
    let name_of: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    let mut g = BTreeMap::new();
    for node in meta["resolve"]["nodes"].as_array().expect("resolve.nodes") {
        let deps = node["deps"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| {
                // kind null is a normal dependency; dev-dependencies do not ship.
                d["dep_kinds"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|k| k["kind"].is_null() || k["kind"] == "build")
            })
            .map(|d| name_of[d["pkg"].as_str().unwrap()].to_string())
            .collect();
        g.insert(name_of[node["id"].as_str().unwrap()].to_string(), deps);
    }
    g
}

/// Every package `from` reaches, itself excluded.
fn reach(g: &BTreeMap<String, BTreeSet<String>>, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo = vec![from.to_string()];
    while let Some(p) = todo.pop() {
        for d in &g[&p] {
            if seen.insert(d.clone()) {
                todo.push(d.clone());
            }
        }
    }
    seen
}

#[test]
fn the_control_crate_reaches_no_ipc_cli_or_os_crate() {
    let g = graph();
    let reached = reach(&g, "flexjoint-control");
    assert!(
        reached.contains("nalgebra"),
        "the graph was read: {reached:?}"
    );
    // Pure, and one run at a time: the populations (threads, sampling,
    // the optimiser) are flexjoint-study's.
    for banned in [
        "iceoryx2",
        "clap",
        "libc",
        "core_affinity",
        "hdrhistogram",
        "rayon",
        "argmin",
        "rand",
    ] {
        assert!(
            !reached.contains(banned),
            "flexjoint-control reaches {banned}: {reached:?}"
        );
    }
}

#[test]
fn the_layer_arrows_point_down() {
    let g = graph();
    let layers = [
        "flexjoint-control",
        "flexjoint-rt",
        "flexjoint-wire",
        "flexjoint-report",
        "flexjoint-runtime",
        "flexjoint-study",
        "common",
    ];
    let direct = |p: &str| -> BTreeSet<&str> {
        layers
            .iter()
            .copied()
            .filter(|l| g[p].contains(*l))
            .collect()
    };
    assert_eq!(direct("flexjoint-control"), BTreeSet::new());
    assert_eq!(direct("flexjoint-rt"), BTreeSet::new());
    assert_eq!(direct("flexjoint-wire"), BTreeSet::from(["flexjoint-rt"]));
    assert_eq!(
        direct("flexjoint-report"),
        BTreeSet::from(["flexjoint-control", "flexjoint-rt", "flexjoint-wire"])
    );
    assert_eq!(
        direct("flexjoint-runtime"),
        BTreeSet::from([
            "flexjoint-control",
            "flexjoint-report",
            "flexjoint-rt",
            "flexjoint-wire"
        ])
    );
    // The populations of offline runs: above the pure core and the
    // documents, beside the loop's runtime, knowing nothing of its IPC.
    assert_eq!(
        direct("flexjoint-study"),
        BTreeSet::from(["flexjoint-control", "flexjoint-report"])
    );
    // rt and wire know nothing of control: the IPC code is control-free too.
    for p in ["flexjoint-rt", "flexjoint-wire"] {
        assert!(
            !reach(&g, p).contains("flexjoint-control"),
            "{p} reaches control"
        );
    }
}

#[test]
fn the_study_s_threads_sampling_and_optimiser_are_not_bench_s() {
    let g = graph();
    assert!(g["bench"].contains("flexjoint-study"), "{:?}", g["bench"]);
    for only_the_study in ["rayon", "argmin", "argmin-math", "rand_distr"] {
        assert!(
            !g["bench"].contains(only_the_study),
            "bench depends on {only_the_study} itself"
        );
        assert!(g["flexjoint-study"].contains(only_the_study));
    }
}

#[test]
fn the_chaos_crate_stands_on_the_launcher_and_nothing_below_stands_on_it() {
    let g = graph();
    let chaos = &g["flexjoint-chaos"];
    for below in ["flexjoint-launch", "common"] {
        assert!(
            chaos.contains(below),
            "flexjoint-chaos on {below}: {chaos:?}"
        );
    }
    assert!(!chaos.contains("bench"), "flexjoint-chaos on bench");
    for lower in [
        "flexjoint-control",
        "flexjoint-rt",
        "flexjoint-wire",
        "flexjoint-report",
        "flexjoint-runtime",
        "common",
        "flexjoint-launch",
    ] {
        assert!(
            !reach(&g, lower).contains("flexjoint-chaos"),
            "{lower} reaches flexjoint-chaos"
        );
    }
}

#[test]
fn bench_stands_on_libraries_only() {
    // The command line parses, calls and renders: randomness, optimisers,
    // threads, the OS, the transport and the histograms are the library
    // crates' (their own tests above say which).
    let g = graph();
    let bench = &g["bench"];
    assert!(
        bench.contains("flexjoint-launch"),
        "the graph was read: {bench:?}"
    );
    for only_a_library in [
        "rand",
        "rand_chacha",
        "rand_distr",
        "argmin",
        "argmin-math",
        "rayon",
        "libc",
        "iceoryx2",
        "hdrhistogram",
    ] {
        assert!(
            !bench.contains(only_a_library),
            "bench depends on {only_a_library} itself: move the code that needs it into a library crate"
        );
    }
}
