//! The gains a tuner may move, their names on the command line, their
//! default bounds and where each lives in the configuration. All are
//! positive: the search runs on their logarithms, within the bounds.

use flexjoint_control::config::Config;
use flexjoint_control::names;

use crate::StudyError;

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
}

impl Gain {
    pub const ALL: [(&'static str, Gain); 10] = [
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

    pub fn name(self) -> &'static str {
        names::name_of(&Self::ALL, self)
    }

    /// The range searched unless `NAME=LO..HI` says otherwise.
    pub fn default_bounds(self) -> (f64, f64) {
        match self {
            Gain::Phi => (0.1, 200.0),
            Gain::Xi => (0.5, 100.0),
            Gain::Ko | Gain::Kc => (0.01, 100.0),
            Gain::LambdaO | Gain::LambdaC => (1e-4, 10.0),
            Gain::VarthetaO | Gain::VarthetaC => (1e-3, 100.0),
            // Up to where a 1 kHz loop's observer is far past stable.
            Gain::Sigma | Gain::BRoot => (0.1, 1000.0),
        }
    }

    /// The gain's value in `c`; for β, the root b's second coefficient
    /// gives (see [`Gain::check`] for whether b is a cube at all).
    pub fn get(self, c: &Config) -> f64 {
        match self {
            Gain::BRoot => c.observer.b[1] / 3.0,
            Gain::Phi => c.controller.phi,
            Gain::Xi => c.controller.xi,
            Gain::Ko => c.observer.k,
            Gain::Kc => c.controller.k,
            Gain::LambdaO => c.observer.lambda,
            Gain::VarthetaO => c.observer.vartheta,
            Gain::LambdaC => c.controller.lambda,
            Gain::VarthetaC => c.controller.vartheta,
            Gain::Sigma => c.observer.sigma,
        }
    }

    pub fn set(self, c: &mut Config, v: f64) {
        let slot = match self {
            Gain::BRoot => {
                c.observer.b = cube(v);
                return;
            }
            Gain::Phi => &mut c.controller.phi,
            Gain::Xi => &mut c.controller.xi,
            Gain::Ko => &mut c.observer.k,
            Gain::Kc => &mut c.controller.k,
            Gain::LambdaO => &mut c.observer.lambda,
            Gain::VarthetaO => &mut c.observer.vartheta,
            Gain::LambdaC => &mut c.controller.lambda,
            Gain::VarthetaC => &mut c.controller.vartheta,
            Gain::Sigma => &mut c.observer.sigma,
        };
        *slot = v;
    }

    /// Whether the search can start from `c`: β is only read back from a b
    /// that is a cube, refused otherwise rather than silently replaced.
    pub fn check(self, c: &Config) -> Result<(), StudyError> {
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

/// `NAME` or `NAME=LO..HI`; refused as `--gains '<s>': <why>`.
pub fn parse(s: &str) -> Result<Bounded, StudyError> {
    let (name, range) = match s.split_once('=') {
        Some((n, r)) => (n, Some(r)),
        None => (s, None),
    };
    let gain = names::find(&Gain::ALL, name).ok_or_else(|| {
        StudyError::input(
            "--gains",
            format!("unknown gain '{name}' (one of {})", names::list(&Gain::ALL)),
        )
    })?;
    let refused = |why: String| StudyError::input(format!("--gains '{s}'"), why);
    let (lo, hi) = match range {
        None => gain.default_bounds(),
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
    use super::*;

    #[test]
    fn gains_read_and_write_their_own_field_only() {
        for (_, g) in Gain::ALL {
            let mut c = Config::default();
            g.set(&mut c, 123.0);
            assert_eq!(g.get(&c), 123.0, "{}", g.name());
            for (_, other) in Gain::ALL.iter().filter(|(_, o)| *o != g) {
                assert_eq!(other.get(&c), other.get(&Config::default()), "{}", g.name());
            }
        }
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
        assert_eq!(parse("phi=1..50").unwrap().hi, 50.0);
        assert_eq!(parse("ko").unwrap().lo, 0.01);
        for (bad, says) in [
            ("gamma", "unknown gain 'gamma'"),
            ("phi=50..1", "0 < LO < HI"),
            ("phi=0..1", "0 < LO < HI"),
            ("phi=1-50", "expected NAME=LO..HI"),
            ("xi=a..2", "'a' is not a number"),
        ] {
            let e = parse(bad).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }
}
