//! The cycle's end of a spool allocates nothing: a counting global
//! allocator, armed on this thread only, around thousands of pushes, with
//! the writer thread emptying the ring meanwhile and the ring overflowing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use flexjoint_runtime::sink::{ControllerSink, PlantSink};
use flexjoint_runtime::{ControllerCycle, PlantCycle, Spool};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    // try_with: the writer thread's locals may be gone while it exits.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            ALLOCATIONS.with(|n| n.set(n.get() + 1));
        }
    });
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        System.realloc(ptr, layout, new_size)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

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
