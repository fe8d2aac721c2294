//! The plants a study runs: a Monte Carlo sample of the physical constants,
//! or a grid of one or two axes, each point with the loop's fixed
//! imperfections added. Every point comes from (seed, index) alone, so a
//! study is the same whatever the number of threads.

use flexjoint_control::config::Config;
use flexjoint_control::robust::{Axis, Point};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::StudyError;

/// How a Monte Carlo factor is drawn within ±spread.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Dist {
    /// Uniform on [1 − spread, 1 + spread].
    Uniform,
    /// Normal with σ = spread / 2, truncated to ±spread (redrawn outside).
    Normal,
}

/// One axis of a Monte Carlo: factors around 1 (the rate's too).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Spread {
    pub axis: Axis,
    pub spread: f64,
}

impl Spread {
    /// `AXIS` or `AXIS=SPREAD` (bench's `--vary`); a bare axis takes
    /// `default`. Refused as `--vary '<s>': <why>`.
    pub fn parse(s: &str, default: f64) -> Result<Spread, StudyError> {
        let refused = |why: String| StudyError::input(format!("--vary '{s}'"), why);
        let (name, spread) = match s.split_once('=') {
            Some((n, v)) => (
                n,
                v.trim()
                    .parse::<f64>()
                    .map_err(|_| refused(format!("'{v}' is not a number")))?,
            ),
            None => (s, default),
        };
        let axis: Axis = name.parse().map_err(refused)?;
        if !(axis.is_factor() || axis == Axis::Rate) {
            return Err(refused(format!(
                "{name} is a loop setting, not a factor: give it as a fixed flag (--delay, --miss-rate, --encoder, --noise) or a --grid axis"
            )));
        }
        if !(spread.is_finite() && (0.0..1.0).contains(&spread)) {
            return Err(refused(format!(
                "spread {spread} must be in [0, 1) (a factor stays > 0)"
            )));
        }
        Ok(Spread { axis, spread })
    }
}

/// One axis of a grid: `n` values evenly from `lo` to `hi`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridAxis {
    pub axis: Axis,
    pub lo: f64,
    pub hi: f64,
    pub n: usize,
}

impl GridAxis {
    pub fn value(&self, i: usize) -> f64 {
        if self.n == 1 {
            self.lo
        } else {
            self.lo + (self.hi - self.lo) * i as f64 / (self.n - 1) as f64
        }
    }
}

/// `AXIS=LO..HI:N` (bench's `--grid`).
impl std::str::FromStr for GridAxis {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let usage = || format!("--grid '{s}': expected AXIS=LO..HI:N, e.g. stiffness=0.5..1.5:21");
        let (name, range) = s.split_once('=').ok_or_else(usage)?;
        let axis: Axis = name.parse()?;
        let (range, n) = range.rsplit_once(':').ok_or_else(usage)?;
        let (lo, hi) = range.split_once("..").ok_or_else(usage)?;
        let num = |t: &str| {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--grid '{s}': '{t}' is not a finite number"))
        };
        let n: usize = n
            .trim()
            .parse()
            .ok()
            .filter(|n| (1..=1000).contains(n))
            .ok_or_else(|| format!("--grid '{s}': N '{n}' must be a count in [1, 1000]"))?;
        let (lo, hi) = (num(lo)?, num(hi)?);
        if lo > hi {
            return Err(format!("--grid '{s}': LO {lo} is above HI {hi}"));
        }
        Ok(GridAxis { axis, lo, hi, n })
    }
}

/// What the points of a sweep are made of.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Space {
    MonteCarlo {
        axes: Vec<Spread>,
        dist: Dist,
        samples: u64,
        seed: u64,
    },
    Grid {
        axes: Vec<GridAxis>,
    },
}

impl Space {
    /// The most points of a Monte Carlo.
    pub const MOST_SAMPLES: u64 = 10_000_000;

