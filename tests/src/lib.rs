//! Multi-process and command-line integration tests live in `tests/`, one
//! module each of one test binary (`tests/main.rs`: linked once, not once
//! per file); this library holds what they share.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, OnceLock};

use common::report::PairSummary;
use serde_json::Value;

/// A workspace binary beside the running test:
/// target/<profile>/deps/this-test -> target/<profile>/<name>.
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("tests run from target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} missing: `cargo test --workspace` builds a package's binaries only when that package has an integration test (tests/tests/binaries.rs); or build them with cargo build --workspace",
        path.display()
    );
    path
}

/// Runs `cmd` to its end with no input: its exit code and its stderr.
pub fn outcome(cmd: &mut Command) -> (Option<i32>, String) {
    let out = cmd.stdin(Stdio::null()).output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `exe` refuses each of `cases` (arguments, a text its message must hold)
/// with exit code 2.
pub fn assert_refused<A: AsRef<[&'static str]>>(exe: &str, cases: &[(A, &str)]) {
    for (args, needle) in cases {
        let args = args.as_ref();
        let (code, err) = outcome(Command::new(exe).args(args));
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A loop process refuses a bad `--spec` file, a missing one, and a spec
/// mixed with a flag it replaces: each exit 2, naming the problem.
pub fn assert_spec_files_are_checked(exe: &str) {
    let run = |args: &[&str]| outcome(Command::new(exe).args(args));
    let path = std::env::temp_dir().join(format!("bad-spec-{}.toml", std::process::id()));
    std::fs::write(&path, "prefix = 'x'\nbogus = 1\n").unwrap();
    let p = path.to_str().unwrap();
    let (code, err) = run(&["--spec", p]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("--spec {p}")) && err.contains("bogus"),
        "{err}"
    );
    let (code, err) = run(&["--spec", p, "--rate", "500"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--rate"), "{err}");
    std::fs::remove_file(&path).unwrap();
    let (code, err) = run(&["--spec", p]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(p) && err.contains("No such file"), "{err}");
}

/// `bench pair --json --out DIR ARGS…` started in the background, its
/// stdout and stderr on pipes.
pub fn spawn_pair(dir: &Path, args: &[&str]) -> Child {
    Command::new(bin("bench"))
        .args(["pair", "--json", "--out"])
        .arg(dir)
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Sends `sig` to a child of this test.
pub fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
}

/// A loop pins itself to both cores and spins there: one at a time in
/// the test binary, whichever module starts it.
static ONE_LOOP: Mutex<()> = Mutex::new(());

thread_local! {
    /// This test's thread holds [`ONE_LOOP`] already.
    static HOLDS_THE_LOOP: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// While held, no other test of the binary runs a loop (or anything that
/// takes this): every test that starts the loop's processes takes it. A
/// test's helpers may take it again on the same thread ([`pair`] does).
pub struct OneLoop(Option<std::sync::MutexGuard<'static, ()>>);

impl Drop for OneLoop {
    fn drop(&mut self) {
        if self.0.is_some() {
            HOLDS_THE_LOOP.with(|h| h.set(false));
        }
    }
}

/// Waits until no other test runs a loop; a panicked holder's turn is over
/// all the same.
pub fn one_loop() -> OneLoop {
    make_the_pythons_meanwhile();
    if HOLDS_THE_LOOP.with(std::cell::Cell::get) {
        return OneLoop(None);
    }
    let guard = ONE_LOOP.lock().unwrap_or_else(|e| e.into_inner());
    HOLDS_THE_LOOP.with(|h| h.set(true));
    OneLoop(Some(guard))
}

/// A finished `bench pair --json` run and its results folder.
pub struct Run {
    pub dir: tempfile::TempDir,
    pub summary: PairSummary,
    /// The same summary as JSON, for the tests of its keys.
    pub json: Value,
    pub ok: bool,
    pub stderr: String,
}

impl Run {
    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// `bench pair --json` on a prefix of its own (`test-<tag>-<pid>`), with
/// `extra` flags; panics if it printed no JSON summary.
pub fn pair(tag: &str, extra: &[&str]) -> Run {
    let prefix = format!("test-{tag}-{}", std::process::id());
    let mut args = vec!["--prefix", &prefix];
    args.extend(extra);
    pair_with(&args)
}

/// `bench pair --json --out <a fresh folder>` and `args` as they are;
/// panics if it printed no JSON summary.
pub fn pair_with(args: &[&str]) -> Run {
    let _one = one_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(bin("bench"))
        .args(["pair", "--json", "--out"])
        .arg(dir.path())
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let summary = PairSummary::from_json(&out.stdout)
        .unwrap_or_else(|e| panic!("no JSON summary ({e}); stderr: {stderr}"));
    let json = serde_json::from_slice(&out.stdout).expect("read above");
    Run {
        dir,
        summary,
        json,
        ok: out.status.success(),
        stderr,
    }
}

/// Waits until the plant on `prefix` publishes a plant-state that `want`
/// takes, reading `<prefix>/plant-state` as a logger does; fails naming
/// `what` if none comes within `within`. A start barrier that waits for
/// what the test needs instead of sleeping and hoping.
pub fn wait_for_plant_state(
    prefix: &str,
    what: &str,
    within: std::time::Duration,
    want: impl Fn(&common::msg::PlantState) -> bool,
) -> common::msg::PlantState {
    use common::channel::{self, Kind, ServiceNames};
    let names = ServiceNames::new(prefix).unwrap();
    let node = channel::node(&format!("test-wait-{}", std::process::id())).unwrap();
    let service =
        channel::pubsub::<common::msg::PlantState>(&node, &names.plant_state, Kind::Observation)
            .unwrap_or_else(|e| panic!("{e}"));
    let states = channel::subscriber(&service, channel::OBSERVER_BUFFER).unwrap();
    let give_up = std::time::Instant::now() + within;
    loop {
        while let Some(s) = states.receive().unwrap() {
            if want(&s) {
                return *s;
            }
        }
        assert!(
            std::time::Instant::now() < give_up,
            "no {what} on '{}' within {within:?}",
            names.plant_state
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
}

/// An answered cycle (no MISS) at or after `seq`: the loop is running there.
pub fn answered_at_or_after(seq: u64) -> impl Fn(&common::msg::PlantState) -> bool {
    move |s| s.seq >= seq && s.flags & common::msg::flags::MISS == 0
}

/// Starts `cmd` with its stderr on a pipe and returns once a line of it
/// holds `needle` (a process's own "ready" line: a start barrier that
/// needs no sleep), or panics with what it said if it ends first or says
/// nothing of the kind within `within`. The thread returned keeps reading
/// its stderr (so that the pipe never fills) and gives all of it once the
/// process has closed it.
pub fn spawn_until_said(
    cmd: &mut Command,
    needle: &str,
    within: std::time::Duration,
) -> (Child, std::thread::JoinHandle<String>) {
    use std::io::BufRead;
    let mut child = cmd.stderr(Stdio::piped()).spawn().unwrap();
    let stderr = child.stderr.take().expect("stderr piped above");
    let (lines, seen) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in std::io::BufReader::new(stderr).lines() {
            let Ok(line) = line else { break };
            all.push_str(&line);
            all.push('\n');
            let _ = lines.send(line);
        }
        all
    });
    let give_up = std::time::Instant::now() + within;
    loop {
        let left = give_up.saturating_duration_since(std::time::Instant::now());
        match seen.recv_timeout(left) {
            Ok(line) if line.contains(needle) => return (child, reader),
            Ok(_) => {}
            Err(_) => {
                let _ = child.kill();
                let _ = child.wait();
                let said = reader.join().unwrap_or_default();
                panic!("no line with '{needle}' within {within:?}; it said:\n{said}");
            }
        }
    }
}

/// A subscriber to `<prefix>/plant-state` that stays open across the steps
/// of a test, so that "since then" can be asked: a thread drains it every
/// millisecond into a queue of its own, which loses nothing.
pub struct PlantStateWatch {
    states: std::sync::mpsc::Receiver<common::msg::PlantState>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    service: String,
}

impl PlantStateWatch {
    /// Subscribed once this returns: every state published from then on is seen.
    pub fn open(prefix: &str) -> Self {
        use common::channel::{self, Kind, ServiceNames};
        use std::sync::atomic::Ordering;
        let names = ServiceNames::new(prefix).unwrap();
        let service = names.plant_state.to_string();
        let (tx, states) = std::sync::mpsc::channel();
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::spawn(move || {
            let node = channel::node(&format!("test-watch-{}", std::process::id())).unwrap();
            let states = channel::pubsub::<common::msg::PlantState>(
                &node,
                &names.plant_state,
                Kind::Observation,
            )
            .and_then(|s| channel::subscriber(&s, channel::OBSERVER_BUFFER).map(|sub| (s, sub)));
            let (_service, sub) = match states {
                Ok(s) => s,
                Err(e) => return ready_tx.send(Err(e.to_string())).unwrap(),
            };
            ready_tx.send(Ok(())).unwrap();
            while !stopped.load(Ordering::Relaxed) {
                while let Some(s) = sub.receive().unwrap() {
                    if tx.send(*s).is_err() {
                        return;
                    }
                }
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        });
        if let Err(e) = ready.recv().expect("the watch thread answers") {
            panic!("{e}");
        }
        Self {
            states,
            stop,
            thread: Some(thread),
            service,
        }
    }

    /// The newest state received so far (all before it are taken), if any.
    pub fn newest(&self) -> Option<common::msg::PlantState> {
        self.states.try_iter().last()
    }

    /// Takes states until one that `want` takes; fails naming `what` if
    /// none comes within `within`.
    pub fn wait(
        &self,
        what: &str,
        within: std::time::Duration,
        want: impl Fn(&common::msg::PlantState) -> bool,
    ) -> common::msg::PlantState {
        let give_up = std::time::Instant::now() + within;
        loop {
            let left = give_up.saturating_duration_since(std::time::Instant::now());
            match self.states.recv_timeout(left) {
                Ok(s) if want(&s) => return s,
                Ok(_) => {}
                Err(_) => panic!("no {what} on '{}' within {within:?}", self.service),
            }
        }
    }
}

impl Drop for PlantStateWatch {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Waits until the publish-subscribe service `service` exists and its port
/// counts take `want(publishers, subscribers)`; fails naming `what` and the
/// service if that does not come within `within`. The barrier for "the
/// peer has opened its ports", which its messages may not say.
pub fn wait_for_ports<T: common::observe::Payload>(
    service: &common::channel::ServiceName,
    what: &str,
    within: std::time::Duration,
    want: impl Fn(usize, usize) -> bool,
) {
    let node = common::channel::node(&format!("test-ports-{}", std::process::id())).unwrap();
    if let Err(e) = common::observe::wait_for_ports::<T>(&node, service, what, within, want) {
        panic!("{e}");
    }
}

/// What a child writes on one of its pipes, read on a thread of its own so
/// that a test can wait for a line while the child runs.
pub struct Tail {
    text: std::sync::Arc<Mutex<Vec<u8>>>,
    reader: std::thread::JoinHandle<()>,
}

impl Tail {
    pub fn new(mut stream: impl std::io::Read + Send + 'static) -> Self {
        let text = std::sync::Arc::new(Mutex::new(Vec::new()));
        let sink = text.clone();
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n @ 1..) = stream.read(&mut buf) {
                sink.lock().unwrap().extend_from_slice(&buf[..n]);
            }
        });
        Self { text, reader }
    }

    /// What has come so far.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.text.lock().unwrap()).into_owned()
    }

    /// Waits until what has come holds `needle`; fails naming `what` and
    /// showing what did come if it is not there within `within`.
    pub fn wait_for(&self, needle: &str, what: &str, within: std::time::Duration) {
        let give_up = std::time::Instant::now() + within;
        while !self.text().contains(needle) {
            assert!(
                std::time::Instant::now() < give_up,
                "no {what} ({needle:?}) within {within:?}; got: {:?}",
                self.text()
            );
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }

    /// Everything, once the pipe has closed (the child has ended).
    pub fn finish(self) -> String {
        let Self { text, reader } = self;
        reader.join().unwrap();
        let text = text.lock().unwrap();
        String::from_utf8_lossy(&text).into_owned()
    }
}

/// The cycles after the controller's last answer, in the trajectory of a
/// run whose controller was killed, checked: every one a miss, safe by the
/// `safe_after`-th (earlier if the plant was safe already) and to the last
/// cycle. Returns them and the index among them of the first safe one.
pub fn safe_to_the_end_after_the_last_answer(
    rows: &[common::msg::PlantState],
    safe_after: usize,
) -> (&[common::msg::PlantState], usize) {
    use common::msg::flags;
    let last_answer = rows
        .iter()
        .rposition(|r| r.t_torque_ns != 0)
        .expect("the controller answered before it was killed");
    let after = &rows[last_answer + 1..];
    assert!(
        after.iter().all(|r| r.flags & flags::MISS != 0),
        "every cycle after the last answer is a miss"
    );
    let first_safe = after
        .iter()
        .position(|r| r.flags & flags::SAFE != 0)
        .expect("the plant entered its safe state after the last answer");
    assert!(
        first_safe < safe_after,
        "safe only at the {}th miss",
        first_safe + 1
    );
    assert!(
        after[first_safe..]
            .iter()
            .all(|r| r.flags & flags::SAFE != 0),
        "safe to the end"
    );
    (after, first_safe)
}

/// What a plant said and wrote in a run whose controller was killed.
pub struct KilledController {
    /// Its whole trajectory, checked: 3000 cycles, every one in order.
    pub rows: Vec<common::msg::PlantState>,
    /// Its plant.json.
    pub report: Value,
    pub stderr: String,
}

/// A real-time loop on `prefix` (3 s at 1 kHz, `--safe-after 3` and
/// `plant_args`) whose controller is SIGKILLed once it has answered past
/// cycle 1000; the plant must run its whole schedule and exit 0.
pub fn kill_the_controller_mid_run(prefix: &str, plant_args: &[&str]) -> KilledController {
    let dir = tempfile::tempdir().unwrap();
    let mut controller = Command::new(bin("controller-proc"))
        .args(["--prefix", prefix, "--core", "1"])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", prefix, "--duration", "3", "--core", "0"])
        .args(["--safe-after", "3", "--out"])
        .arg(dir.path())
        .args(plant_args)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Killed by the loop's own count, not after a sleep.
    wait_for_plant_state(
        prefix,
        "answered cycle past 1000",
        std::time::Duration::from_secs(30),
        answered_at_or_after(1001),
    );
    controller.kill().unwrap(); // SIGKILL: no goodbye
    controller.wait().unwrap();
    let plant = plant.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&plant.stderr).into_owned();
    assert!(plant.status.success(), "{stderr}");
    // The plant kept its schedule: every cycle ran, in order.
    let rows = common::report::read_plant_csv(&dir.path().join("plant-trajectory.csv")).unwrap();
    assert_eq!(rows.len(), 3000);
    assert!(rows.iter().enumerate().all(|(i, r)| r.seq == i as u64));
    let text = std::fs::read_to_string(dir.path().join("plant.json")).unwrap();
    KilledController {
        rows,
        report: serde_json::from_str(&text).unwrap(),
        stderr,
    }
}

/// An installed tool `name`: on PATH, or in cargo's bin folder (where
/// `cargo install` puts it), if anywhere.
pub fn installed(name: &str) -> Option<PathBuf> {
    let cargo_bin = std::env::var_os("CARGO_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".cargo")))
        .map(|c| c.join("bin"));
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(cargo_bin)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// iceoryx2's CLI, which `.ci/run` installs: `cargo install` it by hand
/// elsewhere.
pub const IOX2_INSTALL: &str = "cargo install iceoryx2-cli --version 0.10.0";
/// iceoryx2's zenoh link tunnel (`iox2 link tunnel zenoh`).
pub const TUNNEL_INSTALL: &str =
    "cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0";

/// [`installed`] `name` at iceoryx2 0.10.0, the loop's version (its shared
/// memory layout is 0.10.0's); fails naming `install` when it is missing
/// or at another version.
pub fn installed_at_0_10(name: &str, install: &str) -> PathBuf {
    let exe = installed(name)
        .unwrap_or_else(|| panic!("{name} not found on PATH nor in ~/.cargo/bin: `{install}`"));
    let version = Command::new(&exe).arg("--version").output().unwrap();
    let version = String::from_utf8_lossy(&version.stdout);
    assert!(
        version.contains("0.10.0"),
        "{} is '{}', not iceoryx2 0.10.0's (the loop's shared memory is 0.10.0's): `{install} --force`",
        exe.display(),
        version.trim()
    );
    exe
}

/// The workspace's root folder.
/// `bench ARGS --out OUT`, which must succeed; its stdout and stderr.
pub fn bench_into(args: &[&str], out: &Path) -> String {
    let o = Command::new(bin("bench"))
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "bench {args:?}: {text}");
    text
}

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// A Python plant's CSV (examples/python/flexjoint_plant.py `--csv`, of
/// plant.py and the MuJoCo plant): (seq, q2 = y, u, flags) per cycle.
pub fn read_py_plant(path: &Path) -> Vec<(u64, f64, f64, u32)> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            (
                rec[0].parse().unwrap(),
                rec[4].parse().unwrap(),
                rec[6].parse().unwrap(),
                rec[7].parse().unwrap(),
            )
        })
        .collect()
}

/// The official iceoryx2 Python bindings at the Rust crate's version.
pub const ICEORYX2_PY: &str = "iceoryx2==0.10.0";

/// A Python example of examples/python.
pub fn python_example(name: &str) -> PathBuf {
    workspace().join("examples/python").join(name)
}

/// A Python with `iceoryx2` importable: `$FLEXJOINT_PYTHON`, or a virtual
/// environment at `target/py-venv` that the first test to need it creates
/// ([`install_once`]: one install for every test and cargo run at once).
pub fn python() -> &'static Path {
    ready(python_env())
}

fn python_env() -> &'static Result<PathBuf, String> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PY.get_or_init(|| {
        venv_python(
            "FLEXJOINT_PYTHON",
            "target/py-venv",
            &[ICEORYX2_PY],
            "the official Python bindings, for the Python peers' tests; a wheel from PyPI, about half a minute",
            "import iceoryx2",
        )
    })
}

