//! `--mcap FILE` and `--rosbag2 DIR`, the live views of the loop, on a
//! thread of their own under SCHED_IDLE. Encoding a row (JSON for
//! Foxglove, CDR for ROS 2) and compressing its chunk costs the logger
//! more than draining and joining does, and the logger shares the loop's
//! two cores: at nice 0, or even 19, each chunk's compression delayed the
//! loop's wake-ups (round trip p99 54 → 179 µs with a bag,
//! docs/benchmarks.md §15). Under SCHED_IDLE any loop process that wakes
//! preempts it at once. The drain hands it each settled row through a
//! bounded queue; a row the queue has no room for is not waited for: the
//! thread marks its seq lost in the views, and it is counted.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use flexjoint_export::{BagCounts, BagOut, ExportError, Facts, McapCounts, McapOut};
use flexjoint_recording::{parts, Meta, Row};

/// Rows the queue holds: 8 s of a 1 kHz loop, 1.7 MB.
const QUEUE_ROWS: usize = 8192;

/// One plant episode's live views.
pub struct Views {
    pub mcap: Option<LiveMcap>,
    pub bag: Option<LiveBag>,
    /// Its own copy of the episode's header: the rate comes with the rows.
    pub meta: Meta,
}

impl Views {
    fn push(&mut self, row: &Row, rate: Option<f64>) {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
        }
        if let Some(m) = &mut self.mcap {
            m.push(&self.meta, row);
        }
        if let Some(b) = &mut self.bag {
            b.push(&self.meta, row);
        }
    }

    fn finish(mut self, rate: Option<f64>, into: &mut Finished) {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
        }
        if let Some(m) = self.mcap.take() {
            into.mcap.push(m.finish(&self.meta));
        }
        if let Some(b) = self.bag.take() {
            into.rosbag2.push(b.finish(&self.meta));
        }
    }
}

// A row travels inline: the queue's slots are allocated once, at the
// start, and a box would allocate for every row.
#[allow(clippy::large_enum_variant)]
enum Msg {
    /// The next episode's views (the one before ends).
    Episode(Box<Views>),
    /// A settled row of the episode, and the loop's rate as known then.
    Row(Row, Option<f64>),
}

/// What the views wrote, episode by episode, and how the thread ran.
#[derive(Default)]
pub struct Finished {
    pub mcap: Vec<Result<(PathBuf, McapCounts), ExportError>>,
    pub rosbag2: Vec<Result<(PathBuf, BagCounts), ExportError>>,
    /// Rows the queue had no room for (their seqs marked lost in the views).
    pub dropped: u64,
    /// How its scheduling went: SCHED_IDLE, or why not (then nice 19).
    pub sched: String,
}

/// The thread and its queue.
pub struct ViewThread {
    tx: Option<SyncSender<Msg>>,
    handle: Option<JoinHandle<Finished>>,
    dropped: u64,
}

impl ViewThread {
    /// Starts the thread with the first episode's views.
    pub fn start(first: Views) -> std::io::Result<Self> {
        let (tx, rx) = sync_channel(QUEUE_ROWS);
        let handle = std::thread::Builder::new()
            .name("logger-views".into())
            .spawn(move || run(&rx))?;
        let mut t = Self {
            tx: Some(tx),
            handle: Some(handle),
            dropped: 0,
        };
        t.episode(first);
        Ok(t)
    }

    /// The next plant episode's views: waited for (once an episode).
    pub fn episode(&mut self, views: Views) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(Msg::Episode(Box::new(views)));
        }
    }

    /// A settled row, never waited for.
    pub fn row(&mut self, row: &Row, rate: Option<f64>) {
        if let Some(tx) = &self.tx {
            if let Err(TrySendError::Full(_)) = tx.try_send(Msg::Row(*row, rate)) {
                self.dropped += 1;
            }
        }
    }

    /// Ends the last episode's views; what they all wrote.
    pub fn finish(mut self) -> Finished {
        drop(self.tx.take());
        let mut done = self
            .handle
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_else(|| Finished {
                sched: "the views' thread panicked".into(),
                ..Finished::default()
            });
        done.dropped = self.dropped;
        done
    }
}

