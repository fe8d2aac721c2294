//! Each miss cause produced on purpose with real processes: an injected
//! compute delay, a late plant wake-up, a frozen controller.
//!
//! A noisy machine can add misses of any cause and can turn one cause into
//! another where the stamps say so (a plant stalled longer than the
//! injected compute is the plant's miss). So these tests assert what the
//! injection makes certain: which cycles must miss, which causes are
//! impossible for them, that the injected cause shows up, and that the
//! counts add up between the wire, the report and the summary.

use std::io::BufReader;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::msg::{flags, MissCause, PlantState};
use common::report;
use integration_tests::{bin, pair, signal, Run};

fn cause(r: &PlantState) -> Option<MissCause> {
    MissCause::of_flags(r.flags)
}

/// Every miss has a cause, nothing else has one, and the counts agree.
fn check_counts(run: &Run, rows: &[PlantState]) {
    for r in rows {
        assert_eq!(
            r.flags & flags::MISS != 0,
            cause(r).is_some(),
            "seq {}: flags {:#x}",
            r.seq,
            r.flags
        );
    }
    let s = &run.summary;
    assert_eq!(s.plant.misses_by_cause.len(), MissCause::ALL.len());
    assert_eq!(
        s.plant.misses_by_cause.values().sum::<u64>(),
        s.plant.deadline_misses
    );
    for c in MissCause::ALL {
        let on_wire = rows
            .iter()
            .filter(|r| r.flags & flags::WARMUP == 0 && cause(r) == Some(c))
            .count() as u64;
        assert_eq!(s.plant.misses_by_cause[&c], on_wire, "{c}");
    }
}

fn plant_rows(run: &Run) -> Vec<PlantState> {
    report::read_plant_csv(&run.path().join(report::PLANT_TRAJECTORY)).unwrap()
}

#[test]
fn an_injected_compute_delay_is_compute_long() {
    let _one = integration_tests::one_loop();
    // Every 25th answer computed for 900 µs against a 300 µs budget: it is
    // sent after the deadline, so it can never be torque_late.
    let run = pair(
        "cause-compute",
        &[
            "--rate",
            "1000",
            "--duration",
            "1",
            "--budget-us",
            "300",
            "--warmup-cycles",
            "0",
            "--safe-after",
            "0",
            "--controller-extra",
            "--inject-delay-us 900 --inject-every 25",
        ],
    );
    assert!(run.ok, "{}", run.stderr);
    let rows = plant_rows(&run);
    check_counts(&run, &rows);
    let injected: Vec<&PlantState> = rows.iter().filter(|r| r.seq % 25 == 0).collect();
    assert_eq!(injected.len(), 40);
    for r in &injected {
        let c = cause(r).unwrap_or_else(|| panic!("injected cycle {} did not miss", r.seq));
        assert!(
            !matches!(c, MissCause::TorqueLate | MissCause::BadAnswer),
            "cycle {}: {c}",
            r.seq
        );
    }
    assert!(
        injected
            .iter()
            .any(|r| cause(r) == Some(MissCause::ComputeLong)),
        "no injected cycle was judged compute_long"
    );
}

#[test]
fn a_late_plant_wake_up_is_the_plants_own_miss() {
    let _one = integration_tests::one_loop();
    // Every 20th cycle the plant samples 700 µs after t_k, past its 500 µs
    // deadline: no answer can be in time, and none can have been sent in
    // time (torque_late) or be missing for want of a sample (no_answer).
    let run = pair(
        "cause-wake",
        &[
            "--rate",
            "1000",
            "--duration",
            "1",
            "--budget-us",
            "500",
            "--warmup-cycles",
            "0",
            "--safe-after",
            "0",
            "--plant-extra",
            "--inject-late-wake-us 700 --inject-late-wake-every 20",
        ],
    );
    assert!(run.ok, "{}", run.stderr);
    let rows = plant_rows(&run);
    check_counts(&run, &rows);
    let injected: Vec<&PlantState> = rows.iter().filter(|r| r.seq % 20 == 0).collect();
    assert_eq!(injected.len(), 50);
    for r in &injected {
        let c = cause(r).unwrap_or_else(|| panic!("injected cycle {} did not miss", r.seq));
        assert!(
            !matches!(
                c,
                MissCause::TorqueLate | MissCause::NoAnswer | MissCause::BadAnswer
            ),
            "cycle {}: {c}",
            r.seq
        );
    }
    assert!(
        injected
            .iter()
            .any(|r| cause(r) == Some(MissCause::PlantWokeLate)),
        "no injected cycle was judged plant_woke_late"
    );
}

#[test]
fn a_frozen_controller_is_no_answer() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-cause-frozen-{}", std::process::id());
    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "2", "--core", "0"])
        .args(["--safe-after", "3", "--out", dir.path().to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(plant.stderr.take().unwrap());
    // Frozen once the loop has run a while, by its own count.
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 300",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(300),
    );
    signal(&controller, libc::SIGSTOP);
    let stopped = common::rt::now_ns();
    std::thread::sleep(Duration::from_millis(300));
    let resumed = common::rt::now_ns();
    signal(&controller, libc::SIGCONT);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(plant.wait().unwrap().success(), "{rest}");
    let mut controller = controller;
    let _ = controller.wait();

    let rows = report::read_plant_csv(&dir.path().join(report::PLANT_TRAJECTORY)).unwrap();
    // A cycle sampled after the stop took hold (5 ms: ample for a stop
    // signal to land) whose next cycle's wait ended before the resume
    // could not have been answered: each is the silent controller's miss,
    // or the plant's own late wake-up on a busy machine. The plant's
    // stamps and ours are both CLOCK_MONOTONIC.
    let budget = 500_000;
    let frozen: Vec<&PlantState> = rows
        .windows(2)
        .filter(|w| w[0].t_sample_ns >= stopped + 5_000_000 && w[1].t_sample_ns + budget < resumed)
        .map(|w| &w[0])
        .collect();
    assert!(!frozen.is_empty(), "no cycle inside the freeze: {rest}");
    for r in &frozen {
        let c = cause(r);
        assert!(
            matches!(c, Some(MissCause::NoAnswer | MissCause::PlantWokeLate)),
            "seq {} inside the freeze: {c:?}",
            r.seq
        );
    }
    assert!(
        frozen.iter().any(|r| cause(r) == Some(MissCause::NoAnswer)),
        "no no_answer among {} frozen cycles",
        frozen.len()
    );
    let rep: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join(report::PLANT_REPORT)).unwrap(),
    )
    .unwrap();
    assert!(rep["misses_by_cause"]["no_answer"].as_u64().unwrap() >= 1);
    assert!(rest.contains("misses by cause: "), "{rest}");
}
