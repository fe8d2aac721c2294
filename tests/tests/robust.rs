//! `bench robust` and `bench tune` from the command line: deterministic for
//! a seed whatever the thread count, a grid corner known to diverge
//! reported as diverged, each worst case re-run by the command it prints,
//! the committed tuned gains dominating the paper's on the held-out set,
//! the tuner improving its cost with a TOML that loads back to the same
//! cost, a result that does not dominate its start refused, and bad input
//! refused by name.

use std::path::Path;
use std::process::Command;

use flexjoint_study::robust::Robust;
use flexjoint_study::tune::Tuned;
use integration_tests::bench_into as bench;
use integration_tests::{assert_refused, bin};
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_monte_carlo_is_the_same_for_a_seed_on_one_thread_or_two_and_another_seed_differs() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str, threads: &str| {
        let out = dir.path().join(name);
        let args = [
            "robust",
            "--samples",
            "24",
            "--duration",
            "3",
            "--seed",
            seed,
            "--threads",
            threads,
        ];
        bench(&args, &out);
        std::fs::read_to_string(out.join("runs.csv")).unwrap()
    };
    let one = run("one", "5", "1");
    let two = run("two", "5", "2");
    assert_eq!(one, two, "runs.csv differs between 1 and 2 threads");
    assert_eq!(one.lines().count(), 25, "a header and 24 runs");
    assert_ne!(one, run("other", "6", "2"), "another seed, other plants");
}

#[test]
fn a_grid_corner_of_a_soft_joint_diverges_and_is_reported_so() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("grid");
    // The grid of docs/reproduction.md diverges below 0.4 of the nominal stiffness.
    let text = bench(
        &[
            "robust",
            "--grid",
            "stiffness=0.3..1:2",
            "--grid",
            "mass=1..1.1:2",
            "--duration",
            "6",
        ],
        &out,
    );
    let doc = json(&out.join("robust.json"));
    assert_eq!(doc["runs"], 4);
    assert_eq!(doc["verdicts"]["diverged"], 2, "{text}");
    let typed: Robust = common::report::document::read(&out.join("robust.json")).unwrap();
    assert_eq!((typed.runs, typed.verdicts["diverged"]), (4, 2));
    let mut r = csv::Reader::from_path(out.join("runs.csv")).unwrap();
    for rec in r.records() {
        let rec = rec.unwrap();
        let stiffness: f64 = rec[1].parse().unwrap();
        let verdict = &rec[3];
        assert_eq!(
            verdict == "diverged",
            stiffness < 0.5,
            "stiffness {stiffness}: {verdict}"
        );
    }
    assert!(out.join("robust.png").is_file());
}

#[test]
fn the_worst_case_is_rerun_by_the_bench_sim_command_printed() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("mc");
    let text = bench(
        &[
            "robust",
            "--samples",
            "16",
            "--duration",
            "3",
            "--worst",
            "2",
            "--delay",
        ],
        &out,
    );
    let doc = json(&out.join("robust.json"));
    let worst = &doc["worst"][0];
    let command = worst["command"].as_str().unwrap();
    assert!(text.contains(command), "the table prints it: {text}");
    let mut words = command.split_whitespace();
    assert_eq!(words.next(), Some("bench"));
    let sim_json = dir.path().join("sim.json");
    let o = Command::new(bin("bench"))
        .args(words)
        .arg("--json")
        .arg(&sim_json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sim = json(&sim_json);
    assert_eq!(
        sim["tracking"]["rms"], worst["outcome"]["track_rms"],
        "bench sim gives the robust run's RMS"
    );
    // The fixed loop setting is in the configuration it re-runs.
    let toml = std::fs::read_to_string(worst["config"].as_str().unwrap()).unwrap();
    assert!(toml.contains("torque-delay"), "{toml}");
}

