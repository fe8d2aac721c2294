//! A loop process's own per-cycle stream to a file, for the recording
//! (`bench pair --record`): the cycle hands each finished row to a
//! wait-free single-producer ring ([`rtrb`], allocated and touched before
//! the first cycle), and a thread of its own, not real-time, appends the
//! rows to the file. A row that does not fit the ring is counted as
//! dropped, never waited for; the next row that fits carries the count, so
//! the reader knows where rows are missing.
//!
//! The file is a spool, read back right after the run (the merge into one
//! recording): a 24-byte header (magic `FJSPOOL\0`, then u32 version,
//! [`SpoolKind`], slot size, 0), the slots, and a 32-byte trailer (magic
//! `FJSPEND\0`, then u64 rows, dropped, dropped after the last row
//! written), all little-endian. A slot is the number of rows dropped
//! before it (u64) and what the recording keeps of the row
//! ([`SpoolRow::encode`], done by the writer thread): 120 bytes a plant
//! cycle, 160 an answer, 280 bytes a cycle in all during the run. A file
//! without the trailer was cut short (the process was killed, or the disk
//! filled).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crate::sink::{ControllerCycle, ControllerSink, Incident, PlantCycle, PlantSink};

pub const SPOOL_MAGIC: [u8; 8] = *b"FJSPOOL\0";
pub const SPOOL_END: [u8; 8] = *b"FJSPEND\0";
pub const SPOOL_VERSION: u32 = 1;
const HEADER_LEN: u64 = 24;
const TRAILER_LEN: u64 = 32;
/// How often the writer looks into the ring: the ring holds seconds of
/// rows, so a wake-up every 20 ms is plenty and costs the loop cores little.
const WRITER_POLL: Duration = Duration::from_millis(20);

/// Rows of a loop process's ring: two seconds of cycles (a disk stall of
/// that long drops nothing), at least 4096, at most 2^18 (86 MB of plant
/// rows, from 131 kHz on).
pub fn ring_rows(period_ns: u64) -> usize {
    (2_000_000_000 / period_ns.max(1)).clamp(4096, 1 << 18) as usize
}

/// Which process's rows a spool holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum SpoolKind {
    Plant = 1,
    Controller = 2,
}

impl SpoolKind {
    fn name(self) -> &'static str {
        match self {
            SpoolKind::Plant => "plant",
            SpoolKind::Controller => "controller",
        }
    }
}

/// A row type a spool can carry: what of it a recording keeps, as bytes.
pub trait SpoolRow: Copy + Default + Send + 'static {
    const KIND: SpoolKind;
    /// Bytes of [`SpoolRow::encode`].
    const SIZE: usize;
    fn seq(&self) -> u64;
    /// What the recording keeps of the row, little-endian, into `out` (SIZE bytes).
    fn encode(&self, out: &mut Le<'_>);
    /// The row back from [`SpoolRow::encode`] (what it does not keep is zero).
    fn decode(b: &mut LeRead<'_>) -> Self;
}

/// A little-endian writer over fixed bytes: a slot, a header, a trailer.
/// The one encoder of this crate's spools and of `.fjr` recordings.
pub struct Le<'a> {
    b: &'a mut [u8],
    at: usize,
}

impl<'a> Le<'a> {
    pub fn new(b: &'a mut [u8]) -> Self {
        Self { b, at: 0 }
    }
    /// Bytes as they are (a magic).
    pub fn bytes(&mut self, bytes: &[u8]) {
        self.b[self.at..self.at + bytes.len()].copy_from_slice(bytes);
        self.at += bytes.len();
    }
    /// Bytes written so far.
    pub fn written(&self) -> usize {
        self.at
    }
    pub fn u64s(&mut self, v: &[u64]) {
        v.iter().for_each(|v| self.bytes(&v.to_le_bytes()));
    }
    pub fn u32s(&mut self, v: &[u32]) {
        v.iter().for_each(|v| self.bytes(&v.to_le_bytes()));
    }
    pub fn f64s(&mut self, v: &[f64]) {
        v.iter()
            .for_each(|v| self.bytes(&v.to_bits().to_le_bytes()));
    }
}

