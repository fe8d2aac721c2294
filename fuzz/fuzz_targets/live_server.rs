//! The live server's door and a client's frames, over a real loopback
//! connection to a server of this process: the input's bytes are what a
//! client sends. If its first byte is odd, a valid WebSocket request
//! offering Foxglove's subprotocol goes first and the rest are frames
//! (the handshake passed, the framing and the limits reached at once);
//! if even, the rest is the request itself. The client then closes its
//! side; the server must close the connection soon (5 s: a handshake's
//! deadline is 2 s) and never panic, in any of its threads (libFuzzer's
//! hook aborts on a panic anywhere).
#![no_main]
use std::io::{ErrorKind, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpStream};
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use flexjoint_export::{Facts, LiveServer};
use flexjoint_recording::Meta;
use libfuzzer_sys::fuzz_target;

const REQUEST: &[u8] = b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n\
Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

/// One server for the whole run, held by a static (the process ends
/// with it; LeakSanitizer would take a forgotten one for a leak).
fn server() -> SocketAddr {
    static SERVER: OnceLock<Mutex<LiveServer>> = OnceLock::new();
    let s = SERVER.get_or_init(|| {
        let meta = Meta::new("fuzz", "flexjoint-fuzz", 1000.0);
        let s = LiveServer::start("127.0.0.1", 0, 64, &meta, Facts::of(&meta, None))
            .expect("a server on loopback");
        Mutex::new(s)
    });
    let port = s
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .port();
    SocketAddr::from(([127, 0, 0, 1], port))
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut s = TcpStream::connect(server()).expect("connect to the server");
    s.set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    // The server may close while this writes (a limit broken): not a defect.
    if mode & 1 == 1 {
        let _ = s.write_all(REQUEST);
    }
    let _ = s.write_all(rest);
    let _ = s.shutdown(Shutdown::Write);
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    loop {
        match s.read(&mut buf) {
            Ok(0) => return,
            Ok(_) => {}
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(_) => return,
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the server kept a connection whose client had closed for 5 s"
        );
    }
});
