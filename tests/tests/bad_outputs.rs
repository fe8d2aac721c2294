//! Results that cannot be written: a full disk and a read-only one (small
//! tmpfs mounts; where mounting is not allowed the tests fail, saying so).
//! The loop's results still reach the screen, each file that could not be
//! written is named with the OS error, those that fit are there and
//! complete, and the exit code is 1. `bench pair` refuses a read-only
//! results folder before anything starts.

use std::path::Path;
use std::process::{Command, Output, Stdio};

use common::report;
use integration_tests::bin;

/// The loops spin on both cores: one at a time.
static ONE_LOOP: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A tmpfs of `size` mounted on a fresh temporary folder, unmounted on drop.
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    /// Fails the test, naming why, when this process may not mount.
    fn mount(size: &str, read_only: bool) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::piped())
            .output();
        match status {
            Ok(o) if o.status.success() => {}
            Ok(o) => panic!(
                "this test needs to mount a tmpfs (root): {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ),
            Err(e) => panic!("this test needs mount(8): {e}"),
        }
        let fs = Self { dir };
        if read_only {
            let ro = Command::new("mount")
                .args(["-o", "remount,ro"])
                .arg(fs.path())
                .status()
                .unwrap();
            assert!(ro.success(), "remount ro failed");
        }
        fs
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount")
            .arg(self.path())
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            // Still busy (a child that has not quite gone): detach it.
            let _ = Command::new("umount").arg("-l").arg(self.path()).status();
        }
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Starts controller-proc, then plant-proc, on one fresh prefix, for 0.5 s
/// at 1 kHz, each with its own --out, and waits for both.
fn direct_pair(name: &str, plant_out: &Path, controller_out: &Path) -> (Output, Output) {
    let prefix = format!("test-{name}-{}", std::process::id());
    let common = ["--prefix", &prefix, "--duration", "0.5"];
    let controller = Command::new(bin("controller-proc"))
        .args(common)
        .args(["--core", "1", "--out"])
        .arg(controller_out)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(common)
        .args(["--core", "0", "--out"])
        .arg(plant_out)
        // Only the results files: no flight-recorder dumps of this VM's stalls.
        .args(["--blackbox-s", "0"])
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    (plant, controller.wait_with_output().unwrap())
}

/// `<process>: error: cannot write <dir>/<file>: <why>` is on its stderr.
fn names_failure(stderr: &str, process: &str, path: &Path, why: &str) -> bool {
    let head = format!("{process}: error: cannot write {}: {why}", path.display());
    stderr.lines().any(|l| l.starts_with(&head))
}

const PLANT_HGRMS: [&str; 4] = [
    "round_trip",
    "plant_to_controller",
    "controller_to_plant",
    "plant_wake_jitter",
];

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

#[test]
fn plant_and_controller_on_full_disks_write_the_small_files_and_name_the_csv() {
    let _one = ONE_LOOP.lock().unwrap_or_else(|e| e.into_inner());
    // Sizes in 4 KiB pages: the plant's report and four histograms take five
    // (each < 4 KiB), its 500-row trajectory ~23 KB, six more: 8 pages take
    // the small files, never the CSV. The controller's report and two
    // histograms take three of 4; its telemetry (~300 B a row) needs more.
    let (plant_fs, controller_fs) = (Tmpfs::mount("32k", false), Tmpfs::mount("16k", false));
    let (pd, cd) = (plant_fs.path(), controller_fs.path());
    let (plant, controller) = direct_pair("full-disk", pd, cd);
    let (pe, ce) = (text(&plant.stderr), text(&controller.stderr));

    // The loop's results reached the screen, before and whatever the writes.
    assert!(pe.contains("plant-proc: 500 cycles at 1000 Hz"), "{pe}");
    assert!(
        ce.contains("controller-proc: ") && ce.contains("samples answered"),
        "{ce}"
    );
    // The CSV is named with the OS error, and removed (a file that is there is complete).
    let csv = pd.join("plant-trajectory.csv");
    assert!(
        names_failure(&pe, "plant-proc", &csv, "No space left on device"),
        "{pe}"
    );
    assert!(!csv.exists(), "the incomplete CSV is left");
    let tel = cd.join("controller-telemetry.csv");
    assert!(
        names_failure(&ce, "controller-proc", &tel, "No space left on device"),
        "{ce}"
    );
    assert!(!tel.exists(), "the incomplete CSV is left");
    // Exit code 1, after everything else was written, complete.
    assert_eq!(plant.status.code(), Some(1), "{pe}");
    assert_eq!(controller.status.code(), Some(1), "{ce}");
    assert_eq!(pe.matches("cannot write").count(), 1, "only the CSV: {pe}");
    assert_eq!(ce.matches("cannot write").count(), 1, "only the CSV: {ce}");
    let rep = read_json(&pd.join("plant.json"));
    assert_eq!(rep["cycles"], 500);
    for h in PLANT_HGRMS {
        assert_complete_hgrm(&pd.join(format!("{h}.hgrm")));
    }
    let rep = read_json(&cd.join("controller.json"));
    assert!(rep["answered"].as_u64().unwrap() > 0, "{rep}");
    for h in ["compute", "controller_jitter"] {
        assert_complete_hgrm(&cd.join(format!("{h}.hgrm")));
    }
}

