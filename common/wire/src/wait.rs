//! The three ways a loop process waits for its next sample.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use serde::{Deserialize, Serialize};

use flexjoint_rt::nap::{nap_until_ns, Hybrid, HybridReport, MarginLearner};
use flexjoint_rt::signals::stop_requested;
use flexjoint_rt::time::now_ns;

use crate::channel::{Ipc, PeerPublishers, Verdicts, MAX_PUBLISHERS};

/// Samples a receiver set aside because they were not its peer's, and
/// polls a flood cut short: what a rogue publisher on the service did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Foreign {
    /// Samples from publishers not of the process that holds the peer's
    /// claim (or sent while no process held it): discarded unread.
    pub samples: u64,
    /// Those publishers, each counted once.
    pub publishers: u64,
    /// Polls that stopped at their bound (a sample a connection, one
    /// round) with samples still coming: the wait then looked at its
    /// deadline instead of draining on.
    pub drains_cut: u64,
}

/// How to wait for a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Busy polling: lowest latency, one core burnt.
    Spin,
    /// Blocks on an iceoryx2 event (listener) that the sender notifies after
    /// publishing; no CPU burnt while waiting, a kernel wake-up per sample.
    Event,
    /// Sleeps until shortly before the sample is expected, then spins.
    #[default]
    Hybrid,
    /// Chosen at start-up from what this machine's sleeps cost
    /// ([`flexjoint_rt::nap::WakeProfile`]): hybrid, sleeping in naps
    /// short enough to wake hot, with a learned margin. Resolved before
    /// any port opens; a port never sees it. The command line's default.
    Auto,
}

impl WaitStrategy {
    /// What a port runs: auto unresolved (a bug upstream) runs as hybrid.
    pub fn resolved(self) -> Self {
        match self {
            Self::Auto => Self::Hybrid,
            s => s,
        }
    }
}

impl std::str::FromStr for WaitStrategy {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "spin" => Ok(Self::Spin),
            "event" => Ok(Self::Event),
            "hybrid" => Ok(Self::Hybrid),
            "auto" => Ok(Self::Auto),
            o => Err(format!(
                "unknown wait strategy '{o}' (expected auto, spin, event or hybrid)"
            )),
        }
    }
}

impl std::fmt::Display for WaitStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Spin => "spin",
            Self::Event => "event",
            Self::Hybrid => "hybrid",
            Self::Auto => "auto",
        })
    }
}

/// What a wait ended with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Waited<T> {
    /// The accepted sample, copied out of shared memory.
    Got(T),
    /// The deadline passed first.
    Timeout,
    /// SIGINT or SIGTERM arrived.
    Stopped,
    /// The transport failed (peer gone, corrupted service).
    Failed,
}

