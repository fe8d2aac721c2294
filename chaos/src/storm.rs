//! The schedule acted out on a running loop: each injection begins and
//! ends at its time on the loop's clock, through the launcher's handles
//! (pause, kill, restart into a fresh folder, a file-size limit) or a
//! process of its own (load, a rogue peer). What was done, and when on
//! CLOCK_MONOTONIC (the clock of every stamp on the wire), is kept for the
//! books.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use flexjoint_launch::{LaunchError, Role, RunningLoop, Tether};
use serde::{Deserialize, Serialize};

use crate::lives::ResourceWatch;
use crate::schedule::{Disruption, Injection, Schedule};

/// One injection as it was acted out: its kind and, after a restart, the
/// life it began, carried to the books and the report as they are.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Done {
    pub id: usize,
    pub kind: Disruption,
    /// CLOCK_MONOTONIC (ns) when it began and ended (0: never).
    pub began_ns: u64,
    pub ended_ns: u64,
    /// The life a restart began (its folder's name in chaos.json).
    pub restarted_in: Option<Episode>,
    /// What went wrong doing it (the fault could not be injected).
    pub error: Option<String>,
    /// A rogue peer: how it ended and the line that named its refusal.
    pub rogue_exit: Option<String>,
    pub rogue_said: Option<String>,
    /// A rogue peer's end, judged where it was seen.
    #[serde(default)]
    pub rogue_end: Option<RogueEnd>,
    /// A helper process's id (load, a rogue peer).
    pub pid: Option<u32>,
}

impl Done {
    fn new(inj: &Injection) -> Self {
        Self {
            id: inj.id,
            kind: inj.kind,
            began_ns: 0,
            ended_ns: 0,
            restarted_in: None,
            error: None,
            rogue_exit: None,
            rogue_said: None,
            rogue_end: None,
            pid: None,
        }
    }

    /// It began (an injection past the run's end, or after a stop, never did).
    pub fn began(&self) -> bool {
        self.began_ns != 0
    }
}

/// The n-th life of one of the loop's processes (1: the first). Written
/// as its folder's name (`plant-2`, `logger-3`), which is where it wrote.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct Episode {
    pub role: Role,
    pub n: usize,
}

impl Episode {
    pub fn new(role: Role, n: usize) -> Self {
        Self { role, n }
    }

    /// Its folder's name: the process's name without `-proc`, and `n`.
    pub fn dir_name(self) -> String {
        let name = self.role.name().trim_end_matches("-proc");
        format!("{name}-{}", self.n)
    }
}

impl std::fmt::Display for Episode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.dir_name())
    }
}

impl From<Episode> for String {
    fn from(e: Episode) -> String {
        e.dir_name()
    }
}

impl TryFrom<String> for Episode {
    type Error = String;
    /// Only to read chaos.json back: a run knows its episodes as values.
    fn try_from(s: String) -> Result<Self, String> {
        let (name, n) = s
            .rsplit_once('-')
            .ok_or_else(|| format!("'{s}': no episode"))?;
        let role = [Role::Plant, Role::Controller, Role::Logger]
            .into_iter()
            .find(|r| r.name().trim_end_matches("-proc") == name)
            .ok_or_else(|| format!("'{s}': no process of the loop"))?;
        let n = n.parse().map_err(|_| format!("'{s}': no life number"))?;
        Ok(Self { role, n })
    }
}

/// How a rogue controller or plant ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RogueEnd {
    /// It exited with an error, saying its role was held on the prefix
    /// ([`common::channel::Role::refused_on`]): what must happen.
    Refused,
    /// It ran, or ended for another reason than the refusal.
    NotRefused,
}

/// Why a fault could not be injected (or lifted).
#[derive(Debug, thiserror::Error)]
pub enum InjectError {
    #[error(transparent)]
    Launch(#[from] LaunchError),
    #[error("cannot start {program}: {source}")]
    Spawn {
        program: String,
        #[source]
        source: std::io::Error,
    },
}

/// A process of the storm's own (load, a rogue peer) while it runs.
struct Helper {
    child: Child,
    /// Freeze it once it subscribed (a subscriber that never reads).
    freeze_at: Option<Instant>,
}

/// The storm's state between its actions.
pub struct Storm<'a> {
    pub run: RunningLoop,
    schedule: &'a Schedule,
    bench: PathBuf,
    logger_bin: PathBuf,
    controller_bin: PathBuf,
    plant_bin: PathBuf,
    pub done: Vec<Done>,
    helpers: Vec<Option<Helper>>,
    pub watch: ResourceWatch,
}

