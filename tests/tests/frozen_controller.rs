//! A controller frozen with SIGSTOP for 1 s at 10 kHz, then SIGCONT: the
//! plant is safe within `--safe-after` + 1 cycles of the last answer, the
//! controller re-synchronises instead of coasting over 10 000 periods in
//! one cycle, and the plant leaves its safe state after exactly
//! `--resume-after` valid answers. Counts, never times.

use std::io::BufReader;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::msg::flags;
use common::report::{self, ControllerReport};
use integration_tests::{bin, signal};

const SAFE_AFTER: usize = 3;
const RESUME_AFTER: usize = 10;

#[test]
fn a_frozen_controller_resynchronises_and_the_plant_resumes_after_exactly_m_answers() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let (plant_out, controller_out) = (dir.path().join("plant"), dir.path().join("controller"));
    std::fs::create_dir_all(&plant_out).unwrap();
    std::fs::create_dir_all(&controller_out).unwrap();
    let prefix = format!("test-frozen-{}", std::process::id());
    let rate = ["--rate", "10000"];
    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--plant-timeout", "30"])
        .args(rate)
        .arg("--out")
        .arg(&controller_out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--duration", "3", "--core", "0"])
        .args(rate)
        .args(["--safe-after", &SAFE_AFTER.to_string()])
        .args(["--resume-after", &RESUME_AFTER.to_string()])
        .args(["--blackbox-s", "0"])
        .arg("--out")
        .arg(&plant_out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(plant.stderr.take().unwrap());
    // Frozen once the loop has run a while, by its own count.
    integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 5_000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(5_000),
    );
    signal(&controller, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1000));
    signal(&controller, libc::SIGCONT);
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut err, &mut rest).unwrap();
    assert!(plant.wait().unwrap().success(), "{rest}");
    let out = controller.wait_with_output().unwrap();
    let cerr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{cerr}");

    let rep: ControllerReport = serde_json::from_str(
        &std::fs::read_to_string(controller_out.join(report::CONTROLLER_REPORT)).unwrap(),
    )
    .unwrap();
    // 1 s at 10 kHz is ~10 000 periods, far past the coasting bound.
    assert!(rep.resyncs >= 1, "{cerr}");
    assert!(
        rep.resynced_periods >= 5_000,
        "{}: {cerr}",
        rep.resynced_periods
    );
    assert!(rep.resynced_periods <= rep.gaps);
    // Its end line names them, with the report's counts.
    let said = format!(
        "({} periods never seen, {} gaps re-synchronised over {} periods)",
        rep.gaps, rep.resyncs, rep.resynced_periods
    );
    assert!(cerr.contains(&said), "{said}\n{cerr}");
    let rows = report::read_plant_csv(&plant_out.join(report::PLANT_TRAJECTORY)).unwrap();
    safe_within_n_plus_1_and_out_after_exactly_m(&rows);
}

/// The freeze in the plant's trajectory: safe by the `SAFE_AFTER`-th miss
/// in a row, out of it at exactly the `RESUME_AFTER`-th valid answer.
fn safe_within_n_plus_1_and_out_after_exactly_m(rows: &[common::msg::PlantState]) {
    // The freeze: the longest run of misses.
    let (mut best, mut start) = ((0, 0), 0);
    for (i, r) in rows.iter().enumerate() {
        if r.flags & flags::MISS == 0 {
            start = i + 1;
        } else if i + 1 - start > best.1 - best.0 {
            best = (start, i + 1);
        }
    }
    let (first_miss, after_misses) = best;
    assert!(after_misses - first_miss >= 5_000, "{best:?}");
    // Safe by the SAFE_AFTER-th miss in a row: within N + 1 cycles of the
    // last answer; at once if a stall before the freeze had left it safe
    // (an answer does not end the safe state, RESUME_AFTER of them do).
    let first_safe = rows[first_miss..]
        .iter()
        .position(|r| r.flags & flags::SAFE != 0)
        .expect("safe during the freeze");
    let safe_before = first_miss > 0 && rows[first_miss - 1].flags & flags::SAFE != 0;
    assert_eq!(
        first_safe,
        if safe_before { 0 } else { SAFE_AFTER - 1 },
        "safe at the {}th miss (safe before the freeze: {safe_before})",
        first_safe + 1
    );
    // The safe state ends once RESUME_AFTER valid answers came in a row:
    // the last RESUME_AFTER - 1 cycles of that safe stretch were answered,
    // and so was the first cycle out of it.
    let safe_from = first_miss + first_safe;
    let end = rows[safe_from..]
        .iter()
        .position(|r| r.flags & flags::SAFE == 0)
        .map(|i| safe_from + i)
        .expect("the plant left its safe state");
    assert!(end > after_misses, "left the safe state during the freeze");
    assert!(
        rows[end - (RESUME_AFTER - 1)..=end]
            .iter()
            .all(|r| r.flags & flags::MISS == 0),
        "seqs {}..={}",
        end - (RESUME_AFTER - 1),
        end
    );
    assert_ne!(
        rows[end - RESUME_AFTER].flags & flags::MISS,
        0,
        "not one answer earlier"
    );
}
