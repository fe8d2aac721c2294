//! `bench foxglove`: the running loop served to Foxglove over its
//! WebSocket protocol (`foxglove.websocket.v1`), live, with the same five
//! channels as an MCAP file of it (docs/viewers.md). An observer like
//! `bench top`: unpinned, nice 19, it reads the wire only (four ordinary
//! subscribers: the loop never waits for it), assembles the rows as
//! logger-proc does, and hands them to a server thread through a bounded
//! queue, so neither a slow client nor the JSON it encodes can hold up the
//! reader; a drain's rows the queue has no room for are dropped and counted. Each
//! client has a bounded outbox (`--backlog`) whose oldest message goes,
//! counted, when it is full; what each client was offered, sent, dropped
//! and never got is printed at the end (`flexjoint_export::live`).
//!
//! It listens on 127.0.0.1 unless `--bind` says otherwise, and ends on
//! Ctrl-C, after `--duration`, or when the loop has been gone for
//! `--loop-timeout`. A port in use, or no loop on the prefix within
//! `--wait-s`, is refused by name (exit 2).

use std::path::PathBuf;
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use common::channel::{self, ServiceNames};
use common::config::Config;
use common::observe::LoopTaps;
use common::report::Document;
use flexjoint_export::live::{CutOff, CutOffs, TurnedAway};
use flexjoint_export::{ClientServed, Facts, LiveServed, LiveServer, McapCounts};
use flexjoint_recording::assemble::Assembler;
use flexjoint_recording::{Meta, Row};

use crate::watch::be_gentle;
use crate::Failure;

/// Drains' worth of rows between the reader and the server thread, one
/// batch a drain (a wake-up of the server thread per drain, not per row):
/// 2.5 s at one drain every 10 ms.
const QUEUE_BATCHES: usize = 256;
/// Clients told one a line at the end, the last ones.
const CLIENTS_TOLD: usize = 16;

#[derive(clap::Args)]
pub struct FoxgloveArgs {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Port to listen on (0: any free one; the line on stderr names it).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Address to listen on: another than 127.0.0.1 serves other machines.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: String,
    /// The loop's scenario (`bench config` TOML; `bench pair` leaves one
    /// in its folder as config.toml): gives `/sensor.yr` and the rate.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Messages each client's outbox holds before its oldest is dropped.
    #[arg(long, default_value_t = 4096, value_name = "N")]
    pub backlog: usize,
    /// Serve every Nth cycle (incidents: all): at 1 kHz, 10 keeps Foxglove's
    /// plots at 100 Hz for a tenth of the cost on the loop's cores.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub every: u64,
    /// Serve this long (s); 0: until Ctrl-C or the loop is gone.
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub duration: f64,
    /// How long to wait for a loop to publish (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub wait_s: f64,
    /// Once running, the loop counts as gone after this long without a sample (s).
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub loop_timeout: f64,
    /// At the end, print what was served as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// What `bench foxglove --json` prints at its end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Served {
    pub schema_version: u32,
    pub prefix: String,
    pub url: String,
    /// Messages sent to the channels (each to every client subscribed).
    pub counts: McapCounts,
    /// Rows the queue to the server thread had no room for.
    pub rows_dropped: u64,
    /// The most clients connected at once.
    pub clients_max: usize,
    /// Every client that came, its handshake done.
    pub clients_total: u64,
    /// Each client, in the order they left (the last 256): what it was
    /// offered, sent, dropped (its outbox full) and never got, and why the
    /// server ended it if it did.
    pub clients: Vec<ClientServed>,
    /// Connections that never became clients, by why.
    pub turned_away: TurnedAway,
    /// Clients the server cut off, by why.
    pub cut_off: CutOffs,
}
common::report::document!(Served, "bench foxglove --json", 3);

pub fn run(args: &FoxgloveArgs) -> Result<(), Failure> {
    for (flag, v, zero_ok) in [
        ("--duration", args.duration, true),
        ("--wait-s", args.wait_s, false),
        ("--loop-timeout", args.loop_timeout, false),
    ] {
        if !(v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0))) {
            return Err(Failure::flag(
                flag,
                v,
                "must be a positive number of seconds",
            ));
        }
    }
    if args.backlog == 0 {
        return Err(Failure::flag("--backlog", 0, "must be at least 1"));
    }
    if args.every == 0 {
        return Err(Failure::flag("--every", 0, "must be at least 1"));
    }
    let names = ServiceNames::new(&args.prefix)?;
    let cfg = args.config.as_deref().map(Config::from_file).transpose()?;
    let mut meta = Meta::new(
        "bench foxglove",
        &args.prefix,
        cfg.as_ref().map_or(0.0, |c| c.sim.rate),
    );
    meta.scenario_toml = cfg.as_ref().map(Config::to_toml);
    let server = LiveServer::start(
        &args.bind,
        args.port,
        args.backlog,
        &meta,
        Facts::of(&meta, None),
    )?;
    let url = format!("ws://{}:{}", args.bind, server.port());
    be_gentle();
    common::rt::install_stop_handler();
    let taps = LoopTaps::open(&names, "bench-foxglove")?;
    wait_for_loop(args, &taps)?;
    eprintln!(
        "bench foxglove: serving {}/ on {url} (Foxglove: Open connection, Foxglove WebSocket)",
        args.prefix
    );
    let (tx, rx) = mpsc::sync_channel::<Vec<Row>>(QUEUE_BATCHES);
    let every = args.every;
    let serving = std::thread::Builder::new()
        .name("foxglove-server".into())
        .spawn(move || serve(server, rx, every))
        .map_err(|e| Failure::Step {
            step: "start the server thread",
            why: e.to_string(),
        })?;
    let mut rows = Assembler::new(cfg.map(|c| c.sim.rate));
    let rows_dropped = read(args, &taps, &mut rows, &tx)?;
    drop(tx);
    let live = serving.join().expect("the server thread does not panic");
    tell(&live, rows_dropped);
    if args.json {
        let served = Served {
            schema_version: Served::SCHEMA_VERSION,
            prefix: args.prefix.clone(),
            url,
            counts: live.counts,
            rows_dropped,
            clients_max: live.clients_max,
            clients_total: live.clients_total,
            clients: live.clients,
            turned_away: live.turned_away,
            cut_off: live.cut_off,
        };
        let json = serde_json::to_string_pretty(&served).map_err(|source| Failure::Json {
            what: "what was served",
            source,
        })?;
        println!("{json}");
    }
    Ok(())
}