/// The environment's Python, or the test fails naming why there is none.
fn ready(env: &'static Result<PathBuf, String>) -> &'static Path {
    env.as_deref().unwrap_or_else(|e| panic!("{e}"))
}

/// On a fresh clone the three environments take about 25 s to make (pip
/// from its cache; minutes without it), and the first test to need each
/// paid for it holding the loop lock, every other loop test waiting. A
/// run of the whole suite, which needs all three, makes them on a thread
/// of its own from its first loop test on; a test that needs one before
/// it is ready waits for it. A run filtered by name makes only what its
/// tests use, when they use it (started here, an install could outlive
/// the test binary).
fn make_the_pythons_meanwhile() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // libtest's arguments are all options when no name filters the run.
        if std::env::args().skip(1).all(|a| a.starts_with('-')) {
            std::thread::spawn(|| {
                let _ = (python_env(), viewers_env(), mujoco_env());
            });
        }
    });
}

/// The viewers' readers, pinned: Foxglove's MCAP reader, Perfetto's
/// generated protos (`perfetto_trace_pb2`, with the protobuf runtime), a
/// WebSocket client, and the two independent readers of ROS 2 bags
/// (Ternaris' rosbags, the MCAP project's ROS 2 decoder); lz4 for the
/// MCAP chunks.
pub const VIEWERS_PY: [&str; 7] = [
    "mcap==1.6.0",
    "lz4==4.4.5",
    "perfetto==0.59.1",
    "protobuf==7.37.1",
    "websockets==17.4",
    "rosbags==0.11.9",
    "mcap-ros2-support==0.6.0",
];

