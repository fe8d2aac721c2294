//! `bench jitter --vs-cyclictest`: the yardstick and bench's own timer
//! loop, alternately, with the same settings; what it writes reads back as
//! its type and its medians and ratios are those of its rounds.

use std::process::Command;

use bench::commands::jitter::vs_cyclictest::VsCyclictest;
use integration_tests::bin;

#[test]
#[ignore = "needs cyclictest (apt-get install rt-tests; .ci/run installs it)"]
fn both_tools_run_alternately_and_the_ratios_are_those_of_the_rounds() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin("bench"))
        .args(["jitter", "--vs-cyclictest", "--rounds", "2"])
        .args(["--rate", "1000", "--duration", "0.3", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let doc: VsCyclictest =
        common::report::document::read(&dir.path().join(common::report::VS_CYCLICTEST_REPORT))
            .unwrap();
    assert_eq!(doc.rounds.len(), 2, "{stdout}");
    for r in &doc.rounds {
        assert_eq!(r.cyclictest.count, 300, "{r:?}");
        assert_eq!(r.bench.count, 300, "{r:?}");
    }
    // The median of two is the lower one (nearest rank, common::quantile);
    // the ratio is bench's over cyclictest's.
    let lower = |f: fn(&bench::commands::jitter::vs_cyclictest::Round) -> f64| {
        doc.rounds.iter().map(f).fold(f64::INFINITY, f64::min)
    };
    assert_eq!(doc.median.cyclictest.p50_us, lower(|r| r.cyclictest.p50_us));
    assert_eq!(doc.median.bench.p99_us, lower(|r| r.bench.p99_us));
    assert_eq!(
        doc.ratio.p50,
        doc.median.bench.p50_us / doc.median.cyclictest.p50_us.max(1.0)
    );
    assert!(
        doc.cyclictest_args
            .iter()
            .any(|a| a == "-i1000" || a == "--interval=1000"),
        "{:?}",
        doc.cyclictest_args
    );
    assert!(stdout.contains("ratio bench/cyclictest p50"), "{stdout}");
}