/// Which action of an injection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Edge {
    Begin,
    End,
}

impl<'a> Storm<'a> {
    pub fn new(run: RunningLoop, schedule: &'a Schedule, bench: PathBuf, slack_kb: u64) -> Self {
        let dir = bench.parent().map(Path::to_path_buf).unwrap_or_default();
        let n = schedule.injections.len();
        let watch = ResourceWatch::new(&run).slack_kb(slack_kb);
        Self {
            run,
            schedule,
            logger_bin: dir.join("logger-proc"),
            controller_bin: dir.join("controller-proc"),
            plant_bin: dir.join("plant-proc"),
            bench,
            done: schedule.injections.iter().map(Done::new).collect(),
            helpers: (0..n).map(|_| None).collect(),
            watch,
        }
    }

    /// Acts the schedule out from `start` (the loop's start) until its
    /// duration, or until SIGINT/SIGTERM; samples every process's
    /// resources once a second. Returns whether it was stopped early.
    pub fn blow(&mut self, start: Instant, on_line: &mut dyn FnMut(&str)) -> bool {
        let mut edges: Vec<(f64, Edge, usize)> = Vec::new();
        for inj in &self.schedule.injections {
            edges.push((inj.at_s, Edge::Begin, inj.id));
            edges.push((inj.end_s(), Edge::End, inj.id));
        }
        // An end before a begin at the same instant (a pair that touches).
        edges.sort_by(|a, b| {
            a.0.total_cmp(&b.0)
                .then((a.1 == Edge::Begin).cmp(&(b.1 == Edge::Begin)))
        });
        let end = Duration::from_secs_f64(self.schedule.duration_s);
        let mut next_sample = Duration::ZERO;
        let mut i = 0;
        loop {
            if common::rt::stop_requested() {
                return true;
            }
            let now = start.elapsed();
            if now >= next_sample {
                let quiet = self.no_peer_in_flux();
                for v in self.watch.sample(&self.run, quiet) {
                    on_line(&v);
                }
                next_sample = now + Duration::from_secs(1);
            }
            self.tend_helpers();
            while i < edges.len() && Duration::from_secs_f64(edges[i].0) <= now {
                let (_, edge, id) = edges[i];
                if let Some(line) = self.act(edge, id) {
                    on_line(&line);
                }
                i += 1;
            }
            if now >= end && i == edges.len() {
                return false;
            }
            let next_edge = edges.get(i).map_or(end, |e| Duration::from_secs_f64(e.0));
            let wake = next_edge.min(next_sample).min(end).max(now);
            std::thread::sleep((wake - now).min(Duration::from_millis(100)));
        }
    }

    /// No process of the loop is dead or being replaced and no rogue is
    /// about, nor was in the last second: a peer's connections are then
    /// what they settle to (a dead peer's stay until the next process's
    /// start removes its node).
    fn no_peer_in_flux(&self) -> bool {
        use Disruption::*;
        let now = common::rt::now_ns();
        !self.done.iter().any(|d| {
            let flux = matches!(
                d.kind,
                ControllerKill
                    | PlantKill
                    | LoggerKill
                    | LoggerDiskFull
                    | RogueController
                    | RoguePlant
                    | RogueSubscriber
                    | RoguePublisher
                    | RogueChurn
            );
            flux && d.began_ns != 0 && (d.ended_ns == 0 || now < d.ended_ns + 1_000_000_000)
        })
    }

    /// Ends every fault still on (a stop by a signal): frozen processes
    /// thawed, limits lifted, killed ones restarted, helpers ended.
    pub fn calm(&mut self) {
        for id in 0..self.done.len() {
            let d = &self.done[id];
            if d.began_ns != 0 && d.ended_ns == 0 {
                let _ = self.act(Edge::End, id);
            }
        }
        for h in self.helpers.iter_mut().flatten() {
            let _ = h.child.kill();
            let _ = h.child.wait();
        }
    }

    /// The loop, what was done, and each life's resources.
    pub fn finish(self) -> (RunningLoop, Vec<Done>, ResourceWatch) {
        (self.run, self.done, self.watch)
    }

