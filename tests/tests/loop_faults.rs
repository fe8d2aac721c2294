//! Faults around a running loop, with real processes: a logger stalled in
//! the middle of a lockstep run, two loops at once on two prefixes, and the
//! damping safe state once the controller is killed. The lockstep loops
//! are compared with the offline simulation bit for bit, so any sample
//! that went astray (a publisher waiting on a stalled subscriber, a torque
//! from the other loop) shows as a mismatch at its cycle.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::config::Config;
use common::msg::{flags, PlantState};
use common::report::{self, PairSummary};
use common::sim::Simulation;
use integration_tests::{
    answered_at_or_after, bin, signal, spawn_pair, spawn_until_said, PlantStateWatch,
};
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{} not written: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn count(v: &Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no count {key} in {v}"))
}

/// `bench config ARGS…` written to `path`: one configuration for every
/// process of a loop and for the offline run it is compared with.
fn write_config(path: &Path, args: &[&str]) -> Config {
    let out = Command::new(bin("bench"))
        .arg("config")
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    std::fs::write(path, &out.stdout).unwrap();
    Config::from_file(path).unwrap()
}

/// A lockstep loop's records are the offline simulation of `cfg` bit for
/// bit: every cycle run in order and answered, the motor angle, the torque
/// the controller sent and the one the plant applied. Returns the plant's rows.
fn assert_offline_exact(
    what: &str,
    cfg: &Config,
    plant_csv: &Path,
    telemetry_csv: &Path,
) -> Vec<PlantState> {
    let plant = report::read_plant_csv(plant_csv).unwrap();
    let tel = report::read_telemetry_csv(telemetry_csv).unwrap();
    let sim = Simulation::new(cfg).unwrap().run();
    assert_eq!(plant.len(), sim.rows.len(), "{what}: cycles run");
    assert_eq!(tel.len(), sim.rows.len(), "{what}: every sample answered");
    for (k, ((p, t), s)) in plant.iter().zip(&tel).zip(&sim.rows).enumerate() {
        assert_eq!((p.seq, t.seq), (k as u64, k as u64), "{what}: seqs");
        assert_eq!(p.flags & flags::MISS, 0, "{what}: cycle {k} missed");
        assert_eq!(p.x[2], s.y, "{what}: y at cycle {k}");
        assert_eq!(t.u, s.u, "{what}: u sent at cycle {k}");
        assert_eq!(p.u, s.u, "{what}: u applied at cycle {k}");
    }
    plant
}

/// SIGCONT on drop: a stopped process is never left behind by a failed check.
struct Resume<'a>(&'a Child);

impl Drop for Resume<'_> {
    fn drop(&mut self) {
        signal(self.0, libc::SIGCONT);
    }
}

