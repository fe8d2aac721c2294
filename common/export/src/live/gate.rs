//! The server's door: every connection's accept and WebSocket handshake,
//! on one thread, blocking on none of them (one `poll(2)` over the
//! listener and the handshakes under way).
//!
//! A handshake has [`HANDSHAKE`] in all from its accept, not per read, so
//! a client that drips its request a byte at a time is cut at the same
//! deadline as one that sends nothing. At most [`MAX_HANDSHAKES`] are
//! under way at once, and when one more comes the oldest goes (crowded
//! out): a real client's handshake is done in one round trip, so
//! connections that never finish theirs cannot keep it out, however many
//! an attacker renews. A client's slot, and its thread, is taken only
//! once its handshake is done. Each connection turned away is counted by
//! why ([`TurnedAway`]).
//!
//! Not done: a limit by address. On one machine every client is
//! 127.0.0.1, the real one too, so it would shut out what it protects.

use std::cell::Cell;
use std::collections::VecDeque;
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::os::fd::AsRawFd;
use std::rc::Rc;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tungstenite::handshake::server::{Callback, ErrorResponse, Request, Response, ServerHandshake};
use tungstenite::handshake::{HandshakeError, MidHandshake};
use tungstenite::http::StatusCode;
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Error as WsError, WebSocket};

use super::fanout::{Fanout, TurnedAway};
use super::{client, protocol, MAX_CLIENTS};

/// A handshake not done this long after its accept is given up.
pub const HANDSHAKE: Duration = Duration::from_secs(2);
/// Handshakes under way at once; one more crowds out the oldest.
pub const MAX_HANDSHAKES: usize = 64;
/// The longest the door sleeps with nothing under way: how soon it sees
/// the server stop if the wake-up connection is lost.
const IDLE: Duration = Duration::from_millis(250);
/// The longest it sleeps with handshakes under way: a response the
/// socket had no room for is retried this soon (poll watches reads only).
const BUSY: Duration = Duration::from_millis(20);

/// The answer to a client's request: Foxglove's subprotocol, or a
/// refusal that names what is wrong.
struct Offer {
    chosen: Rc<Cell<Option<&'static str>>>,
    room: Rc<Cell<bool>>,
}

impl Callback for Offer {
    fn on_request(self, req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
        if !self.room.get() {
            return Err(refusal(
                StatusCode::SERVICE_UNAVAILABLE,
                format!("this server serves {MAX_CLIENTS} clients at once and has them: try again later\n"),
            ));
        }
        let offered = req
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .collect::<Vec<_>>()
            .join(",");
        let Some(p) = protocol::choose(&offered) else {
            return Err(refusal(
                StatusCode::BAD_REQUEST,
                format!(
                    "this server speaks the Foxglove WebSocket protocol: offer the subprotocol {}\n",
                    protocol::SUBPROTOCOLS[0]
                ),
            ));
        };
        self.chosen.set(Some(p));
        resp.headers_mut()
            .insert("sec-websocket-protocol", p.parse().expect("a token"));
        Ok(resp)
    }
}

fn refusal(status: StatusCode, why: String) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(why));
    *r.status_mut() = status;
    r
}

type Mid = MidHandshake<ServerHandshake<TcpStream, Offer>>;

/// A handshake under way.
struct Pending {
    mid: Mid,
    since: Instant,
    chosen: Rc<Cell<Option<&'static str>>>,
}

/// What a step of a handshake came to.
enum Step {
    Done(WebSocket<TcpStream>, &'static str),
    Again(Pending),
    Failed(fn(&mut TurnedAway)),
}

/// The door's state: the handshakes under way and the clients' threads.
struct Gate<'a> {
    fanout: &'a Arc<Fanout>,
    info: &'a str,
    config: WebSocketConfig,
    pending: VecDeque<Pending>,
    threads: Vec<JoinHandle<()>>,
    room: Rc<Cell<bool>>,
    fds: Vec<libc::pollfd>,
}

/// Accepts connections and runs their handshakes until the server stops;
/// then waits for the clients' threads.
pub(crate) fn run(
    listener: &TcpListener,
    fanout: &Arc<Fanout>,
    info: &str,
    config: WebSocketConfig,
) {
    let mut gate = Gate {
        fanout,
        info,
        config,
        pending: VecDeque::with_capacity(MAX_HANDSHAKES + 1),
        threads: Vec::with_capacity(MAX_CLIENTS),
        room: Rc::new(Cell::new(true)),
        fds: Vec::with_capacity(MAX_HANDSHAKES + 1),
    };
    while !fanout.stop_requested() {
        gate.wait(listener);
        if fanout.stop_requested() {
            // Woken by the server's own connection: not one to count.
            break;
        }
        gate.threads.retain(|t| !t.is_finished());
        gate.room.set(gate.threads.len() < MAX_CLIENTS);
        gate.step_ready();
        gate.expire();
        gate.accept(listener);
    }
    drop(gate.pending);
    for t in gate.threads {
        let _ = t.join();
    }
}

