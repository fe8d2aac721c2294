//! The gains a tuner may move, their names on the command line, their
//! default bounds and where each lives in the configuration. All are
//! positive: the search runs on their logarithms, within the bounds.
//!
//! Each law has its own table ([`Gain::of_law`]): the paper's law all ten
//! of its gains; its ablations those they still use; each baseline the
//! values of its `[controller.<law>]` table, read as the law runs them
//! (the design on the model where the table leaves one unset) and written
//! into the table. A baseline's default bounds are its design on the
//! base's model divided and multiplied by [`BASELINE_REACH`].

use flexjoint_control::config::Config;
use flexjoint_control::law::adrc::AdrcGains;
use flexjoint_control::law::composite::CompositeGains;
use flexjoint_control::law::lqg::LqgWeights;
use flexjoint_control::law::pd_gravity::PdGravityGains;
use flexjoint_control::law::LawKind;
use flexjoint_control::names;

use crate::StudyError;

/// A baseline's gain is searched from its design ÷ this to × this by
/// default: four decades, as σ and β's 0.1 to 1000.
pub const BASELINE_REACH: f64 = 100.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Gain {
    /// φ, the controller's linear gain (eq. 61).
    Phi,
    /// ξ, the sliding surface's slope (eq. 60).
    Xi,
    /// k_o, the observer's switching slope.
    Ko,
    /// k_c, the controller's switching slope.
    Kc,
    LambdaO,
    VarthetaO,
    LambdaC,
    VarthetaC,
    /// σ, the observer's pole placement (eq. 20).
    Sigma,
    /// β, the triple root of the observer's Hurwitz polynomial b(s) =
    /// (s + β)³ (eq. 7): with σ, the poles of its linear error dynamics,
    /// l(s) = (s + σ)(s + β)³. The paper's b = [1, 3, 3, 1] is β = 1.
    BRoot,
    /// pd-gravity's Kp, Kd and kinematic filter bandwidth.
    PdKp,
    PdKd,
    PdBandwidth,
    /// lqg's tolerances (Bryson's rule) and its predictor's noises.
    LqgAngle,
    LqgVelocity,
    LqgTorque,
    LqgDisturbance,
    LqgSensorNoise,
    /// adrc's ωc, ωo and b0.
    AdrcController,
    AdrcObserver,
    AdrcB0,
    /// singular-perturbation's ωn, ζf and its predictor's noises.
    SpBandwidth,
    SpJointDamping,
    SpDisturbance,
    SpSensorNoise,
}

/// The paper's gains, each law of its own by the gains it still uses.
const PAPER: [(&str, Gain); 10] = [
    ("phi", Gain::Phi),
    ("xi", Gain::Xi),
    ("ko", Gain::Ko),
    ("kc", Gain::Kc),
    ("lambda-o", Gain::LambdaO),
    ("vartheta-o", Gain::VarthetaO),
    ("lambda-c", Gain::LambdaC),
    ("vartheta-c", Gain::VarthetaC),
    ("sigma", Gain::Sigma),
    ("b-root", Gain::BRoot),
];
/// θ ≡ Θ and η ≡ η(0): no λ or ϑ of either adaptation acts.
const PAPER_FROZEN_GAINS: [(&str, Gain); 6] = [
    ("phi", Gain::Phi),
    ("xi", Gain::Xi),
    ("ko", Gain::Ko),
    ("kc", Gain::Kc),
    ("sigma", Gain::Sigma),
    ("b-root", Gain::BRoot),
];
/// η ≡ 0: the controller's switching slope and adaptation multiply 0.
const PAPER_NO_SLIDING: [(&str, Gain); 7] = [
    ("phi", Gain::Phi),
    ("xi", Gain::Xi),
    ("ko", Gain::Ko),
    ("lambda-o", Gain::LambdaO),
    ("vartheta-o", Gain::VarthetaO),
    ("sigma", Gain::Sigma),
    ("b-root", Gain::BRoot),
];
const PD_GRAVITY: [(&str, Gain); 3] = [
    ("kp", Gain::PdKp),
    ("kd", Gain::PdKd),
    ("bandwidth", Gain::PdBandwidth),
];
const LQG: [(&str, Gain); 5] = [
    ("angle-tolerance", Gain::LqgAngle),
    ("velocity-tolerance", Gain::LqgVelocity),
    ("disturbance", Gain::LqgDisturbance),
    ("torque-tolerance", Gain::LqgTorque),
    ("sensor-noise", Gain::LqgSensorNoise),
];
const ADRC: [(&str, Gain); 3] = [
    ("controller-bandwidth", Gain::AdrcController),
    ("observer-bandwidth", Gain::AdrcObserver),
    ("b0", Gain::AdrcB0),
];
const SINGULAR_PERTURBATION: [(&str, Gain); 4] = [
    ("bandwidth", Gain::SpBandwidth),
    ("joint-damping", Gain::SpJointDamping),
    ("disturbance", Gain::SpDisturbance),
    ("sensor-noise", Gain::SpSensorNoise),
];

