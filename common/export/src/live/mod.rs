//! The running loop on the Foxglove WebSocket protocol
//! (`foxglove.websocket.v1`): the same five channels as an MCAP file
//! ([`crate::topics`]), logged on a Foxglove SDK context exactly as the
//! MCAP writer's, so a layout made for one works on the other.
//!
//! The server is this module's, not the SDK's `WebSocketServer`: the
//! SDK's drops a slow client's oldest messages but counts them nowhere
//! (0.30.3 logs "outbox full" at most every 30 s), and a user deciding
//! whether a plot can be trusted needs the count. Here each client has a
//! bounded outbox ([`fanout`]) that counts what it drops, one thread
//! ([`client`]) on a non-blocking socket, and what each was offered,
//! sent, dropped and never got comes back from [`LiveServer::stop`]. It
//! needs no async runtime: a thread per client, asleep unless a batch
//! came or 10 ms passed, and one for the door ([`gate`]), where every
//! handshake runs against one deadline so that connections which never
//! finish theirs keep no client out. Hostile clients are bounded in what
//! they cost and cut off, counted by why ([`TurnedAway`], [`CutOffs`]);
//! [`hostile`] plays them.
//!
//! ```no_run
//! use flexjoint_export::{Facts, LiveServer};
//! use flexjoint_recording::Meta;
//!
//! let meta = Meta::new("example", "flexjoint", 1000.0);
//! let mut server = LiveServer::start("127.0.0.1", 8765, 4096, &meta, Facts::of(&meta, None))?;
//! // for each drain's rows: server.row(&row); then
//! server.end_batch();
//! let served = server.stop();
//! for c in &served.clients {
//!     println!("{}: {} sent, {} dropped", c.addr, c.sent, c.dropped);
//! }
//! # Ok::<(), flexjoint_export::ExportError>(())
//! ```

mod client;
mod fanout;
mod gate;
pub mod hostile;
pub mod protocol;

use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::Context;
use serde::{Deserialize, Serialize};

use flexjoint_recording::{Meta, Row};

use crate::facts::Facts;
use crate::mcap::{Channels, McapCounts};
use crate::ExportError;

pub use client::{BURST, MAX_MESSAGE, PER_SECOND, STRIKES};
pub use fanout::{ClientServed, CutOff, CutOffs, TurnedAway, LEFT_KEPT};
pub use gate::{HANDSHAKE, MAX_HANDSHAKES};

/// Clients served at once; one more is answered 503 (a thread each).
pub const MAX_CLIENTS: usize = 32;

/// What a server served, at its end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveServed {
    /// Messages logged on the channels (each offered to every client
    /// subscribed to it).
    pub counts: McapCounts,
    /// Each client, in the order they left (the last [`LEFT_KEPT`]).
    pub clients: Vec<ClientServed>,
    /// Every client that came, its handshake done.
    pub clients_total: u64,
    /// The most clients connected at once.
    pub clients_max: usize,
    /// Connections that never became clients, by why.
    pub turned_away: TurnedAway,
    /// Clients the server ended, by why.
    pub cut_off: CutOffs,
}

/// A server of the loop's channels.
pub struct LiveServer {
    channels: Channels,
    fanout: Arc<fanout::Fanout>,
    acceptor: Option<JoinHandle<()>>,
    addr: SocketAddr,
    _ctx: Arc<Context>,
}

impl LiveServer {
    /// Listens on `bind:port` (port 0: any free one), each client's
    /// outbox `backlog` messages.
    pub fn start(
        bind: &str,
        port: u16,
        backlog: usize,
        meta: &Meta,
        facts: Facts,
    ) -> Result<Self, ExportError> {
        let serve_error = |source| ExportError::Serve {
            addr: format!("{bind}:{port}"),
            source,
        };
        let listener = TcpListener::bind((bind, port)).map_err(serve_error)?;
        let addr = listener.local_addr().map_err(serve_error)?;
        listener.set_nonblocking(true).map_err(serve_error)?;
        let ctx = Context::new();
        let fanout = fanout::Fanout::new(&ctx, backlog.max(1));
        let channels = Channels::new(&ctx, meta, facts);
        let info = protocol::server_info(
            &format!("flexjoint {}", meta.prefix),
            &meta.started_unix_ns.to_string(),
        );
        let f = fanout.clone();
        let acceptor = std::thread::Builder::new()
            .name("foxglove-accept".into())
            .spawn(move || gate::run(&listener, &f, &info, client::config()))
            .map_err(serve_error)?;
        Ok(Self {
            channels,
            fanout,
            acceptor: Some(acceptor),
            addr,
            _ctx: ctx,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.addr.port()
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.fanout.connected()
    }

    /// What each client connected now has been served so far.
    pub fn clients_now(&self) -> Vec<ClientServed> {
        self.fanout.clients_now()
    }

    /// Offers one row's messages to every client subscribed to them.
    pub fn row(&mut self, row: &Row) {
        self.channels.row(row);
    }

    /// Only the incidents of a row (a row not served in full).
    pub fn incidents_only(&mut self, row: &Row) {
        self.channels.incidents_of(row);
    }

    /// Wakes the clients' threads for what the rows since the last call
    /// queued: one wake-up a batch, not a message.
    pub fn end_batch(&self) {
        self.fanout.wake_all();
    }

    /// Closes every connection, stops listening, and says what each
    /// client was served.
    pub fn stop(mut self) -> LiveServed {
        self.shut_down();
        LiveServed {
            counts: self.channels.counts,
            clients: self.fanout.served(),
            clients_total: self.fanout.joined(),
            clients_max: self.fanout.clients_max(),
            turned_away: self.fanout.turned_away(),
            cut_off: self.fanout.cut_offs(),
        }
    }

    /// Ends every connection's thread and the acceptor's.
    fn shut_down(&mut self) {
        let Some(acceptor) = self.acceptor.take() else {
            return;
        };
        self.fanout.stopping.store(true, Ordering::Release);
        self.fanout.wake_all();
        // The door wakes for a connection: make one.
        let _ = TcpStream::connect_timeout(&reachable(self.addr), Duration::from_secs(1));
        let _ = acceptor.join();
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.shut_down();
    }
}

/// The address to reach a listener on: its own, or loopback for a
/// wildcard bind.
fn reachable(mut addr: SocketAddr) -> SocketAddr {
    if addr.ip().is_unspecified() {
        addr.set_ip(match addr.ip() {
            IpAddr::V4(_) => IpAddr::V4(Ipv4Addr::LOCALHOST),
            IpAddr::V6(_) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        });
    }
    addr
}

#[cfg(test)]
mod hostile_tests;
#[cfg(test)]
mod tests;
