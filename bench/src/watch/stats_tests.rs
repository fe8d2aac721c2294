use super::*;

const US: u64 = 1_000;
const MS: u64 = 1_000_000;
/// A loop clock that does not start on a whole second.
const T0: u64 = 1_000 * NS_PER_S + 300 * MS;

/// Cycle `seq` of a 1 kHz loop answered after `rt` ns (0: missed).
fn row(seq: u64, rt: u64) -> PlantState {
    let t = T0 + seq * MS;
    PlantState {
        seq,
        t_sample_ns: t,
        t_torque_ns: if rt == 0 { 0 } else { t + rt },
        sim_time: seq as f64 * 1e-3,
        x: [0.0, 0.0, 0.25, 0.0],
        u: 1.5,
        ..Default::default()
    }
}

fn missed(seq: u64, run: u32, cause: Option<MissCause>) -> PlantState {
    PlantState {
        flags: flags::MISS | cause.map_or(0, |c| c.bits()),
        miss_run: run,
        ..row(seq, 0)
    }
}

fn tel(s: &PlantState) -> Telemetry {
    Telemetry {
        seq: s.seq,
        t_recv_ns: s.t_sample_ns + 2 * US,
        t_send_ns: s.t_sample_ns + 5 * US,
        compute_ns: 3 * US,
        yr: 0.2,
        eta: 0.7,
        theta: [1.0, 2.0, 3.0, 4.0],
        ..Default::default()
    }
}

/// Within the 2 significant digits of top's histograms.
fn near(got: Option<u64>, want: u64) -> bool {
    got.is_some_and(|g| (g as f64 - want as f64).abs() <= want as f64 * 1e-2)
}

#[test]
fn the_window_forgets_what_since_join_keeps() {
    let mut st = Stats::new();
    for seq in 0..10_000 {
        // 10 µs for 5 s, then 100 µs; one 1 ms answer in the first second.
        let rt = match seq {
            500 => MS,
            s if s < 5_000 => 10 * US,
            _ => 100 * US,
        };
        st.state(&row(seq, rt));
    }
    let snap = st.snapshot("p", true, 10.0);
    let (w, all) = (
        &snap.latency_ns.window.round_trip,
        &snap.latency_ns.since_join.round_trip,
    );
    assert_eq!(all.count, 10_000);
    assert!(near(all.max, MS), "{all:?}");
    assert!(near(w.max, 100 * US) && near(w.p50, 100 * US), "{w:?}");
    // The window is the last 5 seconds of the loop's clock, the current
    // (partial) one included: fewer than 5000 cycles, more than 4000.
    assert!(w.count > 4_000 && w.count <= 5_000, "{w:?}");
    assert!(near(all.p50, 10 * US) || near(all.p50, 100 * US), "{all:?}");
    assert!(all.p99.unwrap() >= all.p50.unwrap());
    assert!((snap.rate_hz.unwrap() - 1000.0).abs() < 1e-6, "{snap:?}");
    assert!(snap.window_s > 4.0 && snap.window_s <= 5.0, "{snap:?}");
    assert_eq!(snap.latency_ns.round_trip_now, Some(100 * US));
    assert_eq!((snap.first_seq, snap.last_seq), (Some(0), Some(9_999)));
}

#[test]
fn misses_runs_and_causes_add_up() {
    let mut st = Stats::new();
    let causes = [
        Some(MissCause::PlantWokeLate),
        Some(MissCause::NoAnswer),
        Some(MissCause::NoAnswer),
        None,
        Some(MissCause::ComputeLong),
    ];
    let mut seq = 0;
    for (i, run_len) in [1u32, 3, 1].into_iter().enumerate() {
        st.state(&row(seq, 20 * US));
        seq += 1;
        for r in 1..=run_len {
            let k = (seq as usize) % causes.len();
            st.state(&missed(seq, r, causes[k]));
            seq += 1;
        }
        // The last run is in the last second: 2 s after the first ones.
        if i == 1 {
            seq += 2_000;
        }
    }
    let snap = st.snapshot("p", true, 3.0);
    let m = &snap.misses;
    assert_eq!(m.total, 5);
    assert_eq!(m.longest_run, 3);
    assert_eq!(m.current_run, 1);
    assert_eq!(m.last_s, 1, "{m:?}");
    assert_eq!(m.by_cause.values().sum::<u64>(), m.total, "{m:?}");
    assert_eq!(m.by_cause.len(), MissCause::ALL.len() + 1);
    assert_eq!(m.by_cause[UNCLASSIFIED], 1, "{m:?}");
    assert_eq!(m.by_cause["no_answer"], 2, "{m:?}");
    assert_eq!(m.by_cause["compute_long"], 1, "{m:?}");
    assert_eq!(m.by_cause["plant_woke_late"], 1, "{m:?}");
    assert_eq!(snap.lost, 2_000, "the seq gap counts as lost rows");
    // A miss has no round trip.
    assert_eq!(snap.latency_ns.since_join.round_trip.count, 3);
    assert_eq!(snap.latency_ns.round_trip_now, None);
}

