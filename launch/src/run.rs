//! A loop as a value: [`Launch`] (what to run) starts a [`RunningLoop`]
//! (the processes), whose end is a [`Finished`] (what they recorded, as one
//! summary).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::report::{self, PairSummary};
use common::rt::Environment;
use common::sim::Row;
use common::spec::LoopSpec;
use common::stats::Summary;
use flexjoint_measure::pingpong;
use flexjoint_recording::Meta;

use crate::peers::{Binaries, Peer, Tether};
use crate::wait::Ended;
use crate::{core_arg, folder, logger, peers, record, summarize, wait};
use crate::{LaunchError, Problem, SummaryError, WriteError};

/// One process of the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Plant,
    Controller,
    Logger,
}

impl Role {
    /// Its binary's name.
    pub fn name(self) -> &'static str {
        match self {
            Role::Plant => "plant-proc",
            Role::Controller => "controller-proc",
            Role::Logger => "logger-proc",
        }
    }
}

/// What to run: a [`LoopSpec`] and how to launch it. Nothing starts before
/// [`Launch::start`] (or [`Launch::run`]).
#[derive(Clone, Debug)]
pub struct Launch {
    spec: LoopSpec,
    out: Option<(&'static str, PathBuf)>,
    label: String,
    logger: bool,
    record: bool,
    mcap: Option<PathBuf>,
    rosbag2: Option<PathBuf>,
    rss_every: Duration,
    pingpong: u64,
    plant_flags: Vec<String>,
    controller_flags: Vec<String>,
    logger_flags: Vec<String>,
    binaries: Option<Binaries>,
    tether: Tether,
}

impl Launch {
    /// The loop `spec`, with no logger, no recording and no ping-pong, its
    /// results in a fresh folder under `runs/`.
    pub fn new(spec: LoopSpec) -> Self {
        Self {
            spec,
            out: None,
            label: "launch".into(),
            logger: false,
            record: false,
            mcap: None,
            rosbag2: None,
            rss_every: Duration::from_secs(5),
            pingpong: 0,
            plant_flags: Vec::new(),
            controller_flags: Vec::new(),
            logger_flags: Vec::new(),
            binaries: None,
            tether: Tether::Free,
        }
    }

    /// The results folder (created if missing).
    pub fn out(self, dir: impl Into<PathBuf>) -> Self {
        self.out_as("results folder", dir)
    }

    /// The results folder, named `what` in errors (`--out`).
    pub fn out_as(mut self, what: &'static str, dir: impl Into<PathBuf>) -> Self {
        self.out = Some((what, dir.into()));
        self
    }

    /// The name the launcher's own messages on stderr begin with.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// Also start logger-proc, subscribed before the loop starts.
    pub fn logger(mut self, on: bool) -> Self {
        self.logger = on;
        self
    }

    /// Record every cycle into `<out>/recording.fjr` for `bench replay`.
    pub fn record(mut self, on: bool) -> Self {
        self.record = on;
        self
    }

    /// Also write the loop as MCAP into `path` while it runs (logger-proc
    /// `--mcap`, so a logger is started): Foxglove opens it, and a reader
    /// sees it grow (docs/viewers.md).
    pub fn mcap(mut self, path: impl Into<PathBuf>) -> Self {
        let path = path.into();
        // The logger runs in the results folder: a relative path is the caller's.
        self.mcap = Some(std::path::absolute(&path).unwrap_or(path));
        self.logger = true;
        self
    }

    /// Also write the loop as a ROS 2 bag into the folder `dir` while it
    /// runs (logger-proc `--rosbag2`, so a logger is started): `ros2 bag
    /// play` and rosbags read it (docs/viewers.md).
    pub fn rosbag2(mut self, dir: impl Into<PathBuf>) -> Self {
        let dir = dir.into();
        self.rosbag2 = Some(std::path::absolute(&dir).unwrap_or(dir));
        self.logger = true;
        self
    }

    /// How often each process's resident memory is sampled, from outside.
    pub fn rss_every(mut self, every: Duration) -> Self {
        self.rss_every = every;
        self
    }