/// Every law's table, for a gain's name.
const EVERY_LAW: [&[(&str, Gain)]; 5] = [&PAPER, &PD_GRAVITY, &LQG, &ADRC, &SINGULAR_PERTURBATION];

impl Gain {
    /// The gains `law` runs with, by their names on the command line.
    pub fn of_law(law: LawKind) -> &'static [(&'static str, Gain)] {
        match law {
            LawKind::Paper => &PAPER,
            LawKind::PaperFrozenGains => &PAPER_FROZEN_GAINS,
            LawKind::PaperNoSliding => &PAPER_NO_SLIDING,
            LawKind::PdGravity => &PD_GRAVITY,
            LawKind::Lqg => &LQG,
            LawKind::Adrc => &ADRC,
            LawKind::SingularPerturbation => &SINGULAR_PERTURBATION,
        }
    }

    /// The gains `bench tune` moves unless `--gains` names others: every
    /// gain of the law but those that only scale the others. An LQR gain
    /// depends on its weights' ratios alone (every tolerance times the same
    /// factor is the same design) and a steady Kalman gain on the ratio of
    /// its noises, so the torque tolerance and the sensor noise are held as
    /// the scales.
    pub fn tuned_by_default(law: LawKind) -> &'static [(&'static str, Gain)] {
        match law {
            LawKind::Lqg => &LQG[..3],
            LawKind::SingularPerturbation => &SINGULAR_PERTURBATION[..3],
            _ => Self::of_law(law),
        }
    }

    pub fn name(self) -> &'static str {
        EVERY_LAW
            .iter()
            .map(|t| names::name_of(t, self))
            .find(|n| *n != "?")
            .unwrap_or("?")
    }

    /// The range searched unless `NAME=LO..HI` says otherwise: fixed for
    /// the paper's gains, the design on `base`'s model ÷ and ×
    /// [`BASELINE_REACH`] for a baseline's (`None` when that design is not
    /// a positive number).
    pub fn default_bounds(self, base: &Config) -> Option<(f64, f64)> {
        let fixed = match self {
            Gain::Phi => (0.1, 200.0),
            Gain::Xi => (0.5, 100.0),
            Gain::Ko | Gain::Kc => (0.01, 100.0),
            Gain::LambdaO | Gain::LambdaC => (1e-4, 10.0),
            Gain::VarthetaO | Gain::VarthetaC => (1e-3, 100.0),
            // Up to where a 1 kHz loop's observer is far past stable.
            Gain::Sigma | Gain::BRoot => (0.1, 1000.0),
            _ => {
                let mut designed = base.clone();
                clear_tables(&mut designed);
                let d = self.get(&designed);
                return (d.is_finite() && d > 0.0)
                    .then(|| (d / BASELINE_REACH, d * BASELINE_REACH));
            }
        };
        Some(fixed)
    }

    /// The gain's value in `c` as the law runs it (a baseline's design on
    /// `c`'s model where its table leaves it unset); for β, what b's second
    /// coefficient gives (see [`Gain::check`] for whether b is a cube).
    pub fn get(self, c: &Config) -> f64 {
        let (ctl, m) = (&c.controller, c.model.coeffs());
        let pd = || PdGravityGains::from_config(&ctl.pd_gravity.unwrap_or_default(), &m);
        let lqg = || LqgWeights::from_config(&ctl.lqg.unwrap_or_default());
        let adrc = || AdrcGains::from_config(&ctl.adrc.unwrap_or_default(), &m);
        let sp = || CompositeGains::from_config(&ctl.singular_perturbation.unwrap_or_default(), &m);
        match self {
            Gain::BRoot => c.observer.b[1] / 3.0,
            Gain::Phi => ctl.phi,
            Gain::Xi => ctl.xi,
            Gain::Ko => c.observer.k,
            Gain::Kc => ctl.k,
            Gain::LambdaO => c.observer.lambda,
            Gain::VarthetaO => c.observer.vartheta,
            Gain::LambdaC => ctl.lambda,
            Gain::VarthetaC => ctl.vartheta,
            Gain::Sigma => c.observer.sigma,
            Gain::PdKp => pd().kp,
            Gain::PdKd => pd().kd,
            Gain::PdBandwidth => pd().bandwidth,
            Gain::LqgAngle => lqg().angle_tolerance,
            Gain::LqgVelocity => lqg().velocity_tolerance,
            Gain::LqgTorque => lqg().torque_tolerance,
            Gain::LqgDisturbance => lqg().disturbance,
            Gain::LqgSensorNoise => lqg().sensor_noise,
            Gain::AdrcController => adrc().controller_bandwidth,
            Gain::AdrcObserver => adrc().observer_bandwidth,
            Gain::AdrcB0 => adrc().b0,
            Gain::SpBandwidth => sp().bandwidth,
            Gain::SpJointDamping => sp().joint_damping,
            Gain::SpDisturbance => sp().disturbance,
            Gain::SpSensorNoise => sp().sensor_noise,
        }
    }

    /// Writes the gain; a baseline's into its table, made if it is not there.
    pub fn set(self, c: &mut Config, v: f64) {
        if self == Gain::BRoot {
            c.observer.b = cube(v);
        } else if let Some(slot) = self.table_slot(c) {
            *slot = Some(v);
        } else if let Some(slot) = self.paper_slot(c) {
            *slot = v;
        }
    }

    /// One of the paper's gains other than β: its field.
    fn paper_slot(self, c: &mut Config) -> Option<&mut f64> {
        let ctl = &mut c.controller;
        Some(match self {
            Gain::Phi => &mut ctl.phi,
            Gain::Xi => &mut ctl.xi,
            Gain::Ko => &mut c.observer.k,
            Gain::Kc => &mut ctl.k,
            Gain::LambdaO => &mut c.observer.lambda,
            Gain::VarthetaO => &mut c.observer.vartheta,
            Gain::LambdaC => &mut ctl.lambda,
            Gain::VarthetaC => &mut ctl.vartheta,
            Gain::Sigma => &mut c.observer.sigma,
            _ => return None,
        })
    }

    /// A baseline's gain: its key in its law's table, the table made if
    /// it is not there.
    fn table_slot(self, c: &mut Config) -> Option<&mut Option<f64>> {
        let ctl = &mut c.controller;
        let pd = &mut ctl.pd_gravity;
        let lqg = &mut ctl.lqg;
        let adrc = &mut ctl.adrc;
        let sp = &mut ctl.singular_perturbation;
        Some(match self {
            Gain::PdKp => &mut pd.get_or_insert_with(Default::default).kp,
            Gain::PdKd => &mut pd.get_or_insert_with(Default::default).kd,
            Gain::PdBandwidth => &mut pd.get_or_insert_with(Default::default).bandwidth,
            Gain::LqgAngle => &mut lqg.get_or_insert_with(Default::default).angle_tolerance,
            Gain::LqgVelocity => &mut lqg.get_or_insert_with(Default::default).velocity_tolerance,
            Gain::LqgTorque => &mut lqg.get_or_insert_with(Default::default).torque_tolerance,
            Gain::LqgDisturbance => &mut lqg.get_or_insert_with(Default::default).disturbance,
            Gain::LqgSensorNoise => &mut lqg.get_or_insert_with(Default::default).sensor_noise,
            Gain::AdrcController => {
                &mut adrc
                    .get_or_insert_with(Default::default)
                    .controller_bandwidth
            }
            Gain::AdrcObserver => &mut adrc.get_or_insert_with(Default::default).observer_bandwidth,
            Gain::AdrcB0 => &mut adrc.get_or_insert_with(Default::default).b0,
            Gain::SpBandwidth => &mut sp.get_or_insert_with(Default::default).bandwidth,
            Gain::SpJointDamping => &mut sp.get_or_insert_with(Default::default).joint_damping,
            Gain::SpDisturbance => &mut sp.get_or_insert_with(Default::default).disturbance,
            Gain::SpSensorNoise => &mut sp.get_or_insert_with(Default::default).sensor_noise,
            _ => return None,
        })
    }

    /// Whether the search can start from `c`: the gain must be one `c`'s
    /// law runs with, and β is only read back from a b that is a cube,
    /// refused otherwise rather than silently replaced.
    pub fn check(self, c: &Config) -> Result<(), StudyError> {
        let law = c.controller.law;
        if !Self::of_law(law).iter().any(|(_, g)| *g == self) {
            return Err(StudyError::input(
                format!("--gains {}", self.name()),
                format!(
                    "is not a gain of --law {} (its gains: {})",
                    law.name(),
                    names::list(Self::of_law(law))
                ),
            ));
        }
        if self != Gain::BRoot {
            return Ok(());
        }
        let b = c.observer.b;
        let is_cube = cube(self.get(c))
            .iter()
            .zip(b)
            .all(|(want, have)| (want - have).abs() <= 1e-9 * want.abs().max(1.0));
        if is_cube {
            return Ok(());
        }
        Err(StudyError::input(
            "--gains b-root",
            format!(
                "observer.b = {b:?} is not (s + β)³ = [1, 3β, 3β², β³]: \
                 give such a b in --config, or leave b-root out"
            ),
        ))
    }
}

