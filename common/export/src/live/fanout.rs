//! The server's side of the Foxglove context: a sink that turns each
//! message of a channel into a `messageData` frame for every client
//! subscribed to it, into that client's [`Outbox`]. An outbox is bounded:
//! when it is full its oldest frame goes and is counted, so a slow or
//! stuck client costs the thread that logs one short lock per message,
//! never a wait. A channel is subscribed on the context only while a
//! client wants it: with nobody watching, nothing is encoded.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError, Weak};
use std::time::Duration;

use foxglove::{ChannelId, Context, FoxgloveError, Metadata, RawChannel, Sink, SinkId};
use serde::{Deserialize, Serialize};

use super::protocol::{self, Advert};

/// What one client was offered, and what became of it: `offered` =
/// `sent` + `dropped` + `unsent`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClientServed {
    /// Its address, as the server saw it.
    pub addr: String,
    /// The subprotocol name it was answered with.
    pub subprotocol: String,
    /// Messages of the channels it subscribed to, while it did.
    pub offered: u64,
    /// Handed to its socket.
    pub sent: u64,
    /// The oldest of its full outbox, dropped to make room: it read
    /// slower than the loop was served.
    pub dropped: u64,
    /// Still queued when it left, or when the server stopped.
    pub unsent: u64,
    /// Why the server ended it, if the server did.
    #[serde(default)]
    pub cut_off: Option<CutOff>,
}

/// Why the server ended a client's connection: it broke the limits a
/// publish-only server sets on what a client sends ([`super::client`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CutOff {
    /// More messages than a viewer sends: past its burst, then its rate.
    Flooding,
    /// Too many messages that are not of the protocol.
    Garbage,
    /// A frame or a message larger than any the protocol needs.
    Oversized,
}

/// Clients the server ended, by why.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CutOffs {
    pub flooding: u64,
    pub garbage: u64,
    pub oversized: u64,
}

impl CutOffs {
    pub fn total(&self) -> u64 {
        self.flooding + self.garbage + self.oversized
    }

    fn count(&mut self, why: CutOff) {
        match why {
            CutOff::Flooding => self.flooding += 1,
            CutOff::Garbage => self.garbage += 1,
            CutOff::Oversized => self.oversized += 1,
        }
    }
}

/// Connections turned away before they were clients, by why
/// ([`super::gate`]). None holds a client's slot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TurnedAway {
    /// Its handshake offered no Foxglove subprotocol (answered 400).
    pub not_foxglove: u64,
    /// It came while [`super::MAX_CLIENTS`] were served (answered 503).
    pub full: u64,
    /// Not a WebSocket handshake, or one past tungstenite's own limits
    /// (64 KiB of request, or too many small packets).
    pub malformed: u64,
    /// Closed before its handshake was done.
    pub abandoned: u64,
    /// Its handshake was not done [`super::gate::HANDSHAKE`] after its accept.
    pub late: u64,
    /// The oldest of [`super::gate::MAX_HANDSHAKES`] under way when one
    /// more came.
    pub crowded_out: u64,
}

impl TurnedAway {
    pub fn total(&self) -> u64 {
        self.not_foxglove
            + self.full
            + self.malformed
            + self.abandoned
            + self.late
            + self.crowded_out
    }
}

/// Clients gone that [`Fanout::served`] keeps, the last ones: a storm of
/// clients that connect and leave must not grow the server without end.
pub const LEFT_KEPT: usize = 256;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// One client's queue of frames and its subscriptions.
pub(crate) struct Queue {
    frames: VecDeque<Vec<u8>>,
    cap: usize,
    /// (channel id, subscription id).
    subs: Vec<(u64, u32)>,
    pub served: ClientServed,
}

impl Queue {
    fn offer(&mut self, frame: Vec<u8>) {
        if self.frames.len() == self.cap {
            self.frames.pop_front();
            self.served.dropped += 1;
        }
        self.frames.push_back(frame);
        self.served.offered += 1;
    }

    /// The client's own subscription of `channel`, if it has one.
    fn subscription(&self, channel: u64) -> Option<u32> {
        self.subs.iter().find(|s| s.0 == channel).map(|s| s.1)
    }