    /// A Monte Carlo of `samples` points (1 to [`Space::MOST_SAMPLES`]).
    pub fn monte_carlo(
        axes: Vec<Spread>,
        dist: Dist,
        samples: u64,
        seed: u64,
    ) -> Result<Space, StudyError> {
        if !(1..=Self::MOST_SAMPLES).contains(&samples) {
            return Err(StudyError::option(
                "--samples",
                samples,
                "must be in [1, 10000000]",
            ));
        }
        Ok(Space::MonteCarlo {
            axes,
            dist,
            samples,
            seed,
        })
    }

    /// A grid of one or two distinct axes.
    pub fn grid(axes: Vec<GridAxis>) -> Result<Space, StudyError> {
        if axes.is_empty() || axes.len() > 2 {
            return Err(StudyError::input(
                "--grid",
                format!("{} axes given; a grid has one or two", axes.len()),
            ));
        }
        if let [g1, g2] = axes.as_slice() {
            if g1.axis == g2.axis {
                return Err(StudyError::input(
                    "--grid",
                    format!("{} given twice", g1.axis.name()),
                ));
            }
        }
        Ok(Space::Grid { axes })
    }

    /// Points in the space.
    pub fn len(&self) -> u64 {
        match self {
            Space::MonteCarlo { samples, .. } => *samples,
            Space::Grid { axes } => axes.iter().map(|g| g.n as u64).product(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axes a run's point sets, in column order.
    pub fn axes(&self) -> Vec<Axis> {
        match self {
            Space::MonteCarlo { axes, .. } => axes.iter().map(|s| s.axis).collect(),
            Space::Grid { axes } => axes.iter().map(|g| g.axis).collect(),
        }
    }

    /// Point `index`, with the loop settings `fixed` appended; `base`'s
    /// rate makes a Monte Carlo's rate factor a rate.
    pub fn point(&self, fixed: &[(Axis, f64)], base: &Config, index: u64) -> Point {
        let mut p = match self {
            Space::MonteCarlo {
                axes, dist, seed, ..
            } => monte_carlo_point(axes, *dist, *seed, index, base.sim.rate),
            Space::Grid { axes } => {
                // Mixed radix, the first axis slowest.
                let mut rest = index;
                let mut values = vec![(Axis::Mass, 0.0); axes.len()];
                for (k, g) in axes.iter().enumerate().rev() {
                    values[k] = (g.axis, g.value((rest % g.n as u64) as usize));
                    rest /= g.n as u64;
                }
                Point::new(values)
            }
        };
        p.0.extend_from_slice(fixed);
        p
    }
}

/// The generator of point `index` of a study seeded `seed`: its own
/// ChaCha stream, independent of the order points are made or run in.
fn rng_of(seed: u64, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    rng
}

/// Point `index` of a Monte Carlo: one factor per axis; `base_rate` makes
/// the rate's factor a rate.
pub fn monte_carlo_point(
    axes: &[Spread],
    dist: Dist,
    seed: u64,
    index: u64,
    base_rate: f64,
) -> Point {
    let mut rng = rng_of(seed, index);
    let values = axes
        .iter()
        .map(|s| {
            let f = draw(&mut rng, dist, s.spread);
            let v = if s.axis == Axis::Rate {
                f * base_rate
            } else {
                f
            };
            (s.axis, v)
        })
        .collect();
    Point::new(values)
}

fn draw(rng: &mut ChaCha8Rng, dist: Dist, spread: f64) -> f64 {
    if spread == 0.0 {
        return 1.0;
    }
    match dist {
        Dist::Uniform => 1.0 + rng.random_range(-spread..=spread),
        Dist::Normal => {
            let n = Normal::new(0.0, spread / 2.0).expect("σ > 0 and finite");
            loop {
                let d: f64 = n.sample(rng);
                if d.abs() <= spread {
                    return 1.0 + d;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_depends_on_its_seed_and_index_only() {
        let axes = [
            Spread {
                axis: Axis::Mass,
                spread: 0.2,
            },
            Spread {
                axis: Axis::Stiffness,
                spread: 0.3,
            },
        ];
        let a = monte_carlo_point(&axes, Dist::Uniform, 7, 41, 1000.0);
        // Made after others, or alone: the same.
        let _ = monte_carlo_point(&axes, Dist::Uniform, 7, 40, 1000.0);
        assert_eq!(a, monte_carlo_point(&axes, Dist::Uniform, 7, 41, 1000.0));
        assert_ne!(a, monte_carlo_point(&axes, Dist::Uniform, 8, 41, 1000.0));
        assert_ne!(a, monte_carlo_point(&axes, Dist::Uniform, 7, 42, 1000.0));
        for i in 0..2000 {
            for dist in [Dist::Uniform, Dist::Normal] {
                let p = monte_carlo_point(&axes, dist, 1, i, 1000.0);
                assert!((0.8..=1.2).contains(&p.get(Axis::Mass).unwrap()), "{p:?}");
                assert!(
                    (0.7..=1.3).contains(&p.get(Axis::Stiffness).unwrap()),
                    "{p:?}"
                );
            }
        }
    }

    #[test]
    fn bad_axes_are_refused_by_name() {
        for (bad, says) in [
            ("stifness=0..1:3", "unknown axis 'stifness'"),
            ("mass=1..0.5:3", "LO 1 is above HI 0.5"),
            ("mass=0.5..1:0", "must be a count"),
            ("mass=0.5-1:3", "expected AXIS=LO..HI:N"),
        ] {
            let e = bad.parse::<GridAxis>().unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
        let e = Spread::parse("delay", 0.2).unwrap_err().to_string();
        assert!(
            e.starts_with("--vary 'delay': delay is a loop setting"),
            "{e}"
        );
        let e = Spread::parse("mass=1.5", 0.2).unwrap_err().to_string();
        assert!(e.contains("[0, 1)"), "{e}");
        let e = Spread::parse("stifness", 0.2).unwrap_err().to_string();
        assert!(
            e.starts_with("--vary 'stifness': unknown axis 'stifness'"),
            "{e}"
        );
        assert_eq!(Spread::parse("mass", 0.2).unwrap().spread, 0.2);
    }

    #[test]
    fn a_grid_has_every_pair_first_axis_slowest_with_the_fixed_settings_after() {
        let space = Space::grid(vec![
            "stiffness=0.5..1.5:3".parse().unwrap(),
            "miss-rate=0..0.1:2".parse().unwrap(),
        ])
        .unwrap();
        assert_eq!(space.len(), 6);
        let base = Config::default();
        let fixed = [(Axis::Delay, 1.0)];
        let p = |i| space.point(&fixed, &base, i).0;
        assert_eq!(
            p(1),
            [
                (Axis::Stiffness, 0.5),
                (Axis::MissRate, 0.1),
                (Axis::Delay, 1.0)
            ]
        );
        assert_eq!(p(2)[..2], [(Axis::Stiffness, 1.0), (Axis::MissRate, 0.0)]);
        assert_eq!(p(5)[..2], [(Axis::Stiffness, 1.5), (Axis::MissRate, 0.1)]);
    }

    #[test]
    fn a_grid_of_one_axis_twice_or_of_three_and_a_sample_count_out_of_range_are_refused() {
        let g: GridAxis = "mass=1..2:2".parse().unwrap();
        let e = Space::grid(vec![g, g]).unwrap_err().to_string();
        assert_eq!(e, "--grid: mass given twice");
        let e = Space::grid(vec![g; 3]).unwrap_err().to_string();
        assert_eq!(e, "--grid: 3 axes given; a grid has one or two");
        let e = Space::monte_carlo(Vec::new(), Dist::Uniform, 0, 1).unwrap_err();
        assert_eq!(e.to_string(), "--samples 0: must be in [1, 10000000]");
    }
}
