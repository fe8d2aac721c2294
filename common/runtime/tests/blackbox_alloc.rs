//! The flight recorder allocates nothing once set up: not in the cycle
//! (rows, incidents, the swap to the spare ring), and not in its writer
//! thread either (the loop processes' counter counts every thread).

use libtest_mimic::{Arguments, Trial};
use std::time::Duration;

use flexjoint_rt::alloc_count::{AllocCount, CountingAllocator};
use flexjoint_runtime::sink::{has, Incident, PlantCycle, PlantSink};
use flexjoint_runtime::FlightRecorder;
use flexjoint_wire::msg::{flags, MissCause};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn row(seq: u64) -> PlantCycle {
    let mut r = PlantCycle {
        t_scheduled_ns: 1_000_000 * seq,
        has: has::ANSWER | has::TELEMETRY | (u32::from(seq.is_multiple_of(3)) * has::LATE_ANSWER),
        ..Default::default()
    };
    r.sample.seq = seq;
    r.sample.y = -1e-300 * seq as f64;
    r.answer.u = f64::MAX;
    r.state.seq = seq;
    r.state.x = [f64::MIN_POSITIVE, -1.0 / 3.0, 1e300, seq as f64];
    r.state.flags = flags::MISS | flags::SAFE | flags::STEAL | MissCause::NoAnswer.bits();
    r.telemetry.theta = [1.0 / 7.0; 4];
    r
}

fn rows_incidents_swaps_and_the_writer_allocate_nothing() {
    let dir = std::env::temp_dir().join(format!("blackbox-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut rec = FlightRecorder::new(&dir, 200, 50, 3).unwrap();
    let rows: Vec<PlantCycle> = (0..2_000).map(row).collect();
    let incidents = [
        (400, Incident::SafeState),
        (420, Incident::ControllerSilent), // in 400's window: merged
        (900, Incident::ControllerSilent),
        (1400, Incident::SafeState),
        (1800, Incident::SafeState), // past the three dumps
    ];

    let guard = AllocCount::now();
    drop(std::hint::black_box(Box::new([0u8; 4096])));
    assert!(guard.since().system >= 1, "the counter sees an allocation");

    let before = AllocCount::now();
    for r in &rows {
        if let Some((seq, what)) = incidents.iter().find(|(s, _)| *s == r.sample.seq) {
            rec.incident(*seq, *what);
        }
        rec.cycle(r);
        if r.sample.seq.is_multiple_of(250) {
            // Let the writer finish inside the counted stretch (sleeping
            // allocates nothing).
            while rec.rings_at_writer() > 0 {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
    while rec.rings_at_writer() > 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let counted = before.since();

    let rep = rec.finish().unwrap();
    let dumped: Vec<u64> = rep.dumps.iter().map(|d| d.incident_seq).collect();
    assert_eq!(dumped, [400, 900, 1400], "{rep:?}");
    assert!(
        rep.dumps.iter().all(|d| d.error.is_none() && d.rows == 251),
        "{rep:?}"
    );
    assert_eq!((rep.over_limit, rep.writer_busy), (1, 0));
    assert_eq!(
        counted,
        AllocCount::default(),
        "allocations while recording"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The counters are process-wide, so the proof runs on this, the main,
/// thread with no harness thread beside it (`harness = false`): libtest's
/// thread books the test it started while the test already runs, 4 calls
/// into the allocator inside a stretch that makes none (8 of 300 runs of
/// blackbox_alloc under load on the 2-core VM).
fn main() -> std::process::ExitCode {
    let mut args = Arguments::from_args();
    args.test_threads = Some(1);
    let proofs = vec![Trial::test(
        "rows_incidents_swaps_and_the_writer_allocate_nothing",
        || {
            rows_incidents_swaps_and_the_writer_allocate_nothing();
            Ok(())
        },
    )];
    libtest_mimic::run(&args, proofs).exit_code()
}
