//! The two ends the cycle needs, as traits: the runner is written against
//! these, iceoryx2 provides them in a process ([`Sender`], [`Receiver`]),
//! and the runner's tests provide fakes driven by a fake clock.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use std::mem::MaybeUninit;

use crate::channel::{self, Ipc, SendFailure};
use crate::wait::{Foreign, Receiver, Waited};

/// Where the cycle publishes one kind of sample.
pub trait Outbox<T> {
    /// Publishes `value` (and wakes the reader if the wait strategy needs
    /// it). Never blocks; says which step failed.
    fn send(&mut self, value: T) -> Result<(), SendFailure>;

    /// Loans the next sample's memory ahead, so that [`Self::send`] only
    /// writes and publishes it (a loan that fails now is tried again
    /// there); whether it took a loan now (not when one is held already).
    fn prepare(&mut self) -> bool {
        false
    }
}

/// Where the cycle waits for one kind of sample.
pub trait Inbox<T> {
    /// Waits until `accept` takes a sample, `deadline_ns` passes or a stop
    /// is requested; `expected_ns` is when the sample should arrive.
    fn wait(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        accept: impl FnMut(&T) -> bool,
    ) -> Waited<T>;

    /// Publishers seen one after the other on this inbox so far (0 before
    /// the first sample): each change is a restarted peer.
    fn publishers_seen(&self) -> u64;

    /// When the poll that found the last sample returned began (on the
    /// clock the process stamps with): the receive's part of a leg starts
    /// there. `None` where the inbox cannot tell.
    fn polled_at_ns(&self) -> Option<u64> {
        None
    }

    /// What was set aside as not the peer's (a rogue publisher's samples).
    fn foreign(&self) -> Foreign {
        Foreign::default()
    }

    /// [`Self::wait`], calling `warm` once before it spins or blocks (for
    /// a hybrid wait, after its sleep): see [`Receiver::wait_warm`].
    fn wait_warm(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        accept: impl FnMut(&T) -> bool,
        mut warm: impl FnMut(),
    ) -> Waited<T> {
        warm();
        self.wait(deadline_ns, expected_ns, accept)
    }
}

/// A publisher and, for the event strategy, the notifier that wakes its reader.
pub struct Sender<T: std::fmt::Debug + ZeroCopySend + 'static> {
    pub publisher: Publisher<Ipc, T, ()>,
    pub notifier: Option<Notifier<Ipc>>,
    /// The next sample's memory, loaned ahead by [`Outbox::prepare`].
    loaned: Option<SampleMutUninit<Ipc, MaybeUninit<T>, ()>>,
}

impl<T: std::fmt::Debug + ZeroCopySend + 'static> Sender<T> {
    /// The publisher of `service` and, for the event strategy, a notifier on `event`.
    pub fn open(
        node: &iceoryx2::node::Node<Ipc>,
        service: &channel::PubSubFactory<Ipc, T, ()>,
        event: &iceoryx2::prelude::ServiceName,
        strategy: crate::wait::WaitStrategy,
    ) -> Result<Self, channel::ChannelError> {
        Ok(Self {
            publisher: channel::publisher(service)?,
            notifier: crate::wait::notifier_for(node, event, strategy)?,
            loaned: None,
        })
    }

    /// A publisher that nobody waits on (observation services).
    pub fn plain(
        service: &channel::PubSubFactory<Ipc, T, ()>,
    ) -> Result<Self, channel::ChannelError> {
        Ok(Self {
            publisher: channel::publisher(service)?,
            notifier: None,
            loaned: None,
        })
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + 'static> Outbox<T> for Sender<T> {
    #[inline]
    fn send(&mut self, value: T) -> Result<(), SendFailure> {
        match self.loaned.take() {
            Some(sample) => channel::publish_loaned(sample, value)?,
            None => channel::publish(&self.publisher, value)?,
        }
        channel::notify(self.notifier.as_ref())
    }

    #[inline]
    fn prepare(&mut self) -> bool {
        if self.loaned.is_some() {
            return false;
        }
        self.loaned = self.publisher.loan_uninit().ok();
        self.loaned.is_some()
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Inbox<T> for Receiver<T> {
    #[inline]
    fn wait(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        accept: impl FnMut(&T) -> bool,
    ) -> Waited<T> {
        Receiver::wait(self, deadline_ns, expected_ns, accept)
    }

    #[inline]
    fn publishers_seen(&self) -> u64 {
        Receiver::publishers_seen(self)
    }

    #[inline]
    fn polled_at_ns(&self) -> Option<u64> {
        Some(self.polled_at_ns)
    }

    #[inline]
    fn foreign(&self) -> Foreign {
        Receiver::foreign(self)
    }

    #[inline]
    fn wait_warm(
        &mut self,
        deadline_ns: u64,
        expected_ns: u64,
        accept: impl FnMut(&T) -> bool,
        warm: impl FnMut(),
    ) -> Waited<T> {
        Receiver::wait_warm(self, deadline_ns, expected_ns, accept, warm)
    }
}
