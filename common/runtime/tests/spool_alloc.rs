//! The cycle's end of a spool allocates nothing: a counting global
//! allocator, armed on this thread only, around thousands of pushes, with
//! the writer thread emptying the ring meanwhile and the ring overflowing.

use flexjoint_rt::alloc_count::count_in;
use flexjoint_runtime::sink::{ControllerSink, PlantSink};
use flexjoint_runtime::{ControllerCycle, PlantCycle, Spool};

#[global_allocator]
static GLOBAL: flexjoint_rt::alloc_count::ThreadCounting =
    flexjoint_rt::alloc_count::ThreadCounting;

#[test]
fn the_counter_sees_an_allocation() {
    let n = count_in(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert!(n >= 1);
}

#[test]
fn pushing_into_a_spool_allocates_nothing_even_when_it_overflows() {
    let dir = std::env::temp_dir().join(format!("spool-alloc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut plant = Spool::<PlantCycle>::create(&dir.join("p.fjs"), 256).unwrap();
    let mut controller = Spool::<ControllerCycle>::create(&dir.join("c.fjs"), 256).unwrap();
    let mut p = PlantCycle::default();
    let mut c = ControllerCycle::default();
    let n = count_in(|| {
        for k in 0..20_000u64 {
            p.sample.seq = k;
            c.sample.seq = k;
            plant.cycle(&p);
            controller.answered(&c);
        }
    });
    assert_eq!(n, 0, "{n} allocations in 40 000 pushes");
    // 20 000 pushes at full speed into 256 slots emptied every 20 ms: most overflow.
    assert!(
        plant.dropped > 0,
        "the ring never overflowed: nothing tested"
    );
    let end = plant.finish().unwrap();
    assert_eq!(end.rows + end.dropped, 20_000);
    let end = controller.finish().unwrap();
    assert_eq!(end.rows + end.dropped, 20_000);
    std::fs::remove_dir_all(&dir).unwrap();
}