fn run(rx: &Receiver<Msg>) -> Finished {
    let mut done = Finished {
        sched: match common::rt::set_idle() {
            Ok(()) => "SCHED_IDLE".into(),
            Err(e) => {
                let nice = common::rt::set_nice(19).map_or_else(
                    |e| format!(", nor nice 19 ({e})"),
                    |()| ", at nice 19".into(),
                );
                format!("not SCHED_IDLE ({e}){nice}")
            }
        },
        ..Finished::default()
    };
    let (mut views, mut rate, mut last): (Option<Box<Views>>, Option<f64>, Option<u64>) =
        (None, None, None);
    for msg in rx {
        match msg {
            Msg::Episode(v) => {
                if let Some(old) = views.replace(v) {
                    old.finish(rate, &mut done);
                }
                (rate, last) = (None, None);
            }
            Msg::Row(row, r) => {
                let Some(v) = views.as_mut() else { continue };
                rate = r.or(rate);
                // The rows the queue had no room for: their seqs marked lost.
                if let Some(l) = last {
                    for seq in l + 1..row.seq {
                        let mut gap = Row::new(seq);
                        gap.parts = parts::LOST;
                        v.push(&gap, rate);
                    }
                }
                last = Some(row.seq);
                v.push(&row, rate);
            }
        }
    }
    if let Some(v) = views {
        v.finish(rate, &mut done);
    }
    done
}

/// A reader of the growing file sees what is at most this old.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// What a live view writes into: its writer opened with the first row
/// (whose header is the recording's), or at the end if none came.
pub trait ViewTarget {
    type Out: ViewOut;
    fn open(&mut self, meta: &Meta) -> Result<Self::Out, ExportError>;
    fn path(&self) -> &Path;
}

/// A live view's writer.
pub trait ViewOut: Sized {
    type Counts;
    fn push(&mut self, row: &Row) -> Result<(), ExportError>;
    fn flush(&mut self) -> Result<(), ExportError>;
    fn finish(self) -> Result<Self::Counts, ExportError>;
}

/// One live view: rows pushed as they settle, flushed every second; its
/// first error ends it, kept for the report.
pub struct Live<T: ViewTarget> {
    target: T,
    out: Option<T::Out>,
    flushed: Instant,
    pub error: Option<ExportError>,
}

/// `--mcap`: the rows as MCAP, live.
pub type LiveMcap = Live<McapFile>;
/// `--rosbag2`: the rows as a ROS 2 bag, live.
pub type LiveBag = Live<BagDir>;

impl<T: ViewTarget> Live<T> {
    fn new(target: T, error: Option<ExportError>) -> Self {
        Self {
            target,
            out: None,
            flushed: Instant::now(),
            error,
        }
    }

    pub fn push(&mut self, meta: &Meta, row: &Row) {
        if self.error.is_some() {
            return;
        }
        let out = match &mut self.out {
            Some(o) => o,
            None => match self.target.open(meta) {
                Ok(o) => self.out.insert(o),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            },
        };
        let mut done = out.push(row);
        if done.is_ok() && self.flushed.elapsed() > FLUSH_EVERY {
            done = out.flush();
            self.flushed = Instant::now();
        }
        self.error = done.err();
    }

    pub fn finish(
        mut self,
        meta: &Meta,
    ) -> Result<(PathBuf, <T::Out as ViewOut>::Counts), ExportError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let out = match self.out.take() {
            Some(o) => o,
            // No row at all: a file of its header, or a bag of no message, whole.
            None => self.target.open(meta)?,
        };
        Ok((self.target.path().to_path_buf(), out.finish()?))
    }
}

/// `--mcap FILE`: created at the start (refused before anything is
/// subscribed to), its header written with the first row.
pub struct McapFile {
    path: PathBuf,
    file: Option<File>,
}

impl LiveMcap {
    pub fn create(path: &Path) -> Self {
        let (file, error) = match File::create(path) {
            Ok(f) => (Some(f), None),
            Err(source) => (
                None,
                Some(ExportError::Output {
                    path: path.to_path_buf(),
                    source,
                }),
            ),
        };
        Live::new(
            McapFile {
                path: path.to_path_buf(),
                file,
            },
            error,
        )
    }
}