/// A little-endian reader over fixed bytes, [`Le`]'s counterpart.
pub struct LeRead<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> LeRead<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        Self { b, at: 0 }
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let v = self.b[self.at..self.at + N].try_into().expect("N bytes");
        self.at += N;
        v
    }
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    pub fn u32s<const N: usize>(&mut self) -> [u32; N] {
        std::array::from_fn(|_| self.u32())
    }
    pub fn f64(&mut self) -> f64 {
        f64::from_bits(self.u64())
    }
    pub fn f64s<const N: usize>(&mut self) -> [f64; N] {
        std::array::from_fn(|_| self.f64())
    }
}

/// The plant keeps its sample, its state and its timing (the answer and
/// the telemetry it saw are the controller's stream's): 112 bytes.
impl SpoolRow for PlantCycle {
    const KIND: SpoolKind = SpoolKind::Plant;
    const SIZE: usize = 112;
    fn seq(&self) -> u64 {
        self.sample.seq
    }
    fn encode(&self, o: &mut Le<'_>) {
        let (s, p) = (&self.sample, &self.state);
        o.u64s(&[
            s.seq,
            s.t_sample_ns,
            self.t_scheduled_ns,
            self.t_answer_seen_ns,
            p.t_torque_ns,
        ]);
        o.u32s(&[s.flags, p.flags, p.miss_run, self.has]);
        o.f64s(&[s.sim_time, s.y]);
        o.f64s(&p.x);
        o.f64s(&[p.u]);
    }
    fn decode(b: &mut LeRead<'_>) -> Self {
        let mut c = PlantCycle::default();
        let (seq, t_sample) = (b.u64(), b.u64());
        c.t_scheduled_ns = b.u64();
        c.t_answer_seen_ns = b.u64();
        c.state.t_torque_ns = b.u64();
        c.sample.flags = b.u32();
        c.state.flags = b.u32();
        c.state.miss_run = b.u32();
        c.has = b.u32();
        c.sample.sim_time = b.f64();
        c.sample.y = b.f64();
        c.state.x = b.f64s();
        c.state.u = b.f64();
        (c.sample.seq, c.state.seq) = (seq, seq);
        (c.sample.t_sample_ns, c.state.t_sample_ns) = (t_sample, t_sample);
        c.state.sim_time = c.sample.sim_time;
        c
    }
}

/// The controller keeps the sample it used, its torque and its estimate
/// (not the reference, the telemetry's copy of u and of the stamps): 152 bytes.
impl SpoolRow for ControllerCycle {
    const KIND: SpoolKind = SpoolKind::Controller;
    const SIZE: usize = 152;
    fn seq(&self) -> u64 {
        self.sample.seq
    }
    fn encode(&self, o: &mut Le<'_>) {
        let (s, t, m) = (&self.sample, &self.torque, &self.telemetry);
        o.u64s(&[s.seq, s.t_sample_ns, t.t_recv_ns, t.t_send_ns, self.coasted]);
        o.u32s(&[s.flags, t.flags]);
        o.f64s(&[s.sim_time, s.y, t.u]);
        o.f64s(&m.z_hat);
        o.f64s(&m.theta);
        o.f64s(&[m.eta, m.s]);
    }
    fn decode(b: &mut LeRead<'_>) -> Self {
        let mut c = ControllerCycle::default();
        let (seq, t_sample, t_recv, t_send) = (b.u64(), b.u64(), b.u64(), b.u64());
        c.coasted = b.u64();
        c.sample.flags = b.u32();
        c.torque.flags = b.u32();
        c.sample.sim_time = b.f64();
        c.sample.y = b.f64();
        c.torque.u = b.f64();
        c.telemetry.z_hat = b.f64s();
        c.telemetry.theta = b.f64s();
        c.telemetry.eta = b.f64();
        c.telemetry.s = b.f64();
        (c.sample.seq, c.torque.seq, c.telemetry.seq) = (seq, seq, seq);
        (c.sample.t_sample_ns, c.torque.t_sample_ns) = (t_sample, t_sample);
        (c.torque.t_recv_ns, c.telemetry.t_recv_ns) = (t_recv, t_recv);
        (c.torque.t_send_ns, c.telemetry.t_send_ns) = (t_send, t_send);
        c.telemetry.compute_ns = t_send.saturating_sub(t_recv);
        c
    }
}