#[test]
fn the_tuner_lowers_its_cost_and_its_toml_loads_back_to_the_same_cost() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tune");
    let args = [
        "tune",
        "--scenario",
        "fig1",
        "--gains",
        "phi,kc=0.05..5",
        "--spread",
        "0.2",
        "--box",
        "none",
        "--plants",
        "2",
        "--held-out",
        "2",
        "--iters",
        "12",
        "--duration",
        "4",
        "--accept-worse",
    ];
    bench(&args, &out);
    let doc = json(&out.join("tune.json"));
    let typed: Tuned = common::report::document::read(&out.join("tune.json")).unwrap();
    let history: Vec<f64> = doc["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(typed.history, history);
    let by = |name: &str| {
        typed
            .compare
            .iter()
            .find(|c| c.gains == name)
            .unwrap()
            .training
            .cost
    };
    let (t, s) = (by("tuned"), by("start"));
    assert!(t < s, "tuned {t} not below the start's {s}");
    // The cost of the TOML read back is the optimiser's best, exactly.
    assert_eq!(t, *history.last().unwrap(), "{history:?}");
    let tuned_toml = out.join("tuned.toml");
    assert_eq!(Path::new(&typed.toml), tuned_toml);
    let cfg = std::fs::read_to_string(&tuned_toml).unwrap();
    let phi = doc["gains"][0]["tuned"].as_f64().unwrap();
    assert!(cfg.contains(&format!("phi = {phi}")), "{cfg}");
    // And `--config` takes it (bench design checks the tuned observer).
    let o = Command::new(bin("bench"))
        .args(["design", "--config"])
        .arg(&tuned_toml)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Deterministic: the same seed, the same gains.
    let again = dir.path().join("again");
    bench(&args, &again);
    assert_eq!(
        std::fs::read_to_string(again.join("tuned.toml")).unwrap(),
        cfg
    );
}

/// A baseline is tuned as the paper's law is: from its design, its gains
/// written into its own table, and the search stopped by the budget of
/// plant runs, not by iterations.
#[test]
fn a_baseline_is_tuned_within_the_budget_and_its_table_loads_back_to_the_same_cost() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tune");
    let budget = 60;
    bench(
        &[
            "tune",
            "--scenario",
            "fig1",
            "--law",
            "pd-gravity",
            "--spread",
            "0.2",
            "--box",
            "none",
            "--plants",
            "2",
            "--held-out",
            "2",
            "--screen",
            "4",
            "--budget",
            &budget.to_string(),
            "--duration",
            "4",
            "--accept-worse",
        ],
        &out,
    );
    let doc: Tuned = common::report::document::read(&out.join("tune.json")).unwrap();
    assert_eq!(doc.law, common::law::LawKind::PdGravity);
    let names: Vec<_> = doc.gains.iter().map(|g| g.name.as_ref()).collect();
    assert_eq!(names, ["kp", "kd", "bandwidth"]);
    // Stopped at the first iteration's end past the budget: the training
    // set is 3 plants, and an iteration costs at most n + 2 = 5 points.
    assert_eq!(doc.budget, budget);
    assert!(
        (budget..=budget + 5 * 3).contains(&doc.runs),
        "{} runs for a budget of {budget}",
        doc.runs
    );
    let cost = |name: &str| {
        doc.compare
            .iter()
            .find(|c| c.gains == name)
            .unwrap()
            .training
            .cost
    };
    assert!(cost("tuned") < cost("start"), "{:?}", doc.compare);
    assert_eq!(cost("tuned"), *doc.history.last().unwrap());
    let toml = std::fs::read_to_string(out.join("tuned.toml")).unwrap();
    assert!(toml.contains("law = \"pd-gravity\""), "{toml}");
    assert!(toml.contains("[controller.pd-gravity]"), "{toml}");
    let kp = doc.gains[0].tuned;
    assert!(toml.contains(&format!("kp = {kp}")), "{toml}");
    assert_ne!(kp, doc.gains[0].start);
}

/// docs/tuned-fig1.toml's headline (docs/reproduction.md §6): on the 400
/// plants of seed 5 at ±50 %, which no search used, the committed tuned
/// gains track at least 3× as many as the paper's Fig. 1 gains, none
/// diverges, no more are saturated-bound, and their steady-TV p95 is no
/// higher. The two commands are the ones reproduction.md gives.
#[test]
fn the_committed_tuned_gains_dominate_fig1_s_on_400_plants_at_50_percent() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let set = [
        "robust",
        "--spread",
        "0.5",
        "--samples",
        "400",
        "--seed",
        "5",
    ];
    let tuned_toml = integration_tests::workspace().join("docs/tuned-fig1.toml");
    let run = |name: &str, gains: &[&str]| -> Robust {
        let out = dir.path().join(name);
        bench(&[&set[..], gains].concat(), &out);
        common::report::document::read(&out.join("robust.json")).unwrap()
    };
    let tuned = run("tuned", &["--config", tuned_toml.to_str().unwrap()]);
    let paper = run("fig1", &["--scenario", "fig1"]);
    let figures = |d: &Robust| {
        let n = |v: &str| d.verdicts[v];
        (
            n("tracked"),
            n("diverged"),
            n("saturated-bound"),
            d.quantiles["tv_steady"].p95,
        )
    };
    let (t, p) = (figures(&tuned), figures(&paper));
    eprintln!("tracked / diverged / saturated-bound / steady-TV p95: tuned {t:?}, Fig. 1 {p:?}");
    for d in [&tuned, &paper] {
        assert_eq!((d.runs, d.stopped), (400, false));
    }
    assert!(t.0 >= 3 * p.0, "tracked {} < 3 × Fig. 1's {}", t.0, p.0);
    assert_eq!(t.1, 0, "diverged");
    assert!(t.2 <= p.2, "saturated-bound {} > Fig. 1's {}", t.2, p.2);
    assert!(t.3 <= p.3, "steady-TV p95 {} > Fig. 1's {}", t.3, p.3);
}