/// A subscriber with the listener its wait strategy needs.
pub struct Receiver<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    pub subscriber: Subscriber<Ipc, T, ()>,
    pub listener: Option<Listener<Ipc>>,
    pub strategy: WaitStrategy,
    /// Hybrid: how long before the expected arrival to stop sleeping (the
    /// ceiling of a learned margin), and the longest single sleep.
    pub hybrid: Hybrid,
    /// Hybrid with `learn`: the margin from this wait's own wake-ups.
    learner: Option<MarginLearner>,
    /// Samples of the peer's received and not accepted (stale, or not
    /// what the caller waits for).
    pub discarded: u64,
    /// Whose samples count: the peer's publishers only, or (`None`) any.
    peer: Option<PeerPublishers>,
    /// Publishers judged, and whether each is the peer's.
    verdicts: Verdicts,
    /// What was set aside as not the peer's.
    foreign: Foreign,
    /// Samples one poll takes at most.
    drain_max: usize,
    /// The publisher of the last sample received (its iceoryx2 id).
    last_publisher: Option<u128>,
    /// Publishers seen one after the other: a restarted peer opens a new
    /// publisher on the same service, so each change is a new episode.
    publishers_seen: u64,
    /// When the poll that returned the last sample began (CLOCK_MONOTONIC).
    pub(crate) polled_at_ns: u64,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    /// What the hybrid wait did (none for the other strategies).
    pub fn hybrid_report(&self) -> Option<HybridReport> {
        (self.strategy == WaitStrategy::Hybrid)
            .then(|| HybridReport::of(&self.hybrid, self.learner.as_ref()))
    }

    /// The margin in force: the learned one, or the fixed one.
    #[inline]
    fn margin_ns(&self) -> u64 {
        self.learner
            .as_ref()
            .map_or(self.hybrid.margin_ns, MarginLearner::margin_ns)
    }

    /// Publishers whose samples came one after the other (0 before the
    /// first sample): 1 for one peer for the whole run, 2 after a restart.
    #[inline]
    pub fn publishers_seen(&self) -> u64 {
        self.publishers_seen
    }

    /// Takes only the samples of the peer's publishers (the process that
    /// holds `peer`'s claim); the others are counted in [`Self::foreign`].
    pub fn only_from(mut self, peer: PeerPublishers) -> Self {
        self.peer = Some(peer);
        self
    }

    /// Takes any publisher's samples again (a plant across a link: its
    /// samples come from the link's relay, whose process holds no claim).
    pub fn from_anyone(&mut self) {
        self.peer = None;
    }

    /// What was set aside as not the peer's so far.
    #[inline]
    pub fn foreign(&self) -> Foreign {
        Foreign {
            publishers: self.verdicts.foreign,
            ..self.foreign
        }
    }

    /// Whether `publisher` is the peer's (any is, without a peer); not
    /// while no process holds the peer's claim.
    #[inline]
    fn is_peers(&mut self, publisher: u128) -> bool {
        match &self.peer {
            None => true,
            Some(peer) => self.verdicts.judge(peer, publisher) == Some(true),
        }
    }

    /// Drains the subscriber and returns the first sample `accept` takes,
    /// at most [`Self::drain_max`] samples a call: a publisher that floods
    /// the service cannot keep a poll from returning, so the wait looks
    /// at its deadline at least that often.
    #[inline]
    fn poll(&mut self, accept: &mut impl FnMut(&T) -> bool) -> Result<Option<T>, ()> {
        for _ in 0..self.drain_max {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let value = *sample;
                    let publisher = sample.header().publisher_id().value();
                    drop(sample);
                    if self.last_publisher != Some(publisher) {
                        if !self.is_peers(publisher) {
                            self.foreign.samples += 1;
                            continue;
                        }
                        self.last_publisher = Some(publisher);
                        self.publishers_seen += 1;
                    }
                    if accept(&value) {
                        return Ok(Some(value));
                    }
                    self.discarded += 1;
                }
                Ok(None) => return Ok(None),
                Err(_) => return Err(()),
            }
        }
        self.foreign.drains_cut += 1;
        Ok(None)
    }

    /// Waits until `accept` takes a sample, `deadline_ns` passes
    /// (CLOCK_MONOTONIC; `u64::MAX` for none) or a stop is requested.
    /// `expected_ns` is when the sample should arrive (hybrid sleeps until
    /// the margin before it).
    #[inline]
    pub fn wait(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        accept: impl FnMut(&T) -> bool,
    ) -> Waited<T> {
        self.wait_warm(deadline_ns, expected_ns, accept, || {})
    }

    /// [`Self::wait`], calling `warm` once when no sample is there yet and
    /// the wait is about to spin or block: at once for spin and event, and
    /// after its sleep for hybrid. The caller runs ahead there what the
    /// sample's answer will run (the next loan, the law): after a sleep it
    /// is cold, and a loan on the answer's path cost the hybrid loop half
    /// its round trip here (docs/benchmarks.md, "The warm path").
    #[inline]
    pub fn wait_warm(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        mut accept: impl FnMut(&T) -> bool,
        mut warm: impl FnMut(),
    ) -> Waited<T> {
        let mut warmed = false;
        let mut slept_to = None;
        loop {
            // Read before the poll, not after: the one clock read a turn
            // then also says when the poll that finds the sample began
            // (the receive's part of the leg), at no extra cost.
            let now = now_ns();
            match self.poll(&mut accept) {
                Ok(Some(v)) => {
                    self.polled_at_ns = now;
                    return Waited::Got(v);
                }
                Ok(None) => {}
                Err(()) => return Waited::Failed,
            }
            if stop_requested() {
                return Waited::Stopped;
            }
            if now >= deadline_ns {
                return Waited::Timeout;
            }
            let wake = expected_ns.saturating_sub(self.margin_ns());
            if let (Some(to), Some(learner)) = (slept_to.take(), self.learner.as_mut()) {
                learner.record(now.saturating_sub(to));
            }
            if !warmed && (self.strategy != WaitStrategy::Hybrid || now >= wake) {
                warm();
                warmed = true;
                continue;
            }
            match (self.strategy, &self.listener) {
                (WaitStrategy::Event, Some(listener)) => {
                    // Wake at least every 100 ms to see a stop request.
                    let timeout = (deadline_ns - now).min(100_000_000);
                    if listener
                        .timed_wait(|_| {}, Duration::from_nanos(timeout))
                        .is_err()
                    {
                        return Waited::Failed;
                    }
                }
                (WaitStrategy::Hybrid, _) => {
                    if now < wake {
                        let to = wake.min(deadline_ns).min(now + 100_000_000);
                        nap_until_ns(to, self.hybrid.slice_ns);
                        // Only a sleep to the margin says how late a wake-up is.
                        slept_to = (to == wake).then_some(to);
                    } else {
                        std::hint::spin_loop();
                    }
                }
                _ => std::hint::spin_loop(),
            }
        }
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    /// The loop's receiving end of `service`: a one-sample subscriber (latest
    /// wins) and, for the event strategy, a listener on `event`.
    pub fn open(
        node: &iceoryx2::node::Node<Ipc>,
        service: &crate::channel::PubSubFactory<Ipc, T, ()>,
        event: &iceoryx2::prelude::ServiceName,
        strategy: WaitStrategy,
        hybrid: Hybrid,
    ) -> Result<Self, crate::channel::ChannelError> {
        Ok(Self {
            subscriber: crate::channel::subscriber(service, 1)?,
            listener: match strategy {
                WaitStrategy::Event => Some(crate::channel::listener(node, event)?),
                _ => None,
            },
            strategy: strategy.resolved(),
            hybrid,
            learner: hybrid
                .learner()
                .filter(|_| strategy.resolved() == WaitStrategy::Hybrid),
            discarded: 0,
            peer: None,
            verdicts: Verdicts::default(),
            foreign: Foreign::default(),
            drain_max: MAX_PUBLISHERS,
            last_publisher: None,
            publishers_seen: 0,
            polled_at_ns: 0,
        })
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Receiver<T> {
    /// A subscriber holding `buffer` samples that is only ever drained (a
    /// wait with a deadline already passed), never waited on.
    pub fn polled(
        service: &crate::channel::PubSubFactory<Ipc, T, ()>,
        buffer: usize,
    ) -> Result<Self, crate::channel::ChannelError> {
        Ok(Self {
            subscriber: crate::channel::subscriber(service, buffer)?,
            listener: None,
            strategy: WaitStrategy::Spin,
            hybrid: Hybrid::default(),
            learner: None,
            discarded: 0,
            peer: None,
            verdicts: Verdicts::default(),
            foreign: Foreign::default(),
            drain_max: buffer.max(1) * MAX_PUBLISHERS,
            last_publisher: None,
            publishers_seen: 0,
            polled_at_ns: 0,
        })
    }
}

/// The notifier the sender needs for the event strategy (none otherwise).
pub fn notifier_for(
    node: &iceoryx2::node::Node<Ipc>,
    event: &iceoryx2::prelude::ServiceName,
    strategy: WaitStrategy,
) -> Result<Option<iceoryx2::port::notifier::Notifier<Ipc>>, crate::channel::ChannelError> {
    match strategy {
        WaitStrategy::Event => Ok(Some(crate::channel::notifier(node, event)?)),
        _ => Ok(None),
    }
}
