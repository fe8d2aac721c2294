//! The two ends the cycle needs, as traits: the runner is written against
//! these, iceoryx2 provides them in a process ([`Sender`], [`Receiver`]),
//! and the runner's tests provide fakes driven by a fake clock.

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::ZeroCopySend;

use crate::channel::{self, Ipc, SendFailure};
use crate::wait::{Receiver, Waited};

/// Where the cycle publishes one kind of sample.
pub trait Outbox<T> {
    /// Publishes `value` (and wakes the reader if the wait strategy needs
    /// it). Never blocks; says which step failed.
    fn send(&mut self, value: T) -> Result<(), SendFailure>;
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
}

/// A publisher and, for the event strategy, the notifier that wakes its reader.
pub struct Sender<T: std::fmt::Debug + ZeroCopySend + 'static> {
    pub publisher: Publisher<Ipc, T, ()>,
    pub notifier: Option<Notifier<Ipc>>,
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
        })
    }

    /// A publisher that nobody waits on (observation services).
    pub fn plain(
        service: &channel::PubSubFactory<Ipc, T, ()>,
    ) -> Result<Self, channel::ChannelError> {
        Ok(Self {
            publisher: channel::publisher(service)?,
            notifier: None,
        })
    }
}

impl<T: std::fmt::Debug + ZeroCopySend + 'static> Outbox<T> for Sender<T> {
    #[inline]
    fn send(&mut self, value: T) -> Result<(), SendFailure> {
        channel::publish(&self.publisher, value)?;
        channel::notify(self.notifier.as_ref())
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
}
