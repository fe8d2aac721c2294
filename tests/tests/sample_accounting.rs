//! Every sensor sample accounted by three counts taken on their own (the
//! plant's published, the controller's received and their fates, the
//! logger's received and its buffer's gaps: common/report's
//! accounting.rs), and two test hooks that break the loop where seq
//! arithmetic alone could not see it: each shows as unaccounted, not as
//! overwritten.

use common::report::accounting::SensorBooks;
use integration_tests::{pair, Run};

/// The books of a `bench pair --logger` run with `extra` flags.
fn books(tag: &str, extra: &[&str]) -> (SensorBooks, Run) {
    let mut args = vec!["--duration", "1", "--logger"];
    args.extend(extra);
    let run = pair(tag, &args);
    let s = &run.summary;
    let controller = s.controller.as_ref().expect("controller.json");
    let logger = s.logger.as_ref().expect("the logger's report");
    (SensorBooks::of(&s.plant, controller, Some(logger)), run)
}

#[test]
fn a_whole_run_accounts_every_sample_by_each_count() {
    let _one = integration_tests::one_loop();
    let (b, run) = books("accounting", &[]);
    assert!(run.ok, "{}", run.stderr);
    assert_eq!(b.unaccounted, 0, "{:?}", b.findings);
    assert_eq!(b.published, run.summary.plant.cycles);
    let l = b.logger.expect("the logger saw the whole run");
    assert_eq!(l.never_published, 0);
    assert_eq!(l.received + l.lost_to_full_buffer, b.published);
}

#[test]
fn a_sample_the_plant_counted_but_never_sent_is_unaccounted() {
    let _one = integration_tests::one_loop();
    let (b, _) = books(
        "accounting-skip",
        &["--plant-extra", "--inject-skip-publish 500"],
    );
    // The controller's seqs skip it, as if it had been overwritten: only
    // the logger, whose buffer had room, tells it was never published.
    assert_eq!(b.unaccounted, 1, "{b:?}");
    assert_eq!(b.logger.map(|l| l.never_published), Some(1), "{b:?}");
    assert!(
        b.findings.iter().any(|f| f.contains("never published")),
        "{:?}",
        b.findings
    );
}

#[test]
fn a_sample_the_controller_received_and_dropped_is_unaccounted() {
    let _one = integration_tests::one_loop();
    let (b, run) = books(
        "accounting-discard",
        &["--controller-extra", "--inject-discard 500"],
    );
    let c = run.summary.controller.as_ref().unwrap();
    assert_eq!(c.unaccounted_samples(), 1, "{c:?}");
    assert!(b.unaccounted >= 1, "{b:?}");
    assert!(
        b.findings.iter().any(|f| f.contains("neither answered")),
        "{:?}",
        b.findings
    );
}
