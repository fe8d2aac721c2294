//! A plant that goes away while the controller keeps running: killed and
//! replaced on the same prefix (a new episode), or frozen for less or more
//! than the controller's `--plant-timeout`. Outcomes and counts only,
//! never a time.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::config::Config;
use common::msg::flags;
use common::report::{self, ControllerReport, EndReason, PlantReport};
use common::sim::Simulation;
use integration_tests::{answered_at_or_after, bin, signal, wait_for_plant_state};

/// Kills what a failed assertion would leave running.
struct Reaped(Option<Child>);

impl Reaped {
    fn take(&mut self) -> Child {
        self.0.take().expect("still running")
    }
}

impl Drop for Reaped {
    fn drop(&mut self) {
        if let Some(c) = &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn controller(prefix: &str, plant_timeout: &str, out: &Path) -> Reaped {
    Reaped(Some(
        Command::new(bin("controller-proc"))
            .args(["--prefix", prefix, "--core", "1"])
            .args(["--plant-timeout", plant_timeout, "--out"])
            .arg(out)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ))
}

fn plant(prefix: &str, args: &[&str], out: &Path) -> Reaped {
    Reaped(Some(
        Command::new(bin("plant-proc"))
            .args(["--prefix", prefix, "--core", "0", "--out"])
            .arg(out)
            .args(args)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ))
}

/// Waits for the child; its exit code and stderr.
fn finished(mut c: Reaped) -> (Option<i32>, String) {
    let out = c.take().wait_with_output().unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn read<T: serde::de::DeserializeOwned>(path: &Path) -> T {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn running(prefix: &str, past: u64) {
    wait_for_plant_state(
        prefix,
        &format!("an answered cycle past {past}"),
        Duration::from_secs(30),
        answered_at_or_after(past),
    );
}

fn recording_logger(prefix: &str, dir: &Path) -> Reaped {
    Reaped(Some(
        Command::new(bin("logger-proc"))
            .args(["--prefix", prefix, "--out"])
            .arg(dir.join("logger.csv"))
            .arg("--record")
            .arg(dir.join("loop.fjr"))
            .arg("--rosbag2")
            .arg(dir.join("bag"))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ))
}

/// The logger ended on the new plant's END, its recording in two files:
/// the first episode's ended at the restart, the second holds only the
/// new episode's rows, each what the offline run has; and its ROS 2 bag
/// in two bags, each holding its recording's rows exactly.
fn assert_recorded_per_episode(logger: Reaped, dir: &Path, sim: &common::sim::SimRun) {
    let (code, err) = finished(logger);
    assert_eq!(code, Some(0), "logger-proc: {err}");
    assert!(
        err.contains("plant episode 2 is recorded to") && err.contains("loop.episode2.fjr"),
        "{err}"
    );
    let first = flexjoint_recording::Recording::open(&dir.join("loop.fjr")).unwrap();
    assert!(
        first.trailer.last_seq().is_some_and(|s| s >= 300),
        "{:?}",
        first.trailer
    );
    let second = flexjoint_recording::Recording::open(&dir.join("loop.episode2.fjr")).unwrap();
    assert_eq!(second.trailer.first_seq, 0);
    let rows: Vec<_> = second.rows().unwrap().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 1000, "{:?}", second.trailer);
    let mut answered = 0;
    for (k, r) in rows.iter().enumerate().filter(|(_, r)| r.answered()) {
        assert_eq!((r.seq, r.u), (k as u64, sim.rows[k].u), "recorded row {k}");
        answered += 1;
    }
    assert!(answered > 0, "{:?}", second.trailer);
    for (rec, bag) in [("loop.fjr", "bag"), ("loop.episode2.fjr", "bag.episode2")] {
        integration_tests::viewers_check(
            "check_rosbag2.py",
            &[dir.join(rec).as_os_str(), dir.join(bag).as_os_str()],
        );
    }
}

#[test]
fn a_plant_restarted_within_the_timeout_is_a_new_episode_served_from_the_start() {
    let _one = integration_tests::one_loop();
    let (c_dir, p1_dir, p2_dir) = (tempdir(), tempdir(), tempdir());
    let prefix = format!("test-episodes-{}", std::process::id());
    // Lockstep: both episodes are then exact on any machine.
    let c = controller(&prefix, "20", c_dir.path());
    // A logger recording across the restart: a file per plant episode.
    let logger = recording_logger(&prefix, c_dir.path());
    let mut first = plant(&prefix, &["--lockstep", "--duration", "600"], p1_dir.path());
    running(&prefix, 300);
    let mut dead = first.take();
    dead.kill().unwrap();
    dead.wait().unwrap();
    let second = plant(&prefix, &["--lockstep", "--duration", "1"], p2_dir.path());
    let (code, err) = finished(second);
    assert_eq!(code, Some(0), "the new plant: {err}");
    let (code, err) = finished(c);
    assert_eq!(
        code,
        Some(0),
        "the controller served the new plant to its END: {err}"
    );
    assert!(err.contains("from 2 plant episode(s)"), "{err}");

    let rep: ControllerReport = read(&c_dir.path().join(report::CONTROLLER_REPORT));
    assert_eq!(
        (rep.plant_episodes, rep.end_reason),
        (2, EndReason::End),
        "{rep:?}"
    );
    assert_eq!(
        rep.sensor_rejections.stale, 0,
        "seq 0 again is a new plant, not stale"
    );
    // The killed plant's connection is torn down in the controller's
    // cycle: its blocks came from the pool, so freeing them calls no
    // system allocator (they came from the system when the pool was armed
    // after the wait for the first plant, and `bench chaos` saw the free).
    assert_eq!(rep.allocations_in_cycle, 0, "{rep:?}");
    let p2: PlantReport = read(&p2_dir.path().join(report::PLANT_REPORT));
    assert_eq!((p2.cycles, p2.deadline_misses), (1000, 0));
    assert_eq!(p2.controller_episodes, 1, "one controller answered it");

    // The new episode is the offline simulation from its start, bit for
    // bit: the controller began again from the initial ẑ, θ and η.
    let sim = Simulation::new(&Config::default()).unwrap().run();
    let rows = report::read_plant_csv(&p2_dir.path().join(report::PLANT_TRAJECTORY)).unwrap();
    assert_eq!(rows.len(), 1000);
    for (k, p) in rows.iter().enumerate() {
        assert_eq!(p.seq, k as u64);
        assert_eq!(p.x[2], sim.rows[k].y, "y at cycle {k} of the new episode");
        assert_eq!(
            p.u, sim.rows[k].u,
            "applied u at cycle {k} of the new episode"
        );
    }
    // The controller's own record holds both episodes, the second one
    // whole and last.
    let tel = report::read_telemetry_csv(&c_dir.path().join(report::CONTROLLER_TELEMETRY)).unwrap();
    let again = &tel[tel.len() - 1000..];
    for (k, t) in again.iter().enumerate() {
        assert_eq!((t.seq, t.u), (k as u64, sim.rows[k].u), "telemetry {k}");
    }
    assert!(tel.len() > 1300, "the first episode was answered past 300");
    assert_eq!(rep.answered, tel.len() as u64);

    assert_recorded_per_episode(logger, c_dir.path(), &sim);
}

#[test]
fn a_plant_frozen_shorter_than_the_timeout_is_served_again_with_its_counts_adding_up() {
    let _one = integration_tests::one_loop();
    let (c_dir, p_dir) = (tempdir(), tempdir());
    let prefix = format!("test-plant-frozen-{}", std::process::id());
    let c = controller(&prefix, "10", c_dir.path());
    let p = plant(
        &prefix,
        &["--duration", "4", "--rate", "1000"],
        p_dir.path(),
    );
    running(&prefix, 300);
    let child = p.0.as_ref().unwrap();
    signal(child, libc::SIGSTOP);
    // The scenario: the plant stays frozen for 1 s, well inside the
    // controller's 10 s timeout.
    std::thread::sleep(Duration::from_secs(1));
    signal(child, libc::SIGCONT);
    let (code, err) = finished(p);
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = finished(c);
    assert_eq!(code, Some(0), "{err}");

    let rep: ControllerReport = read(&c_dir.path().join(report::CONTROLLER_REPORT));
    let pr: PlantReport = read(&p_dir.path().join(report::PLANT_REPORT));
    assert_eq!(
        (rep.end_reason, rep.plant_episodes),
        (EndReason::End, 1),
        "{rep:?}"
    );
    assert_eq!(pr.cycles, 4000);
    // Every period is either answered or counted as never seen.
    assert_eq!(rep.answered + rep.gaps, pr.cycles, "{rep:?}");
    // Answers resumed after the stop: the last cycle was answered.
    let tel = report::read_telemetry_csv(&c_dir.path().join(report::CONTROLLER_TELEMETRY)).unwrap();
    assert!(tel.last().unwrap().seq > 300);
    let rows = report::read_plant_csv(&p_dir.path().join(report::PLANT_TRAJECTORY)).unwrap();
    let answered_after_stop = rows
        .iter()
        .filter(|r| r.seq > 300 && r.flags & flags::MISS == 0)
        .count();
    assert!(answered_after_stop > 0, "the plant was answered again");
    assert!(
        rows.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "seqs continuous"
    );
}

#[test]
fn a_plant_frozen_longer_than_the_timeout_ends_the_controller_as_plant_gone() {
    let _one = integration_tests::one_loop();
    let (c_dir, p_dir) = (tempdir(), tempdir());
    let prefix = format!("test-plant-gone-{}", std::process::id());
    let c = controller(&prefix, "0.5", c_dir.path());
    let p = plant(
        &prefix,
        &["--duration", "600", "--rate", "1000"],
        p_dir.path(),
    );
    running(&prefix, 300);
    signal(p.0.as_ref().unwrap(), libc::SIGSTOP);
    let (code, err) = finished(c);
    signal(p.0.as_ref().unwrap(), libc::SIGCONT);
    drop(p);
    assert_eq!(code, Some(3), "{err}");
    assert!(err.contains("ended: plant-gone"), "{err}");
    let rep: ControllerReport = read(&c_dir.path().join(report::CONTROLLER_REPORT));
    assert_eq!(
        (rep.end_reason, rep.plant_episodes),
        (EndReason::PlantGone, 1)
    );
    // The barrier saw an answered cycle past 300 (the controller may have
    // missed some before it: latest wins), so it answered at least once.
    assert!(rep.answered >= 1, "{rep:?}");
}

fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}
