//! The controller law as a choice (`[controller] law`): the paper's law
//! untouched by it, each ablation doing what it says over a whole run,
//! the baselines closing the loop, and their tables refused by name where
//! they are wrong.

use common::config::Config;
use common::law::{Law, LawKind, LAWS};
use common::sim::Simulation;

fn run(law: LawKind, duration: f64) -> common::sim::SimRun {
    let mut cfg = Config::default();
    cfg.controller.law = law;
    cfg.sim.duration = duration;
    Simulation::new(&cfg).unwrap().run()
}

#[test]
fn the_paper_law_is_the_observer_controller_it_always_was_bit_for_bit() {
    let cfg = Config::default();
    let Law::Paper(mut chosen) = cfg.build_law().unwrap() else {
        panic!("the default law is not the paper's");
    };
    let mut direct = cfg.build_observer_controller().unwrap();
    let mut plant = cfg.build_plant();
    let period = cfg.sim.period();
    for k in 0..5000 {
        let (t, y) = (k as f64 * period, plant.output());
        let (a, b) = (chosen.step(t, y), direct.step(t, y));
        assert_eq!(a, b, "cycle {k}");
        plant.step(a.u, period);
    }
    // Nor does the key reach a written configuration of the paper's law.
    assert!(!cfg.to_toml().contains("law"), "{}", cfg.to_toml());
}

#[test]
fn frozen_gains_hold_theta_and_eta_and_no_sliding_holds_eta_at_zero() {
    let paper = Config::default();
    let theta0 = paper.build_observer().theta0;
    let frozen = run(LawKind::PaperFrozenGains, 3.0);
    assert!(frozen
        .rows
        .iter()
        .all(|r| r.eta == paper.controller.eta0 && r.theta == <[f64; 4]>::from(theta0)));
    let no_sliding = run(LawKind::PaperNoSliding, 3.0);
    assert!(no_sliding.rows.iter().all(|r| r.eta == 0.0));
    // Each is another trajectory than the paper's.
    let full = run(LawKind::Paper, 3.0);
    for (name, other) in [("frozen", &frozen), ("no sliding", &no_sliding)] {
        assert!(
            full.rows.iter().zip(&other.rows).any(|(a, b)| a.u != b.u),
            "{name} is the paper's law"
        );
    }
}

#[test]
fn each_baseline_closes_the_loop_on_the_papers_arm_with_its_literature_gains() {
    for law in [
        LawKind::PdGravity,
        LawKind::Lqg,
        LawKind::Adrc,
        LawKind::SingularPerturbation,
    ] {
        let r = run(law, 10.0);
        let m = &r.metrics;
        assert!(m.finite, "{law:?}");
        // Closed: the error's RMS below half that of doing nothing (y = 0,
        // the error then the reference itself).
        let open = (r
            .rows
            .iter()
            .filter(|row| row.t >= m.tracking.settle)
            .map(|row| row.yr * row.yr)
            .sum::<f64>()
            / r.rows
                .iter()
                .filter(|row| row.t >= m.tracking.settle)
                .count() as f64)
            .sqrt();
        assert!(
            m.tracking.rms < 0.5 * open,
            "{law:?}: {:?} against {open}",
            m.tracking
        );
        assert!(
            r.rows
                .iter()
                .all(|row| row.theta == [0.0; 4] && row.eta == 0.0),
            "{law:?}"
        );
    }
}

#[test]
fn a_laws_name_and_table_are_checked_by_name() {
    let err = |text: &str| Config::from_toml_str(text).unwrap_err().to_string();
    let e = err("[controller]\nlaw = \"lqr\"\n");
    assert!(e.contains("lqr") && e.contains("law"), "{e}");
    let e = err("[controller]\nlaw = \"pd-gravity\"\n[controller.pd-gravity]\nkq = 3.0\n");
    assert!(e.contains("kq"), "{e}");
    let e = err("[controller.pd-gravity]\nkp = 3.0\n");
    assert!(
        e.contains("controller.pd-gravity") && e.contains("another law's"),
        "{e}"
    );
    let e = err("[controller]\nlaw = \"pd-gravity\"\n[controller.pd-gravity]\nkp = -3.0\n");
    assert!(e.contains("controller.pd-gravity.kp"), "{e}");
    // A model whose gravity outweighs the joint cannot be compensated on line.
    let e = err("[controller]\nlaw = \"pd-gravity\"\n[model]\nma = 400.0\n");
    assert!(e.contains("k̂ > M̂gl"), "{e}");
    let e = err("[controller]\nlaw = \"adrc\"\n[controller.lqg]\nsensor_noise = 1e-3\n");
    assert!(
        e.contains("controller.lqg") && e.contains("another law's"),
        "{e}"
    );
    let e = err("[controller]\nlaw = \"lqg\"\n[controller.lqg]\nsensor_noise = 0.0\n");
    assert!(e.contains("controller.lqg.sensor_noise"), "{e}");
    let e = err("[controller]\nlaw = \"adrc\"\n[controller.adrc]\nb0 = -1.0\n");
    assert!(e.contains("controller.adrc.b0"), "{e}");
    let ok = Config::from_toml_str(
        "[controller]\nlaw = \"pd-gravity\"\n[controller.pd-gravity]\nkp = 300.0\n",
    )
    .unwrap();
    assert_eq!(ok.controller.pd_gravity.unwrap().kp, Some(300.0));
    // A bandwidth far past the sampling rate is refused by name, neither
    // exponentiated for ever nor run as NaN.
    let build = |text: &str| {
        Config::from_toml_str(text)
            .unwrap()
            .build_law()
            .err()
            .unwrap()
            .to_string()
    };
    let e =
        build("[controller]\nlaw = \"pd-gravity\"\n[controller.pd-gravity]\nbandwidth = 1e300\n");
    assert!(
        e.contains("controller.pd-gravity.bandwidth") && e.contains("far past"),
        "{e}"
    );
    let e = build("[controller]\nlaw = \"adrc\"\n[controller.adrc]\nobserver_bandwidth = 1e200\n");
    assert!(
        e.contains("controller.adrc") && e.contains("far past"),
        "{e}"
    );
    let e = build("[controller]\nlaw = \"lqg\"\n[model]\nkm = 1e300\n");
    assert!(e.contains("controller.lqg"), "{e}");
    // Every law's name parses back to it, and round-trips through TOML.
    for (name, law) in LAWS {
        assert_eq!(name.parse::<LawKind>().unwrap(), law);
        let mut cfg = Config::default();
        cfg.controller.law = law;
        assert_eq!(
            Config::from_toml_str(&cfg.to_toml()).unwrap(),
            cfg,
            "{name}"
        );
    }
}
