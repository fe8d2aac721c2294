//! `bench pair`'s live status: while the loop runs and stderr is a
//! terminal, one line a second (cycles, round trip now / mean / max,
//! misses) in the message of the progress line, redrawn in place. It comes
//! from a subscriber to `<prefix>/plant-state` in a thread of the launcher
//! itself (not of the loop's processes), unpinned at nice 19, fed into
//! the stats model `bench top` draws ([`crate::watch`]). Nothing of it when stderr is no terminal
//! (tests, CI, pipes).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use common::channel::{ServiceNames, OBSERVER_BUFFER};
use indicatif::ProgressBar;

use crate::watch::{self, ports::Watch, stats::Stats, text};

/// How long the thread may take to subscribe before the loop starts.
const SUBSCRIBED_WITHIN: Duration = Duration::from_secs(2);

/// The running status thread; dropping it stops it.
pub struct LiveStatus {
    stop: Arc<AtomicBool>,
    bar: Arc<OnceLock<ProgressBar>>,
    thread: Option<JoinHandle<()>>,
}

/// Half a subscriber buffer between two drains, at most 10 drains a second
/// and at least one: nothing is lost up to 10 kHz.
fn drain_interval(rate_hz: f64) -> Duration {
    let s = (0.5 * OBSERVER_BUFFER as f64 / rate_hz).clamp(watch::DRAIN_EVERY.as_secs_f64(), 1.0);
    Duration::from_secs_f64(s)
}

impl LiveStatus {
    /// Subscribes (before the loop starts, so that the launcher and the
    /// plant never race to create the service) when stderr is a terminal;
    /// `None` otherwise, or when it cannot (it says why).
    pub fn start(prefix: &str, rate_hz: f64) -> Option<Self> {
        if !std::io::stderr().is_terminal() {
            return None;
        }
        let names = ServiceNames::new(prefix).ok()?;
        let stop = Arc::new(AtomicBool::new(false));
        let bar = Arc::new(OnceLock::<ProgressBar>::new());
        let (subscribed, ready) = mpsc::channel();
        let (stop_t, bar_t) = (stop.clone(), bar.clone());
        let every = drain_interval(rate_hz);
        // No signal lands on it: the launcher's SIGALRM ticks and SIGINT/SIGTERM
        // must interrupt the main thread's waitpid.
        let thread = common::rt::spawn_deaf("pair-live".into(), move || {
            watch::be_gentle();
            let watch = Watch::open(&names, "bench-pair-live", false);
            let _ = subscribed.send(watch.as_ref().err().map(|e| e.to_string()));
            if let Ok(watch) = watch {
                show(&watch, every, &stop_t, &bar_t);
            }
        })
        .ok()?;
        match ready.recv_timeout(SUBSCRIBED_WITHIN) {
            Ok(None) => {}
            Ok(Some(e)) => eprintln!("bench pair: no live status: {e}"),
            Err(_) => eprintln!("bench pair: no live status: not subscribed within 2 s"),
        }
        Some(Self {
            stop,
            bar,
            thread: Some(thread),
        })
    }

    /// The line the status is shown on, once it exists.
    pub fn attach(&self, bar: &ProgressBar) {
        let _ = self.bar.set(bar.clone());
    }
}

impl Drop for LiveStatus {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

fn show(watch: &Watch, every: Duration, stop: &AtomicBool, bar: &OnceLock<ProgressBar>) {
    let mut stats = Stats::new();
    let mut next = Instant::now() + Duration::from_secs(1);
    while !stop.load(Ordering::Relaxed) {
        std::thread::park_timeout(every);
        if watch.drain(&mut stats).is_err() {
            return;
        }
        if Instant::now() >= next {
            next += Duration::from_secs(1);
            if let Some(bar) = bar.get() {
                bar.set_message(text::pair_status(&stats.snapshot("", true, 0.0)));
            }
        }
    }
}
