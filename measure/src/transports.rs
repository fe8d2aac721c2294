//! The round trips of `bench transports`: the loop's sensor/torque payloads
//! ping-ponged between two pinned processes over each transport, beside
//! the physical floor (two atomics on a shared cache line).

use std::io::{Read, Write};
use std::os::unix::net::{UnixDatagram, UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use common::channel::{self, Ipc, Node, ReqRespFactory};
use common::cli::CoreArg;
use common::msg::{SensorSample, TorqueSample};
use common::rt;
use common::stats::LatencyHistogram;
use common::wait::WaitStrategy;

use crate::{echo_binary, MeasureError};

/// Bytes of a sensor sample and of a torque sample on the wire.
const PING: usize = 40;
const PONG: usize = 48;
/// Sequence number that ends an echo.
const END: u64 = u64::MAX;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// Two atomics on separate cache lines of an mmap'd /dev/shm file, spinning.
    Floor,
    /// iceoryx2 publish-subscribe, spinning (the loop's transport).
    Iceoryx2,
    /// iceoryx2 publish-subscribe woken by iceoryx2 events (listener), blocking.
    Iceoryx2Event,
    /// iceoryx2 request-response, spinning.
    Iceoryx2Rr,
    /// Unix datagram sockets, blocking.
    UdsDgram,
    /// Unix datagram sockets, non-blocking, spinning.
    UdsDgramSpin,
    /// Unix stream socket, blocking.
    UdsStream,
    /// UDP on 127.0.0.1, blocking.
    Udp,
    /// UDP on 127.0.0.1, non-blocking, spinning.
    UdpSpin,
    /// A pair of named pipes, blocking.
    Pipe,
    /// iceoryx2 publish-subscribe, spinning, one round trip per period of
    /// the loop's rate (caches and branch predictors go cold in between, as
    /// in the loop).
    Iceoryx2Paced,
    /// The full closed loop (`bench pair`, spin wait): plant-proc and
    /// controller-proc with the observer-controller in between.
    Loop,
}

impl Transport {
    pub const ALL: [Transport; 12] = [
        Transport::Floor,
        Transport::Iceoryx2,
        Transport::Iceoryx2Event,
        Transport::Iceoryx2Rr,
        Transport::UdsDgram,
        Transport::UdsDgramSpin,
        Transport::UdsStream,
        Transport::Udp,
        Transport::UdpSpin,
        Transport::Pipe,
        Transport::Iceoryx2Paced,
        Transport::Loop,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Transport::Floor => "shm-floor",
            Transport::Iceoryx2 => "iceoryx2-pubsub",
            Transport::Iceoryx2Event => "iceoryx2-event",
            Transport::Iceoryx2Rr => "iceoryx2-reqresp",
            Transport::UdsDgram => "uds-dgram",
            Transport::UdsDgramSpin => "uds-dgram-spin",
            Transport::UdsStream => "uds-stream",
            Transport::Udp => "udp",
            Transport::UdpSpin => "udp-spin",
            Transport::Pipe => "pipe",
            Transport::Iceoryx2Paced => "iceoryx2-paced",
            Transport::Loop => "closed-loop",
        }
    }

    fn spins(self) -> bool {
        matches!(self, Transport::UdsDgramSpin | Transport::UdpSpin)
    }
}

/// One turn of a transport: `warmup` unrecorded and `trips` recorded round
/// trips, the pinging side on `ping_core`, the echo on `echo_core`.
pub struct Turn {
    pub warmup: u64,
    pub trips: u64,
    pub ping_core: CoreArg,
    pub echo_core: CoreArg,
    /// The loop's period, for the paced iceoryx2 ping-pong.
    pub loop_period_ns: u64,
}

/// A failed step, in the words of whatever failed.
fn io(what: &'static str, e: impl std::fmt::Display) -> MeasureError {
    MeasureError::Step {
        what,
        why: e.to_string(),
    }
}

fn seq_of(buf: &[u8]) -> u64 {
    u64::from_le_bytes(buf[..8].try_into().expect("8 bytes"))
}