    /// Every queued frame, in order, into `into` (one lock for a batch).
    pub fn take_all(&mut self, into: &mut VecDeque<Vec<u8>>) {
        into.append(&mut self.frames);
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}

/// A client's bounded outbox, and the wake-up of its connection thread.
pub(crate) struct Outbox {
    queue: Mutex<Queue>,
    ready: Condvar,
}

impl Outbox {
    pub fn lock(&self) -> MutexGuard<'_, Queue> {
        lock(&self.queue)
    }

    /// Until a frame is queued, a wake-up, or `timeout`.
    pub fn wait(&self, timeout: Duration) {
        let q = self.lock();
        if q.is_empty() {
            drop(self.ready.wait_timeout(q, timeout));
        }
    }

    fn wake(&self) {
        self.ready.notify_one();
    }
}

/// Why a subscription was refused: told to the client as a `status`.
#[derive(Debug, PartialEq, Eq, thiserror::Error)]
pub(crate) enum SubscribeError {
    #[error("no channel {0} is advertised")]
    NoChannel(u64),
    #[error("subscription {0} is already in use")]
    IdInUse(u32),
    /// One a channel: more would send the client each message again, and
    /// a client could make the server encode one message thousands of times.
    #[error("channel {channel} is already subscribed (subscription {sub})")]
    Subscribed { channel: u64, sub: u32 },
}

/// The sink, the channels it was told of, and its clients.
pub(crate) struct Fanout {
    id: SinkId,
    ctx: Weak<Context>,
    backlog: usize,
    adverts: Mutex<Vec<Advert>>,
    clients: Mutex<Vec<Arc<Outbox>>>,
    /// Clients subscribed, by channel id: the context sends a channel to
    /// this sink only while that is above 0.
    watching: Mutex<HashMap<u64, usize>>,
    /// The last [`LEFT_KEPT`] clients gone, and what each was served.
    left: Mutex<VecDeque<ClientServed>>,
    /// Every client that came (its handshake done).
    joined: AtomicU64,
    clients_max: AtomicUsize,
    turned_away: Mutex<TurnedAway>,
    cut_off: Mutex<CutOffs>,
    pub stopping: AtomicBool,
}

impl Fanout {
    pub fn new(ctx: &Arc<Context>, backlog: usize) -> Arc<Self> {
        let fanout = Arc::new(Self {
            id: SinkId::next(),
            ctx: Arc::downgrade(ctx),
            backlog,
            adverts: Mutex::default(),
            clients: Mutex::default(),
            watching: Mutex::default(),
            left: Mutex::default(),
            joined: AtomicU64::new(0),
            clients_max: AtomicUsize::new(0),
            turned_away: Mutex::default(),
            cut_off: Mutex::default(),
            stopping: AtomicBool::new(false),
        });
        ctx.add_sink(fanout.clone());
        fanout
    }

    pub fn adverts(&self) -> Vec<Advert> {
        lock(&self.adverts).clone()
    }

    /// A client's outbox, from now on offered what it subscribes to.
    pub fn join(&self, addr: String, subprotocol: &str) -> Arc<Outbox> {
        let outbox = Arc::new(Outbox {
            queue: Mutex::new(Queue {
                frames: VecDeque::with_capacity(self.backlog),
                cap: self.backlog,
                subs: Vec::new(),
                served: ClientServed {
                    addr,
                    subprotocol: subprotocol.to_owned(),
                    ..ClientServed::default()
                },
            }),
            ready: Condvar::new(),
        });
        self.joined.fetch_add(1, Ordering::Relaxed);
        let mut clients = lock(&self.clients);
        clients.push(outbox.clone());
        self.clients_max.fetch_max(clients.len(), Ordering::Relaxed);
        outbox
    }

    /// The client's subscriptions ended; `unsent` frames never reached it.
    pub fn leave(&self, outbox: &Arc<Outbox>, unsent: u64) {
        lock(&self.clients).retain(|c| !Arc::ptr_eq(c, outbox));
        let (channels, served) = {
            let mut q = outbox.lock();
            let channels: Vec<u64> = q.subs.drain(..).map(|s| s.0).collect();
            q.served.unsent += unsent + q.frames.len() as u64;
            q.frames.clear();
            (channels, q.served.clone())
        };
        for c in channels {
            self.unwatch(c);
        }
        if let Some(why) = served.cut_off {
            lock(&self.cut_off).count(why);
        }
        let mut left = lock(&self.left);
        if left.len() == LEFT_KEPT {
            left.pop_front();
        }
        left.push_back(served);
    }