/// Every baseline's table taken out: the law runs its design.
fn clear_tables(c: &mut Config) {
    let ctl = &mut c.controller;
    (ctl.pd_gravity, ctl.lqg, ctl.adrc, ctl.singular_perturbation) = (None, None, None, None);
}

/// b(s) = (s + β)³ as `[1, 3β, 3β², β³]`.
fn cube(beta: f64) -> [f64; 4] {
    [1.0, 3.0 * beta, 3.0 * beta * beta, beta.powi(3)]
}

/// One gain searched within `[lo, hi]`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Bounded {
    pub gain: Gain,
    pub lo: f64,
    pub hi: f64,
}

impl Bounded {
    /// The gain for a search coordinate (its log), clamped into the bounds.
    pub fn value(&self, x: f64) -> f64 {
        x.exp().clamp(self.lo, self.hi)
    }
}

/// The gains `bench tune` moves on `base` unless told: its law's
/// [`Gain::tuned_by_default`], each within its default bounds.
pub fn defaults(base: &Config) -> Result<Vec<Bounded>, StudyError> {
    Gain::tuned_by_default(base.controller.law)
        .iter()
        .map(|(name, _)| parse(name, base))
        .collect()
}

/// `NAME` or `NAME=LO..HI`, a gain of `base`'s law; refused as
/// `--gains '<s>': <why>`.
pub fn parse(s: &str, base: &Config) -> Result<Bounded, StudyError> {
    let (name, range) = match s.split_once('=') {
        Some((n, r)) => (n, Some(r)),
        None => (s, None),
    };
    let law = base.controller.law;
    let table = Gain::of_law(law);
    let gain = names::find(table, name).ok_or_else(|| {
        StudyError::input(
            "--gains",
            format!(
                "unknown gain '{name}' of --law {} (one of {})",
                law.name(),
                names::list(table)
            ),
        )
    })?;
    let refused = |why: String| StudyError::input(format!("--gains '{s}'"), why);
    let (lo, hi) = match range {
        None => gain.default_bounds(base).ok_or_else(|| {
            refused(format!(
                "its design on this model is {}, not a positive number: give NAME=LO..HI",
                gain.get(base)
            ))
        })?,
        Some(r) => {
            let (a, b) = r
                .split_once("..")
                .ok_or_else(|| refused("expected NAME=LO..HI, e.g. phi=1..50".into()))?;
            let num = |t: &str| {
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| refused(format!("'{t}' is not a number")))
            };
            (num(a)?, num(b)?)
        }
    };
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
        return Err(refused(format!(
            "bounds {lo}..{hi} must satisfy 0 < LO < HI (finite)"
        )));
    }
    Ok(Bounded { gain, lo, hi })
}

