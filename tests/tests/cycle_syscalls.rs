//! Every syscall of both cycle threads, counted by the processes' own
//! audit (`--audit-syscalls`: syscall user dispatch, common/rt's
//! syscall_audit.rs) while a real loop runs, and held to what each wait
//! strategy was measured to make per cycle (docs/loop.md, "Syscalls in
//! the cycle"). Any other call, in any cycle, fails naming it and the
//! cycle: a print (write), a file's metadata (statx), a lock (futex).
//! No timing is asserted.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::report::{self, ControllerReport, PairSummary, PlantReport};
use common::rt::syscall_audit::SyscallTally;
use integration_tests::{bin, pair, spawn_pair, wait_for_plant_state, Run};

const AUDIT: [&str; 4] = [
    "--plant-extra",
    "--audit-syscalls",
    "--controller-extra",
    "--audit-syscalls",
];

#[derive(Clone, Copy, Debug, PartialEq)]
enum Role {
    Plant,
    Controller,
}

/// What one cycle of `role` may call with `wait`, as measured: its wait's
/// calls and nothing else; with `churn`, peers' connections set up and
/// torn down too.
///
/// - spin: nothing.
/// - hybrid: one `clock_nanosleep` at most (the plant's wake-up; the
///   controller's sleep until shortly before its sample); in naps (auto,
///   `--sleep-slice-us`), one a nap: the period over the slice, plus one.
/// - event: the plant's wake-up `clock_nanosleep` as in hybrid; one
///   `sendto`, the notification after its one notifying send (sensor,
///   torque); iceoryx2 0.10's unix-socket listener: per blocking wait one
///   `setsockopt` (the timeout) and the `recvfrom` it blocks in, per switch
///   of the socket between blocking and not an `fcntl` pair (`F_GETFL`,
///   `F_SETFL`), per drain one `recvfrom` per notification and one more
///   (a listener already notified drains without waiting). Most cycles
///   make 1 `setsockopt`, 4 `fcntl` and 2 `recvfrom`; a wait that timed
///   out leaves the socket blocking, so the next one switches it once.
/// - a peer joining (iceoryx2 0.10 connects a new subscriber inside the
///   publisher's send): per connection one `openat`, two `newfstatat`,
///   one `fcntl` and one `mmap` of the peer's shared memory; a peer gone,
///   found by the next send: per connection one `munmap` and `close`, and
///   an `fchmod` and `unlink` when the publisher removes the connection's
///   file (a subscriber that left may have removed it first: a CI run
///   saw one `munmap` and `close` alone).
fn check_cycle(
    role: Role,
    wait: &Wait,
    churn: bool,
    calls: &BTreeMap<String, u64>,
) -> Result<(), String> {
    let n = |name: &str| calls.get(name).copied().unwrap_or(0);
    let mut allowed: Vec<&str> = Vec::new();
    let sleeps = match (wait.name, role) {
        ("hybrid" | "auto", _) => wait.naps(role),
        ("event", Role::Plant) => 1,
        _ => 0,
    };
    if sleeps > 0 {
        allowed.push("clock_nanosleep");
    }
    if n("clock_nanosleep") > sleeps {
        return Err(format!(
            "{} clock_nanosleep (at most {sleeps})",
            n("clock_nanosleep")
        ));
    }
    let connections = if churn { n("openat") } else { 0 };
    if churn {
        allowed.extend([
            "openat",
            "newfstatat",
            "mmap",
            "munmap",
            "close",
            "fchmod",
            "unlink",
        ]);
        if n("newfstatat") != 2 * connections || n("mmap") != connections {
            return Err(format!(
                "{connections} openat with {} newfstatat and {} mmap (2 and 1 a connection)",
                n("newfstatat"),
                n("mmap")
            ));
        }
        let gone = n("munmap");
        let removed = n("unlink");
        if n("close") != gone || n("fchmod") != removed || removed > gone {
            return Err(format!(
                "{gone} munmap with {} close, {} fchmod and {removed} unlink (a close each a connection gone, an fchmod and an unlink each it removed)",
                n("close"),
                n("fchmod"),
            ));
        }
    }
    if wait.name == "event" {
        allowed.extend(["sendto", "setsockopt", "fcntl", "recvfrom"]);
        let waits = n("setsockopt");
        if n("sendto") > 1 {
            return Err(format!("{} sendto (one notification a cycle)", n("sendto")));
        }
        let switches = n("fcntl") - connections.min(n("fcntl"));
        if switches % 2 != 0 || n("recvfrom") < waits || (switches > 0 && n("recvfrom") == 0) {
            return Err(format!(
                "{waits} blocking waits with {} fcntl and {} recvfrom (an fcntl pair a switch, 1 fcntl a connection, a recvfrom a wait and a drain)",
                n("fcntl"),
                n("recvfrom")
            ));
        }
    } else if churn {
        allowed.push("fcntl");
        if n("fcntl") != connections {
            return Err(format!(
                "{} fcntl for {connections} connections",
                n("fcntl")
            ));
        }
    }
    match calls.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(other) => Err(format!(
            "{} {other}, which no wait of {} makes",
            n(other),
            wait.name
        )),
        None => Ok(()),
    }
}

