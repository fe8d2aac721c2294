//! Results that cannot be written: a full disk and a read-only folder, made
//! without mounting anything, so that these tests run on any Linux machine
//! and as any user.
//!
//! - *Full*: a file-size limit (`RLIMIT_FSIZE`) put on the running
//!   processes with prlimit(2) once the loop cycles. Not before: iceoryx2
//!   sizes its shared memory with ftruncate, which the limit would refuse.
//!   The processes start with SIGXFSZ ignored (an ignored signal stays so
//!   through exec), so a write past the limit fails with EFBIG ("File too
//!   large") instead of killing them. [`FILE_LIMIT`] lets every report and
//!   histogram through and no trajectory or plot: which files fail is known.
//! - *Read-only*: a folder of mode 0555. A root process would write there
//!   anyway through `CAP_DAC_OVERRIDE`, so the processes start with it and
//!   `CAP_DAC_READ_SEARCH` dropped from their bounding set (for a root
//!   process exec grants the bounding set); a probe shows the folder
//!   refuses a write before each test relies on it.
//!
//! The loop's results still reach the screen, each file that could not be
//! written is named with the OS error, those that fit are there and
//! complete, and the exit code is 1. `bench pair` refuses a read-only
//! results folder before anything starts.

use std::collections::BTreeSet;
use std::io;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::channel::{self, Kind, ServiceNames};
use common::msg::{flags, PlantState};
use common::report::{self, Leg};
use integration_tests::bin;

/// What a file may grow to on the "full disk": each report and histogram
/// (at most 6 KiB) fits, no CSV (≥ 100 bytes a row, 400 rows) or plot does.
const FILE_LIMIT: u64 = 16 * 1024;

/// 400 cycles at 200 Hz: two seconds in which the test puts the limit on
/// the running processes, each cycle long enough that a VM's stall rarely
/// misses one (and a miss changes nothing here).
const LOOP: [&str; 4] = ["--rate", "200", "--duration", "2"];
const CYCLES: u64 = 400;

/// How long the loop has to show its first answered cycle.
const START_WITHIN: Duration = Duration::from_secs(30);

/// What stops the results from being written.
#[derive(Clone, Copy)]
enum Trouble {
    /// Files may grow to this many bytes, from the loop's first cycles on.
    FileLimit(u64),
    /// The results folder is read-only for the processes ([`ReadOnly`]).
    ReadOnly,
}

impl Trouble {
    /// Prepares `cmd` to meet this trouble; [`Trouble::follow`] finishes it.
    fn prepare(self, cmd: &mut Command) -> &mut Command {
        match self {
            Trouble::FileLimit(_) => ignore_sigxfsz(cmd),
            Trouble::ReadOnly => without_dac_override(cmd),
        }
    }

    /// Once the processes run: the file-size limit on each of `pids()`.
    fn follow(self, prefix: &str, pids: impl Fn() -> Vec<u32>) {
        if let Trouble::FileLimit(bytes) = self {
            limit_once_cycling(prefix, bytes, pids);
        }
    }
}

/// `cmd` starts with SIGXFSZ ignored: a write past the file-size limit fails
/// with EFBIG instead of killing the process.
fn ignore_sigxfsz(cmd: &mut Command) -> &mut Command {
    // SAFETY: signal(2) is async-signal-safe and touches nothing of the parent's.
    unsafe {
        cmd.pre_exec(|| {
            if libc::signal(libc::SIGXFSZ, libc::SIG_IGN) == libc::SIG_ERR {
                return Err(io::Error::last_os_error());
            }
            Ok(())
        })
    }
}

const CAP_DAC_OVERRIDE: libc::c_ulong = 1;
const CAP_DAC_READ_SEARCH: libc::c_ulong = 2;

/// `cmd` starts without the capabilities that let root write anywhere:
/// dropped from the bounding set, which is what a root process's exec
/// grants (any other user has none of them to drop).
fn without_dac_override(cmd: &mut Command) -> &mut Command {
    // SAFETY: prctl(2) is a plain system call, async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            if libc::geteuid() != 0 {
                return Ok(());
            }
            libc::prctl(
                libc::PR_CAP_AMBIENT,
                libc::PR_CAP_AMBIENT_CLEAR_ALL,
                0,
                0,
                0,
            );
            for cap in [CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH] {
                if libc::prctl(libc::PR_CAPBSET_READ, cap, 0, 0, 0) == 1
                    && libc::prctl(libc::PR_CAPBSET_DROP, cap, 0, 0, 0) != 0
                {
                    return Err(io::Error::last_os_error());
                }
            }
            Ok(())
        })
    }
}