#[test]
fn a_stalled_logger_loses_only_its_own_samples_and_the_lockstep_loop_stays_exact() {
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let (plant_dir, controller_dir) = (dir.path().join("plant"), dir.path().join("controller"));
    std::fs::create_dir(&plant_dir).unwrap();
    std::fs::create_dir(&controller_dir).unwrap();
    let prefix = format!("test-stalled-logger-{}", std::process::id());
    // 5000 cycles. With the hybrid wait a lockstep controller sleeps until
    // T − 200 µs after each sample, so the loop runs at most 1.25× real
    // time: the plant is still running when the stall below ends.
    let cfg_path = dir.path().join("config.toml");
    let cfg = write_config(&cfg_path, &["--rate", "1000", "--duration", "5"]);
    let cfg_arg = cfg_path.to_str().unwrap();
    let csv_path = dir.path().join("logger.csv");

    let controller = Command::new(bin("controller-proc"))
        .args(["--prefix", &prefix, "--core", "1", "--config", cfg_arg])
        .args(["--wait", "hybrid", "--plant-timeout", "30", "--out"])
        .arg(&controller_dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (logger, logger_said) = spawn_until_said(
        Command::new(bin("logger-proc"))
            .args(["--prefix", &prefix, "--out"])
            .arg(&csv_path),
        "subscribed",
        Duration::from_secs(30),
    );
    let watch = PlantStateWatch::open(&prefix);
    let plant = Command::new(bin("plant-proc"))
        .args(["--prefix", &prefix, "--core", "0", "--config", cfg_arg])
        .args([
            "--lockstep",
            "--controller-timeout",
            "30",
            "--wait",
            "hybrid",
        ])
        .arg("--out")
        .arg(&plant_dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let running = watch.wait(
        "answered cycle past 100",
        Duration::from_secs(30),
        answered_at_or_after(100),
    );
    stall_for_more_than_its_buffer(&watch, &logger, running.seq);

    let plant = plant.wait_with_output().unwrap();
    let controller = controller.wait_with_output().unwrap();
    let logger = logger.wait_with_output().unwrap();
    let logger_err = logger_said.join().unwrap();
    for (name, out) in [("plant", &plant), ("controller", &controller)] {
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // (a) The publishers never waited for it: the loop is the offline run.
    let rows = assert_offline_exact(
        "stalled logger",
        &cfg,
        &plant_dir.join(report::PLANT_TRAJECTORY),
        &controller_dir.join(report::CONTROLLER_TELEMETRY),
    );
    let rep = read_json(&plant_dir.join(report::PLANT_REPORT));
    assert_eq!(rep["lockstep"], true, "{rep}");
    assert_eq!(count(&rep, "deadline_misses"), 0, "{rep}");

    // (b) The logger ends cleanly, having lost what its buffer could not hold.
    assert!(logger.status.success(), "{logger_err}");
    let counts = read_json(&dir.path().join("logger.csv.json"));
    assert_eq!(counts["end_reason"], "end", "{counts}");
    assert_logged_rows_are_the_plant_s(&csv_path, &counts, &rows);
}

/// SIGSTOPs the logger for at least 2 s, and until the plant has published
/// well over the 1024 plant-state samples (`OBSERVER_BUFFER`) its
/// subscriber holds since the stop, however fast or slow the loop runs.
fn stall_for_more_than_its_buffer(watch: &PlantStateWatch, logger: &Child, seen: u64) {
    // The logger has drained no state newer than the plant's at the stop,
    // and the watch trails the plant by a millisecond or so: the margin.
    let before_stop = watch.newest().map_or(seen, |s| s.seq);
    signal(logger, libc::SIGSTOP);
    let _resume = Resume(logger);
    std::thread::sleep(Duration::from_secs(2));
    watch.wait(
        "plant-state 1536 past the logger's stop",
        Duration::from_secs(120),
        |s| s.seq >= before_stop + 1536,
    );
}

/// The logger's rows are plant rows, in order, from seq 0 to the last
/// cycle; the seqs between them are exactly the plant-state samples it
/// counts as missed, and there were some.
fn assert_logged_rows_are_the_plant_s(csv_path: &Path, counts: &Value, plant: &[PlantState]) {
    let states = &counts["plant_state"];
    let missed = count(states, "missed");
    assert!(missed > 0, "the stall lost nothing: {counts}");
    let rows = integration_tests::read_logger_rows(csv_path);
    let seqs: Vec<u64> = rows.iter().map(|r| r.seq).collect();
    assert_eq!(seqs.first(), Some(&0), "{counts}");
    assert_eq!(seqs.last(), Some(&(plant.len() as u64 - 1)), "{counts}");
    assert!(seqs.windows(2).all(|w| w[1] > w[0]), "seqs not increasing");
    let gaps: u64 = seqs.windows(2).map(|w| w[1] - w[0] - 1).sum();
    assert_eq!(gaps, missed, "{counts}");
    assert_eq!(seqs.len() as u64 + missed, plant.len() as u64);
    assert_eq!(count(counts, "rows_written"), seqs.len() as u64);
    assert_eq!(count(states, "received"), seqs.len() as u64);
    for (r, &seq) in rows.iter().zip(&seqs) {
        let p = &plant[seq as usize];
        assert_eq!(r.t, p.sim_time, "t at {seq}");
        assert_eq!(r.y, p.x[2], "y at {seq}");
        assert_eq!(r.u, p.u, "u at {seq}");
        assert_eq!(r.x, p.x, "q1, q1_dot, q2, q2_dot at {seq}");
        assert_eq!(r.flags, p.flags, "flags at {seq}");
        assert_eq!(r.miss_run, p.miss_run, "miss_run at {seq}");
        assert_eq!(r.t_sample_ns, p.t_sample_ns, "t_sample_ns at {seq}");
        assert_eq!(r.t_torque_ns, p.t_torque_ns, "t_torque_ns at {seq}");
    }
}

#[test]
fn two_lockstep_loops_at_once_on_two_prefixes_are_each_their_own_offline_run() {
    let _one = integration_tests::one_loop();
    let pid = std::process::id();
    // Same rate and length, different references: a sample or a torque
    // of the other loop would pass the rate check and show only as a value.
    let loops = ["cosine", "step"].map(|tag| {
        let dir = tempfile::tempdir().unwrap();
        let prefix = format!("test-two-loops-{tag}-{pid}");
        let args = [
            "--prefix",
            &prefix,
            "--lockstep",
            "--controller-timeout",
            "30",
            "--rate",
            "1000",
            // 1000 cycles each: four spinning processes on two cores.
            "--duration",
            "1",
            "--reference",
            tag,
        ];
        let child = spawn_pair(dir.path(), &args);
        (
            tag,
            dir,
            std::thread::spawn(move || child.wait_with_output().unwrap()),
        )
    });
    let mut trajectories = Vec::new();
    for (tag, dir, run) in loops {
        let out = run.join().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{tag}: {err}");
        let s = PairSummary::from_json(&out.stdout).unwrap_or_else(|e| panic!("{tag}: {e}: {err}"));
        assert!(s.plant.lockstep, "{tag}");
        assert_eq!(
            (s.plant.deadline_misses, s.plant.warmup_misses),
            (0, 0),
            "{tag}"
        );
        assert!(s.same_as_offline(), "{tag}: {:?}", s.offline_difference);
        let cfg = Config::from_file(&dir.path().join(report::CONFIG)).unwrap();
        let plant = assert_offline_exact(
            tag,
            &cfg,
            &dir.path().join(report::PLANT_TRAJECTORY),
            &dir.path().join(report::CONTROLLER_TELEMETRY),
        );
        trajectories.push(plant);
    }
    // The two loops are told apart by their values (so cross-talk would
    // have shown above): their motor angles differ on nearly every cycle.
    let (a, b) = (&trajectories[0], &trajectories[1]);
    let differ = a.iter().zip(b).filter(|(a, b)| a.x[2] != b.x[2]).count();
    assert!(
        differ > a.len() * 9 / 10,
        "only {differ} of {} cycles differ",
        a.len()
    );
}

#[test]
fn with_the_controller_killed_the_damping_safe_state_brakes_the_motor_to_the_end() {
    const D: f64 = 2.0;
    let _one = integration_tests::one_loop();
    let prefix = format!("test-damping-{}", std::process::id());
    let run = integration_tests::kill_the_controller_mid_run(
        &prefix,
        &["--safe-torque", "damping", "--safe-damping", &D.to_string()],
    );
    let (rows, rep) = (&run.rows, &run.report);
    assert_eq!(rep["safe_torque"], "damping", "{rep}");
    assert_damping_law(rows, D);
    let safe = rows.iter().filter(|r| r.flags & flags::SAFE != 0).count() as u64;
    assert_eq!(count(&rep["watchdog"], "safe_cycles"), safe, "{rep}");

    // Killed: no answer from the last one to the end, so the safe state
    // that began then (at the 3rd miss in a row, or earlier if the loop was
    // already safe) lasts to the last cycle. Whether any cycle before the
    // kill was safe is the VM's business: misses happen, three in a row too.
    let (after, first_safe) = integration_tests::safe_to_the_end_after_the_last_answer(rows, 3);
    // It brakes: not the zero law.
    assert!(after[first_safe..].iter().any(|r| r.u != 0.0));
}

/// Every SAFE cycle applied the damping torque `0 − D q2'` of the state it
/// was applied to: `PlantTask::make_safe` reads the arm's state before the
/// step, which is the row's `x` (the state at the sample), and the CSV
/// round-trips each f64 exactly, so the comparison is exact. The law is
/// limited to ±u_max like the controller's answers (`SafeTorque::torque`).
fn assert_damping_law(rows: &[PlantState], d: f64) {
    let u_max = common::config::Config::default().controller.u_max;
    for r in rows.iter().filter(|r| r.flags & flags::SAFE != 0) {
        let law = (0.0 - d * r.x[3]).clamp(-u_max, u_max);
        assert_eq!(r.u, law, "seq {}: q2' = {}", r.seq, r.x[3]);
    }
}