    /// Before the loop, `rounds` round trips of a bare iceoryx2 ping-pong of
    /// the same payloads on the same cores, paced like the loop and back to
    /// back (0: none).
    pub fn pingpong(mut self, rounds: u64) -> Self {
        self.pingpong = rounds;
        self
    }

    /// Extra flags for plant-proc (tests: `--inject-late-wake-us 900`).
    pub fn plant_flags<S: Into<String>>(mut self, flags: impl IntoIterator<Item = S>) -> Self {
        self.plant_flags = flags.into_iter().map(Into::into).collect();
        self
    }

    /// Extra flags for controller-proc (tests: `--inject-delay-us 800`).
    pub fn controller_flags<S: Into<String>>(mut self, flags: impl IntoIterator<Item = S>) -> Self {
        self.controller_flags = flags.into_iter().map(Into::into).collect();
        self
    }

    /// Extra flags for logger-proc (`--record <out>/logger.fjr`).
    pub fn logger_flags<S: Into<String>>(mut self, flags: impl IntoIterator<Item = S>) -> Self {
        self.logger_flags = flags.into_iter().map(Into::into).collect();
        self
    }

    /// Whether the processes outlive the launcher ([`Tether`]: by default
    /// they do, and finish their run).
    pub fn tether(mut self, tether: Tether) -> Self {
        self.tether = tether;
        self
    }

    /// Other binaries than the workspace's own (a plant of the user's).
    pub fn binaries(mut self, binaries: Binaries) -> Self {
        self.binaries = Some(binaries);
        self
    }

    /// Checks the spec as both processes will, prepares the folder, runs
    /// the ping-pong, and starts the logger and then the loop (the
    /// controller first: the plant waits for it).
    pub fn start(mut self) -> Result<RunningLoop, LaunchError> {
        self.spec.scenario.validate()?;
        // Once for both processes, before the spec is written for them.
        self.spec.choose_wait();
        let period_ns = self.spec.check()?.period_ns;
        let bins = match self.binaries {
            Some(b) => b,
            None => Binaries::find(self.logger)?,
        };
        let (what, out) = self
            .out
            .unwrap_or_else(|| ("results folder", folder::fresh_run_dir("loop")));
        folder::prepare(what, &out, &self.spec)?;
        let mut unwritten = Vec::new();
        let pingpong = match self.pingpong {
            0 => None,
            n => Some(run_pingpong(
                &self.spec,
                n,
                period_ns,
                &out,
                &self.label,
                &mut unwritten,
            )?),
        };
        common::rt::install_stop_handler();
        let environment = Environment::probe();
        let steal_before = common::rt::steal_ms_by_core();
        let started = Instant::now();
        let mut peers = Vec::new();
        if let (true, Some(bin)) = (self.logger, &bins.logger) {
            // The scenario goes with a live view, for its yr.
            let views = [("--mcap", &self.mcap), ("--rosbag2", &self.rosbag2)];
            let config = views.iter().any(|(_, p)| p.is_some()).then(|| {
                [
                    "--config".to_string(),
                    out.join(common::report::CONFIG).display().to_string(),
                ]
            });
            let mcap: Vec<String> = views
                .iter()
                .filter_map(|(flag, p)| {
                    p.as_ref()
                        .map(|p| [flag.to_string(), p.display().to_string()])
                })
                .flatten()
                .chain(config.into_iter().flatten())
                .chain(self.logger_flags.iter().cloned())
                .collect();
            peers.push(logger::start_logger(
                bin,
                &self.spec.prefix,
                &out,
                &mcap,
                self.tether,
            )?);
        }
        let recording = self.record.then(|| record::meta(&self.label, &self.spec));
        peers.extend(peers::start_loop(
            &bins,
            &out,
            &self.controller_flags,
            &self.plant_flags,
            self.record.then(|| record::flags(&out)),
            self.tether,
        )?);
        Ok(RunningLoop {
            spec: self.spec,
            out,
            label: self.label,
            logger: self.logger,
            rss_every: self.rss_every,
            peers,
            started,
            // The RSS samples and the time limit count from the loop's
            // start, not the logger's: the first sample must find every
            // shared-memory slot the logger reads already touched.
            loop_started: Instant::now(),
            steal_before,
            environment,
            recording,
            pingpong,
            unwritten,
            stop_sent: false,
        })
    }

