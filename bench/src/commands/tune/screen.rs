//! Where Nelder-Mead starts. A local method from the paper's gains stops
//! in the basin it starts in: from Fig. 1 on the ±50 % box it converged
//! in 109 iterations to gains a little off the paper's, tracking fewer
//! held-out plants than they (70 against 83 of 400), while gains 8 log
//! units away in λo track 2.5× more. So the search first screens random
//! points of the log box around the start (`--screen` of them within
//! `--screen-radius` log units on each gain, clamped into the bounds), each
//! scored by the very cost of the search, early rejection included, and
//! starts from the best of them and the start. Seeded: the same seed, the
//! same points.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::gains::Bounded;

/// The start, then `n` points drawn uniformly within `radius` of it on
/// each coordinate, clamped into the bounds' logarithms.
pub fn candidates(gains: &[Bounded], x0: &[f64], n: u64, radius: f64, seed: u64) -> Vec<Vec<f64>> {
    let mut out = vec![x0.to_vec()];
    // Not the Monte Carlo's stream of the same seed.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5c4e_e9ed_7a11_d00d);
    for _ in 0..n {
        let x = gains
            .iter()
            .zip(x0)
            .map(|(g, &x)| {
                let d = if radius > 0.0 {
                    rng.random_range(-radius..=radius)
                } else {
                    0.0
                };
                (x + d).clamp(g.lo.ln(), g.hi.ln())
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
    use super::super::gains;
    use super::*;

    #[test]
    fn the_candidates_start_with_the_start_stay_in_bounds_and_follow_the_seed() {
        let g = [
            gains::parse("phi=1..100").unwrap(),
            gains::parse("ko").unwrap(),
        ];
        let x0 = [10f64.ln(), 0.5f64.ln()];
        let c = candidates(&g, &x0, 50, 3.0, 7);
        assert_eq!(c.len(), 51);
        assert_eq!(c[0], x0);
        for x in &c {
            assert!((1f64.ln()..=100f64.ln()).contains(&x[0]), "{x:?}");
            assert!((x[1] - x0[1]).abs() <= 3.0 + 1e-12);
        }
        assert!(c.iter().any(|x| x[0] == 100f64.ln()), "clamped at a bound");
        assert_eq!(candidates(&g, &x0, 50, 3.0, 7), c);
        assert_ne!(candidates(&g, &x0, 50, 3.0, 8), c);
        assert_eq!(best(&[3.0, 1.0, 1.0, 2.0]), 1);
        assert_eq!(best(&[1.0, 1.0]), 0);
    }
}
