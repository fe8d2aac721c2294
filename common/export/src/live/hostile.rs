//! Hostile clients of a live server, one function an attack: what the
//! server must outlast while it serves real clients (the tests play them
//! against a server of their own process, `bench hostile` against a
//! running `bench foxglove`). Each says what it did and what the server
//! did to it ([`Outcome`]); none of them is a client a viewer would be.
//!
//! ```no_run
//! use std::time::Duration;
//! use flexjoint_export::live::hostile;
//!
//! let addr = "127.0.0.1:8765".parse()?;
//! let o = hostile::silent(addr, 64, Duration::from_secs(5))?;
//! println!("{} connections, {} closed by the server", o.connections, o.closed_by_server);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::{self, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

use super::protocol;

/// The attacks, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Attack {
    /// Connections that never send a byte, renewed as the server closes them.
    Silent,
    /// A handshake sent a byte at a time.
    Drip,
    /// A 60 MiB message in 4 MiB frames.
    Oversized,
    /// Subscribe after subscribe.
    Subscribes,
    /// Text that is not of the protocol.
    Garbage,
    /// Connections opened and closed as fast as a rate allows, every
    /// other one after a whole handshake.
    Storm,
}

/// What an attack did, and what the server did to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    pub attack: Attack,
    /// TCP connections it opened.
    pub connections: u64,
    /// Of them, those the server closed before the attack let go.
    pub closed_by_server: u64,
    /// The longest the server kept one of them before it closed it (ms).
    pub longest_held_ms: f64,
    /// Bytes it sent (frames' payloads and requests).
    pub bytes_sent: u64,
    /// WebSocket messages it sent whole.
    pub messages: u64,
    /// The reason of the server's close frame, if one came.
    pub close_reason: Option<String>,
}

impl Outcome {
    fn new(attack: Attack) -> Self {
        Self {
            attack,
            connections: 0,
            closed_by_server: 0,
            longest_held_ms: 0.0,
            bytes_sent: 0,
            messages: 0,
            close_reason: None,
        }
    }

    fn closed(&mut self, opened: Instant) {
        self.closed_by_server += 1;
        self.longest_held_ms = self
            .longest_held_ms
            .max(opened.elapsed().as_secs_f64() * 1e3);
    }
}

/// Whether the server closed `s` (end of stream or reset); what it sent
/// before is read and dropped.
fn closed_by_peer(s: &mut TcpStream) -> bool {
    let mut buf = [0u8; 512];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e) if e.kind() == ErrorKind::WouldBlock => return false,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(_) => return true,
        }
    }
}

