//! Access control: a loop's services are reachable only by the user who
//! started it (iceoryx2's default, owner-only permissions; see
//! `common::channel::config`). As root, the test starts a loop, then runs
//! the loop's own peers as `nobody` on the same prefix: a controller that
//! would publish `<prefix>/torque` and a logger that would only subscribe.
//! Both must be refused, naming the services and the permission problem,
//! while the same logger run as root reaches the loop (the control: the
//! intruder's command is one that works for the right user), and every
//! torque the plant applied must be the controller's.
//!
//! Needs root (no other user may start a process as `nobody`), `setpriv`
//! (util-linux) and a user `nobody`: ignored by default, so that the
//! README's test command passes as any user without passing this untested;
//! `.ci/run` runs it as root (`cargo test … -- --ignored`). Run anywhere it
//! fails, naming what is missing.

use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::Duration;

use common::msg::flags;
use common::report;
use integration_tests::bin;

/// This machine cannot run the check: the test fails, naming why.
fn cannot_run(why: &str) -> ! {
    panic!("the access test needs root, setpriv and a user nobody: {why}");
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `id <flag> nobody`.
fn id_of_nobody(flag: &str) -> Option<String> {
    let o = Command::new("id").args([flag, "nobody"]).output().ok()?;
    o.status
        .success()
        .then(|| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

/// A command run as `uid:gid` with no supplementary groups.
struct Other {
    uid: String,
    gid: String,
}

impl Other {
    fn command(&self, program: &Path) -> Command {
        let mut c = Command::new("setpriv");
        c.arg(format!("--reuid={}", self.uid))
            .arg(format!("--regid={}", self.gid))
            .arg("--clear-groups")
            .arg(program);
        c
    }

    fn can_run(&self, program: &Path) -> bool {
        self.command(program)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    }
}

/// The binary as `other` can run it: in place, or copied into a folder
/// anyone may read when the build's path is closed to other users.
fn runnable(other: &Other, name: &str, spare: &Path) -> Option<PathBuf> {
    let path = bin(name);
    if other.can_run(&path) {
        return Some(path);
    }
    let copy = spare.join(name);
    std::fs::copy(&path, &copy).ok()?;
    std::fs::set_permissions(&copy, std::fs::Permissions::from_mode(0o755)).ok()?;
    other.can_run(&copy).then_some(copy)
}

/// Every iceoryx2 file and folder of this machine that anyone but its owner
/// may use, except iceoryx2's node counter (open to all on purpose).
fn open_to_others() -> Vec<String> {
    fn walk(dir: &Path, root: &str, found: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let name = path.to_string_lossy().into_owned();
            if !name.contains("iox2") && !name.starts_with(root) {
                continue;
            }
            let Ok(meta) = std::fs::symlink_metadata(&path) else {
                continue; // gone meanwhile
            };
            let mode = meta.permissions().mode();
            // "Others" may do nothing; folders may be read by the group.
            let loose = mode & 0o007 != 0 || (!meta.is_dir() && mode & 0o070 != 0);
            if loose && !name.ends_with("global_mgmt") {
                found.push(format!("{name} {:o}", mode & 0o7777));
            }
            if meta.is_dir() {
                walk(&path, root, found);
            }
        }
    }
    let root = common::channel::config().global.root_path().to_string();
    let mut found = Vec::new();
    if let Ok(meta) = std::fs::metadata(&root) {
        let mode = meta.permissions().mode();
        if mode & 0o007 != 0 {
            found.push(format!("{root} {:o}", mode & 0o7777));
        }
    }
    walk(Path::new(&root), &root, &mut found);
    walk(Path::new("/dev/shm"), &root, &mut found);
    found
}

/// `nobody`, and the loop's peers as `nobody` can run them.
struct Intruder {
    other: Other,
    /// A folder anyone may use: copies of the binaries, nobody's output.
    spare: tempfile::TempDir,
    controller: PathBuf,
    logger: PathBuf,
}

/// This machine can run a peer as `nobody`, or the test fails naming why.
fn nobody_can_run_the_loops_peers() -> Intruder {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        cannot_run("not root, so no process can be started as another user");
    }
    let setpriv = Command::new("setpriv")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !setpriv {
        cannot_run("setpriv not found");
    }
    let (Some(uid), Some(gid)) = (id_of_nobody("-u"), id_of_nobody("-g")) else {
        cannot_run("no user nobody");
    };
    let other = Other { uid, gid };
    let spare = tempfile::tempdir().unwrap();
    std::fs::set_permissions(spare.path(), std::fs::Permissions::from_mode(0o777)).unwrap();
    let (Some(intruder_controller), Some(intruder_logger)) = (
        runnable(&other, "controller-proc", spare.path()),
        runnable(&other, "logger-proc", spare.path()),
    ) else {
        cannot_run("nobody cannot execute the binaries, not even copied to a temporary folder");
    };
    Intruder {
        other,
        spare,
        controller: intruder_controller,
        logger: intruder_logger,
    }
}

#[test]
#[ignore = "needs root, setpriv and a user nobody (runs a peer as another user); .ci/run runs it"]
fn another_user_cannot_open_the_loops_services_or_publish_a_torque() {
    let _one = integration_tests::one_loop();
    let intruder = nobody_can_run_the_loops_peers();

    let dir = tempfile::tempdir().unwrap();
    let prefix = format!("test-access-{}", std::process::id());
    let (controller, plant) = start_the_loop(dir.path(), &prefix);

    // While the loop runs: nothing of iceoryx2's is open to other users.
    let loose = open_to_others();
    assert!(
        loose.is_empty(),
        "iceoryx2 files other users may use:\n{}",
        loose.join("\n")
    );

    roots_logger_reaches_the_loop(&intruder, dir.path(), &prefix);
    nobodys_controller_is_refused(&intruder, &prefix);
    nobodys_logger_is_refused(&intruder, &prefix);

    let plant = plant.wait_with_output().unwrap();
    let plant_err = stderr(&plant);
    assert!(plant.status.success(), "plant: {plant_err}");
    let controller = controller.wait_with_output().unwrap();
    let err = stderr(&controller);
    assert!(controller.status.success(), "controller: {err}");
    assert!(err.contains("ended: end"), "{err}");

    every_torque_applied_is_our_controllers(dir.path(), &plant_err);
}

/// Our controller and plant on `prefix`, writing into `dir`, once the
/// plant has an answered cycle past 100: (controller, plant).
fn start_the_loop(dir: &Path, prefix: &str) -> (Child, Child) {
    // A slow rate, woken by events: on a loaded VM a spinning pair would
    // miss most cycles, and the test needs answered ones to compare.
    let lp = ["--rate", "250", "--wait", "event"];
    let controller = Command::new(bin("controller-proc"))
        .args(lp)
        .args(["--prefix", prefix, "--core", "1", "--out"])
        .arg(dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(bin("plant-proc"))
        .args(lp)
        .args([
            "--prefix",
            prefix,
            "--duration",
            "6",
            "--core",
            "0",
            "--out",
        ])
        .arg(dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    integration_tests::wait_for_plant_state(
        prefix,
        "answered cycle past 100",
        Duration::from_secs(30),
        integration_tests::answered_at_or_after(100),
    );
    (controller, plant)
}

fn roots_logger_reaches_the_loop(intruder: &Intruder, dir: &Path, prefix: &str) {
    // The control: as root, the logger reaches the loop.
    let root_csv = dir.join("root-logger.csv");
    let root_logger = Command::new(&intruder.logger)
        .args(["--prefix", prefix, "--duration", "0.5", "--out"])
        .arg(&root_csv)
        .output()
        .unwrap();
    let err = stderr(&root_logger);
    assert!(root_logger.status.success(), "root's logger: {err}");
    let counts: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("root-logger.csv.json")).unwrap())
            .unwrap();
    assert!(
        counts["sensor"]["received"].as_u64().unwrap() > 0,
        "root's logger received nothing: {counts}"
    );
}

fn nobodys_controller_is_refused(intruder: &Intruder, prefix: &str) {
    // nobody's controller: it would publish <prefix>/torque.
    let refused = intruder
        .other
        .command(&intruder.controller)
        .args([
            "--prefix",
            prefix,
            "--core",
            "none",
            "--wait-for-plant",
            "1",
        ])
        .output()
        .unwrap();
    let err = stderr(&refused);
    assert!(!refused.status.success(), "nobody's controller ran: {err}");
    assert!(
        err.contains(&format!("'{prefix}/torque'")) && err.contains(&format!("'{prefix}/sensor'")),
        "the refusal does not name the services: {err}"
    );
    assert!(
        err.contains("may not use it") && !err.contains("already publishing"),
        "refused for another reason than permissions: {err}"
    );
}

fn nobodys_logger_is_refused(intruder: &Intruder, prefix: &str) {
    // nobody's logger: it would only subscribe.
    let nobody_csv = intruder.spare.path().join("nobody-logger.csv");
    let refused = intruder
        .other
        .command(&intruder.logger)
        .args([
            "--prefix",
            prefix,
            "--duration",
            "0.5",
            "--wait-for-loop",
            "1",
        ])
        .arg("--out")
        .arg(&nobody_csv)
        .output()
        .unwrap();
    let err = stderr(&refused);
    assert!(!refused.status.success(), "nobody's logger ran: {err}");
    assert!(
        err.contains(&format!("'{prefix}/sensor'")) && err.contains("may not use it"),
        "{err}"
    );
}

fn every_torque_applied_is_our_controllers(dir: &Path, plant_err: &str) {
    // Every torque the plant applied is the one our controller sent for
    // that cycle: nobody else answered.
    let rows = report::read_plant_csv(&dir.join("plant-trajectory.csv")).unwrap();
    let tel = report::read_telemetry_csv(&dir.join("controller-telemetry.csv")).unwrap();
    assert_eq!(rows.len(), 1500);
    let sent: std::collections::HashMap<u64, f64> = tel.iter().map(|t| (t.seq, t.u)).collect();
    let mut applied = 0;
    for r in &rows {
        if r.flags & (flags::MISS | flags::SAFE) != 0 {
            continue;
        }
        assert_eq!(
            r.flags & flags::REJECTED,
            0,
            "seq {}: a torque rejected",
            r.seq
        );
        assert_eq!(
            sent.get(&r.seq),
            Some(&r.u),
            "seq {}: the plant applied a torque our controller did not send",
            r.seq
        );
        applied += 1;
    }
    assert!(
        applied > 1000,
        "only {applied} answered cycles to compare: {plant_err}"
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("plant.json")).unwrap()).unwrap();
    // Torques for another cycle are our controller's late answers, one per
    // missed cycle at most: a second publisher would add to them.
    let n = |k: &str| rep[k].as_u64().unwrap();
    assert!(
        n("stale_torques") <= n("deadline_misses") + n("warmup_misses"),
        "{rep}"
    );
}
