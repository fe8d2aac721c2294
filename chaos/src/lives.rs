//! Each process's resources over its own life, sampled from /proc once a
//! second from outside: private resident memory, open descriptors,
//! threads. A life is judged from its first sample after it settled (set
//! up and pre-faulted, [`SETTLE`]) to its last: memory within the soak's
//! slack, descriptors and threads not one more.
//!
//! Private memory (RssAnon, [`Resources`]), not all of VmRSS: under chaos
//! a plant meets new controllers, each a shared-memory segment mapped; a
//! leak is in the heap. VmRSS's most is kept beside it.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::rt::Resources;
use flexjoint_launch::{Role, RunningLoop};
use serde::{Deserialize, Serialize};

/// A process is set up this long after its start.
pub const SETTLE: Duration = Duration::from_secs(3);
const ROLES: [Role; 3] = [Role::Plant, Role::Controller, Role::Logger];

/// One life of one process.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Life {
    pub process: String,
    pub pid: u32,
    /// 1 for the first life, 2 after the first restart, …
    pub episode: usize,
    /// The first reading after it settled, and the last.
    pub settled: Option<Resources>,
    pub last: Option<Resources>,
    /// The most private memory in the first and in the second half of
    /// its settled life (kB), and the most of all its memory.
    pub first_half_rss_kb: u64,
    pub second_half_rss_kb: u64,
    pub most_vm_rss_kb: u64,
    pub samples: u64,
    #[serde(skip)]
    started: Option<Instant>,
    #[serde(skip)]
    readings: Vec<Resources>,
    /// The last [`HELD`] quiet readings.
    #[serde(skip)]
    recent: std::collections::VecDeque<Resources>,
}

/// A descriptor or thread more counts once it is held this many quiet
/// readings (seconds) in a row at the end of a life: a leak stays, while
/// a file the process opens for a moment (the flight recorder's dump,
/// 0.3 s here) is no leak, and a reading may fall inside it.
pub const HELD: usize = 3;

impl Life {
    fn new(process: &str, pid: u32, episode: usize) -> Self {
        Self {
            process: process.into(),
            pid,
            episode,
            settled: None,
            last: None,
            first_half_rss_kb: 0,
            second_half_rss_kb: 0,
            most_vm_rss_kb: 0,
            samples: 0,
            started: None,
            readings: Vec::new(),
            recent: std::collections::VecDeque::with_capacity(HELD + 1),
        }
    }

    /// Growth of private memory from the first half of its settled life
    /// to the second (kB), and of descriptors and threads from settled to
    /// the least of its last [`HELD`] quiet readings. A leak grows on; a
    /// high-water mark (a peer's connection, freed but kept by the
    /// allocator) does not, so the halves tell them apart.
    pub fn growth(&self) -> Option<(i64, i64, i64)> {
        let (s, l) = (self.settled?, self.last?);
        let least = |f: fn(&Resources) -> u64| self.recent.iter().map(f).min().unwrap_or(f(&l));
        Some((
            self.second_half_rss_kb as i64 - self.first_half_rss_kb as i64,
            least(|r| r.fds) as i64 - s.fds as i64,
            least(|r| r.threads) as i64 - s.threads as i64,
        ))
    }

    /// Flat within `slack_kb`; none if it never settled (a short life).
    pub fn flat(&self, slack_kb: u64) -> Option<bool> {
        self.growth()
            .map(|(kb, fds, th)| kb <= slack_kb as i64 && fds <= 0 && th <= 0)
    }

    /// A reading; `quiet`: no peer was dead, being replaced or a rogue,
    /// so its descriptors and threads are the life's own.
    fn add(&mut self, r: Resources, quiet: bool) {
        self.readings.push(r);
        if quiet {
            self.settled.get_or_insert(r);
            self.last = Some(r);
            self.recent.push_back(r);
            if self.recent.len() > HELD {
                self.recent.pop_front();
            }
        }
        self.most_vm_rss_kb = self.most_vm_rss_kb.max(r.vm_rss_kb);
        let half = self.readings.len().div_ceil(2);
        let most = |v: &[Resources]| v.iter().map(|r| r.rss_anon_kb).max().unwrap_or(0);
        self.first_half_rss_kb = most(&self.readings[..half]);
        // One reading: both halves are it.
        self.second_half_rss_kb = match &self.readings[half..] {
            [] => self.first_half_rss_kb,
            rest => most(rest),
        };
    }
}

