//! The plant's flight recorder: the last N cycles in a ring and, when the
//! plant reports an incident (safe state, controller silent), those N, the
//! incident's cycle and M more written to `blackbox-<seq>.csv` by a thread
//! of its own, so the seconds before an incident survive a long run
//! without a full trajectory.
//!
//! In the cycle the recorder only copies the row into the ring it holds: no
//! allocation, no lock, no I/O. When the post-trigger window closes it
//! swaps that ring for the spare one and pushes the full one through a
//! wait-free SPSC queue (`rtrb`) to the writer, which writes it and pushes
//! it back emptied. A `Box<Ring>` moves through the queue as a pointer. The
//! writer allocates everything it needs before the first cycle too (the
//! process's allocation counter counts every thread).

use std::cell::RefCell;
use std::fmt::{self, Display, Write as _};
use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::Duration;

use flexjoint_report::process::{BlackboxDump, BlackboxReport};
use flexjoint_report::{Cells, RecordWriter};
use flexjoint_wire::msg::{flags, MissCause};

use crate::sink::{has, Incident, PlantCycle, PlantSink};

/// Rings a recorder owns: the one the cycle fills and the spare.
const RINGS: usize = 2;
/// Most rows a ring holds (a row is 320 bytes: 256 MB a ring, two rings).
pub const MAX_RING_ROWS: usize = 800_000;
/// Most dumps a run may ask for.
pub const MAX_DUMPS: usize = 1000;
/// How often the writer looks for a full ring (it is no real-time thread).
const WRITER_POLL: Duration = Duration::from_millis(50);
/// The writer thread's stack.
const WRITER_STACK: usize = 256 * 1024;
/// Room in the writer's cell buffer: longer than any f64 or flag list.
const CELL_ROOM: usize = 512;

/// The columns of a dump, after its one-line `#` comment.
pub const BLACKBOX_CSV_HEADER: &str = "seq,t_scheduled_ns,t_sample_ns,y,\
answer_seq,answer_t_recv_ns,answer_t_send_ns,answer_u,t_answer_seen_ns,answer_late,\
q1,q1_dot,q2,q2_dot,u_applied,flags,miss_cause,miss_run,\
z_hat1,z_hat2,z_hat3,z_hat4,theta1,theta2,theta3,theta4,eta,s,yr";

/// Why a flight recorder could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum BlackboxError {
    #[error("blackbox: output folder {}: not a folder", .0.display())]
    NotAFolder(PathBuf),
    #[error("blackbox: {rows} rows around an incident: more than the {MAX_RING_ROWS} a ring holds; record fewer seconds")]
    TooLarge { rows: usize },
    #[error("blackbox: {0} dumps a run: at most {MAX_DUMPS}")]
    TooManyDumps(usize),
    #[error("blackbox: cannot start the writer thread: {0}")]
    Writer(io::Error),
    #[error("blackbox: the writer thread panicked; the dumps it wrote are in the output folder")]
    WriterPanicked,
}

/// An incident's name in the report and the dump's comment.
pub fn incident_name(what: Incident) -> &'static str {
    match what {
        Incident::SafeState => "safe_state",
        Incident::ControllerSilent => "controller_silent",
    }
}

/// The incident a ring is dumped for.
#[derive(Clone, Copy, Debug)]
struct Trigger {
    seq: u64,
    what: Incident,
    /// This one and those inside its post-trigger window.
    incidents: u32,
}

/// The last rows, oldest overwritten first.
struct Ring {
    rows: Box<[PlantCycle]>,
    /// Where the next row goes.
    next: usize,
    len: usize,
    trigger: Trigger,
}

impl Ring {
    /// Room for `capacity` rows, every page touched now.
    fn new(capacity: usize) -> Box<Self> {
        let mut rows = vec![PlantCycle::default(); capacity].into_boxed_slice();
        // A zeroed allocation may be mapped lazily (calloc): write each row
        // so the cycle never faults a page in.
        for r in rows.iter_mut() {
            // SAFETY: a valid, aligned, exclusive reference.
            unsafe { std::ptr::write_volatile(&mut r.reserved, 0) };
        }
        Box::new(Self {
            rows,
            next: 0,
            len: 0,
            trigger: Trigger {
                seq: 0,
                what: Incident::SafeState,
                incidents: 0,
            },
        })
    }

