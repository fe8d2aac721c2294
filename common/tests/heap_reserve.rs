//! `reserve_heap`: once the heap is reserved, a burst that allocates and
//! frees megabytes (a logger draining a stall's backlog) reuses resident
//! pages, and the process's private resident size does not move.

use std::collections::BTreeMap;

/// RssAnon of this process (kB).
fn private_resident_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("RssAnon:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

fn burst(entries: u64) -> u64 {
    let rows: BTreeMap<u64, [f64; 12]> = (0..entries).map(|k| (k, [k as f64; 12])).collect();
    let blob = vec![7u8; 1 << 20];
    std::hint::black_box(&blob);
    rows.values().map(|r| r[0] as u64).sum()
}

#[test]
#[cfg(target_env = "gnu")]
fn a_burst_within_the_reserve_leaves_the_resident_size_where_it_was() {
    // One test in this binary: mallopt is process-wide.
    const RESERVE: usize = 16 << 20;
    let before = private_resident_kb();
    let step = common::rt::reserve_heap(RESERVE);
    assert!(step.ok, "{step}");
    let reserved = private_resident_kb();
    assert!(
        reserved - before >= (RESERVE as u64 / 1024) * 9 / 10,
        "the reserve is resident: {before} kB, then {reserved} kB"
    );
    // About 3 MB of tree nodes and a 1 MiB block, three times, each larger.
    for entries in [10_000u64, 20_000, 30_000] {
        assert_eq!(burst(entries), entries * (entries - 1) / 2);
    }
    let after = private_resident_kb();
    assert!(
        after <= reserved + 64,
        "bursts moved the resident size: {reserved} kB reserved, {after} kB after"
    );
}
