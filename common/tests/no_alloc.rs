//! Proof that one control period allocates nothing: a counting global
//! allocator, armed on this thread only, around thousands of `step()` calls.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::config::{Config, Scenario};
use common::reference::Reference;
use common::switching::SwitchingKind;

struct Counting;

// Both per thread: tests run in parallel threads and must not count each
// other's allocations.
thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    if ARMED.with(Cell::get) {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
    }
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
    // Guards the proof below: an armed Vec must be counted.
    let n = count_in(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert!(n >= 1);
}

#[test]
fn step_and_plant_allocate_nothing() {
    let refs = [
        Reference::default(),
        Reference::default_step(),
        Reference::default_chirp(),
    ];
    for (scenario, switching, reference) in [
        (Scenario::Fig1, SwitchingKind::Tanh, refs[0]),
        (Scenario::Fig2, SwitchingKind::Sign, refs[1]),
        (Scenario::Fig1, SwitchingKind::Sigmoid, refs[2]),
    ] {
        let mut cfg = Config::default();
        scenario.apply(&mut cfg);
        cfg.observer.switching = switching;
        cfg.controller.switching = switching;
        cfg.reference = reference;
        let mut oc = cfg.build_observer_controller().unwrap();
        let mut plant = cfg.build_plant();
        let period = oc.period();
        let n = count_in(|| {
            for k in 0..20_000u64 {
                let out = oc.step(k as f64 * period, plant.output());
                plant.step(out.u, period);
            }
        });
        assert_eq!(
            n, 0,
            "{scenario:?}/{switching:?}: {n} allocations in the cycle"
        );
    }
}
