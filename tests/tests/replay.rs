//! Record and replay with real processes: a `bench pair --record` run
//! whose controller was made to miss samples replays identical through a
//! real controller-proc and offline; a changed φ diverges at the first
//! answered cycle and says so; truncated, foreign, newer and scenario-less
//! files are refused by name; a `logger-proc --record` of a loop replays
//! identical, or stops at the first seq it lost and says which.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use flexjoint_recording::{Meta, Recording, Row, Writer};
use integration_tests::{bin, pair};

struct Recorded {
    _run: tempfile::TempDir,
    path: PathBuf,
    rows: Vec<Row>,
}

/// One `bench pair --record` run, shared by the tests: every 40th answer
/// comes 2.5 ms late at 1 kHz, so the plant misses it and the controller,
/// finding a newer sample when it is done, never sees the one between
/// and coasts over it.
fn recorded() -> &'static Recorded {
    static RUN: OnceLock<Recorded> = OnceLock::new();
    RUN.get_or_init(|| {
        let _one = integration_tests::one_loop();
        let run = pair(
            "record",
            &[
                "--record",
                "--duration",
                "2",
                "--controller-extra",
                "--inject-delay-us 2500 --inject-every 40",
            ],
        );
        assert!(run.ok, "{}", run.stderr);
        assert!(
            run.summary.plant.deadline_misses > 0,
            "no miss: {}",
            run.stderr
        );
        // Recording costs the cycle no allocation: the spools' rings were made
        // before it. (Past the warm-up: in the first cycles iceoryx2 still
        // allocates as it connects to the peer.)
        let a = &run.summary.allocations();
        assert_eq!((a.plant, a.controller), (0, Some(0)), "{a:?}");
        assert_eq!(a.plant_pool, a.plant_transport_loans, "{a:?}");
        let path = run.path().join("recording.fjr");
        for spool in ["plant.fjs", "controller.fjs"] {
            assert!(
                !run.path().join(spool).exists(),
                "{spool} left after the merge"
            );
        }
        let rec = Recording::open(&path).unwrap_or_else(|e| panic!("{e}; {}", run.stderr));
        let rows: Vec<Row> = rec.rows().unwrap().map(Result::unwrap).collect();
        Recorded {
            path,
            rows,
            _run: run.dir,
        }
    })
}

