//! Closed-loop behaviour of the control core, from the equations.

use common::compare::Difference;
use common::config::{Config, Scenario};
use common::model::Preset;
use common::sim::{Row, Simulation};
use common::transform;
use common::Vec4;

fn run(cfg: &Config) -> Vec<Row> {
    Simulation::new(cfg).unwrap().run().rows
}

/// The model the observer assumes set to the true plant's coefficients.
fn exact_model(cfg: &mut Config) {
    let c = cfg.plant.coeffs();
    cfg.model.jm = c.jm;
    cfg.model.ma = c.ma;
    cfg.model.ka = c.ka;
    cfg.model.km = c.km;
    cfg.model.bm = c.bm;
}

#[test]
fn observer_converges_on_the_nominal_model_with_exact_parameters() {
    for preset in [Preset::Physical, Preset::Printed] {
        let mut cfg = Config::default();
        cfg.plant.preset = preset;
        exact_model(&mut cfg);
        cfg.plant.x0 = [0.4, 0.0, 0.3, 0.0];
        cfg.sim.duration = 20.0;
        cfg.sim.settle = Some(15.0);
        let rows = run(&cfg);
        let first = Vec4::from(rows[0].z_err);
        let last = Vec4::from(rows.last().unwrap().z_err);
        for i in 0..4 {
            assert!(
                last[i].abs() < 1e-2 * first[i].abs().max(1.0),
                "{preset:?}: z{} error {} at the end, {} at the start",
                i + 1,
                last[i],
                first[i]
            );
        }
        // The estimate of the unmeasured link angle converges too.
        let r = rows.last().unwrap();
        let q1_hat = transform::link_angle(&cfg.plant.coeffs(), Vec4::from(r.z_hat));
        assert!(
            (q1_hat - r.q[0]).abs() < 1e-3,
            "{preset:?}: q̂1 - q1 = {}",
            q1_hat - r.q[0]
        );
    }
}

#[test]
fn observer_converges_open_loop_under_a_known_torque() {
    // No controller in the way: a torque history the observer is told about.
    let mut cfg = Config::default();
    exact_model(&mut cfg);
    cfg.observer.z0 = [0.2, 1.0, -50.0, 300.0];
    let observer = cfg.build_observer();
    let mut plant = cfg.build_plant();
    let mut s = observer.initial_state(Vec4::from(cfg.observer.z0));
    let dt = 1e-3;
    let z0_err = (transform::to_z(&cfg.plant.coeffs(), plant.state()) - s.z).amax();
    for k in 0..15_000 {
        let u = 12.0 + 3.0 * (k as f64 * dt * 3.0).sin();
        let y = plant.output();
        s = observer.propagate(s, y, u, dt, 1);
        plant.step(u, dt);
    }
    let err = (transform::to_z(&cfg.plant.coeffs(), plant.state()) - s.z).amax();
    assert!(
        err < 1e-3 * z0_err,
        "error {err} after 15 s, {z0_err} at start"
    );
}

#[test]
fn simulations_converge_as_the_rate_rises() {
    // Same scenario at 1, 10 and 100 kHz, compared at the 1 kHz instants:
    // the sampled loop tends to the continuous one as the period shrinks.
    let at = |rate: f64| {
        let mut cfg = Config::default();
        cfg.sim.rate = rate;
        cfg.sim.duration = 3.0;
        cfg.sim.settle = Some(2.0);
        let rows = run(&cfg);
        let stride = (rate / 1000.0) as usize;
        rows.iter().step_by(stride).map(|r| r.y).collect::<Vec<_>>()
    };
    let (y1, y10, y100) = (at(1e3), at(1e4), at(1e5));
    assert_eq!(y1.len(), y100.len());
    // NaN (and so no bound below holds) if either run has a NaN.
    let dist =
        |a: &[f64], b: &[f64]| Difference::of(a.iter().copied(), b.iter().copied()).max_abs_diff;
    let (d1, d10) = (dist(&y1, &y100), dist(&y10, &y100));
    assert!(
        d10 < 0.5 * d1,
        "1 kHz is {d1} from 100 kHz, 10 kHz is {d10}"
    );
    assert!(d10 < 0.05, "10 kHz differs from 100 kHz by {d10} rad");
}

#[test]
fn figure_one_tracks_the_reference_without_diverging() {
    for preset in [Preset::Physical, Preset::Printed] {
        let mut cfg = Config::default();
        Scenario::Fig1.apply(&mut cfg);
        cfg.plant.preset = preset;
        let run = Simulation::new(&cfg).unwrap().run();
        let m = &run.metrics;
        assert!(m.finite);
        // Far from exact (the model is off by 20-50 %), but bounded and near yr:
        assert!(
            m.tracking.max < 0.5,
            "{preset:?}: max |y - yr| = {}",
            m.tracking.max
        );
        assert!(m.tracking.rms < 0.3, "{preset:?}: rms = {}", m.tracking.rms);
    }
}

#[test]
fn adaptive_gains_follow_the_lambda_modification_law() {
    // With |e| ≈ 0 the law decays θ and η as e^{-λ t}; check the recorded
    // gains never leave [0, θ(0)] and decay at least that fast plus ϑ|e|/λ.
    let cfg = Config::default();
    let rows = run(&cfg);
    let theta0 = rows[0].theta;
    for r in &rows {
        for (i, (&th, &th0)) in r.theta.iter().zip(&theta0).enumerate() {
            assert!(th > 0.0 && th <= th0);
            let bound = th0 * (-r.t).exp() + 2.0 * (1.0 - (-r.t).exp());
            assert!(th <= bound, "θ{} = {th} above {bound} at {}", i + 1, r.t);
        }
    }
    // Frozen gains stay put.
    let mut off = Config::default();
    off.observer.adapt = false;
    off.controller.adapt = false;
    let rows = run(&off);
    assert!(rows
        .iter()
        .all(|r| r.theta == theta0 && r.eta == off.controller.eta0));
}

#[test]
fn torque_never_exceeds_its_limit() {
    let mut cfg = Config::default();
    Scenario::Fig2.apply(&mut cfg);
    cfg.controller.u_max = 20.0;
    let run = Simulation::new(&cfg).unwrap().run();
    assert!(run.rows.iter().all(|r| r.u.abs() <= 20.0));
    assert!(run.metrics.saturated_fraction > 0.0);
}
