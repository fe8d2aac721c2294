//! `bench pair`: launches `plant-proc` and `controller-proc` pinned to two
//! cores, waits for both, and turns what they recorded into one summary.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use common::cli::{CoreArg, ParamArgs};
use common::config::Config;
use common::msg::{flags, PlantState, Telemetry};
use common::report::{self, ControllerReport, PlantReport};
use common::rt::Environment;
use common::sim::{self, Row, Simulation};
use common::stats::{parse_hgrm, Summary};
use common::transform;
use serde_json::{json, Value};

use crate::render::{output, plot};
use crate::Failure;

/// The legs, in the order the summary shows them.
pub const LEGS: [&str; 6] = [
    "round_trip",
    "plant_to_controller",
    "compute",
    "controller_to_plant",
    "plant_wake_jitter",
    "controller_jitter",
];

#[derive(clap::Args)]
pub struct PairArgs {
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub sched: common::cli::SchedArgs,
    /// Prefix of the services.
    #[arg(long, default_value = common::channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Torque deadline after the scheduled start of each cycle (µs); default half the period.
    #[arg(long, value_name = "US", allow_hyphen_values = true)]
    pub budget_us: Option<f64>,
    /// Cycles left out of the statistics at the start.
    #[arg(long, default_value_t = 200)]
    pub warmup_cycles: u64,
    /// Core of the plant process (or none).
    #[arg(long, default_value = "0")]
    pub plant_core: CoreArg,
    /// Core of the controller process (or none).
    #[arg(long, default_value = "1")]
    pub controller_core: CoreArg,
    /// Results folder; default a fresh folder under runs/.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Extra flags for controller-proc (testing), e.g. "--inject-delay-us 800".
    #[arg(long, value_name = "FLAGS", allow_hyphen_values = true, hide = true)]
    pub controller_extra: Option<String>,
    /// Before the loop, time this many round trips of a bare iceoryx2
    /// ping-pong of the same payloads on the same cores (0: none).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub pingpong: u64,
    /// Print the JSON summary instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Consecutive misses that put the plant in its safe state (0: never).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub safe_after: u32,
    /// Consecutive valid answers that end the safe state.
    #[arg(long, default_value_t = 10, value_name = "M", value_parser = clap::value_parser!(u32).range(1..))]
    pub resume_after: u32,
    /// Torque law in the safe state.
    #[arg(long, default_value = "zero", value_parser = |s: &str| s.parse::<common::watchdog::SafeTorque>())]
    pub safe_torque: common::watchdog::SafeTorque,
    /// D of the damping law (N·m·s/rad).
    #[arg(
        long,
        default_value_t = 0.5,
        value_name = "D",
        allow_hyphen_values = true
    )]
    pub safe_damping: f64,
    /// Also start logger-proc, recording the run to <out>/logger.csv.
    #[arg(long)]
    pub logger: bool,
    /// Sample each process's resident memory this often (s), from outside:
    /// one wake-up of the launcher each time.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub rss_every: f64,
}

/// logger-proc's files in the results folder (plant-proc's and
/// controller-proc's: `report::plant_files`, `report::controller_files`).
const LOGGER_FILES: [&str; 2] = ["logger.csv", "logger.csv.json"];

/// What the peers should leave in the results folder.
fn expected_files(logger: bool) -> Vec<String> {
    let mut v = report::plant_files();
    v.extend(report::controller_files());
    if logger {
        v.extend(LOGGER_FILES.map(String::from));
    }
    v
}

/// Where the loop binaries are: beside this executable.
pub fn sibling_binary(name: &str) -> Result<PathBuf, Failure> {
    let exe = std::env::current_exe()
        .map_err(|e| Failure::Run(format!("cannot locate bench itself: {e}")))?;
    let dir = exe
        .parent()
        .ok_or_else(|| Failure::Run("bench has no parent folder".into()))?;
    let path = dir.join(name);
    if path.is_file() {
        Ok(path)
    } else {
        Err(Failure::Run(format!(
            "{} not found beside bench ({}): build the whole workspace first with `cargo build --release --workspace`",
            name,
            dir.display()
        )))
    }
}

/// `runs/<kind>-<unix seconds>-<pid>`: a results folder no other run uses.
pub fn fresh_run_dir(kind: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    PathBuf::from("runs").join(format!("{kind}-{secs}-{}", std::process::id()))
}

