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
use std::time::Duration;

use integration_tests::bin;

/// The tunnel's binary, on PATH or in cargo's bin folder, at 0.10.0.
fn tunnel_exe() -> PathBuf {
    integration_tests::installed_at_0_10(
        "iox2-link-tunnel-zenoh",
        integration_tests::TUNNEL_INSTALL,
    )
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
        // The data services, and `bench link-ready`'s probe.
        for s in ["sensor", "torque", "plant-state", "telemetry", "link-probe"] {
            c.args(["--allow", &format!("{prefix}/{s}")]);
        }
        c.args(["--reactive", "--poll", "10"])
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        reaper.0.push(c.spawn().unwrap());
    }
}

/// `bench link-ready`: the links bridge the loop's services both ways
/// and a probe crossed from A to B; a sample sent before would be lost.
fn link_ready(prefix: &str) {
    let remote = domain_b().join("config/iceoryx2.toml");
    let out = Command::new(bin("bench"))
        .args(["link-ready", "--prefix", prefix, "--within", "60"])
        .arg("--remote-config")
        .arg(&remote)
        .output()
        .unwrap();
    assert!(out.status.success(), "bench link-ready: {}", stderr(&out));
}

/// Room for one link's relay on every data service a process makes
/// (docs/remote.md): unset, the tunnel could bridge none of them.
const LINK_SLOTS: (&str, &str) = (common::channel::LINK_SLOTS_VAR, "1");

