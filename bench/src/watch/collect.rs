//! A loop watched for a while: wait for its first cycle, then drain for a
//! span (`bench top --once`), or one line a second until a signal
//! (`bench top` with no terminal).

use std::io::Write;
use std::time::{Duration, Instant};

use common::channel::ChannelError;

use crate::watch::ports::Watch;
use crate::watch::stats::Stats;
use crate::watch::{text, DRAIN_EVERY};

/// How a collection ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Collected {
    /// Drained for this long (s) from the first cycle.
    For(f64),
    /// No plant-state within the wait.
    NoLoop,
    /// SIGINT or SIGTERM.
    Stopped,
}

/// Drains `watch` into `stats` until a first plant-state (at most
/// `within`), then for `span`.
pub fn collect(
    watch: &Watch,
    stats: &mut Stats,
    within: Duration,
    span: Duration,
) -> Result<Collected, ChannelError> {
    let waiting = Instant::now();
    while watch.drain(stats)? == 0 {
        if waiting.elapsed() >= within {
            return Ok(Collected::NoLoop);
        }
        if common::rt::stop_requested() {
            return Ok(Collected::Stopped);
        }
        std::thread::sleep(DRAIN_EVERY);
    }
    let collecting = Instant::now();
    while collecting.elapsed() < span {
        if common::rt::stop_requested() {
            return Ok(Collected::Stopped);
        }
        std::thread::sleep(DRAIN_EVERY.min(span.saturating_sub(collecting.elapsed())));
        watch.drain(stats)?;
    }
    Ok(Collected::For(collecting.elapsed().as_secs_f64()))
}

/// Writes [`text::line`] of the loop on `prefix` to `out` once a second,
/// as cyclictest does, until a signal; a line that did not change (no
/// loop, or the loop gone) is said once. A reader that went away ends it,
/// quietly.
pub fn follow(watch: &Watch, prefix: &str, out: &mut impl Write) -> Result<(), ChannelError> {
    let mut stats = Stats::new();
    let started = Instant::now();
    let mut next = started + Duration::from_secs(1);
    let mut said = String::new();
    while !common::rt::stop_requested() {
        std::thread::sleep(DRAIN_EVERY);
        watch.drain(&mut stats)?;
        if Instant::now() < next {
            continue;
        }
        next += Duration::from_secs(1);
        let snap = stats.snapshot(prefix, watch.loop_seen(), started.elapsed().as_secs_f64());
        let line = text::line(&snap);
        if line != said {
            if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
                return Ok(());
            }
            said = line;
        }
    }
    Ok(())
}