    #[inline(always)]
    fn push(&mut self, row: &PlantCycle) {
        let cap = self.rows.len();
        if cap == 0 {
            return;
        }
        self.rows[self.next] = *row;
        self.next = if self.next + 1 == cap {
            0
        } else {
            self.next + 1
        };
        self.len = (self.len + 1).min(cap);
    }

    fn clear(&mut self) {
        self.next = 0;
        self.len = 0;
    }

    /// The rows held, oldest first.
    fn iter(&self) -> impl Iterator<Item = &PlantCycle> {
        let (older, newer) = if self.len < self.rows.len() {
            (&self.rows[..0], &self.rows[..self.len])
        } else {
            let (newer, older) = self.rows.split_at(self.next);
            (older, newer)
        };
        older.iter().chain(newer)
    }
}

/// Keeps the last cycles and dumps them around each incident; a
/// [`PlantSink`] for the plant's runner.
pub struct FlightRecorder {
    ring: Box<Ring>,
    spare: Option<Box<Ring>>,
    /// Full rings to the writer.
    full: rtrb::Producer<Box<Ring>>,
    /// Emptied rings back from it.
    emptied: rtrb::Consumer<Box<Ring>>,
    stop: Arc<AtomicBool>,
    writer: Option<JoinHandle<Vec<Written>>>,
    dir: PathBuf,
    before: usize,
    after: usize,
    max_dumps: usize,
    /// The incident whose post-trigger window is being recorded.
    pending: Option<Trigger>,
    /// Dumps pending or handed over (a dropped one gives its place back).
    dumps: usize,
    incidents: u64,
    over_limit: u64,
    writer_busy: u64,
}

impl FlightRecorder {
    /// A recorder keeping `before_cycles` before an incident and
    /// `after_cycles` after its cycle, at most `max_dumps` dumps, written
    /// into `out_dir`. Allocates and touches both rings and starts the
    /// writer: call it before the process pins itself and goes real-time,
    /// so the writer stays an ordinary thread on any core.
    pub fn new(
        out_dir: &Path,
        before_cycles: usize,
        after_cycles: usize,
        max_dumps: usize,
    ) -> Result<Self, BlackboxError> {
        if !out_dir.is_dir() {
            return Err(BlackboxError::NotAFolder(out_dir.into()));
        }
        let rows = before_cycles.saturating_add(after_cycles).saturating_add(1);
        if rows > MAX_RING_ROWS {
            return Err(BlackboxError::TooLarge { rows });
        }
        if max_dumps > MAX_DUMPS {
            return Err(BlackboxError::TooManyDumps(max_dumps));
        }
        let (full, to_write) = rtrb::RingBuffer::new(RINGS);
        let (give_back, emptied) = rtrb::RingBuffer::new(RINGS);
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready) = mpsc::channel();
        let queues = Queues {
            full: to_write,
            emptied: give_back,
            stop: stop.clone(),
        };
        let (dir, before) = (out_dir.to_path_buf(), before_cycles as u64);
        let writer = std::thread::Builder::new()
            .name("blackbox-writer".into())
            .stack_size(WRITER_STACK)
            .spawn(move || write_rings(&dir, before, max_dumps, queues, ready_tx))
            .map_err(BlackboxError::Writer)?;
        // The writer's own set-up is done before the first cycle, too.
        if ready.recv().is_err() {
            return Err(BlackboxError::WriterPanicked);
        }
        Ok(Self {
            ring: Ring::new(rows),
            spare: Some(Ring::new(rows)),
            full,
            emptied,
            stop,
            writer: Some(writer),
            dir: out_dir.to_path_buf(),
            before: before_cycles,
            after: after_cycles,
            max_dumps,
            pending: None,
            dumps: 0,
            incidents: 0,
            over_limit: 0,
            writer_busy: 0,
        })
    }

    /// Rings the writer holds now (0: every dump handed over is written).
    pub fn rings_at_writer(&self) -> usize {
        RINGS - 1 - usize::from(self.spare.is_some()) - self.emptied.slots()
    }

    /// Swaps the full ring for the spare and sends it to the writer; with
    /// no spare (the writer still busy) the dump is dropped and counted.
    #[inline]
    fn hand_over(&mut self, trigger: Trigger) {
        let Some(mut next) = self.spare.take().or_else(|| self.emptied.pop().ok()) else {
            self.dumps -= 1;
            self.writer_busy += 1;
            return;
        };
        next.clear();
        std::mem::swap(&mut self.ring, &mut next);
        next.trigger = trigger;
        if let Err(rtrb::PushError::Full(back)) = self.full.push(next) {
            // Cannot happen (the queue has room for every ring): drop the dump.
            self.spare = Some(back);
            self.dumps -= 1;
            self.writer_busy += 1;
        }
    }

    /// Outside the cycle: dumps a pending window with what it has, waits
    /// for the writer, and lists the dumps.
    pub fn finish(mut self) -> Result<BlackboxReport, BlackboxError> {
        if let Some(trigger) = self.pending.take() {
            // No more cycles: the ring itself goes, no spare needed.
            let mut ring = std::mem::replace(&mut self.ring, Ring::new(0));
            ring.trigger = trigger;
            if self.full.push(ring).is_err() {
                self.writer_busy += 1;
            }
        }
        self.stop.store(true, Ordering::Release);
        let written = match self.writer.take().map(JoinHandle::join) {
            Some(Ok(w)) => w,
            _ => return Err(BlackboxError::WriterPanicked),
        };
        Ok(BlackboxReport {
            before_cycles: self.before as u64,
            after_cycles: self.after as u64,
            incidents: self.incidents,
            dumps: written.iter().map(|w| w.dump(&self.dir)).collect(),
            over_limit: self.over_limit,
            writer_busy: self.writer_busy,
        })
    }
}