    /// [`Launch::start`], then [`RunningLoop::wait`] without a progress.
    pub fn run(self) -> Result<Finished, LaunchError> {
        Ok(self.start()?.wait(&mut |_| {}))
    }
}

/// The ping-pong before the loop: paced like it, then back to back.
fn run_pingpong(
    spec: &LoopSpec,
    rounds: u64,
    period_ns: u64,
    out: &Path,
    label: &str,
    unwritten: &mut Vec<String>,
) -> Result<(Summary, Summary), LaunchError> {
    let mut both = Vec::new();
    for (name, pace) in report::PINGPONG_HISTOGRAMS.into_iter().zip([period_ns, 0]) {
        let h = pingpong::measure(
            &spec.prefix,
            core_arg(spec.cores.plant),
            core_arg(spec.cores.controller),
            spec.warmup_cycles,
            rounds,
            pace,
            spec.wait,
        )?;
        let path = out.join(format!("{name}.hgrm"));
        attempt(label, &path, unwritten, || {
            report::write_hgrm(out, name, &h).map_err(WriteError::at(&path))
        });
        both.push(h.summary());
    }
    Ok((both[0], both[1]))
}

/// Writes one file whole or not at all; on failure says why on stderr and
/// keeps its path for the final error.
pub fn attempt<E: std::fmt::Display>(
    label: &str,
    path: &Path,
    unwritten: &mut Vec<String>,
    write: impl FnOnce() -> Result<(), E>,
) {
    if let Err(e) = report::write_whole(path, write) {
        eprintln!("{label}: error: {e}");
        unwritten.push(path.display().to_string());
    }
}

/// The loop's processes, running.
pub struct RunningLoop {
    spec: LoopSpec,
    out: PathBuf,
    label: String,
    logger: bool,
    rss_every: Duration,
    peers: Vec<Peer>,
    started: Instant,
    loop_started: Instant,
    steal_before: Vec<f64>,
    environment: Environment,
    recording: Option<Meta>,
    pingpong: Option<(Summary, Summary)>,
    unwritten: Vec<String>,
    /// [`RunningLoop::stop`] was called: exit 130 is the end asked for.
    stop_sent: bool,
}

impl RunningLoop {
    /// Where the run's files go.
    pub fn out(&self) -> &Path {
        &self.out
    }

    pub fn spec(&self) -> &LoopSpec {
        &self.spec
    }

    /// The process id of `role`, while it is one of this run's.
    pub fn pid(&self, role: Role) -> Option<u32> {
        self.peer(role).map(|p| p.child.id())
    }

    /// Sends SIGKILL to `role` (a crash, as the loop's fault tests make
    /// one); the others see it go and go on as they would.
    pub fn kill(&mut self, role: Role) -> Result<(), LaunchError> {
        let p = self
            .peers
            .iter_mut()
            .find(|p| p.name == role.name())
            .ok_or(LaunchError::NotInRun(role.name()))?;
        p.child.kill().map_err(|source| LaunchError::Signal {
            what: role.name(),
            source,
        })
    }

    /// Kills `role` if it still runs, waits for it, and starts it again
    /// with the same binary and flags (the replacement a supervisor would
    /// start); returns its new process id. Its log in the folder goes on
    /// after a line that says so, and what the earlier one said stays in
    /// [`ProcessLog::earlier`].
    pub fn restart(&mut self, role: Role) -> Result<u32, LaunchError> {
        let p = self
            .peers
            .iter_mut()
            .find(|p| p.name == role.name())
            .ok_or(LaunchError::NotInRun(role.name()))?;
        peers::restart(p, &self.out, None)?;
        Ok(p.child.id())
    }