#[test]
fn safe_entries_count_transitions_seen_and_steal_counts_seconds() {
    let mut st = Stats::new();
    let safe_at = |seq: u64| (100..110).contains(&seq) || (300..301).contains(&seq) || seq < 5;
    for seq in 0..2_500 {
        let mut s = row(seq, 10 * US);
        if safe_at(seq) {
            s.flags |= flags::SAFE;
        }
        // STEAL on cycles of two seconds (1000.3..1001.3 s and 1002.3 ..).
        if seq % 1_000 < 3 && seq != 1_000 {
            s.flags |= flags::STEAL;
        }
        st.state(&s);
    }
    let snap = st.snapshot("p", true, 2.5);
    // Safe already when top joined (seq 0..5): that entry was not seen.
    assert_eq!(snap.watchdog.safe_entries, 2);
    assert!(!snap.watchdog.safe);
    // seq 0..3 (second 1000), 1001..3 (1001), 2000..3 (1002).
    assert_eq!(snap.steal_seconds, 3);
    let mut s = row(2_500, 0);
    s.flags |= flags::SAFE | flags::MISS;
    st.state(&s);
    assert!(st.snapshot("p", true, 2.5).watchdog.safe);
    assert_eq!(st.snapshot("p", true, 2.5).watchdog.safe_entries, 3);
}

#[test]
fn rows_match_by_seq_whichever_comes_first() {
    let mut st = Stats::new();
    for seq in 0..100 {
        let s = row(seq, 12 * US);
        // Telemetry first for even cycles, as the loop publishes; after
        // the plant-state for odd ones (a later drain).
        if seq % 2 == 0 {
            st.telemetry(&tel(&s));
            st.state(&s);
        } else {
            st.state(&s);
            st.telemetry(&tel(&s));
        }
    }
    // Telemetry for a cycle whose plant-state never comes: not matched.
    st.telemetry(&tel(&row(100, 0)));
    let snap = st.snapshot("p", true, 0.1);
    let all = &snap.latency_ns.since_join;
    assert_eq!(all.plant_to_controller.count, 100);
    assert_eq!(all.compute.count, 100);
    assert_eq!(all.controller_to_plant.count, 100);
    assert!(near(all.plant_to_controller.max, 2 * US));
    assert!(near(all.compute.p50, 3 * US));
    assert!(near(all.controller_to_plant.p99, 7 * US));
    let e = snap.tracking.error.unwrap();
    assert!(
        (e - 0.05).abs() < 1e-12,
        "y = q2 = 0.25 against yr = 0.2: {e}"
    );
    assert!((snap.tracking.rms.unwrap() - 0.05).abs() < 1e-12);
    assert_eq!(
        (snap.eta, snap.theta),
        (Some(0.7), Some([1.0, 2.0, 3.0, 4.0]))
    );
    // One point each 10 ms of loop time.
    assert_eq!(st.trace().count(), 10);
}

#[test]
fn a_cycle_without_telemetry_holds_the_pairs_after_it_back_for_the_window_only() {
    let mut st = Stats::new();
    let compute = |st: &Stats| {
        st.snapshot("p", true, 0.1)
            .latency_ns
            .since_join
            .compute
            .count
    };
    for seq in 0..200 {
        let s = row(seq, 12 * US);
        if seq != 10 {
            st.telemetry(&tel(&s));
        }
        st.state(&s);
        if seq == 10 + JOIN_WINDOW - 1 {
            // Judged at once (round trip), its successors' pairs held back.
            let snap = st.snapshot("p", true, 0.1);
            assert_eq!(snap.latency_ns.since_join.round_trip.count, seq + 1);
            assert_eq!(compute(&st), 10);
        }
    }
    assert_eq!(compute(&st), 199, "every pair but the missed cycle's");
}

#[test]
fn warm_up_is_left_out_and_a_new_loop_starts_the_figures_over() {
    let mut st = Stats::new();
    for seq in 0..50 {
        let mut s = if seq < 20 {
            missed(seq, seq as u32 + 1, None)
        } else {
            row(seq, 10 * US)
        };
        if seq < 20 {
            s.flags |= flags::WARMUP;
        }
        st.state(&s);
    }
    let snap = st.snapshot("p", true, 0.05);
    assert_eq!(snap.cycles, 50);
    assert_eq!(snap.misses.total, 0);
    assert_eq!(snap.misses.longest_run, 0);
    assert_eq!(snap.latency_ns.since_join.round_trip.count, 30);
    // seq back to 0: another loop on the prefix.
    st.state(&row(0, 10 * US));
    let snap = st.snapshot("p", true, 0.05);
    assert_eq!((snap.cycles, snap.restarts, snap.lost), (1, 1, 0));
    assert_eq!(snap.first_seq, Some(0));
}

#[test]
fn a_snapshot_names_every_documented_field_in_json() {
    let mut st = Stats::new();
    st.state(&row(0, 10 * US));
    let json = serde_json::to_value(st.snapshot("pfx", true, 1.0)).unwrap();
    for key in [
        "prefix",
        "loop_seen",
        "collected_s",
        "cycles",
        "first_seq",
        "last_seq",
        "lost",
        "restarts",
        "rate_hz",
        "window_s",
        "warmup",
        "latency_ns",
        "misses",
        "steal_seconds",
        "watchdog",
        "tracking",
        "u",
        "theta",
        "eta",
    ] {
        assert!(json.get(key).is_some(), "no {key} in {json}");
    }
    assert_eq!(json["prefix"], "pfx");
    assert!(json["rate_hz"].is_null(), "one row gives no rate: {json}");
    for leg in [
        "round_trip",
        "plant_to_controller",
        "compute",
        "controller_to_plant",
    ] {
        let w = &json["latency_ns"]["window"][leg];
        for f in ["count", "mean", "p50", "p99", "p999", "max"] {
            assert!(w.get(f).is_some(), "no {f} in {leg:?}: {w}");
        }
    }
}