impl Drop for FlightRecorder {
    fn drop(&mut self) {
        // Not finished (an error path): let the writer end on its own.
        self.stop.store(true, Ordering::Release);
    }
}

impl PlantSink for FlightRecorder {
    #[inline]
    fn cycle(&mut self, row: &PlantCycle) {
        self.ring.push(row);
        if let Some(t) = self.pending {
            if row.sample.seq >= t.seq.saturating_add(self.after as u64) {
                self.pending = None;
                self.hand_over(t);
            }
        }
    }

    #[inline]
    fn incident(&mut self, seq: u64, what: Incident) {
        self.incidents += 1;
        if let Some(t) = &mut self.pending {
            t.incidents += 1;
        } else if self.dumps >= self.max_dumps {
            self.over_limit += 1;
        } else {
            self.dumps += 1;
            self.pending = Some(Trigger {
                seq,
                what,
                incidents: 1,
            });
        }
    }
}

/// The writer's ends of the queues.
struct Queues {
    full: rtrb::Consumer<Box<Ring>>,
    emptied: rtrb::Producer<Box<Ring>>,
    stop: Arc<AtomicBool>,
}

/// One dump as the writer left it.
struct Written {
    trigger: Trigger,
    rows: u64,
    first_seq: u64,
    last_seq: u64,
    error: Option<io::Error>,
}

impl Written {
    fn file_name(&self) -> String {
        format!("blackbox-{}.csv", self.trigger.seq)
    }

    fn dump(&self, dir: &Path) -> BlackboxDump {
        let file = self.file_name();
        BlackboxDump {
            error: self
                .error
                .as_ref()
                .map(|e| format!("cannot write {}: {e}", dir.join(&file).display())),
            file,
            incident_seq: self.trigger.seq,
            incident: incident_name(self.trigger.what).into(),
            incidents: self.trigger.incidents.into(),
            rows: self.rows,
            first_seq: self.first_seq,
            last_seq: self.last_seq,
        }
    }
}