/// `bench replay ARGS…`: exit code, stdout, stderr.
fn replay(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(bin("bench"))
        .arg("replay")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn answered(rows: &[Row]) -> usize {
    rows.iter().filter(|r| r.answered()).count()
}

#[test]
fn the_recording_holds_every_cycle_and_the_controllers_gaps() {
    let r = recorded();
    assert_eq!(r.rows.len(), 2000, "one row per cycle");
    assert!(r.rows.iter().all(|row| !row.lost()), "nothing lost");
    let coasting: Vec<&Row> = r.rows.iter().filter(|row| row.coasted > 0).collect();
    assert!(
        !coasting.is_empty(),
        "the controller coasted over no sample: the test tool did not bite"
    );
    let unanswered = r.rows.len() - answered(&r.rows);
    let coasted: u32 = r.rows.iter().map(|row| row.coasted).sum();
    // Every seq the controller never saw is one it coasted over, but those
    // after its last answer.
    let last = r.rows.iter().rposition(Row::answered).unwrap();
    assert_eq!(
        unanswered - (r.rows.len() - 1 - last) - r.rows.iter().position(Row::answered).unwrap(),
        coasted as usize
    );
}

#[test]
fn a_run_with_misses_replays_identical_through_a_real_controller() {
    let r = recorded();
    let _one = integration_tests::one_loop();
    let (code, out, err) = replay(&[r.path.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}{err}");
    let n = answered(&r.rows);
    assert!(
        out.starts_with(&format!("identical, {n} cycles ({} skipped", 2000 - n)),
        "{out}{err}"
    );
}

#[test]
fn a_run_with_misses_replays_identical_offline() {
    let r = recorded();
    let (code, out, err) = replay(&[r.path.to_str().unwrap(), "--offline"]);
    assert_eq!(code, Some(0), "{out}{err}");
    let n = answered(&r.rows);
    assert!(
        out.starts_with(&format!("identical, {n} cycles")),
        "{out}{err}"
    );
}

#[test]
fn a_changed_phi_diverges_at_the_first_cycle_and_says_so() {
    let r = recorded();
    let first = r.rows.iter().find(|row| row.answered()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let _one = integration_tests::one_loop();
    for offline in [false, true] {
        let mut args = vec![r.path.to_str().unwrap(), "--phi", "20", "--out"];
        args.push(dir.path().to_str().unwrap());
        if offline {
            args.push("--offline");
        }
        let (code, out, err) = replay(&args);
        assert_eq!(code, Some(1), "{out}{err}");
        let said = format!("diverged at seq {}, u: recorded {:?}", first.seq, first.u);
        assert!(out.contains(&said), "offline {offline}: {out}{err}");
        assert!(err.contains("controller.phi: 10.0 → 20.0"), "{err}");
        for file in ["differences.csv", "replay.json", "replay.png"] {
            assert!(
                dir.path().join(file).is_file(),
                "{file} missing: {out}{err}"
            );
        }
        let doc: flexjoint_launch::replay::ReplayJson =
            common::report::document::read(&dir.path().join("replay.json")).unwrap();
        assert!(!doc.identical);
        let d = doc.first_divergence.expect("it diverged");
        assert_eq!((d.seq, d.signal.as_ref()), (first.seq, "u"), "{out}");
        let table = std::fs::read_to_string(dir.path().join("differences.csv")).unwrap();
        let u = table.lines().find(|l| l.starts_with("u,")).unwrap();
        let max: f64 = u.split(',').nth(1).unwrap().parse().unwrap();
        assert!(max > 0.0, "{table}");
    }
}

/// The recording's bytes, changed by `edit`, in a file of their own.
fn altered(name: &str, edit: impl FnOnce(&mut Vec<u8>)) -> (tempfile::TempDir, PathBuf) {
    let mut bytes = std::fs::read(&recorded().path).unwrap();
    edit(&mut bytes);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    std::fs::write(&path, bytes).unwrap();
    (dir, path)
}

fn assert_refused(path: &Path, needle: &str) {
    let (code, out, err) = replay(&[path.to_str().unwrap(), "--offline"]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(err.contains(needle), "{err}");
    assert!(err.contains(&path.display().to_string()), "{err}");
}

#[test]
fn a_truncated_foreign_newer_or_scenarioless_file_is_refused_by_name() {
    let (_d, cut) = altered("cut.fjr", |b| b.truncate(b.len() * 2 / 3));
    assert_refused(&cut, "truncated recording: no trailer after");
    let (_d, foreign) = altered("foreign.fjr", |b| b[..4].copy_from_slice(b"PK\x03\x04"));
    assert_refused(
        &foreign,
        "not a flexjoint recording (it starts with \"PK\\x03\\x04",
    );
    let (_d, newer) = altered("newer.fjr", |b| b[8] = 9);
    assert_refused(
        &newer,
        "recording format version 9, newer than this build reads",
    );
    let dir = tempfile::tempdir().unwrap();
    let bare = dir.path().join("bare.fjr");
    let mut w = Writer::create(&bare, &Meta::new("test", "p", 1000.0)).unwrap();
    w.push(&Row::new(0)).unwrap();
    w.finish().unwrap();
    assert_refused(&bare, "the recording carries no scenario");
    // A recording's rate is its own.
    let path = recorded().path.to_str().unwrap();
    let (code, _, err) = replay(&[path, "--rate", "500"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--rate: a recording's rate and length are its own (1000 Hz"),
        "{err}"
    );
    let other = dir.path().join("c.toml");
    let cfg = Command::new(bin("bench"))
        .args(["config", "--rate", "500"])
        .output()
        .unwrap();
    std::fs::write(&other, &cfg.stdout).unwrap();
    let (code, _, err) = replay(&[path, "--config", other.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("sim.rate = 500: the recording runs at 1000 Hz"),
        "{err}"
    );
}

#[test]
fn a_logger_recording_of_a_loop_replays_identical_or_stops_at_its_first_loss() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let prefix = format!("test-replay-logger-{}", std::process::id());
    let config = d.join("c.toml");
    let cfg = Command::new(bin("bench"))
        .args(["config", "--duration", "2"])
        .output()
        .unwrap();
    std::fs::write(&config, &cfg.stdout).unwrap();
    let fjr = d.join("l.fjr");
    let mut logger = Command::new(bin("logger-proc"))
        .args(["--prefix", &prefix, "--out"])
        .arg(d.join("l.csv"))
        .arg("--record")
        .arg(&fjr)
        .arg("--config")
        .arg(&config)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The loop starts once the logger has subscribed: its recording starts at seq 0.
    // (Lines before it, a dead node's clean-up say, do not matter here.)
    let mut lines = BufReader::new(logger.stderr.take().unwrap()).lines();
    let subscribed = lines
        .by_ref()
        .map_while(Result::ok)
        .find(|l| l.contains("subscribed to"));
    assert!(subscribed.is_some(), "the logger never said it subscribed");
    let pair = Command::new(bin("bench"))
        .args(["pair", "--prefix", &prefix, "--config"])
        .arg(&config)
        .arg("--out")
        .arg(d.join("run"))
        .output()
        .unwrap();
    assert!(
        pair.status.success(),
        "{}",
        String::from_utf8_lossy(&pair.stderr)
    );
    let said: Vec<String> = lines.map(Result::unwrap).collect();
    assert!(logger.wait().unwrap().success(), "{said:?}");
    let rec = Recording::open(&fjr).unwrap();
    assert_eq!(
        (rec.meta.source.as_str(), rec.trailer.first_seq),
        ("logger-proc", 0)
    );
    let rows: Vec<Row> = rec.rows().unwrap().map(Result::unwrap).collect();
    let (code, out, err) = replay(&[fjr.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{out}{err}");
    match rows.iter().position(Row::lost) {
        None => {
            let n = answered(&rows);
            assert!(out.starts_with(&format!("identical, {n} cycles")), "{out}");
        }
        Some(at) => {
            let n = answered(&rows[..at]);
            assert!(out.starts_with(&format!("identical, {n} cycles")), "{out}");
            let stop = format!("stopped at seq {}, which the recording lost", rows[at].seq);
            assert!(out.contains(&stop), "{out}");
        }
    }
}

#[test]
fn a_record_file_that_cannot_be_created_is_refused_by_name() {
    let bad = "/no/such/folder/x.fjs";
    let why = format!("--record: cannot create {bad}: No such file");
    for exe in ["plant-proc", "controller-proc"] {
        let exe = bin(exe);
        integration_tests::assert_refused(
            exe.to_str().unwrap(),
            &[(["--record", bad], why.as_str())],
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("l.csv");
    let mut logger = Command::new(bin("logger-proc"));
    logger.args(["--out", csv.to_str().unwrap(), "--record", bad]);
    let (code, err) = integration_tests::outcome(&mut logger);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("--record {bad}: No such file")),
        "{err}"
    );
}