impl ViewTarget for McapFile {
    type Out = McapOut;
    fn open(&mut self, meta: &Meta) -> Result<McapOut, ExportError> {
        let file = self.file.take().ok_or_else(|| ExportError::Output {
            path: self.path.clone(),
            source: std::io::Error::other("the file was opened once already"),
        })?;
        McapOut::on_file(file, &self.path, meta, Facts::of(meta, None))
    }
    fn path(&self) -> &Path {
        &self.path
    }
}

/// `--rosbag2 DIR`: the folder made at the start (refused there if it
/// holds anything), the storage file with the first row.
pub struct BagDir {
    dir: PathBuf,
}

impl LiveBag {
    pub fn create(dir: &Path) -> Self {
        let error = if dir.exists() && !flexjoint_export::empty_dir(dir) {
            Some(ExportError::BagExists {
                path: dir.to_path_buf(),
            })
        } else {
            std::fs::create_dir_all(dir)
                .err()
                .map(|source| ExportError::Output {
                    path: dir.to_path_buf(),
                    source,
                })
                .or_else(|| flexjoint_export::bag_name(dir).err())
        };
        Live::new(
            BagDir {
                dir: dir.to_path_buf(),
            },
            error,
        )
    }
}

impl ViewTarget for BagDir {
    type Out = BagOut;
    fn open(&mut self, meta: &Meta) -> Result<BagOut, ExportError> {
        let name = flexjoint_export::bag_name(&self.dir)?;
        BagOut::create(&self.dir, &name, meta, Facts::of(meta, None))
    }
    fn path(&self) -> &Path {
        &self.dir
    }
}

impl ViewOut for McapOut {
    type Counts = McapCounts;
    fn push(&mut self, row: &Row) -> Result<(), ExportError> {
        McapOut::push(self, row)
    }
    fn flush(&mut self) -> Result<(), ExportError> {
        McapOut::flush(self)
    }
    fn finish(self) -> Result<McapCounts, ExportError> {
        McapOut::finish(self)
    }
}

impl ViewOut for BagOut {
    type Counts = BagCounts;
    fn push(&mut self, row: &Row) -> Result<(), ExportError> {
        BagOut::push(self, row)
    }
    fn flush(&mut self) -> Result<(), ExportError> {
        BagOut::flush(self)
    }
    fn finish(self) -> Result<BagCounts, ExportError> {
        BagOut::finish(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(seq: u64) -> Row {
        let mut r = Row::new(seq);
        r.parts = parts::SAMPLE;
        r.t_sample_ns = 1_000_000 * (seq + 1);
        r.sim_time = seq as f64 * 1e-3;
        r
    }

    /// Seqs the queue had no room for reach the bag as lost, and a new
    /// episode's rows its own bag, the old one finished first.
    #[test]
    fn the_rows_the_queue_dropped_are_lost_seqs_and_each_episode_has_its_bag() {
        let dir = std::env::temp_dir().join(format!("views-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let views = |name: &str| Views {
            mcap: None,
            bag: Some(LiveBag::create(&dir.join(name))),
            meta: Meta::new("test", "p", 0.0),
        };
        let mut t = ViewThread::start(views("one")).unwrap();
        for k in (0..5).chain(8..10) {
            t.row(&row(k), Some(1000.0));
        }
        t.episode(views("two"));
        for k in 0..3 {
            t.row(&row(k), Some(1000.0));
        }
        let done = t.finish();
        assert_eq!(done.dropped, 0);
        let counts: Vec<_> = done
            .rosbag2
            .into_iter()
            .map(|r| {
                r.map(|(p, c)| (p.file_name().unwrap().to_owned(), c))
                    .unwrap()
            })
            .collect();
        let (one, two) = (&counts[0].1, &counts[1].1);
        assert_eq!(
            (counts[0].0.to_str(), counts[1].0.to_str()),
            (Some("one"), Some("two"))
        );
        let n = |c: &BagCounts, t: &str| c.messages[&format!("/flexjoint/{t}")];
        // 10 seqs, 3 of them lost: episode start and end, 3 lost.
        assert_eq!(
            (
                one.rows,
                n(one, "measured_joint_states"),
                n(one, "incidents")
            ),
            (10, 7, 5)
        );
        assert_eq!((two.rows, n(two, "incidents")), (3, 2));
        assert!(dir.join("two/metadata.yaml").is_file());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
