//! The server against a WebSocket client of its own process (tungstenite's):
//! the handshake, the channels it advertises, a subscription's frames, and
//! a client that never reads, whose losses are counted while a reading
//! client gets every message.

use std::net::TcpStream;
use std::os::fd::FromRawFd;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use flexjoint_recording::row::parts;
use flexjoint_recording::{Meta, Row};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

use super::*;

fn row(seq: u64) -> Row {
    let mut r = Row::new(seq);
    r.parts = parts::SAMPLE | parts::STATE | parts::TORQUE | parts::ANSWERED | parts::PLANT_WAKE;
    r.t_sample_ns = 1_000_000 * (seq + 1) + 20_000;
    r.wake_ns = 20_000;
    r.recv_ns = 3_000;
    r.compute_ns = 1_000;
    r.torque_ns = 6_000;
    r.x[0] = seq as f64 * 1e-3;
    r
}

fn server(backlog: usize) -> LiveServer {
    let meta = Meta::new("live test", "flexjoint-live-test", 1000.0);
    LiveServer::start("127.0.0.1", 0, backlog, &meta, Facts::of(&meta, None)).unwrap()
}

/// A TCP connection whose receive buffer is as small as Linux allows, so
/// that a client that stops reading stops the server's socket soon.
fn small_window(port: u16) -> TcpStream {
    // SAFETY: a fresh socket, owned by the TcpStream made of it.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_STREAM | libc::SOCK_CLOEXEC, 0);
        assert!(fd >= 0, "socket: {}", std::io::Error::last_os_error());
        let size: libc::c_int = 4096;
        let r = libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_RCVBUF,
            std::ptr::from_ref(&size).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        );
        assert_eq!(r, 0, "SO_RCVBUF: {}", std::io::Error::last_os_error());
        let addr = libc::sockaddr_in {
            sin_family: libc::AF_INET as libc::sa_family_t,
            sin_port: port.to_be(),
            sin_addr: libc::in_addr {
                s_addr: u32::from(Ipv4Addr::LOCALHOST).to_be(),
            },
            sin_zero: [0; 8],
        };
        let r = libc::connect(
            fd,
            std::ptr::from_ref(&addr).cast(),
            std::mem::size_of::<libc::sockaddr_in>() as libc::socklen_t,
        );
        assert_eq!(r, 0, "connect: {}", std::io::Error::last_os_error());
        TcpStream::from_raw_fd(fd)
    }
}

fn connect(stream: TcpStream, port: u16, offer: &str) -> WebSocket<TcpStream> {
    let mut req = format!("ws://127.0.0.1:{port}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("sec-websocket-protocol", offer.parse().unwrap());
    let (ws, resp) = tungstenite::client(req, stream).unwrap();
    assert_eq!(
        resp.headers()["sec-websocket-protocol"],
        "foxglove.websocket.v1"
    );
    ws
}

fn text(ws: &mut WebSocket<TcpStream>) -> serde_json::Value {
    loop {
        if let Message::Text(t) = ws.read().unwrap() {
            return serde_json::from_str(t.as_str()).unwrap();
        }
    }
}

/// serverInfo, then advertise: the channel ids by topic.
fn channels(ws: &mut WebSocket<TcpStream>) -> Vec<(String, u64)> {
    let info = text(ws);
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["name"], "flexjoint flexjoint-live-test");
    let ads = text(ws);
    assert_eq!(ads["op"], "advertise");
    ads["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            let schema: serde_json::Value =
                serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
            assert!(schema["properties"]["seq"].is_object(), "{schema}");
            (
                c["topic"].as_str().unwrap().to_owned(),
                c["id"].as_u64().unwrap(),
            )
        })
        .collect()
}

fn subscribe(ws: &mut WebSocket<TcpStream>, subs: &[(u32, u64)]) {
    let subs: Vec<_> = subs
        .iter()
        .map(|(id, ch)| serde_json::json!({"id": id, "channelId": ch}))
        .collect();
    let m = serde_json::json!({"op": "subscribe", "subscriptions": subs});
    ws.send(Message::Text(m.to_string().into())).unwrap();
}

#[test]
fn a_client_without_foxglove_s_subprotocol_is_refused_by_name() {
    let s = server(16);
    let mut req = format!("ws://127.0.0.1:{}", s.port())
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("sec-websocket-protocol", "chat".parse().unwrap());
    match tungstenite::connect(req) {
        Err(tungstenite::Error::Http(resp)) => {
            assert_eq!(resp.status(), 400);
            let body = String::from_utf8(resp.body().clone().unwrap()).unwrap();
            assert!(body.contains("foxglove.websocket.v1"), "{body}");
        }
        other => panic!("not refused: {other:?}"),
    }
    let served = s.stop();
    let t = served.turned_away;
    assert_eq!(
        (t.not_foxglove, t.total(), served.clients.len()),
        (1, 1, 0),
        "{t:?}"
    );
}

