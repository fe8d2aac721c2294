//! One client's connection, on its own thread: the WebSocket handshake
//! (the subprotocol must be Foxglove's), `serverInfo` and `advertise`,
//! then, until it leaves or the server stops, its subscriptions in and
//! its outbox out. The socket is non-blocking: a client that stops
//! reading fills its socket and then its outbox, whose oldest frames go
//! (counted); its thread never blocks on it, so stopping is prompt.

use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::TcpStream;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Error as WsError, Message, WebSocket};

use super::fanout::{Fanout, Outbox};
use super::protocol::{self, ClientMessage, Level};

/// How long an idle connection thread sleeps between looks at its socket
/// (and at a socket too full to take more): 100 wake-ups a second.
const IDLE: Duration = Duration::from_millis(10);
/// A handshake that takes longer is given up.
const HANDSHAKE: Duration = Duration::from_secs(2);
/// Bytes of frames tungstenite may hold beyond what the socket took:
/// with the socket's own buffer and the outbox, all a client can cost.
const MAX_WRITE_BUFFER: usize = 1 << 20;
/// A client that loses messages is told so, at most this often.
const DROP_REPORT: Duration = Duration::from_secs(1);

/// Serves one accepted connection until it ends.
pub(crate) fn serve(stream: TcpStream, fanout: &Arc<Fanout>, info: &str) {
    let addr = stream
        .peer_addr()
        .map_or_else(|_| "?".to_owned(), |a| a.to_string());
    let Some((mut ws, subprotocol)) = handshake(stream) else {
        fanout.refused();
        return;
    };
    let outbox = fanout.join(addr, subprotocol);
    let unsent = Connection {
        ws: &mut ws,
        fanout,
        outbox: &outbox,
    }
    .run(info);
    fanout.leave(&outbox, unsent);
}

/// The accepted WebSocket and the subprotocol it speaks, or `None` for a
/// client that does not offer Foxglove's (answered 400, naming it).
fn handshake(stream: TcpStream) -> Option<(WebSocket<TcpStream>, &'static str)> {
    stream.set_nodelay(true).ok()?;
    stream.set_read_timeout(Some(HANDSHAKE)).ok()?;
    stream.set_write_timeout(Some(HANDSHAKE)).ok()?;
    let mut chosen = None;
    let pick = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .collect::<Vec<_>>()
            .join(",");
        let Some(p) = protocol::choose(&offered) else {
            let mut refusal = ErrorResponse::new(Some(format!(
                "this server speaks the Foxglove WebSocket protocol: offer the subprotocol {}\n",
                protocol::SUBPROTOCOLS[0]
            )));
            *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            return Err(refusal);
        };
        chosen = Some(p);
        resp.headers_mut()
            .insert("sec-websocket-protocol", p.parse().expect("a token"));
        Ok(resp)
    };
    let config = WebSocketConfig::default()
        .write_buffer_size(64 << 10)
        .max_write_buffer_size(MAX_WRITE_BUFFER);
    let ws = tungstenite::accept_hdr_with_config(stream, pick, Some(config)).ok()?;
    ws.get_ref().set_nonblocking(true).ok()?;
    Some((ws, chosen?))
}

struct Connection<'a> {
    ws: &'a mut WebSocket<TcpStream>,
    fanout: &'a Arc<Fanout>,
    outbox: &'a Arc<Outbox>,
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
            if !self.read() {
                break;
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

    /// Everything the client sent; false once it is gone.
    fn read(&mut self) -> bool {
        loop {
            match self.ws.read() {
                Ok(Message::Text(t)) => self.on_text(t.as_str()),
                Ok(_) => {}
                Err(WsError::Io(e)) if e.kind() == ErrorKind::WouldBlock => return true,
                Err(_) => return false,
            }
        }
    }

    fn on_text(&mut self, text: &str) {
        let outcome = match protocol::parse(text) {
            Ok(ClientMessage::Subscribe { subscriptions }) => subscriptions
                .iter()
                .filter_map(|s| {
                    self.fanout
                        .subscribe(self.outbox, s.id, s.channel_id)
                        .err()
                        .map(|e| e.to_string())
                })
                .collect::<Vec<_>>(),
            Ok(ClientMessage::Unsubscribe { subscription_ids }) => {
                for id in subscription_ids {
                    self.fanout.unsubscribe(self.outbox, id);
                }
                Vec::new()
            }
            Ok(ClientMessage::Other) => {
                vec!["this server only publishes: it takes subscribe and unsubscribe".to_owned()]
            }
            Err(e) => vec![format!("not a message of the protocol: {e}")],
        };
        for why in outcome {
            let _ = self.text(&protocol::status(Level::Error, &why));
        }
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
