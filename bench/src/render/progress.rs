//! Progress bars for the long benchmarks, drawn by the launcher between
//! measurements or while it waits for its children — never from a timed
//! thread. Hidden when stderr is not a terminal (CI, tests, pipes).

use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `len` units of work (points, rounds, cycles).
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(
            "{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// A bar over a span of wall time (a run of known duration), in tenths of a second.
pub fn timed(duration: Duration, what: &str) -> ProgressBar {
    let pb = ProgressBar::new((duration.as_secs_f64() * 10.0).ceil().max(1.0) as u64);
    pb.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {msg} ({elapsed} of ~{len_s})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .with_key(
                "len_s",
                |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    let _ = write!(w, "{:.0}s", s.len().unwrap_or(0) as f64 / 10.0);
                },
            )
            .progress_chars("=> "),
    );
    pb.set_prefix(what.to_string());
    pb
}

/// A study's progress ([`flexjoint_study::Progress`]) as one bar at a time
/// (the runs, the screened starts, the iterations), and bench's stop flag
/// (SIGINT/SIGTERM, [`common::rt::stop_requested`]) as its stop.
pub struct StudyBars {
    what: &'static str,
    bar: std::sync::Mutex<Option<(Phase, ProgressBar)>>,
}

/// What a study's bar counts.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Runs,
    Screening,
    Search,
}

impl StudyBars {
    /// Bars prefixed `what` (`bench robust`).
    pub fn new(what: &'static str) -> Self {
        Self {
            what,
            bar: std::sync::Mutex::new(None),
        }
    }

    /// Clears the bar, before the table is printed.
    pub fn finish(self) {
        let bar = self.bar.into_inner().unwrap_or_else(|e| e.into_inner());
        if let Some((_, b)) = bar {
            b.finish_and_clear();
        }
    }

    /// The bar of `phase` over `len`: the one shown, or a new one in its place.
    fn with(&self, phase: Phase, len: u64, f: impl FnOnce(&ProgressBar)) {
        let mut shown = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if !matches!(shown.as_ref(), Some((p, _)) if *p == phase) {
            if let Some((_, old)) = shown.take() {
                old.finish_and_clear();
            }
            let what = match phase {
                Phase::Screening => format!("{}: screening starts", self.what),
                Phase::Runs | Phase::Search => self.what.to_string(),
            };
            *shown = Some((phase, bar(len, &what)));
        }
        if let Some((_, b)) = shown.as_ref() {
            f(b);
        }
    }
}

impl flexjoint_study::Watch for StudyBars {
    fn progress(&self, progress: flexjoint_study::Progress) {
        use flexjoint_study::Progress;
        match progress {
            Progress::Ran { of } => self.with(Phase::Runs, of, |b| b.inc(1)),
            Progress::Screened { done, of } => {
                self.with(Phase::Screening, of, |b| b.set_position(done));
            }
            Progress::Iteration {
                iter,
                runs,
                budget,
                best_cost,
            } => self.with(Phase::Search, budget, |b| {
                b.set_position(runs.min(budget));
                b.set_message(format!(
                    "plant runs; iteration {iter}, best cost {best_cost:.4}"
                ));
            }),
        }
    }

    fn stop(&self) -> bool {
        common::rt::stop_requested()
    }
}