/// A Python with the viewers' readers ([`VIEWERS_PY`]): `$FLEXJOINT_VIEWERS_PYTHON`,
/// or a virtual environment at `target/py-viewers` made once ([`install_once`]).
pub fn viewers_python() -> &'static Path {
    ready(viewers_env())
}

fn viewers_env() -> &'static Result<PathBuf, String> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PY.get_or_init(|| {
        venv_python(
            "FLEXJOINT_VIEWERS_PYTHON",
            "target/py-viewers",
            &VIEWERS_PY,
            "independent readers of the MCAP, Perfetto and ROS 2 bag exports, from PyPI, about half a minute",
            "import mcap, websockets, rosbags.highlevel, mcap_ros2.decoder; from perfetto.protos.perfetto.trace import perfetto_trace_pb2",
        )
    })
}

/// A Python with the MuJoCo plant's packages, as pinned in
/// `examples/mujoco/requirements.txt` (iceoryx2's and MuJoCo's official
/// bindings): `$FLEXJOINT_MUJOCO_PYTHON`, or a virtual environment at
/// `target/py-mujoco` made once ([`install_once`]).
pub fn mujoco_python() -> &'static Path {
    ready(mujoco_env())
}

fn mujoco_env() -> &'static Result<PathBuf, String> {
    static PY: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    PY.get_or_init(|| {
        let requirements = workspace().join("examples/mujoco/requirements.txt");
        venv_python(
            "FLEXJOINT_MUJOCO_PYTHON",
            "target/py-mujoco",
            &["-r", requirements.to_str().expect("a UTF-8 path")],
            "MuJoCo's and iceoryx2's Python bindings for the MuJoCo plant, from PyPI, about a minute",
            "import iceoryx2, mujoco",
        )
    })
}

