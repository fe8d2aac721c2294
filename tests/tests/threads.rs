//! Every thread of a running loop's processes, read from `/proc`: the cycle
//! threads pinned to their cores, every other thread (the recording
//! writers, the flight recorder's writer, the steal sampler) at normal
//! priority on the cores the loop leaves free, or where the loop holds
//! every core (a 2-core machine), on all the process could use before its
//! cycle thread pinned itself; never pinned to a cycle's core alone, never
//! in a real-time class.

use std::time::Duration;

use common::rt::allowed_cpus;
use integration_tests::{spawn_pair, wait_for_plant_state};

/// One task of a process, as /proc shows it.
#[derive(Debug)]
struct Task {
    tid: u32,
    name: String,
    cpus: Vec<usize>,
    /// SCHED_OTHER 0, FIFO 1, RR 2, BATCH 3, IDLE 5, DEADLINE 6.
    policy: u32,
}

/// `0-1,4` as a list of CPUs.
fn cpu_list(s: &str) -> Vec<usize> {
    s.split(',')
        .filter(|r| !r.is_empty())
        .flat_map(|r| match r.split_once('-') {
            Some((a, b)) => (a.parse().unwrap()..=b.parse().unwrap()).collect::<Vec<usize>>(),
            None => vec![r.parse().unwrap()],
        })
        .collect()
}

fn tasks(pid: u32) -> Vec<Task> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let dir = entry.unwrap().path();
        let tid: u32 = dir.file_name().unwrap().to_str().unwrap().parse().unwrap();
        let status = std::fs::read_to_string(dir.join("status")).unwrap();
        let field = |key: &str| {
            status
                .lines()
                .find_map(|l| l.strip_prefix(key))
                .map(str::trim)
                .unwrap_or_else(|| panic!("no {key} in {}", dir.display()))
                .to_string()
        };
        let stat = std::fs::read_to_string(dir.join("stat")).unwrap();
        // After the command's closing parenthesis, fields 3.. by position:
        // policy is field 41.
        let after = &stat[stat.rfind(')').unwrap() + 2..];
        let policy = after
            .split_whitespace()
            .nth(41 - 3)
            .unwrap()
            .parse()
            .unwrap();
        out.push(Task {
            tid,
            name: field("Name:"),
            cpus: cpu_list(&field("Cpus_allowed_list:")),
            policy,
        });
    }
    out.sort_by_key(|t| t.tid);
    out
}

/// The children of `parent` by their command name.
fn child(parent: u32, comm: &str) -> u32 {
    for entry in std::fs::read_dir("/proc").unwrap() {
        let path = entry.unwrap().path();
        let Some(pid) = path
            .file_name()
            .and_then(|n| n.to_str()?.parse::<u32>().ok())
        else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(path.join("stat")) else {
            continue;
        };
        let (name, rest) = (
            &stat[stat.find('(').unwrap() + 1..stat.rfind(')').unwrap()],
            &stat[stat.rfind(')').unwrap() + 2..],
        );
        let ppid: u32 = rest.split_whitespace().nth(1).unwrap().parse().unwrap();
        if ppid == parent && name == comm {
            return pid;
        }
    }
    panic!("no {comm} among the children of {parent}");
}

/// What is wrong with a process's threads, one line each.
fn misplaced(
    proc_name: &str,
    pid: u32,
    cycle_core: Option<usize>,
    helpers: &[usize],
) -> Vec<String> {
    let mut wrong = Vec::new();
    let all = tasks(pid);
    assert!(!all.is_empty());
    for t in &all {
        let what = format!(
            "{proc_name} thread {} '{}' on {:?}, policy {}",
            t.tid, t.name, t.cpus, t.policy
        );
        if t.tid == pid {
            if let Some(core) = cycle_core {
                if t.cpus != [core] {
                    wrong.push(format!(
                        "{what}: the cycle thread is not pinned to core {core}"
                    ));
                }
            }
        } else if matches!(t.policy, 1 | 2 | 6) {
            wrong.push(format!("{what}: a helper thread in a real-time class"));
        } else if t.cpus != helpers {
            wrong.push(format!(
                "{what}: a helper thread not on the helpers' cores {helpers:?}"
            ));
        }
    }
    wrong
}

#[test]
fn helper_threads_run_at_normal_priority_off_the_cycle_cores() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-threads-{}", std::process::id());
    // --rt: the cycle threads in SCHED_FIFO where allowed (root), which a
    // thread spawned after it would inherit; --record and the flight
    // recorder: every helper there is.
    let pair = spawn_pair(
        dir.path(),
        &[
            "--prefix",
            &prefix,
            "--duration",
            "3",
            "--rt",
            "--logger",
            "--record",
        ],
    );
    wait_for_plant_state(
        &prefix,
        "the loop past warm-up",
        Duration::from_secs(30),
        |p| p.seq >= 500,
    );
    let launcher = pair.id();
    let mine = allowed_cpus();
    let free: Vec<usize> = mine
        .iter()
        .copied()
        .filter(|c| ![0, 1].contains(c))
        .collect();
    let helpers = if free.is_empty() { mine.clone() } else { free };
    let mut wrong = Vec::new();
    let mut helper_threads = 0;
    for (name, core) in [
        ("plant-proc", Some(0)),
        ("controller-proc", Some(1)),
        ("logger-proc", None),
    ] {
        let pid = child(launcher, name);
        helper_threads += tasks(pid).len() - 1;
        wrong.extend(misplaced(name, pid, core, &helpers));
    }
    let out = pair.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "bench pair failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The plant's spool, flight recorder and steal sampler, the
    // controller's spool: there were helpers to look at.
    assert!(helper_threads >= 4, "{helper_threads} helper threads");
    assert!(wrong.is_empty(), "on cores {mine:?}:\n{}", wrong.join("\n"));
}
