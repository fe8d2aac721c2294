//! Switching functions for the sliding terms of observer and controller.

use serde::{Deserialize, Serialize};

/// The shape of the switching function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SwitchingKind {
    /// `tanh(k s)`, the paper's k-tanh.
    #[default]
    Tanh,
    /// The relay `sign(s)` (0 at 0); ignores `k`.
    Sign,
    /// The k-sigmoid `2 / (1 + exp(-k s)) - 1` of the paper's ref. [2].
    Sigmoid,
}

impl std::str::FromStr for SwitchingKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "tanh" => Ok(Self::Tanh),
            "sign" => Ok(Self::Sign),
            "sigmoid" => Ok(Self::Sigmoid),
            other => Err(format!(
                "unknown switching function '{other}' (expected tanh, sign or sigmoid)"
            )),
        }
    }
}

/// A switching function with its slope parameter `k`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switching {
    pub kind: SwitchingKind,
    pub k: f64,
}

impl Switching {
    #[inline(always)]
    pub fn eval(&self, s: f64) -> f64 {
        match self.kind {
            SwitchingKind::Tanh => (self.k * s).tanh(),
            SwitchingKind::Sign => {
                if s > 0.0 {
                    1.0
                } else if s < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            }
            SwitchingKind::Sigmoid => 2.0 / (1.0 + (-self.k * s).exp()) - 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_odd_bounded_and_monotone() {
        for kind in [
            SwitchingKind::Tanh,
            SwitchingKind::Sign,
            SwitchingKind::Sigmoid,
        ] {
            let f = Switching { kind, k: 3.0 };
            let mut last = -1.0;
            for i in -100..=100 {
                let s = f64::from(i) * 0.05;
                let v = f.eval(s);
                assert!((-1.0..=1.0).contains(&v));
                assert!(v >= last, "{kind:?} not monotone at {s}");
                assert!((v + f.eval(-s)).abs() < 1e-12, "{kind:?} not odd at {s}");
                last = v;
            }
            assert_eq!(f.eval(0.0), 0.0);
        }
        // The k-sigmoid is tanh at half the slope.
        let sig = Switching {
            kind: SwitchingKind::Sigmoid,
            k: 2.0,
        };
        let th = Switching {
            kind: SwitchingKind::Tanh,
            k: 1.0,
        };
        assert!((sig.eval(0.7) - th.eval(0.7)).abs() < 1e-12);
    }
}