    pub fn subscribe(&self, outbox: &Outbox, sub: u32, channel: u64) -> Result<(), SubscribeError> {
        if !lock(&self.adverts).iter().any(|a| a.id == channel) {
            return Err(SubscribeError::NoChannel(channel));
        }
        {
            let mut q = outbox.lock();
            if q.subs.iter().any(|s| s.1 == sub) {
                return Err(SubscribeError::IdInUse(sub));
            }
            if let Some(sub) = q.subscription(channel) {
                return Err(SubscribeError::Subscribed { channel, sub });
            }
            q.subs.push((channel, sub));
        }
        let mut watching = lock(&self.watching);
        let n = watching.entry(channel).or_insert(0);
        *n += 1;
        if *n == 1 {
            if let Some(ctx) = self.ctx.upgrade() {
                ctx.subscribe_channels(self.id, &[ChannelId::new(channel)]);
            }
        }
        Ok(())
    }

    /// Ends subscription `sub` of the client, if it has one by that id.
    pub fn unsubscribe(&self, outbox: &Outbox, sub: u32) {
        let channel = {
            let mut q = outbox.lock();
            let Some(i) = q.subs.iter().position(|s| s.1 == sub) else {
                return;
            };
            q.subs.swap_remove(i).0
        };
        self.unwatch(channel);
    }

    fn unwatch(&self, channel: u64) {
        let mut watching = lock(&self.watching);
        if let Some(n) = watching.get_mut(&channel) {
            *n -= 1;
            if *n == 0 {
                watching.remove(&channel);
                if let Some(ctx) = self.ctx.upgrade() {
                    ctx.unsubscribe_channels(self.id, &[ChannelId::new(channel)]);
                }
            }
        }
    }

    /// Wakes every client's thread: a batch of messages is queued.
    pub fn wake_all(&self) {
        for c in lock(&self.clients).iter() {
            c.wake();
        }
    }

    pub fn connected(&self) -> usize {
        lock(&self.clients).len()
    }

    pub fn clients_max(&self) -> usize {
        self.clients_max.load(Ordering::Relaxed)
    }

    /// Counts a connection turned away.
    pub fn turn_away(&self, count: impl FnOnce(&mut TurnedAway)) {
        count(&mut lock(&self.turned_away));
    }

    pub fn turned_away(&self) -> TurnedAway {
        *lock(&self.turned_away)
    }

    pub fn cut_offs(&self) -> CutOffs {
        *lock(&self.cut_off)
    }

    /// Clients that came, whether kept in [`Fanout::served`] or not.
    pub fn joined(&self) -> u64 {
        self.joined.load(Ordering::Relaxed)
    }

    pub fn stop_requested(&self) -> bool {
        self.stopping.load(Ordering::Acquire)
    }

    /// What each client connected now has been served so far.
    pub fn clients_now(&self) -> Vec<ClientServed> {
        lock(&self.clients)
            .iter()
            .map(|c| c.lock().served.clone())
            .collect()
    }

    /// The last [`LEFT_KEPT`] clients that left, in the order they left.
    pub fn served(&self) -> Vec<ClientServed> {
        lock(&self.left).iter().cloned().collect()
    }
}

impl Sink for Fanout {
    fn id(&self) -> SinkId {
        self.id
    }

    fn log(
        &self,
        channel: &RawChannel,
        msg: &[u8],
        metadata: &Metadata,
    ) -> Result<(), FoxgloveError> {
        let id = u64::from(channel.id());
        for c in lock(&self.clients).iter() {
            let mut q = c.lock();
            if let Some(sub) = q.subscription(id) {
                q.offer(protocol::message_data(sub, metadata.log_time, msg));
            }
        }
        Ok(())
    }