    /// [`RunningLoop::restart`], with the new process's output files in
    /// `dir` instead of the run's folder (its stderr still goes on in the
    /// run's log): each life of a process keeps its own record.
    pub fn restart_in(&mut self, role: Role, dir: &Path) -> Result<u32, LaunchError> {
        std::fs::create_dir_all(dir).map_err(|source| LaunchError::Start {
            what: format!("creating {}", dir.display()),
            source,
        })?;
        let out = self.out.clone();
        let p = self.peer_mut(role)?;
        peers::restart(p, &out, Some(dir))?;
        Ok(p.child.id())
    }

    /// SIGSTOP to `role` (frozen: a hung process, a debugger);
    /// [`RunningLoop::resume`] undoes it.
    pub fn pause(&mut self, role: Role) -> Result<(), LaunchError> {
        self.signal(role, libc::SIGSTOP)
    }

    /// SIGCONT to `role`.
    pub fn resume(&mut self, role: Role) -> Result<(), LaunchError> {
        self.signal(role, libc::SIGCONT)
    }

    /// Puts a file-size limit on the running `role` (prlimit(2) of
    /// RLIMIT_FSIZE; none: lifted): past it a write fails with EFBIG, as on
    /// a full disk (the loop's processes ignore SIGXFSZ).
    pub fn limit_file_size(&mut self, role: Role, bytes: Option<u64>) -> Result<(), LaunchError> {
        let pid = self.peer_mut(role)?.child.id();
        let mut old = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        let fail = |source| LaunchError::Signal {
            what: role.name(),
            source,
        };
        // SAFETY: prlimit(2) on our own child with valid pointers.
        if unsafe { libc::prlimit(pid as i32, libc::RLIMIT_FSIZE, std::ptr::null(), &mut old) } != 0
        {
            return Err(fail(std::io::Error::last_os_error()));
        }
        let new = libc::rlimit {
            rlim_cur: bytes.map_or(old.rlim_max, |b| b.min(old.rlim_max)),
            rlim_max: old.rlim_max,
        };
        // SAFETY: as above.
        if unsafe { libc::prlimit(pid as i32, libc::RLIMIT_FSIZE, &new, std::ptr::null_mut()) } != 0
        {
            return Err(fail(std::io::Error::last_os_error()));
        }
        Ok(())
    }

    fn signal(&mut self, role: Role, sig: libc::c_int) -> Result<(), LaunchError> {
        let pid = self.peer_mut(role)?.child.id();
        // SAFETY: plain kill(2) on our own child (not yet waited for).
        if unsafe { libc::kill(pid as i32, sig) } != 0 {
            return Err(LaunchError::Signal {
                what: role.name(),
                source: std::io::Error::last_os_error(),
            });
        }
        Ok(())
    }

    fn peer_mut(&mut self, role: Role) -> Result<&mut Peer, LaunchError> {
        self.peers
            .iter_mut()
            .find(|p| p.name == role.name())
            .ok_or(LaunchError::NotInRun(role.name()))
    }

    /// SIGINT to every process of the run (what Ctrl-C does): the clean
    /// end of a run until stopped. Their exit 130 is then no failure.
    pub fn stop(&mut self) {
        for p in &self.peers {
            // SAFETY: plain kill(2) on our own child.
            unsafe { libc::kill(p.child.id() as i32, libc::SIGINT) };
        }
        self.stop_sent = true;
    }

    fn peer(&self, role: Role) -> Option<&Peer> {
        self.peers.iter().find(|p| p.name == role.name())
    }