/// The mmap'd floor: ping at offset 0, pong at offset 64 (own cache lines).
struct Floor {
    base: *mut u8,
}

// SAFETY: the mapping lives as long as the Floor and is only accessed through atomics.
unsafe impl Sync for Floor {}
unsafe impl Send for Floor {}

impl Floor {
    fn open(path: &Path, create: bool) -> Result<Self, MeasureError> {
        let f = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(create)
            .truncate(false)
            .open(path)
            .map_err(|e| io("floor file", e))?;
        f.set_len(4096).map_err(|e| io("floor file", e))?;
        use std::os::fd::AsRawFd;
        // SAFETY: mapping 4096 bytes of a file we own, shared between processes.
        let base = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                4096,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                f.as_raw_fd(),
                0,
            )
        };
        if base == libc::MAP_FAILED {
            return Err(io("mmap", std::io::Error::last_os_error()));
        }
        Ok(Self {
            base: base as *mut u8,
        })
    }
    fn slot(&self, off: usize) -> &AtomicU64 {
        // SAFETY: 8-byte aligned offsets inside the live mapping.
        unsafe { &*(self.base.add(off) as *const AtomicU64) }
    }
}

/// One side of a byte transport.
enum Side {
    Dgram(UnixDatagram),
    Stream(UnixStream),
    Udp(std::net::UdpSocket),
    Pipe(std::fs::File, std::fs::File),
}

impl Side {
    fn send(&mut self, buf: &[u8]) -> std::io::Result<()> {
        match self {
            Side::Dgram(s) => s.send(buf).map(drop),
            Side::Stream(s) => s.write_all(buf),
            Side::Udp(s) => s.send(buf).map(drop),
            Side::Pipe(_, w) => w.write_all(buf),
        }
    }
    /// Reads one message; spins on WouldBlock for non-blocking sockets.
    fn recv(&mut self, buf: &mut [u8]) -> std::io::Result<()> {
        loop {
            let r = match self {
                Side::Dgram(s) => s.recv(buf).map(drop),
                Side::Stream(s) => s.read_exact(buf),
                Side::Udp(s) => s.recv(buf).map(drop),
                Side::Pipe(r, _) => r.read_exact(buf),
            };
            match r {
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::hint::spin_loop(),
                other => return other,
            }
        }
    }
}

