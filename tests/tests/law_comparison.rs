//! `bench laws` from the command line: every row is what `bench robust`
//! gives the same contender on the same plants (the fault rows with the
//! fault on every plant), every run is in `runs.csv`, the committed tuned
//! gains of each law load as that law's, bad input is refused by name, and
//! under callgrind a step's instructions are counted the same on every run.

use std::path::Path;

use flexjoint_study::laws::{GainsFrom, LawRow, Laws};
use flexjoint_study::robust::Robust;
use integration_tests::bench_into as bench;
use integration_tests::{assert_refused, bin, workspace};

const PLANTS: &str = "6";
const SECONDS: &str = "4";

/// `bench robust` on the comparison's plants: ±50 %, seed 5.
fn robust(dir: &Path, name: &str, contender: &[&str]) -> Robust {
    let out = dir.join(name);
    let common = [
        "robust",
        "--spread",
        "0.5",
        "--samples",
        PLANTS,
        "--seed",
        "5",
        "--duration",
        SECONDS,
    ];
    bench(&[&common[..], contender].concat(), &out);
    common::report::document::read(&out.join("robust.json")).unwrap()
}

/// The paper's law and pd-gravity, each with both gains, fault-free and
/// with a torque delay, on the test's plants.
fn two_laws(out: &Path, docs: &Path) -> String {
    bench(
        &[
            "laws",
            "--tuned-dir",
            docs.to_str().unwrap(),
            "--laws",
            "paper,pd-gravity",
            "--samples",
            PLANTS,
            "--duration",
            SECONDS,
            "--fault-rows",
            "torque-delay@0",
            "--timed-steps",
            "100",
        ],
        out,
    )
}

/// The row's counts and quantiles are `bench robust`'s, exactly.
fn assert_row_is(row: &LawRow, want: &Robust, what: &str) {
    let at = |class: &str| want.verdicts[class];
    assert_eq!(
        [
            row.tracked,
            row.untracked,
            row.saturated_bound,
            row.diverged
        ],
        ["tracked", "untracked", "saturated-bound", "diverged"].map(at),
        "{what}"
    );
    assert_eq!(
        row.track_rms.as_ref(),
        want.quantiles.get("track_rms"),
        "{what}"
    );
    assert_eq!(
        row.tv_steady.as_ref(),
        want.quantiles.get("tv_steady"),
        "{what}"
    );
}

#[test]
fn every_row_is_bench_robusts_on_the_same_plants_and_every_run_is_written() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("laws");
    let docs = workspace().join("docs");
    let text = two_laws(&out, &docs);
    let doc: Laws = common::report::document::read(&out.join("laws.json")).unwrap();
    assert_eq!(doc.rows.len(), 2 * 2 * 2, "2 laws × 2 gains × 2 rows");
    assert_eq!(doc.steps.len(), 4);
    for r in &doc.rows {
        assert_eq!(r.plants, 6);
        assert_eq!(r.tracked + r.untracked + r.saturated_bound + r.diverged, 6);
    }
    let tuned = |law: &str| docs.join(format!("tuned-{law}.toml"));
    let cases = [
        ("paper", GainsFrom::Literature, vec!["--scenario", "fig1"]),
        (
            "pd-gravity",
            GainsFrom::Literature,
            vec!["--scenario", "fig1", "--law", "pd-gravity"],
        ),
    ];
    let tuned_pd = tuned("pd-gravity");
    let tuned_case = (
        "pd-gravity",
        GainsFrom::Tuned,
        vec!["--config", tuned_pd.to_str().unwrap()],
    );
    for (k, (law, gains, args)) in cases.iter().chain([&tuned_case]).enumerate() {
        for (condition, extra) in [
            ("fault-free", vec![]),
            ("torque-delay@0", vec!["--fault", "torque-delay@0"]),
        ] {
            let want = robust(
                dir.path(),
                &format!("r{k}{condition}"),
                &[&args[..], &extra].concat(),
            );
            let row = doc
                .rows
                .iter()
                .find(|r| r.law.name() == *law && r.gains == *gains && r.condition == condition)
                .unwrap_or_else(|| panic!("no row {law} {gains:?} {condition}"));
            assert_row_is(row, &want, &format!("{law} {gains:?} {condition}"));
        }
    }
    // The link's error is not the motor's: the spring deflects under gravity.
    let free = |law: &str| {
        doc.rows
            .iter()
            .find(|r| {
                r.law.name() == law
                    && r.gains == GainsFrom::Literature
                    && r.condition == "fault-free"
            })
            .unwrap()
    };
    let pd = free("pd-gravity");
    assert_ne!(pd.link_rms, pd.track_rms);
    assert!(pd.u_peak.unwrap().max > 0.0);
    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 8 * 6, "a header and every run");
    assert!(csv
        .lines()
        .nth(1)
        .unwrap()
        .starts_with("paper,literature,fault-free,0,"));
    assert!(out.join("laws.png").is_file());
    assert!(text.contains("torque-delay@0:"), "{text}");
}

