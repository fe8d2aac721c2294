//! The loop in the viewers people already run, checked by their own
//! readers: MCAP files (written live by `bench pair --mcap` and from a
//! recording by `bench export --mcap`) read back with Foxglove's `mcap`
//! package, and Perfetto traces decoded with Perfetto's own protos, both
//! against the recording read by an independent Python reader
//! (tests/viewers/). Real processes, real shared memory.

use std::ffi::OsStr;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use bench::commands::export::ExportReport;
use bench::commands::foxglove::Served;
use common::msg::MissCause;
use common::report::Document;
use flexjoint_export::partial_path;
use flexjoint_launch::{Finished, Launch, LoopSpec, Role};
use integration_tests::{
    bin, spawn_until_said, viewers_check, viewers_python, whole_chunks, workspace,
};

fn spec(tag: &str, duration: f64) -> LoopSpec {
    let mut spec = LoopSpec {
        prefix: format!("test-viewers-{tag}-{}", std::process::id()),
        warmup_cycles: 0,
        ..LoopSpec::default()
    };
    spec.scenario.sim.duration = duration;
    spec
}

/// `bench export --json` of `rec` into `out` with `flags`.
fn export(rec: &Path, flags: &[&OsStr]) -> ExportReport {
    let out = Command::new(bin("bench"))
        .arg("export")
        .arg(rec)
        .args(flags)
        .arg("--json")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "bench export: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    common::report::document::from_json(&out.stdout).unwrap()
}

fn os(p: &Path) -> &OsStr {
    p.as_os_str()
}

fn misses(done: &Finished, cause: MissCause) -> u64 {
    done.summary.as_ref().unwrap().plant.misses_by_cause[&cause]
}

#[test]
fn a_recorded_run_and_its_live_mcap_pass_foxglove_and_perfettos_readers() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let live = dir.path().join("live.mcap");
    let mut done = Launch::new(spec("pair", 3.0))
        .out(dir.path())
        .record(true)
        .mcap(&live)
        .run()
        .unwrap();
    done.write_files();
    assert!(done.outcome().is_ok(), "{:?}", done.outcome());
    let rec = dir.path().join("recording.fjr");
    let (mcap, trace) = (dir.path().join("run.mcap"), dir.path().join("run.pftrace"));
    let report = export(
        &rec,
        &[
            OsStr::new("--mcap"),
            os(&mcap),
            OsStr::new("--perfetto"),
            os(&trace),
        ],
    );
    assert_eq!(report.schema_version, ExportReport::SCHEMA_VERSION);
    let counts = report.mcap.unwrap().counts;
    assert_eq!(
        (counts.rows, counts.sensor, counts.held_back),
        (3000, 3000, 0)
    );
    let layout = workspace().join("docs/foxglove/flexjoint-layout.json");
    let checked = viewers_check(
        "check_mcap.py",
        &[os(&rec), os(&mcap), OsStr::new("--layout"), os(&layout)],
    );
    assert!(checked.contains("\"layout_names\": 10"), "{checked}");
    // The live file, written by logger-proc beside the loop, holds the
    // same values for every seq it did not lose.
    viewers_check(
        "check_mcap.py",
        &[
            os(&rec),
            os(&live),
            OsStr::new("--live"),
            OsStr::new("--layout"),
            os(&layout),
        ],
    );
    viewers_check("check_perfetto.py", &[os(&rec), os(&trace)]);
    assert!(!partial_path(&mcap).exists() && !partial_path(&trace).exists());
}

/// A plant waking late, a controller computing too long and one frozen
/// for 40 ms, then a controller answering NaN: every cause the suite
/// makes on purpose (tests/tests/miss_causes.rs, guards.rs) is an
/// instant named by it on the plant's track, at its seq.
#[test]
fn every_miss_cause_made_on_purpose_is_a_named_instant_of_the_timeline() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let mut late = spec("causes", 3.0);
    late.budget_us = Some(300.0);
    let run = Launch::new(late)
        .out(&a)
        .record(true)
        .controller_flags(["--inject-delay-us", "900", "--inject-every", "25"])
        .plant_flags([
            "--inject-late-wake-us",
            "700",
            "--inject-late-wake-every",
            "20",
        ])
        .start()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let controller = run.pid(Role::Controller).unwrap() as i32;
    // SAFETY: kill(2) on the launcher's own child.
    unsafe { libc::kill(controller, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(40));
    // SAFETY: as above.
    unsafe { libc::kill(controller, libc::SIGCONT) };
    let mut first = run.wait(&mut |_| {});
    first.write_files();
    for c in [
        MissCause::ComputeLong,
        MissCause::PlantWokeLate,
        MissCause::NoAnswer,
    ] {
        assert!(misses(&first, c) > 0, "{c}: {:?}", first.summary);
    }
    let mut second = Launch::new(spec("nan", 2.0))
        .out(&b)
        .record(true)
        .controller_flags(["--inject-torque", "nan", "--inject-every", "100"])
        .run()
        .unwrap();
    second.write_files();
    assert!(
        misses(&second, MissCause::BadAnswer) > 0,
        "{:?}",
        second.summary
    );
    for (folder, causes) in [
        (&a, "compute_long,plant_woke_late,no_answer"),
        (&b, "bad_answer"),
    ] {
        let (rec, trace, mcap) = (
            folder.join("recording.fjr"),
            folder.join("t.pftrace"),
            folder.join("t.mcap"),
        );
        export(
            &rec,
            &[
                OsStr::new("--perfetto"),
                os(&trace),
                OsStr::new("--mcap"),
                os(&mcap),
            ],
        );
        let found = viewers_check(
            "check_perfetto.py",
            &[
                os(&rec),
                os(&trace),
                OsStr::new("--causes"),
                OsStr::new(causes),
            ],
        );
        assert!(found.contains("\"misses\""), "{found}");
        // The NaN torques are null in JSON, and every value else equal.
        viewers_check("check_mcap.py", &[os(&rec), os(&mcap)]);
    }
}

