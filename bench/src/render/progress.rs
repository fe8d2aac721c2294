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