#[cfg(test)]
mod tests {
    use flexjoint_control::law::LAWS;

    use super::*;

    fn with_law(law: LawKind) -> Config {
        let mut c = Config::default();
        c.controller.law = law;
        c
    }

    #[test]
    fn every_laws_gains_read_and_write_their_own_key_only() {
        for (_, law) in LAWS {
            let base = with_law(law);
            for (name, g) in Gain::of_law(law) {
                let mut c = base.clone();
                g.set(&mut c, 123.0);
                assert_eq!(g.get(&c), 123.0, "{name}");
                c.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
                for (other, o) in Gain::of_law(law).iter().filter(|(_, o)| o != g) {
                    assert_eq!(o.get(&c), o.get(&base), "{name} moved {other}");
                }
                assert_eq!(g.name(), *name);
            }
        }
    }

    #[test]
    fn a_baselines_gain_starts_at_its_design_and_is_written_into_its_table() {
        let c = with_law(LawKind::PdGravity);
        let m = c.model.coeffs();
        assert_eq!(Gain::PdKp.get(&c), PdGravityGains::designed(&m).kp);
        let b = parse("kp", &c).unwrap();
        let kp = PdGravityGains::designed(&m).kp;
        assert_eq!((b.lo, b.hi), (kp / BASELINE_REACH, kp * BASELINE_REACH));
        let mut tuned = c.clone();
        Gain::PdKd.set(&mut tuned, 7.0);
        let table = tuned.controller.pd_gravity.unwrap();
        assert_eq!((table.kp, table.kd), (None, Some(7.0)));
        // What --config reads back is what was set.
        let back = Config::from_toml_str(&tuned.to_toml()).unwrap();
        assert_eq!(Gain::PdKd.get(&back), 7.0);
    }