    fn injection(&self, id: usize) -> Injection {
        self.schedule.injections[id]
    }

    /// Does one edge of injection `id`; a line to print.
    fn act(&mut self, edge: Edge, id: usize) -> Option<String> {
        let inj = self.injection(id);
        let now = common::rt::now_ns();
        let result = match edge {
            Edge::Begin => self.begin(&inj),
            Edge::End => self.end(&inj),
        };
        let d = &mut self.done[id];
        match edge {
            Edge::Begin => d.began_ns = now,
            Edge::End => d.ended_ns = now,
        }
        match result {
            Ok(()) => None,
            Err(e) => {
                let line = format!("fault #{id} {}: {e}", inj.kind);
                d.error.get_or_insert(e.to_string());
                Some(line)
            }
        }
    }

    fn begin(&mut self, inj: &Injection) -> Result<(), InjectError> {
        use Disruption::*;
        match inj.kind {
            ControllerKill => Ok(self.run.kill(Role::Controller)?),
            ControllerStopShort | ControllerStopLong => Ok(self.run.pause(Role::Controller)?),
            PlantKill => Ok(self.run.kill(Role::Plant)?),
            PlantStop => Ok(self.run.pause(Role::Plant)?),
            LoggerStop => Ok(self.run.pause(Role::Logger)?),
            LoggerKill => Ok(self.run.kill(Role::Logger)?),
            LoggerDiskFull => Ok(self.run.limit_file_size(Role::Logger, Some(0))?),
            Load => self.helper(inj, load_command(&self.bench, inj.hold_s), None),
            Stress => self.helper(inj, stress_command(inj.hold_s), None),
            RogueController => {
                let mut c = Command::new(&self.controller_bin);
                c.args(["--prefix", &self.run.spec().prefix, "--core", "none"])
                    .args(["--wait-for-plant", "2"]);
                self.helper(inj, c, None)
            }
            RoguePlant => {
                let mut c = Command::new(&self.plant_bin);
                c.args(["--prefix", &self.run.spec().prefix, "--core", "none"])
                    .args(["--wait-for-controller", "2", "--duration", "1"]);
                self.helper(inj, c, None)
            }
            RoguePublisher | RogueChurn => {
                let (service, mode) = if inj.kind == RoguePublisher {
                    (
                        ["sensor", "torque", "plant-state", "telemetry"][inj.id % 4],
                        "flood",
                    )
                } else {
                    (["sensor", "torque"][inj.id % 2], "churn")
                };
                let mut c = Command::new(&self.bench);
                c.args(["chaos-flood", "--prefix", &self.run.spec().prefix])
                    .args(["--service", service, "--mode", mode])
                    .args(["--seconds", &format!("{:.3}", inj.hold_s)]);
                self.helper(inj, c, None)
            }
            RogueSubscriber => {
                let dir = self.run.out().join("rogue");
                let _ = std::fs::create_dir_all(&dir);
                let mut c = Command::new(&self.logger_bin);
                c.args(["--prefix", &self.run.spec().prefix, "--out"])
                    .arg(dir.join(format!("subscriber-{}.csv", inj.id)));
                let freeze = Instant::now() + Duration::from_millis(300);
                self.helper(inj, c, Some(freeze))
            }
        }
    }

    fn end(&mut self, inj: &Injection) -> Result<(), InjectError> {
        use Disruption::*;
        match inj.kind {
            ControllerKill => self.restart(inj.id, Role::Controller),
            ControllerStopShort | ControllerStopLong => Ok(self.run.resume(Role::Controller)?),
            PlantKill => self.restart(inj.id, Role::Plant),
            PlantStop => Ok(self.run.resume(Role::Plant)?),
            LoggerStop => Ok(self.run.resume(Role::Logger)?),
            LoggerKill => self.restart(inj.id, Role::Logger),
            LoggerDiskFull => {
                self.run.limit_file_size(Role::Logger, None)?;
                self.restart(inj.id, Role::Logger)
            }
            Load | Stress | RogueSubscriber | RoguePublisher | RogueChurn => {
                self.end_helper(inj.id, None);
                Ok(())
            }
            RogueController => {
                // A rogue is refused at its start: wait for its verdict.
                self.end_helper(inj.id, Some(common::channel::Role::Controller));
                Ok(())
            }
            RoguePlant => {
                self.end_helper(inj.id, Some(common::channel::Role::Plant));
                Ok(())
            }
        }
    }

