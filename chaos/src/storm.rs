//! The schedule acted out on a running loop: each injection begins and
//! ends at its time on the loop's clock, through the launcher's handles
//! (pause, kill, restart into a fresh folder, a file-size limit) or a
//! process of its own (load, a rogue peer). What was done, and when on
//! CLOCK_MONOTONIC (the clock of every stamp on the wire), is kept for the
//! books.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use flexjoint_launch::{Role, RunningLoop, Tether};
use serde::{Deserialize, Serialize};

use super::procs::Census;
use super::schedule::{FaultKind, Injection, Schedule};

/// One injection as it was acted out.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Done {
    pub id: usize,
    /// CLOCK_MONOTONIC (ns) when it began and ended (0: never).
    pub began_ns: u64,
    pub ended_ns: u64,
    /// The new process's episode folder after a restart.
    pub restarted_in: Option<String>,
    /// What went wrong doing it (the fault could not be injected).
    pub error: Option<String>,
    /// A rogue peer: how it ended and the line that named its refusal.
    pub rogue_exit: Option<String>,
    pub rogue_said: Option<String>,
    /// A helper process's id (load, a rogue peer).
    pub pid: Option<u32>,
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
    pub census: Census,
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
        let census = Census::new(&run).slack_kb(slack_kb);
        Self {
            run,
            schedule,
            logger_bin: dir.join("logger-proc"),
            controller_bin: dir.join("controller-proc"),
            plant_bin: dir.join("plant-proc"),
            bench,
            done: (0..n)
                .map(|id| Done {
                    id,
                    ..Done::default()
                })
                .collect(),
            helpers: (0..n).map(|_| None).collect(),
            census,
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
                for v in self.census.sample(&self.run, quiet) {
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
        use FaultKind::*;
        let now = common::rt::now_ns();
        !self.done.iter().any(|d| {
            let kind = self.schedule.injections[d.id].kind;
            let flux = matches!(
                kind,
                ControllerKill
                    | PlantKill
                    | LoggerKill
                    | LoggerDiskFull
                    | RogueController
                    | RoguePlant
                    | RogueSubscriber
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
    pub fn finish(self) -> (RunningLoop, Vec<Done>, Census) {
        (self.run, self.done, self.census)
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
                d.error.get_or_insert(e);
                Some(line)
            }
        }
    }

    fn begin(&mut self, inj: &Injection) -> Result<(), String> {
        use FaultKind::*;
        let s = |e: flexjoint_launch::LaunchError| e.to_string();
        match inj.kind {
            ControllerKill => self.run.kill(Role::Controller).map_err(s),
            ControllerStopShort | ControllerStopLong => self.run.pause(Role::Controller).map_err(s),
            PlantKill => self.run.kill(Role::Plant).map_err(s),
            PlantStop => self.run.pause(Role::Plant).map_err(s),
            LoggerStop => self.run.pause(Role::Logger).map_err(s),
            LoggerKill => self.run.kill(Role::Logger).map_err(s),
            LoggerDiskFull => self.run.limit_file_size(Role::Logger, Some(0)).map_err(s),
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

    fn end(&mut self, inj: &Injection) -> Result<(), String> {
        use FaultKind::*;
        let s = |e: flexjoint_launch::LaunchError| e.to_string();
        match inj.kind {
            ControllerKill => self.restart(inj.id, Role::Controller),
            ControllerStopShort | ControllerStopLong => {
                self.run.resume(Role::Controller).map_err(s)
            }
            PlantKill => self.restart(inj.id, Role::Plant),
            PlantStop => self.run.resume(Role::Plant).map_err(s),
            LoggerStop => self.run.resume(Role::Logger).map_err(s),
            LoggerKill => self.restart(inj.id, Role::Logger),
            LoggerDiskFull => {
                self.run.limit_file_size(Role::Logger, None).map_err(s)?;
                self.restart(inj.id, Role::Logger)
            }
            Load | Stress | RogueSubscriber => {
                self.end_helper(inj.id, true);
                Ok(())
            }
            RogueController | RoguePlant => {
                // A rogue is refused at its start: wait for its verdict.
                self.end_helper(inj.id, false);
                Ok(())
            }
        }
    }

    /// Restarts `role` into its next episode folder.
    fn restart(&mut self, id: usize, role: Role) -> Result<(), String> {
        let n = self.census.lives_of(role) + 1;
        let dir = self.run.out().join(episode_dir(role, n));
        self.run.restart_in(role, &dir).map_err(|e| e.to_string())?;
        self.census.started(&self.run, role);
        self.done[id].restarted_in = Some(episode_dir(role, n));
        Ok(())
    }

    fn helper(
        &mut self,
        inj: &Injection,
        mut cmd: Command,
        freeze_at: Option<Instant>,
    ) -> Result<(), String> {
        cmd.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        Tether::DiesWithLauncher.apply(&mut cmd);
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {:?}: {e}", cmd.get_program()))?;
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

    /// Ends a helper (killed if `kill`, else waited for up to 15 s) and
    /// keeps a rogue's exit and the line that said why.
    fn end_helper(&mut self, id: usize, kill: bool) {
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
            let d = &mut self.done[id];
            d.rogue_exit = Some(flexjoint_launch::describe(&out.status));
            d.rogue_said = said
                .lines()
                .find(|l| l.contains("error") || l.contains("another"))
                .or_else(|| said.lines().last())
                .map(str::to_string);
        }
    }
}

/// `<out>/plant-2`, `<out>/controller-3`: where the n-th life of a process
/// writes (the first writes into the run's folder).
pub fn episode_dir(role: Role, n: usize) -> String {
    let name = role.name().trim_end_matches("-proc");
    format!("{name}-{n}")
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