fn wait_for(path: &Path) -> Result<(), MeasureError> {
    for _ in 0..5000 {
        if path.exists() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err(MeasureError::NoPeer {
        peer: "echo (its socket or file)",
        within_s: 5,
    })
}

/// A datagram socket bound to `dir/mine`, connected to `dir/theirs` once
/// the other side (`what` of the two) has bound it.
fn dgram(
    dir: &Path,
    mine: &str,
    theirs: &str,
    spins: bool,
    what: &'static str,
) -> Result<Side, MeasureError> {
    let e = |x| io(what, x);
    let s = UnixDatagram::bind(dir.join(mine)).map_err(e)?;
    wait_for(&dir.join(theirs))?;
    s.connect(dir.join(theirs)).map_err(e)?;
    s.set_nonblocking(spins).map_err(e)?;
    Ok(Side::Dgram(s))
}

/// The echo's end of `t` (the echo creates what needs creating first).
fn echo_side(t: Transport, dir: &Path) -> Result<Side, MeasureError> {
    let e = |x| io("echo", x);
    Ok(match t {
        Transport::UdsDgram | Transport::UdsDgramSpin => {
            dgram(dir, "echo.sock", "ping.sock", t.spins(), "echo")?
        }
        Transport::UdsStream => {
            // The path appears at bind(2), before listen(2): a ping that
            // connects in between is refused. Bound and listening under
            // another name, the socket is renamed to the one ping waits for.
            let tmp = dir.join("stream.sock.tmp");
            let l = UnixListener::bind(&tmp).map_err(e)?;
            std::fs::rename(&tmp, dir.join("stream.sock")).map_err(e)?;
            let (s, _) = l.accept().map_err(e)?;
            Side::Stream(s)
        }
        Transport::Udp | Transport::UdpSpin => {
            let s = std::net::UdpSocket::bind("127.0.0.1:0").map_err(e)?;
            let port = s.local_addr().map_err(e)?.port();
            let tmp = dir.join("udp.port.tmp");
            std::fs::write(&tmp, port.to_string()).map_err(e)?;
            std::fs::rename(&tmp, dir.join("udp.port")).map_err(e)?;
            let mut first = [0u8; PING];
            let (_, from) = s.recv_from(&mut first).map_err(e)?;
            s.connect(from).map_err(e)?;
            s.send(&[0u8; PONG]).map_err(e)?;
            s.set_nonblocking(t.spins()).map_err(e)?;
            Side::Udp(s)
        }
        Transport::Pipe => {
            let r = std::fs::File::open(dir.join("ping.fifo")).map_err(e)?;
            let w = std::fs::OpenOptions::new()
                .write(true)
                .open(dir.join("pong.fifo"))
                .map_err(e)?;
            Side::Pipe(r, w)
        }
        _ => unreachable!("{} is not a byte transport", t.name()),
    })
}

/// The pinging end of `t`.
fn ping_side(t: Transport, dir: &Path) -> Result<Side, MeasureError> {
    let e = |x| io("ping", x);
    Ok(match t {
        Transport::UdsDgram | Transport::UdsDgramSpin => {
            dgram(dir, "ping.sock", "echo.sock", t.spins(), "ping")?
        }
        Transport::UdsStream => {
            wait_for(&dir.join("stream.sock"))?;
            Side::Stream(UnixStream::connect(dir.join("stream.sock")).map_err(e)?)
        }
        Transport::Udp | Transport::UdpSpin => {
            wait_for(&dir.join("udp.port"))?;
            let port: u16 = std::fs::read_to_string(dir.join("udp.port"))
                .map_err(e)?
                .trim()
                .parse()
                .map_err(|x| io("udp port", x))?;
            let s = std::net::UdpSocket::bind("127.0.0.1:0").map_err(e)?;
            s.connect(("127.0.0.1", port)).map_err(e)?;
            s.send(&[0u8; PING]).map_err(e)?;
            let mut hello = [0u8; PONG];
            s.recv(&mut hello).map_err(e)?;
            s.set_nonblocking(t.spins()).map_err(e)?;
            Side::Udp(s)
        }
        Transport::Pipe => {
            let w = std::fs::OpenOptions::new()
                .write(true)
                .open(dir.join("ping.fifo"))
                .map_err(e)?;
            let r = std::fs::File::open(dir.join("pong.fifo")).map_err(e)?;
            Side::Pipe(r, w)
        }
        _ => unreachable!("{} is not a byte transport", t.name()),
    })
}

/// The echoing process of `transport` (`flexjoint-echo transport`): answers pings until END.
pub fn echo(transport: Transport, dir: &Path, core: CoreArg) -> Result<(), MeasureError> {
    if let Some(c) = core.get() {
        rt::pin_to_core(c);
    }
    if transport == Transport::Floor {
        let f = Floor::open(&dir.join("floor"), false)?;
        let mut last = 0;
        loop {
            let s = f.slot(0).load(Ordering::Acquire);
            if s != last {
                f.slot(64).store(s, Ordering::Release);
                last = s;
                if s == END {
                    return Ok(());
                }
            } else {
                std::hint::spin_loop();
            }
        }
    }
    if transport == Transport::Iceoryx2Rr {
        return rr_echo(dir);
    }
    let mut side = echo_side(transport, dir)?;
    let mut ping = [0u8; PING];
    let mut pong = [0u8; PONG];
    loop {
        side.recv(&mut ping).map_err(|e| io("echo recv", e))?;
        pong[..8].copy_from_slice(&ping[..8]);
        side.send(&pong).map_err(|e| io("echo send", e))?;
        if seq_of(&ping) == END {
            return Ok(());
        }
    }
}

/// The request-response service of one turn, named after its folder.
fn rr_service(
    node: &Node<Ipc>,
    dir: &Path,
) -> Result<ReqRespFactory<Ipc, SensorSample, (), TorqueSample, ()>, MeasureError> {
    let leaf = dir.file_name().and_then(|n| n.to_str()).unwrap_or("rr");
    let name = channel::service_name(leaf, "reqresp")?;
    Ok(channel::request_response(node, &name)?)
}

fn rr_echo(dir: &Path) -> Result<(), MeasureError> {
    let node = common::channel::node("transports-rr-echo").map_err(|e| io("node", e))?;
    let service = rr_service(&node, dir)?;
    let server = service
        .server_builder()
        .create()
        .map_err(|e| io("server", format!("{e:?}")))?;
    loop {
        match server.receive() {
            Ok(Some(req)) => {
                let seq = req.seq;
                req.send_copy(TorqueSample {
                    seq,
                    ..Default::default()
                })
                .map_err(|e| io("response", format!("{e:?}")))?;
                if seq == END {
                    return Ok(());
                }
            }
            Ok(None) => std::hint::spin_loop(),
            Err(e) => return Err(io("receive", format!("{e:?}"))),
        }
    }
}

fn rr_ping(dir: &Path, p: &Turn, hist: &mut LatencyHistogram) -> Result<(), MeasureError> {
    let node = common::channel::node("transports-rr").map_err(|e| io("node", e))?;
    let service = rr_service(&node, dir)?;
    let client = service
        .client_builder()
        .create()
        .map_err(|e| io("client", format!("{e:?}")))?;
    let give_up = rt::now_ns() + 5_000_000_000;
    while channel::servers(&service) == 0 {
        if rt::now_ns() > give_up {
            return Err(MeasureError::NoPeer {
                peer: "request-response echo",
                within_s: 5,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    if let Some(c) = p.ping_core.get() {
        rt::pin_to_core(c);
    }
    for i in 1..=p.warmup + p.trips + 1 {
        let seq = if i > p.warmup + p.trips { END } else { i };
        let t0 = rt::now_ns();
        let pending = client
            .send_copy(SensorSample {
                seq,
                ..Default::default()
            })
            .map_err(|e| io("request", format!("{e:?}")))?;
        loop {
            match pending.receive() {
                Ok(Some(r)) if r.seq == seq => break,
                Ok(_) => std::hint::spin_loop(),
                Err(e) => return Err(io("response", format!("{e:?}"))),
            }
        }
        if i > p.warmup && seq != END {
            hist.record(rt::now_ns() - t0);
        }
    }
    Ok(())
}

fn spawn_echo(t: Transport, dir: &Path, core: CoreArg) -> Result<Child, MeasureError> {
    let exe = echo_binary()?;
    let name = clap::ValueEnum::to_possible_value(&t)
        .expect("named")
        .get_name()
        .to_string();
    Command::new(exe)
        .args([
            "transport",
            "--transport",
            &name,
            "--core",
            &core.to_string(),
            "--dir",
        ])
        .arg(dir)
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| io("cannot start the echo", e))
}

fn mkfifo(path: &Path) -> Result<(), MeasureError> {
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes())
        .map_err(|e| io("fifo path", e))?;
    // SAFETY: valid NUL-terminated path.
    if unsafe { libc::mkfifo(c.as_ptr(), 0o600) } != 0 {
        return Err(io("mkfifo", std::io::Error::last_os_error()));
    }
    Ok(())
}

/// One turn of `t` into `hist` (not the closed loop: that is a `bench pair` run).
pub fn turn(t: Transport, p: &Turn, hist: &mut LatencyHistogram) -> Result<(), MeasureError> {
    match t {
        Transport::Iceoryx2 | Transport::Iceoryx2Paced | Transport::Iceoryx2Event => {
            let (pace, wait) = match t {
                Transport::Iceoryx2Paced => (p.loop_period_ns, WaitStrategy::Spin),
                Transport::Iceoryx2Event => (0, WaitStrategy::Event),
                _ => (0, WaitStrategy::Spin),
            };
            let h = crate::pingpong::measure(
                "transports",
                p.ping_core,
                p.echo_core,
                p.warmup,
                p.trips,
                pace,
                wait,
            )?;
            hist.inner_add(&h);
            Ok(())
        }
        Transport::Loop => unreachable!("the closed loop is a bench pair run"),
        _ => process_turn(t, p, hist),
    }
}

/// A turn against `flexjoint-echo transport` in a process of its own.
fn process_turn(t: Transport, p: &Turn, hist: &mut LatencyHistogram) -> Result<(), MeasureError> {
    let dir = tempfile_dir()?;
    if t == Transport::Pipe {
        mkfifo(&dir.join("ping.fifo"))?;
        mkfifo(&dir.join("pong.fifo"))?;
    }
    let floor = if t == Transport::Floor {
        Some(Floor::open(&dir.join("floor"), true)?)
    } else {
        None
    };
    let mut child = spawn_echo(t, &dir, p.echo_core)?;
    let result = std::thread::scope(|s| {
        s.spawn(|| -> Result<(), MeasureError> {
            if let Some(c) = p.ping_core.get() {
                rt::pin_to_core(c);
            }
            match &floor {
                _ if t == Transport::Iceoryx2Rr => rr_ping(&dir, p, hist),
                Some(f) => {
                    ping_floor(f, p, hist);
                    Ok(())
                }
                None => ping_bytes(t, &dir, p, hist),
            }
        })
        .join()
        .unwrap_or_else(|_| Err(MeasureError::Panicked("ping")))
    });
    if result.is_err() {
        // The echo may be blocked on a peer that will never come.
        let _ = child.kill();
    }
    let status = child.wait().map_err(|e| io("echo", e))?;
    let _ = std::fs::remove_dir_all(&dir);
    result?;
    if !status.success() {
        return Err(MeasureError::EchoEnded {
            peer: format!("{} echo", t.name()),
            status,
        });
    }
    Ok(())
}

fn ping_floor(f: &Floor, p: &Turn, hist: &mut LatencyHistogram) {
    for seq in 1..=p.warmup + p.trips {
        let t0 = rt::now_ns();
        f.slot(0).store(seq, Ordering::Release);
        while f.slot(64).load(Ordering::Acquire) != seq {
            std::hint::spin_loop();
        }
        if seq > p.warmup {
            hist.record(rt::now_ns() - t0);
        }
    }
    f.slot(0).store(END, Ordering::Release);
}

fn ping_bytes(
    t: Transport,
    dir: &Path,
    p: &Turn,
    hist: &mut LatencyHistogram,
) -> Result<(), MeasureError> {
    let mut side = ping_side(t, dir)?;
    let mut ping = [0u8; PING];
    let mut pong = [0u8; PONG];
    for seq in 1..=p.warmup + p.trips + 1 {
        let seq = if seq > p.warmup + p.trips { END } else { seq };
        ping[..8].copy_from_slice(&seq.to_le_bytes());
        let t0 = rt::now_ns();
        side.send(&ping).map_err(|e| io("ping send", e))?;
        side.recv(&mut pong).map_err(|e| io("ping recv", e))?;
        if seq_of(&pong) != seq {
            return Err(MeasureError::WrongPong {
                transport: t.name(),
                got: seq_of(&pong),
                sent: seq,
            });
        }
        if seq > p.warmup && seq != END {
            hist.record(rt::now_ns() - t0);
        }
    }
    Ok(())
}

pub fn tempfile_dir() -> Result<PathBuf, MeasureError> {
    static N: AtomicU64 = AtomicU64::new(0);
    let dir = std::env::temp_dir().join(format!(
        "flexjoint-transports-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&dir).map_err(|e| io("temp dir", e))?;
    Ok(dir)
}

/// `flexjoint-echo transport`: the answering side of one transport's turn.
#[derive(Clone, Debug, clap::Args)]
pub struct EchoArgs {
    #[arg(long, value_enum)]
    pub transport: Transport,
    #[arg(long)]
    pub dir: PathBuf,
    #[arg(long, default_value = "1")]
    pub core: CoreArg,
}