/// `$env`, or the Python of a virtual environment at `<workspace>/dir`
/// with `packages` installed once, checked by running `check`; if it
/// cannot be made, why, naming the command to run by hand.
fn venv_python(
    env: &str,
    dir: &str,
    packages: &[&str],
    why: &str,
    check: &str,
) -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os(env) {
        return Ok(PathBuf::from(p));
    }
    let venv = workspace().join(dir);
    // A folder made for another list of packages (an older checkout's) is
    // made again: `.packages` holds the list it was made with.
    let list = workspace().join(dir).join(".packages");
    let listed = packages.join(" ");
    if venv.join(".installed").is_file()
        && std::fs::read_to_string(&list).ok().as_deref() != Some(listed.as_str())
    {
        let _ = std::fs::remove_dir_all(&venv);
    }
    let by_hand = format!(
        "python3 -m venv {0} && {0}/bin/pip install {1}",
        venv.display(),
        packages.join(" ")
    );
    install_once(&venv, &format!("{} ({why})", packages.join(" ")), |dir| {
        let run = |cmd: &mut Command| match cmd.status() {
            Ok(s) if s.success() => Ok(()),
            Ok(s) => Err(format!("{cmd:?}: {s}")),
            Err(e) => Err(format!("{cmd:?}: {e}")),
        };
        run(Command::new("python3").args(["-m", "venv"]).arg(dir))?;
        run(Command::new(dir.join("bin/python"))
            .args(["-m", "pip", "install", "-q"])
            .args(packages))?;
        run(Command::new(dir.join("bin/python")).args(["-c", check]))?;
        std::fs::write(dir.join(".packages"), &listed).map_err(|e| format!("{}: {e}", dir.display()))
    })
    .map_err(|e| {
        format!(
            "could not create {} ({e}); needs python3 with venv and PyPI, or run by hand: {by_hand}",
            venv.display()
        )
    })?;
    Ok(venv.join("bin/python"))
}

