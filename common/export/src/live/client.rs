//! One client's connection, on its own thread, once its handshake is
//! done ([`super::gate`]): `serverInfo` and `advertise`, then, until it
//! leaves or the server stops, its subscriptions in and its outbox out.
//! The socket is non-blocking: a client that stops reading fills its
//! socket and then its outbox, whose oldest frames go (counted); its
//! thread never blocks on it, so stopping is prompt.
//!
//! What a client may send is bounded as a viewer needs, no more: frames
//! and messages of [`MAX_MESSAGE`] (a `subscribe` of every channel is a
//! few hundred bytes), [`BURST`] messages and then [`PER_SECOND`], and
//! [`STRIKES`] that are not of the protocol. Past any of them the server
//! closes the connection, saying why, and counts it ([`CutOff`]).

use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::TcpStream;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::protocol::{CloseFrame, WebSocketConfig};
use tungstenite::{Error as WsError, Message, WebSocket};

use super::fanout::{CutOff, Fanout, Outbox};
use super::protocol::{self, ClientMessage, Level};

/// How long an idle connection thread sleeps between looks at its socket
/// (and at a socket too full to take more): 100 wake-ups a second.
const IDLE: Duration = Duration::from_millis(10);
/// Bytes of frames tungstenite may hold beyond what the socket took:
/// with the socket's own buffer and the outbox, all a client can cost.
const MAX_WRITE_BUFFER: usize = 1 << 20;
/// The largest frame, and message, a client may send.
pub const MAX_MESSAGE: usize = 64 << 10;
/// Messages a client may send at once (a viewer subscribes a panel's
/// topics as it opens them)...
pub const BURST: u32 = 64;
/// ... and then each second.
pub const PER_SECOND: u32 = 16;
/// Messages not of the protocol a client may send before it is cut off
/// (each answered with a `status` naming what is wrong).
pub const STRIKES: u32 = 8;
/// A client that loses messages is told so, at most this often.
const DROP_REPORT: Duration = Duration::from_secs(1);

/// Every connection's WebSocket settings.
pub(crate) fn config() -> WebSocketConfig {
    WebSocketConfig::default()
        .write_buffer_size(64 << 10)
        .max_write_buffer_size(MAX_WRITE_BUFFER)
        .max_message_size(Some(MAX_MESSAGE))
        .max_frame_size(Some(MAX_MESSAGE))
}

/// Serves one client until it ends.
pub(crate) fn serve(
    mut ws: WebSocket<TcpStream>,
    subprotocol: &str,
    fanout: &Arc<Fanout>,
    info: &str,
) {
    let addr = ws
        .get_ref()
        .peer_addr()
        .map_or_else(|_| "?".to_owned(), |a| a.to_string());
    let outbox = fanout.join(addr, subprotocol);
    let unsent = Connection {
        ws: &mut ws,
        fanout,
        outbox: &outbox,
        budget: Budget::new(),
    }
    .run(info);
    fanout.leave(&outbox, unsent);
}

/// What a client may still send: a bucket of [`BURST`] messages filled
/// at [`PER_SECOND`], and its strikes left.
struct Budget {
    tokens: f64,
    filled: Instant,
    strikes: u32,
}

impl Budget {
    fn new() -> Self {
        Self {
            tokens: f64::from(BURST),
            filled: Instant::now(),
            strikes: STRIKES,
        }
    }

    /// One message more; false past the rate.
    fn take(&mut self) -> bool {
        let now = Instant::now();
        let refill = now.duration_since(self.filled).as_secs_f64() * f64::from(PER_SECOND);
        self.tokens = (self.tokens + refill).min(f64::from(BURST));
        self.filled = now;
        if self.tokens < 1.0 {
            return false;
        }
        self.tokens -= 1.0;
        true
    }

    /// One message not of the protocol; false once they are too many.
    fn strike(&mut self) -> bool {
        self.strikes = self.strikes.saturating_sub(1);
        self.strikes > 0
    }
}

struct Connection<'a> {
    ws: &'a mut WebSocket<TcpStream>,
    fanout: &'a Arc<Fanout>,
    outbox: &'a Arc<Outbox>,
    budget: Budget,
}

/// What reading a client's messages found.
enum Heard {
    /// All it sent so far was read.
    Open,
    /// It is gone (or broke the protocol).
    Gone,
    /// It broke a limit: cut off.
    Over(CutOff),
}

/// What a pass over the socket found.
enum Pass {
    /// Everything queued went to the socket.
    Idle,
    /// The socket took no more: try again later.
    Full,
    /// The client is gone (or broke the protocol).
    Closed,
}

