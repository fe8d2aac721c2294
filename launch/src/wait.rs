//! Waiting for the peers without disturbing them, and what the launcher
//! saw when they ended.

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use common::report::summary::RssTrack;

use crate::peers::{self, Peer};
use crate::Problem;

/// SIGALRM's only job is to interrupt the blocked waitpid (EINTR).
extern "C" fn on_alarm(_: libc::c_int) {}

/// A SIGALRM every `tick`, without SA_RESTART: a blocked waitpid returns
/// EINTR on each.
fn arm_timer(tick: Duration) {
    // SAFETY: the handler does nothing; plain sigaction and setitimer calls.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_alarm as *const () as usize;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGALRM, &action, std::ptr::null_mut());
        let every = libc::timeval {
            tv_sec: tick.as_secs() as libc::time_t,
            tv_usec: tick.subsec_micros() as libc::suseconds_t,
        };
        let timer = libc::itimerval {
            it_interval: every,
            it_value: every,
        };
        libc::setitimer(libc::ITIMER_REAL, &timer, std::ptr::null_mut());
    }
}

fn disarm_timer() {
    // SAFETY: a zero itimerval disarms the timer.
    unsafe {
        let zero: libc::itimerval = std::mem::zeroed();
        libc::setitimer(libc::ITIMER_REAL, &zero, std::ptr::null_mut());
    }
}

/// Waits for every peer, blocked in waitpid(2): a launcher that polled
/// would wake up on a core where a loop process spins and preempt it. The
/// only wake-ups are SIGINT/SIGTERM (forwarded to the peers), the resident
/// memory samples, the time limit, and, when stderr is a terminal, one per
/// second for `on_tick` (told the time since `started`: a progress bar).
pub fn wait_for_peers(
    peers: &mut [Peer],
    started: Instant,
    limit: Duration,
    rss_every: Duration,
    on_tick: &mut dyn FnMut(Duration),
) {
    use std::io::IsTerminal;
    let tick = if std::io::stderr().is_terminal() {
        rss_every.min(Duration::from_secs(1))
    } else {
        rss_every
    };
    arm_timer(tick);
    let mut next_rss = started + rss_every;
    let (mut forwarded, mut killed) = (false, false);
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
        if std::io::Error::last_os_error().raw_os_error() != Some(libc::EINTR) {
            // ECHILD: nothing left to wait for (should not happen: we own them).
            for p in peers.iter_mut().filter(|p| p.status.is_none()) {
                p.status = p.child.try_wait().ok().flatten();
                p.status.get_or_insert(ExitStatus::from_raw(255 << 8));
            }
            break;
        }
        on_tick(started.elapsed());
        if Instant::now() >= next_rss {
            for p in peers.iter_mut().filter(|p| p.status.is_none()) {
                p.rss.record(common::rt::rss_kb(p.child.id()));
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
    disarm_timer();
}

/// What the launcher saw of the run once every peer had ended.
#[derive(Clone, Debug)]
pub struct Ended {
    /// Each process's exit, by name.
    pub statuses: BTreeMap<String, String>,
    /// Processes that failed.
    pub failed: Vec<Problem>,
    /// SIGINT/SIGTERM reached bench pair (and through it the peers).
    pub stopped: bool,
    pub rss: BTreeMap<String, RssTrack>,
    pub steal_ms_per_s: BTreeMap<String, f64>,
    /// What the processes should have left and did not (each said why on
    /// its stderr).
    pub missing: Vec<String>,
}

impl Ended {
    pub fn collect(
        label: &str,
        asked_to_stop: bool,
        peers: &mut [Peer],
        out: &Path,
        started: Instant,
        steal_before: &[f64],
        unwritten: &mut Vec<String>,
    ) -> Self {
        let wall_s = started.elapsed().as_secs_f64();
        let steal_ms_per_s = common::rt::steal_ms_by_core()
            .iter()
            .zip(steal_before)
            .enumerate()
            .map(|(core, (after, before))| (core.to_string(), (after - before) / wall_s))
            .collect();
        // On Ctrl-C / SIGTERM the peers were told to stop: their exit 130 is
        // the clean end we asked for, not a failure.
        let stopped = common::rt::stop_requested() || asked_to_stop;
        let failed = peers
            .iter()
            .filter(|p| {
                p.status
                    .is_some_and(|st| !(st.success() || stopped && st.code() == Some(130)))
            })
            .map(|p| Problem::Ended {
                name: p.name.to_string(),
                status: p.status_text(),
            })
            .collect();
        for p in peers.iter_mut() {
            if let Some(e) = p.join_reader() {
                eprintln!("{label}: error: {e} (the log is incomplete; it is shown below)");
                unwritten.push(out.join(p.log).display().to_string());
            }
        }
        let logger = peers.iter().any(|p| p.name == "logger-proc");
        Self {
            statuses: peers
                .iter()
                .map(|p| (p.name.to_string(), p.status_text()))
                .collect(),
            failed,
            stopped,
            rss: peers.iter().map(|p| (p.name.to_string(), p.rss)).collect(),
            steal_ms_per_s,
            missing: peers::expected_files(logger)
                .iter()
                .map(|f| out.join(f))
                .filter(|p| !p.is_file())
                .map(|p| p.display().to_string())
                .collect(),
        }
    }
}
