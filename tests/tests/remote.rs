//! Two iceoryx2 domains on one machine joined by iceoryx2's own zenoh link
//! (`iox2 link tunnel zenoh`, one per domain; domain B is the folder
//! examples/remote/domain-b, whose config has another `global.prefix`),
//! zenoh on tcp/127.0.0.1 only with scouting off: a logger on B records
//! what a logger on A records, row for row, and the loop refuses to close
//! over the link unless both ends allow it. The tunnel is
//! `cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version
//! 0.10.0` (`.ci/run` installs it); without it these tests fail, saying so.

use std::collections::BTreeMap;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::Duration;

use integration_tests::bin;

const INSTALL: &str = "cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0";

/// Tunnels and loops take the machine: one test at a time.
static ONE: Mutex<()> = Mutex::new(());

/// The tunnel's binary, on PATH or in cargo's bin folder, at 0.10.0.
fn tunnel_exe() -> PathBuf {
    let exe = integration_tests::installed("iox2-link-tunnel-zenoh").unwrap_or_else(|| {
        panic!("iox2-link-tunnel-zenoh not found on PATH nor in ~/.cargo/bin: `{INSTALL}`")
    });
    let v = Command::new(&exe).arg("--version").output().unwrap();
    let v = String::from_utf8_lossy(&v.stdout);
    assert!(
        v.contains("0.10.0"),
        "{} is '{}': `{INSTALL} --force`",
        exe.display(),
        v.trim()
    );
    exe
}

/// Domain B: a folder whose `config/iceoryx2.toml` iceoryx2 reads.
fn domain_b() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/remote/domain-b")
}

/// Where domain A's tunnel runs: the default domain, with the loop's QoS
/// as the defaults of the services its link mirrors (a controller on B
/// makes A's link create A's sensor service before any plant).
fn domain_a() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/remote/domain-a")
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Children killed and reaped however the test ends.
#[derive(Default)]
struct Reaper(Vec<Child>);

