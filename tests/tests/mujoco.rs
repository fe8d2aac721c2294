//! MuJoCo as the plant (`examples/mujoco/plant.py`, docs/mujoco.md):
//! the paper's arm as `bench config --mjcf` writes it, in lockstep with
//! controller-proc, is `bench sim`'s loop cycle for cycle; so is the same
//! arm under other names and a gear, and a softer spring is the stiffness
//! fault of the same factor; a real-time run's counts add up; a y of NaN
//! is outside any bound; bad models and what MJCF cannot say are refused
//! by name.
//!
//! The Python comes from `$FLEXJOINT_MUJOCO_PYTHON`, or from a virtual
//! environment at `target/py-mujoco` that the first test creates from
//! `examples/mujoco/requirements.txt`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use common::compare::Difference;
use common::config::Config;
use common::msg::{flags, MissCause};
use common::sim::Simulation;
use integration_tests::{bin, mujoco_python, read_py_plant, workspace};

/// MuJoCo's RK4 against the project's RK4, both of eq. (52): the bound the
/// issue asks for. Measured here: about 1e-13 rad over 10 s.
const LOCKSTEP_TOLERANCE_RAD: f64 = 1e-6;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn prefix(tag: &str) -> String {
    format!("mjtest-{tag}-{}", std::process::id())
}

fn plant_py() -> PathBuf {
    workspace().join("examples/mujoco/plant.py")
}

/// `bench config --mjcf` with `args`, into `dir/name`.
fn mjcf(dir: &Path, name: &str, args: &[&str]) -> PathBuf {
    let out = Command::new(bin("bench"))
        .args(["config", "--mjcf"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "bench config --mjcf: {}",
        stderr(&out)
    );
    let path = dir.join(name);
    std::fs::write(&path, &out.stdout).unwrap();
    path
}

/// controller-proc at `rate` on a fresh prefix, and the MuJoCo plant
/// with `plant_args` against it; both must end well. The plant's CSV and
/// JSON summary.
fn closed_loop(
    dir: &Path,
    rate: u32,
    seconds: u32,
    plant_args: &[&str],
) -> (Vec<(u64, f64, f64, u32)>, serde_json::Value) {
    let py = mujoco_python();
    let _one = integration_tests::one_loop();
    let p = prefix(&format!("{}", dir.file_name().unwrap().to_string_lossy()));
    let (rate, seconds) = (rate.to_string(), seconds.to_string());
    let controller = Command::new(bin("controller-proc"))
        .args(["--rate", &rate, "--duration", &seconds, "--prefix", &p])
        .args(["--wait-for-plant", "60", "--out"])
        .arg(dir)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (csv, json) = (dir.join("mujoco.csv"), dir.join("mujoco.json"));
    let plant = Command::new(py)
        .arg(plant_py())
        .args(["--rate", &rate, "--duration", &seconds, "--prefix", &p])
        .args(plant_args)
        .arg("--csv")
        .arg(&csv)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let controller = controller.wait_with_output().unwrap();
    assert!(
        plant.status.success(),
        "mujoco plant.py: {}",
        stderr(&plant)
    );
    assert!(
        controller.status.success() && stderr(&controller).contains("ended: end"),
        "controller-proc: {}",
        stderr(&controller)
    );
    let summary = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    (read_py_plant(&csv), summary)
}

/// The largest |y − y_sim| over the run, against `bench sim`'s loop of
/// `cfg` (the same step() the controller process calls): NaN if y is NaN
/// on any cycle, so that no bound holds it.
fn worst_against_sim(rows: &[(u64, f64, f64, u32)], cfg: &Config) -> f64 {
    let offline = Simulation::new(cfg).unwrap().run();
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.0, k as u64);
        assert_eq!(r.3 & flags::MISS, 0, "lockstep misses nothing: cycle {k}");
    }
    let d = Difference::of(rows.iter().map(|r| r.1), offline.rows.iter().map(|r| r.y));
    assert_eq!(d.rows, d.against_rows, "cycles run");
    d.max_abs_diff
}

fn config(rate: f64, seconds: f64) -> Config {
    let mut cfg = Config::default();
    cfg.sim.rate = rate;
    cfg.sim.duration = seconds;
    cfg
}

#[test]
fn the_mujoco_arm_in_lockstep_is_bench_sims_loop_cycle_for_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let arm = mjcf(dir.path(), "arm.xml", &["--rate", "1000"]);
    let (rows, summary) = closed_loop(
        dir.path(),
        1000,
        10,
        &["--model", arm.to_str().unwrap(), "--lockstep"],
    );
    assert_eq!(summary["integrator"], "mjINT_RK4", "{summary}");
    assert_eq!(summary["substeps"], 4, "{summary}");
    let worst = worst_against_sim(&rows, &config(1000.0, 10.0));
    eprintln!("MuJoCo against bench sim, 10 s at 1 kHz in lockstep: worst |Δy| = {worst:e} rad");
    assert!(worst <= LOCKSTEP_TOLERANCE_RAD, "worst |Δy| = {worst} rad");
}