/// The whole Chunk records in an MCAP file being written, by its record
/// framing (the spec's opcode 0x06, a u64 length, the body), up to the
/// first record the file does not hold whole yet.
pub fn whole_chunks(path: &Path) -> usize {
    const MAGIC: usize = 8;
    const CHUNK: u8 = 0x06;
    let b = std::fs::read(path).unwrap_or_default();
    let (mut at, mut chunks) = (MAGIC, 0);
    while let Some(head) = b.get(at..at + 9) {
        let len = u64::from_le_bytes(head[1..9].try_into().unwrap()) as usize;
        if b.len() - at - 9 < len {
            break;
        }
        chunks += usize::from(head[0] == CHUNK);
        at += 9 + len;
    }
    chunks
}

/// Runs `tests/viewers/<script>` with `args` under [`viewers_python`];
/// panics with its words unless it passes; what it printed on stdout.
pub fn viewers_check(script: &str, args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(viewers_python())
        .arg(workspace().join("tests/viewers").join(script))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run {script}: {e}"));
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(
        out.status.success(),
        "{script} {args:?}: {}\n{stderr}{stdout}",
        out.status
    );
    stdout
}

/// Installs what `install` puts into `dir`, once for every test and cargo
/// run on the machine: under an exclusive flock(2) on `<dir>.lock`, so
/// that concurrent runs wait for one install instead of racing, and with
/// `<dir>/.installed` written last, so that a folder without it (an
/// install killed half-way) is removed and done again. The kernel drops a
/// flock with the process that held it: a killed install leaves no stale
/// lock behind. Says on stderr what it installs and why it takes time.
pub fn install_once(
    dir: &Path,
    what: &str,
    install: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    use std::os::fd::AsRawFd;
    let done = dir.join(".installed");
    if done.is_file() {
        return Ok(());
    }
    let lock_path = dir.with_extension("lock");
    if let Some(parent) = lock_path.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    let lock =
        std::fs::File::create(&lock_path).map_err(|e| format!("{}: {e}", lock_path.display()))?;
    // SAFETY: flock(2) on a descriptor this function owns.
    if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) } != 0 {
        return Err(format!(
            "flock {}: {}",
            lock_path.display(),
            std::io::Error::last_os_error()
        ));
    }
    // Another run may have finished it while this one waited.
    if done.is_file() {
        return Ok(());
    }
    // Straight to stderr: libtest captures eprintln!, and whoever waits for
    // an install should see what it is.
    let say = |line: String| {
        use std::io::Write;
        let _ = writeln!(std::io::stderr(), "integration-tests: {line}");
    };
    if dir.exists() {
        say(format!(
            "{} has no .installed mark (an install that did not finish): removing it",
            dir.display()
        ));
        std::fs::remove_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    say(format!("installing {what} into {} (once)", dir.display()));
    install(dir)?;
    // Marked last; the lock goes with `lock` on return.
    std::fs::write(&done, what).map_err(|e| format!("{}: {e}", done.display()))
}