/// One row in the ring; in the file, `dropped_before` and the encoded row.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Slot<T> {
    pub row: T,
    /// Rows dropped (ring full) between the previous slot and this one.
    pub dropped_before: u64,
}

/// Bytes of a slot in the file.
fn slot_size<T: SpoolRow>() -> usize {
    8 + T::SIZE
}

/// `slot` as the file holds it, into `buf` (a slot's size).
fn encode_slot<T: SpoolRow>(slot: &Slot<T>, buf: &mut [u8]) {
    let mut o = Le::new(buf);
    o.u64s(&[slot.dropped_before]);
    slot.row.encode(&mut o);
    debug_assert_eq!(o.at, slot_size::<T>());
}

/// What can go wrong with a spool file, naming it.
#[derive(Debug, thiserror::Error)]
pub enum SpoolError {
    #[error("cannot create {}: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot start the writer thread of {}: {source}", path.display())]
    Thread {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a {expected} spool file: {why}", path.display())]
    Foreign {
        path: PathBuf,
        expected: &'static str,
        why: String,
    },
}

/// What a finished spool wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SpoolEnd {
    pub rows: u64,
    pub dropped: u64,
}

struct Shared {
    closing: AtomicBool,
    dropped: AtomicU64,
    dropped_at_end: AtomicU64,
}

struct WriterEnd {
    rows: u64,
    error: Option<std::io::Error>,
}

/// The cycle's end of a spool: [`Spool::push`] never blocks, allocates,
/// locks or makes a syscall.
pub struct Spool<T: SpoolRow> {
    producer: rtrb::Producer<Slot<T>>,
    /// Until the writer starts (tests start it late).
    consumer: Option<rtrb::Consumer<Slot<T>>>,
    file: Option<Batch>,
    /// Rows refused since the last one that fitted.
    pending_drops: u64,
    /// Rows refused in all.
    pub dropped: u64,
    shared: Arc<Shared>,
    writer: Option<JoinHandle<WriterEnd>>,
    path: PathBuf,
}

impl<T: SpoolRow> Spool<T> {
    /// Creates `path` with its header and a ring of `capacity` rows (every
    /// page touched now), and starts the writer thread. Create it before
    /// the process pins itself and switches to SCHED_FIFO: the thread
    /// inherits both from its creator, and must have neither.
    pub fn create(path: &Path, capacity: usize) -> Result<Self, SpoolError> {
        let mut spool = Self::paused(path, capacity)?;
        spool.start()?;
        Ok(spool)
    }

    /// The file and the ring, without the writer: rows pushed wait in the
    /// ring until [`Spool::start`] (tests that need a full ring).
    pub fn paused(path: &Path, capacity: usize) -> Result<Self, SpoolError> {
        let create = |source| SpoolError::Create {
            path: path.to_path_buf(),
            source,
        };
        let mut file = File::create(path).map_err(create)?;
        let mut header = [0u8; HEADER_LEN as usize];
        let mut le = Le::new(&mut header);
        le.bytes(&SPOOL_MAGIC);
        le.u32s(&[SPOOL_VERSION, T::KIND as u32, slot_size::<T>() as u32, 0]);
        file.write_all(&header).map_err(create)?;
        let file = Batch::new(file);
        let (mut producer, mut consumer) = rtrb::RingBuffer::new(capacity.max(2));
        // Write every slot once: no page of the ring is first touched in the cycle.
        while producer.push(Slot::default()).is_ok() {}
        while consumer.pop().is_ok() {}
        Ok(Self {
            producer,
            consumer: Some(consumer),
            file: Some(file),
            pending_drops: 0,
            dropped: 0,
            shared: Arc::new(Shared {
                closing: AtomicBool::new(false),
                dropped: AtomicU64::new(0),
                dropped_at_end: AtomicU64::new(0),
            }),
            writer: None,
            path: path.to_path_buf(),
        })
    }