/// The bound cannot pass by accident: a plant that writes `nan` for y (a
/// MuJoCo step gone unstable, say) on one cycle is not within 1e-6 rad of
/// `bench sim`, whatever its other cycles are.
#[test]
fn a_plant_that_writes_nan_is_not_within_the_lockstep_bound() {
    let cfg = config(1000.0, 0.2);
    let offline = Simulation::new(&cfg).unwrap().run();
    let mut rows: Vec<(u64, f64, f64, u32)> = (0..)
        .zip(&offline.rows)
        .map(|(k, r)| (k, r.y, r.u, 0))
        .collect();
    assert_eq!(worst_against_sim(&rows, &cfg), 0.0, "bench sim's own rows");
    rows[120].1 = "nan".parse().unwrap();
    let worst = worst_against_sim(&rows, &cfg);
    // NaN, so that `worst <= LOCKSTEP_TOLERANCE_RAD` fails as it should.
    assert!(
        worst.is_nan(),
        "a y of NaN passed as {worst} rad from bench sim"
    );
}

/// A user's model: the same arm with its hinges and actuator named
/// otherwise, a gear of 2 and a joint of something else beside it.
fn users_model(arm: &str) -> String {
    let renamed = arm
        .replace(r#"<joint name="link""#, r#"<joint name="shoulder""#)
        .replace(r#"<joint joint="link""#, r#"<joint joint="shoulder""#)
        .replace(r#"<joint name="motor""#, r#"<joint name="rotor_hinge""#)
        .replace(r#"<joint joint="motor""#, r#"<joint joint="rotor_hinge""#)
        .replace(
            r#"<motor name="motor" joint="motor" gear="1"/>"#,
            r#"<motor name="drive" joint="rotor_hinge" gear="2"/>"#,
        )
        .replace(r#"qpos="0 0" qvel="0 0""#, r#"qpos="0 0 0" qvel="0 0 0""#);
    // A pendulum of its own, untouched by the loop, declared first so
    // that the arm's joints are not the model's first ones.
    renamed.replace(
        "  <worldbody>\n",
        "  <worldbody>\n    <body name=\"bystander\" pos=\"1 0 0\">\n      <joint name=\"swing\" type=\"hinge\" axis=\"0 1 0\"/>\n      <inertial pos=\"0 0 -0.3\" mass=\"1\" diaginertia=\"0.01 0.01 0.01\"/>\n    </body>\n",
    )
}

#[test]
fn a_users_model_with_other_names_and_a_gear_is_the_same_arm() {
    let dir = tempfile::tempdir().unwrap();
    let arm = std::fs::read_to_string(mjcf(dir.path(), "arm.xml", &["--rate", "500"])).unwrap();
    let theirs = dir.path().join("theirs.xml");
    let model = users_model(&arm);
    assert!(!model.contains(r#"<joint name="link""#) && !model.contains(r#"<joint name="motor""#));
    std::fs::write(&theirs, model).unwrap();
    let (rows, _) = closed_loop(
        dir.path(),
        500,
        2,
        &[
            "--model",
            theirs.to_str().unwrap(),
            "--link-joint",
            "shoulder",
            "--motor-joint",
            "rotor_hinge",
            "--actuator",
            "drive",
            "--lockstep",
        ],
    );
    let worst = worst_against_sim(&rows, &config(500.0, 2.0));
    assert!(worst <= LOCKSTEP_TOLERANCE_RAD, "worst |Δy| = {worst} rad");
}

#[test]
fn a_softer_spring_in_the_model_is_bench_sims_stiffness_fault() {
    let dir = tempfile::tempdir().unwrap();
    let arm = std::fs::read_to_string(mjcf(dir.path(), "arm.xml", &["--rate", "1000"])).unwrap();
    let soft = dir.path().join("soft.xml");
    let edited = arm.replace(r#"stiffness="200""#, r#"stiffness="100""#);
    assert_ne!(
        edited, arm,
        "the spring's stiffness is where docs/mujoco.md says"
    );
    std::fs::write(&soft, edited).unwrap();
    let (rows, _) = closed_loop(
        dir.path(),
        1000,
        4,
        &["--model", soft.to_str().unwrap(), "--lockstep"],
    );
    let mut faulted = config(1000.0, 4.0);
    faulted.faults = vec!["stiffness=0.5@0".parse().unwrap()];
    let worst = worst_against_sim(&rows, &faulted);
    assert!(worst <= LOCKSTEP_TOLERANCE_RAD, "worst |Δy| = {worst} rad");
    // And it is another plant: the nominal loop differs.
    let nominal = worst_against_sim(&rows, &config(1000.0, 4.0));
    assert!(
        nominal > 1e-3,
        "a halved stiffness changed nothing ({nominal} rad)"
    );
}

#[test]
fn a_real_time_mujoco_run_accounts_for_every_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let arm = mjcf(dir.path(), "arm.xml", &["--rate", "1000"]);
    let (rows, s) = closed_loop(dir.path(), 1000, 3, &["--model", arm.to_str().unwrap()]);
    assert_eq!(rows.len(), 3000);
    assert!(rows.iter().enumerate().all(|(k, r)| r.0 == k as u64));
    for r in &rows {
        let missed = r.3 & flags::MISS != 0;
        assert_eq!(
            missed,
            MissCause::of_flags(r.3).is_some(),
            "seq {}: flags {:#x}",
            r.0,
            r.3
        );
    }
    let n = |k: &str| s[k].as_u64().unwrap_or_else(|| panic!("{k} in {s}"));
    assert_eq!(
        n("answered") + n("deadline_misses"),
        n("measured_cycles"),
        "{s}"
    );
    let by_cause: u64 = s["misses_by_cause"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(by_cause, n("deadline_misses"), "{s}");
    let warm = n("warmup_cycles") as usize;
    let misses = rows[warm..]
        .iter()
        .filter(|r| r.3 & flags::MISS != 0)
        .count() as u64;
    assert_eq!(misses, n("deadline_misses"), "{s}");
}

/// The plant on a bad model: exit 2, its words.
fn refused(model: &str, args: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.xml");
    std::fs::write(&path, model).unwrap();
    let out = Command::new(mujoco_python())
        .arg(plant_py())
        .args([
            "--model",
            path.to_str().unwrap(),
            "--prefix",
            &prefix("bad"),
        ])
        .args(args)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    stderr(&out)
}

#[test]
fn bad_models_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let arm = std::fs::read_to_string(mjcf(dir.path(), "arm.xml", &[])).unwrap();
    let e = refused(&arm, &["--link-joint", "elbow"]);
    assert!(
        e.contains("no joint 'elbow' (--link-joint); its joints: link, motor"),
        "{e}"
    );
    let slide = arm.replace(
        r#"<joint name="motor" type="hinge""#,
        r#"<joint name="motor" type="slide""#,
    );
    let e = refused(&slide, &[]);
    assert!(
        e.contains("joint 'motor' (--motor-joint) is a slide joint, not a hinge"),
        "{e}"
    );
    let unactuated = arm.replace(r#"<motor name="motor" joint="motor" gear="1"/>"#, "");
    let e = refused(&unactuated, &[]);
    assert!(e.contains("no actuator on the motor joint 'motor'"), "{e}");
    let e = refused(&arm, &["--actuator", "servo"]);
    assert!(
        e.contains("no actuator 'servo' (--actuator); its actuators: motor"),
        "{e}"
    );
    let limited = arm.replace(r#"gear="1"/>"#, r#"gear="1" ctrlrange="-10 10"/>"#);
    let e = refused(&limited, &[]);
    assert!(
        e.contains("limits the torque to 10 N·m below --u-max 50"),
        "{e}"
    );
    let e = refused(&arm, &["--rate", "300"]);
    assert!(e.contains("is not a whole fraction of the period"), "{e}");
    let e = refused("<mujoco><worldbody><body></mujoco>", &[]);
    assert!(e.contains("MuJoCo cannot load it"), "{e}");
}

#[test]
fn bench_config_refuses_what_mjcf_cannot_say() {
    let refuse = |args: &[&str], words: &str| {
        let out = Command::new(bin("bench"))
            .args(["config", "--mjcf"])
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(stderr(&out).contains(words), "{}", stderr(&out));
        assert!(out.stdout.is_empty(), "nothing half-written");
    };
    refuse(
        &["--preset", "printed"],
        "plant Km = 4500 is not k/Jm = 4000",
    );
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("faulted.toml");
    std::fs::write(
        &toml,
        "[[faults]]\nkind = \"stiffness\"\nvalue = 0.5\nat = 2.0\n",
    )
    .unwrap();
    refuse(
        &["--config", toml.to_str().unwrap()],
        "[[faults]] (stiffness=0.5@2)",
    );
    let pi = dir.path().join("pi.toml");
    std::fs::write(&pi, "[plant]\npi = [0.1, 0.0]\n").unwrap();
    refuse(&["--config", pi.to_str().unwrap()], "plant.pi = [0.1, 0.0]");
}