/// The live file grows while the loop runs; its writer killed, it reads
/// up to the cut, every value there equal to the recording's.
#[test]
fn a_killed_live_mcap_writer_leaves_a_file_read_up_to_the_cut() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let live = dir.path().join("live.mcap");
    let mut run = Launch::new(spec("cut", 5.0))
        .out(dir.path())
        .record(true)
        .mcap(&live)
        .start()
        .unwrap();
    // Killed once the file holds a whole chunk. A size that grew twice is
    // not one: the first growth is the header alone (1282 bytes), and a
    // stat can see the first chunk's write (about 480 kB) in progress, a
    // kill then cutting it short. Waiting for growth, the fresh clone's
    // run in issue 27 read no /sensor message at all.
    let t = Instant::now();
    while whole_chunks(&live) == 0 {
        assert!(
            t.elapsed() < Duration::from_secs(15),
            "{} holds no whole chunk after 15 s ({} bytes)",
            live.display(),
            std::fs::metadata(&live).map_or(0, |m| m.len())
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    run.kill(Role::Logger).unwrap();
    let size = || std::fs::metadata(&live).map_or(0, |m| m.len());
    let cut_at = size();
    let done = run.wait(&mut |_| {});
    assert!(done.summary.is_ok(), "{:?}", done.summary);
    assert_eq!(size(), cut_at, "nobody writes after the kill");
    let rec = dir.path().join("recording.fjr");
    let read = viewers_check(
        "check_mcap.py",
        &[
            os(&rec),
            os(&live),
            OsStr::new("--live"),
            OsStr::new("--cut"),
        ],
    );
    let v: serde_json::Value = serde_json::from_str(&read).unwrap();
    assert_eq!(v["footer"], false, "{read}");
    let sensor = v["messages"]["/sensor"].as_u64().unwrap_or(0);
    assert!(
        sensor >= 500,
        "{sensor} /sensor messages read of the {cut_at} bytes at the kill: {read}"
    );
}

/// A port nothing listens on now, on loopback.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A port in use and a prefix no loop runs on are refused by name.
#[test]
fn bench_foxglove_refuses_a_port_in_use_and_a_prefix_without_a_loop() {
    // The launcher of another test reaps any child: none runs meanwhile.
    let _one = integration_tests::one_loop();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let prefix = format!("test-viewers-none-{}", std::process::id());
    let out = Command::new(bin("bench"))
        .args([
            "foxglove", "--prefix", &prefix, "--port", &port, "--wait-s", "0.5",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("cannot serve on 127.0.0.1:{port}")) && stderr.contains("in use"),
        "{stderr}"
    );
    drop(taken);
    let out = Command::new(bin("bench"))
        .args([
            "foxglove", "--prefix", &prefix, "--port", "0", "--wait-s", "0.5",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("--prefix {prefix}: no loop publishes there")),
        "{stderr}"
    );
}

/// `bench export` with `args`, `limit` bytes of file size at most.
fn export_exit(args: &[&OsStr], limit: Option<u64>) -> (i32, String) {
    let mut cmd = Command::new(bin("bench"));
    cmd.arg("export").args(args);
    if let Some(bytes) = limit {
        // SAFETY: signal(2) and setrlimit(2) are async-signal-safe.
        unsafe {
            cmd.pre_exec(move || {
                libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
                let lim = libc::rlimit {
                    rlim_cur: bytes,
                    rlim_max: bytes,
                };
                if libc::setrlimit(libc::RLIMIT_FSIZE, &lim) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
    }
    let out = cmd.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_cut_recording_and_an_unwritable_output_are_refused_by_name_and_nothing_is_left() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let mut done = Launch::new(spec("refused", 1.0))
        .out(dir.path())
        .record(true)
        .run()
        .unwrap();
    done.write_files();
    let rec = dir.path().join("recording.fjr");
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.path().join("cut.fjr");
    std::fs::write(&cut, &bytes[..bytes.len() - 1000]).unwrap();
    let out = dir.path().join("x.mcap");
    let (code, stderr) = export_exit(&[os(&cut), OsStr::new("--mcap"), os(&out)], None);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("cut.fjr: truncated recording"), "{stderr}");
    assert!(!out.exists());
    // A folder that is not there, and a disk full half-way.
    let nowhere = dir.path().join("no/such/folder/x.pftrace");
    let (code, stderr) = export_exit(&[os(&rec), OsStr::new("--perfetto"), os(&nowhere)], None);
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("cannot write") && stderr.contains("x.pftrace.partial"),
        "{stderr}"
    );
    for (flag, name) in [("--mcap", "full.mcap"), ("--perfetto", "full.pftrace")] {
        let full = dir.path().join(name);
        let (code, stderr) = export_exit(&[os(&rec), OsStr::new(flag), os(&full)], Some(64 * 1024));
        assert_eq!(code, 2, "{flag}: {stderr}");
        assert!(
            stderr.contains(name) && stderr.contains("too large"),
            "{flag}: {stderr}"
        );
        assert!(
            !full.exists() && !partial_path(&full).exists(),
            "{flag}: a file left"
        );
    }
    let (code, stderr) = export_exit(&[os(&rec)], None);
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("nothing to write"), "{stderr}");
}

/// `bench foxglove` on a running loop: a WebSocket client subscribed to
/// every channel receives, for more than 1 000 consecutive seqs, exactly
/// what logger-proc logged of them, while a second client that never
/// reads is connected the whole time: its losses are counted, by client.
#[test]
fn bench_foxglove_serves_the_loop_and_a_client_that_never_reads_stops_nobody() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let spec = spec("live", 5.0);
    let prefix = spec.prefix.clone();
    let run = Launch::new(spec)
        .out(dir.path())
        .logger(true)
        .start()
        .unwrap();
    let port = free_port().to_string();
    let mut cmd = Command::new(bin("bench"));
    cmd.args([
        "foxglove",
        "--prefix",
        &prefix,
        "--port",
        &port,
        "--backlog",
        "1024",
        "--json",
        "--config",
    ])
    .arg(dir.path().join("config.toml"))
    .stdout(std::process::Stdio::piped());
    let (server, said) = spawn_until_said(&mut cmd, "serving", Duration::from_secs(20));
    let url = format!("ws://127.0.0.1:{port}");
    let client = |args: &[&str]| {
        let mut c = Command::new(viewers_python());
        c.arg(workspace().join("tests/viewers/foxglove_client.py"))
            .arg(&url)
            .args(args);
        c
    };
    // Stuck for 4 s: its 1024-row backlog is full after one.
    let mut stuck = client(&["--seconds", "4", "--stuck"])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let got = dir.path().join("client.json");
    let reading = client(&["--seconds", "2", "--out", got.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        reading.status.success(),
        "{}",
        String::from_utf8_lossy(&reading.stderr)
    );
    // It ends once the loop has been gone for 2 s; waited for before the
    // launcher, which reaps whatever child ends.
    let out = server.wait_with_output().unwrap();
    let stderr = said.join().unwrap();
    assert!(stuck.wait().unwrap().success());
    let done = run.wait(&mut |_| {});
    assert!(done.summary.is_ok(), "{:?}", done.summary);
    assert!(out.status.success(), "{stderr}");
    let served: Served = common::report::document::from_json(&out.stdout).unwrap();
    assert_eq!(served.clients_max, 2, "{served:?}");
    assert_eq!(served.rows_dropped, 0, "{served:?}");
    let mut s = String::new();
    std::io::Read::read_to_string(stuck.stdout.as_mut().unwrap(), &mut s).unwrap();
    stuck_client_counted(&served, &s);
    let logged = dir.path().join("logger.csv");
    viewers_check(
        "check_live.py",
        &[
            os(&got),
            os(&logged),
            OsStr::new("--window"),
            OsStr::new("1000"),
        ],
    );
}

/// Every client's messages accounted for, and the stuck one's (it printed
/// its address, `said`) lost by the server, counted.
fn stuck_client_counted(served: &Served, said: &str) {
    let said: serde_json::Value = serde_json::from_str(said.trim()).expect(said);
    assert_eq!(said["stuck"], true, "{said}");
    assert_eq!(served.clients.len(), 2, "{served:?}");
    for c in &served.clients {
        assert_eq!(c.offered, c.sent + c.dropped + c.unsent, "{c:?}");
    }
    // 6 s of every channel at 1 kHz is some 10 MB: more than a 4 KiB
    // window, the server's socket and 1 MiB of write buffer hold.
    let st = served
        .clients
        .iter()
        .find(|c| c.addr == said["addr"])
        .unwrap_or_else(|| panic!("{said} not among {served:?}"));
    assert!(st.dropped > 0, "{st:?}");
    assert!(
        st.sent > 1024,
        "{st:?}: its socket took frames before it was full"
    );
}
