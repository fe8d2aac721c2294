//! `bench foxglove` on a running loop, attacked by every hostile client
//! of `flexjoint_export::live::hostile` in turn while a real Foxglove
//! client (tests/viewers/foxglove_client.py, by the `websockets`
//! package) reads all of it: the real client gets what logger-proc
//! logged, a new client still gets in after the attacks, each attack is
//! counted by the server under its cause, and the server's peak resident
//! memory grows by less than a megabyte's few (one 60 MiB message would
//! be 60 of them). The misses beside it, with --rt: docs/reliability.md §12.

use std::ffi::OsStr;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::Duration;

use bench::commands::foxglove::Served;
use bench::commands::hostile::assail;
use flexjoint_export::live::hostile::{self, Attack};
use flexjoint_launch::{Launch, LoopSpec};
use integration_tests::{bin, spawn_until_said, viewers_check, viewers_python, workspace};

/// The peak resident memory of process `pid` (VmHWM), in kB.
fn vm_hwm_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or_else(|| panic!("no VmHWM in /proc/{pid}/status"))
}

/// `bench foxglove --json` on the loop of `prefix`, on `port`, and a real
/// client reading every channel for 12 s into `dir`/client.json.
fn serve_to_a_real_client(
    prefix: &str,
    port: u16,
    dir: &Path,
) -> (Child, JoinHandle<String>, Child) {
    let mut cmd = Command::new(bin("bench"));
    cmd.args([
        "foxglove",
        "--prefix",
        prefix,
        "--port",
        &port.to_string(),
        "--json",
        "--config",
    ])
    .arg(dir.join("config.toml"))
    .stdout(Stdio::piped());
    let (server, said) = spawn_until_said(&mut cmd, "serving", Duration::from_secs(20));
    let reading = Command::new(viewers_python())
        .arg(workspace().join("tests/viewers/foxglove_client.py"))
        .arg(format!("ws://127.0.0.1:{port}"))
        .args(["--seconds", "12", "--out"])
        .arg(dir.join("client.json"))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (server, said, reading)
}

/// Each attack under its cause in what the server counted.
fn each_attack_counted(served: &Served) {
    let (t, k) = (served.turned_away, served.cut_off);
    assert!(
        t.late >= 64,
        "silent and dripped handshakes given up: {t:?}"
    );
    assert!(t.abandoned > 0, "the storm's connections: {t:?}");
    assert_eq!((k.oversized, k.flooding, k.garbage), (1, 1, 1), "{k:?}");
    assert_eq!(served.rows_dropped, 0, "{served:?}");
}

#[test]
fn bench_foxglove_outlasts_every_hostile_client_while_a_real_one_reads_it_all() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let mut spec = LoopSpec {
        prefix: format!("test-hostile-{}", std::process::id()),
        warmup_cycles: 0,
        ..LoopSpec::default()
    };
    spec.scenario.sim.duration = 16.0;
    let prefix = spec.prefix.clone();
    let run = Launch::new(spec)
        .out(dir.path())
        .logger(true)
        .start()
        .unwrap();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let (server, said, reading) = serve_to_a_real_client(&prefix, port, dir.path());
    std::thread::sleep(Duration::from_secs(1));
    let before_kb = vm_hwm_kb(server.id());
    let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    let each = Duration::from_millis(2500);
    let outcomes = assail(addr, &Attack::ALL, each, Duration::ZERO).unwrap();
    let after_kb = vm_hwm_kb(server.id());
    // The figures docs/reliability.md §12 quotes (seen with --nocapture).
    eprintln!("bench foxglove VmHWM: {before_kb} kB before the attacks, {after_kb} kB after");
    let probe = hostile::probe(addr, Duration::from_secs(3));
    let client = reading.wait_with_output().unwrap();
    let out = server.wait_with_output().unwrap();
    let stderr = said.join().unwrap();
    let done = run.wait(&mut |_| {});
    assert!(done.summary.is_ok(), "{:?}", done.summary);
    assert!(out.status.success(), "{stderr}");
    assert!(
        client.status.success(),
        "the real client: {}",
        String::from_utf8_lossy(&client.stderr)
    );
    assert!(probe.is_ok(), "a new client after the attacks: {probe:?}");
    let served: Served = common::report::document::from_json(&out.stdout).unwrap();
    each_attack_counted(&served);
    assert!(
        after_kb < before_kb + 8 * 1024,
        "bench foxglove's VmHWM went from {before_kb} kB to {after_kb} kB under {outcomes:?}"
    );
    viewers_check(
        "check_live.py",
        &[
            dir.path().join("client.json").as_os_str(),
            dir.path().join("logger.csv").as_os_str(),
            OsStr::new("--window"),
            OsStr::new("1000"),
        ],
    );
}