impl Connection<'_> {
    /// Until the client leaves or the server stops; the frames it never got.
    fn run(&mut self, info: &str) -> u64 {
        let ads = protocol::advertise(&self.fanout.adverts());
        if self.text(info).is_err() || self.text(&ads).is_err() {
            return 0;
        }
        let mut batch: VecDeque<Vec<u8>> = VecDeque::new();
        let mut pending: Option<Message> = None;
        let mut reported = (Instant::now(), 0u64);
        loop {
            if self.fanout.stop_requested() {
                let _ = self.ws.close(None);
                let _ = self.ws.flush();
                break;
            }
            match self.read() {
                Heard::Open => {}
                Heard::Gone => break,
                Heard::Over(why) => {
                    self.cut_off(why);
                    break;
                }
            }
            if batch.is_empty() && pending.is_none() {
                self.outbox.lock().take_all(&mut batch);
            }
            let pass = self.write(&mut batch, &mut pending);
            self.report_drops(&mut reported);
            match pass {
                Pass::Closed => break,
                Pass::Full => std::thread::sleep(IDLE),
                Pass::Idle => self.outbox.wait(IDLE),
            }
        }
        batch.len() as u64 + u64::from(pending.is_some())
    }

    /// A text message, queued and flushed as far as the socket takes it.
    fn text(&mut self, s: &str) -> Result<(), WsError> {
        match self.ws.write(Message::Text(s.into())) {
            Ok(()) => {}
            Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => {}
            Err(e) => return Err(e),
        }
        match self.ws.flush() {
            Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => Ok(()),
            r => r,
        }
    }

    /// Everything the client sent so far, within its budget.
    fn read(&mut self) -> Heard {
        loop {
            let m = match self.ws.read() {
                Ok(m) => m,
                Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => return Heard::Open,
                Err(WsError::Capacity(_)) => return Heard::Over(CutOff::Oversized),
                Err(_) => return Heard::Gone,
            };
            // Pings too: tungstenite queues each one's pong.
            if !self.budget.take() {
                return Heard::Over(CutOff::Flooding);
            }
            let fair = match m {
                Message::Text(t) => self.on_text(t.as_str()),
                Message::Binary(_) => {
                    self.refuse("this server only publishes: it takes no binary messages");
                    false
                }
                Message::Ping(_) | Message::Pong(_) | Message::Close(_) | Message::Frame(_) => true,
            };
            if !fair && !self.budget.strike() {
                return Heard::Over(CutOff::Garbage);
            }
        }
    }

    /// A client's text message; false if it was not one of the
    /// protocol's. (A subscription refused is the client's mistake, not
    /// garbage: told, not struck; a flood of them meets the rate.)
    fn on_text(&mut self, text: &str) -> bool {
        let refused = match protocol::parse(text) {
            Ok(ClientMessage::Subscribe { subscriptions }) => {
                let refused: Vec<String> = subscriptions
                    .iter()
                    .filter_map(|s| {
                        self.fanout
                            .subscribe(self.outbox, s.id, s.channel_id)
                            .err()
                            .map(|e| e.to_string())
                    })
                    .collect();
                let why = match refused.as_slice() {
                    [] => return true,
                    [one] => one.clone(),
                    [first, ..] => format!(
                        "{} of {} subscriptions refused; the first: {first}",
                        refused.len(),
                        subscriptions.len()
                    ),
                };
                self.refuse(&why);
                return true;
            }
            Ok(ClientMessage::Unsubscribe { subscription_ids }) => {
                for id in subscription_ids {
                    self.fanout.unsubscribe(self.outbox, id);
                }
                return true;
            }
            Ok(ClientMessage::Other) => {
                "this server only publishes: it takes subscribe and unsubscribe".to_owned()
            }
            Err(e) => format!("not a message of the protocol: {e}"),
        };
        self.refuse(&refused);
        false
    }

    /// One `status` error, naming what was refused.
    fn refuse(&mut self, why: &str) {
        let _ = self.text(&protocol::status(Level::Error, why));
    }

    /// Ends the connection for breaking a limit, saying which, counted.
    fn cut_off(&mut self, why: CutOff) {
        let (code, reason) = match why {
            CutOff::Flooding => (
                CloseCode::Policy,
                format!("more than {BURST} messages at once, then {PER_SECOND} a second"),
            ),
            CutOff::Garbage => (
                CloseCode::Policy,
                format!("{STRIKES} messages that are not of the protocol"),
            ),
            CutOff::Oversized => (
                CloseCode::Size,
                format!("a frame or message over {MAX_MESSAGE} bytes"),
            ),
        };
        self.outbox.lock().served.cut_off = Some(why);
        let _ = self.ws.close(Some(CloseFrame {
            code,
            reason: reason.into(),
        }));
        let _ = self.ws.flush();
    }

    /// The batch (and a frame the buffer had no room for) to the socket.
    fn write(&mut self, batch: &mut VecDeque<Vec<u8>>, pending: &mut Option<Message>) -> Pass {
        let mut sent = 0u64;
        let mut pass = Pass::Idle;
        while let Some(m) = pending
            .take()
            .or_else(|| batch.pop_front().map(|f| Message::Binary(f.into())))
        {
            match self.ws.write(m) {
                Ok(()) => sent += 1,
                // Taken into tungstenite's buffer; the socket is full.
                Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => {
                    sent += 1;
                    pass = Pass::Full;
                    break;
                }
                Err(WsError::WriteBufferFull(m)) => {
                    *pending = Some(*m);
                    pass = Pass::Full;
                    break;
                }
                // Gone: the frame it was given never reached it.
                Err(_) => {
                    self.outbox.lock().served.unsent += 1;
                    pass = Pass::Closed;
                    break;
                }
            }
        }
        if sent > 0 {
            self.outbox.lock().served.sent += sent;
        }
        match self.ws.flush() {
            Ok(()) => pass,
            Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => match pass {
                Pass::Closed => Pass::Closed,
                _ => Pass::Full,
            },
            Err(_) => Pass::Closed,
        }
    }

    /// A `status` warning once a second while the client loses messages
    /// (Foxglove shows it; a client too stuck to read it loses it too).
    fn report_drops(&mut self, reported: &mut (Instant, u64)) {
        if reported.0.elapsed() < DROP_REPORT {
            return;
        }
        let dropped = self.outbox.lock().served.dropped;
        if dropped > reported.1 {
            let why = format!(
                "{} messages dropped in the last {:.1} s ({dropped} in all): this client reads slower than the loop is served (bench foxglove --every N serves less)",
                dropped - reported.1,
                reported.0.elapsed().as_secs_f64()
            );
            let _ = self.text(&protocol::status(Level::Warning, &why));
        }
        *reported = (Instant::now(), dropped);
    }
}