/// The wait a run was given, and each process's hybrid naps as its report says.
struct Wait {
    name: &'static str,
    period_ns: u64,
    /// The plant's and the controller's longest sleep (0: one sleep).
    slices_ns: [u64; 2],
}

impl Wait {
    /// Sleeps one wait of `role` makes at most: one, or one a nap.
    fn naps(&self, role: Role) -> u64 {
        match self.slices_ns[role as usize] {
            0 => 1,
            slice => self.period_ns.div_ceil(slice) + 1,
        }
    }
}

/// Holds one process's tally to the rule, every shape of cycle it made.
fn check_tally(role: Role, wait: &Wait, churn: bool, t: &SyscallTally, measured: u64) {
    let who = format!("{role:?} with --wait {}", wait.name);
    assert_eq!(t.gave_up, None, "{who}: the audit stopped early");
    assert_eq!(t.dropped, 0, "{who}: calls past the log");
    assert!(t.cycles > 0, "{who}: no cycle audited");
    assert!(
        t.cycles <= measured,
        "{who}: {} cycles audited of {measured}",
        t.cycles
    );
    assert_eq!(
        t.shapes.iter().map(|s| s.cycles).sum::<u64>(),
        t.cycles,
        "{who}: every audited cycle has its shape"
    );
    for shape in &t.shapes {
        if let Err(why) = check_cycle(role, wait, churn, &shape.calls) {
            panic!(
                "{who}: cycle {} (and {} more like it) made {why}: {:?}",
                shape.first_seq,
                shape.cycles - 1,
                shape.calls
            );
        }
    }
    // The lead-in is the wait for the first measured cycle, after the
    // meter's one getrusage.
    let mut lead_in = t.lead_in.clone();
    assert!(
        lead_in.remove("getrusage").unwrap_or(0) <= 1,
        "{who}: {:?}",
        t.lead_in
    );
    if let Err(why) = check_cycle(role, wait, churn, &lead_in) {
        panic!(
            "{who}: before the first measured cycle: {why}: {:?}",
            t.lead_in
        );
    }
    assert_eq!(
        (t.in_legs_total, &t.in_legs),
        (0, &Vec::new()),
        "{who}: calls inside the compute leg"
    );
}

fn reports(dir: &Path) -> (PlantReport, ControllerReport) {
    (
        report::document::read(&dir.join(report::PLANT_REPORT)).unwrap(),
        report::document::read(&dir.join(report::CONTROLLER_REPORT)).unwrap(),
    )
}

fn check_run(wait: &'static str, churn: bool, dir: &Path) -> (SyscallTally, SyscallTally) {
    check_run_as(wait, [churn, churn], dir)
}