    #[test]
    fn a_gain_of_another_law_is_refused_by_the_law_it_is_not_of() {
        let c = with_law(LawKind::PaperNoSliding);
        let e = parse("kc", &c).unwrap_err().to_string();
        assert!(
            e.contains("unknown gain 'kc' of --law paper-no-sliding"),
            "{e}"
        );
        let e = Gain::PdKp.check(&c).unwrap_err().to_string();
        assert!(e.contains("is not a gain of --law paper-no-sliding"), "{e}");
        let e = parse("phi", &with_law(LawKind::Lqg))
            .unwrap_err()
            .to_string();
        assert!(e.contains("angle-tolerance"), "{e}");
    }

    #[test]
    fn the_default_set_leaves_out_only_the_scales_of_lqr_and_kalman() {
        let names = |law| -> Vec<&str> {
            defaults(&with_law(law))
                .unwrap()
                .iter()
                .map(|b| b.gain.name())
                .collect()
        };
        assert_eq!(names(LawKind::Paper).len(), 10);
        assert_eq!(
            names(LawKind::Lqg),
            ["angle-tolerance", "velocity-tolerance", "disturbance"]
        );
        assert_eq!(
            names(LawKind::SingularPerturbation),
            ["bandwidth", "joint-damping", "disturbance"]
        );
        assert_eq!(names(LawKind::Adrc).len(), 3);
    }

    #[test]
    fn b_root_is_the_triple_root_of_b_and_a_b_of_another_form_is_refused() {
        let mut c = Config::default();
        assert_eq!(Gain::BRoot.get(&c), 1.0);
        Gain::BRoot.check(&c).unwrap();
        Gain::BRoot.set(&mut c, 5.0);
        assert_eq!(c.observer.b, [1.0, 15.0, 75.0, 125.0]);
        assert_eq!(Gain::BRoot.get(&c), 5.0);
        Gain::BRoot.check(&c).unwrap();
        c.observer.b = [1.0, 6.0, 11.0, 6.0]; // (s + 1)(s + 2)(s + 3)
        let e = Gain::BRoot.check(&c).unwrap_err().to_string();
        assert!(
            e.contains("--gains b-root") && e.contains("not (s + β)³"),
            "{e}"
        );
        Gain::Sigma.check(&c).unwrap();
    }

    #[test]
    fn bounds_are_parsed_or_refused_by_name() {
        let c = Config::default();
        assert_eq!(parse("phi=1..50", &c).unwrap().hi, 50.0);
        assert_eq!(parse("ko", &c).unwrap().lo, 0.01);
        for (bad, says) in [
            ("gamma", "unknown gain 'gamma'"),
            ("phi=50..1", "0 < LO < HI"),
            ("phi=0..1", "0 < LO < HI"),
            ("phi=1-50", "expected NAME=LO..HI"),
            ("xi=a..2", "'a' is not a number"),
        ] {
            let e = parse(bad, &c).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
