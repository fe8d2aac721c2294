//! Garbage on the wire, in a running loop: bad torques published by the
//! controller process (its hidden `--inject-torque` test tool) and bad
//! motor angles published by the plant (`--fault sensor-nan`). Outcomes,
//! never timings: a VM stall may add misses, so every check is against
//! what the records say happened; the exactness checks run in lockstep,
//! where nothing is missed on any machine.

use common::config::Config;
use common::msg::{flags, PlantState};
use common::report;
use common::sim::Simulation;
use integration_tests::{pair, Run};

fn plant_rows(run: &Run) -> Vec<PlantState> {
    report::read_plant_csv(&run.path().join("plant-trajectory.csv")).unwrap()
}

/// Checks the loop against `bench sim` with the run's own config (faults
/// included) bit for bit up to the first miss; returns that cycle.
fn offline_up_to_first_miss(run: &Run, rows: &[PlantState]) -> usize {
    let cfg = Config::from_file(&run.path().join("config.toml")).unwrap();
    let offline = Simulation::new(&cfg).unwrap().run();
    let first_miss = rows
        .iter()
        .position(|r| r.flags & flags::MISS != 0)
        .unwrap_or(rows.len());
    for (r, o) in rows[..first_miss].iter().zip(&offline.rows) {
        assert_eq!(r.x[2].to_bits(), o.y.to_bits(), "seq {}", r.seq);
    }
    first_miss
}

/// 1 kHz for 2 s, every 100th answer corrupted the way `kind` says.
fn injected(kind: &str) -> Run {
    let extra = format!("--inject-torque {kind} --inject-every 100");
    pair(
        &format!("inject-{kind}"),
        &[
            "--duration",
            "2",
            "--warmup-cycles",
            "0",
            "--controller-extra",
            &extra,
        ],
    )
}

#[test]
fn nan_and_infinite_torques_are_refused_counted_and_the_last_torque_held() {
    let _one = integration_tests::one_loop();
    for kind in ["nan", "inf"] {
        let run = injected(kind);
        assert!(run.ok, "{kind}: {}", run.stderr);
        let rows = plant_rows(&run);
        let rejected: Vec<&PlantState> = rows
            .iter()
            .filter(|r| r.flags & flags::REJECTED != 0)
            .collect();
        let counts = &run.summary.plant.torque_rejections;
        let (refused, other) = if kind == "nan" {
            (counts.nan, counts.infinite)
        } else {
            (counts.infinite, counts.nan)
        };
        assert_eq!(refused, rejected.len() as u64, "{kind}");
        let log = std::fs::read_to_string(run.path().join("plant.log")).unwrap();
        let said = format!(
            "plant-proc: torque answers refused: {} NaN, {} infinite",
            counts.nan, counts.infinite
        );
        assert!(log.contains(&said), "{kind}: {said}\n{log}");
        // Every 100th sample the controller answered: 20 in 2 s, fewer
        // only if a stall made it miss some of them (a loaded VM can).
        assert!(
            (1..=20).contains(&rejected.len()),
            "{kind}: {}",
            rejected.len()
        );
        for r in &rejected {
            assert_eq!(r.seq % 100, 0, "{kind}: only corrupted answers refused");
            assert!(r.flags & flags::MISS != 0, "a refused torque is a miss");
            assert!(r.u.is_finite());
            // The fallback: the torque of the cycle before, held (0 before any).
            let before = rows[..r.seq as usize].last().map_or(0.0, |b| b.u);
            if r.flags & flags::SAFE == 0 {
                assert_eq!(r.u.to_bits(), before.to_bits(), "{kind} at {}", r.seq);
            }
        }
        assert!(rows.iter().all(|r| r.x.iter().all(|v| v.is_finite())));
        assert_eq!(other, 0, "{kind}");
        assert_eq!(counts.foreign_seq, 0, "{kind}");
    }
}

#[test]
fn a_torque_beyond_u_max_is_saturated_and_counted() {
    let _one = integration_tests::one_loop();
    let run = injected("huge");
    assert!(run.ok, "{}", run.stderr);
    let cfg = Config::from_file(&run.path().join("config.toml")).unwrap();
    let rows = plant_rows(&run);
    let saturated: Vec<&PlantState> = rows
        .iter()
        .filter(|r| r.flags & flags::SATURATED != 0)
        .collect();
    assert_eq!(
        run.summary.plant.torque_rejections.saturated,
        saturated.len() as u64
    );
    let corrupted = saturated.iter().filter(|r| r.seq % 100 == 0).count();
    let answered = rows
        .iter()
        .filter(|r| r.seq % 100 == 0 && r.t_torque_ns != 0)
        .count();
    assert_eq!(
        corrupted, answered,
        "every corrupted answer that arrived was limited"
    );
    assert!(corrupted >= 1, "no corrupted answer arrived");
    // (In the safe state the watchdog's torque overrides even a limited one.)
    for r in saturated
        .iter()
        .filter(|r| r.seq % 100 == 0 && r.flags & flags::SAFE == 0)
    {
        assert_eq!(r.u, cfg.controller.u_max, "1e6 N·m applied as +u_max");
        assert_eq!(r.flags & flags::MISS, 0, "a saturated torque is an answer");
    }
}

