//! `logger-proc`: records a running loop without slowing it.
//!
//! Subscribes to `<prefix>/sensor`, `torque`, `plant-state` and `telemetry`
//! as an ordinary subscriber (the loop never waits for it: when its buffers
//! are full the oldest samples are overwritten, and it counts the sequence
//! gaps as missed), joins plant-state and telemetry by sequence number and
//! writes one CSV row per cycle. It may be started and stopped while the
//! loop runs; it ends on the plant's END sample, on Ctrl-C / SIGTERM, after
//! `--duration`, or when the plant has been gone for `--loop-timeout`, and
//! in every case flushes what it has and writes its counts.

mod join;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use common::channel::{self, Kind, ServiceNames};
use common::cli::CoreArg;
use common::msg::{flags, PlantState, SensorSample, Telemetry, TorqueSample};
use common::rt;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use serde::Serialize;

#[derive(Parser)]
#[command(
    name = "logger-proc",
    version,
    about = "Records a running flexible-joint loop into one CSV, joined by sequence number"
)]
struct Args {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    prefix: String,
    /// The CSV to write (one row per cycle).
    #[arg(long, value_name = "FILE.csv", default_value = "logger.csv")]
    out: PathBuf,
    /// Counts as JSON (default: beside the CSV, `<out>.json`).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Stop after this long (s); 0: at the plant's END sample or on a signal.
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    duration: f64,
    /// How long to wait for a plant to appear (s).
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    wait_for_loop: f64,
    /// Once running, the loop counts as gone after this long without a sample (s).
    #[arg(
        long,
        default_value_t = 2.0,
        value_name = "S",
        allow_hyphen_values = true
    )]
    loop_timeout: f64,
    /// Sleep between drains (ms): each wake-up costs a loop core a little on a
    /// machine without a spare core; buffers hold 64 loop samples and 1024
    /// plant-state/telemetry samples.
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "MS",
        allow_hyphen_values = true
    )]
    poll_ms: f64,
    /// Core to pin to (best: one the loop does not use), or none.
    #[arg(long, default_value = "none")]
    core: CoreArg,
}

#[derive(Debug, Default, Serialize, Clone, Copy)]
struct StreamCount {
    received: u64,
    /// Sequence numbers skipped between two received samples: lost to a
    /// full buffer (or never sent, e.g. torques for missed cycles).
    missed: u64,
    first_seq: Option<u64>,
    last_seq: Option<u64>,
}

impl StreamCount {
    fn saw(&mut self, seq: u64) {
        self.received += 1;
        if let Some(last) = self.last_seq {
            if seq > last + 1 {
                self.missed += seq - last - 1;
            }
        } else {
            self.first_seq = Some(seq);
        }
        self.last_seq = Some(seq);
    }
}

#[derive(Debug, Default, Serialize)]
struct LoggerReport {
    prefix: String,
    csv: String,
    sensor: StreamCount,
    torque: StreamCount,
    plant_state: StreamCount,
    telemetry: StreamCount,
    rows_written: u64,
    rows_without_telemetry: u64,
    telemetry_unmatched: u64,
    /// "end" (the plant's END sample), "duration", "signal", "loop-gone".
    end_reason: String,
    write_error: Option<String>,
}

const CSV_HEAD: &str = "seq,t,y,yr,u,q1,q1_dot,q2,q2_dot,z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,flags,miss_run,t_sample_ns,t_recv_ns,t_send_ns,t_torque_ns,compute_ns";

fn write_row(w: &mut impl Write, p: &PlantState, t: Option<&Telemetry>) -> std::io::Result<()> {
    let nan = f64::NAN;
    let tel4 = |f: fn(&Telemetry) -> [f64; 4]| t.map_or([nan; 4], f);
    let z = tel4(|t| t.z_hat);
    let th = tel4(|t| t.theta);
    // `{}` prints the shortest decimal that reads back to the same f64.
    writeln!(
        w,
        "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
        p.seq,
        p.sim_time,
        p.x[2],
        t.map_or(nan, |t| t.yr),
        p.u,
        p.x[0],
        p.x[1],
        p.x[2],
        p.x[3],
        z[0],
        z[1],
        z[2],
        z[3],
        th[0],
        th[1],
        th[2],
        th[3],
        t.map_or(nan, |t| t.eta),
        t.map_or(nan, |t| t.s),
        p.flags,
        p.miss_run,
        p.t_sample_ns,
        t.map_or(0, |t| t.t_recv_ns),
        t.map_or(0, |t| t.t_send_ns),
        p.t_torque_ns,
        t.map_or(0, |t| t.compute_ns),
    )
}