    /// Starts the writer thread (once; [`Spool::create`] did already).
    pub fn start(&mut self) -> Result<(), SpoolError> {
        let (Some(consumer), Some(file)) = (self.consumer.take(), self.file.take()) else {
            return Ok(());
        };
        let shared = Arc::clone(&self.shared);
        let name = self
            .path
            .file_name()
            .map_or("spool".into(), |n| n.to_string_lossy().into_owned());
        let handle = std::thread::Builder::new()
            .name(format!("spool {name}"))
            .spawn(move || write_rows(consumer, file, &shared))
            .map_err(|source| SpoolError::Thread {
                path: self.path.clone(),
                source,
            })?;
        self.writer = Some(handle);
        Ok(())
    }

    /// Hands one row to the writer; counts it as dropped if the ring is full.
    #[inline]
    pub fn push(&mut self, row: &T) {
        let slot = Slot {
            row: *row,
            dropped_before: self.pending_drops,
        };
        match self.producer.push(slot) {
            Ok(()) => self.pending_drops = 0,
            Err(_) => {
                self.pending_drops += 1;
                self.dropped += 1;
            }
        }
    }

    /// Free slots in the ring now.
    pub fn room(&self) -> usize {
        self.producer.slots()
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Lets the writer empty the ring, write the trailer and close the
    /// file; what it wrote, or why it could not.
    pub fn finish(mut self) -> Result<SpoolEnd, SpoolError> {
        self.start()?;
        let end = self.close();
        match end.error {
            Some(source) => Err(SpoolError::Write {
                path: self.path.clone(),
                source,
            }),
            None => Ok(SpoolEnd {
                rows: end.rows,
                dropped: self.dropped,
            }),
        }
    }

    fn close(&mut self) -> WriterEnd {
        let Some(writer) = self.writer.take() else {
            return WriterEnd {
                rows: 0,
                error: None,
            };
        };
        self.shared.dropped.store(self.dropped, Ordering::Relaxed);
        self.shared
            .dropped_at_end
            .store(self.pending_drops, Ordering::Relaxed);
        self.shared.closing.store(true, Ordering::Release);
        writer.thread().unpark();
        writer.join().unwrap_or_else(|_| WriterEnd {
            rows: 0,
            error: Some(std::io::Error::other("the writer thread panicked")),
        })
    }
}

impl<T: SpoolRow> Drop for Spool<T> {
    /// A spool dropped unfinished (an early return) still closes its file whole.
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The writer's buffer: what one drain encoded, handed to the kernel in one
/// write. Touched when the spool is made, so the writer's resident memory
/// is the same in the first minute and the tenth hour; a `BufWriter`'s
/// buffer is touched only as far as the longest drain so far reached (its
/// high-water mark rose by 240 kB after one plant stop in `bench chaos`).
struct Batch {
    file: File,
    bytes: Vec<u8>,
}

/// Bytes of a [`Batch`] (3 500 plant slots).
const BATCH_BYTES: usize = 1 << 20;

impl Batch {
    fn new(file: File) -> Self {
        let mut bytes = vec![0xa5u8; BATCH_BYTES]; // not zero: the pages are written now
        bytes.clear();
        Self { file, bytes }
    }