/// What was served, on stderr: the channels, then a line a client.
fn tell(live: &LiveServed, rows_dropped: u64) {
    let c = &live.counts;
    eprintln!(
        "bench foxglove: served {} rows: {} sensor, {} torque, {} plant-state, {} telemetry messages and {} incidents; {rows_dropped} rows dropped; {} clients, at most {} at once",
        c.rows, c.sensor, c.torque, c.plant_state, c.telemetry, c.incidents, live.clients_total, live.clients_max
    );
    let t = &live.turned_away;
    if t.total() > 0 {
        eprintln!(
            "  turned away {}: {} not Foxglove, {} while full, {} malformed, {} abandoned, {} late, {} crowded out",
            t.total(), t.not_foxglove, t.full, t.malformed, t.abandoned, t.late, t.crowded_out
        );
    }
    let k = &live.cut_off;
    if k.total() > 0 {
        eprintln!(
            "  cut off {}: {} flooding, {} garbage, {} oversized",
            k.total(),
            k.flooding,
            k.garbage,
            k.oversized
        );
    }
    let shown = live.clients.len();
    for c in &live.clients[shown.saturating_sub(CLIENTS_TOLD)..] {
        let why = match c.cut_off {
            None => "",
            Some(CutOff::Flooding) => ", cut off: flooding",
            Some(CutOff::Garbage) => ", cut off: garbage",
            Some(CutOff::Oversized) => ", cut off: oversized",
        };
        eprintln!(
            "  client {} ({}): offered {}, sent {}, dropped {} (its outbox full), unsent {}{why}",
            c.addr, c.subprotocol, c.offered, c.sent, c.dropped, c.unsent
        );
    }
    if shown > CLIENTS_TOLD {
        eprintln!(
            "  (the last {CLIENTS_TOLD} clients of {}: --json has {shown})",
            live.clients_total
        );
    }
}

/// Until a plant publishes on the prefix, or refused by name.
fn wait_for_loop(args: &FoxgloveArgs, taps: &LoopTaps) -> Result<(), Failure> {
    let waiting = Instant::now();
    while !taps.loop_seen() {
        if waiting.elapsed().as_secs_f64() >= args.wait_s || common::rt::stop_requested() {
            return Err(Failure::flag(
                "--prefix",
                &args.prefix,
                format!(
                    "no loop publishes there: no plant on {}/sensor within {} s",
                    args.prefix, args.wait_s
                ),
            ));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// Drains the taps into rows until the run ends; the rows dropped.
fn read(
    args: &FoxgloveArgs,
    taps: &LoopTaps,
    rows: &mut Assembler,
    tx: &SyncSender<Vec<Row>>,
) -> Result<u64, Failure> {
    let started = Instant::now();
    let mut dropped = 0u64;
    let mut send = |batch: Vec<Row>| {
        if let Err(TrySendError::Full(b)) = tx.try_send(batch) {
            dropped += b.len() as u64;
        }
    };
    let mut last_sample = Instant::now();
    let mut ended = false;
    loop {
        let mut batch = Vec::new();
        let mut n = taps.sensor.drain(|s| {
            if s.flags & common::msg::flags::END != 0 {
                ended = true;
            } else {
                if rows.begins_episode(s) {
                    // A restarted plant: the old episode's rows out, its tail unknown.
                    rows.finish(false, &mut |r| batch.push(*r));
                    *rows = rows.next_episode(s);
                }
                rows.sensor(s);
            }
        })?;
        n += taps.torque.drain(|t| rows.torque(t))?;
        n += taps.state.drain(|p| rows.state(p))?;
        n += taps.telemetry.drain(|t| rows.telemetry(t))?;
        rows.end_drain(&mut |r| batch.push(*r));
        if n > 0 {
            last_sample = Instant::now();
        }
        let over = common::rt::stop_requested()
            || ended
            || (args.duration > 0.0 && started.elapsed().as_secs_f64() >= args.duration)
            || last_sample.elapsed().as_secs_f64() >= args.loop_timeout;
        if over {
            rows.finish(ended, &mut |r| batch.push(*r));
            send(batch);
            return Ok(dropped);
        }
        if !batch.is_empty() {
            send(batch);
        }
        // Half the sensor buffer's span at the loop's rate, at most 10 ms.
        let poll = rows.max_poll().map_or(Duration::from_millis(10), |p| {
            p.min(Duration::from_millis(10))
        });
        std::thread::sleep(poll);
    }
}

/// The server thread: each row to the channels, the clients woken once
/// a batch; at the end, what each was served.
fn serve(mut server: LiveServer, rx: mpsc::Receiver<Vec<Row>>, every: u64) -> LiveServed {
    while let Ok(batch) = rx.recv() {
        for row in &batch {
            if row.seq % every == 0 {
                server.row(row);
            } else {
                server.incidents_only(row);
            }
        }
        server.end_batch();
    }
    server.stop()
}
