//! `bench hostile`: hostile clients against a running live server
//! (`bench foxglove`), each attack of `flexjoint_export::live::hostile`
//! in turn, again and again until `--duration`: what the server must
//! outlast while it serves real clients. Each attack's outcome is a line
//! on stderr (and, with `--json`, the list on stdout); the server's own
//! counts of what it turned away and cut off are in `bench foxglove`'s
//! summary. docs/reliability.md §12 and docs/scripts/hostile_live.sh
//! measure the loop beside it.

use std::net::{SocketAddr, ToSocketAddrs};
use std::time::{Duration, Instant};

use flexjoint_export::live::hostile::{Attack, Outcome};

use crate::Failure;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AttackArg {
    Silent,
    Drip,
    Oversized,
    Subscribes,
    Garbage,
    Storm,
}

impl From<AttackArg> for Attack {
    fn from(a: AttackArg) -> Self {
        match a {
            AttackArg::Silent => Attack::Silent,
            AttackArg::Drip => Attack::Drip,
            AttackArg::Oversized => Attack::Oversized,
            AttackArg::Subscribes => Attack::Subscribes,
            AttackArg::Garbage => Attack::Garbage,
            AttackArg::Storm => Attack::Storm,
        }
    }
}

#[derive(clap::Args)]
pub struct HostileArgs {
    /// The server: host:port (`bench foxglove` listens on 127.0.0.1:8765).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "HOST:PORT")]
    pub server: String,
    /// Attacks, in this order (repeat the flag; all six if none).
    #[arg(long, value_enum, value_name = "ATTACK")]
    pub attack: Vec<AttackArg>,
    /// How long each attack that lasts (silent, drip, storm) lasts (s).
    #[arg(long, default_value_t = 3.0, value_name = "S")]
    pub each: f64,
    /// Go round the attacks until this long has passed (s); 0: once.
    #[arg(long, default_value_t = 0.0, value_name = "S")]
    pub duration: f64,
    /// At the end, print every outcome as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: &HostileArgs) -> Result<(), Failure> {
    common::rt::install_stop_handler();
    if !(args.each.is_finite() && args.each > 0.0) {
        return Err(Failure::flag(
            "--each",
            args.each,
            "must be a positive number of seconds",
        ));
    }
    if !(args.duration.is_finite() && args.duration >= 0.0) {
        return Err(Failure::flag(
            "--duration",
            args.duration,
            "must be 0 or a positive number of seconds",
        ));
    }
    let addr = resolve(&args.server)?;
    let attacks: Vec<Attack> = if args.attack.is_empty() {
        Attack::ALL.to_vec()
    } else {
        args.attack.iter().copied().map(Attack::from).collect()
    };
    let outcomes = assail(
        addr,
        &attacks,
        Duration::from_secs_f64(args.each),
        Duration::from_secs_f64(args.duration),
    )?;
    if args.json {
        let json = serde_json::to_string_pretty(&outcomes).map_err(|source| Failure::Json {
            what: "the attacks' outcomes",
            source,
        })?;
        println!("{json}");
    }
    Ok(())
}

fn resolve(server: &str) -> Result<SocketAddr, Failure> {
    server
        .to_socket_addrs()
        .ok()
        .and_then(|mut a| a.next())
        .ok_or_else(|| Failure::flag("--server", server, "must be HOST:PORT of a live server"))
}

/// The attacks in turn, round again until `duration` has passed; each
/// outcome told on stderr as it ends.
pub fn assail(
    addr: SocketAddr,
    attacks: &[Attack],
    each: Duration,
    duration: Duration,
) -> Result<Vec<Outcome>, Failure> {
    let start = Instant::now();
    let mut outcomes = Vec::new();
    loop {
        for &a in attacks {
            let o = a.run(addr, each).map_err(|why| Failure::Step {
                step: "attack the server",
                why,
            })?;
            eprintln!(
                "bench hostile: {:<10} {} connections, {} closed by the server (held {:.0} ms at most), {} bytes, {} messages{}",
                a.name(),
                o.connections,
                o.closed_by_server,
                o.longest_held_ms,
                o.bytes_sent,
                o.messages,
                o.close_reason.as_deref().map(|r| format!("; closed: {r}")).unwrap_or_default()
            );
            outcomes.push(o);
            if common::rt::stop_requested() {
                return Ok(outcomes);
            }
        }
        if start.elapsed() >= duration {
            return Ok(outcomes);
        }
    }
}
