//! Peers in another language, on the official iceoryx2 Python bindings at
//! the Rust crate's version: `examples/python/plant.py` takes plant-proc's
//! place, `examples/python/logger.py` records a running loop.
//!
//! The Python comes from `$FLEXJOINT_PYTHON`, or from a virtual environment
//! at `target/py-venv` that the first test creates (`python3 -m venv`, then
//! `pip install iceoryx2==0.10.0`); `.ci/run` creates it up front.

use integration_tests::{bin, python, python_example as example, read_py_plant, workspace};
use std::path::Path;
use std::process::{Command, Output, Stdio};

use common::config::Config;
use common::msg::{flags, MissCause};
use common::report;
use common::sim::Simulation;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn prefix(tag: &str) -> String {
    format!("pytest-{tag}-{}", std::process::id())
}

#[test]
fn controller_proc_closes_the_loop_with_the_python_plant() {
    let py = python();
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let p = prefix("plant");
    let csv_path = dir.path().join("py-plant.csv");
    let json_path = dir.path().join("py-plant.json");
    run_the_python_plant_under_controller_proc(py, dir.path(), &p, &csv_path, &json_path);

    let rows = read_py_plant(&csv_path);
    a_cause_on_every_miss_and_the_summary_counts_the_misses(&rows, &json_path);
    the_python_plant_is_the_offline_simulation_and_tracks_the_reference(&rows);
}