#[test]
fn every_laws_committed_tuned_gains_load_as_that_law() {
    for (name, law) in common::law::LAWS {
        let path = workspace().join(format!("docs/tuned-{name}.toml"));
        let cfg = common::config::Config::from_file(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!(cfg.controller.law, law, "{}", path.display());
        cfg.build_law().unwrap();
    }
}

#[test]
fn bad_laws_gains_and_fault_rows_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        workspace().join("docs/tuned-lqg.toml"),
        dir.path().join("tuned-adrc.toml"),
    )
    .unwrap();
    let exe = bin("bench");
    let elsewhere: &'static str = Box::leak(dir.path().to_str().unwrap().into());
    assert_refused(
        exe.to_str().unwrap(),
        &[
            (
                &["laws", "--law", "lqg"][..],
                "bench laws runs every law: name them with --laws",
            ),
            (
                &["laws", "--laws", "pid"][..],
                "unknown controller law 'pid'",
            ),
            (&["laws", "--gains", "best"][..], "unknown gains 'best'"),
            (
                &["laws", "--laws", "lqg", "--tuned-dir", elsewhere][..],
                "tuned-lqg.toml does not exist",
            ),
            (
                &["laws", "--laws", "adrc", "--tuned-dir", elsewhere][..],
                "is a configuration of law lqg, not adrc",
            ),
            (
                &["laws", "--fault-rows", "stiffness=-1@0"][..],
                "--fault-rows 'stiffness=-1@0'",
            ),
            (
                &["laws", "--gains", "literature", "--samples", "0"][..],
                "--samples 0",
            ),
        ],
    );
}

#[test]
#[ignore = "needs valgrind (apt-get install valgrind; .ci/run installs it)"]
fn a_steps_instructions_are_counted_the_same_on_every_run_and_the_paper_s_cost_most() {
    let dir = tempfile::tempdir().unwrap();
    let count = |name: &str| {
        let out = dir.path().join(name);
        bench(
            &[
                "laws",
                "--laws",
                "paper,pd-gravity,lqg",
                "--gains",
                "literature",
                "--samples",
                "1",
                "--duration",
                "2",
                "--fault-rows",
                "none",
                "--instructions",
            ],
            &out,
        );
        let doc: Laws = common::report::document::read(&out.join("laws.json")).unwrap();
        doc.steps
            .iter()
            .map(|s| s.instructions.expect("counted"))
            .collect::<Vec<f64>>()
    };
    let (one, two) = (count("one"), count("two"));
    assert_eq!(one, two, "callgrind's counts moved between runs");
    let [paper, pd, lqg] = one[..] else {
        panic!("{one:?}")
    };
    assert!(pd > 100.0 && lqg > pd, "pd-gravity {pd}, lqg {lqg}");
    assert!(
        paper > pd,
        "the paper's {paper} not above pd-gravity's {pd}"
    );
}