/// A logger CSV's rows, read through the report crate's definition
/// ([`common::report::logger_csv`]): its header is that one, and every
/// line after it is a whole row (a bad cell panics naming its column).
pub fn read_logger_rows(path: &Path) -> Vec<common::report::logger_csv::LoggerRow> {
    use common::report::logger_csv::{LoggerRow, HEADER};
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(HEADER), "{}", path.display());
    lines
        .enumerate()
        .map(|(i, l)| {
            LoggerRow::parse(l).unwrap_or_else(|e| panic!("{} line {}: {e}", path.display(), i + 2))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::install_once;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn concurrent_installs_wait_for_one_and_a_half_done_one_is_redone() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("tool");
        let runs = AtomicUsize::new(0);
        let install = |d: &std::path::Path| {
            runs.fetch_add(1, Ordering::SeqCst);
            std::thread::sleep(std::time::Duration::from_millis(50));
            std::fs::create_dir_all(d).unwrap();
            std::fs::write(d.join("bin"), "x").map_err(|e| e.to_string())
        };
        std::thread::scope(|s| {
            for _ in 0..4 {
                s.spawn(|| install_once(&dir, "a tool", install).unwrap());
            }
        });
        assert_eq!(
            runs.load(Ordering::SeqCst),
            1,
            "one install for four callers"
        );
        assert!(dir.join(".installed").is_file() && dir.join("bin").is_file());
        // Killed half-way: the folder is there, its mark is not.
        std::fs::remove_file(dir.join(".installed")).unwrap();
        std::fs::write(dir.join("partial"), "").unwrap();
        install_once(&dir, "a tool", install).unwrap();
        assert_eq!(runs.load(Ordering::SeqCst), 2);
        assert!(
            !dir.join("partial").exists(),
            "the half-done folder was removed"
        );
        // A failed install leaves no mark, and the next call tries again.
        let other = root.path().join("other");
        let err = install_once(&other, "b", |_| Err("no registry".into())).unwrap_err();
        assert_eq!(err, "no registry");
        assert!(!other.join(".installed").exists());
        install_once(&other, "b", install).unwrap();
        assert_eq!(runs.load(Ordering::SeqCst), 3);
    }
}