/// Runs `bench pair --json --out OUT ARGS…` as a child (one closed-loop run of
/// a sweep or of `bench transports`) and returns its summary. Its stderr goes
/// to OUT/pair.log; a run that printed no summary is an error naming the log.
pub fn run_child(out: &Path, extra: &[String]) -> Result<Value, Failure> {
    std::fs::create_dir_all(out)
        .map_err(|e| Failure::io("create", out, e))?;
    let exe = std::env::current_exe()
        .map_err(|e| Failure::Run(format!("cannot locate bench itself: {e}")))?;
    let log_path = out.join("pair.log");
    let log = File::create(&log_path)
        .map_err(|e| Failure::io("create", &log_path, e))?;
    let output = Command::new(exe)
        .args(["pair", "--json", "--out"])
        .arg(out)
        .args(extra)
        .stdin(Stdio::null())
        .stderr(log)
        .output()
        .map_err(|e| Failure::Run(format!("cannot start bench pair: {e}")))?;
    let summary: Value = serde_json::from_slice(&output.stdout).map_err(|_| {
        Failure::Run(format!(
            "bench pair {} printed no summary ({}); see {}",
            extra.join(" "),
            describe(&output.status),
            log_path.display()
        ))
    })?;
    if !output.status.success() {
        eprintln!(
            "bench: warning: bench pair {} ended with {} (see {})",
            extra.join(" "),
            describe(&output.status),
            log_path.display()
        );
    }
    Ok(summary)
}

fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

/// `plant.log` for plant-proc, and so on.
fn log_name(process: &str) -> String {
    format!("{}.log", process.trim_end_matches("-proc"))
}

struct Peer {
    name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
    /// Everything the process wrote on stderr, kept by `reader`.
    stderr: Arc<Mutex<String>>,
    /// Ends at the process's end; says what could not go into its log.
    reader: Option<std::thread::JoinHandle<Option<String>>>,
    rss: RssTrack,
}

/// A child's resident memory, sampled by the launcher while it runs.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct RssTrack {
    /// First sample (kB), --rss-every after the start: set-up and pre-faulting done.
    pub first_kb: Option<u64>,
    /// Last sample before it ended (kB).
    pub last_kb: Option<u64>,
    pub max_kb: u64,
    pub samples: u64,
}

impl RssTrack {
    fn sample(&mut self, pid: u32) {
        if let Some(kb) = common::rt::rss_kb(pid) {
            self.first_kb.get_or_insert(kb);
            self.last_kb = Some(kb);
            self.max_kb = self.max_kb.max(kb);
            self.samples += 1;
        }
    }
}