#[test]
fn plant_and_controller_on_a_read_only_disk_name_every_file_and_exit_1() {
    let _one = ONE_LOOP.lock().unwrap_or_else(|e| e.into_inner());
    let fs = Tmpfs::mount("64k", true);
    let dir = fs.path();
    let (plant, controller) = direct_pair("read-only", dir, dir);
    let (pe, ce) = (text(&plant.stderr), text(&controller.stderr));
    assert!(pe.contains("plant-proc: 500 cycles at 1000 Hz"), "{pe}");
    assert!(ce.contains("samples answered"), "{ce}");
    let ro = "Read-only file system";
    for f in ["plant.json", "plant-trajectory.csv"]
        .into_iter()
        .map(String::from)
        .chain(PLANT_HGRMS.iter().map(|h| format!("{h}.hgrm")))
    {
        assert!(
            names_failure(&pe, "plant-proc", &dir.join(&f), ro),
            "{f}: {pe}"
        );
    }
    for f in [
        "controller.json",
        "compute.hgrm",
        "controller_jitter.hgrm",
        "controller-telemetry.csv",
    ] {
        assert!(
            names_failure(&ce, "controller-proc", &dir.join(f), ro),
            "{f}: {ce}"
        );
    }
    // The report comes first: the order of the attempts is small to big.
    let first = pe.lines().find(|l| l.contains("cannot write")).unwrap();
    assert!(first.contains("plant.json"), "{pe}");
    assert_eq!(plant.status.code(), Some(1), "{pe}");
    assert_eq!(controller.status.code(), Some(1), "{ce}");
    assert_eq!(std::fs::read_dir(dir).unwrap().count(), 0);
}