#[test]
fn an_answer_naming_another_cycle_is_discarded_and_counted() {
    let _one = integration_tests::one_loop();
    let run = injected("wrong-seq");
    assert!(run.ok, "{}", run.stderr);
    let rows = plant_rows(&run);
    let foreign = run.summary.plant.torque_rejections.foreign_seq;
    assert!((1..=20).contains(&foreign), "{foreign}");
    // Those cycles had no valid answer: misses, none of them applied.
    let missed_corrupted = rows
        .iter()
        .filter(|r| r.seq % 100 == 0 && r.flags & flags::MISS != 0)
        .count() as u64;
    assert!(
        missed_corrupted >= foreign,
        "{missed_corrupted} < {foreign}"
    );
    assert!(rows
        .iter()
        .filter(|r| r.seq % 100 == 0)
        .all(|r| r.t_torque_ns == 0));
}

#[test]
fn nan_motor_angles_are_refused_by_the_controller_and_the_loop_recovers() {
    let _one = integration_tests::one_loop();
    // 100 ms of NaN at 1 s, then 4 s more: the controller answers from its
    // estimate, holds the last angle, and its state never goes NaN.
    // In lockstep no sample is missed or overwritten: the whole run is
    // checked, on any machine.
    let run = pair(
        "sensor-nan",
        &[
            "--lockstep",
            "--duration",
            "5",
            "--fault",
            "sensor-nan@1..1.1",
        ],
    );
    assert!(run.ok, "{}", run.stderr);
    let s = &run.summary;
    let refused = s
        .controller
        .as_ref()
        .map(|c| c.sensor_rejections)
        .unwrap()
        .non_finite_y;
    let gaps = s.controller.as_ref().map(|c| c.gaps).unwrap();
    // 100 samples were NaN and the controller saw every one.
    assert_eq!((refused, gaps), (100, 0));
    // And the controller's own end line says so.
    let log = std::fs::read_to_string(run.path().join("controller.log")).unwrap();
    assert!(
        log.contains("controller-proc: sensor samples: 100 non-finite angles held over"),
        "{log}"
    );
    let tel = report::read_telemetry_csv(&run.path().join("controller-telemetry.csv")).unwrap();
    assert!(tel
        .iter()
        .all(|t| t.z_hat.iter().chain(&t.theta).all(|v| v.is_finite()) && t.u.is_finite()));
    // The controller's guard is the one in step() that bench sim runs: up to
    // the first miss the loop is the offline run with the same fault, bit
    // for bit, through the NaN window and the recovery after it (which
    // common/tests/faults.rs checks offline).
    let rows = plant_rows(&run);
    let first_miss = offline_up_to_first_miss(&run, &rows);
    assert_eq!(
        (first_miss, rows.len()),
        (5000, 5000),
        "bit-exact through the NaN window (1000..1100) and after"
    );
}

#[test]
fn with_a_parameter_fault_the_loop_is_still_the_offline_run_up_to_the_first_miss() {
    let _one = integration_tests::one_loop();
    // One FaultSchedule for both: plant-proc applies the fault as bench sim does.
    let run = pair(
        "fault-exact",
        &["--lockstep", "--duration", "3", "--fault", "link-mass=2@1"],
    );
    assert!(run.ok, "{}", run.stderr);
    let cfg = Config::from_file(&run.path().join("config.toml")).unwrap();
    assert_eq!(cfg.faults.len(), 1, "the fault reached the shared config");
    let rows = plant_rows(&run);
    let first_miss = offline_up_to_first_miss(&run, &rows);
    let f = &run.summary.faults[0];
    assert_eq!(f.fault, "link-mass=2@1");
    // In lockstep the loop misses nothing: it is the faulty offline run
    // exactly, and the report sets it against the run without the fault:
    // the doubled link mass degrades the tracking in the second after it.
    // (Not η's maximum: in that window it is the one reached before the
    // fault, equal in both; an earlier version asserted it only after a
    // miss-free run, which this VM rarely gave, so it never ran.)
    assert_eq!(first_miss, rows.len());
    let rms = &f.first.tracking_rms;
    assert!(rms.with_fault > rms.without, "{rms:?}");
}
