//! The snapshot as one line of text: `bench top` with no terminal (one a
//! second, as cyclictest prints) and `bench pair`'s live status.

use crate::watch::stats::Snapshot;

/// ns as µs with one decimal, `-` when there is no figure.
pub fn us(ns: Option<u64>) -> String {
    ns.map_or_else(|| "-".into(), |v| format!("{:.1}", v as f64 / 1e3))
}

/// A float in the short scientific form of the tables, `-` for none.
pub fn sci(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() && (v == 0.0 || (1e-2..1e4).contains(&v.abs())) => {
            format!("{v:.3}")
        }
        Some(v) => format!("{v:.2e}"),
        None => "-".into(),
    }
}

/// `bench top`'s line when stdout is no terminal, e.g.
/// `flexjoint: seq 12000 rate 1000.0 Hz round trip p50 1.9 p99 85.5 p99.9 280.8 max 402.2 us misses 3 last_s 0 run 2 causes no_answer=3 safe no entries 0 steal_s 0 e -1.23e-03 eta 0.500`.
pub fn line(s: &Snapshot) -> String {
    if s.last_seq.is_none() {
        let why = if s.loop_seen {
            "a plant publishes, no cycle seen yet"
        } else {
            "no loop (waiting for a plant to publish plant-state)"
        };
        return format!("{}: {why}", s.prefix);
    }
    let rt = &s.latency_ns.window.round_trip;
    let m = &s.misses;
    let causes: Vec<String> = m
        .by_cause
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(c, n)| format!("{c}={n}"))
        .collect();
    format!(
        "{}: {}seq {} rate {} Hz round trip p50 {} p99 {} p99.9 {} max {} us misses {} last_s {} run {} causes {} safe {} entries {} steal_s {} e {} eta {}",
        s.prefix,
        if s.loop_seen { "" } else { "(loop gone) " },
        s.last_seq.unwrap_or(0),
        s.rate_hz.map_or_else(|| "-".into(), |r| format!("{r:.1}")),
        us(rt.p50),
        us(rt.p99),
        us(rt.p999),
        us(rt.max),
        m.total,
        m.last_s,
        m.longest_run,
        if causes.is_empty() { "-".into() } else { causes.join(",") },
        if s.watchdog.safe { "yes" } else { "no" },
        s.watchdog.safe_entries,
        s.steal_seconds,
        sci(s.tracking.error),
        sci(s.eta),
    )
}

/// `bench pair`'s status while the loop runs: cycles, round trip now, mean
/// and max since the start, misses.
pub fn pair_status(s: &Snapshot) -> String {
    let rt = &s.latency_ns.since_join.round_trip;
    format!(
        "{} cycles | round trip now {} avg {} max {} µs | misses {}",
        s.last_seq.map_or(0, |q| q + 1),
        us(s.latency_ns.round_trip_now),
        rt.mean
            .map_or_else(|| "-".into(), |m| format!("{:.1}", m / 1e3)),
        us(rt.max),
        s.misses.total,
    )
}