fn spawn(cmd: &mut Command, trouble: Trouble) -> Child {
    let why = match trouble {
        Trouble::FileLimit(_) => "with SIGXFSZ ignored",
        Trouble::ReadOnly => "without CAP_DAC_OVERRIDE, which needs CAP_SETPCAP",
    };
    trouble
        .prepare(cmd)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {:?} {why}: {e}", cmd.get_program()))
}

/// A temporary folder of mode 0555: no process started
/// [`without_dac_override`] may create anything in it.
struct ReadOnly(tempfile::TempDir);

impl ReadOnly {
    /// Fails the test, naming why, when the folder would take a file.
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        std::fs::set_permissions(dir.path(), std::fs::Permissions::from_mode(0o555)).unwrap();
        let ro = Self(dir);
        let probe = ro.path().join("probe");
        let wrote = without_dac_override(Command::new("touch").arg(&probe))
            .stderr(Stdio::null())
            .status()
            .unwrap_or_else(|e| panic!("touch (the probe of the read-only folder): {e}"))
            .success();
        assert!(
            !wrote && !probe.exists(),
            "{} (mode 0555) took a file from a process without CAP_DAC_OVERRIDE: this machine cannot give the test a read-only folder",
            ro.path().display()
        );
        ro
    }

    fn path(&self) -> &Path {
        self.0.path()
    }
}

impl Drop for ReadOnly {
    fn drop(&mut self) {
        // Writable again, so that TempDir can remove it as any user.
        let _ = std::fs::set_permissions(self.path(), std::fs::Permissions::from_mode(0o700));
    }
}

/// Once the loop on `prefix` has answered a cycle (every shared-memory
/// segment and connection of the loop exists), limits the size of the files
/// of each of `pids()`; returns once the plant has published a state after
/// that, so the limit was in force before any result file was written.
fn limit_once_cycling(prefix: &str, bytes: u64, pids: impl Fn() -> Vec<u32>) {
    let names = ServiceNames::new(prefix).unwrap();
    let node = channel::node("test-bad-outputs").unwrap();
    let service = channel::pubsub::<PlantState>(&node, &names.plant_state, Kind::Observation)
        .unwrap_or_else(|e| panic!("{e}"));
    let states = channel::subscriber(&service, channel::OBSERVER_BUFFER).unwrap();
    let give_up = Instant::now() + START_WITHIN;
    // Polls (iceoryx2 subscribers have no blocking receive) until `want`.
    let wait_for = |want: &dyn Fn(&PlantState) -> bool, what: &str| loop {
        while let Some(s) = states.receive().unwrap() {
            if want(&s) {
                return;
            }
        }
        assert!(
            Instant::now() < give_up,
            "no {what} on '{}' within {START_WITHIN:?}",
            names.plant_state
        );
        std::thread::sleep(Duration::from_millis(1));
    };
    wait_for(&|s| s.flags & flags::MISS == 0, "answered cycle");
    for pid in pids() {
        limit_file_size(pid, bytes);
    }
    // Everything published before the limit is queued by now: what comes
    // after these was published after it.
    while states.receive().unwrap().is_some() {}
    wait_for(
        &|_| true,
        "plant state after the file-size limit was set (did the loop end first?)",
    );
}

/// prlimit(2): files of process `pid` may grow to `bytes` (its hard limit kept).
fn limit_file_size(pid: u32, bytes: u64) {
    let mut old = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    let pid = pid as libc::pid_t;
    // SAFETY: valid pointers to rlimit values for the duration of the call.
    let got = unsafe { libc::prlimit(pid, libc::RLIMIT_FSIZE, std::ptr::null(), &mut old) };
    assert_eq!(got, 0, "prlimit({pid}): {}", io::Error::last_os_error());
    let new = libc::rlimit {
        rlim_cur: bytes.min(old.rlim_max),
        rlim_max: old.rlim_max,
    };
    // SAFETY: as above.
    let set = unsafe { libc::prlimit(pid, libc::RLIMIT_FSIZE, &new, std::ptr::null_mut()) };
    assert_eq!(set, 0, "prlimit({pid}): {}", io::Error::last_os_error());
}

