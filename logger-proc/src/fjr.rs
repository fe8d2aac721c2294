//! `--record FILE`, `--mcap FILE` and `--rosbag2 DIR`: the loop's rows as
//! the logger assembles them from its four subscribers
//! ([`flexjoint_recording::assemble`], which says what is certain and what
//! is marked lost), written as a binary recording (docs/replay.md), as
//! MCAP for Foxglove and as a ROS 2 bag, live (docs/viewers.md).

use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::Duration;

use common::config::Config;
use common::msg::{PlantState, SensorSample, Telemetry, TorqueSample};
use flexjoint_export::{BagCounts, ExportError, McapCounts};

use crate::views::{LiveBag, LiveMcap, ViewThread, Views};
use flexjoint_recording::assemble::Assembler;
use flexjoint_recording::{Meta, RecordingError, Row, Trailer, Writer};

/// What the recorders wrote, a file per plant episode, or why they failed.
#[derive(Default)]
pub struct Written {
    pub fjr: Vec<Result<(PathBuf, Trailer), RecordingError>>,
    pub mcap: Vec<Result<(PathBuf, McapCounts), ExportError>>,
    pub rosbag2: Vec<Result<(PathBuf, BagCounts), ExportError>>,
    /// The views' thread: rows it had no room for, and how it was scheduled.
    pub views: Option<(u64, String)>,
}

impl Written {
    /// `later`'s files after these.
    fn extend(&mut self, later: Written) {
        self.fjr.extend(later.fjr);
        self.mcap.extend(later.mcap);
        self.rosbag2.extend(later.rosbag2);
    }
}

/// Where the recorders write the first episode.
#[derive(Clone, Debug, Default)]
pub struct Outputs {
    pub record: Option<PathBuf>,
    pub mcap: Option<PathBuf>,
    pub rosbag2: Option<PathBuf>,
}

impl Outputs {
    /// The n-th episode's (each beside the first's).
    fn episode(&self, n: u32) -> Outputs {
        let at = |p: &Option<PathBuf>| p.as_deref().map(|p| episode_path(p, n));
        Outputs {
            record: at(&self.record),
            mcap: at(&self.mcap),
            rosbag2: at(&self.rosbag2),
        }
    }
}

/// The n-th episode's file beside `first` (the first episode's).
pub fn episode_path(first: &Path, episode: u32) -> PathBuf {
    if episode <= 1 {
        return first.to_path_buf();
    }
    let stem = first
        .file_stem()
        .map_or("recording".into(), |s| s.to_string_lossy());
    let name = match first.extension() {
        Some(ext) => format!("{stem}.episode{episode}.{}", ext.to_string_lossy()),
        None => format!("{stem}.episode{episode}"),
    };
    first.with_file_name(name)
}

