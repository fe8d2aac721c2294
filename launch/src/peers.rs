//! The processes a launch starts: where their binaries are, how each is
//! started, and what each said on stderr.

use std::fs::File;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};

use common::report::{self, summary::RssTrack};

use crate::LaunchError;

/// The binaries of one run, found before anything starts.
#[derive(Clone, Debug)]
pub struct Binaries {
    pub plant: PathBuf,
    pub controller: PathBuf,
    /// With a logger.
    pub logger: Option<PathBuf>,
}

impl Binaries {
    /// The workspace's own, where its build puts them
    /// ([`common::cli::binary_dir`]).
    pub fn find(logger: bool) -> Result<Self, LaunchError> {
        use common::cli::sibling_binary;
        Ok(Self {
            plant: sibling_binary("plant-proc")?,
            controller: sibling_binary("controller-proc")?,
            logger: logger.then(|| sibling_binary("logger-proc")).transpose()?,
        })
    }
}

/// What the peers should leave in the results folder.
pub fn expected_files(logger: bool) -> Vec<String> {
    let mut v = report::plant_files();
    v.extend(report::controller_files());
    if logger {
        v.extend([report::LOGGER_CSV, report::LOGGER_REPORT].map(String::from));
    }
    v
}

/// `exit status 0`, `killed by signal 9`.
pub fn describe(status: &ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit status {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

pub struct Peer {
    pub name: &'static str,
    /// What it was started as: a restart starts the same again.
    pub bin: PathBuf,
    pub args: Vec<String>,
    pub child: Child,
    pub status: Option<ExitStatus>,
    /// Its log's name in the results folder.
    pub log: &'static str,
    pub rss: RssTrack,
    /// Everything the process wrote on stderr, kept by `reader`.
    stderr: Arc<Mutex<String>>,
    /// Ends at the process's end; says what could not go into its log.
    reader: Option<std::thread::JoinHandle<Option<String>>>,
    /// Earlier runs of it in this launch (restarted): how each ended and
    /// what it said.
    pub earlier: Vec<(String, String)>,
    tether: Tether,
}

/// Whether a child outlives the launcher. `bench pair` leaves its children
/// to finish and write their results when it is killed (a crashed launcher
/// must not cost the run); a supervisor that kills and restarts them on
/// purpose (`bench chaos`) must leave none behind when it is killed itself.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tether {
    #[default]
    Free,
    /// SIGKILL when the launcher's thread that started it ends
    /// (`PR_SET_PDEATHSIG`): also after a SIGKILL of the launcher.
    DiesWithLauncher,
}

impl Tether {
    /// Applies the tether to a command before it is spawned.
    pub fn apply(self, cmd: &mut Command) {
        if self == Tether::DiesWithLauncher {
            use std::os::unix::process::CommandExt;
            // SAFETY: prctl and getppid are async-signal-safe; nothing is
            // allocated between fork and exec.
            unsafe {
                let parent = libc::getpid();
                cmd.pre_exec(move || {
                    if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    // The launcher may have died before the prctl.
                    if libc::getppid() != parent {
                        libc::_exit(137);
                    }
                    Ok(())
                });
            }
        }
    }
}

impl Peer {
    /// Whether it dies with the launcher (see [`Tether`]).
    pub fn tether(&self) -> Tether {
        self.tether
    }

    pub fn stderr(&self) -> String {
        self.stderr
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Waits until all the process said is in [`Peer::stderr`] (its end);
    /// returns why its log is incomplete, if it is.
    pub fn join_reader(&mut self) -> Option<String> {
        self.reader.take().and_then(|r| r.join().ok().flatten())
    }

    /// How it ended (once waited for).
    pub fn status_text(&self) -> String {
        self.status
            .as_ref()
            .map_or_else(|| "still running".into(), describe)
    }
}

/// Starts controller-proc and plant-proc on `<out>/spec.toml`, the
/// controller first (the plant waits for it, not the other way round).
pub fn start_loop(
    bins: &Binaries,
    out: &Path,
    controller_extra: &[String],
    plant_extra: &[String],
    record: Option<[[String; 2]; 2]>,
    tether: Tether,
) -> Result<[Peer; 2], LaunchError> {
    let common = vec![
        "--spec".to_string(),
        out.join(report::SPEC).display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ];
    let [mut plant_args, mut controller_args] = [common.clone(), common];
    if let Some([plant, controller]) = record {
        plant_args.extend(plant);
        controller_args.extend(controller);
    }
    controller_args.extend_from_slice(controller_extra);
    let controller = spawn(
        "controller-proc",
        &bins.controller,
        &controller_args,
        out,
        report::CONTROLLER_LOG,
        tether,
    )?;
    plant_args.extend_from_slice(plant_extra);
    let plant = spawn(
        "plant-proc",
        &bins.plant,
        &plant_args,
        out,
        report::PLANT_LOG,
        tether,
    )?;
    Ok([controller, plant])
}

/// Starts a process with its stderr on a pipe. A thread of ours reads the
/// pipe into memory and copies it into `<out>/<log>`: the process never
/// writes to the results folder through its stderr (on a full disk a failed
/// eprintln! would kill it), and what it said reaches the summary whatever
/// the disk does. The loop processes write at their start and at their end
/// only, so the thread sleeps in read(2) during the loop.
pub fn spawn(
    name: &'static str,
    bin: &Path,
    args: &[String],
    out: &Path,
    log: &'static str,
    tether: Tether,
) -> Result<Peer, LaunchError> {
    spawn_logging(name, bin, args, out, log, Log::Create, tether)
}

/// How a process's log file is opened: anew, or after what an earlier run
/// of the same process wrote (a restart).
#[derive(Clone, Copy, PartialEq, Eq)]
enum Log {
    Create,
    Append,
}

/// The flags whose values are files of the run: a restart into a folder of
/// its own moves them there.
const OUTPUT_FLAGS: [&str; 4] = ["--out", "--record", "--mcap", "--rosbag2"];

/// `args` with each output file or folder under `from` moved under `to`.
pub fn rerooted(args: &[String], from: &Path, to: &Path) -> Vec<String> {
    let mut moved = args.to_vec();
    for i in 1..moved.len() {
        if !OUTPUT_FLAGS.contains(&moved[i - 1].as_str()) {
            continue;
        }
        if let Ok(rest) = Path::new(&moved[i]).strip_prefix(from) {
            moved[i] = to.join(rest).display().to_string();
        }
    }
    moved
}

/// Kills `p` if it runs, waits for it, and starts the same binary with the
/// same flags in its place (its outputs moved from `out` into `into`, if
/// given: each restart moves the launch's own flags, not the last
/// restart's); its log goes on after a line that says so.
pub fn restart(p: &mut Peer, out: &Path, into: Option<&Path>) -> Result<(), LaunchError> {
    let _ = p.child.kill();
    let status = p.child.wait().map_err(|source| LaunchError::Start {
        what: format!("waiting for {} to restart it", p.name),
        source,
    })?;
    p.join_reader();
    let args = match into {
        Some(dir) => rerooted(&p.args, out, dir),
        None => p.args.clone(),
    };
    let fresh = spawn_logging(p.name, &p.bin, &args, out, p.log, Log::Append, p.tether)?;
    let earlier = std::mem::replace(p, fresh);
    // The launch's own flags stay the ones a later restart moves.
    p.args = earlier.args.clone();
    let said = earlier.stderr();
    p.rss = earlier.rss;
    p.earlier = earlier.earlier;
    p.earlier.push((describe(&status), said));
    Ok(())
}

fn spawn_logging(
    name: &'static str,
    bin: &Path,
    args: &[String],
    out: &Path,
    log: &'static str,
    mode: Log,
    tether: Tether,
) -> Result<Peer, LaunchError> {
    let mut cmd = Command::new(bin);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    tether.apply(&mut cmd);
    let mut child = cmd.spawn().map_err(|source| LaunchError::Start {
        what: bin.display().to_string(),
        source,
    })?;
    let pipe = child.stderr.take().expect("stderr is piped");
    let stderr = Arc::new(Mutex::new(String::new()));
    let reader = {
        let (text, path) = (Arc::clone(&stderr), out.join(log));
        std::thread::Builder::new()
            .name(format!("{name} stderr"))
            .spawn(move || capture(pipe, &text, &path, mode))
    };
    let reader = match reader {
        Ok(r) => r,
        Err(source) => {
            let _ = child.kill();
            return Err(LaunchError::Start {
                what: "a thread".into(),
                source,
            });
        }
    };
    Ok(Peer {
        name,
        bin: bin.to_path_buf(),
        args: args.to_vec(),
        child,
        status: None,
        log,
        rss: RssTrack::default(),
        stderr,
        reader: Some(reader),
        earlier: Vec::new(),
        tether,
    })
}

/// Reads `pipe` to its end into `text`, line by line, and copies each line
/// into `log` until a write fails; returns that failure.
fn capture(pipe: ChildStderr, text: &Mutex<String>, log: &Path, mode: Log) -> Option<String> {
    // SIGALRM, SIGINT and SIGTERM must interrupt the main thread's waitpid
    // (wait_for_peers), not this thread's read.
    // SAFETY: plain signal-set calls on a local set; affects this thread only.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for sig in [libc::SIGALRM, libc::SIGINT, libc::SIGTERM] {
            libc::sigaddset(&mut set, sig);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
    }
    let failed = |e: std::io::Error| format!("cannot write {}: {e}", log.display());
    let mut file = match mode {
        Log::Create => File::create(log),
        Log::Append => std::fs::OpenOptions::new()
            .append(true)
            .create(true)
            .open(log)
            .and_then(|mut f| {
                f.write_all(b"--- restarted by the launcher ---\n")
                    .map(|()| f)
            }),
    }
    .map_err(failed);
    let mut reader = BufReader::new(pipe);
    let mut line = Vec::new();
    loop {
        line.clear();
        match reader.read_until(b'\n', &mut line) {
            Ok(0) | Err(_) => break,
            Ok(_) => {}
        }
        text.lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_str(&String::from_utf8_lossy(&line));
        if let Ok(f) = &mut file {
            if let Err(e) = f.write_all(&line) {
                file = Err(failed(e));
            }
        }
    }
    file.err()
}