    /// Waits for every process without disturbing them (blocked in
    /// waitpid(2); `on_tick` is told the time since the loop started, at
    /// most once a second on a terminal), then reads what they recorded
    /// into one summary. SIGINT/SIGTERM are forwarded to the processes; a
    /// run of fixed length still going 60 s past its end is killed.
    pub fn wait(mut self, on_tick: &mut dyn FnMut(Duration)) -> Finished {
        let limit = if self.spec.until_stopped {
            Duration::MAX
        } else {
            Duration::from_secs_f64(self.spec.scenario.sim.duration + 60.0)
        };
        wait::wait_for_peers(
            &mut self.peers,
            self.loop_started,
            limit,
            self.rss_every,
            on_tick,
        );
        let ended = Ended::collect(
            &self.label,
            self.stop_sent,
            &mut self.peers,
            &self.out,
            self.started,
            &self.steal_before,
            &mut self.unwritten,
        );
        if let Some(meta) = self.recording.take() {
            let cycles = record::cycles_bound(&self.spec, self.loop_started.elapsed());
            record::merge(&self.label, &self.out, meta, cycles, &mut self.unwritten);
        }
        let summary = summarize::summarize(
            &self.label,
            &self.spec,
            &self.out,
            self.environment.clone(),
            &ended,
            self.pingpong,
            self.logger,
        );
        let (summary, rows) = match summary {
            Ok((s, rows)) => (Ok(s), rows),
            Err(e) => (Err(e), Vec::new()),
        };
        Finished {
            out: self.out,
            label: self.label,
            summary,
            rows,
            logs: self
                .peers
                .iter()
                .map(|p| ProcessLog {
                    name: p.name,
                    status: p.status_text(),
                    stderr: p.stderr(),
                    earlier: p.earlier.clone(),
                })
                .collect(),
            ended,
            unwritten: self.unwritten,
        }
    }
}

/// What one process said on stderr, kept in memory (its log in the folder
/// may be missing: a full disk).
#[derive(Clone, Debug)]
pub struct ProcessLog {
    pub name: &'static str,
    /// `exit status 0`, `killed by signal 9`.
    pub status: String,
    pub stderr: String,
    /// Earlier runs of it ([`RunningLoop::restart`]): status and stderr.
    pub earlier: Vec<(String, String)>,
}

/// A run that ended: its summary (or why there is none), the joined
/// trajectory, and what went wrong.
#[derive(Debug)]
pub struct Finished {
    pub out: PathBuf,
    label: String,
    pub summary: Result<PairSummary, SummaryError>,
    /// The joined trajectory; empty without the plant's record.
    pub rows: Vec<Row>,
    pub ended: Ended,
    pub logs: Vec<ProcessLog>,
    /// Files of the launcher's that could not be written (why: on stderr).
    pub unwritten: Vec<String>,
}

impl Finished {
    /// Writes summary.json and trajectory.csv, each whole or not at all.
    pub fn write_files(&mut self) {
        let Ok(summary) = &self.summary else { return };
        let path = self.out.join(report::PAIR_SUMMARY);
        attempt(&self.label, &path, &mut self.unwritten, || {
            report::write_json(&path, summary).map_err(WriteError::at(&path))
        });
        // Without the plant's trajectory there is nothing to join.
        if !self.rows.is_empty() {
            let path = self.out.join(report::PAIR_TRAJECTORY);
            attempt(&self.label, &path, &mut self.unwritten, || {
                report::write_trajectory_csv(&path, &self.rows).map_err(WriteError::at(&path))
            });
        }
    }

    /// Whether anything went wrong (then the processes' logs say why).
    pub fn went_wrong(&self) -> bool {
        self.summary.is_err()
            || !self.ended.failed.is_empty()
            || !self.ended.missing.is_empty()
            || !self.unwritten.is_empty()
    }

    /// Ok when every process ended well and every file was written;
    /// [`LaunchError::Stopped`] after a stop by a signal with nothing else
    /// wrong; [`LaunchError::Failed`] naming each problem otherwise.
    pub fn outcome(&self) -> Result<(), LaunchError> {
        let mut problems = self.ended.failed.clone();
        let not_written: Vec<String> = self
            .ended
            .missing
            .iter()
            .chain(&self.unwritten)
            .cloned()
            .collect();
        if !not_written.is_empty() {
            problems.push(Problem::NotWritten(not_written));
        }
        let out = self.out.clone();
        match (problems.is_empty(), self.ended.stopped) {
            (true, true) => Err(LaunchError::Stopped { out }),
            (true, false) => Ok(()),
            (false, _) => Err(LaunchError::Failed { problems, out }),
        }
    }
}