/// [`check_run`] with peers joining the plant's side, the controller's,
/// or both (`churn`: plant, controller).
fn check_run_as(wait: &'static str, churn: [bool; 2], dir: &Path) -> (SyscallTally, SyscallTally) {
    let (plant, controller) = reports(dir);
    let slice = |h: Option<&common::rt::nap::HybridReport>| h.map_or(0, |h| h.sleep_slice_ns);
    let wait = &Wait {
        name: wait,
        period_ns: (1e9 / plant.rate_hz) as u64,
        slices_ns: [
            slice(plant.hybrid.as_ref()),
            slice(controller.hybrid.as_ref()),
        ],
    };
    let measured = plant.cycles - plant.warmup_cycles;
    let p = plant.syscalls.expect("plant.json has the audit");
    let c = controller.syscalls.expect("controller.json has the audit");
    assert_eq!(p.cycles, measured, "the plant audits every measured cycle");
    check_tally(Role::Plant, wait, churn[0], &p, measured);
    check_tally(Role::Controller, wait, churn[1], &c, measured);
    (p, c)
}

#[test]
fn each_wait_makes_its_own_syscalls_in_every_cycle_and_nothing_else() {
    let _one = integration_tests::one_loop();
    for wait in ["spin", "hybrid", "event"] {
        let mut args = vec!["--duration", "1", "--wait", wait];
        args.extend(AUDIT);
        let run: Run = pair(&format!("syscalls-{wait}"), &args);
        assert!(run.ok, "{wait}: {}", run.stderr);
        let (p, c) = check_run(wait, false, run.path());
        // Without a joining peer, no shared memory is opened in the cycle.
        assert!(!p.per_cycle.contains_key("openat") && !c.per_cycle.contains_key("openat"));
        if wait == "hybrid" {
            // As given: one sleep, the fixed margin, nothing learned or chosen.
            let (plant, controller) = reports(run.path());
            let given = Some(common::rt::nap::HybridReport {
                sleep_slice_ns: 0,
                margin_ns: 200_000,
                learned: None,
            });
            assert_eq!((plant.hybrid, controller.hybrid), (given, given));
            let s = PairSummary::read(&run.path().join(report::PAIR_SUMMARY)).unwrap();
            assert_eq!(s.wait_choice, None);
        }
        if wait == "spin" {
            assert!(
                p.per_cycle.is_empty() && c.per_cycle.is_empty(),
                "{p:?} {c:?}"
            );
        }
    }
}

#[test]
fn the_audit_is_off_without_its_flag() {
    let _one = integration_tests::one_loop();
    let run = pair("syscalls-off", &["--duration", "0.3"]);
    assert!(run.ok, "{}", run.stderr);
    let (plant, controller) = reports(run.path());
    assert_eq!((plant.syscalls, controller.syscalls), (None, None));
}

#[test]
fn peers_joining_and_leaving_cost_their_cycles_their_connections_only() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-syscalls-join-{}", std::process::id());
    let mut args = vec!["--prefix", &prefix, "--duration", "3"];
    args.extend(AUDIT);
    let pair = spawn_pair(dir.path(), &args);
    // A logger joins once the loop is past warm-up: its subscribers are
    // connected by the plant's and the controller's next sends. The
    // barrier's own subscriber leaves then, found by the plant's next send.
    wait_for_plant_state(
        &prefix,
        "the loop past warm-up",
        Duration::from_secs(30),
        |p| p.seq >= 800,
    );
    let csv = dir.path().join("joined.csv");
    let logger = Command::new(bin("logger-proc"))
        .args(["--prefix", &prefix, "--out"])
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        logger.status.success(),
        "{}",
        String::from_utf8_lossy(&logger.stderr)
    );
    let out = pair.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (p, c) = check_run("auto", true, dir.path());
    // The joins were seen, in the cycles they happened in, and the
    // barrier's leaving in the plant's.
    let calls = |t: &SyscallTally, name: &str| t.per_cycle.get(name).map_or(0, |o| o.calls);
    for (who, t) in [("plant", &p), ("controller", &c)] {
        assert!(
            calls(t, "openat") >= 1,
            "{who}: no connection set up in the cycle: {t:?}"
        );
    }
    // Torn down: unmapped. Whether the plant or the leaving subscriber
    // removes the connection's file (`unlink`) is a race `check_cycle`
    // allows either way (a fresh-clone CI run of 415c954 saw the
    // subscriber win: `munmap` and `close` alone).
    assert!(
        calls(&p, "munmap") >= 1,
        "plant: no connection torn down: {p:?}"
    );
}