impl Peer {
    fn stderr(&self) -> String {
        self.stderr
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

/// Starts a process with its stderr on a pipe. A thread of ours reads the
/// pipe into memory and copies it into `log`: the process never writes to
/// the results folder through its stderr (on a full disk its eprintln!
/// would fail, and a failed eprintln! panics), and what it said reaches the
/// summary whatever the disk does. The loop processes write at their start
/// and at their end only, so the thread sleeps in read(2) during the loop.
fn spawn(name: &'static str, bin: &Path, args: &[String], log: &Path) -> Result<Peer, Failure> {
    let mut child = Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| Failure::Run(format!("cannot start {}: {e}", bin.display())))?;
    let pipe = child.stderr.take().expect("stderr is piped");
    let stderr = Arc::new(Mutex::new(String::new()));
    let reader = {
        let (text, log) = (Arc::clone(&stderr), log.to_path_buf());
        std::thread::Builder::new()
            .name(format!("{name} stderr"))
            .spawn(move || capture(pipe, &text, &log))
    };
    let reader = match reader {
        Ok(r) => r,
        Err(e) => {
            let _ = child.kill();
            return Err(Failure::Run(format!("cannot start a thread: {e}")));
        }
    };
    Ok(Peer {
        name,
        child,
        status: None,
        rss: RssTrack::default(),
        stderr,
        reader: Some(reader),
    })
}

/// Reads `pipe` to its end into `text`, line by line, and copies each line
/// into `log` until a write fails; returns that failure.
fn capture(pipe: ChildStderr, text: &Mutex<String>, log: &Path) -> Option<String> {
    // SIGALRM, SIGINT and SIGTERM must interrupt the main thread's waitpid
    // (wait_for_peers), not this thread's read.
    // SAFETY: plain signal-set calls on a local set; affects this thread only.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGALRM, libc::SIGINT, libc::SIGTERM] {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
    let failed = |e: std::io::Error| format!("cannot write {}: {e}", log.display());
    let mut file = File::create(log).map_err(failed);
    let mut reader = BufReader::new(pipe);
    let mut line = Vec::new();
    loop {
        line.clear();
        match reader.read_until(b'\n', &mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        text.lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_str(&String::from_utf8_lossy(&line));
        if let Ok(f) = &mut file {
            if let Err(e) = f.write_all(&line) {
                file = Err(failed(e));
            }
        }
    }
    file.err()
}

/// Writes one of `bench pair`'s own files; on failure says why on stderr,
/// removes what it left if it was not there before, and keeps the path.
fn attempt(path: &Path, unwritten: &mut Vec<String>, write: impl FnOnce() -> Result<(), Failure>) {
    let existed = path.exists();
    if let Err(e) = write() {
        let removed = !existed && path.exists() && std::fs::remove_file(path).is_ok();
        eprintln!(
            "bench pair: error: {e}{}",
            if removed {
                " (the incomplete file was removed)"
            } else {
                ""
            }
        );
        unwritten.push(path.display().to_string());
    }
}

/// SIGALRM's only job is to interrupt the blocked waitpid (EINTR).
extern "C" fn on_alarm(_: libc::c_int) {}

/// Waits for every peer, blocked in waitpid(2). A launcher that polls wakes
/// up on a core where a loop process spins and preempts it: polling every
/// 5 ms cost ~100 involuntary context switches per second per process on
/// the development VM, each a candidate deadline miss. The only wake-ups
/// left are SIGINT/SIGTERM (forwarded to the peers), the time limit, and,
/// when stderr is a terminal, one per second for the progress bar.
fn wait_for_peers(
    peers: &mut [Peer],
    started: Instant,
    limit: Duration,
    rss_every: Duration,
    bar: &indicatif::ProgressBar,
) {
    use std::io::IsTerminal;
    use std::os::unix::process::ExitStatusExt;
    let tick = if std::io::stderr().is_terminal() {
        rss_every.min(Duration::from_secs(1))
    } else {
        rss_every
    };
    let tick_s = tick.as_secs() as libc::time_t;
    let tick_us = tick.subsec_micros() as libc::suseconds_t;
    let mut next_rss = started + rss_every;
    // SAFETY: the handler does nothing; no SA_RESTART, so the
    // blocked waitpid returns EINTR on each tick.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_alarm as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGALRM, &action, std::ptr::null_mut());
        let every = libc::timeval {
            tv_sec: tick_s,
            tv_usec: tick_us,
        };
        let timer = libc::itimerval {
            it_interval: every,
            it_value: every,
        };
        libc::setitimer(libc::ITIMER_REAL, &timer, std::ptr::null_mut());
    }
    let mut forwarded = false;
    let mut killed = false;
    while peers.iter().any(|p| p.status.is_none()) {
        let mut raw = 0;
        // SAFETY: plain waitpid on any child of ours.
        let pid = unsafe { libc::waitpid(-1, &mut raw, 0) };
        if pid > 0 {
            if let Some(p) = peers.iter_mut().find(|p| p.child.id() as i32 == pid) {
                p.status = Some(ExitStatus::from_raw(raw));
            }
            continue;
        }
        let err = std::io::Error::last_os_error();
        if err.raw_os_error() != Some(libc::EINTR) {
            // ECHILD: nothing left to wait for (should not happen: we own them).
            for p in peers.iter_mut().filter(|p| p.status.is_none()) {
                p.status = p.child.try_wait().ok().flatten();
                if p.status.is_none() {
                    p.status = Some(ExitStatus::from_raw(255 << 8));
                }
            }
            break;
        }
        bar.set_position((started.elapsed().as_secs_f64() * 10.0) as u64);
        if Instant::now() >= next_rss {
            for p in peers.iter_mut().filter(|p| p.status.is_none()) {
                p.rss.sample(p.child.id());
            }
            next_rss += rss_every;
        }
        if common::rt::stop_requested() && !forwarded {
            for p in peers.iter().filter(|p| p.status.is_none()) {
                // SAFETY: plain kill(2) on our own child.
                unsafe { libc::kill(p.child.id() as i32, libc::SIGINT) };
            }
            forwarded = true;
        }
        if started.elapsed() > limit && !killed {
            for p in peers.iter_mut().filter(|p| p.status.is_none()) {
                let _ = p.child.kill();
            }
            killed = true;
        }
    }
    // SAFETY: disarms the timer set above.
    unsafe {
        let zero: libc::itimerval = std::mem::zeroed();
        libc::setitimer(libc::ITIMER_REAL, &zero, std::ptr::null_mut());
    }
}

pub fn run(args: &PairArgs) -> Result<(), Failure> {
    let cfg = args.params.resolve()?;
    common::cli::check_clock(&cfg).map_err(Failure::Usage)?;
    let plant_bin = sibling_binary("plant-proc")?;
    let controller_bin = sibling_binary("controller-proc")?;
    common::channel::ServiceNames::new(&args.prefix).map_err(|e| Failure::Usage(e.to_string()))?;
    // The plant's own check, on the same integer period: what passes here passes there.
    common::cli::budget_ns(args.budget_us, cfg.sim.period_ns()).map_err(Failure::Usage)?;
    args.sched.validate().map_err(Failure::Usage)?;
    if !(args.safe_damping.is_finite() && args.safe_damping >= 0.0) {
        return Err(Failure::Usage(format!(
            "--safe-damping {}: must be a finite number ≥ 0",
            args.safe_damping
        )));
    }
    if !(args.rss_every.is_finite() && args.rss_every >= 0.01) {
        return Err(Failure::Usage(format!(
            "--rss-every {}: must be at least 0.01 s",
            args.rss_every
        )));
    }
    if let (Some(p), Some(c)) = (args.plant_core.get(), args.controller_core.get()) {
        if p == c {
            eprintln!("bench pair: warning: plant and controller share core {p}; spin waits will starve each other");
        }
    }
    let out = args.out.clone().unwrap_or_else(|| fresh_run_dir("pair"));
    // A folder that cannot take config.toml (read-only, not creatable) is
    // refused before anything starts: nothing could be recorded.
    let folder = if args.out.is_some() {
        "--out"
    } else {
        "results folder"
    };
    std::fs::create_dir_all(&out).map_err(|e| {
        Failure::Usage(format!(
            "{folder} {}: cannot create the folder: {e}",
            out.display()
        ))
    })?;
    let config_path = out.join("config.toml");
    std::fs::write(&config_path, cfg.to_toml()).map_err(|e| {
        Failure::Usage(format!(
            "{folder} {}: cannot write config.toml there: {e}",
            out.display()
        ))
    })?;
    // What an earlier run left in the folder must not pass for this run's.
    for name in expected_files(true) {
        let _ = std::fs::remove_file(out.join(name));
    }
    // bench pair's own files that could not be written (why: on stderr).
    let mut unwritten: Vec<String> = Vec::new();

    let mut common_args = vec![
        "--config".to_string(),
        config_path.display().to_string(),
        "--prefix".into(),
        args.prefix.clone(),
        "--out".into(),
        out.display().to_string(),
    ];
    common_args.extend(args.sched.to_args());
    let mut controller_args = common_args.clone();
    controller_args.extend(["--core".into(), args.controller_core.to_string()]);
    if let Some(extra) = &args.controller_extra {
        controller_args.extend(extra.split_whitespace().map(String::from));
    }
    let mut plant_args = common_args;
    plant_args.extend([
        "--core".into(),
        args.plant_core.to_string(),
        "--warmup-cycles".into(),
        args.warmup_cycles.to_string(),
        "--safe-after".into(),
        args.safe_after.to_string(),
        "--resume-after".into(),
        args.resume_after.to_string(),
        "--safe-torque".into(),
        args.safe_torque.to_string(),
        "--safe-damping".into(),
        args.safe_damping.to_string(),
    ]);
    if let Some(b) = args.budget_us {
        plant_args.extend(["--budget-us".into(), b.to_string()]);
    }

    let pingpong = if args.pingpong > 0 {
        let period_ns = (1e9 / cfg.sim.rate).round() as u64;
        let mut both = Vec::new();
        for (name, pace) in [
            ("pingpong_round_trip", period_ns),
            ("pingpong_back_to_back", 0),
        ] {
            let h = crate::measure::pingpong::measure(
                &args.prefix,
                args.plant_core,
                args.controller_core,
                args.warmup_cycles,
                args.pingpong,
                pace,
                args.sched.wait,
            )?;
            let path = out.join(format!("{name}.hgrm"));
            attempt(&path, &mut unwritten, || {
                common::report::write_hgrm(&out, name, &h)
                    .map_err(|e| Failure::io("write", &path, e))
            });
            both.push(h.summary());
        }
        Some((both[0], both[1]))
    } else {
        None
    };
    common::rt::install_stop_handler();
    let env = Environment::probe();
    let steal_before = common::rt::steal_ms_by_core();
    let started = Instant::now();
    let mut peers = Vec::new();
    if args.logger {
        let logger_bin = sibling_binary("logger-proc")?;
        let logger_args: Vec<String> = vec![
            "--prefix".into(),
            args.prefix.clone(),
            "--out".into(),
            out.join("logger.csv").display().to_string(),
            "--wait-for-loop".into(),
            "30".into(),
        ];
        peers.push(spawn(
            "logger-proc",
            &logger_bin,
            &logger_args,
            &out.join(log_name("logger-proc")),
        )?);
        // Its subscribers must exist before the plant's first sample, or the
        // first cycles are not recorded. Before the loop: polling is harmless.
        let ready = Instant::now();
        while !peers[0].stderr().contains("subscribed to") {
            if ready.elapsed() > Duration::from_secs(10) {
                let _ = peers[0].child.kill();
                return Err(Failure::Run(format!(
                    "logger-proc did not subscribe within 10 s: {}",
                    peers[0].stderr().trim()
                )));
            }
            if let Ok(Some(st)) = peers[0].child.try_wait() {
                // Its last words reach the pipe before its end.
                if let Some(r) = peers[0].reader.take() {
                    let _ = r.join();
                }
                return Err(Failure::Run(format!(
                    "logger-proc ended with {} before the loop started: {}",
                    describe(&st),
                    peers[0].stderr().trim()
                )));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    peers.extend([
        spawn(
            "controller-proc",
            &controller_bin,
            &controller_args,
            &out.join(log_name("controller-proc")),
        )?,
        spawn(
            "plant-proc",
            &plant_bin,
            &plant_args,
            &out.join(log_name("plant-proc")),
        )?,
    ]);
    // Both end on their own: the plant after its cycles, the controller on
    // the plant's end-of-run sample (or when the plant is gone).
    let limit = Duration::from_secs_f64(cfg.sim.duration + 60.0);
    let bar = crate::render::progress::timed(
        Duration::from_secs_f64(cfg.sim.duration),
        &format!("bench pair {} Hz {}", cfg.sim.rate, args.sched.wait),
    );
    wait_for_peers(
        &mut peers,
        started,
        limit,
        Duration::from_secs_f64(args.rss_every),
        &bar,
    );
    bar.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let steal_ms_per_s: BTreeMap<String, f64> = common::rt::steal_ms_by_core()
        .iter()
        .zip(&steal_before)
        .enumerate()
        .map(|(core, (after, before))| (core.to_string(), (after - before) / wall_s))
        .collect();
    let statuses: BTreeMap<&str, String> = peers
        .iter()
        .map(|p| (p.name, describe(p.status.as_ref().expect("waited"))))
        .collect();
    // On Ctrl-C / SIGTERM the peers were told to stop: their exit 130 is
    // the clean end we asked for, not a failure.
    let stopped = common::rt::stop_requested();
    let failed: Vec<String> = peers
        .iter()
        .filter(|p| {
            let st = p.status.expect("waited");
            !(st.success() || stopped && st.code() == Some(130))
        })
        .map(|p| {
            format!(
                "{} ended with {}",
                p.name,
                describe(p.status.as_ref().unwrap())
            )
        })
        .collect();

    let rss: BTreeMap<&str, RssTrack> = peers.iter().map(|p| (p.name, p.rss)).collect();
    for p in &mut peers {
        if let Some(Ok(Some(e))) = p.reader.take().map(|r| r.join()) {
            eprintln!("bench pair: error: {e} (the log is incomplete; it is shown below)");
            unwritten.push(out.join(log_name(p.name)).display().to_string());
        }
    }
    // What the processes should have left and did not (each said why on
    // its stderr, shown below).
    let missing: Vec<String> = expected_files(args.logger)
        .iter()
        .map(|f| out.join(f))
        .filter(|p| !p.is_file())
        .map(|p| p.display().to_string())
        .collect();

    let summary = summarize(&cfg, args, &out, &env, &statuses, pingpong).map(|(mut s, rows)| {
        s["steal_ms_per_s"] = json!(steal_ms_per_s);
        s["files_missing"] = json!(missing);
        s["rss_kb"] = json!(rss);
        if args.logger {
            s["logger"] = read_json::<Value>(&out.join("logger.csv.json")).unwrap_or(Value::Null);
        }
        (s, rows)
    });
    let no_summary = summary.is_err();
    match summary {
        Ok((summary, rows)) => {
            // On screen first: the run's results do not depend on the disk.
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&summary).unwrap_or_default()
                );
            } else {
                print_summary(&summary, &out);
            }
            let path = out.join("summary.json");
            attempt(&path, &mut unwritten, || {
                output::write_json(&path, &summary)
            });
            // Without the plant's trajectory there is nothing to join or draw.
            if !rows.is_empty() {
                let path = out.join("trajectory.csv");
                attempt(&path, &mut unwritten, || output::write_csv(&path, &rows));
            }
            let path = out.join("latency.png");
            attempt(&path, &mut unwritten, || latency_plot(&out));
            if !rows.is_empty() {
                let path = out.join("response.png");
                attempt(&path, &mut unwritten, || {
                    plot::response(&path, &rows, "closed loop over iceoryx2")
                });
            }
        }
        Err(e) => eprintln!("bench pair: no summary: {e}"),
    }
    if no_summary || !failed.is_empty() || !missing.is_empty() || !unwritten.is_empty() {
        // Each process's own account (its summary line, what it could not
        // write), from memory: its log in the folder may be missing too.
        for p in &peers {
            eprintln!(
                "--- {} ({}) ---\n{}",
                p.name,
                describe(p.status.as_ref().expect("waited")),
                p.stderr().trim_end()
            );
        }
    }
    let mut problems = failed;
    let not_written: Vec<String> = missing.into_iter().chain(unwritten).collect();
    if !not_written.is_empty() {
        problems.push(format!("files not written: {}", not_written.join(", ")));
    }
    if problems.is_empty() && stopped {
        Err(Failure::Stopped(format!(
            "stopped by a signal; what the loop recorded up to then is in {}",
            out.display()
        )))
    } else if problems.is_empty() {
        Ok(())
    } else {
        Err(Failure::Run(format!(
            "{} (results in {})",
            problems.join("; "),
            out.display()
        )))
    }
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
}

/// Joins the plant's record with the controller's telemetry by sequence number.
pub fn join(cfg: &Config, plant: &[PlantState], telemetry: &[Telemetry]) -> Vec<Row> {
    let true_c = cfg.plant.coeffs();
    let mut by_seq: BTreeMap<u64, &Telemetry> = BTreeMap::new();
    for t in telemetry {
        by_seq.insert(t.seq, t);
    }
    plant
        .iter()
        .map(|p| {
            let x = common::Vec4::from(p.x);
            let tel = by_seq.get(&p.seq);
            let nan4 = [f64::NAN; 4];
            let z_hat = tel.map_or(nan4, |t| t.z_hat);
            let z = transform::to_z(&true_c, x);
            Row {
                t: p.sim_time,
                y: p.x[2],
                yr: tel.map_or_else(|| cfg.reference.sample(p.sim_time).r, |t| t.yr),
                u: p.u,
                q: p.x,
                z_hat,
                theta: tel.map_or(nan4, |t| t.theta),
                eta: tel.map_or(f64::NAN, |t| t.eta),
                s: tel.map_or(f64::NAN, |t| t.s),
                z_err: std::array::from_fn(|i| z[i] - z_hat[i]),
                saturated: p.flags & flags::SATURATED != 0,
            }
        })
        .collect()
}

fn summarize(
    cfg: &Config,
    args: &PairArgs,
    out: &Path,
    env: &Environment,
    statuses: &BTreeMap<&str, String>,
    pingpong: Option<(Summary, Summary)>,
) -> Result<(Value, Vec<Row>), String> {
    let plant: PlantReport = read_json(&out.join(report::PLANT_REPORT))?;
    let controller: Option<ControllerReport> = read_json(&out.join(report::CONTROLLER_REPORT)).ok();
    // Without the trajectory (a full disk) the latencies and counts still
    // make a summary; tracking and the offline comparison are null.
    let traj = report::read_plant_csv(&out.join(report::PLANT_TRAJECTORY)).ok();
    let tel =
        report::read_telemetry_csv(&out.join(report::CONTROLLER_TELEMETRY)).unwrap_or_default();
    let rows = traj.as_ref().map_or_else(Vec::new, |t| join(cfg, t, &tel));

    let (offline_max_abs_diff, m) = match traj {
        Some(_) => {
            let offline = Simulation::new(cfg).map_err(|e| e.to_string())?.run();
            let diff = rows
                .iter()
                .zip(&offline.rows)
                .map(|(a, b)| (a.y - b.y).abs())
                .fold(0.0, f64::max);
            let m = sim::metrics(
                &rows,
                1.0 / cfg.sim.rate,
                cfg.sim.settle(),
                &cfg.model.coeffs(),
            );
            (Some(diff), Some(m))
        }
        None => (None, None),
    };
    let mut latency: BTreeMap<String, Summary> = plant
        .latency_ns
        .iter()
        .map(|(l, s)| (l.name().to_string(), *s))
        .collect();
    if let Some(c) = &controller {
        latency.extend(c.latency_ns.iter().map(|(l, s)| (l.name().to_string(), *s)));
    }
    let latency_json: serde_json::Map<String, Value> = LEGS
        .iter()
        .map(|leg| {
            (
                leg.to_string(),
                json!(latency.get(*leg).copied().unwrap_or_default()),
            )
        })
        .collect();
    let loop_p50 = latency.get("round_trip").map_or(0, |s| s.p50);
    let pingpong_json = pingpong.map(|(paced, hot)| {
        json!({
            "round_trip": paced,
            "back_to_back": hot,
            "loop_p50_over_pingpong_p50": loop_p50 as f64 / paced.p50.max(1) as f64,
            "loop_p50_over_back_to_back_p50": loop_p50 as f64 / hot.p50.max(1) as f64,
        })
    });
    let summary = json!({
        "rate_hz": cfg.sim.rate,
        "cycles": plant.cycles,
        "warmup_cycles": plant.warmup_cycles,
        "measured_cycles": plant.cycles.saturating_sub(plant.warmup_cycles),
        "budget_ns": plant.budget_ns,
        "wait": args.sched.wait.to_string(),
        "deadline_misses": plant.deadline_misses,
        "longest_miss_run": plant.longest_miss_run,
        "warmup_misses": plant.warmup_misses,
        "stale_torques": plant.stale_torques,
        "torque_rejections": plant.torque_rejections,
        "sensor_rejections": controller.as_ref().map(|c| c.sensor_rejections),
        "watchdog": plant.watchdog,
        "safe_torque": plant.safe_torque,
        "controller_gaps": controller.as_ref().map(|c| c.gaps),
        "controller_answered": controller.as_ref().map(|c| c.answered),
        "latency_ns": latency_json,
        "tracking": m.as_ref().map(|m| &m.tracking),
        "observer_error": m.as_ref().map(|m| &m.observer_error),
        "offline_max_abs_diff": offline_max_abs_diff,
        "faults": crate::commands::sim::fault_responses(cfg, &rows).map_err(|e| e.to_string())?,
        "pingpong": pingpong_json,
        "allocations_in_cycle": {
            "plant": plant.allocations_in_cycle,
            "plant_pool": plant.pool_allocations_in_cycle,
            "plant_transport_loans": plant.transport_loans_in_cycle,
            "controller": controller.as_ref().map(|c| c.allocations_in_cycle),
            "controller_pool": controller.as_ref().map(|c| c.pool_allocations_in_cycle),
            "controller_transport_loans": controller.as_ref().map(|c| c.transport_loans_in_cycle),
        },
        "cpu": {
            "plant": plant.cpu,
            "controller": controller.as_ref().map(|c| c.cpu),
        },
        "processes": statuses,
        "controller_end": controller.as_ref().map(|c| c.end_reason),
        "rt": { "plant": plant.rt, "controller": controller.as_ref().map(|c| c.rt.clone()) },
        "environment": env,
        "cores": { "plant": args.plant_core.to_string(), "controller": args.controller_core.to_string() },
    });
    Ok((summary, rows))
}

fn us(ns: &Value) -> String {
    ns.as_f64()
        .map_or("-".into(), |v| format!("{:.2}", v / 1e3))
}

/// One line of the percentile table, values in µs.
fn print_row(label: &str, l: &Value) {
    println!(
        "  {:<22}{:>9}{:>9}{:>9}{:>9}{:>10}{:>10}{:>11}",
        label,
        us(&l["min"]),
        us(&l["p50"]),
        us(&l["p90"]),
        us(&l["p99"]),
        us(&l["p999"]),
        us(&l["p9999"]),
        us(&l["max"])
    );
}

fn print_summary(s: &Value, out: &Path) {
    println!(
        "bench pair: {} cycles at {} Hz ({} warm-up), wait = {}, budget {} µs",
        s["cycles"],
        s["rate_hz"],
        s["warmup_cycles"],
        s["wait"].as_str().unwrap_or(""),
        us(&s["budget_ns"])
    );
    println!(
        "\n  {:<22}{:>9}{:>9}{:>9}{:>9}{:>10}{:>10}{:>11}   (µs)",
        "leg", "min", "p50", "p90", "p99", "p99.9", "p99.99", "max"
    );
    for leg in LEGS {
        print_row(leg, &s["latency_ns"][leg]);
    }
    let pp = &s["pingpong"];
    if !pp.is_null() {
        for (label, key) in [
            ("ping-pong, loop's pace", "round_trip"),
            ("ping-pong, back to back", "back_to_back"),
        ] {
            print_row(label, &pp[key]);
        }
        println!(
            "\n  loop round trip p50 / bare iceoryx2 ping-pong p50 = {:.2} at the loop's pace, {:.2} back to back (same cores, same run)",
            pp["loop_p50_over_pingpong_p50"].as_f64().unwrap_or(f64::NAN),
            pp["loop_p50_over_back_to_back_p50"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let misses = s["deadline_misses"].as_u64().unwrap_or(0);
    let measured = s["measured_cycles"].as_u64().unwrap_or(0).max(1);
    let verdict = if misses == 0 { "MET" } else { "MISSED" };
    println!(
        "\n  budget {} µs: {verdict} — {misses} misses in {measured} measured cycles ({:.4} %), longest run {}",
        us(&s["budget_ns"]),
        100.0 * misses as f64 / measured as f64,
        s["longest_miss_run"]
    );
    if s["tracking"].is_null() {
        println!("  tracking: no trajectory (plant-trajectory.csv was not written)");
    } else {
        println!(
            "  tracking |y - yr| after {} s: rms {:.3e} rad, max {:.3e} rad; offline max |y_loop - y_sim| = {:e}",
            s["tracking"]["settle"],
            s["tracking"]["rms"].as_f64().unwrap_or(f64::NAN),
            s["tracking"]["max"].as_f64().unwrap_or(f64::NAN),
            s["offline_max_abs_diff"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let a = &s["allocations_in_cycle"];
    println!(
        "  system allocations in the cycle: plant {}, controller {} (pool blocks for iceoryx2's per-loan state: {} and {})",
        a["plant"], a["controller"], a["plant_pool"], a["controller_pool"]
    );
    let w = &s["watchdog"];
    if w["safe_entries"].as_u64().unwrap_or(0) > 0 {
        println!(
            "  watchdog: safe state ({} torque) entered {} times after {} misses in a row, {} cycles in it, left {} times",
            s["safe_torque"].as_str().unwrap_or("?"),
            w["safe_entries"],
            w["safe_after"],
            w["safe_cycles"],
            w["safe_exits"]
        );
    }
    let tr = &s["torque_rejections"];
    let sr = &s["sensor_rejections"];
    let n = |v: &Value| v.as_u64().unwrap_or(0);
    if ["nan", "infinite", "late", "foreign_seq", "saturated"]
        .iter()
        .any(|k| n(&tr[*k]) > 0)
        || n(&sr["non_finite_y"]) + n(&sr["non_finite_time"]) > 0
    {
        println!(
            "  guards: plant refused {} NaN, {} infinite torques, discarded {} late and {} foreign-seq answers, saturated {}; controller held its estimate over {} non-finite angles, {} non-finite times",
            tr["nan"], tr["infinite"], tr["late"], tr["foreign_seq"], tr["saturated"],
            sr["non_finite_y"], sr["non_finite_time"]
        );
    }
    if let Ok(faults) =
        serde_json::from_value::<Vec<common::fault::FaultResponse>>(s["faults"].clone())
    {
        output::print_fault_responses(&faults);
    }
    let lg = &s["logger"];
    if !lg.is_null() {
        println!(
            "  logger-proc: {} rows in {}; plant-state received {} (missed {}), telemetry {} (missed {})",
            lg["rows_written"],
            lg["csv"].as_str().unwrap_or("?"),
            lg["plant_state"]["received"],
            lg["plant_state"]["missed"],
            lg["telemetry"]["received"],
            lg["telemetry"]["missed"]
        );
    }
    let cpu = &s["cpu"];
    let f = |v: &Value| v.as_f64().map_or("-".into(), |x| format!("{x:.2}"));
    println!(
        "  CPU per second of loop: plant {} ({} preemptions), controller {} ({} preemptions)",
        f(&cpu["plant"]["cpu_per_s"]),
        cpu["plant"]["involuntary_switches"],
        f(&cpu["controller"]["cpu_per_s"]),
        cpu["controller"]["involuntary_switches"]
    );
    if let Some(m) = s["steal_ms_per_s"].as_object() {
        let by_core: Vec<String> = m
            .iter()
            .map(|(c, v)| format!("core {c} {:.1}", v.as_f64().unwrap_or(f64::NAN)))
            .collect();
        println!(
            "  time stolen by the hypervisor (ms per s of run, /proc/stat): {}",
            by_core.join(", ")
        );
    }
    let e = &s["environment"];
    println!(
        "  machine: {} | {} | sched_rt_runtime_us {} | {} cores, isolated [{}] | governor {} | clock {}",
        e["kernel"].as_str().unwrap_or("?"),
        e["preemption"].as_str().unwrap_or("?"),
        e["sched_rt_runtime_us"].as_str().unwrap_or("?"),
        e["cores_online"],
        e["isolated_cores"].as_str().unwrap_or(""),
        e["governor"].as_str().unwrap_or("n/a"),
        e["clocksource"].as_str().unwrap_or("?")
    );
    println!("  results in {}", out.display());
}

fn latency_plot(out: &Path) -> Result<(), Failure> {
    let mut curves = Vec::new();
    for leg in LEGS
        .iter()
        .chain(&["pingpong_round_trip", "pingpong_back_to_back"])
    {
        if let Ok(text) = std::fs::read_to_string(out.join(format!("{leg}.hgrm"))) {
            let c = parse_hgrm(&text);
            if !c.is_empty() {
                curves.push((*leg, c));
            }
        }
    }
    if curves.is_empty() {
        // Nothing measured (a run no longer than its warm-up): not a write failure.
        eprintln!("bench pair: no latency.png: no histogram has data");
        return Ok(());
    }
    plot::percentiles(
        &out.join("latency.png"),
        "latency by leg (HdrHistogram percentiles)",
        &curves,
    )
}