    fn write_all(&mut self, b: &[u8]) -> std::io::Result<()> {
        if self.bytes.len() + b.len() > self.bytes.capacity() {
            self.flush()?;
        }
        if b.len() > self.bytes.capacity() {
            return self.file.write_all(b);
        }
        self.bytes.extend_from_slice(b);
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        let done = self.file.write_all(&self.bytes);
        self.bytes.clear();
        done
    }
}

/// The writer thread: rows from the ring to the file until closed, then the trailer.
fn write_rows<T: SpoolRow>(
    mut ring: rtrb::Consumer<Slot<T>>,
    mut file: Batch,
    shared: &Shared,
) -> WriterEnd {
    let mut rows = 0;
    let mut error = None;
    let mut buf = vec![0u8; slot_size::<T>()];
    loop {
        // Read before the ring: every row pushed before closing is then seen below.
        let closing = shared.closing.load(Ordering::Acquire);
        let n = ring.slots();
        if n == 0 {
            if closing || ring.is_abandoned() {
                break;
            }
            // Handed to the kernel at every drain, not when 1 MiB is
            // buffered: a process killed now loses at most the rows of
            // the last poll (seconds of them otherwise: `bench chaos`).
            if error.is_none() && !file.bytes.is_empty() {
                error = file.flush().err();
            }
            std::thread::park_timeout(WRITER_POLL);
            continue;
        }
        let chunk = ring.read_chunk(n).expect("n slots are there");
        let (a, b) = chunk.as_slices();
        for slot in a.iter().chain(b) {
            if error.is_none() {
                encode_slot(slot, &mut buf);
                match file.write_all(&buf) {
                    Ok(()) => rows += 1,
                    Err(e) => error = Some(e),
                }
            }
        }
        // After a failure the ring is still emptied, so that the cycle never finds it full.
        chunk.commit_all();
    }
    if error.is_none() && shared.closing.load(Ordering::Acquire) {
        let mut trailer = [0u8; TRAILER_LEN as usize];
        let mut le = Le::new(&mut trailer);
        le.bytes(&SPOOL_END);
        le.u64s(&[
            rows,
            shared.dropped.load(Ordering::Relaxed),
            shared.dropped_at_end.load(Ordering::Relaxed),
        ]);
        error = file.write_all(&trailer).and_then(|_| file.flush()).err();
    } else if error.is_none() {
        error = file.flush().err();
    }
    WriterEnd { rows, error }
}

impl PlantSink for Spool<PlantCycle> {
    #[inline]
    fn cycle(&mut self, row: &PlantCycle) {
        self.push(row);
    }
    #[inline(always)]
    fn incident(&mut self, _: u64, _: Incident) {}
}

impl ControllerSink for Spool<ControllerCycle> {
    #[inline]
    fn answered(&mut self, row: &ControllerCycle) {
        self.push(row);
    }
}

/// A sink that may not be there (`--record` not given).
impl<S: PlantSink> PlantSink for Option<S> {
    #[inline(always)]
    fn cycle(&mut self, row: &PlantCycle) {
        if let Some(s) = self {
            s.cycle(row);
        }
    }
    #[inline(always)]
    fn incident(&mut self, seq: u64, what: Incident) {
        if let Some(s) = self {
            s.incident(seq, what);
        }
    }
}

impl<S: ControllerSink> ControllerSink for Option<S> {
    #[inline(always)]
    fn answered(&mut self, row: &ControllerCycle) {
        if let Some(s) = self {
            s.answered(row);
        }
    }
}

/// How a spool file ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SpoolTrailer {
    pub rows: u64,
    pub dropped: u64,
    /// Dropped after the last row in the file (no later row carries them).
    pub dropped_at_end: u64,
}

/// Reads a spool file back, slot by slot, in the order written.
pub struct SpoolReader<T: SpoolRow> {
    file: BufReader<File>,
    path: PathBuf,
    /// Whole slots left to read.
    left: u64,
    /// None: the file has no trailer (cut short).
    pub trailer: Option<SpoolTrailer>,
    buf: Vec<u8>,
    _row: std::marker::PhantomData<T>,
}

impl<T: SpoolRow> SpoolReader<T> {
    /// Opens `path`, refusing a file of another kind, version or machine.
    pub fn open(path: &Path) -> Result<Self, SpoolError> {
        let read = |source| SpoolError::Read {
            path: path.to_path_buf(),
            source,
        };
        let foreign = |why: String| SpoolError::Foreign {
            path: path.to_path_buf(),
            expected: T::KIND.name(),
            why,
        };
        let mut file = File::open(path).map_err(read)?;
        let len = file.metadata().map_err(read)?.len();
        let mut header = [0u8; HEADER_LEN as usize];
        if len < HEADER_LEN {
            return Err(foreign(format!("{len} bytes, shorter than a header")));
        }
        file.read_exact(&mut header).map_err(read)?;
        let word = |i: usize| u32::from_le_bytes(header[8 + 4 * i..12 + 4 * i].try_into().unwrap());
        let expected = [SPOOL_VERSION, T::KIND as u32, slot_size::<T>() as u32];
        if header[..8] != SPOOL_MAGIC {
            return Err(foreign("no spool magic".into()));
        }
        for (i, what) in ["version", "kind", "slot size"].iter().enumerate() {
            if word(i) != expected[i] {
                return Err(foreign(format!(
                    "{what} {:#x}, expected {:#x}",
                    word(i),
                    expected[i]
                )));
            }
        }
        let size = slot_size::<T>() as u64;
        let body = len - HEADER_LEN;
        let trailer = read_trailer(&mut file, len, size).map_err(read)?;
        let left = match trailer {
            Some(t) => t.rows,
            None => body / size,
        };
        file.seek(SeekFrom::Start(HEADER_LEN)).map_err(read)?;
        Ok(Self {
            file: BufReader::with_capacity(1 << 20, file),
            path: path.to_path_buf(),
            left,
            trailer,
            buf: vec![0; slot_size::<T>()],
            _row: std::marker::PhantomData,
        })
    }
}

/// The trailer, if the file ends with one that matches its length.
fn read_trailer(file: &mut File, len: u64, size: u64) -> std::io::Result<Option<SpoolTrailer>> {
    if len < HEADER_LEN + TRAILER_LEN || !(len - HEADER_LEN - TRAILER_LEN).is_multiple_of(size) {
        return Ok(None);
    }
    let mut t = [0u8; TRAILER_LEN as usize];
    file.seek(SeekFrom::Start(len - TRAILER_LEN))?;
    file.read_exact(&mut t)?;
    let mut r = LeRead::new(&t[SPOOL_END.len()..]);
    let trailer = SpoolTrailer {
        rows: r.u64(),
        dropped: r.u64(),
        dropped_at_end: r.u64(),
    };
    let whole = t[..8] == SPOOL_END && trailer.rows == (len - HEADER_LEN - TRAILER_LEN) / size;
    Ok(whole.then_some(trailer))
}

impl<T: SpoolRow> Iterator for SpoolReader<T> {
    type Item = Result<Slot<T>, SpoolError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        match self.file.read_exact(&mut self.buf) {
            Ok(()) => {
                let mut b = LeRead::new(&self.buf);
                let dropped_before = b.u64();
                let row = T::decode(&mut b);
                Some(Ok(Slot {
                    row,
                    dropped_before,
                }))
            }
            Err(source) => {
                self.left = 0;
                Some(Err(SpoolError::Read {
                    path: self.path.clone(),
                    source,
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flexjoint_wire::msg::{PlantState, SensorSample, Telemetry, TorqueSample};

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("spool-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    fn row(seq: u64) -> ControllerCycle {
        ControllerCycle {
            sample: SensorSample {
                seq,
                y: seq as f64 * 0.5,
                ..Default::default()
            },
            torque: TorqueSample {
                seq,
                ..Default::default()
            },
            telemetry: Telemetry {
                seq,
                ..Default::default()
            },
            coasted: seq % 3,
        }
    }

    /// Every field gets a value of its own.
    fn numbered<const N: usize>(base: f64) -> [f64; N] {
        std::array::from_fn(|i| base + i as f64 / 8.0)
    }

    /// A sensor sample with a NaN payload (its bits must survive).
    fn recorded_sample() -> SensorSample {
        SensorSample {
            seq: 7,
            t_sample_ns: 1_000_007,
            sim_time: 0.007,
            y: f64::from_bits(0x7ff8_0000_0000_0042),
            flags: 2,
            reserved: 0,
        }
    }

    #[test]
    fn a_plant_spool_keeps_what_the_recording_needs_bit_for_bit() {
        let sample = recorded_sample();
        let plant = PlantCycle {
            t_scheduled_ns: 1_000_000,
            t_answer_seen_ns: 1_000_900,
            sample,
            state: PlantState {
                seq: 7,
                t_sample_ns: 1_000_007,
                t_torque_ns: 1_000_800,
                sim_time: 0.007,
                x: numbered(1.0),
                u: -3.5,
                flags: 0x504,
                miss_run: 2,
            },
            answer: TorqueSample {
                u: 9.0,
                ..Default::default()
            },
            telemetry: Telemetry {
                eta: 9.0,
                ..Default::default()
            },
            has: 3,
            reserved: 0,
        };
        let mut buf = vec![0u8; slot_size::<PlantCycle>()];
        let slot = Slot {
            row: plant,
            dropped_before: 5,
        };
        encode_slot(&slot, &mut buf);
        let mut r = LeRead::new(&buf);
        assert_eq!(r.u64(), 5);
        let back = PlantCycle::decode(&mut r);
        assert_eq!(r.at, buf.len());
        let kept = PlantCycle {
            answer: TorqueSample::default(),
            telemetry: Telemetry::default(),
            ..plant
        };
        // NaN != NaN: compare the bits through Debug of the bits.
        assert_eq!(back.sample.y.to_bits(), plant.sample.y.to_bits());
        assert_eq!(
            PlantCycle {
                sample: SensorSample {
                    y: 0.0,
                    ..back.sample
                },
                ..back
            },
            PlantCycle {
                sample: SensorSample {
                    y: 0.0,
                    ..kept.sample
                },
                ..kept
            }
        );
    }

    #[test]
    fn a_controller_spool_keeps_what_the_recording_needs_bit_for_bit() {
        let c = ControllerCycle {
            sample: SensorSample {
                y: 0.5,
                ..recorded_sample()
            },
            torque: TorqueSample {
                seq: 7,
                t_sample_ns: 1_000_007,
                t_recv_ns: 1_000_100,
                t_send_ns: 1_000_300,
                u: 12.25,
                flags: 1,
                reserved: 0,
            },
            telemetry: Telemetry {
                seq: 7,
                t_recv_ns: 1_000_100,
                t_send_ns: 1_000_300,
                z_hat: numbered(10.0),
                theta: numbered(20.0),
                eta: 0.75,
                s: -0.25,
                yr: 0.0,
                u: 0.0,
                compute_ns: 200,
            },
            coasted: 3,
        };
        let mut buf = vec![0u8; slot_size::<ControllerCycle>()];
        encode_slot(
            &Slot {
                row: c,
                dropped_before: 0,
            },
            &mut buf,
        );
        let mut r = LeRead { b: &buf, at: 8 };
        assert_eq!(ControllerCycle::decode(&mut r), c);
        assert_eq!(r.at, buf.len());
    }

    #[test]
    fn a_ring_holds_two_seconds_within_bounds() {
        assert_eq!(ring_rows(1_000_000), 4096, "1 kHz: the floor");
        assert_eq!(ring_rows(100_000), 20_000, "10 kHz: 2 s");
        assert_eq!(ring_rows(1_000), 1 << 18, "1 MHz: the ceiling");
    }

    #[test]
    fn rows_come_back_in_order() {
        let path = temp("order.fjs");
        // Room for every row: this test is about order, not overflow.
        let mut spool = Spool::<ControllerCycle>::create(&path, 10_000).unwrap();
        for k in 0..10_000 {
            spool.push(&row(k));
        }
        let end = spool.finish().unwrap();
        assert_eq!(
            end,
            SpoolEnd {
                rows: 10_000,
                dropped: 0
            }
        );
        let r = SpoolReader::<ControllerCycle>::open(&path).unwrap();
        assert_eq!(
            r.trailer,
            Some(SpoolTrailer {
                rows: 10_000,
                dropped: 0,
                dropped_at_end: 0
            })
        );
        let back: Vec<_> = r.map(Result::unwrap).collect();
        assert_eq!(back.len(), 10_000);
        for (k, s) in back.iter().enumerate() {
            assert_eq!((s.row, s.dropped_before), (row(k as u64), 0));
        }
    }

    #[test]
    fn a_full_ring_drops_and_the_next_row_says_how_many() {
        let path = temp("overflow.fjs");
        let mut spool = Spool::<ControllerCycle>::paused(&path, 4).unwrap();
        for k in 0..10 {
            spool.push(&row(k));
        }
        assert_eq!(spool.dropped, 6);
        spool.start().unwrap();
        while spool.room() < 4 {
            std::thread::yield_now();
        }
        spool.push(&row(10));
        spool.push(&row(11));
        let end = spool.finish().unwrap();
        assert_eq!(
            end,
            SpoolEnd {
                rows: 6,
                dropped: 6
            }
        );
        let r = SpoolReader::<ControllerCycle>::open(&path).unwrap();
        assert_eq!(r.trailer.unwrap().dropped_at_end, 0);
        let back: Vec<(u64, u64)> = r
            .map(|s| s.map(|s| (s.row.sample.seq, s.dropped_before)).unwrap())
            .collect();
        assert_eq!(back, [(0, 0), (1, 0), (2, 0), (3, 0), (10, 6), (11, 0)]);
    }

    #[test]
    fn drops_after_the_last_row_are_in_the_trailer() {
        let path = temp("tail.fjs");
        let mut spool = Spool::<ControllerCycle>::paused(&path, 2).unwrap();
        for k in 0..5 {
            spool.push(&row(k));
        }
        let end = spool.finish().unwrap();
        assert_eq!(
            end,
            SpoolEnd {
                rows: 2,
                dropped: 3
            }
        );
        let r = SpoolReader::<ControllerCycle>::open(&path).unwrap();
        assert_eq!(
            r.trailer,
            Some(SpoolTrailer {
                rows: 2,
                dropped: 3,
                dropped_at_end: 3
            })
        );
    }

    #[test]
    fn a_cut_file_reads_its_whole_rows_and_has_no_trailer() {
        let path = temp("cut.fjs");
        let mut spool = Spool::<ControllerCycle>::create(&path, 16).unwrap();
        for k in 0..5 {
            spool.push(&row(k));
        }
        spool.finish().unwrap();
        let len = std::fs::metadata(&path).unwrap().len();
        let f = std::fs::OpenOptions::new().write(true).open(&path).unwrap();
        // Two and a half rows gone, the trailer with them.
        f.set_len(len - TRAILER_LEN - 2 * slot_size::<ControllerCycle>() as u64 - 10)
            .unwrap();
        let r = SpoolReader::<ControllerCycle>::open(&path).unwrap();
        assert_eq!(r.trailer, None);
        let seqs: Vec<u64> = r.map(|s| s.unwrap().row.sample.seq).collect();
        assert_eq!(seqs, [0, 1]);
    }

    #[test]
    fn a_file_of_another_kind_is_refused_by_name() {
        let path = temp("kind.fjs");
        let spool = Spool::<ControllerCycle>::create(&path, 4).unwrap();
        spool.finish().unwrap();
        let e = SpoolReader::<PlantCycle>::open(&path)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("not a plant spool file: kind 0x2"), "{e}");
        std::fs::write(&path, b"hello, this is some text file").unwrap();
        let e = SpoolReader::<ControllerCycle>::open(&path)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("not a controller spool file: no spool magic"),
            "{e}"
        );
    }

    #[test]
    fn an_unfinished_spool_still_closes_its_file_whole() {
        let path = temp("dropped.fjs");
        {
            let mut spool = Spool::<PlantCycle>::create(&path, 8).unwrap();
            spool.push(&PlantCycle::default());
        }
        let r = SpoolReader::<PlantCycle>::open(&path).unwrap();
        assert_eq!(r.trailer.map(|t| t.rows), Some(1));
    }
}