#[test]
fn a_subscription_gets_its_channels_messages_in_order_with_their_log_times() {
    let mut s = server(4096);
    let port = s.port();
    let mut ws = connect(
        TcpStream::connect(("127.0.0.1", port)).unwrap(),
        port,
        "foxglove.sdk.v1, foxglove.websocket.v1",
    );
    let chans = channels(&mut ws);
    let topics: Vec<&str> = chans.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(topics, crate::topics::ALL);
    let plant_state = chans
        .iter()
        .find(|c| c.0 == crate::topics::PLANT_STATE)
        .unwrap()
        .1;
    subscribe(&mut ws, &[(9, plant_state), (10, 4242)]);
    let refusal = text(&mut ws);
    assert_eq!(refusal["op"], "status");
    assert!(
        refusal["message"]
            .as_str()
            .unwrap()
            .contains("no channel 4242"),
        "{refusal}"
    );
    while s.clients() == 0 {
        std::thread::sleep(Duration::from_millis(5));
    }
    // The subscription reaches the server thread before the rows do.
    std::thread::sleep(Duration::from_millis(100));
    for seq in 0..300 {
        s.row(&row(seq));
    }
    s.end_batch();
    let mut last = 0;
    for seq in 0..300u64 {
        let Message::Binary(f) = ws.read().unwrap() else {
            panic!("not a frame")
        };
        assert_eq!(f[0], protocol::MESSAGE_DATA);
        assert_eq!(u32::from_le_bytes(f[1..5].try_into().unwrap()), 9);
        let t = u64::from_le_bytes(f[5..13].try_into().unwrap());
        assert!(t >= last, "log time went back");
        last = t;
        let m: serde_json::Value = serde_json::from_slice(&f[13..]).unwrap();
        assert_eq!(m["seq"], seq);
        assert_eq!(m["q1"], seq as f64 * 1e-3);
    }
    drop(ws);
    let served = s.stop();
    assert_eq!(served.counts.plant_state, 300);
    let c = &served.clients[0];
    assert_eq!(c.subprotocol, "foxglove.websocket.v1");
    assert_eq!((c.offered, c.sent, c.dropped, c.unsent), (300, 300, 0, 0));
}

#[test]
fn a_client_that_never_reads_loses_what_it_cannot_take_counted_and_slows_no_other() {
    let mut s = server(256);
    let port = s.port();
    let mut stuck = connect(small_window(port), port, "foxglove.websocket.v1");
    let all: Vec<(u32, u64)> = channels(&mut stuck)
        .iter()
        .zip(1..)
        .map(|(c, i)| (i, c.1))
        .collect();
    subscribe(&mut stuck, &all);
    let mut reader = connect(
        TcpStream::connect(("127.0.0.1", port)).unwrap(),
        port,
        "foxglove.websocket.v1",
    );
    let plant_state = channels(&mut reader)
        .iter()
        .find(|c| c.0 == crate::topics::PLANT_STATE)
        .unwrap()
        .1;
    subscribe(&mut reader, &[(1, plant_state)]);
    std::thread::sleep(Duration::from_millis(100));
    let got = Arc::new(AtomicU64::new(0));
    let counter = got.clone();
    let reading = std::thread::spawn(move || {
        let mut seqs = Vec::new();
        while let Ok(m) = reader.read() {
            if let Message::Binary(f) = m {
                let m: serde_json::Value = serde_json::from_slice(&f[13..]).unwrap();
                seqs.push(m["seq"].as_u64().unwrap());
                counter.fetch_add(1, Ordering::Release);
            }
        }
        seqs
    });
    // In steps the reader keeps up with, until the stuck client's socket
    // and outbox are full and its losses begin (well within 40 MB of JSON).
    let mut seq = 0u64;
    let started = Instant::now();
    loop {
        // A step is smaller than an outbox: a loss is a full socket's.
        for _ in 0..20 {
            s.row(&row(seq));
            seq += 1;
        }
        s.end_batch();
        while got.load(Ordering::Acquire) < seq {
            assert!(
                started.elapsed() < Duration::from_secs(60),
                "the reader was held up at {seq}"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
        let stuck_dropped = s.clients_now().iter().any(|c| c.dropped > 0);
        if stuck_dropped || seq >= 20_000 {
            break;
        }
    }
    let served = s.stop();
    let seqs = reading.join().unwrap();
    assert_eq!(
        seqs,
        (0..seq).collect::<Vec<_>>(),
        "the reader lost or reordered"
    );
    drop(stuck);
    let by = |addr_of: &dyn Fn(&ClientServed) -> bool| {
        served.clients.iter().find(|c| addr_of(c)).unwrap().clone()
    };
    let r = by(&|c| c.offered == seq);
    assert_eq!((r.sent, r.dropped, r.unsent), (seq, 0, 0));
    let n = &served.counts;
    let all = n.sensor + n.torque + n.plant_state + n.telemetry + n.incidents;
    let st = by(&|c| c.offered == all);
    assert!(st.dropped > 0, "{st:?}");
    assert!(
        st.sent > 1000,
        "{st:?}: its socket took frames before it was full"
    );
    assert_eq!(st.offered, st.sent + st.dropped + st.unsent, "{st:?}");
    assert!(
        st.unsent <= 2 * 256 + 1,
        "{st:?}: at most its outbox, a batch and a frame"
    );
}
