//! The crate doc's example runs: `examples/run_a_loop.rs`, the very file
//! the doc shows, compiled into this test and called, launches a loop of
//! a second, waits for it and reads its summary back.

mod example {
    include!("../examples/run_a_loop.rs");

    pub fn run() -> Result<(), Box<dyn std::error::Error>> {
        main()
    }
}

#[test]
fn the_doc_example_runs_a_loop_and_reads_its_summary() {
    let dir = tempfile::tempdir().unwrap();
    // The example writes under ./runs; this test is alone in its process.
    std::env::set_current_dir(dir.path()).unwrap();
    example::run().expect("the example ran to its end");
    let results = dir.path().join("runs/my-loop");
    let summary = flexjoint_launch::PairSummary::read(&results.join("summary.json")).unwrap();
    assert_eq!(summary.plant.cycles, 1000, "a second at 1 kHz");
    assert_eq!(summary.plant.rate_hz, 1000.0);
    assert_eq!(
        summary.measured_cycles(),
        summary.plant.cycles - summary.plant.warmup_cycles
    );
    assert!(summary.tracking.is_some(), "the trajectory was joined");
    for f in [
        "trajectory.csv",
        "plant.json",
        "controller.json",
        "spec.toml",
    ] {
        assert!(results.join(f).is_file(), "{f} missing");
    }
}
