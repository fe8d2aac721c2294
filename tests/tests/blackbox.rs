//! The plant's flight recorder with real processes: a controller frozen
//! with SIGSTOP until the plant is safe leaves `blackbox-<seq>.csv` with
//! the cycles before the incident; a quiet run leaves none; the number of
//! dumps is bounded, the first kept.
//!
//! 200 Hz, a 4.5 ms budget, `--safe-after 20` (100 ms without an answer)
//! and `--rt` (SCHED_FIFO where allowed, so that builds on the other core
//! do not starve the loop): this VM's own stalls rarely reach that, so the
//! incidents are the ones the test makes.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::msg::flags;
use common::report::PlantReport;
use integration_tests::{assert_refused, bin, signal};

const SAFE_AFTER: u64 = 20;
/// `--blackbox-s` 2 and `--blackbox-after-s` 0.5 (the defaults) at 200 Hz.
const BEFORE: u64 = 400;
const AFTER: u64 = 100;

struct Loop {
    prefix: String,
    controller: Child,
    plant: Child,
    out: tempfile::TempDir,
}

/// controller-proc and plant-proc at 200 Hz for `seconds`, the plant with
/// `--out` and `extra`.
fn start(tag: &str, seconds: &str, extra: &[&str]) -> Loop {
    let prefix = format!("test-blackbox-{tag}-{}", std::process::id());
    let out = tempfile::tempdir().unwrap();
    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--rate", "200", "--rt"])
        // Frozen for longer than the default 1 s, it would take the plant for gone.
        .args(["--plant-timeout", "30"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--core", "0", "--rate", "200", "--rt"])
        .args(["--budget-us", "4500"])
        .args(["--duration", seconds, "--out"])
        .arg(out.path())
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    Loop {
        prefix,
        controller,
        plant,
        out,
    }
}

impl Loop {
    /// Returns once the loop has answered a cycle past the recorder's
    /// window (and the 200 warm-up cycles): a dump then holds its full
    /// window of cycles, answered before the incident.
    fn running(&self) {
        integration_tests::wait_for_plant_state(
            &self.prefix,
            &format!("answered cycle past {BEFORE}"),
            Duration::from_secs(30),
            integration_tests::answered_at_or_after(BEFORE),
        );
    }

    /// Returns once the plant answers again outside its safe state (after
    /// `--resume-after` valid answers), so that a new freeze is a new incident.
    fn out_of_the_safe_state(&self) {
        integration_tests::wait_for_plant_state(
            &self.prefix,
            "answered cycle out of the safe state",
            Duration::from_secs(30),
            |s| s.flags & (flags::MISS | flags::SAFE) == 0,
        );
    }

    /// Waits for both; the plant's stderr and report.
    fn end(self) -> (String, PlantReport, tempfile::TempDir) {
        let plant = self.plant.wait_with_output().unwrap();
        let mut controller = self.controller;
        controller.wait().unwrap();
        let err = String::from_utf8_lossy(&plant.stderr).into_owned();
        assert!(plant.status.success(), "plant-proc: {err}");
        let text = std::fs::read_to_string(self.out.path().join("plant.json"))
            .unwrap_or_else(|e| panic!("plant.json: {e}; {err}"));
        (err, serde_json::from_str(&text).unwrap(), self.out)
    }

    /// Freezes the controller until a dump not in `known` appears (or the
    /// plant ends), then lets it go on; the new dump's name.
    fn freeze_until_a_dump(&mut self, known: &BTreeSet<String>) -> Option<String> {
        signal(&self.controller, libc::SIGSTOP);
        let started = Instant::now();
        let found = loop {
            let new = dumps_in(self.out.path()).difference(known).next().cloned();
            let ended = self.plant.try_wait().unwrap().is_some();
            if new.is_some() || ended || started.elapsed() > Duration::from_secs(60) {
                break new;
            }
            // A poll of the folder, bounded by the 60 s above.
            std::thread::sleep(Duration::from_millis(20));
        };
        signal(&self.controller, libc::SIGCONT);
        found
    }

    /// Freezes the controller for `ms`.
    fn freeze_for(&self, ms: u64) {
        signal(&self.controller, libc::SIGSTOP);
        // The scenario: a controller silent for this long.
        std::thread::sleep(Duration::from_millis(ms));
        signal(&self.controller, libc::SIGCONT);
    }
}

fn dumps_in(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with("blackbox-") && n.ends_with(".csv"))
        .collect()
}

/// One dump row: its seq, flags by name and miss cause.
#[derive(Debug)]
struct Row {
    seq: u64,
    flags: String,
    cause: String,
}

impl Row {
    fn has(&self, flag: &str) -> bool {
        self.flags.split('|').any(|f| f == flag)
    }
}

fn read_dump(path: &Path) -> Vec<Row> {
    let mut csv = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header = csv.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (seq, fl, cause) = (col("seq"), col("flags"), col("miss_cause"));
    assert_eq!(header.len(), 29, "{header:?}");
    csv.records()
        .map(|r| {
            let r = r.unwrap();
            Row {
                seq: r[seq].parse().unwrap(),
                flags: r[fl].to_string(),
                cause: r[cause].to_string(),
            }
        })
        .collect()
}

/// Every dump the report lists is a file of consecutive cycles around its
/// incident, and no other dump is in the folder; the rows of each file.
fn check_dumps(rep: &PlantReport, dir: &Path) -> Vec<(String, Vec<Row>)> {
    let b = &rep.blackbox;
    assert_eq!((b.before_cycles, b.after_cycles), (BEFORE, AFTER), "{b:?}");
    let listed: BTreeSet<String> = b.dumps.iter().map(|d| d.file.clone()).collect();
    assert_eq!(listed, dumps_in(dir), "the report lists the folder's dumps");
    let mut all = Vec::new();
    for d in &b.dumps {
        assert_eq!(d.error, None, "{d:?}");
        assert_eq!(d.file, format!("blackbox-{}.csv", d.incident_seq));
        let rows = read_dump(&dir.join(&d.file));
        let seqs: Vec<u64> = rows.iter().map(|r| r.seq).collect();
        assert_eq!(
            seqs,
            (d.first_seq..=d.last_seq).collect::<Vec<_>>(),
            "{}: consecutive cycles",
            d.file
        );
        assert_eq!(rows.len() as u64, d.rows);
        assert!(d.first_seq + BEFORE >= d.incident_seq, "{d:?}");
        let run_end = rep.cycles - 1;
        assert!(
            d.last_seq >= d.incident_seq + AFTER || d.last_seq == run_end,
            "{d:?}: ends before its post-trigger window, run end {run_end}"
        );
        if d.incident == "safe_state" {
            let at = &rows[(d.incident_seq - d.first_seq) as usize];
            assert!(at.has("SAFE"), "{}: incident row {at:?}", d.file);
        }
        all.push((d.file.clone(), rows));
    }
    all
}

#[test]
fn a_frozen_controller_leaves_a_dump_of_the_cycles_before_the_safe_state() {
    let _one = integration_tests::one_loop();
    let mut lp = start(
        "frozen",
        // 800 cycles: the freeze starts past 400, its dump is whole by 520.
        "4",
        &["--safe-after", "20", "--blackbox-dumps", "100"],
    );
    lp.running();
    let known = dumps_in(lp.out.path());
    let frozen = lp.freeze_until_a_dump(&known);
    let (err, rep, out) = lp.end();
    let frozen = frozen.unwrap_or_else(|| panic!("no dump while the controller was frozen: {err}"));
    let dumps = check_dumps(&rep, out.path());
    assert!(
        err.contains(&format!("plant-proc: blackbox: {frozen}: safe_state")),
        "the plant names the dump: {err}"
    );
    let d = rep
        .blackbox
        .dumps
        .iter()
        .find(|d| d.file == frozen)
        .unwrap();
    assert_eq!(d.incident, "safe_state", "{d:?}");
    let rows = &dumps.iter().find(|(f, _)| *f == frozen).unwrap().1;
    let at = (d.incident_seq - d.first_seq) as usize;
    assert!(
        at as u64 >= SAFE_AFTER - 1,
        "{d:?}: the misses before it are in the dump"
    );
    let (before, incident) = (&rows[at + 1 - SAFE_AFTER as usize..at], &rows[at]);
    assert!(incident.has("MISS") && incident.has("SAFE"), "{incident:?}");
    for (i, r) in before.iter().enumerate() {
        assert!(r.has("MISS") && !r.has("SAFE"), "{r:?}");
        // The first may be the answer the freeze cut short (late, then any
        // cause); a frozen controller answers none of the others. The
        // plant's own late wake-up is judged first: on this VM some may be that.
        assert!(
            i == 0 || r.cause == "no_answer" || r.cause == "plant_woke_late",
            "{r:?} in {before:?}"
        );
    }
    let silent = before.iter().filter(|r| r.cause == "no_answer").count();
    assert!(silent * 2 > before.len(), "{before:?}");
}

#[test]
fn a_run_without_incidents_writes_no_dump() {
    let _one = integration_tests::one_loop();
    // No safe state (0: never), so only a controller silent for 100 cycles
    // would be an incident.
    let (err, rep, out) = start("quiet", "2", &["--safe-after", "0"]).end();
    assert_eq!(
        rep.blackbox.before_cycles, BEFORE,
        "the recorder was on: {err}"
    );
    assert_eq!(rep.blackbox.incidents, 0, "{:?}", rep.blackbox);
    assert!(rep.blackbox.dumps.is_empty(), "{:?}", rep.blackbox);
    assert!(dumps_in(out.path()).is_empty());
    assert!(!err.contains("blackbox-"), "{err}");
}

#[test]
fn with_one_dump_allowed_the_first_of_two_incidents_is_kept() {
    let _one = integration_tests::one_loop();
    let mut lp = start(
        "bounded",
        // 1200 cycles: the second freeze is over by about 800.
        "6",
        &["--safe-after", "20", "--blackbox-dumps", "1"],
    );
    lp.running();
    let first = lp.freeze_until_a_dump(&BTreeSet::new());
    if first.is_some() {
        // Answers again: the plant leaves its safe state after 10 of them.
        lp.out_of_the_safe_state();
        lp.freeze_for(1000);
    }
    let (err, rep, out) = lp.end();
    let first = first.unwrap_or_else(|| panic!("no dump of the first freeze: {err}"));
    check_dumps(&rep, out.path());
    let b = &rep.blackbox;
    let files: Vec<&str> = b.dumps.iter().map(|d| d.file.as_str()).collect();
    assert_eq!(files, [first.as_str()], "{b:?}");
    assert!(b.incidents >= 2 && b.over_limit >= 1, "{b:?}");
    assert_eq!(
        b.incidents,
        b.dumps[0].incidents + b.over_limit + b.writer_busy
    );
    assert!(err.contains("past --blackbox-dumps 1"), "{err}");
}

#[test]
fn the_flight_recorder_flags_are_checked() {
    let plant = bin("plant-proc");
    assert_refused(
        plant.to_str().unwrap(),
        &[
            (["--blackbox-s", "-1"], "--blackbox-s -1: must be"),
            (["--blackbox-s", "NaN"], "--blackbox-s NaN: must be"),
            (
                ["--blackbox-after-s", "inf"],
                "--blackbox-after-s inf: must be",
            ),
            (
                ["--blackbox-dumps", "1001"],
                "--blackbox-dumps 1001: must be at most 1000",
            ),
        ],
    );
}

#[test]
fn bench_pair_lists_the_dumps_in_its_summary() {
    let _one = integration_tests::one_loop();
    // Every answer computed for 8 ms at 200 Hz against a 2 ms budget: every
    // cycle misses, so the watchdog enters its safe state at the third
    // cycle, whatever the machine does.
    let run = integration_tests::pair(
        "blackbox-summary",
        &[
            "--rate",
            "200",
            "--duration",
            "1",
            "--budget-us",
            "2000",
            "--controller-extra",
            "--inject-delay-us 8000 --inject-every 1",
        ],
    );
    assert!(run.ok, "{}", run.stderr);
    let b = &run.summary.plant.blackbox;
    let first = b.dumps.first().expect("a dump of the safe state");
    assert_eq!(first.incident, "safe_state");
    assert_eq!(first.incident_seq, 2, "safe at the third miss in a row");
    assert!(first.error.is_none(), "{first:?}");
    assert!(
        run.path().join(&first.file).is_file(),
        "{} missing",
        first.file
    );
    assert_eq!(
        run.json["plant"]["blackbox"]["dumps"][0]["file"],
        first.file.as_str()
    );
}