/// A rogue churning publishers on sensor (`bench chaos-flood --mode
/// churn`) for 1.5 s of an audited 3 s loop, the data services made with
/// `slots` link slots: the controller's tally (every cycle of it checked
/// to make its wait's calls only, unless `joins`), and what the rogue said.
fn controller_beside_a_churn(slots: &str, joins: bool) -> (SyscallTally, serde_json::Value) {
    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-syscalls-churn{slots}-{}", std::process::id());
    let mut args = vec!["--prefix", &prefix, "--duration", "3"];
    args.extend(AUDIT);
    let pair = Command::new(bin("bench"))
        .args(["pair", "--json", "--out"])
        .arg(dir.path())
        .args(&args)
        .env(common::channel::LINK_SLOTS_VAR, slots)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Opened, not made, until the plant has made it with the slots asked
    // for (an observer that made it first would make it with none).
    integration_tests::wait_for_ports::<common::msg::PlantState>(
        &common::channel::ServiceNames::new(&prefix)
            .unwrap()
            .plant_state,
        "the plant's publisher",
        Duration::from_secs(30),
        |publishers, _| publishers >= 1,
    );
    wait_for_plant_state(
        &prefix,
        "the loop past warm-up",
        Duration::from_secs(30),
        |p| p.seq >= 800,
    );
    let rogue = Command::new(bin("bench"))
        .args(["chaos-flood", "--prefix", &prefix, "--service", "sensor"])
        .args(["--mode", "churn", "--seconds", "1.5"])
        .output()
        .unwrap();
    assert!(
        rogue.status.success(),
        "{}",
        String::from_utf8_lossy(&rogue.stderr)
    );
    let out = pair.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let said = serde_json::from_slice(&rogue.stdout).unwrap();
    if joins {
        // Connections to publishers made and unmade in the receiver's
        // cycle are not the shapes `check_cycle` knows (a subscriber's
        // joining): only their presence is checked.
        let (_, c) = reports(dir.path());
        return (c.syscalls.expect("controller.json has the audit"), said);
    }
    // The rogue's own subscriber (it reads the seq to forge) joins the
    // plant's side.
    let (_, c) = check_run_as("auto", [true, false], dir.path());
    (c, said)
}

/// With no free publisher slot (the default) a churning rogue is refused
/// before it has a publisher, and every cycle of the controller makes
/// only its wait's calls; with room for links the same rogue makes the
/// controller's `receive()` connect to its publishers in the cycle.
#[test]
fn a_churned_publisher_costs_the_cycle_no_syscall_unless_the_service_has_room_for_it() {
    let _one = integration_tests::one_loop();
    let (_, said) = controller_beside_a_churn("0", false);
    assert!(
        said["publishers"] == 0 && said["refused"].as_u64().unwrap() > 0,
        "{said}"
    );
    let (open, said) = controller_beside_a_churn("3", true);
    assert!(said["publishers"].as_u64().unwrap() > 1, "{said}");
    let connected = open.per_cycle.get("openat").map_or(0, |o| o.calls);
    assert!(
        connected >= 1,
        "with room for the rogue, no connection in the controller's cycle: {:?}",
        open.per_cycle
    );
}
