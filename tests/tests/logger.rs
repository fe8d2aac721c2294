//! logger-proc beside the real loop: what it writes is what the plant and
//! the controller recorded, row for row; it can join and leave a running
//! loop; a signal ends it with everything flushed.

use integration_tests::{bin, read_logger_rows};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::report::{self, PairSummary};

#[test]
fn logger_output_matches_the_plant_state_stream_row_for_row() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-logger-{}", std::process::id());
    let out = Command::new(bin("bench"))
        .args([
            "pair",
            "--json",
            "--logger",
            "--duration",
            "2",
            "--prefix",
            &prefix,
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let summary = PairSummary::from_json(&out.stdout).unwrap();
    let lg = summary.logger.as_ref().expect("the logger's counts");
    assert_eq!(lg.end_reason, report::LoggerEnd::End, "{lg:?}");

    let plant = report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    let tel = report::read_telemetry_csv(&dir.path().join("controller-telemetry.csv")).unwrap();
    let rows = read_logger_rows(&dir.path().join("logger.csv"));
    assert_eq!(lg.rows_written, rows.len() as u64);
    // Started before the plant, with buffers far larger than a drain
    // interval: it lost nothing of plant-state, so every row is there.
    assert_eq!(lg.plant_state.missed, 0, "{lg:?}");
    assert_eq!(lg.plant_state.first_seq, Some(0), "{lg:?}");
    assert_eq!(rows.len(), plant.len());
    for (row, p) in rows.iter().zip(&plant) {
        let seq = row.seq;
        assert_eq!(seq, p.seq);
        assert_eq!(row.t, p.sim_time, "t at {seq}");
        assert_eq!(row.u, p.u, "u at {seq}");
        assert_eq!(row.x, p.x, "q1, q1_dot, q2, q2_dot at {seq}");
        assert_eq!(row.flags, p.flags, "flags at {seq}");
        assert_eq!(row.t_sample_ns, p.t_sample_ns);
        assert_eq!(row.t_torque_ns, p.t_torque_ns);
    }
    // Telemetry joined by sequence number, equal to the controller's record.
    let by_seq: std::collections::BTreeMap<u64, &common::msg::Telemetry> =
        tel.iter().map(|t| (t.seq, t)).collect();
    let mut joined = 0;
    for row in &rows {
        let seq = row.seq;
        match by_seq.get(&seq) {
            Some(t) => {
                assert_eq!(row.eta, t.eta, "eta at {seq}");
                assert_eq!(row.z_hat[2], t.z_hat[2], "z_hat3 at {seq}");
                assert_eq!(row.t_send_ns, t.t_send_ns);
                joined += 1;
            }
            None => assert!(row.eta.is_nan(), "row {seq} has telemetry nobody sent"),
        }
    }
    // Whatever telemetry the logger lacks, it accounts for: samples before
    // the first it received (a publisher created after the logger's
    // subscriber was seen to lose its first sample once) or counted missed.
    let t = &lg.telemetry;
    let lacking = (tel.len() - joined) as u64;
    assert!(
        lacking <= t.missed + t.first_seq.unwrap(),
        "{lacking} telemetry samples not joined and not accounted for: {lg:?}"
    );
    assert_eq!(lg.rows_without_telemetry as usize, rows.len() - joined);
}

#[test]
fn logger_joins_and_leaves_a_running_loop_and_flushes_on_sigint() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-logger-late-{}", std::process::id());
    let loop_run = Command::new(bin("bench"))
        .args([
            "pair",
            "--json",
            "--duration",
            "4",
            "--prefix",
            &prefix,
            "--out",
        ])
        .arg(dir.path().join("pair"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Joins a loop already running (past cycle 1000), not one a sleep hopes for.
    let joined = integration_tests::wait_for_plant_state(
        &prefix,
        "answered cycle past 1000",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(1000),
    );
    let csv_path = dir.path().join("late.csv");
    let logger = Command::new(bin("logger-proc"))
        .args(["--prefix", &prefix, "--out"])
        .arg(&csv_path)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Leaves 1000 cycles later by the loop's own count.
    integration_tests::wait_for_plant_state(
        &prefix,
        "cycle 1000 after the logger joined",
        Duration::from_secs(30),
        |s| s.seq >= joined.seq + 1000,
    );
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(logger.id() as i32, libc::SIGINT) };
    let logger = logger.wait_with_output().unwrap();
    assert_eq!(
        logger.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&logger.stderr)
    );
    let loop_run = loop_run.wait_with_output().unwrap();
    assert!(
        loop_run.status.success(),
        "{}",
        String::from_utf8_lossy(&loop_run.stderr)
    );

    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("late.csv.json")).unwrap())
            .unwrap();
    assert_eq!(report["end_reason"], "signal");
    let rows = read_logger_rows(&csv_path);
    assert!(
        rows.len() > 200,
        "only {} rows in a second at 1 kHz",
        rows.len()
    );
    assert_eq!(report["rows_written"].as_u64().unwrap(), rows.len() as u64);
    let seqs: Vec<u64> = rows.iter().map(|r| r.seq).collect();
    // It joined late and left early: a contiguous stretch of the middle.
    let plant = report::read_plant_csv(&dir.path().join("pair/plant-trajectory.csv")).unwrap();
    assert!(
        seqs[0] > 0 && *seqs.last().unwrap() < plant.len() as u64 - 1,
        "{:?}",
        (seqs[0], seqs.last())
    );
    assert!(
        seqs.windows(2).all(|w| w[1] == w[0] + 1),
        "gaps in what it recorded"
    );
    for (row, seq) in rows.iter().zip(&seqs) {
        assert_eq!(row.x[2], plant[*seq as usize].x[2]);
    }
}
