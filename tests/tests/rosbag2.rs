//! The loop as ROS 2 bags, read back by ROS 2's own independent readers
//! (tests/viewers/check_rosbag2.py: rosbags, and the MCAP project's ROS 2
//! decoder) against the recording each came from: a `bench pair --record`
//! run exported with `bench export --rosbag2`, a `logger-proc --rosbag2`
//! bag of the live loop (with a stall of the logger, so with lost
//! samples), and one cut by killing its writer, read to its last chunk
//! and made whole by `bench reindex`. Real processes, real shared memory.

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use bench::commands::export::ExportReport;
use flexjoint_launch::{Launch, LoopSpec, Role};
use flexjoint_recording::Recording;
use integration_tests::{bin, viewers_check, whole_chunks, workspace};

fn spec(tag: &str, duration: f64) -> LoopSpec {
    let mut spec = LoopSpec {
        prefix: format!("test-rosbag2-{tag}-{}", std::process::id()),
        warmup_cycles: 0,
        ..LoopSpec::default()
    };
    spec.scenario.sim.duration = duration;
    spec
}

fn os(p: &Path) -> &OsStr {
    p.as_os_str()
}

fn checked(args: &[&OsStr]) -> serde_json::Value {
    let out = viewers_check("check_rosbag2.py", args);
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

/// `bench <args>`: its exit code and stderr.
fn bench(args: &[&OsStr]) -> (i32, String, String) {
    let out = Command::new(bin("bench")).args(args).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on the launcher's own child.
    assert_eq!(unsafe { libc::kill(pid as i32, sig) }, 0);
}

#[test]
fn a_recorded_run_and_a_live_bag_of_it_read_back_whole_with_every_value_of_their_recordings() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let (live, logged) = (dir.path().join("live"), dir.path().join("logger.fjr"));
    let run = Launch::new(spec("pair", 4.0))
        .out(dir.path())
        .record(true)
        .rosbag2(&live)
        .logger_flags(["--record".into(), logged.display().to_string()])
        .start()
        .unwrap();
    // The logger stalled for 0.3 s (the loop does not wait for it): its
    // sensor buffer holds 64 samples, so it loses some of every stream.
    std::thread::sleep(Duration::from_millis(1500));
    let logger = run.pid(Role::Logger).unwrap();
    signal(logger, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(300));
    signal(logger, libc::SIGCONT);
    let mut done = run.wait(&mut |_| {});
    done.write_files();
    assert!(done.summary.is_ok(), "{:?}", done.summary);
    let rec = dir.path().join("recording.fjr");
    let bag = dir.path().join("exported");
    let (code, stdout, stderr) = bench(&[
        OsStr::new("export"),
        os(&rec),
        OsStr::new("--rosbag2"),
        os(&bag),
        OsStr::new("--json"),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let report: ExportReport = common::report::document::from_json(stdout.as_bytes()).unwrap();
    let counts = report.rosbag2.unwrap().counts;
    assert_eq!((counts.rows, counts.held_back), (4000, 0), "{counts:?}");
    let layout = workspace().join("docs/foxglove/flexjoint-ros2-layout.json");
    let read = checked(&[os(&rec), os(&bag), OsStr::new("--layout"), os(&layout)]);
    assert_eq!(read["layout_names"], 12, "{read}");
    assert_eq!(read["messages"]["cycle"], 4000, "{read}");
    assert_eq!(
        read["messages"]["measured_joint_states"].as_u64(),
        counts
            .messages
            .get("/flexjoint/measured_joint_states")
            .copied(),
        "{read}"
    );
    // The live bag holds the logger's rows, exactly: its own recording of
    // them marks the seqs it lost, and so does the bag.
    let lost = Recording::open(&logged).unwrap().trailer.lost;
    assert!(lost > 0, "a 0.3 s stall of the logger lost nothing");
    let read = checked(&[os(&logged), os(&live)]);
    assert_eq!(read["lost"], lost, "{read}");
    // A bag's folder that holds something is refused by name, and nothing is left.
    let (code, _, stderr) = bench(&[
        OsStr::new("export"),
        os(&rec),
        OsStr::new("--rosbag2"),
        os(&live),
    ]);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("the bag's folder exists and is not empty"),
        "{stderr}"
    );
    assert!(!flexjoint_export::partial_path(&live).exists());
}

#[test]
fn a_killed_live_bag_reads_to_its_last_chunk_and_bench_reindex_makes_it_whole() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("cut");
    let mut run = Launch::new(spec("cut", 5.0))
        .out(dir.path())
        .record(true)
        .rosbag2(&bag)
        .start()
        .unwrap();
    let storage = bag.join("cut_0.mcap");
    let t = Instant::now();
    while whole_chunks(&storage) == 0 {
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "{} holds no whole chunk after 15 s",
            storage.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    run.kill(Role::Logger).unwrap();
    let done = run.wait(&mut |_| {});
    assert!(done.summary.is_ok(), "{:?}", done.summary);
    let rec = dir.path().join("recording.fjr");
    let cut = checked(&[
        os(&rec),
        os(&bag),
        OsStr::new("--cut"),
        OsStr::new("--live"),
    ]);
    assert_eq!(cut["footer"], false, "{cut}");
    let sensor = cut["messages"]["measured_joint_states"]
        .as_u64()
        .unwrap_or(0);
    assert!(
        sensor >= 500,
        "{sensor} encoder messages read of the cut bag: {cut}"
    );
    // rosbags needs the footer and metadata.yaml: reindexed, it reads the
    // same messages whole.
    let (code, stdout, stderr) = bench(&[OsStr::new("reindex"), os(&bag), OsStr::new("--json")]);
    assert_eq!(code, 0, "{stderr}");
    let re: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(re["files"][0]["whole"], false, "{re}");
    let whole = checked(&[os(&rec), os(&bag), OsStr::new("--live")]);
    assert_eq!(whole["footer"], true, "{whole}");
    assert_eq!(whole["messages"], cut["messages"], "{whole} against {cut}");
    // Done twice, it finds the bag whole and changes nothing.
    let before = std::fs::read(&storage).unwrap();
    let (code, stdout, stderr) = bench(&[OsStr::new("reindex"), os(&bag), OsStr::new("--json")]);
    assert_eq!(code, 0, "{stderr}");
    let again: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(again["files"][0]["whole"], true, "{again}");
    assert_eq!(std::fs::read(&storage).unwrap(), before);
    // A folder that is not such a bag is refused by name.
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let (code, _, stderr) = bench(&[OsStr::new("reindex"), os(&empty)]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("holds no .mcap storage file"), "{stderr}");
    let foreign = dir.path().join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    let (code, _, stderr) = bench(&[
        OsStr::new("export"),
        os(&rec),
        OsStr::new("--mcap"),
        os(&foreign.join("foxglove.mcap")),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let (code, _, stderr) = bench(&[OsStr::new("reindex"), os(&foreign)]);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("not rosbag2's `ros2`"), "{stderr}");
}