/// The live children of process `parent`, with their names.
fn children_of(parent: u32) -> Vec<(u32, String)> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue; // gone meanwhile
        };
        // "pid (comm) state ppid …": comm may hold anything but ends at the last ')'.
        let Some((head, tail)) = stat.rsplit_once(')') else {
            continue;
        };
        let ppid = tail.split_whitespace().nth(1).and_then(|p| p.parse().ok());
        if ppid == Some(parent) {
            let comm = head.split_once('(').map_or("", |(_, c)| c).to_string();
            found.push((pid, comm));
        }
    }
    found
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Starts controller-proc, then plant-proc, on one fresh prefix, each with
/// its own --out and `trouble`, and waits for both.
fn direct_pair(
    name: &str,
    plant_out: &Path,
    controller_out: &Path,
    trouble: Trouble,
) -> (Output, Output) {
    let prefix = format!("test-{name}-{}", std::process::id());
    let common = ["--prefix", &prefix];
    let controller = spawn(
        Command::new(bin("controller-proc"))
            .args(common)
            .args(LOOP)
            .args(["--core", "1", "--out"])
            .arg(controller_out)
            .stdin(Stdio::null())
            .stderr(Stdio::piped()),
        trouble,
    );
    let plant = spawn(
        Command::new(bin("plant-proc"))
            .args(common)
            .args(LOOP)
            .args(["--core", "0", "--out"])
            .arg(plant_out)
            // Only the results files: no flight-recorder dumps of this VM's stalls.
            .args(["--blackbox-s", "0"])
            .stdin(Stdio::null())
            .stderr(Stdio::piped()),
        trouble,
    );
    trouble.follow(&prefix, || vec![controller.id(), plant.id()]);
    (
        plant.wait_with_output().unwrap(),
        controller.wait_with_output().unwrap(),
    )
}

/// `<process>: error: cannot write <dir>/<file>: <why>` is on its stderr.
fn names_failure(stderr: &str, process: &str, path: &Path, why: &str) -> bool {
    let head = format!("{process}: error: cannot write {}: {why}", path.display());
    stderr.lines().any(|l| l.starts_with(&head))
}

const TOO_LARGE: &str = "File too large (os error 27)";
const DENIED: &str = "Permission denied (os error 13)";

fn hgrm(leg: &Leg) -> String {
    format!("{leg}.hgrm")
}

fn read_json(path: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A complete histogram file: its header, and its closing summary lines.
fn assert_complete_hgrm(path: &Path) {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        t.contains("Percentile") && t.contains("#[Buckets"),
        "{} incomplete:\n{t}",
        path.display()
    );
}

