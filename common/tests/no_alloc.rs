//! Proof that one control period allocates nothing: a counting global
//! allocator, armed on this thread only, around thousands of `step()` calls.

use common::alloc_count::count_in;
use common::config::{Config, Scenario};
use common::reference::Reference;
use common::switching::SwitchingKind;

#[global_allocator]
static GLOBAL: common::alloc_count::ThreadCounting = common::alloc_count::ThreadCounting;

#[test]
fn the_counter_sees_an_allocation() {
    // Guards the proof below: an armed Vec must be counted.
    let n = count_in(|| drop(std::hint::black_box(vec![1u8; 64])));
    assert!(n >= 1);
}

#[test]
fn the_counter_sees_a_free() {
    // A free in the cycle is a call into the system allocator as well.
    let v = std::hint::black_box(vec![1u8; 64]);
    assert_eq!(count_in(|| drop(v)), 1);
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

#[test]
fn every_laws_step_allocates_nothing() {
    for (name, law) in common::law::LAWS {
        let mut cfg = Config::default();
        cfg.controller.law = law;
        let mut oc = cfg.build_law().unwrap();
        let mut plant = cfg.build_plant();
        let period = oc.period();
        let n = count_in(|| {
            for k in 0..20_000u64 {
                let out = oc.step(k as f64 * period, plant.output());
                plant.step(out.u, period);
            }
        });
        assert_eq!(n, 0, "{name}: {n} allocations in the cycle");
    }
}
