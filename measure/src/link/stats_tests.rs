use super::*;

const US: u64 = 1_000;
const MS: u64 = 1_000_000;
/// A loop clock that does not start at 0.
const T0: u64 = 5_000 * MS + 123;

fn sensor(seq: u64) -> SensorSample {
    SensorSample {
        seq,
        t_sample_ns: T0 + seq * MS,
        ..Default::default()
    }
}

/// Within the 3 significant digits of the histogram.
fn near(got: u64, want: u64) -> bool {
    (got as f64 - want as f64).abs() <= want as f64 * 1e-3
}

#[test]
fn a_steady_stream_gives_its_delays_rate_and_bytes() {
    let mut link = Link::new();
    // 1 kHz for 1 s; every 50th sample 2 ms late, the others 50 µs.
    for seq in 0..1_000 {
        let delay = if seq % 50 == 49 { 2 * MS } else { 50 * US };
        link.sensor(&sensor(seq), T0 + seq * MS + delay);
    }
    let f = link.sensor.figures();
    assert_eq!(
        (f.received, f.lost, f.out_of_order, f.clock_behind),
        (1_000, 0, 0, 0)
    );
    assert_eq!(
        (f.first_seq, f.last_seq, f.lost_pct),
        (Some(0), Some(999), 0.0)
    );
    let d = f.delay_ns.expect("delays recorded");
    assert!(near(d.p50, 50 * US), "p50 {}", d.p50);
    assert!(
        near(d.p99, 2 * MS),
        "p99 {}: 2 % of the samples are 2 ms late",
        d.p99
    );
    assert!(near(d.max, 2 * MS), "max {}", d.max);
    assert_eq!(d.count, 1_000);
    // 999 intervals over 999 ms + (2 ms - 50 µs) of the last sample's delay.
    let rate = f.rate_hz.expect("a rate");
    let want = 999.0 / (0.999 + 0.00195);
    assert!((rate - want).abs() < 1e-6, "rate {rate}, want {want}");
    let bytes = f.bytes_per_s.expect("bytes/s");
    assert!((bytes - rate * std::mem::size_of::<SensorSample>() as f64).abs() < 1e-6);
    assert_eq!(f.payload_bytes, 40);
}

#[test]
fn seq_gaps_count_as_lost_and_old_seqs_as_out_of_order() {
    let mut a = Arrivals::new(80);
    // Joined at seq 10; 13, 14 and 17 never come; 12 comes twice; 16 after 18.
    for seq in [10, 11, 12, 12, 15, 18, 16, 19] {
        a.sample(seq, T0 + seq * MS, T0 + seq * MS + 10 * US);
    }
    let f = a.figures();
    assert_eq!(f.received, 8);
    // Gaps 13-14 and 16-17 at first sight; the late 16 does not undo them.
    assert_eq!((f.lost, f.out_of_order), (4, 2));
    assert!(
        (f.lost_pct - 100.0 * 4.0 / 12.0).abs() < 1e-9,
        "{}",
        f.lost_pct
    );
    assert_eq!((f.first_seq, f.last_seq), (Some(10), Some(19)));
}

#[test]
fn an_arrival_before_its_sample_is_counted_not_recorded() {
    let mut a = Arrivals::new(40);
    a.sample(0, T0, T0 + 30 * US);
    // The publisher's clock 1 ms ahead of this one's.
    a.sample(1, T0 + 2 * MS, T0 + MS);
    let f = a.figures();
    assert_eq!((f.received, f.clock_behind), (2, 1));
    assert_eq!(f.delay_ns.map(|d| d.count), Some(1));
}

#[test]
fn nothing_received_gives_no_rate_and_no_delays() {
    let f = Link::new().plant_state.figures();
    assert_eq!((f.received, f.lost, f.lost_pct), (0, 0, 0.0));
    assert_eq!((f.rate_hz, f.bytes_per_s, f.delay_ns), (None, None, None));
    assert_eq!(f.payload_bytes, std::mem::size_of::<PlantState>());
    // One sample: a delay, but no interval for a rate.
    let mut a = Arrivals::new(40);
    a.sample(3, T0, T0 + US);
    let f = a.figures();
    assert_eq!((f.rate_hz, f.delay_ns.map(|d| d.count)), (None, Some(1)));
}

#[test]
fn the_run_is_complete_once_end_and_the_last_plant_state_are_in() {
    let mut link = Link::new();
    for seq in 0..5 {
        link.sensor(&sensor(seq), T0 + seq * MS + US);
    }
    let end = SensorSample {
        flags: flags::END,
        ..sensor(5)
    };
    // Plant-state of cycles 0..3 in, END in, cycle 4's state still on the way.
    for seq in 0..4 {
        let s = PlantState {
            seq,
            t_sample_ns: T0 + seq * MS,
            ..Default::default()
        };
        link.state(&s, T0 + (seq + 1) * MS + 5 * US);
    }
    assert!(!link.complete(), "no END yet");
    link.sensor(&end, T0 + 5 * MS + US);
    assert_eq!(link.end_seq, Some(5));
    assert!(!link.complete(), "cycle 4's plant-state is missing");
    let last = PlantState {
        seq: 4,
        t_sample_ns: T0 + 4 * MS,
        ..Default::default()
    };
    link.state(&last, T0 + 5 * MS + 9 * US);
    assert!(link.complete());
    // END counts as a sample: it crossed the link like the others.
    assert_eq!(link.sensor.figures().received, 6);
}
