//! Sleeping that fits the machine: how long one sleep may last before the
//! wake-up comes back cold, measured ([`WakeProfile`]), and the hybrid
//! wait's spin margin learned from the process's own wake-ups
//! ([`MarginLearner`]).
//!
//! Why: on a KVM guest (the development VM), a vCPU that halts for less
//! than the host's halt-polling window (`halt_poll_ns`, 200 µs by default)
//! is polled by the host and keeps its physical CPU and caches; one that
//! halts longer is scheduled out, and comes back later and with its path
//! cold. Measured there: a sleep of up to 200 µs woke 6 µs late (p50),
//! one of 225 µs or more 12 to 20 µs; and the loop's round trip after a
//! 1 ms period's one long sleep was 1.3× spin's, after the same time slept
//! in 150 µs naps the same as spin's (docs/benchmarks.md, "Naps").
//! Elsewhere (bare metal with the CPU latency request held) a long sleep
//! wakes as fast as a short one, the profile says so, and one sleep is
//! kept.
//!
//! ```
//! use flexjoint_rt::nap::{MarginLearner, WakeProfile};
//!
//! // Lateness p50 by sleep length, as the development VM measured it.
//! let vm = WakeProfile::from_p50s(&[(50_000, 5_900), (100_000, 6_000), (150_000, 5_900),
//!     (200_000, 6_200), (250_000, 12_200), (500_000, 20_500)]);
//! assert_eq!(vm.slice_ns(1_000_000), 150_000);
//! // Flat: one sleep is as good as many.
//! let flat = WakeProfile::from_p50s(&[(50_000, 5_000), (500_000, 5_400)]);
//! assert_eq!(flat.slice_ns(1_000_000), 0);
//!
//! let mut m = MarginLearner::new(200_000, 20_000);
//! for _ in 0..MarginLearner::WINDOW {
//!     m.record(6_000);
//! }
//! assert_eq!(m.margin_ns(), 22_000); // 2 × p99 + 10 µs, at least 20 µs
//! ```

use serde::{Deserialize, Serialize};

use crate::time::{now_ns, sleep_until_ns};

/// Sleeps until `t_ns` in sleeps of at most `slice_ns` each (0: one sleep).
/// Returns early on a stop request, as [`sleep_until_ns`] does.
#[inline]
pub fn nap_until_ns(t_ns: u64, slice_ns: u64) {
    if slice_ns == 0 {
        return sleep_until_ns(t_ns);
    }
    loop {
        let now = now_ns();
        if now >= t_ns || crate::signals::stop_requested() {
            return;
        }
        sleep_until_ns(t_ns.min(now + slice_ns));
    }
}

/// How a hybrid wait sleeps: to `margin_ns` before the instant, in sleeps
/// of at most `slice_ns` (0: one sleep), then spins; with `learn`, the
/// margin is learned ([`MarginLearner`], `margin_ns` its ceiling).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hybrid {
    pub margin_ns: u64,
    pub slice_ns: u64,
    pub learn: bool,
}

impl Hybrid {
    /// The lowest margin learned: below it the spin would start after a
    /// late wake-up's worth of noise.
    pub const FLOOR_NS: u64 = 20_000;

    /// Its learner, when it learns.
    pub fn learner(&self) -> Option<MarginLearner> {
        self.learn
            .then(|| MarginLearner::new(self.margin_ns, Self::FLOOR_NS))
    }
}

/// What a process's hybrid wait did, for its report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HybridReport {
    /// The longest single sleep (0: one sleep to the margin).
    pub sleep_slice_ns: u64,
    /// The fixed margin, or the learned one's ceiling.
    pub margin_ns: u64,
    /// The learned margin, when it learned.
    pub learned: Option<LearnedMargin>,
}

impl HybridReport {
    pub fn of(h: &Hybrid, learner: Option<&MarginLearner>) -> Self {
        Self {
            sleep_slice_ns: h.slice_ns,
            margin_ns: h.margin_ns,
            learned: learner.map(MarginLearner::report),
        }
    }
}

/// How late a sleep of each length woke, on one core.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WakeProfile {
    /// (sleep length, lateness p50, lateness p99), in ns, by length.
    pub by_length: Vec<(u64, u64, u64)>,
}

/// The lengths a profile tries (µs): around the 200 µs halt-polling window
/// of KVM's default, and up to a 1 kHz period.
pub const PROFILE_LENGTHS_US: [u64; 9] = [25, 50, 100, 150, 200, 250, 300, 500, 900];

