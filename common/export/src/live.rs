//! The running loop on the Foxglove WebSocket protocol
//! (`foxglove.websocket.v1`), by the Foxglove SDK's own server: the same
//! five channels as an MCAP file ([`crate::topics`]), so a layout made
//! for one works on the other. The SDK queues each client's messages in
//! a bounded backlog and drops the oldest when a client falls behind: a
//! slow or stuck client costs the reader nothing. (The SDK does not say
//! how many it dropped; every message carries its seq, so a client sees
//! where it lost.)

use std::sync::Arc;

use foxglove::{Context, WebSocketServer, WebSocketServerHandle};

use flexjoint_recording::{Meta, Row};

use crate::facts::Facts;
use crate::mcap::{Channels, McapCounts};
use crate::ExportError;

/// A server with the loop's channels.
pub struct LiveServer {
    channels: Channels,
    handle: Option<WebSocketServerHandle>,
    port: u16,
    _ctx: Arc<Context>,
}

impl LiveServer {
    /// Listens on `bind:port` (port 0: any free one), each client's
    /// backlog `backlog` messages.
    pub fn start(
        bind: &str,
        port: u16,
        backlog: usize,
        meta: &Meta,
        facts: Facts,
    ) -> Result<Self, ExportError> {
        let ctx = Context::new();
        let channels = Channels::new(&ctx, meta, facts);
        let handle = WebSocketServer::new()
            .name(format!("flexjoint {}", meta.prefix))
            .context(&ctx)
            .bind(bind, port)
            .message_backlog_size(backlog)
            .start_blocking()
            .map_err(|e| ExportError::Serve {
                addr: format!("{bind}:{port}"),
                source: match e {
                    foxglove::FoxgloveError::Bind(io) => io,
                    other => std::io::Error::other(other.to_string()),
                },
            })?;
        Ok(Self {
            port: handle.port(),
            channels,
            handle: Some(handle),
            _ctx: ctx,
        })
    }

    /// The port it listens on.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle
            .as_ref()
            .map_or(0, WebSocketServerHandle::client_count)
    }

    /// Sends one row's messages to every client subscribed to them.
    pub fn row(&mut self, row: &Row) {
        self.channels.row(row);
    }

    /// Only the incidents of a row (a row not served in full).
    pub fn incidents_only(&mut self, row: &Row) {
        self.channels.incidents_of(row);
    }

    /// Closes every connection and stops listening.
    pub fn stop(mut self) -> McapCounts {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
        self.channels.counts
    }
}