/// The names of the files in `dir`.
fn listing(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn plant_and_controller_on_full_disks_write_the_small_files_and_name_the_csv() {
    let _one = integration_tests::one_loop();
    let (pd, cd) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (pd, cd) = (pd.path(), cd.path());
    let (plant, controller) = direct_pair("full-disk", pd, cd, Trouble::FileLimit(FILE_LIMIT));
    let (pe, ce) = (text(&plant.stderr), text(&controller.stderr));

    // The loop's results reached the screen, before and whatever the writes.
    assert!(
        pe.contains(&format!("plant-proc: {CYCLES} cycles at 200 Hz")),
        "{pe}"
    );
    assert!(
        ce.contains("controller-proc: ") && ce.contains("samples answered"),
        "{ce}"
    );
    // The CSV is named with the OS error, and removed (a file that is there is complete).
    let csv = pd.join(report::PLANT_TRAJECTORY);
    assert!(names_failure(&pe, "plant-proc", &csv, TOO_LARGE), "{pe}");
    assert!(!csv.exists(), "the incomplete CSV is left");
    let tel = cd.join(report::CONTROLLER_TELEMETRY);
    assert!(
        names_failure(&ce, "controller-proc", &tel, TOO_LARGE),
        "{ce}"
    );
    assert!(!tel.exists(), "the incomplete CSV is left");
    // Exit code 1, after everything else was written, complete.
    assert_eq!(plant.status.code(), Some(1), "{pe}");
    assert_eq!(controller.status.code(), Some(1), "{ce}");
    assert_eq!(pe.matches("cannot write").count(), 1, "only the CSV: {pe}");
    assert_eq!(ce.matches("cannot write").count(), 1, "only the CSV: {ce}");
    let rep = read_json(&pd.join(report::PLANT_REPORT));
    assert_eq!(rep["cycles"], CYCLES);
    for leg in &report::PLANT_HISTOGRAMS {
        assert_complete_hgrm(&pd.join(hgrm(leg)));
    }
    let rep = read_json(&cd.join(report::CONTROLLER_REPORT));
    assert!(rep["answered"].as_u64().unwrap() > 0, "{rep}");
    for leg in &report::CONTROLLER_HISTOGRAMS {
        assert_complete_hgrm(&cd.join(hgrm(leg)));
    }
    // Nothing else: the product's own lists, less the CSVs.
    let without = |files: Vec<String>, csv: &str| -> BTreeSet<String> {
        files.into_iter().filter(|f| f != csv).collect()
    };
    assert_eq!(
        listing(pd),
        without(report::plant_files(), report::PLANT_TRAJECTORY)
    );
    assert_eq!(
        listing(cd),
        without(report::controller_files(), report::CONTROLLER_TELEMETRY)
    );
}

#[test]
fn plant_and_controller_on_a_read_only_folder_name_every_file_and_exit_1() {
    let _one = integration_tests::one_loop();
    let ro = ReadOnly::new();
    let dir = ro.path();
    let (plant, controller) = direct_pair("read-only", dir, dir, Trouble::ReadOnly);
    let (pe, ce) = (text(&plant.stderr), text(&controller.stderr));
    assert!(
        pe.contains(&format!("plant-proc: {CYCLES} cycles at 200 Hz")),
        "{pe}"
    );
    assert!(ce.contains("samples answered"), "{ce}");
    for f in report::plant_files() {
        assert!(
            names_failure(&pe, "plant-proc", &dir.join(&f), DENIED),
            "{f}: {pe}"
        );
    }
    for f in report::controller_files() {
        assert!(
            names_failure(&ce, "controller-proc", &dir.join(&f), DENIED),
            "{f}: {ce}"
        );
    }
    // The report comes first: the order of the attempts is small to big.
    let first = pe.lines().find(|l| l.contains("cannot write")).unwrap();
    assert!(first.contains(report::PLANT_REPORT), "{pe}");
    assert_eq!(plant.status.code(), Some(1), "{pe}");
    assert_eq!(controller.status.code(), Some(1), "{ce}");
    assert!(listing(dir).is_empty(), "{:?}", listing(dir));
}

/// `bench pair` on a fresh prefix into `out`, meeting `trouble` (the
/// file-size limit on bench pair and both its children), run to its end.
fn bench_pair(out: &Path, name: &str, trouble: Trouble) -> Output {
    let prefix = format!("test-{name}-{}", std::process::id());
    let run = spawn(
        Command::new(bin("bench"))
            .args(["pair", "--prefix", &prefix])
            .args(LOOP)
            // No safe state, so no flight-recorder dump: the files are known.
            .args(["--safe-after", "0", "--out"])
            .arg(out)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
        trouble,
    );
    let bench = run.id();
    trouble.follow(&prefix, || {
        let children = children_of(bench);
        let names: BTreeSet<&str> = children.iter().map(|(_, n)| n.as_str()).collect();
        assert_eq!(
            names,
            BTreeSet::from(["controller-proc", "plant-proc"]),
            "bench pair's children: {children:?}"
        );
        std::iter::once(bench)
            .chain(children.iter().map(|(p, _)| *p))
            .collect()
    });
    run.wait_with_output().unwrap()
}

/// A file that is there is complete.
fn assert_complete(path: &Path) {
    let name = path.file_name().unwrap().to_str().unwrap();
    if name.ends_with(".json") {
        read_json(path);
    } else if name.ends_with(".hgrm") {
        assert_complete_hgrm(path);
    } else if name.ends_with(".toml") || name.ends_with(".log") {
        let t = std::fs::read_to_string(path).unwrap();
        assert!(t.ends_with('\n'), "{name} cut short:\n{t}");
    } else {
        panic!("{name}: not expected to fit in {FILE_LIMIT} bytes");
    }
}

#[test]
fn bench_pair_on_a_full_disk_prints_what_it_has_and_names_what_is_missing() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let run = bench_pair(out, "pair-full-disk", Trouble::FileLimit(FILE_LIMIT));
    let (stdout, stderr) = (text(&run.stdout), text(&run.stderr));
    let both = format!("stdout:\n{stdout}\nstderr:\n{stderr}");
    assert_eq!(run.status.code(), Some(1), "{both}");
    // Each process's status and summary line reached the screen.
    assert!(
        stderr.contains("--- plant-proc (exit status 1)")
            && stderr.contains("--- controller-proc (exit status 1)"),
        "{both}"
    );
    assert!(
        stderr.contains(&format!("plant-proc: {CYCLES} cycles at 200 Hz")),
        "{both}"
    );
    assert!(stderr.contains("samples answered"), "{both}");
    // The plant's report fits: the whole table.
    assert!(
        stdout.contains(&format!("bench pair: {CYCLES} cycles at 200")),
        "{both}"
    );
    assert!(stdout.contains("round_trip"), "{both}");
    // Every file is either there and complete, or named as not written:
    // the CSVs and the latency plot, too big. Without the plant's
    // trajectory there is nothing to join or draw: no trajectory.csv, no
    // response.png, and none is named.
    let last = stderr
        .lines()
        .rfind(|l| l.starts_with("bench: error:"))
        .unwrap_or_else(|| panic!("no final error: {both}"));
    assert!(last.contains("files not written: "), "{both}");
    let named = |f: &str| last.contains(&out.join(f).display().to_string());
    let too_big = [
        report::PLANT_TRAJECTORY,
        report::CONTROLLER_TELEMETRY,
        report::LATENCY_PLOT,
    ];
    for f in too_big {
        assert!(!out.join(f).exists(), "{f} is there: {both}");
        assert!(named(f), "{f} is missing but not named: {both}");
    }
    for f in [report::PAIR_TRAJECTORY, report::RESPONSE_PLOT] {
        assert!(!out.join(f).exists() && !named(f), "{f}: {both}");
    }
    let mut fits: BTreeSet<String> = report::plant_files()
        .into_iter()
        .chain(report::controller_files())
        .chain(
            [
                report::PAIR_SUMMARY,
                report::CONFIG,
                report::SPEC,
                report::PLANT_LOG,
                report::CONTROLLER_LOG,
            ]
            .map(String::from),
        )
        .collect();
    fits.retain(|f| !too_big.contains(&f.as_str()));
    for f in &fits {
        assert_complete(&out.join(f));
        assert!(!named(f), "{f} is there but named missing: {both}");
    }
    assert_eq!(listing(out), fits, "{both}");
    assert_eq!(
        last.matches(&format!("{}/", out.display())).count(),
        too_big.len(),
        "named beyond the files too big: {both}"
    );
}

