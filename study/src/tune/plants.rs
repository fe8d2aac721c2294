//! The plants a tuner trains on and is judged on. Divergence lives at
//! the edges of the box of plausible plants (a soft joint with a heavy
//! motor, a stiff joint on a light link), where a Monte Carlo of a few
//! dozen plants rarely lands; so the training set is the box's corners
//! and the midpoints of its edges, then the nominal plant and a Monte
//! Carlo. The held-out set is a Monte Carlo of another seed, so a gain set
//! is judged on plants it was never tuned on.

use flexjoint_control::robust::{Axis, Point};

use crate::space::{self, Dist, Spread};
use crate::StudyError;

/// Which points of the box `[1 − s, 1 + s]^d` join the training set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum BoxPoints {
    /// Monte Carlo only.
    None,
    /// The 2^d corners.
    Corners,
    /// The corners and the d · 2^(d−1) midpoints of the edges.
    CornersEdges,
}

/// More axes than this make a box of more than 11 264 runs an iterate.
pub const MOST_BOX_AXES: usize = 10;

/// The training set in the order it is evaluated: the box first (an
/// iterate that diverges there is rejected before the rest is run), then
/// the nominal plant and `mc` Monte Carlo points of `seed`.
pub fn training(
    axes: &[Spread],
    which: BoxPoints,
    mc: u64,
    dist: Dist,
    seed: u64,
    base_rate: f64,
) -> Result<Vec<Point>, StudyError> {
    let mut set = box_points(axes, which, base_rate)?;
    set.push(Point::new(Vec::new()));
    set.extend(monte_carlo(axes, mc, dist, seed, base_rate));
    Ok(set)
}

/// `n` Monte Carlo points of `seed`.
pub fn monte_carlo(axes: &[Spread], n: u64, dist: Dist, seed: u64, base_rate: f64) -> Vec<Point> {
    (0..n)
        .map(|i| space::monte_carlo_point(axes, dist, seed, i, base_rate))
        .collect()
}

/// The box's corners (axis `k` low when bit `k` of the index is clear),
/// then for each axis the midpoints of the edges along it (that axis at
/// its nominal value, the others at a corner).
pub fn box_points(
    axes: &[Spread],
    which: BoxPoints,
    base_rate: f64,
) -> Result<Vec<Point>, StudyError> {
    if which == BoxPoints::None {
        return Ok(Vec::new());
    }
    let d = axes.len();
    if d > MOST_BOX_AXES {
        return Err(StudyError::input(
            "--box with --vary",
            format!("{d} axes make a box of 2^{d} corners; vary at most {MOST_BOX_AXES}, or give --box none"),
        ));
    }
    let value = |s: &Spread, level: f64| {
        let f = 1.0 + level * s.spread;
        if s.axis == Axis::Rate {
            f * base_rate
        } else {
            f
        }
    };
    let corner = |bits: u64, skip: Option<usize>| {
        let mut rest = bits;
        let values = axes
            .iter()
            .enumerate()
            .map(|(k, s)| {
                if Some(k) == skip {
                    return (s.axis, value(s, 0.0));
                }
                let level = if rest & 1 == 1 { 1.0 } else { -1.0 };
                rest >>= 1;
                (s.axis, value(s, level))
            })
            .collect();
        Point::new(values)
    };
    let mut points: Vec<Point> = (0..1u64 << d).map(|b| corner(b, None)).collect();
    if which == BoxPoints::CornersEdges && d > 0 {
        for k in 0..d {
            points.extend((0..1u64 << (d - 1)).map(|b| corner(b, Some(k))));
        }
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axes(n: usize) -> Vec<Spread> {
        Axis::VARIED_BY_DEFAULT[..n]
            .iter()
            .map(|&axis| Spread { axis, spread: 0.5 })
            .collect()
    }

    #[test]
    fn the_box_has_every_corner_and_every_edge_midpoint_once() {
        let a = axes(3);
        let pts = box_points(&a, BoxPoints::CornersEdges, 1000.0).unwrap();
        assert_eq!(pts.len(), 8 + 3 * 4);
        let as_levels: Vec<Vec<i32>> = pts
            .iter()
            .map(|p| {
                p.0.iter()
                    .map(|(_, v)| ((v - 1.0) / 0.5).round() as i32)
                    .collect()
            })
            .collect();
        for (i, p) in as_levels.iter().enumerate() {
            assert!(!as_levels[..i].contains(p), "{p:?} twice");
        }
        let corners = &as_levels[..8];
        assert!(corners.iter().all(|p| p.iter().all(|l| l.abs() == 1)));
        assert!(corners.contains(&vec![-1, -1, -1]) && corners.contains(&vec![1, 1, 1]));
        // An edge midpoint: one axis nominal, the others at ±spread.
        for p in &as_levels[8..] {
            assert_eq!(p.iter().filter(|l| **l == 0).count(), 1, "{p:?}");
        }
        // Every point is a plant.
        let base = flexjoint_control::config::Config::default();
        assert!(pts.iter().all(|p| p.apply(&base).is_ok()));
        assert_eq!(box_points(&a, BoxPoints::Corners, 1000.0).unwrap().len(), 8);
        assert!(box_points(&a, BoxPoints::None, 1000.0).unwrap().is_empty());
    }

    #[test]
    fn the_training_set_puts_the_box_first_and_a_box_too_big_is_refused() {
        let a = axes(6);
        let set = training(&a, BoxPoints::CornersEdges, 5, Dist::Uniform, 1, 1000.0).unwrap();
        assert_eq!(set.len(), 64 + 192 + 1 + 5);
        let nominal_axes = |p: &Point| p.0.iter().filter(|(_, v)| *v == 1.0).count();
        assert_eq!(nominal_axes(&set[0]), 0, "a corner first");
        assert_eq!(nominal_axes(&set[255]), 1, "the last edge midpoint");
        assert!(set[256].0.is_empty(), "the nominal plant follows the box");
        assert_eq!(
            set[257],
            space::monte_carlo_point(&a, Dist::Uniform, 1, 0, 1000.0)
        );
        let many: Vec<Spread> = (0..11)
            .map(|_| Spread {
                axis: Axis::Mass,
                spread: 0.1,
            })
            .collect();
        let e = box_points(&many, BoxPoints::Corners, 1000.0).unwrap_err();
        assert!(e.to_string().contains("11 axes"), "{e}");
    }
}