fn bench_pair(out: &Path, name: &str) -> Output {
    Command::new(bin("bench"))
        .args(["pair", "--duration", "0.5", "--prefix"])
        .arg(format!("test-{name}-{}", std::process::id()))
        .arg("--out")
        .arg(out)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// The files plant-proc and controller-proc leave in bench pair's folder.
const CHILD_FILES: [&str; 10] = [
    "plant.json",
    "round_trip.hgrm",
    "plant_to_controller.hgrm",
    "controller_to_plant.hgrm",
    "plant_wake_jitter.hgrm",
    "plant-trajectory.csv",
    "controller.json",
    "compute.hgrm",
    "controller_jitter.hgrm",
    "controller-telemetry.csv",
];

/// A file that is there is complete.
fn assert_complete(path: &Path) {
    let name = path.file_name().unwrap().to_str().unwrap();
    if name.ends_with(".json") {
        read_json(path);
    } else if name.ends_with(".hgrm") {
        assert_complete_hgrm(path);
    } else if name == "plant-trajectory.csv" {
        assert_eq!(report::read_plant_csv(path).unwrap().len(), 500);
    } else if name == "controller-telemetry.csv" {
        report::read_telemetry_csv(path).unwrap();
    }
}

#[test]
fn bench_pair_on_a_full_disk_prints_what_it_has_and_names_what_is_missing() {
    let _one = ONE_LOOP.lock().unwrap_or_else(|e| e.into_inner());
    // 16 pages: config.toml, spec.toml, two logs, the children's eight small
    // files and the two CSVs (6 + 10 or more pages) do not all fit. Which file loses
    // the race for the last pages depends on the two processes' timing; the
    // test holds for every outcome.
    let fs = Tmpfs::mount("64k", false);
    let out = fs.path();
    let run = bench_pair(out, "pair-full-disk");
    let (stdout, stderr) = (text(&run.stdout), text(&run.stderr));
    let both = format!("stdout:\n{stdout}\nstderr:\n{stderr}");
    assert_eq!(run.status.code(), Some(1), "{both}");
    // Each process's status and summary line reached the screen.
    assert!(
        stderr.contains("--- plant-proc (exit status")
            && stderr.contains("--- controller-proc (exit status"),
        "{both}"
    );
    assert!(
        stderr.contains("plant-proc: 500 cycles at 1000 Hz"),
        "{both}"
    );
    assert!(stderr.contains("samples answered"), "{both}");
    // With the plant's report, the whole table.
    let plant_report = out.join("plant.json").is_file();
    if plant_report {
        assert!(stdout.contains("bench pair: 500 cycles at 1000"), "{both}");
        assert!(stdout.contains("round_trip"), "{both}");
    } else {
        assert!(stderr.contains("no summary"), "{both}");
    }
    // Every file is either there and complete or named as not written.
    let last = stderr
        .lines()
        .rfind(|l| l.starts_with("bench: error:"))
        .unwrap_or_else(|| panic!("no final error: {both}"));
    assert!(last.contains("files not written: "), "{both}");
    let named = |f: &str| last.contains(&out.join(f).display().to_string());
    let mut missing = 0;
    for f in CHILD_FILES
        .iter()
        .chain(&["summary.json", "trajectory.csv", "latency.png"])
    {
        let path = out.join(f);
        if path.exists() {
            assert_complete(&path);
            assert!(!named(f), "{f} is there but named missing: {both}");
        } else if CHILD_FILES.contains(f) || (*f == "summary.json" && plant_report) {
            missing += 1;
            assert!(named(f), "{f} is missing but not named: {both}");
        }
    }
    assert!(missing > 0, "everything fit in 64k? {both}");
    // And bench pair's own first files, written before the start.
    assert!(out.join("config.toml").is_file() && out.join("spec.toml").is_file());
}

#[test]
fn bench_pair_keeps_the_children_s_words_when_not_even_their_logs_fit() {
    let _one = ONE_LOOP.lock().unwrap_or_else(|e| e.into_inner());
    // Two pages: config.toml and spec.toml, and no room for a log. Both
    // children run and report: bench pair reads their stderr itself.
    let fs = Tmpfs::mount("8k", false);
    let out = fs.path();
    let run = bench_pair(out, "pair-no-room");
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
        stderr.contains("plant-proc: 500 cycles at 1000 Hz"),
        "{both}"
    );
    assert!(stderr.contains("samples answered"), "{both}");
    assert!(
        stderr.contains(&format!(
            "plant-proc: error: cannot write {}: No space left on device",
            out.join("plant.json").display()
        )),
        "{both}"
    );
    assert!(stderr.contains(".log: No space left on device"), "{both}");
}

#[test]
fn bench_pair_refuses_a_read_only_results_folder_before_the_start() {
    let fs = Tmpfs::mount("64k", true);
    for out in [fs.path().to_path_buf(), fs.path().join("sub")] {
        let started = std::time::Instant::now();
        let run = bench_pair(&out, "pair-read-only");
        let stderr = text(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{}: {stderr}", out.display());
        assert!(
            stderr.contains(&format!("--out {}: cannot", out.display()))
                && stderr.contains("Read-only file system"),
            "{}: {stderr}",
            out.display()
        );
        assert!(
            !stderr.contains("plant-proc"),
            "a process started: {stderr}"
        );
        assert!(started.elapsed().as_secs() < 5, "{stderr}");
    }
}