#[test]
fn bench_pair_keeps_the_children_s_words_when_not_even_their_logs_fit() {
    let _one = integration_tests::one_loop();
    // No file may grow once the loop cycles: config.toml and spec.toml
    // were written before, the logs stop at their start-up lines. Both
    // children run and report: bench pair reads their stderr itself.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path();
    let run = bench_pair(out, "pair-no-room", Trouble::FileLimit(0));
    let (stdout, stderr) = (text(&run.stdout), text(&run.stderr));
    let both = format!("stdout:\n{stdout}\nstderr:\n{stderr}");
    assert_eq!(run.status.code(), Some(1), "{both}");
    assert!(
        stderr.contains("--- plant-proc (exit status 1) ---"),
        "{both}"
    );
    assert!(
        stderr.contains("--- controller-proc (exit status 1) ---"),
        "{both}"
    );
    assert!(
        stderr.contains(&format!("plant-proc: {CYCLES} cycles at 200 Hz")),
        "{both}"
    );
    assert!(stderr.contains("samples answered"), "{both}");
    assert!(
        stderr.contains(&format!(
            "plant-proc: error: cannot write {}: {TOO_LARGE}",
            out.join(report::PLANT_REPORT).display()
        )),
        "{both}"
    );
    for log in [report::PLANT_LOG, report::CONTROLLER_LOG] {
        assert!(
            stderr.contains(&format!("{log}: {TOO_LARGE}")),
            "{log}: {both}"
        );
    }
}

#[test]
fn bench_pair_refuses_a_read_only_results_folder_before_the_start() {
    let ro = ReadOnly::new();
    for out in [ro.path().to_path_buf(), ro.path().join("sub")] {
        let run = bench_pair(&out, "pair-read-only", Trouble::ReadOnly);
        let stderr = text(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{}: {stderr}", out.display());
        assert!(
            stderr.contains(&format!("--out {}: cannot", out.display())) && stderr.contains(DENIED),
            "{}: {stderr}",
            out.display()
        );
        assert!(
            !stderr.contains("plant-proc"),
            "a process started: {stderr}"
        );
    }
    assert!(listing(ro.path()).is_empty());
}