/// Every life of the run's processes, each one's resources sampled from
/// outside as it lives.
#[derive(Default)]
pub struct ResourceWatch {
    pub lives: Vec<Life>,
    /// The life each role is in now (index into `lives`).
    now: BTreeMap<&'static str, usize>,
    slack_kb: u64,
}

impl ResourceWatch {
    pub fn new(run: &RunningLoop) -> Self {
        let mut c = Self::default();
        for r in ROLES {
            c.started(run, r);
        }
        c
    }

    pub fn slack_kb(mut self, kb: u64) -> Self {
        self.slack_kb = kb;
        self
    }

    /// Lives of `role` so far.
    pub fn lives_of(&self, role: Role) -> usize {
        self.lives
            .iter()
            .filter(|l| l.process == role.name())
            .count()
    }

    /// `role` began a new life.
    pub fn started(&mut self, run: &RunningLoop, role: Role) {
        let Some(pid) = run.pid(role) else { return };
        let mut life = Life::new(role.name(), pid, self.lives_of(role) + 1);
        life.started = Some(Instant::now());
        self.lives.push(life);
        self.now.insert(role.name(), self.lives.len() - 1);
    }

    /// Reads each live process once (`quiet`: see [`Life::add`]); a line
    /// for each life that just grew past its bounds.
    pub fn sample(&mut self, run: &RunningLoop, quiet: bool) -> Vec<String> {
        let mut lines = Vec::new();
        for role in ROLES {
            let (Some(&i), Some(pid)) = (self.now.get(role.name()), run.pid(role)) else {
                continue;
            };
            let life = &mut self.lives[i];
            if life.pid != pid {
                continue;
            }
            let Some(r) = Resources::of(pid) else {
                continue;
            };
            let old = life.flat(self.slack_kb);
            life.samples += 1;
            if life.started.is_some_and(|t| t.elapsed() < SETTLE) {
                continue;
            }
            life.add(r, quiet);
            if old == Some(true) && life.flat(self.slack_kb) == Some(false) {
                let (kb, fds, th) = life.growth().unwrap_or_default();
                lines.push(format!(
                    "note: {} (pid {pid}, life {}) grows for now (judged at its end): {kb:+} kB private resident from the first half of its life to the second, {fds:+} descriptors, {th:+} threads since it settled",
                    life.process, life.episode
                ));
            }
        }
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(rss_kb: u64, fds: u64, threads: u64) -> Resources {
        Resources {
            rss_anon_kb: rss_kb,
            vm_rss_kb: rss_kb + 1000,
            fds,
            threads,
        }
    }

    fn life(readings: &[Resources]) -> Life {
        let mut l = Life::new("plant-proc", 1, 1);
        for x in readings {
            l.add(*x, true);
        }
        l
    }

    #[test]
    fn a_high_water_mark_is_flat_and_a_leak_is_not() {
        // A peer's connection early on, freed but kept: flat.
        let mark = [
            r(1000, 10, 3),
            r(1300, 12, 3),
            r(1300, 10, 3),
            r(1300, 10, 3),
        ];
        assert_eq!(life(&mark).flat(64), Some(true));
        // 100 kB more every reading: a leak.
        let leak: Vec<_> = (0..8).map(|i| r(1000 + 100 * i, 10, 3)).collect();
        assert_eq!(life(&leak).growth().unwrap().0, 400);
        assert_eq!(life(&leak).flat(64), Some(false));
        // Within the slack: flat.
        let slow: Vec<_> = (0..8).map(|i| r(1000 + 10 * i, 10, 3)).collect();
        assert_eq!(life(&slow).flat(64), Some(true));
        // One descriptor or thread more than when it settled, held over
        // the last HELD readings: not flat.
        let held = |fds: u64, threads: u64| {
            let mut v = vec![r(1000, 10, 3)];
            v.extend(std::iter::repeat_n(r(1000, fds, threads), HELD));
            life(&v).flat(64)
        };
        assert_eq!(held(11, 3), Some(false));
        assert_eq!(held(10, 4), Some(false));
        assert_eq!(held(10, 3), Some(true));
        // Open for a moment in the last reading (a flight-recorder dump): flat.
        assert_eq!(
            life(&[r(1000, 10, 3), r(1000, 10, 3), r(1000, 11, 3)]).flat(64),
            Some(true)
        );
        assert_eq!(life(&[]).flat(64), None);
        // A reading while a peer was dead does not count for descriptors.
        let mut l = life(&[r(1000, 10, 3)]);
        l.add(r(1000, 12, 3), false);
        assert_eq!(l.flat(64), Some(true));
    }
}
