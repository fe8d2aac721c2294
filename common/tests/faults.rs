//! Faults in the offline closed loop: the same `FaultSchedule` and `step()`
//! that plant-proc and controller-proc run.

use common::config::Config;
use common::fault::FaultSpec;
use common::sim::{self, SimRun, Simulation};

fn run(faults: &[&str]) -> SimRun {
    let mut cfg = Config::default();
    cfg.sim.duration = 10.0;
    cfg.faults = faults.iter().map(|f| f.parse().unwrap()).collect();
    Simulation::new(&cfg).unwrap().run()
}

fn rms_between(run: &SimRun, from: f64, to: f64) -> f64 {
    let e: Vec<f64> = run
        .rows
        .iter()
        .filter(|r| r.t >= from && r.t < to)
        .map(|r| r.y - r.yr)
        .collect();
    (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
}

#[test]
fn a_fault_that_changes_nothing_leaves_the_run_bit_identical() {
    let nominal = run(&[]);
    let unity = run(&["actuator-gain=1@2", "stiffness=1@3", "link-mass=1@4"]);
    assert_eq!(nominal.rows, unity.rows);
}

#[test]
fn a_nan_motor_angle_is_refused_without_corrupting_the_observer() {
    let nominal = run(&[]);
    let broken = run(&["sensor-nan@4..4.2"]);
    // Everything stays finite, the estimate included, during and after.
    assert!(broken.metrics.finite, "a NaN reached the state");
    // Up to the fault the runs are the same.
    let before = broken.rows.iter().take_while(|r| r.t < 4.0).count();
    assert_eq!(broken.rows[..before], nominal.rows[..before]);
    // Over the 200 ms the observer coasted on the last angle; afterwards
    // it re-converges and tracking comes back to the nominal run's level.
    let (n, b) = (
        rms_between(&nominal, 7.0, 10.0),
        rms_between(&broken, 7.0, 10.0),
    );
    assert!(b < 1.5 * n + 0.01, "after recovery: rms {b} vs nominal {n}");
}

#[test]
fn the_observer_holds_the_last_valid_angle_over_a_nan() {
    let cfg = Config::default();
    let mut held = cfg.build_observer_controller().unwrap();
    let mut refused = held.clone();
    for k in 0..50 {
        let out = held.output(k as f64 * 1e-3);
        assert!(held.advance(0.01 * k as f64, &out));
        let out = refused.output(k as f64 * 1e-3);
        assert!(refused.advance(0.01 * k as f64, &out));
    }
    let t = 50e-3;
    let out = held.output(t);
    held.advance(0.49, &out);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut r = refused.clone();
        let out = r.output(t);
        assert!(!r.advance(bad, &out), "{bad} accepted");
        assert_eq!(r.estimate(), held.estimate(), "{bad}");
    }
}

#[test]
fn the_adaptive_gains_flag_a_heavier_load_and_a_weak_actuator_but_not_a_softer_joint() {
    // The paper's promise (model.md §3): θ and η grow when the model no
    // longer fits. Measured against the same window of the run without the
    // fault (the reference moves, so "before the fault" is no baseline):
    // a doubled load or a halved actuator gain makes η and θ1 2.6-4× larger,
    // for the rest of the run; halving the joint stiffness does not raise
    // them at all (tracking barely changes either). Deterministic: no timing.
    let without = run(&[]);
    let check = |f: &str| {
        let spec: FaultSpec = f.parse().unwrap();
        let with = run(&[f]);
        sim::responses(&with.rows, &without.rows, &[spec], 1.0).remove(0)
    };
    for f in ["link-mass=2@6", "actuator-gain=0.5@6"] {
        let r = check(f);
        for w in [&r.first, &r.rest] {
            assert!(w.finite, "{f}");
            assert!(
                w.eta_max.with_fault > 2.0 * w.eta_max.without,
                "{f} [{}, {}): η {:?}",
                w.from,
                w.to,
                w.eta_max
            );
            assert!(
                w.theta_max.with_fault[0] > 2.0 * w.theta_max.without[0],
                "{f}"
            );
            assert!(
                w.tracking_rms.with_fault > 2.0 * w.tracking_rms.without,
                "{f}"
            );
        }
    }
    let soft = check("stiffness=0.5@6");
    for w in [&soft.first, &soft.rest] {
        assert!(
            w.eta_max.with_fault < 1.1 * w.eta_max.without,
            "{:?}",
            w.eta_max
        );
    }
}

#[test]
fn faults_are_refused_in_the_configuration_by_name() {
    for (toml, names) in [
        (
            "[[faults]]\nkind = \"stiffness\"\nvalue = 0.0\nat = 1.0\n",
            "value 0",
        ),
        (
            "[[faults]]\nkind = \"gravity\"\nvalue = 1.0\nat = 1.0\n",
            "gravity",
        ),
        (
            "[sim]\nduration = 2.0\n[[faults]]\nkind = \"sensor-nan\"\nat = 3.0\n",
            "after the end of the run",
        ),
    ] {
        let e = Config::from_toml_str(toml).unwrap_err().to_string();
        assert!(e.contains(names), "{toml}: {e}");
    }
    let ok = Config::from_toml_str(
        "[[faults]]\nkind = \"sensor-noise\"\nvalue = 0.01\nat = 1.0\nuntil = 2.0\n",
    )
    .unwrap();
    assert_eq!(ok.faults[0].to_string(), "sensor-noise=0.01@1..2");
    // A configuration with faults reads back from its own TOML.
    assert_eq!(Config::from_toml_str(&ok.to_toml()).unwrap(), ok);
}