fn spawn(exe: &str, cwd: &Path, args: &[&str]) -> Child {
    Command::new(bin(exe))
        .args(args)
        .env(LINK_SLOTS.0, LINK_SLOTS.1)
        .current_dir(cwd)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
#[ignore = "needs iox2 and its zenoh link tunnel 0.10.0: .ci/run installs them; by hand: docs/testing.md"]
fn loggers_on_another_domain_record_the_loop_row_for_row() {
    let _one = integration_tests::one_loop();
    let py = integration_tests::python();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-remote-log-{}", std::process::id());
    let mut reaper = Reaper::default();
    tunnels(dir.path(), &prefix, &mut reaper);
    let here = dir.path();
    let csv = |name: &str| here.join(name).to_str().unwrap().to_string();
    let controller = spawn(
        "controller-proc",
        here,
        &["--prefix", &prefix, "--core", "1", "--wait", "event"],
    );
    let local_logger = spawn(
        "logger-proc",
        here,
        &["--prefix", &prefix, "--out", &csv("local.csv")],
    );
    let on_b = LoggersOnB::subscribed(py, &prefix, &csv);
    link_ready(&prefix);
    let plant = run_the_plant(here, &prefix);
    assert!(plant.status.success(), "{}", stderr(&plant));
    let c = controller.wait_with_output().unwrap();
    assert!(c.status.success(), "{}", stderr(&c));
    let l = local_logger.wait_with_output().unwrap();
    assert!(l.status.success(), "{}", stderr(&l));
    let p_err = on_b.ended_well();

    let a = seq_rows(&here.join("local.csv"));
    assert_eq!(a.len(), 10_000, "every cycle logged on A");
    b_logged_what_a_logged(
        &a,
        &seq_rows(&here.join("remote.csv")),
        &here.join("remote.csv.json"),
    );
    let a_header = std::fs::read_to_string(here.join("local.csv")).unwrap();
    let a_header = a_header.lines().next().unwrap();
    python_logged_what_a_logged(a_header, &a, &here.join("remote-py.csv"), &p_err);
}

/// The loggers on domain B, logger-proc and logger.py, and their stderr.
struct LoggersOnB {
    remote_logger: Child,
    remote_tail: integration_tests::Tail,
    python_logger: Child,
    python_tail: integration_tests::Tail,
}

impl LoggersOnB {
    /// Starts both on `prefix` (into remote.csv and remote-py.csv, as
    /// `csv` names them) and waits until each has subscribed.
    fn subscribed(py: &Path, prefix: &str, csv: &dyn Fn(&str) -> String) -> Self {
        let mut remote_logger = spawn(
            "logger-proc",
            &domain_b(),
            &[
                "--prefix",
                prefix,
                "--out",
                &csv("remote.csv"),
                "--wait-for-loop",
                "60",
            ],
        );
        let mut python_logger = Command::new(py)
            .arg(integration_tests::python_example("logger.py"))
            .args(["--prefix", prefix, "--every", "0", "--wait-for-loop", "60"])
            .args(["--csv", &csv("remote-py.csv")])
            .env(LINK_SLOTS.0, LINK_SLOTS.1)
            .current_dir(domain_b())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let remote_tail = integration_tests::Tail::new(remote_logger.stderr.take().unwrap());
        let python_tail = integration_tests::Tail::new(python_logger.stderr.take().unwrap());
        let within = Duration::from_secs(30);
        remote_tail.wait_for(
            "logger-proc: subscribed",
            "subscribed line of logger-proc on B",
            within,
        );
        python_tail.wait_for(
            "logger.py: subscribed",
            "subscribed line of logger.py on B",
            within,
        );
        LoggersOnB {
            remote_logger,
            remote_tail,
            python_logger,
            python_tail,
        }
    }

    /// Both ended well, logger-proc having received the END too: what
    /// logger.py said.
    fn ended_well(self) -> String {
        let LoggersOnB {
            mut remote_logger,
            remote_tail,
            mut python_logger,
            python_tail,
        } = self;
        let (r, r_err) = (remote_logger.wait().unwrap(), remote_tail.finish());
        assert!(r.success(), "logger-proc on B: {r_err}");
        assert!(r_err.contains("ended: end"), "the END crossed too: {r_err}");
        let (p, p_err) = (python_logger.wait().unwrap(), python_tail.finish());
        assert!(p.success(), "logger.py on B: {p_err}");
        p_err
    }
}

/// The plant on domain A at 1000 Hz for 10 s, run to its end.
fn run_the_plant(here: &Path, prefix: &str) -> Output {
    let plant = spawn(
        "plant-proc",
        here,
        &[
            "--prefix",
            prefix,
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
    plant.wait_with_output().unwrap()
}

/// The Python logger on B has A's every row, value for value (it writes
/// Python's `repr`, not the Rust logger's text, and fewer columns).
fn python_logged_what_a_logged(
    a_header: &str,
    a: &BTreeMap<u64, String>,
    py_csv: &Path,
    said: &str,
) {
    let mut r = csv::Reader::from_path(py_csv).unwrap();
    let py_header = r.headers().unwrap().clone();
    assert_eq!(a_header, common::report::logger_csv::HEADER);
    // The columns both write, by name.
    let both: Vec<(usize, usize)> = py_header
        .iter()
        .enumerate()
        .filter_map(|(i, name)| Some((i, common::report::logger_csv::column(name)?)))
        .collect();
    assert!(both.len() >= 20, "shared columns {both:?}");
    let mut seen = 0;
    for rec in r.records() {
        let rec = rec.unwrap();
        let seq: u64 = rec[0].parse().unwrap();
        let row: Vec<&str> = a[&seq].split(',').collect();
        for &(py, rust) in &both {
            let (x, y): (f64, f64) = (rec[py].parse().unwrap(), row[rust].parse().unwrap());
            assert!(
                x == y || (x.is_nan() && y.is_nan()),
                "seq {seq}, {}: {x} on B (Python), {y} on A",
                &py_header[py]
            );
        }
        seen += 1;
    }
    assert_eq!(
        seen,
        a.len(),
        "logger.py on B logged {seen} of {} rows: {said}",
        a.len()
    );
}

/// B logged every row A logged, each the same; a failure names the seqs
/// B lacks or differs on and what B's report says it lost.
fn b_logged_what_a_logged(a: &BTreeMap<u64, String>, b: &BTreeMap<u64, String>, b_json: &Path) {
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(b_json).unwrap()).unwrap();
    let lacks: Vec<u64> = a.keys().filter(|k| !b.contains_key(k)).copied().collect();
    let differs: Vec<u64> = b
        .iter()
        .filter(|(seq, row)| a.get(seq) != Some(row))
        .map(|(seq, _)| *seq)
        .collect();
    let few = |v: &[u64]| format!("{} (first {:?})", v.len(), &v[..v.len().min(5)]);
    assert!(
        lacks.is_empty() && differs.is_empty(),
        "domain B: {} seqs missing, {} rows differ from A's; its report: plant_state {}, telemetry {}",
        few(&lacks),
        few(&differs),
        json["plant_state"],
        json["telemetry"]
    );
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
#[ignore = "needs iox2 and its zenoh link tunnel 0.10.0: .ci/run installs them; by hand: docs/testing.md"]
fn a_controller_refuses_a_plant_on_another_host_without_allow_remote_plant() {
    let _one = integration_tests::one_loop();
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
#[ignore = "needs iox2 and its zenoh link tunnel 0.10.0: .ci/run installs them; by hand: docs/testing.md"]
fn a_plant_refuses_a_controller_on_another_host_without_allow_remote_controller() {
    let _one = integration_tests::one_loop();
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
#[ignore = "needs iox2 and its zenoh link tunnel 0.10.0: .ci/run installs them; by hand: docs/testing.md"]
fn with_both_allowed_the_loop_closes_over_the_link() {
    let _one = integration_tests::one_loop();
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

#[test]
#[ignore = "needs iox2 and its zenoh link tunnel 0.10.0: .ci/run installs them; by hand: docs/testing.md"]
fn the_demo_script_shows_the_same_rows_on_both_domains() {
    let _one = integration_tests::one_loop();
    let tunnel = tunnel_exe();
    let iox2 = integration_tests::installed_at_0_10("iox2", integration_tests::IOX2_INSTALL);
    // The script calls `iox2 link tunnel zenoh`: both binaries on its PATH.
    let mut path: Vec<PathBuf> = [&iox2, &tunnel]
        .iter()
        .filter_map(|p| p.parent().map(Path::to_path_buf))
        .collect();
    path.extend(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    ));
    let demo = integration_tests::workspace().join("examples/remote/demo.sh");
    let bin_dir = bin("plant-proc").parent().unwrap().to_path_buf();
    let out = Command::new("bash")
        .arg(&demo)
        .env("PATH", std::env::join_paths(path).unwrap())
        .env("BIN", &bin_dir)
        .env("DUR", "3")
        .env("PREFIX", format!("test-remote-demo-{}", std::process::id()))
        .output()
        .unwrap();
    let said = format!("{}{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    assert!(out.status.success(), "demo.sh: {said}");
    // What the design guarantees on any machine: the same rows, or B's
    // every difference a sample its logger counted lost (issue 22: with
    // seven processes on two cores B lacked 18-25 seqs in 3 of 4 runs).
    assert!(
        said.contains("demo: the two CSVs are identical: 3000 rows")
            || (said.contains("demo: the CSVs differ: 3000 rows on A")
                && said.contains("demo: every value B logged is A's, and every row it lacks or has in part is one its logger counted lost")),
        "{said}"
    );
    // The live view on B saw the loop.
    assert!(said.contains("round trip p50"), "{said}");
}