/// φ held within [0.1, 0.11], a hundredth of the paper's 10: whatever the
/// search does, it tracks worse than the start on the held-out plants.
const CRIPPLED: [&str; 15] = [
    "tune",
    "--scenario",
    "fig1",
    "--gains",
    "phi=0.1..0.11",
    "--box",
    "none",
    "--plants",
    "2",
    "--held-out",
    "8",
    "--iters",
    "3",
    "--duration",
    "4",
];

#[test]
fn a_dominated_result_fails_and_is_not_written_as_tuned_toml_unless_accepted() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("tune");
    // A tuned.toml of an earlier run in the folder must not survive beside
    // a dominated result.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("tuned.toml"), "stale").unwrap();
    let o = Command::new(bin("bench"))
        .args(CRIPPLED)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}{stderr}");
    assert!(stderr.contains("do NOT dominate"), "{stderr}");
    assert!(stderr.contains("--accept-worse"), "{stderr}");
    assert!(
        stdout.contains("do NOT dominate"),
        "the table says it too: {stdout}"
    );
    assert!(!out.join("tuned.toml").exists(), "a dominated tuned.toml");
    assert!(!out.join("candidate.toml").exists());
    let doc: Tuned = common::report::document::read(&out.join("tune.json")).unwrap();
    assert!(!doc.dominance.dominates);
    assert!(
        doc.dominance.lost.iter().any(|l| l.starts_with("tracked ")),
        "{:?}",
        doc.dominance.lost
    );
    assert_eq!(Path::new(&doc.toml), out.join("dominated.toml"));
    let kept = std::fs::read_to_string(out.join("dominated.toml")).unwrap();
    assert!(kept.contains("phi = 0.1"), "{kept}");

    // Accepted: written as tuned.toml, exit 0, the verdict still said.
    let text = bench(&[&CRIPPLED[..], &["--accept-worse"]].concat(), &out);
    assert!(text.contains("do NOT dominate"), "{text}");
    assert!(out.join("tuned.toml").exists());
    assert!(
        !out.join("dominated.toml").exists(),
        "the earlier verdict's file is gone"
    );
}

#[test]
fn bad_gains_axes_and_bounds_are_refused_by_name() {
    let _one = integration_tests::one_loop();
    let exe = bin("bench");
    assert_refused(
        exe.to_str().unwrap(),
        &[
            (&["tune", "--gains", "gamma"][..], "unknown gain 'gamma'"),
            (&["tune", "--gains", "phi=5..1"][..], "0 < LO < HI"),
            (&["tune", "--gains", "phi,phi"][..], "phi given twice"),
            (&["tune", "--spread", "1.5"][..], "--spread 1.5"),
            (&["tune", "--cvar", "0"][..], "--cvar 0: must be in (0, 1]"),
            (&["tune", "--held-out", "0"][..], "--held-out 0"),
            (
                &["tune", "--law", "lqg", "--gains", "phi"][..],
                "unknown gain 'phi' of --law lqg (one of angle-tolerance",
            ),
            (
                &["tune", "--law", "paper-frozen-gains", "--gains", "lambda-o"][..],
                "unknown gain 'lambda-o' of --law paper-frozen-gains",
            ),
            (&["tune", "--budget", "0"][..], "--budget 0"),
            (
                &["tune", "--screen-radius", "wide"][..],
                "'wide' is neither 'bounds' nor",
            ),
            (
                &["tune", "--vary", "stiffness=2"][..],
                "spread 2 must be in [0, 1)",
            ),
            (
                &["robust", "--vary", "stifness"][..],
                "unknown axis 'stifness'",
            ),
            (&["robust", "--vary", "delay"][..], "loop setting"),
            (
                &["robust", "--grid", "mass=2..1:3"][..],
                "LO 2 is above HI 1",
            ),
            (&["robust", "--grid", "mass=0..1:3"][..], "mass = 0"),
            (&["robust", "--miss-rate", "2"][..], "miss-rate = 2"),
            (
                &["robust", "--grid", "mass=1..2:2", "--grid", "mass=1..2:2"][..],
                "mass given twice",
            ),
        ],
    );
}
