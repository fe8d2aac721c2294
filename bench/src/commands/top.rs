//! `bench top`: a live view of a running loop, from the wire alone.
//!
//! It subscribes to `<prefix>/plant-state` and `<prefix>/telemetry` as a
//! logger does (the loop never waits for it), runs unpinned at nice 19,
//! and drains its subscribers at most 10 times a second into the pure
//! [`crate::watch::stats::Stats`]. On a terminal it draws [`crate::watch::screen`] about 10 times a second
//! until `q` (or Ctrl-C); with stdout not a terminal it prints one
//! [`crate::watch::text::line`] a second; `--once` prints one snapshot (`--json`: the
//! [`crate::watch::stats::Snapshot`] as JSON) after `--for-s` of collecting. It may join
//! and leave a loop at any time; with no loop it says so and waits, and
//! `--once` ends with exit code 2 if none publishes within `--timeout-s`.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use common::channel::{self, ServiceNames};

use crate::watch::collect::{collect, follow, Collected};
use crate::watch::ports::Watch;
use crate::watch::screen;
use crate::watch::stats::{Stats, TracePoint};
use crate::watch::{be_gentle, text, DRAIN_EVERY};
use crate::Failure;

#[derive(clap::Args)]
pub struct TopArgs {
    /// Prefix of the loop's services.
    #[arg(long, default_value = channel::DEFAULT_PREFIX)]
    pub prefix: String,
    /// Print one snapshot after --for-s of collecting, and exit.
    #[arg(long)]
    pub once: bool,
    /// With --once: the snapshot as JSON (its fields: docs/loop.md, "Watching a
    /// running loop").
    #[arg(long, requires = "once")]
    pub json: bool,
    /// With --once: how long to collect once the first cycle is seen (s).
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    pub for_s: f64,
    /// With --once: how long to wait for a loop to publish (s); then exit 2.
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub timeout_s: f64,
}

pub fn run(args: &TopArgs) -> Result<(), Failure> {
    for (flag, v) in [("--for-s", args.for_s), ("--timeout-s", args.timeout_s)] {
        if !(v.is_finite() && v > 0.0 && v <= 86_400.0) {
            return Err(Failure::flag(
                flag,
                v,
                "must be more than 0 and at most 86400 s",
            ));
        }
    }
    let names = ServiceNames::new(&args.prefix)?;
    be_gentle();
    common::rt::install_stop_handler();
    let watch = Watch::open(&names, "bench-top", true)?;
    if args.once {
        once(args, &watch)
    } else if std::io::stdout().is_terminal() {
        on_terminal(args, &watch)
    } else {
        lines(args, &watch)
    }
}

/// `--once`: wait for a loop, collect, print one snapshot.
fn once(args: &TopArgs, watch: &Watch) -> Result<(), Failure> {
    let mut stats = Stats::new();
    let within = Duration::from_secs_f64(args.timeout_s);
    let span = Duration::from_secs_f64(args.for_s);
    let collected_s = match collect(watch, &mut stats, within, span)? {
        Collected::For(s) => s,
        Collected::Stopped => return Err(Failure::Stopped { then: None }),
        Collected::NoLoop => {
            return Err(Failure::flag(
                "--prefix",
                &args.prefix,
                format!(
                    "no loop publishes there: no plant-state within {} s{}",
                    args.timeout_s,
                    if watch.loop_seen() {
                        " (a plant is up but sent nothing)"
                    } else {
                        " (start one with `bench pair --prefix ...`)"
                    }
                ),
            ))
        }
    };
    let snap = stats.snapshot(&args.prefix, watch.loop_seen(), collected_s);
    if args.json {
        let json = serde_json::to_string_pretty(&snap).map_err(|source| Failure::Json {
            what: "the snapshot",
            source,
        })?;
        println!("{json}");
    } else {
        println!("{}", text::line(&snap));
    }
    Ok(())
}

/// No terminal: one line a second ([`follow`]).
fn lines(args: &TopArgs, watch: &Watch) -> Result<(), Failure> {
    Ok(follow(watch, &args.prefix, &mut std::io::stdout())?)
}

/// Leaves the alternate screen and raw mode however the screen ends.
struct Restore;

impl Drop for Restore {
    fn drop(&mut self) {
        ratatui::restore();
    }
}

/// The terminal screen, ~10 frames a second, until `q`, Esc or Ctrl-C.
fn on_terminal(args: &TopArgs, watch: &Watch) -> Result<(), Failure> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
    let tty = |e: std::io::Error| Failure::Step {
        step: "terminal",
        why: e.to_string(),
    };
    let mut term = ratatui::try_init().map_err(tty)?;
    let _restore = Restore;
    let mut stats = Stats::new();
    let started = Instant::now();
    while !common::rt::stop_requested() {
        let frame_at = Instant::now();
        watch.drain(&mut stats)?;
        let snap = stats.snapshot(
            &args.prefix,
            watch.loop_seen(),
            started.elapsed().as_secs_f64(),
        );
        let trace: Vec<TracePoint> = stats.trace().copied().collect();
        let view = screen::View {
            snap: &snap,
            trace: &trace,
            watched_s: started.elapsed().as_secs_f64(),
        };
        term.draw(|f| screen::draw(f, &view)).map_err(tty)?;
        // Keys until the next frame.
        while let Some(left) = DRAIN_EVERY.checked_sub(frame_at.elapsed()) {
            if !event::poll(left).map_err(tty)? {
                break;
            }
            if let Event::Key(k) = event::read().map_err(tty)? {
                let ctrl_c =
                    k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                let quit = matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c;
                if k.kind == KeyEventKind::Press && quit {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}