impl Gate<'_> {
    /// Until the listener or a handshake has something to read, the next
    /// deadline, or a turn's longest sleep.
    fn wait(&mut self, listener: &TcpListener) {
        let fd = |fd| libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        self.fds.clear();
        self.fds.push(fd(listener.as_raw_fd()));
        self.fds.extend(
            self.pending
                .iter()
                .map(|p| fd(p.mid.get_ref().get_ref().as_raw_fd())),
        );
        let sleep = self.pending.front().map_or(IDLE, |p| {
            BUSY.min((p.since + HANDSHAKE).saturating_duration_since(Instant::now()))
        });
        let ms = libc::c_int::try_from(sleep.as_millis()).unwrap_or(libc::c_int::MAX);
        // SAFETY: `fds` is a live, initialised array of `fds.len()` pollfds.
        unsafe { libc::poll(self.fds.as_mut_ptr(), self.fds.len() as libc::nfds_t, ms) };
    }

    /// One step of each handshake whose socket has something to read.
    fn step_ready(&mut self) {
        // `fds[i + 1]` is `pending[i]`'s, as `wait` laid them out.
        let pending = std::mem::take(&mut self.pending);
        for (i, p) in pending.into_iter().enumerate() {
            if self.fds.get(i + 1).is_some_and(|f| f.revents != 0) {
                self.settle(step(p.mid.handshake(), p.since, p.chosen));
            } else {
                self.pending.push_back(p);
            }
        }
    }

    /// Handshakes past their deadline, given up (the oldest are first).
    fn expire(&mut self) {
        while self
            .pending
            .front()
            .is_some_and(|p| p.since.elapsed() >= HANDSHAKE)
        {
            self.pending.pop_front();
            self.fanout.turn_away(|t| t.late += 1);
        }
    }

    /// Every connection waiting on the listener, each handshake begun.
    fn accept(&mut self, listener: &TcpListener) {
        loop {
            let stream = match listener.accept() {
                Ok((s, _)) => s,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                // A connection reset before its accept, or no fd left: the
                // next turn tries again.
                Err(_) => return,
            };
            if self.fanout.stop_requested() {
                // The server's own wake-up (made after it asked to stop).
                return;
            }
            if stream.set_nonblocking(true).is_err() || stream.set_nodelay(true).is_err() {
                self.fanout.turn_away(|t| t.abandoned += 1);
                continue;
            }
            let chosen = Rc::new(Cell::new(None));
            let offer = Offer {
                chosen: chosen.clone(),
                room: self.room.clone(),
            };
            let begun = tungstenite::accept_hdr_with_config(stream, offer, Some(self.config));
            self.settle(step(begun, Instant::now(), chosen));
            if self.pending.len() > MAX_HANDSHAKES {
                self.pending.pop_front();
                self.fanout.turn_away(|t| t.crowded_out += 1);
            }
        }
    }

    fn settle(&mut self, step: Step) {
        match step {
            Step::Again(p) => self.pending.push_back(p),
            Step::Failed(count) => self.fanout.turn_away(count),
            Step::Done(ws, subprotocol) => self.admit(ws, subprotocol),
        }
    }

    /// A client whose handshake is done, on its own thread.
    fn admit(&mut self, ws: WebSocket<TcpStream>, subprotocol: &'static str) {
        self.threads.retain(|t| !t.is_finished());
        if self.threads.len() >= MAX_CLIENTS {
            // More handshakes ended this turn than there was room for.
            self.fanout.turn_away(|t| t.full += 1);
            return;
        }
        let (f, info) = (self.fanout.clone(), self.info.to_owned());
        match std::thread::Builder::new()
            .name("foxglove-client".into())
            .spawn(move || client::serve(ws, subprotocol, &f, &info))
        {
            Ok(t) => self.threads.push(t),
            Err(_) => self.fanout.turn_away(|t| t.full += 1),
        }
        self.room.set(self.threads.len() < MAX_CLIENTS);
    }
}

/// A handshake's step, sorted.
fn step(
    r: Result<WebSocket<TcpStream>, HandshakeError<ServerHandshake<TcpStream, Offer>>>,
    since: Instant,
    chosen: Rc<Cell<Option<&'static str>>>,
) -> Step {
    match r {
        Ok(ws) => match chosen.get() {
            Some(p) => Step::Done(ws, p),
            None => Step::Failed(|t| t.malformed += 1),
        },
        Err(HandshakeError::Interrupted(mid)) => Step::Again(Pending { mid, since, chosen }),
        Err(HandshakeError::Failure(e)) => Step::Failed(why_failed(&e)),
    }
}

fn why_failed(e: &WsError) -> fn(&mut TurnedAway) {
    match e {
        WsError::Http(resp) if resp.status() == StatusCode::SERVICE_UNAVAILABLE => |t| t.full += 1,
        WsError::Http(_) => |t| t.not_foxglove += 1,
        WsError::Io(_)
        | WsError::Protocol(tungstenite::error::ProtocolError::HandshakeIncomplete) => {
            |t| t.abandoned += 1
        }
        _ => |t| t.malformed += 1,
    }
}