fn fail(msg: impl std::fmt::Display, code: u8) -> ExitCode {
    common::say!("logger-proc: error: {msg}");
    ExitCode::from(code)
}

fn main() -> ExitCode {
    let args = Args::parse();
    for (flag, v, zero_ok) in [
        ("--duration", args.duration, true),
        ("--wait-for-loop", args.wait_for_loop, false),
        ("--loop-timeout", args.loop_timeout, false),
        ("--poll-ms", args.poll_ms, false),
    ] {
        if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
            return fail(format!("{flag} {v}: must be a positive number"), 2);
        }
    }
    let names = match ServiceNames::new(&args.prefix) {
        Ok(n) => n,
        Err(e) => return fail(e, 2),
    };
    // Refuse an unwritable file before subscribing to anything: the CSV is
    // created now; a --json elsewhere must have its folder (it is written at
    // the end; by default it goes beside the CSV).
    if let Some(json) = &args.json {
        if let Some(dir) = json.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return fail(
                    format!(
                        "--json {}: folder {} does not exist",
                        json.display(),
                        dir.display()
                    ),
                    2,
                );
            }
        }
    }
    let file = match File::create(&args.out) {
        Ok(f) => f,
        Err(e) => return fail(format!("cannot create {}: {e}", args.out.display()), 2),
    };
    match run(&args, &names, file) {
        Ok(code) => code,
        Err(e) => fail(e, 1),
    }
}

fn drain<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
    sub: &Subscriber<channel::Ipc, T, ()>,
    mut each: impl FnMut(T),
) -> Result<bool, String> {
    let mut any = false;
    loop {
        match sub.receive() {
            Ok(Some(s)) => {
                each(*s);
                any = true;
            }
            Ok(None) => return Ok(any),
            Err(e) => return Err(format!("receive failed: {e:?}")),
        }
    }
}