/// The writer thread: sets up, says it is ready, then writes each full
/// ring and hands it back, until told to stop (and the queue is drained).
fn write_rings(
    dir: &Path,
    before: u64,
    max_dumps: usize,
    mut q: Queues,
    ready: mpsc::Sender<()>,
) -> Vec<Written> {
    // Its stack and buffers are touched now, not at the first dump (the
    // process's resident memory stays flat).
    flexjoint_rt::sched::prefault_stack(WRITER_STACK / 4);
    let slot = RefCell::new(None);
    let mut dumper = Dumper::new(&slot, dir, before);
    let mut done = Vec::with_capacity(max_dumps + 1);
    // The sender is kept until the writer returns: dropped here, it would
    // free the channel whenever the recorder's end was gone first, 2 frees
    // inside the run (CI counted them).
    let _ = ready.send(());
    loop {
        // Read before draining: what was pushed before the stop is written.
        let stopping = q.stop.load(Ordering::Acquire);
        while let Ok(mut ring) = q.full.pop() {
            done.push(dumper.dump(&ring));
            ring.clear();
            let _ = q.emptied.push(ring);
        }
        if stopping {
            return done;
        }
        std::thread::sleep(WRITER_POLL);
    }
}

/// Where the csv writer's bytes go: the dump being written, or nowhere.
/// One csv writer serves the whole run (its buffers allocated once); the
/// file under it changes with each dump.
struct Slot<'a>(&'a RefCell<Option<File>>);

impl Write for Slot<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.0.borrow_mut().as_mut() {
            Some(f) => f.write(buf),
            None => Ok(buf.len()),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        self.0.borrow_mut().as_mut().map_or(Ok(()), Write::flush)
    }
}

/// Writes rings as CSV files with buffers allocated up front.
struct Dumper<'a> {
    slot: &'a RefCell<Option<File>>,
    csv: RecordWriter<Slot<'a>>,
    /// `<dir>/<name>`, room reserved.
    path: PathBuf,
    name: String,
    comment: String,
    before: u64,
}

impl<'a> Dumper<'a> {
    fn new(slot: &'a RefCell<Option<File>>, dir: &Path, before: u64) -> Self {
        let mut path = PathBuf::with_capacity(dir.as_os_str().len() + 64);
        path.push(dir);
        Self {
            slot,
            csv: warmed_writer(slot),
            path,
            name: String::with_capacity(64),
            comment: String::with_capacity(256),
            before,
        }
    }

    /// Writes the rows from `before` cycles ahead of the incident on; a
    /// failed file is removed and its error kept.
    fn dump(&mut self, ring: &Ring) -> Written {
        let t = ring.trigger;
        let from = t.seq.saturating_sub(self.before);
        let mut w = Written {
            trigger: t,
            rows: 0,
            first_seq: 0,
            last_seq: 0,
            error: None,
        };
        for r in ring.iter().filter(|r| r.sample.seq >= from) {
            if w.rows == 0 {
                w.first_seq = r.sample.seq;
            }
            w.last_seq = r.sample.seq;
            w.rows += 1;
        }
        self.name.clear();
        let _ = write!(self.name, "blackbox-{}.csv", t.seq);
        self.path.push(&self.name);
        if let Err(e) = self.write_file(ring, from, &w) {
            *self.slot.borrow_mut() = None;
            let _ = std::fs::remove_file(&self.path);
            // Its buffer may hold part of a row: start afresh.
            self.csv = warmed_writer(self.slot);
            w.error = Some(e);
        }
        self.path.pop();
        w
    }

    fn write_file(&mut self, ring: &Ring, from: u64, w: &Written) -> io::Result<()> {
        let mut file = File::create(&self.path)?;
        let t = w.trigger;
        self.comment.clear();
        let _ = writeln!(
            self.comment,
            "# {}: {} at seq {} ({} incident(s) in its window), seqs {}..={}",
            self.name,
            incident_name(t.what),
            t.seq,
            t.incidents,
            w.first_seq,
            w.last_seq
        );
        file.write_all(self.comment.as_bytes())?;
        *self.slot.borrow_mut() = Some(file);
        self.csv.header(BLACKBOX_CSV_HEADER)?;
        for r in ring.iter().filter(|r| r.sample.seq >= from) {
            write_row(&mut self.csv, r)?;
        }
        self.csv.flush()?;
        let file = self.slot.borrow_mut().take();
        drop(file);
        Ok(())
    }
}