impl WakeProfile {
    /// Sleeps `n` times for each of [`PROFILE_LENGTHS_US`] on this thread
    /// (pin it first: the core is what is measured), in a block a length,
    /// shortest first, after a few unrecorded sleeps: a host's halt
    /// polling adapts to the halts it sees (KVM's window shrinks after a
    /// long one and grows back over a few short ones), and a loop sleeps
    /// the same length cycle after cycle, so the steady state of each
    /// length is what counts (interleaved, every length was measured as if
    /// after a long one). About `n` × 2.5 ms.
    pub fn measure(n: usize) -> Self {
        const SETTLE: usize = 6;
        let n = n.max(1);
        let mut late = vec![0u64; n];
        let by_length = PROFILE_LENGTHS_US
            .iter()
            .map(|us| {
                for i in 0..SETTLE + n {
                    let t = now_ns() + us * 1000;
                    sleep_until_ns(t);
                    if i >= SETTLE {
                        late[i - SETTLE] = now_ns().saturating_sub(t);
                    }
                }
                late.sort_unstable();
                (us * 1000, late[n / 2], late[n * 99 / 100])
            })
            .collect();
        Self { by_length }
    }

    /// A profile of p50s only (tests, docs).
    pub fn from_p50s(p50s: &[(u64, u64)]) -> Self {
        Self {
            by_length: p50s.iter().map(|&(l, p)| (l, p, p)).collect(),
        }
    }

    /// The longest sleep to take in one go for a wait of up to `period_ns`:
    /// one length shorter than the longest whose lateness, and that of
    /// every shorter one, stayed near the shortest's ([`Self::first_late`]);
    /// 0 when every length up to the period passed (one sleep is as good).
    pub fn slice_ns(&self, period_ns: u64) -> u64 {
        let tried = self.tried(period_ns);
        match self.first_late(period_ns) {
            None => 0,
            // The first or second length already late: the shortest.
            Some(0 | 1) => tried[0].0,
            Some(i) => tried[i - 2].0,
        }
    }

    /// The lengths up to `period_ns`.
    fn tried(&self, period_ns: u64) -> Vec<(u64, u64, u64)> {
        self.by_length
            .iter()
            .copied()
            .filter(|(l, _, _)| *l <= period_ns)
            .collect()
    }

    /// The first length up to `period_ns` from which every length woke
    /// later than the shortest by more than a quarter and 1 µs: the step a
    /// host's halt polling makes was +35 % to +150 % here, the p50s of
    /// lengths inside its window within 10 % of each other, and a length
    /// late with a longer one on time after it was a burst of other work.
    fn first_late(&self, period_ns: u64) -> Option<usize> {
        let tried = self.tried(period_ns);
        let &(_, base, _) = tried.first()?;
        let late = |p50: u64| p50 > base + base / 4 + 1_000;
        let on_time_after = tried.iter().rposition(|(_, p50, _)| !late(*p50))?;
        (on_time_after + 1 < tried.len()).then_some(on_time_after + 1)
    }

    /// Why [`Self::slice_ns`] chose what it did, for a person: `on core 1
    /// a sleep of 200 µs woke 6.2 µs late (p50), one of 250 µs 12.2 µs`.
    pub fn why(&self, period_ns: u64, on: String) -> String {
        let tried = self.tried(period_ns);
        let us = |ns: u64| ns as f64 / 1e3;
        match (self.first_late(period_ns), tried.first(), tried.last()) {
            (Some(i), _, _) if i > 0 => {
                let (ok, late) = (tried[i - 1], tried[i]);
                format!(
                    "on {on} a sleep of {:.0} µs woke {:.1} µs late (p50), one of {:.0} µs {:.1} µs",
                    us(ok.0),
                    us(ok.1),
                    us(late.0),
                    us(late.1)
                )
            }
            (Some(_), Some(first), _) => format!(
                "on {on} even a sleep of {:.0} µs woke {:.1} µs late (p50)",
                us(first.0),
                us(first.1)
            ),
            (None, Some(first), Some(last)) => format!(
                "on {on} a sleep of {:.0} µs woke {:.1} µs late (p50), as soon as one of {:.0} µs ({:.1} µs)",
                us(last.0),
                us(last.1),
                us(first.0),
                us(first.1)
            ),
            _ => format!("on {on} no sleep shorter than the period was timed"),
        }
    }

    /// The lateness p99 of a sleep of `slice_ns` (0: the longest tried).
    pub fn p99_at(&self, slice_ns: u64) -> u64 {
        self.by_length
            .iter()
            .find(|(l, _, _)| *l == slice_ns)
            .or(self.by_length.last())
            .map_or(0, |&(_, _, p99)| p99)
    }
}