/// Why `--record` cannot start.
#[derive(Debug, thiserror::Error)]
pub enum FjrError {
    #[error("--record {}: {source}", path.display())]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("--config: {0}")]
    Config(#[from] common::config::ConfigError),
    #[error("--mcap: {0}")]
    Mcap(#[from] ExportError),
    #[error("--rosbag2: {0}")]
    Bag(ExportError),
    #[error("cannot start the thread of --mcap and --rosbag2: {0}")]
    Thread(std::io::Error),
}

/// The recording being written (`--record`, `--mcap` or both: the same
/// rows), a file (or two) per plant episode: a recording holds one
/// episode, whose header says where it starts, and a restarted plant
/// counts from seq 0 again. The first episode goes to the paths given,
/// the n-th to `<stem>.episode<n>.<ext>` beside them.
pub struct FjrOut {
    rows: Assembler,
    sinks: Sinks,
    /// What a new episode's files need.
    outputs: Outputs,
    prefix: String,
    cfg: Option<Config>,
    episode: u32,
    /// The files of the episodes before this one, finished.
    earlier: Written,
    /// `--mcap`, `--rosbag2`: their thread.
    views: Option<ViewThread>,
}

/// Where the settled rows go.
struct Sinks {
    /// `--record`, if asked for.
    path: Option<PathBuf>,
    /// Created at the start; the header goes in with the first row (the
    /// rate is known then).
    file: Option<File>,
    writer: Option<Writer>,
    /// The live views, until handed to their thread.
    views: Option<Views>,
    meta: Meta,
    error: Option<RecordingError>,
}

impl FjrOut {
    /// Creates the outputs (refused before anything is subscribed to).
    pub fn create(outputs: Outputs, prefix: &str, config: Option<&Path>) -> Result<Self, FjrError> {
        let cfg = config.map(Config::from_file).transpose()?;
        let mut sinks = Sinks::create(&outputs, prefix, cfg.as_ref())?;
        let views = sinks
            .views
            .take()
            .map(ViewThread::start)
            .transpose()
            .map_err(FjrError::Thread)?;
        Ok(Self {
            rows: Assembler::new(cfg.as_ref().map(|c| c.sim.rate)),
            sinks,
            outputs,
            prefix: prefix.to_string(),
            cfg,
            episode: 1,
            earlier: Written::default(),
            views,
        })
    }

    /// The plant episode being recorded, from 1.
    pub fn episode(&self) -> u32 {
        self.episode
    }

    /// Ends this episode's files at a plant restart (`s`, at or below the
    /// newest seq, is the new episode's first sample) and opens the next
    /// episode's. Its tail is unknown, as after a signal: the rows the
    /// buffers still held when the plant went are marked lost.
    /// A file that cannot be made fails that episode's recording, and is
    /// reported with it at the end.
    fn next_episode(&mut self, s: &SensorSample) {
        let n = self.episode + 1;
        let sinks = Sinks::for_episode(&self.outputs.episode(n), &self.prefix, self.cfg.as_ref());
        let rows = self.rows.next_episode(s);
        let old_rows = std::mem::replace(&mut self.rows, rows);
        let old_sinks = std::mem::replace(&mut self.sinks, sinks);
        // The old episode's last rows reach the views before the new views.
        self.earlier.extend(Self::finish_episode(
            old_rows,
            old_sinks,
            false,
            self.views.as_mut(),
        ));
        if let (Some(t), Some(v)) = (self.views.as_mut(), self.sinks.views.take()) {
            t.episode(v);
        }
        self.episode = n;
    }

    /// The longest sleep between drains that keeps the sensor buffer from
    /// overflowing, when the rate is known.
    pub fn max_poll(&self) -> Option<Duration> {
        self.rows.max_poll()
    }

    /// A sensor sample; at or below the newest seq it begins a new plant
    /// episode, and so the next episode's files.
    pub fn sensor(&mut self, s: &SensorSample) {
        if self.rows.begins_episode(s) {
            self.next_episode(s);
            common::say!(
                "logger-proc: the plant restarted (seq {} after {}): plant episode {} is recorded to {}",
                s.seq,
                self.rows_before(),
                self.episode(),
                self.paths_now()
            );
        }
        self.rows.sensor(s);
    }

    pub fn torque(&mut self, t: &TorqueSample) {
        self.rows.torque(t);
    }

    pub fn state(&mut self, p: &PlantState) {
        self.rows.state(p);
    }

    pub fn telemetry(&mut self, t: &Telemetry) {
        self.rows.telemetry(t);
    }

    /// After each drain of the four streams: writes the rows that are settled.
    pub fn end_drain(&mut self) {
        let rate = self.rows.rate();
        let (sinks, mut views) = (&mut self.sinks, self.views.as_mut());
        self.rows.end_drain(&mut |row| {
            sinks.write(rate, row);
            if let Some(v) = views.as_deref_mut() {
                v.row(row, rate);
            }
        });
    }

    /// Writes what is left and the trailers, every episode's files in
    /// order; `ended`: the loop sent END.
    pub fn finish(mut self, ended: bool) -> Written {
        let mut all = self.earlier;
        all.extend(Self::finish_episode(
            self.rows,
            self.sinks,
            ended,
            self.views.as_mut(),
        ));
        if let Some(t) = self.views {
            let views = t.finish();
            all.mcap = views.mcap;
            all.rosbag2 = views.rosbag2;
            all.views = Some((views.dropped, views.sched));
        }
        all
    }

    fn finish_episode(
        mut rows: Assembler,
        mut sinks: Sinks,
        ended: bool,
        mut views: Option<&mut ViewThread>,
    ) -> Written {
        let rate = rows.rate();
        rows.finish(ended, &mut |row| {
            sinks.write(rate, row);
            if let Some(v) = views.as_deref_mut() {
                v.row(row, rate);
            }
        });
        sinks.finish(rate)
    }

    /// The last sensor seq of the episode before (for what is said at a restart).
    fn rows_before(&self) -> String {
        self.earlier
            .fjr
            .last()
            .and_then(|r| r.as_ref().ok())
            .and_then(|(_, t)| t.last_seq())
            .map_or("an episode".into(), |s| format!("seq {s}"))
    }

    fn paths_now(&self) -> String {
        let now = self.outputs.episode(self.episode);
        [now.record, now.mcap, now.rosbag2]
            .into_iter()
            .flatten()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(" and ")
    }
}

impl Sinks {
    /// The first episode's sinks: a file that cannot be created refuses the run.
    fn create(outputs: &Outputs, prefix: &str, cfg: Option<&Config>) -> Result<Self, FjrError> {
        let mut sinks = Self::for_episode(outputs, prefix, cfg);
        if let Some(RecordingError::Write { path, source }) = sinks.error.take() {
            return Err(FjrError::Create { path, source });
        }
        if let Some(v) = sinks.views.as_mut() {
            if let Some(e) = v.mcap.as_mut().and_then(|m| m.error.take()) {
                return Err(FjrError::Mcap(e));
            }
            if let Some(e) = v.bag.as_mut().and_then(|b| b.error.take()) {
                return Err(FjrError::Bag(e));
            }
        }
        Ok(sinks)
    }

    /// A later episode's sinks: a file that cannot be created is this
    /// episode's error, said with the others at the end.
    fn for_episode(outputs: &Outputs, prefix: &str, cfg: Option<&Config>) -> Self {
        let (record, mcap) = (outputs.record.as_deref(), outputs.mcap.as_deref());
        let mut meta = Meta::new("logger-proc", prefix, 0.0);
        meta.scenario_toml = cfg.map(Config::to_toml);
        let (file, error) = match record.map(|path| (path, File::create(path))) {
            None => (None, None),
            Some((_, Ok(f))) => (Some(f), None),
            Some((path, Err(source))) => (
                None,
                Some(RecordingError::Write {
                    path: path.to_path_buf(),
                    source,
                }),
            ),
        };
        let mcap = mcap.map(LiveMcap::create);
        let bag = outputs.rosbag2.as_deref().map(LiveBag::create);
        Self {
            path: record.map(Path::to_path_buf),
            file,
            writer: None,
            views: (mcap.is_some() || bag.is_some()).then(|| Views {
                mcap,
                bag,
                meta: meta.clone(),
            }),
            meta,
            error,
        }
    }

    fn write(&mut self, rate: Option<f64>, row: &Row) {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
        }
        let Some(path) = &self.path else { return };
        if self.error.is_some() {
            return;
        }
        if self.writer.is_none() {
            let file = self.file.take().expect("the file until the header");
            match Writer::on_file(file, path, &self.meta) {
                Ok(w) => self.writer = Some(w),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
        if let Err(e) = self.writer.as_mut().expect("opened").push(row) {
            self.error = Some(e);
        }
    }

    fn finish(mut self, rate: Option<f64>) -> Written {
        if self.meta.rate_hz == 0.0 {
            self.meta.rate_hz = rate.unwrap_or(0.0);
        }
        Written {
            fjr: self
                .path
                .take()
                .map(|path| self.finish_fjr(path))
                .into_iter()
                .collect(),
            ..Written::default()
        }
    }

    fn finish_fjr(mut self, path: PathBuf) -> Result<(PathBuf, Trailer), RecordingError> {
        if self.writer.is_none() && self.error.is_none() {
            // No sample at all: an empty recording, whole.
            let file = self.file.take().expect("the file until the header");
            self.writer = Some(Writer::on_file(file, &path, &self.meta)?);
        }
        if let Some(e) = self.error {
            return Err(e);
        }
        let trailer = self.writer.expect("opened").finish()?;
        Ok((path, trailer))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use common::channel::{LOOP_MAX_BUFFER, OBSERVER_BUFFER};

    fn out(name: &str) -> FjrOut {
        let dir = std::env::temp_dir().join(format!("fjr-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let outputs = Outputs {
            record: Some(dir.join(name)),
            ..Outputs::default()
        };
        FjrOut::create(outputs, "p", None).unwrap()
    }

    fn sample(seq: u64) -> SensorSample {
        SensorSample {
            seq,
            sim_time: seq as f64 * 1e-3,
            y: seq as f64,
            ..Default::default()
        }
    }

    /// One cycle as the loop publishes it: sample, answer unless skipped, state.
    fn cycle(o: &mut FjrOut, seq: u64, answered: bool) {
        o.sensor(&sample(seq));
        if answered {
            o.torque(&TorqueSample {
                seq,
                u: seq as f64,
                ..Default::default()
            });
            o.telemetry(&Telemetry {
                seq,
                u: seq as f64,
                ..Default::default()
            });
        }
        o.state(&PlantState {
            seq,
            ..Default::default()
        });
    }

    fn rows(path: &Path) -> Vec<Row> {
        let rec = flexjoint_recording::Recording::open(path).unwrap();
        rec.rows().unwrap().map(Result::unwrap).collect()
    }

    #[test]
    fn unanswered_seqs_are_certain_and_coasting_is_counted() {
        let mut o = out("a.fjr");
        for k in 0..10 {
            cycle(&mut o, k, k != 4 && k != 5);
            o.end_drain();
        }
        let (path, t) = o.finish(true).fjr.remove(0).unwrap();
        assert_eq!((t.rows, t.answered, t.lost), (10, 8, 0));
        let r = rows(&path);
        assert_eq!(r[6].coasted, 2);
        assert!(!r[4].answered() && !r[4].lost());
        let rec = flexjoint_recording::Recording::open(&path).unwrap();
        assert_eq!(rec.meta.rate_hz, 1000.0, "measured from sim_time");
    }

    #[test]
    fn a_full_buffer_makes_the_seqs_before_it_uncertain() {
        let mut o = out("b.fjr");
        cycle(&mut o, 0, true);
        o.end_drain();
        // One drain with a full telemetry and torque buffer, starting at 100:
        // 1..=99 may have been answered and lost.
        for k in 100..100 + LOOP_MAX_BUFFER as u64 {
            o.torque(&TorqueSample {
                seq: k,
                ..Default::default()
            });
        }
        for k in 100..100 + OBSERVER_BUFFER as u64 {
            o.telemetry(&Telemetry {
                seq: k,
                ..Default::default()
            });
        }
        for k in 1..100 + OBSERVER_BUFFER as u64 {
            o.sensor(&sample(k));
            o.state(&PlantState {
                seq: k,
                ..Default::default()
            });
        }
        o.end_drain();
        let (path, t) = o.finish(true).fjr.remove(0).unwrap();
        let r = rows(&path);
        assert!(r[0].answered() && !r[0].lost());
        assert!(r[1].lost() && r[99].lost(), "{:?}", r[1]);
        assert_eq!(t.lost, 99);
        // Torque lost past its 64 but telemetry there: answered, not lost.
        assert!(r[200].complete_answer() && !r[200].lost());
    }

    #[test]
    fn an_answer_without_its_telemetry_is_lost_and_the_tail_after_a_stop_too() {
        let mut o = out("c.fjr");
        cycle(&mut o, 0, true);
        o.sensor(&sample(1));
        o.torque(&TorqueSample {
            seq: 1,
            ..Default::default()
        });
        o.state(&PlantState {
            seq: 1,
            ..Default::default()
        });
        o.sensor(&sample(2));
        o.end_drain();
        // Stopped by a signal: seq 2's answer may still have been on its way.
        let (path, _) = o.finish(false).fjr.remove(0).unwrap();
        let r = rows(&path);
        assert_eq!(
            r.iter().map(Row::lost).collect::<Vec<_>>(),
            [false, true, true]
        );
    }

    /// The sensor sample of `seq` in a plant episode whose clock starts at `t0` (ns).
    fn sense(o: &mut FjrOut, seq: u64, t0: u64) {
        o.sensor(&SensorSample {
            seq,
            t_sample_ns: t0 + seq * 1_000_000,
            sim_time: seq as f64 * 1e-3,
            ..Default::default()
        });
    }

    /// The rest of that cycle: the answer (u = `u0` + seq, so that rows
    /// tell the episodes apart), its telemetry, the plant's state.
    fn answer(o: &mut FjrOut, seq: u64, t0: u64, u0: f64) {
        let t = t0 + seq * 1_000_000;
        o.torque(&TorqueSample {
            seq,
            t_sample_ns: t,
            u: u0 + seq as f64,
            ..Default::default()
        });
        o.telemetry(&Telemetry {
            seq,
            t_recv_ns: t + 10,
            u: u0 + seq as f64,
            ..Default::default()
        });
        o.state(&PlantState {
            seq,
            t_sample_ns: t,
            ..Default::default()
        });
    }

    #[test]
    fn a_restarted_plant_is_recorded_to_a_file_of_its_own_without_the_old_episodes_rows() {
        let mut o = out("restart.fjr");
        let (t1, t2) = (1_000_000_000, 5_000_000_000);
        for k in 0..50 {
            sense(&mut o, k, t1);
            answer(&mut o, k, t1, 0.0);
            o.end_drain();
        }
        // The plant restarts at seq 0; the drain that brings its first
        // sample still brings an old answer and its telemetry (seq 5, in
        // the observer's deeper buffers), and the new controller never
        // answers seq 5: the old answer must not pass for it.
        sense(&mut o, 0, t2);
        assert_eq!(o.episode(), 2);
        o.torque(&TorqueSample {
            seq: 5,
            t_sample_ns: t1 + 5_000_000,
            u: 5.0,
            ..Default::default()
        });
        o.telemetry(&Telemetry {
            seq: 5,
            t_recv_ns: t1 + 5_000_010,
            u: 5.0,
            ..Default::default()
        });
        answer(&mut o, 0, t2, 1000.0);
        o.end_drain();
        for k in 1..30 {
            sense(&mut o, k, t2);
            if k == 5 {
                o.state(&PlantState {
                    seq: k,
                    t_sample_ns: t2 + k * 1_000_000,
                    ..Default::default()
                });
            } else {
                answer(&mut o, k, t2, 1000.0);
            }
            o.end_drain();
        }
        let w = o.finish(true);
        assert_eq!(w.fjr.len(), 2, "a recording per plant episode");
        let (first, e1) = w.fjr[0].as_ref().unwrap();
        let (second, e2) = w.fjr[1].as_ref().unwrap();
        assert_eq!(second.file_name().unwrap(), "restart.episode2.fjr");
        assert_eq!((e1.first_seq, e1.last_seq()), (0, Some(49)));
        assert_eq!(
            (e2.first_seq, e2.last_seq(), e2.answered, e2.lost),
            (0, Some(29), 29, 0)
        );
        let old = rows(first);
        assert!(old.iter().all(|r| r.answered() && r.u < 50.0));
        let new = rows(second);
        assert_eq!(new.len(), 30);
        assert!(
            !new[5].answered(),
            "seq 5 of the new episode went unanswered"
        );
        assert!(
            new.iter()
                .enumerate()
                .all(|(k, r)| r.seq == k as u64 && (k == 5 || r.u == 1000.0 + k as f64)),
            "the new episode's rows hold only its own answers"
        );
    }
}