    fn add_channels(&self, channels: &[&Arc<RawChannel>]) -> Option<Vec<ChannelId>> {
        let mut adverts = lock(&self.adverts);
        for ch in channels {
            let schema = ch.schema();
            adverts.push(Advert {
                id: ch.id().into(),
                topic: ch.topic().to_owned(),
                encoding: ch.message_encoding().to_owned(),
                schema_name: schema.map_or_else(String::new, |s| s.name.clone()),
                schema_encoding: schema.map(|s| s.encoding.clone()),
                schema: schema.map_or_else(String::new, |s| {
                    String::from_utf8_lossy(&s.data).into_owned()
                }),
            });
        }
        None
    }

    fn remove_channel(&self, channel: &RawChannel) {
        let id = u64::from(channel.id());
        lock(&self.adverts).retain(|a| a.id != id);
    }

    fn auto_subscribe(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_outbox_drops_its_oldest_and_counts_them() {
        let ctx = Context::new();
        let fanout = Fanout::new(&ctx, 4);
        let outbox = fanout.join("a".into(), "foxglove.websocket.v1");
        let mut q = outbox.lock();
        for i in 0..10u8 {
            q.offer(vec![i]);
        }
        let mut got = VecDeque::new();
        q.take_all(&mut got);
        assert_eq!(got, [vec![6], vec![7], vec![8], vec![9]]);
        assert_eq!((q.served.offered, q.served.dropped), (10, 6));
    }

    #[test]
    fn only_a_subscribed_channel_is_sent_and_each_client_keeps_its_own_count() {
        let ctx = Context::new();
        let fanout = Fanout::new(&ctx, 2);
        let a = ctx
            .channel_builder("/a")
            .message_encoding("json")
            .build_raw()
            .unwrap();
        let b = ctx
            .channel_builder("/b")
            .message_encoding("json")
            .build_raw()
            .unwrap();
        let (ida, idb) = (u64::from(a.id()), u64::from(b.id()));
        assert_eq!(
            fanout
                .adverts()
                .iter()
                .map(|x| x.topic.as_str())
                .collect::<Vec<_>>(),
            ["/a", "/b"]
        );
        let fast = fanout.join("fast".into(), "foxglove.websocket.v1");
        let slow = fanout.join("slow".into(), "foxglove.sdk.v1");
        assert!(!a.has_sinks(), "nobody subscribed: nothing is encoded");
        fanout.subscribe(&fast, 7, ida).unwrap();
        fanout.subscribe(&slow, 1, ida).unwrap();
        fanout.subscribe(&slow, 2, idb).unwrap();
        assert_eq!(
            fanout.subscribe(&slow, 2, ida),
            Err(SubscribeError::IdInUse(2))
        );
        assert_eq!(
            fanout.subscribe(&slow, 3, 999),
            Err(SubscribeError::NoChannel(999))
        );
        assert_eq!(
            fanout.subscribe(&slow, 4, ida),
            Err(SubscribeError::Subscribed {
                channel: ida,
                sub: 1
            })
        );
        assert!(a.has_sinks() && b.has_sinks());
        let mut taken = VecDeque::new();
        for i in 0..3u8 {
            a.log_with_meta(
                &[i],
                foxglove::PartialMetadata::with_log_time(100 + u64::from(i)),
            );
            fast.lock().take_all(&mut taken);
        }
        b.log(b"b");
        assert_eq!(taken.len(), 3);
        assert_eq!(taken[2], protocol::message_data(7, 102, &[2]));
        fanout.unsubscribe(&slow, 2);
        assert!(!b.has_sinks(), "its one subscriber left");
        b.log(b"b again");
        fanout.leave(&slow, 0);
        fanout.leave(&fast, 0);
        let served = fanout.served();
        let s = served.iter().find(|c| c.addr == "slow").unwrap();
        // /a three times and /b once into a box of two: two dropped, two unsent.
        assert_eq!((s.offered, s.dropped, s.unsent, s.sent), (4, 2, 2, 0));
        let f = served.iter().find(|c| c.addr == "fast").unwrap();
        assert_eq!((f.offered, f.dropped, f.unsent), (3, 0, 0));
        assert!(!a.has_sinks(), "both left");
        assert_eq!(fanout.clients_max(), 2);
    }
}