impl Drop for Reaper {
    /// SIGTERM first: a tunnel then removes its node (a SIGKILLed one's
    /// is left to the next node's clean-up); SIGKILL what is still there
    /// after 5 s.
    fn drop(&mut self) {
        for c in &self.0 {
            // SAFETY: kill(2) on our own child.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
        }
        let give_up = std::time::Instant::now() + Duration::from_secs(5);
        for c in &mut self.0 {
            while c.try_wait().ok().flatten().is_none() && std::time::Instant::now() < give_up {
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Two tunnels bridging `prefix`'s four data services, A listening and B
/// connecting on free loopback ports.
fn tunnels(dir: &Path, prefix: &str, reaper: &mut Reaper) {
    let exe = tunnel_exe();
    let (a, b) = (free_port(), free_port());
    let config = |name: &str, listen: u16, connect: Option<u16>| {
        let path = dir.join(name);
        let connect = connect.map_or(String::new(), |p| format!("\"tcp/127.0.0.1:{p}\""));
        std::fs::write(
            &path,
            format!(
                "{{ mode: \"peer\", listen: {{ endpoints: [\"tcp/127.0.0.1:{listen}\"] }}, \
                 connect: {{ endpoints: [{connect}] }}, \
                 scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }} }}"
            ),
        )
        .unwrap();
        path
    };
    let za = config("zenoh-a.json5", a, None);
    let zb = config("zenoh-b.json5", b, Some(a));
    for (zenoh, cwd) in [(za, domain_a()), (zb, domain_b())] {
        let mut c = Command::new(&exe);
        c.arg("-z").arg(&zenoh).current_dir(cwd);
        for s in ["sensor", "torque", "plant-state", "telemetry"] {
            c.args(["--allow", &format!("{prefix}/{s}")]);
        }
        c.args(["--reactive", "--poll", "10"])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        reaper.0.push(c.spawn().unwrap());
    }
}

fn spawn(exe: &str, cwd: &Path, args: &[&str]) -> Child {
    Command::new(bin(exe))
        .args(args)
        .current_dir(cwd)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_logger_on_another_domain_records_the_loop_row_for_row() {
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-remote-log-{}", std::process::id());
    let mut reaper = Reaper::default();
    tunnels(dir.path(), &prefix, &mut reaper);
    let here = dir.path();
    let (local, remote) = (here.join("local.csv"), here.join("remote.csv"));
    let controller = spawn(
        "controller-proc",
        here,
        &["--prefix", &prefix, "--core", "1", "--wait", "event"],
    );
    let remote_logger = spawn(
        "logger-proc",
        &domain_b(),
        &[
            "--prefix",
            &prefix,
            "--out",
            remote.to_str().unwrap(),
            "--wait-for-loop",
            "60",
        ],
    );
    let local_logger = spawn(
        "logger-proc",
        here,
        &["--prefix", &prefix, "--out", local.to_str().unwrap()],
    );
    // The remote logger subscribed on B: B's link then has the services to relay.
    integration_tests::wait_for_ports::<common::msg::SensorSample>(
        &common::channel::ServiceNames::new(&prefix).unwrap().sensor,
        "the local logger's and the link's subscribers on domain A",
        Duration::from_secs(30),
        |_, subscribers| subscribers >= 3,
    );
    let plant = spawn(
        "plant-proc",
        here,
        &[
            "--prefix",
            &prefix,
            "--core",
            "0",
            "--rate",
            "1000",
            "--duration",
            "10",
            // Woken by events, the loop leaves the CPU to the links on a
            // 2-core machine (spinning, it starves them into dropping).
            "--wait",
            "event",
        ],
    );
    let plant = plant.wait_with_output().unwrap();
    assert!(plant.status.success(), "{}", stderr(&plant));
    let c = controller.wait_with_output().unwrap();
    assert!(c.status.success(), "{}", stderr(&c));
    let l = local_logger.wait_with_output().unwrap();
    assert!(l.status.success(), "{}", stderr(&l));
    let r = remote_logger.wait_with_output().unwrap();
    assert!(r.status.success(), "remote logger: {}", stderr(&r));
    assert!(
        stderr(&r).contains("ended: end"),
        "the END crossed too: {}",
        stderr(&r)
    );
    let (a, b) = (seq_rows(&local), seq_rows(&remote));
    assert_eq!(a.len(), 10_000, "every cycle logged on A");
    b_logged_what_a_logged(&a, &b, &here.join("remote.csv.json"));
}

/// Every row B logged is A's, and every seq B did not log it says it lost.
fn b_logged_what_a_logged(a: &BTreeMap<u64, String>, b: &BTreeMap<u64, String>, b_json: &Path) {
    // Every row B logged is A's: whole where B had the cycle's telemetry
    // too, its plant-state part (seq, t, y; u, q1, q1', q2, q2') otherwise.
    let plant_state = |row: &str| -> Vec<String> {
        let cells: Vec<&str> = row.split(',').collect();
        [0, 1, 2, 4, 5, 6, 7, 8]
            .map(|i| cells[i].to_string())
            .to_vec()
    };
    for (seq, row) in b {
        if row.contains("NaN") {
            assert_eq!(plant_state(row), plant_state(&a[seq]), "seq {seq}");
        } else {
            assert_eq!(row, &a[seq], "seq {seq} on domain B");
        }
    }
    // What B did not log it says it lost, seq for seq: before its first,
    // between two, after its last (zenoh's inbox holds 64 frames: a link
    // starved of CPU for longer drops, and says so in its log).
    let lost = a.keys().filter(|k| !b.contains_key(k)).count() as u64;
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b_json).unwrap()).unwrap();
    let ps = &json["plant_state"];
    let (first, last) = (
        ps["first_seq"].as_u64().unwrap(),
        ps["last_seq"].as_u64().unwrap(),
    );
    let said = first + ps["missed"].as_u64().unwrap() + (9_999 - last);
    assert_eq!(lost, said, "B lost {lost} seqs and said {ps}");
    println!("domain B logged {} of 10000 cycles ({lost} lost)", b.len());
}

/// A logger CSV's rows by seq.
fn seq_rows(path: &Path) -> BTreeMap<u64, String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| (l.split(',').next().unwrap().parse().unwrap(), l.to_string()))
        .collect()
}

/// A plant on domain A and a controller on domain B with `plant_args` and
/// `controller_args`: both outputs.
fn split_loop(tag: &str, plant_args: &[&str], controller_args: &[&str]) -> (Output, Output) {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-remote-{tag}-{}", std::process::id());
    let mut reaper = Reaper::default();
    tunnels(dir.path(), &prefix, &mut reaper);
    let mut c = vec!["--prefix", &prefix, "--core", "none", "--rate", "200"];
    c.extend(controller_args);
    let controller = spawn("controller-proc", &domain_b(), &c);
    // Its subscriber reached domain A through the link.
    integration_tests::wait_for_ports::<common::msg::SensorSample>(
        &common::channel::ServiceNames::new(&prefix).unwrap().sensor,
        "the link's subscriber on domain A",
        Duration::from_secs(30),
        |_, subscribers| subscribers >= 1,
    );
    let mut p = vec![
        "--prefix",
        &prefix,
        "--core",
        "none",
        "--rate",
        "200",
        "--duration",
        "3",
    ];
    p.extend(["--wait-for-controller", "3"]);
    p.extend(plant_args);
    let plant = spawn("plant-proc", dir.path(), &p)
        .wait_with_output()
        .unwrap();
    let controller = controller.wait_with_output().unwrap();
    (plant, controller)
}

#[test]
fn a_controller_refuses_a_plant_on_another_host_without_allow_remote_plant() {
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let (plant, controller) = split_loop(
        "no-remote-plant",
        &["--allow-remote-controller"],
        &["--wait-for-plant", "20"],
    );
    let err = stderr(&controller);
    assert_eq!(controller.status.code(), Some(1), "{err}");
    assert!(
        err.contains("is on another host") && err.contains("--allow-remote-plant"),
        "{err}"
    );
    // The plant, allowed, ran its schedule unanswered.
    assert!(plant.status.success(), "{}", stderr(&plant));
}

#[test]
fn a_plant_refuses_a_controller_on_another_host_without_allow_remote_controller() {
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let (plant, controller) = split_loop(
        "no-remote-controller",
        &[],
        &["--allow-remote-plant", "--wait-for-plant", "6"],
    );
    let err = stderr(&plant);
    assert_eq!(plant.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no controller on this machine holds")
            && err.contains("--allow-remote-controller"),
        "{err}"
    );
    // No sample ever came: the controller says there was no plant.
    assert_eq!(controller.status.code(), Some(1), "{}", stderr(&controller));
}

#[test]
fn with_both_allowed_the_loop_closes_over_the_link() {
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let (plant, controller) = split_loop(
        "both-allowed",
        &["--allow-remote-controller"],
        &["--allow-remote-plant", "--wait-for-plant", "20"],
    );
    let perr = stderr(&plant);
    assert!(plant.status.success(), "{perr}");
    assert!(perr.contains("served through an iceoryx2 link"), "{perr}");
    let cerr = stderr(&controller);
    assert!(controller.status.success(), "{cerr}");
    assert!(cerr.contains("serving a plant on another host"), "{cerr}");
    // Answers crossed back: the controller answered samples, and the
    // plant's END reached it.
    assert!(cerr.contains("ended: end"), "{cerr}");
    let answered: u64 = cerr
        .split("controller-proc: ")
        .find_map(|l| l.split(" samples answered").next()?.trim().parse().ok())
        .expect("the controller's end line");
    assert!(answered > 0, "{cerr}");
    // The plant measured the round trip over the link.
    assert!(perr.contains("round trip (answered in time) p50"), "{perr}");
}