/// The hybrid wait's spin margin from the process's own wake-ups: twice
/// the p99 of the last [`Self::WINDOW`] wake-ups' lateness plus 10 µs,
/// clamped to [`Self::new`]'s floor and ceiling, recomputed once a window
/// (a selection on a fixed array: no allocation in the cycle). It starts
/// at the ceiling, the fixed margin of before.
#[derive(Clone, Debug)]
pub struct MarginLearner {
    window: [u32; Self::WINDOW],
    filled: usize,
    margin_ns: u64,
    floor_ns: u64,
    ceiling_ns: u64,
    /// The p99 of the last full window (0 before the first).
    last_p99_ns: u64,
    windows: u64,
}

impl MarginLearner {
    pub const WINDOW: usize = 256;

    pub fn new(ceiling_ns: u64, floor_ns: u64) -> Self {
        Self {
            window: [0; Self::WINDOW],
            filled: 0,
            margin_ns: ceiling_ns,
            floor_ns: floor_ns.min(ceiling_ns),
            ceiling_ns,
            last_p99_ns: 0,
            windows: 0,
        }
    }

    /// One wake-up `late_ns` after the instant it slept to.
    #[inline]
    pub fn record(&mut self, late_ns: u64) {
        self.window[self.filled] = late_ns.min(u64::from(u32::MAX)) as u32;
        self.filled += 1;
        if self.filled == Self::WINDOW {
            self.filled = 0;
            let mut w = self.window;
            let at = Self::WINDOW * 99 / 100;
            let (_, p99, _) = w.select_nth_unstable(at);
            self.last_p99_ns = u64::from(*p99);
            self.margin_ns = (2 * self.last_p99_ns + 10_000).clamp(self.floor_ns, self.ceiling_ns);
            self.windows += 1;
        }
    }

    #[inline]
    pub fn margin_ns(&self) -> u64 {
        self.margin_ns
    }

    /// What it learned, for the process's report.
    pub fn report(&self) -> LearnedMargin {
        LearnedMargin {
            margin_ns: self.margin_ns,
            wake_late_p99_ns: self.last_p99_ns,
            windows: self.windows,
            floor_ns: self.floor_ns,
            ceiling_ns: self.ceiling_ns,
        }
    }
}

/// A learned margin at the end of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LearnedMargin {
    /// The margin in force at the end.
    pub margin_ns: u64,
    /// The wake-ups' lateness p99 over the last full window it came from.
    pub wake_late_p99_ns: u64,
    /// Windows of [`MarginLearner::WINDOW`] wake-ups seen.
    pub windows: u64,
    pub floor_ns: u64,
    pub ceiling_ns: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slice_is_one_step_below_the_first_length_that_woke_late() {
        let p = |v: &[(u64, u64)]| WakeProfile::from_p50s(v);
        let vm = p(&[
            (25_000, 6_000),
            (50_000, 5_900),
            (100_000, 6_000),
            (150_000, 5_900),
            (200_000, 6_200),
            (250_000, 12_200),
            (500_000, 20_500),
        ]);
        assert_eq!(vm.slice_ns(1_000_000), 150_000);
        // A period inside the window: one sleep.
        assert_eq!(vm.slice_ns(200_000), 0);
        // The shortest already late: naps of the shortest.
        assert_eq!(
            p(&[(25_000, 5_000), (50_000, 30_000)]).slice_ns(1_000_000),
            25_000
        );
        // One late block with a longer one on time after it is noise.
        let noisy = p(&[
            (25_000, 6_000),
            (50_000, 6_000),
            (100_000, 6_000),
            (150_000, 12_000),
            (200_000, 6_200),
            (250_000, 12_200),
            (500_000, 20_500),
        ]);
        assert_eq!(noisy.slice_ns(1_000_000), 150_000);
        assert_eq!(p(&[]).slice_ns(1_000_000), 0);
    }

    #[test]
    fn the_margin_follows_the_wake_ups_within_its_clamp() {
        let mut m = MarginLearner::new(200_000, 20_000);
        assert_eq!(m.margin_ns(), 200_000, "starts at the ceiling");
        for i in 0..MarginLearner::WINDOW as u64 {
            m.record(if i < 250 { 5_000 } else { 40_000 });
        }
        // p99 of 256 is the 253rd: one of the six 40 µs ones.
        assert_eq!(m.margin_ns(), 90_000);
        for _ in 0..MarginLearner::WINDOW {
            m.record(1_000_000);
        }
        assert_eq!(m.margin_ns(), 200_000, "clamped to the ceiling");
        for _ in 0..MarginLearner::WINDOW {
            m.record(0);
        }
        assert_eq!(m.margin_ns(), 20_000, "clamped to the floor");
        assert_eq!(m.report().windows, 3);
    }

    #[test]
    fn naps_end_at_the_instant() {
        let t = now_ns() + 2_000_000;
        nap_until_ns(t, 150_000);
        assert!(now_ns() >= t);
    }
}
