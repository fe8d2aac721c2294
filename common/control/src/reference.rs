//! References to track, with the derivatives the control law needs (ρ = 2).

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

/// `yr`, `yr'`, `yr''` at one instant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefSample {
    pub r: f64,
    pub rd: f64,
    pub rdd: f64,
}

/// A reference trajectory for the motor angle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Reference {
    /// `offset + amplitude cos(omega t)`; the paper's is `1 + cos(2t)`.
    Cosine {
        offset: f64,
        amplitude: f64,
        omega: f64,
    },
    /// `initial` before `at` seconds, `final` from then on; derivatives 0
    /// (the jump itself has no finite derivative: the law sees a plain step).
    Step {
        initial: f64,
        #[serde(rename = "final")]
        final_value: f64,
        at: f64,
    },
    /// `offset + amplitude sin(2π ∫ f)`, f sweeping linearly from `f0` to
    /// `f1` Hz over `sweep` seconds, then holding `f1`.
    Chirp {
        offset: f64,
        amplitude: f64,
        f0: f64,
        f1: f64,
        sweep: f64,
    },
}

impl Default for Reference {
    fn default() -> Self {
        Self::Cosine {
            offset: 1.0,
            amplitude: 1.0,
            omega: 2.0,
        }
    }
}

impl Reference {
    /// A step with the defaults of `--reference step`: 0 → 1 rad at 0.5 s.
    pub fn default_step() -> Self {
        Self::Step {
            initial: 0.0,
            final_value: 1.0,
            at: 0.5,
        }
    }

    /// A chirp with the defaults of `--reference chirp`: 1 ± 0.5 rad, 0.1 → 2 Hz over 10 s.
    pub fn default_chirp() -> Self {
        Self::Chirp {
            offset: 1.0,
            amplitude: 0.5,
            f0: 0.1,
            f1: 2.0,
            sweep: 10.0,
        }
    }

    #[inline(always)]
    pub fn sample(&self, t: f64) -> RefSample {
        match *self {
            Self::Cosine {
                offset,
                amplitude,
                omega,
            } => {
                let (s, c) = (omega * t).sin_cos();
                RefSample {
                    r: offset + amplitude * c,
                    rd: -amplitude * omega * s,
                    rdd: -amplitude * omega * omega * c,
                }
            }
            Self::Step {
                initial,
                final_value,
                at,
            } => RefSample {
                r: if t < at { initial } else { final_value },
                rd: 0.0,
                rdd: 0.0,
            },
            Self::Chirp {
                offset,
                amplitude,
                f0,
                f1,
                sweep,
            } => {
                let rate = (f1 - f0) / sweep;
                let (phase, freq, dfreq) = if t < sweep {
                    (
                        TAU * (f0 * t + 0.5 * rate * t * t),
                        TAU * (f0 + rate * t),
                        TAU * rate,
                    )
                } else {
                    let at_end = TAU * (f0 * sweep + 0.5 * rate * sweep * sweep);
                    (at_end + TAU * f1 * (t - sweep), TAU * f1, 0.0)
                };
                let (s, c) = phase.sin_cos();
                RefSample {
                    r: offset + amplitude * s,
                    rd: amplitude * c * freq,
                    rdd: amplitude * (c * dfreq - s * freq * freq),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(r: &Reference, times: &[f64]) {
        let h = 1e-5;
        for &t in times {
            let (a, m, b) = (r.sample(t - h), r.sample(t), r.sample(t + h));
            let rd = (b.r - a.r) / (2.0 * h);
            let rdd = (b.rd - a.rd) / (2.0 * h);
            assert!(
                (rd - m.rd).abs() < 1e-5 * (1.0 + m.rd.abs()),
                "{r:?} rd at {t}"
            );
            assert!(
                (rdd - m.rdd).abs() < 1e-4 * (1.0 + m.rdd.abs()),
                "{r:?} rdd at {t}"
            );
        }
    }

    #[test]
    fn paper_reference_and_derivatives() {
        let r = Reference::default();
        let s = r.sample(0.0);
        assert_eq!((s.r, s.rd, s.rdd), (2.0, 0.0, -4.0));
        check_derivatives(&r, &[0.3, 1.0, 2.7, 9.9]);
    }

    #[test]
    fn chirp_derivatives_hold_across_the_end_of_the_sweep() {
        let r = Reference::default_chirp();
        check_derivatives(&r, &[0.0 + 1e-3, 2.0, 5.0, 9.99, 10.01, 12.0]);
        // phase is continuous at the end of the sweep
        let (a, b) = (r.sample(10.0 - 1e-9), r.sample(10.0 + 1e-9));
        assert!((a.r - b.r).abs() < 1e-6);
    }

    #[test]
    fn step_switches_at_its_time() {
        let r = Reference::default_step();
        assert_eq!(r.sample(0.49).r, 0.0);
        assert_eq!(r.sample(0.5).r, 1.0);
        assert_eq!(r.sample(3.0).rd, 0.0);
    }
}