    /// Restarts `role` into its next episode folder.
    fn restart(&mut self, id: usize, role: Role) -> Result<(), InjectError> {
        let next = Episode::new(role, self.watch.lives_of(role) + 1);
        let dir = self.run.out().join(next.dir_name());
        self.run.restart_in(role, &dir)?;
        self.watch.started(&self.run, role);
        self.done[id].restarted_in = Some(next);
        Ok(())
    }

    fn helper(
        &mut self,
        inj: &Injection,
        mut cmd: Command,
        freeze_at: Option<Instant>,
    ) -> Result<(), InjectError> {
        cmd.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        Tether::DiesWithLauncher.apply(&mut cmd);
        let child = cmd.spawn().map_err(|source| InjectError::Spawn {
            program: format!("{:?}", cmd.get_program()),
            source,
        })?;
        self.done[inj.id].pid = Some(child.id());
        self.helpers[inj.id] = Some(Helper { child, freeze_at });
        Ok(())
    }

    /// Freezes a rogue subscriber once it had time to subscribe.
    fn tend_helpers(&mut self) {
        for h in self.helpers.iter_mut().flatten() {
            if h.freeze_at.is_some_and(|t| Instant::now() >= t) {
                // SAFETY: kill(2) on our own child.
                unsafe { libc::kill(h.child.id() as i32, libc::SIGSTOP) };
                h.freeze_at = None;
            }
        }
    }

    /// Ends a helper (a load or subscriber is ended; a rogue peer of
    /// `rogue`'s role is waited for up to 3 s) and keeps a rogue's exit, the
    /// line that said why, and whether that was the refusal.
    fn end_helper(&mut self, id: usize, rogue: Option<common::channel::Role>) {
        let kill = rogue.is_none();
        let Some(mut h) = self.helpers[id].take() else {
            return;
        };
        // Ended, not killed: a SIGKILLed subscriber would leave its dead
        // node and its connections in the loop's publishers until the next
        // process's start cleaned them up (stress-ng also ends its workers
        // on SIGTERM). A rogue is refused at its start, so it is waited for.
        if kill {
            // SAFETY: kill(2) on our own child; a stopped child must run to end.
            unsafe {
                libc::kill(h.child.id() as i32, libc::SIGTERM);
                libc::kill(h.child.id() as i32, libc::SIGCONT);
            }
        }
        let until = Instant::now() + Duration::from_secs(if kill { 5 } else { 3 });
        while matches!(h.child.try_wait(), Ok(None)) && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = h.child.kill();
        let out = h.child.wait_with_output();
        if let Ok(out) = out {
            let said = String::from_utf8_lossy(&out.stderr);
            let refusal = rogue.map(|r| r.refused_on(&self.run.spec().prefix));
            let refused_line = refusal
                .as_deref()
                .and_then(|refusal| said.lines().find(|l| l.contains(refusal)));
            let d = &mut self.done[id];
            d.rogue_exit = Some(flexjoint_launch::describe(&out.status));
            d.rogue_said = refused_line
                .or_else(|| said.lines().find(|l| l.contains("error")))
                .or_else(|| said.lines().last())
                .map(str::to_string);
            let failed = out.status.code().is_some_and(|c| c != 0);
            d.rogue_end = rogue.map(|_| match (failed, refused_line) {
                (true, Some(_)) => RogueEnd::Refused,
                _ => RogueEnd::NotRefused,
            });
        }
    }
}

/// The built-in load: `bench chaos-load --seconds S`, a spinning thread on
/// each core.
fn load_command(bench: &Path, seconds: f64) -> Command {
    let mut c = Command::new(bench);
    c.args(["chaos-load", "--seconds", &format!("{seconds:.3}")]);
    c
}

/// stress-ng's memory and I/O workers, as OSADL loads its latency farm.
fn stress_command(seconds: f64) -> Command {
    let mut c = Command::new("stress-ng");
    c.args(["--vm", "1", "--vm-bytes", "256M", "--io", "1", "--hdd", "1"])
        .args(["--hdd-bytes", "64M", "--timeout"])
        .arg(format!("{}s", seconds.ceil().max(1.0)));
    c
}