fn run(args: &Args, names: &ServiceNames, file: File) -> Result<ExitCode, String> {
    rt::install_stop_handler();
    if let Some(c) = args.core.get() {
        let step = rt::pin_to_core(c);
        common::say!("logger-proc: {step}");
    }
    let node = channel::node_for(
        "logger",
        &[
            &names.sensor,
            &names.torque,
            &names.plant_state,
            &names.telemetry,
        ],
    )?;
    let sensor_svc = channel::pubsub::<SensorSample>(&node, &names.sensor, Kind::Loop)?;
    let torque_svc = channel::pubsub::<TorqueSample>(&node, &names.torque, Kind::Loop)?;
    let state_svc = channel::pubsub::<PlantState>(&node, &names.plant_state, Kind::Observation)?;
    let tel_svc = channel::pubsub::<Telemetry>(&node, &names.telemetry, Kind::Observation)?;
    let sensor = channel::subscriber(&sensor_svc, channel::LOOP_MAX_BUFFER)?;
    let torque = channel::subscriber(&torque_svc, channel::LOOP_MAX_BUFFER)?;
    let state = channel::subscriber(&state_svc, channel::OBSERVER_BUFFER)?;
    let tel = channel::subscriber(&tel_svc, channel::OBSERVER_BUFFER)?;

    // bench pair --logger starts the plant only after this line.
    common::say!(
        "logger-proc: subscribed to {}/{{sensor,torque,plant-state,telemetry}}",
        args.prefix
    );
    let started = Instant::now();
    let mut rep = LoggerReport {
        prefix: args.prefix.clone(),
        csv: args.out.display().to_string(),
        ..Default::default()
    };
    let mut out = BufWriter::new(file);
    let mut write_error: Option<std::io::Error> = out
        .write_all(CSV_HEAD.as_bytes())
        .and_then(|_| out.write_all(b"\n"))
        .err();
    // A second of the loop at 1 kHz; at higher rates telemetry trails less.
    let mut joiner = join::Joiner::new(1000);
    let poll = Duration::from_secs_f64(args.poll_ms / 1e3);
    let end_at =
        (args.duration > 0.0).then(|| Instant::now() + Duration::from_secs_f64(args.duration));
    let mut last_sample = Instant::now();
    let mut last_flush = Instant::now();
    let mut ended_at: Option<Instant> = None;
    let mut loop_seen = false;
    loop {
        // Receiving keeps the subscribers' connections up to date: a
        // subscriber that only waits misses the first samples of a publisher
        // that appears meanwhile (seen: the first ~25 cycles). So drain from
        // the start, every millisecond until the loop runs.
        if !loop_seen {
            loop_seen = sensor_svc.dynamic_config().number_of_publishers() > 0;
            if !loop_seen && started.elapsed().as_secs_f64() > args.wait_for_loop {
                return Err(format!(
                    "no plant publishes on '{}' after {} s (start the loop with --prefix {})",
                    names.sensor, args.wait_for_loop, args.prefix
                ));
            }
        }
        // Until the first sample, a plant may still be waiting for its
        // controller: that is not a loop gone.
        if rep.sensor.received == 0 && rep.plant_state.received == 0 {
            last_sample = Instant::now();
        }
        let mut any = drain(&sensor, |s: SensorSample| {
            if s.flags & flags::END != 0 {
                ended_at.get_or_insert(Instant::now());
            } else {
                rep.sensor.saw(s.seq);
            }
        })?;
        any |= drain(&torque, |t: TorqueSample| rep.torque.saw(t.seq))?;
        any |= drain(&state, |p: PlantState| {
            rep.plant_state.saw(p.seq);
            joiner.plant(p);
        })?;
        any |= drain(&tel, |t: Telemetry| {
            rep.telemetry.saw(t.seq);
            joiner.telemetry(t);
        })?;
        write_ready(&mut joiner, false, &mut out, &mut rep, &mut write_error);
        if any {
            last_sample = Instant::now();
        }
        if last_flush.elapsed() > Duration::from_secs(1) && write_error.is_none() {
            write_error = out.flush().err();
            last_flush = Instant::now();
        }
        if rt::stop_requested() {
            rep.end_reason = "signal".into();
            break;
        }
        // After END, one more drain for the plant-state and telemetry that trail it.
        if ended_at.is_some_and(|t| t.elapsed() > Duration::from_millis(100)) {
            rep.end_reason = "end".into();
            break;
        }
        if end_at.is_some_and(|t| Instant::now() > t) {
            rep.end_reason = "duration".into();
            break;
        }
        if last_sample.elapsed().as_secs_f64() > args.loop_timeout {
            rep.end_reason = "loop-gone".into();
            break;
        }
        std::thread::sleep(if rep.plant_state.received > 0 {
            poll
        } else {
            Duration::from_millis(1)
        });
    }
    write_ready(&mut joiner, true, &mut out, &mut rep, &mut write_error);
    if write_error.is_none() {
        write_error = out.flush().err();
    }
    rep.rows_without_telemetry = joiner.rows_without_telemetry;
    rep.telemetry_unmatched = joiner.telemetry_unmatched;
    rep.write_error = write_error
        .as_ref()
        .map(|e| format!("cannot write {}: {e}", args.out.display()));
    common::say!(
        "logger-proc: {} rows to {} ({} without telemetry); received sensor {} torque {} plant-state {} telemetry {}; missed {} / {} / {} / {}; ended: {}",
        rep.rows_written,
        args.out.display(),
        rep.rows_without_telemetry,
        rep.sensor.received,
        rep.torque.received,
        rep.plant_state.received,
        rep.telemetry.received,
        rep.sensor.missed,
        rep.torque.missed,
        rep.plant_state.missed,
        rep.telemetry.missed,
        rep.end_reason
    );
    // The CSV took its space as the run went; the counts come last, and are
    // written even when the CSV could not be (that is what they report).
    let json_path = json_path(args);
    let json_error = common::report::write_json(&json_path, &rep).err();
    if let Some(e) = &rep.write_error {
        common::say!(
            "logger-proc: error: {e} ({} rows written before it)",
            rep.rows_written
        );
    }
    if let Some(e) = &json_error {
        common::say!(
            "logger-proc: error: cannot write {}: {e}",
            json_path.display()
        );
    }
    if rep.write_error.is_some() || json_error.is_some() {
        return Ok(ExitCode::FAILURE);
    }
    Ok(if rep.end_reason == "signal" {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}

/// Writes the rows the joiner has ready (all of them with `finish`); after
/// the first write error nothing more is written, and the error is kept.
fn write_ready(
    joiner: &mut join::Joiner,
    finish: bool,
    out: &mut BufWriter<File>,
    rep: &mut LoggerReport,
    err: &mut Option<std::io::Error>,
) {
    let mut each = |p: &PlantState, t: Option<&Telemetry>| {
        if err.is_none() {
            match write_row(out, p, t) {
                Ok(()) => rep.rows_written += 1,
                Err(e) => *err = Some(e),
            }
        }
    };
    if finish {
        joiner.finish(&mut each);
    } else {
        joiner.drain(&mut each);
    }
}

/// `--json`, or `<out>.json` beside the CSV.
fn json_path(args: &Args) -> PathBuf {
    args.json
        .clone()
        .unwrap_or_else(|| append_ext(&args.out, "json"))
}

fn append_ext(path: &Path, ext: &str) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(".");
    s.push(ext);
    PathBuf::from(s)
}