/// controller-proc at 200 Hz on prefix `p`, writing into `dir`, and
/// plant.py against it (after plant.py refused an option it lacks): both
/// end well, plant.py writing its CSV and JSON.
fn run_the_python_plant_under_controller_proc(
    py: &Path,
    dir: &Path,
    p: &str,
    csv_path: &Path,
    json_path: &Path,
) {
    let controller = Command::new(bin("controller-proc"))
        .args([
            "--rate",
            "200",
            "--duration",
            "3",
            "--wait-for-plant",
            "20",
            "--prefix",
            p,
        ])
        .args(["--out", dir.to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(py)
        .arg(example("plant.py"))
        .args([
            "--rate",
            "200",
            "--duration",
            "3",
            "--prefix",
            p,
            "--core-free",
        ])
        .output()
        .unwrap();
    // --core-free is not an option: plant.py must refuse it, naming it.
    assert_eq!(plant.status.code(), Some(2), "{}", stderr(&plant));
    assert!(stderr(&plant).contains("--core-free"), "{}", stderr(&plant));
    let plant = Command::new(py)
        .arg(example("plant.py"))
        .args(["--rate", "200", "--duration", "3", "--prefix", p])
        .args([
            "--csv",
            csv_path.to_str().unwrap(),
            "--json",
            json_path.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let controller = controller.wait_with_output().unwrap();
    assert!(plant.status.success(), "plant.py: {}", stderr(&plant));
    assert!(
        controller.status.success(),
        "controller-proc: {}",
        stderr(&controller)
    );
    assert!(
        stderr(&controller).contains("ended: end"),
        "{}",
        stderr(&controller)
    );
}

/// plant.py's CSV has every cycle in order and a miss cause on exactly its
/// misses; its summary counts the misses past the first 20 cycles.
fn a_cause_on_every_miss_and_the_summary_counts_the_misses(
    rows: &[(u64, f64, f64, u32)],
    json_path: &Path,
) {
    assert_eq!(rows.len(), 600);
    assert!(rows.iter().enumerate().all(|(i, r)| r.0 == i as u64));
    // A cause on every miss and on nothing else.
    for r in rows {
        let missed = r.3 & flags::MISS != 0;
        let cause = MissCause::of_flags(r.3);
        assert_eq!(missed, cause.is_some(), "seq {}: flags {:#x}", r.0, r.3);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(json_path).unwrap()).unwrap();
    let misses = summary["deadline_misses"].as_u64().unwrap();
    assert_eq!(
        misses,
        rows.iter()
            .skip(20)
            .filter(|r| r.3 & flags::MISS != 0)
            .count() as u64
    );
}

fn the_python_plant_is_the_offline_simulation_and_tracks_the_reference(
    rows: &[(u64, f64, f64, u32)],
) {
    // Same model, same arithmetic: the Python plant under controller-proc is
    // the offline simulation bit for bit, up to the first miss.
    let mut cfg = Config::default();
    cfg.sim.rate = 200.0;
    cfg.sim.duration = 3.0;
    let offline = Simulation::new(&cfg).unwrap().run();
    let first_miss = rows.iter().position(|r| r.3 & flags::MISS != 0);
    let exact_until = first_miss.map_or(rows.len(), |m| m + 1);
    for (k, r) in rows.iter().take(exact_until).enumerate() {
        assert_eq!(
            r.1, offline.rows[k].y,
            "cycle {k} (first miss {first_miss:?})"
        );
    }

    // And it tracks the reference: after the transient (half the run), the
    // rms of |y - yr| is within 1.5× the offline simulation's (+0.01 rad for
    // the misses a Python plant may add). Offline at 200 Hz: about 0.19 rad.
    let settle = cfg.sim.settle();
    let rms = |ys: &mut dyn Iterator<Item = (f64, f64)>| {
        let (mut sum, mut n) = (0.0, 0);
        for (t, y) in ys {
            if t >= settle {
                sum += (y - cfg.reference.sample(t).r).powi(2);
                n += 1;
            }
        }
        (sum / n as f64).sqrt()
    };
    let loop_rms = rms(&mut rows.iter().map(|r| (r.0 as f64 / 200.0, r.1)));
    let offline_rms = rms(&mut offline.rows.iter().map(|r| (r.t, r.y)));
    assert!(
        loop_rms <= 1.5 * offline_rms + 0.01,
        "tracking rms {loop_rms} rad against {offline_rms} offline"
    );
}

#[test]
fn controller_proc_refuses_a_plant_at_another_rate() {
    let py = python();
    let _one = integration_tests::one_loop();
    let p = prefix("rate");
    let dir = tempfile::tempdir().unwrap();
    let csv_path = dir.path().join("py-plant.csv");
    let json_path = dir.path().join("py-plant.json");
    let controller = Command::new(bin("controller-proc"))
        .args([
            "--rate",
            "1000",
            "--duration",
            "2",
            "--wait-for-plant",
            "20",
            "--prefix",
            &p,
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let plant = Command::new(py)
        .arg(example("plant.py"))
        .args(["--rate", "200", "--duration", "2", "--prefix", &p])
        .args(["--csv", csv_path.to_str().unwrap()])
        .args(["--json", json_path.to_str().unwrap()])
        .output()
        .unwrap();
    let controller = controller.wait_with_output().unwrap();
    assert_eq!(controller.status.code(), Some(1), "{}", stderr(&controller));
    let msg = stderr(&controller);
    assert!(
        msg.contains("runs at another rate") && msg.contains(&format!("{p}/sensor")),
        "{msg}"
    );
    // The plant outlives its controller, holding the last torque (all misses).
    assert!(plant.status.success(), "{}", stderr(&plant));
    assert!(String::from_utf8_lossy(&plant.stdout).contains("misses"));
    // Seq 0 (sim_time 0 at any rate) may be answered; after it, no answer
    // ever: each miss is no_answer, or plant_woke_late where the Python
    // plant published after its own deadline (a VM stall).
    let rows = read_py_plant(&csv_path);
    assert_eq!(rows.len(), 400);
    let mut by_cause = std::collections::BTreeMap::<&str, u64>::new();
    for r in &rows {
        if r.0 == 0 && r.3 & flags::MISS == 0 {
            continue;
        }
        assert_ne!(r.3 & flags::MISS, 0, "seq {} was answered", r.0);
        let cause = MissCause::of_flags(r.3);
        assert!(
            matches!(cause, Some(MissCause::NoAnswer | MissCause::PlantWokeLate)),
            "seq {}: cause {cause:?}",
            r.0
        );
        if r.0 >= 20 {
            *by_cause.entry(cause.unwrap().name()).or_default() += 1;
        }
    }
    assert!(by_cause.contains_key("no_answer"), "{by_cause:?}");
    // plant.py's summary counts the same causes.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    let counted: std::collections::BTreeMap<&str, u64> = summary["misses_by_cause"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_u64().unwrap()))
        .collect();
    assert_eq!(counted, by_cause);
}

#[test]
fn the_python_wire_module_has_the_rust_flags_and_miss_causes() {
    let mut code = String::from("import flexjoint_wire as w\n");
    for (name, value) in [
        ("END", flags::END),
        ("WARMUP", flags::WARMUP),
        ("MISS", flags::MISS),
        ("SAFE", flags::SAFE),
        ("REJECTED", flags::REJECTED),
        ("SATURATED", flags::SATURATED),
        ("STEAL", flags::STEAL),
        ("CAUSE_SHIFT", flags::CAUSE_SHIFT),
        ("CAUSE_MASK", flags::CAUSE_MASK),
    ] {
        code += &format!("assert w.{name} == {value}, ('{name}', w.{name})\n");
    }
    for c in MissCause::ALL {
        let (code_value, name, bits) = (c as u32, c.name(), c.bits());
        code += &format!(
            "assert w.CAUSE_NAMES[{code_value}] == '{name}', w.CAUSE_NAMES\n\
             assert w.cause_bits({code_value}) == {bits}\n\
             assert w.miss_cause({bits} | w.MISS | w.STEAL) == '{name}'\n"
        );
    }
    code += &format!(
        "assert len(w.CAUSE_NAMES) == {}\n\
         assert w.miss_cause(w.MISS | w.SAFE) is None\n\
         assert w.miss_cause(15 << 8) == 'unknown(15)'\n",
        MissCause::ALL.len()
    );
    let o = python_snippet(&code);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn python_logger_records_a_consistent_subset_of_the_loop() {
    let py = python();
    let _one = integration_tests::one_loop();
    let dir = tempfile::tempdir().unwrap();
    let p = prefix("logger");
    let logger_csv = dir.path().join("logger.csv");
    let logger = Command::new(py)
        .arg(example("logger.py"))
        .args(["--prefix", &p, "--every", "0", "--wait-for-loop", "20"])
        .args(["--csv", logger_csv.to_str().unwrap()])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pair = Command::new(bin("bench"))
        .args(["pair", "--json", "--duration", "2", "--prefix", &p, "--out"])
        .arg(dir.path().join("pair"))
        .output()
        .unwrap();
    assert!(pair.status.success(), "bench pair: {}", stderr(&pair));
    let logger = logger.wait_with_output().unwrap();
    assert!(logger.status.success(), "logger.py: {}", stderr(&logger));

    let plant = report::read_plant_csv(&dir.path().join("pair/plant-trajectory.csv")).unwrap();
    let mut r = csv::Reader::from_path(&logger_csv).unwrap();
    let header = r.headers().unwrap().clone();
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (seq_c, u_c, q1_c, q2_c) = (col("seq"), col("u"), col("q1"), col("q2"));
    let (flags_c, cause_c) = (col("flags"), col("cause"));
    let mut seqs = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        let seq: u64 = rec[seq_c].parse().unwrap();
        let p = &plant[seq as usize];
        assert_eq!(p.seq, seq);
        // What the logger received is what the plant recorded, bit for bit.
        assert_eq!(rec[u_c].parse::<f64>().unwrap(), p.u, "u at {seq}");
        assert_eq!(rec[q1_c].parse::<f64>().unwrap(), p.x[0], "q1 at {seq}");
        assert_eq!(rec[q2_c].parse::<f64>().unwrap(), p.x[2], "q2 at {seq}");
        // The cause column names what the flags carry (empty: none).
        let f: u32 = rec[flags_c].parse().unwrap();
        let cause = MissCause::of_flags(f).map_or("", |c| c.name());
        assert_eq!(&rec[cause_c], cause, "cause at {seq} (flags {f:#x})");
        seqs.push(seq);
    }
    assert!(
        seqs.len() > 100,
        "logger.py recorded only {} rows",
        seqs.len()
    );
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "sequence numbers not increasing"
    );
}

/// Runs a Python snippet with examples/python on its path.
fn python_snippet(code: &str) -> Output {
    Command::new(python())
        .env("PYTHONPATH", workspace().join("examples/python"))
        .args(["-c", code])
        .output()
        .unwrap()
}

#[test]
fn a_payload_of_another_size_is_refused_on_both_sides_naming_the_service() {
    let _one = integration_tests::one_loop();
    let p = prefix("types");
    // A Python peer holds `<p>/sensor` open with a sensor sample that lacks
    // its last field (32 bytes instead of 40) under the right type name.
    let mut holder = Command::new(python())
        .env("PYTHONPATH", workspace().join("examples/python"))
        .args([
            "-c",
            &format!(
                r#"
import ctypes, sys, time, flexjoint_wire as w
class Short(ctypes.Structure):
    _fields_ = [("seq", ctypes.c_uint64), ("t", ctypes.c_uint64), ("s", ctypes.c_double), ("y", ctypes.c_double)]
    @staticmethod
    def type_name(): return "flexjoint::SensorSample"
n = w.node("wrong-peer")
svc = w.pubsub(n, "{p}", "sensor", Short, False)
print("ready", flush=True)
time.sleep(8)  # holds the service until the test kills it
"#
            ),
        ])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdout = holder.stdout.take().unwrap();
    let mut ready = [0u8; 5];
    std::io::Read::read_exact(&mut stdout, &mut ready).unwrap();
    assert_eq!(&ready, b"ready");

    // The Rust controller cannot open it, and says which service and why.
    let c = Command::new(bin("controller-proc"))
        .args(["--prefix", &p, "--wait-for-plant", "1", "--core", "none"])
        .output()
        .unwrap();
    let err = stderr(&c);
    assert_eq!(c.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("service '{p}/sensor'")) && err.contains("IncompatibleTypes"),
        "{err}"
    );
    // Nor can a Python peer with the right type, once the wrong one holds it.
    let o = python_snippet(&format!(
        "import flexjoint_wire as w; w.pubsub(w.node('x'), '{p}', 'sensor', w.SensorSample, False)"
    ));
    let err = stderr(&o);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(err.contains(&format!("service '{p}/sensor'")), "{err}");
    let _ = holder.kill();
    let _ = holder.wait();
}

#[test]
fn a_peer_asking_for_incompatible_qos_is_refused_naming_the_service() {
    // The Python first: on a fresh machine its install takes longer than the
    // plant below waits for a controller, and the services would be gone.
    python();
    let _one = integration_tests::one_loop();
    let p = prefix("qos");
    // A plant-proc creates the loop's services with max_publishers = 4 ...
    let plant = Command::new(bin("plant-proc"))
        .args([
            "--prefix",
            &p,
            "--wait-for-controller",
            "4",
            "--core",
            "none",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let names = common::channel::ServiceNames::new(&p).unwrap();
    integration_tests::wait_for_ports::<common::msg::TorqueSample>(
        &names.torque,
        "subscriber of plant-proc",
        std::time::Duration::from_secs(10),
        |_, subscribers| subscribers >= 1,
    );
    // ... and a peer that needs eight publishers on the torque service cannot open it.
    let o = python_snippet(&format!(
        r#"
import sys, iceoryx2 as iox2, flexjoint_wire as w
n = w.node("qos-peer")
try:
    n.service_builder(iox2.ServiceName.new("{p}/torque")).publish_subscribe(w.TorqueSample).max_publishers(8).open()
except Exception as e:
    sys.exit(f"service '{p}/torque': {{e!r}}")
"#
    ));
    let err = stderr(&o);
    assert_ne!(o.status.code(), Some(0), "{err}");
    assert!(
        err.contains(&format!("service '{p}/torque'")) && err.contains("Publishers"),
        "{err}"
    );
    let _ = plant.wait_with_output();
}
