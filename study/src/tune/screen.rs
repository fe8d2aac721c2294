//! Where Nelder-Mead starts. A local method from the paper's gains stops
//! in the basin it starts in: from Fig. 1 on the ±50 % box it converged
//! in 109 iterations to gains a little off the paper's, tracking fewer
//! held-out plants than they (70 against 83 of 400), while gains 8 log
//! units away in λo track 2.5× more, and an observer whose triple pole is
//! 200× the paper's (β, 5.3 log units away) tracks all 400. So the search
//! first screens random points (`--screen` of them), each scored by the
//! very cost of the search, early rejection included, and starts from the
//! best of them and the start. By default they are drawn log-uniformly
//! over the whole bounds ([`Reach::Bounds`]): between the paper's observer
//! and a fast one lies a band of poles near the joint's resonance where
//! the loop saturates, which no walk from the paper's gains crosses.
//! Seeded: the same seed, the same points.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::gains::Bounded;

/// Where the screened points are drawn, in the logarithms of the gains.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reach {
    /// Uniformly over each gain's bounds.
    Bounds,
    /// Uniformly within this many log units of the start on each gain,
    /// clamped into the bounds.
    Around(f64),
}

impl std::str::FromStr for Reach {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "bounds" {
            return Ok(Reach::Bounds);
        }
        match s.parse::<f64>() {
            Ok(r) if r.is_finite() && r >= 0.0 => Ok(Reach::Around(r)),
            _ => Err(format!(
                "'{s}' is neither 'bounds' nor a finite number of log units ≥ 0"
            )),
        }
    }
}

impl std::fmt::Display for Reach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reach::Bounds => write!(f, "over the bounds"),
            Reach::Around(r) => write!(f, "within {r} log units of the start"),
        }
    }
}

/// The start, then `n` points drawn within `reach`.
pub fn candidates(gains: &[Bounded], x0: &[f64], n: u64, reach: Reach, seed: u64) -> Vec<Vec<f64>> {
    let mut out = vec![x0.to_vec()];
    // Not the Monte Carlo's stream of the same seed.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5c4e_e9ed_7a11_d00d);
    for _ in 0..n {
        let x = gains
            .iter()
            .zip(x0)
            .map(|(g, &x)| {
                let (lo, hi) = (g.lo.ln(), g.hi.ln());
                match reach {
                    Reach::Bounds => rng.random_range(lo..=hi),
                    Reach::Around(r) if r > 0.0 => (x + rng.random_range(-r..=r)).clamp(lo, hi),
                    Reach::Around(_) => x,
                }
            })
            .collect();
        out.push(x);
    }
    out
}

/// The index of the lowest cost, the first of equals (the start wins ties).
pub fn best(costs: &[f64]) -> usize {
    costs
        .iter()
        .enumerate()
        .fold(0, |b, (i, c)| if *c < costs[b] { i } else { b })
}

#[cfg(test)]
mod tests {
    use flexjoint_control::config::Config;

    use super::super::gains;
    use super::*;

    #[test]
    fn the_candidates_start_with_the_start_stay_in_bounds_and_follow_the_seed() {
        let g = [
            gains::parse("phi=1..100", &Config::default()).unwrap(),
            gains::parse("ko", &Config::default()).unwrap(),
        ];
        let x0 = [10f64.ln(), 0.5f64.ln()];
        let c = candidates(&g, &x0, 50, Reach::Around(3.0), 7);
        assert_eq!(c.len(), 51);
        assert_eq!(c[0], x0);
        for x in &c {
            assert!((1f64.ln()..=100f64.ln()).contains(&x[0]), "{x:?}");
            assert!((x[1] - x0[1]).abs() <= 3.0 + 1e-12);
        }
        assert!(c.iter().any(|x| x[0] == 100f64.ln()), "clamped at a bound");
        assert_eq!(candidates(&g, &x0, 50, Reach::Around(3.0), 7), c);
        assert_ne!(candidates(&g, &x0, 50, Reach::Around(3.0), 8), c);
        assert_eq!(best(&[3.0, 1.0, 1.0, 2.0]), 1);
        assert_eq!(best(&[1.0, 1.0]), 0);
    }

    #[test]
    fn over_the_bounds_the_candidates_reach_past_any_radius_and_stay_inside() {
        let g = [gains::parse("b-root=0.1..1000", &Config::default()).unwrap()];
        let x0 = [0.0]; // β = 1, the paper's b
        let c = candidates(&g, &x0, 200, Reach::Bounds, 3);
        let (lo, hi) = (0.1f64.ln(), 1000f64.ln());
        assert!(c.iter().all(|x| (lo..=hi).contains(&x[0])));
        // A quarter of the log range lies above β = 100, 4.6 log units out.
        let far = c.iter().filter(|x| x[0] > 100f64.ln()).count();
        assert!((20..=80).contains(&far), "{far} of 200 beyond β = 100");
        for (s, want) in [("bounds", Reach::Bounds), ("2", Reach::Around(2.0))] {
            assert_eq!(s.parse::<Reach>().unwrap(), want);
        }
        for bad in ["-1", "inf", "wide"] {
            assert!(bad.parse::<Reach>().unwrap_err().contains(bad));
        }
    }
}