/// A csv writer whose cell buffer has grown past any cell it will write:
/// a first row of long cells, discarded.
fn warmed_writer(slot: &RefCell<Option<File>>) -> RecordWriter<Slot<'_>> {
    let mut csv = RecordWriter::new(Slot(slot));
    let long = "0".repeat(CELL_ROOM);
    let cell = Text(long.as_str());
    let _ = csv.row(&[&cell as &dyn Cells; 29]);
    // And a full row through the formatting the dumps use.
    let mut row = PlantCycle {
        has: has::ANSWER | has::TELEMETRY | has::LATE_ANSWER,
        ..Default::default()
    };
    row.sample.y = -f64::MIN_POSITIVE;
    row.state.x = [f64::MAX, -f64::MAX, f64::MIN_POSITIVE, 1.0 / 3.0];
    row.state.flags = u32::MAX;
    row.telemetry.theta = [-f64::MIN_POSITIVE; 4];
    let _ = write_row(&mut csv, &row);
    let _ = csv.flush();
    csv
}

/// One dump row: what the plant sampled, the answer it saw, what it
/// applied, the controller's telemetry; what the cycle lacks is empty.
fn write_row<W: Write>(w: &mut RecordWriter<W>, r: &PlantCycle) -> io::Result<()> {
    let answered = r.has & has::ANSWER != 0;
    let tel = r.has & has::TELEMETRY != 0;
    let (a, s, t) = (&r.answer, &r.state, &r.telemetry);
    let cause = MissCause::of_flags(s.flags).map_or("", MissCause::name);
    w.row(&[
        &r.sample.seq,
        &r.t_scheduled_ns,
        &r.sample.t_sample_ns,
        &r.sample.y,
        &Opt::<_, 1>(answered.then_some(a.seq)),
        &Opt::<_, 1>(answered.then_some(a.t_recv_ns)),
        &Opt::<_, 1>(answered.then_some(a.t_send_ns)),
        &Opt::<_, 1>(answered.then_some(a.u)),
        &Opt::<_, 1>((r.t_answer_seen_ns != 0).then_some(r.t_answer_seen_ns)),
        &u32::from(r.has & has::LATE_ANSWER != 0),
        &s.x,
        &s.u,
        &Text(FlagNames(s.flags)),
        &Text(cause),
        &s.miss_run,
        &Opt::<_, 4>(tel.then_some(t.z_hat)),
        &Opt::<_, 4>(tel.then_some(t.theta)),
        &Opt::<_, 1>(tel.then_some(t.eta)),
        &Opt::<_, 1>(tel.then_some(t.s)),
        &Opt::<_, 1>(tel.then_some(t.yr)),
    ])
}

/// A cell of text.
struct Text<D>(D);

impl<D: Display> Cells for Text<D> {
    fn cells(&self, cell: &mut dyn FnMut(&dyn Display) -> io::Result<()>) -> io::Result<()> {
        cell(&self.0)
    }
}

/// A value the row may lack: its `N` cells, or `N` empty ones.
struct Opt<T, const N: usize>(Option<T>);

impl<T: Cells, const N: usize> Cells for Opt<T, N> {
    fn cells(&self, cell: &mut dyn FnMut(&dyn Display) -> io::Result<()>) -> io::Result<()> {
        match &self.0 {
            Some(v) => v.cells(cell),
            None => (0..N).try_for_each(|_| cell(&"")),
        }
    }
}

/// Plant-state flags by name, `|`-separated (the miss cause has a column
/// of its own); bits without a name in hex.
struct FlagNames(u32);

impl Display for FlagNames {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const NAMES: [(u32, &str); 6] = [
            (flags::WARMUP, "WARMUP"),
            (flags::MISS, "MISS"),
            (flags::SAFE, "SAFE"),
            (flags::REJECTED, "REJECTED"),
            (flags::SATURATED, "SATURATED"),
            (flags::STEAL, "STEAL"),
        ];
        let mut sep = "";
        let mut named = flags::CAUSE_MASK;
        for (bit, name) in NAMES {
            named |= bit;
            if self.0 & bit != 0 {
                write!(f, "{sep}{name}")?;
                sep = "|";
            }
        }
        let rest = self.0 & !named;
        if rest != 0 {
            write!(f, "{sep}{rest:#x}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
#[path = "blackbox_tests.rs"]
mod tests;