/// `n` connections that never send a byte, each renewed as soon as the
/// server closes it, for `duration`.
pub fn silent(addr: SocketAddr, n: usize, duration: Duration) -> io::Result<Outcome> {
    let mut o = Outcome::new(Attack::Silent);
    let open = |o: &mut Outcome| -> io::Result<(TcpStream, Instant)> {
        let s = TcpStream::connect(addr)?;
        s.set_nonblocking(true)?;
        o.connections += 1;
        Ok((s, Instant::now()))
    };
    let mut held = (0..n)
        .map(|_| open(&mut o))
        .collect::<io::Result<Vec<_>>>()?;
    let end = Instant::now() + duration;
    while Instant::now() < end {
        for c in &mut held {
            if closed_by_peer(&mut c.0) {
                o.closed(c.1);
                *c = open(&mut o)?;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(o)
}

/// A WebSocket request offering Foxglove's subprotocol, as bytes.
fn request_bytes(addr: SocketAddr) -> Vec<u8> {
    format!(
        "GET / HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\
         Sec-WebSocket-Protocol: {}\r\n\r\n",
        protocol::SUBPROTOCOLS[0]
    )
    .into_bytes()
}

/// Handshakes sent a byte every `every`, one connection after another
/// (the next once the server closed the last), for `duration`.
pub fn drip(addr: SocketAddr, every: Duration, duration: Duration) -> io::Result<Outcome> {
    let mut o = Outcome::new(Attack::Drip);
    let req = request_bytes(addr);
    let end = Instant::now() + duration;
    while Instant::now() < end {
        let mut s = TcpStream::connect(addr)?;
        s.set_nonblocking(true)?;
        o.connections += 1;
        let opened = Instant::now();
        let mut cut = false;
        for b in &req {
            if Instant::now() >= end {
                break;
            }
            if closed_by_peer(&mut s) || s.write_all(std::slice::from_ref(b)).is_err() {
                cut = true;
                break;
            }
            o.bytes_sent += 1;
            std::thread::sleep(every);
        }
        if cut {
            o.closed(opened);
        } else {
            // The whole request went: the handshake was done, slowly.
            return Ok(o);
        }
    }
    Ok(o)
}

/// A client of the server with Foxglove's subprotocol, on a blocking
/// socket whose reads and writes give up after `timeout`.
pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<WebSocket<TcpStream>, String> {
    let stream = TcpStream::connect_timeout(&addr, timeout).map_err(|e| format!("connect: {e}"))?;
    stream
        .set_read_timeout(Some(timeout))
        .and_then(|()| stream.set_write_timeout(Some(timeout)))
        .and_then(|()| stream.set_nodelay(true))
        .map_err(|e| format!("socket: {e}"))?;
    connect_on(stream, addr).map_err(|e| format!("handshake: {e}"))
}

/// How long a new client takes to be answered: its handshake and the
/// server's `serverInfo`; or why it was not.
pub fn probe(addr: SocketAddr, timeout: Duration) -> Result<Duration, String> {
    let t = Instant::now();
    let mut ws = connect(addr, timeout)?;
    loop {
        match ws.read().map_err(|e| format!("serverInfo: {e}"))? {
            Message::Text(m) if m.as_str().contains("\"serverInfo\"") => {
                let _ = ws.close(None);
                return Ok(t.elapsed());
            }
            _ if t.elapsed() > timeout => return Err("no serverInfo".into()),
            _ => {}
        }
    }
}

/// The server's close frame's reason, if it sends one within a second.
fn close_reason(ws: &mut WebSocket<TcpStream>) -> Option<String> {
    let _ = ws.get_ref().set_read_timeout(Some(Duration::from_secs(1)));
    loop {
        match ws.read() {
            Ok(Message::Close(f)) => return f.map(|f| f.reason.to_string()),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
}

/// One message of `total` bytes sent as binary frames of `frame` bytes
/// each (written raw, masked with a zero key), as far as the server lets it.
pub fn oversized(addr: SocketAddr, total: usize, frame: usize) -> Result<Outcome, String> {
    let mut o = Outcome::new(Attack::Oversized);
    let mut ws = connect(addr, Duration::from_secs(2))?;
    o.connections = 1;
    let opened = Instant::now();
    let chunk = vec![0u8; 64 << 10];
    let mut sent = 0usize;
    let mut cut = false;
    'frames: while sent < total {
        let len = frame.min(total - sent);
        let fin = if sent + len == total { 0x80 } else { 0 };
        let opcode = if sent == 0 { 0x2 } else { 0x0 };
        let mut head = vec![fin | opcode, 0x80 | 127];
        head.extend_from_slice(&(len as u64).to_be_bytes());
        head.extend_from_slice(&[0; 4]);
        if ws.get_mut().write_all(&head).is_err() {
            cut = true;
            break;
        }
        let mut left = len;
        while left > 0 {
            let n = left.min(chunk.len());
            if ws.get_mut().write_all(&chunk[..n]).is_err() {
                cut = true;
                break 'frames;
            }
            left -= n;
            sent += n;
            o.bytes_sent += n as u64;
        }
    }
    if !cut {
        o.messages = 1;
    }
    o.close_reason = close_reason(&mut ws);
    if cut || o.close_reason.is_some() {
        o.closed(opened);
    }
    Ok(o)
}

/// Sends `messages` text messages made by `make` (the first advertised
/// channel's id its argument), as far as the server lets it.
fn messages(
    attack: Attack,
    addr: SocketAddr,
    n: u64,
    make: impl Fn(u64, u64) -> String,
) -> Result<Outcome, String> {
    let mut o = Outcome::new(attack);
    let mut ws = connect(addr, Duration::from_secs(2))?;
    o.connections = 1;
    let opened = Instant::now();
    let mut channel = 0;
    while channel == 0 {
        let Message::Text(t) = ws.read().map_err(|e| format!("advertise: {e}"))? else {
            continue;
        };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).map_err(|e| e.to_string())?;
        if v["op"] == "advertise" {
            channel = v["channels"][0]["id"].as_u64().unwrap_or(1);
        }
    }
    let mut cut = false;
    for i in 0..n {
        let m = make(i, channel);
        let len = m.len() as u64;
        if ws.send(Message::Text(m.into())).is_err() {
            cut = true;
            break;
        }
        o.messages += 1;
        o.bytes_sent += len;
    }
    o.close_reason = close_reason(&mut ws);
    if cut || o.close_reason.is_some() {
        o.closed(opened);
    }
    Ok(o)
}

/// `n` subscribe messages, each a new subscription id of one channel.
pub fn subscribes(addr: SocketAddr, n: u64) -> Result<Outcome, String> {
    messages(Attack::Subscribes, addr, n, |i, ch| {
        format!(r#"{{"op":"subscribe","subscriptions":[{{"id":{i},"channelId":{ch}}}]}}"#)
    })
}

/// `n` text messages that are not JSON.
pub fn garbage(addr: SocketAddr, n: u64) -> Result<Outcome, String> {
    messages(Attack::Garbage, addr, n, |i, _| format!("{{not json {i}"))
}

/// Connections opened and closed at up to `rate` a second for
/// `duration`, every other one after its whole handshake.
pub fn storm(addr: SocketAddr, rate: f64, duration: Duration) -> io::Result<Outcome> {
    let mut o = Outcome::new(Attack::Storm);
    let start = Instant::now();
    while start.elapsed() < duration {
        let s = TcpStream::connect(addr)?;
        o.connections += 1;
        if o.connections.is_multiple_of(2) {
            let _ = s.set_read_timeout(Some(Duration::from_secs(1)));
            if let Ok(mut ws) = connect_on(s, addr) {
                o.messages += 1;
                let _ = ws.close(None);
                let _ = ws.flush();
            }
        }
        let due = start + Duration::from_secs_f64(o.connections as f64 / rate);
        std::thread::sleep(due.saturating_duration_since(Instant::now()));
    }
    Ok(o)
}

fn connect_on(stream: TcpStream, addr: SocketAddr) -> Result<WebSocket<TcpStream>, String> {
    let mut req = format!("ws://{addr}")
        .into_client_request()
        .map_err(|e| e.to_string())?;
    req.headers_mut().insert(
        "sec-websocket-protocol",
        protocol::SUBPROTOCOLS[0].parse().expect("a token"),
    );
    tungstenite::client(req, stream)
        .map(|(ws, _)| ws)
        .map_err(|e| e.to_string())
}

impl Attack {
    pub const ALL: [Attack; 6] = [
        Attack::Silent,
        Attack::Drip,
        Attack::Oversized,
        Attack::Subscribes,
        Attack::Garbage,
        Attack::Storm,
    ];

    /// Its name, as `bench hostile --attack` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Attack::Silent => "silent",
            Attack::Drip => "drip",
            Attack::Oversized => "oversized",
            Attack::Subscribes => "subscribes",
            Attack::Garbage => "garbage",
            Attack::Storm => "storm",
        }
    }

    /// The attack with the figures of issue 40's tests: 64 silent
    /// connections, a byte each 100 ms, 60 MiB in 4 MiB frames, 10 000
    /// subscribes, 100 garbage messages, 1 000 connections a second; the
    /// ones that last, for `duration`.
    pub fn run(self, addr: SocketAddr, duration: Duration) -> Result<Outcome, String> {
        let io = |e: io::Error| format!("{}: {e}", self.name());
        match self {
            Attack::Silent => silent(addr, super::MAX_HANDSHAKES, duration).map_err(io),
            Attack::Drip => drip(addr, Duration::from_millis(100), duration).map_err(io),
            Attack::Oversized => oversized(addr, 60 << 20, 4 << 20),
            Attack::Subscribes => subscribes(addr, 10_000),
            Attack::Garbage => garbage(addr, 100),
            Attack::Storm => storm(addr, 1000.0, duration).map_err(io),
        }
    }
}
