//! `bench pair`: launches `plant-proc` and `controller-proc` pinned to two
//! cores, waits for both, and turns what they recorded into one summary.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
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

use crate::{output, plot, Failure};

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
    #[arg(long, value_enum, default_value = "zero")]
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
        .map_err(|e| Failure::Run(format!("cannot create {}: {e}", out.display())))?;
    let exe = std::env::current_exe()
        .map_err(|e| Failure::Run(format!("cannot locate bench itself: {e}")))?;
    let log_path = out.join("pair.log");
    let log = File::create(&log_path)
        .map_err(|e| Failure::Run(format!("cannot create {}: {e}", log_path.display())))?;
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

struct Peer {
    name: &'static str,
    child: Child,
    status: Option<ExitStatus>,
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

fn spawn(name: &'static str, bin: &Path, args: &[String], log: &Path) -> Result<Peer, Failure> {
    let log_file = File::create(log)
        .map_err(|e| Failure::Run(format!("cannot create {}: {e}", log.display())))?;
    let child = Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log_file)
        .spawn()
        .map_err(|e| Failure::Run(format!("cannot start {}: {e}", bin.display())))?;
    Ok(Peer {
        name,
        child,
        status: None,
        rss: RssTrack::default(),
    })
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
    let plant_bin = sibling_binary("plant-proc")?;
    let controller_bin = sibling_binary("controller-proc")?;
    common::channel::ServiceNames::new(&args.prefix).map_err(|e| Failure::Usage(e.to_string()))?;
    let period_us = 1e6 / cfg.sim.rate;
    if let Some(b) = args.budget_us {
        if !(b.is_finite() && b > 0.0 && b <= period_us) {
            return Err(Failure::Usage(format!(
                "--budget-us {b}: must be positive and at most the period ({period_us} µs)"
            )));
        }
    }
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
    std::fs::create_dir_all(&out)
        .map_err(|e| Failure::Run(format!("cannot create {}: {e}", out.display())))?;
    let config_path = out.join("config.toml");
    std::fs::write(&config_path, cfg.to_toml())
        .map_err(|e| Failure::Run(format!("cannot write {}: {e}", config_path.display())))?;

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
            let h = crate::pingpong::measure(
                &args.prefix,
                args.plant_core,
                args.controller_core,
                args.warmup_cycles,
                args.pingpong,
                pace,
                args.sched.wait,
            )?;
            common::report::write_hgrm(&out, name, &h)
                .map_err(|e| Failure::Run(format!("cannot write to {}: {e}", out.display())))?;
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
            &out.join("logger.log"),
        )?);
        // Its subscribers must exist before the plant's first sample, or the
        // first cycles are not recorded. Before the loop: polling is harmless.
        let log = out.join("logger.log");
        let ready = Instant::now();
        while !std::fs::read_to_string(&log).is_ok_and(|t| t.contains("subscribed to")) {
            if ready.elapsed() > Duration::from_secs(10) {
                let _ = peers[0].child.kill();
                return Err(Failure::Run(format!(
                    "logger-proc did not subscribe within 10 s (see {})",
                    log.display()
                )));
            }
            if let Ok(Some(st)) = peers[0].child.try_wait() {
                return Err(Failure::Run(format!(
                    "logger-proc ended with {} before the loop started: {}",
                    describe(&st),
                    std::fs::read_to_string(&log).unwrap_or_default().trim()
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
            &out.join("controller.log"),
        )?,
        spawn(
            "plant-proc",
            &plant_bin,
            &plant_args,
            &out.join("plant.log"),
        )?,
    ]);
    // Both end on their own: the plant after its cycles, the controller on
    // the plant's end-of-run sample (or when the plant is gone).
    let limit = Duration::from_secs_f64(cfg.sim.duration + 60.0);
    let bar = crate::progress::timed(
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
    let summary = summarize(&cfg, args, &out, &env, &statuses, pingpong).map(|(mut s, rows)| {
        s["steal_ms_per_s"] = json!(steal_ms_per_s);
        s["rss_kb"] = json!(rss);
        if args.logger {
            s["logger"] = read_json::<Value>(&out.join("logger.csv.json")).unwrap_or(Value::Null);
        }
        (s, rows)
    });
    match summary {
        Ok((summary, rows)) => {
            output::write_json(&out.join("summary.json"), &summary)?;
            output::write_csv(&out.join("trajectory.csv"), &rows)?;
            if let Err(e) = latency_plot(&out) {
                eprintln!("bench pair: {e}");
            }
            if let Err(e) = plot::response(
                &out.join("response.png"),
                &rows,
                "closed loop over iceoryx2",
            ) {
                eprintln!("bench pair: {e}");
            }
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&summary).unwrap_or_default()
                );
            } else {
                print_summary(&summary, &out);
            }
        }
        Err(e) => {
            eprintln!("bench pair: no summary: {e}");
            for p in &peers {
                let log = out.join(format!("{}.log", p.name.trim_end_matches("-proc")));
                if let Ok(text) = std::fs::read_to_string(&log) {
                    eprintln!("--- {} ---\n{}", p.name, text.trim_end());
                }
            }
        }
    }
    if failed.is_empty() && stopped {
        Err(Failure::Stopped(format!(
            "stopped by a signal; what the loop recorded up to then is in {}",
            out.display()
        )))
    } else if failed.is_empty() {
        Ok(())
    } else {
        Err(Failure::Run(format!(
            "{} (logs in {})",
            failed.join("; "),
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
    let plant: PlantReport = read_json(&out.join("plant.json"))?;
    let controller: Option<ControllerReport> = read_json(&out.join("controller.json")).ok();
    let traj = report::read_plant_csv(&out.join("plant-trajectory.csv"))?;
    let tel = report::read_telemetry_csv(&out.join("controller-telemetry.csv")).unwrap_or_default();
    let rows = join(cfg, &traj, &tel);

    let offline = Simulation::new(cfg).map_err(|e| e.to_string())?.run();
    let offline_max_abs_diff = rows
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

    let mut latency: BTreeMap<String, Summary> = plant.latency_ns.clone();
    if let Some(c) = &controller {
        latency.extend(c.latency_ns.clone());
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
        "tracking": m.tracking,
        "observer_error": m.observer_error,
        "offline_max_abs_diff": offline_max_abs_diff,
        "faults": crate::sim_cmd::fault_responses(cfg, &rows).map_err(|e| e.to_string())?,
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
        "controller_end": controller.as_ref().map(|c| c.end_reason.clone()),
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
    println!(
        "  tracking |y - yr| after {} s: rms {:.3e} rad, max {:.3e} rad; offline max |y_loop - y_sim| = {:e}",
        s["tracking"]["settle"],
        s["tracking"]["rms"].as_f64().unwrap_or(f64::NAN),
        s["tracking"]["max"].as_f64().unwrap_or(f64::NAN),
        s["offline_max_abs_diff"].as_f64().unwrap_or(f64::NAN)
    );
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

fn latency_plot(out: &Path) -> Result<(), String> {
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
    plot::percentiles(
        &out.join("latency.png"),
        "latency by leg (HdrHistogram percentiles)",
        &curves,
    )
    .map_err(|e| e.to_string())
}
