//! How the loop answered each fault of its scenario: the run with the
//! faults against the same scenario without them, window by window. Next
//! to the simulation because it scores trajectories ([`Row`]); the faults
//! themselves ([`crate::fault`]) know nothing of a trajectory.

use serde::{Deserialize, Serialize};

use super::{Row, Simulation};
use crate::compare::nan_max;
use crate::config::{Config, ConfigError};
use crate::fault::FaultSpec;

/// How the run `rows` of `cfg` (with its faults) differs from the same
/// scenario without them, one [`FaultResponse`] per fault (none without
/// faults). The offline simulation and the loop processes' joined
/// trajectory are scored alike.
pub fn fault_responses(cfg: &Config, rows: &[Row]) -> Result<Vec<FaultResponse>, ConfigError> {
    if cfg.faults.is_empty() {
        return Ok(Vec::new());
    }
    let mut nominal = cfg.clone();
    nominal.faults.clear();
    let without = Simulation::new(&nominal)?.run();
    Ok(responses(
        rows,
        &without.rows,
        &cfg.faults,
        RESPONSE_WINDOW_S,
    ))
}

/// Length of the window after a fault that [`responses`] looks at (s).
pub const RESPONSE_WINDOW_S: f64 = 1.0;

/// One figure with the fault and without it, over the same window (the
/// reference moves, so the run without the fault is the only fair baseline).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Versus<T> {
    pub with_fault: T,
    pub without: T,
}

/// How the loop reacted to one fault, over `[at, at + window)` and over
/// `[at + window, end)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultResponse {
    pub fault: String,
    pub at: f64,
    pub window: f64,
    pub first: WindowResponse,
    pub rest: WindowResponse,
}

/// The figures of one window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WindowResponse {
    pub from: f64,
    pub to: f64,
    /// RMS of y − yr (rad).
    pub tracking_rms: Versus<f64>,
    /// Max |z1 − ẑ1|: the motor-angle estimate's error (rad).
    pub motor_angle_error_max: Versus<f64>,
    /// Largest θ_i (observer switching gains).
    pub theta_max: Versus<[f64; 4]>,
    /// Largest η (controller switching gain).
    pub eta_max: Versus<f64>,
    /// Whether every value with the fault stayed finite.
    pub finite: bool,
}

fn window(rows: &[Row], from: f64, to: f64) -> impl Iterator<Item = &Row> {
    rows.iter().filter(move |r| r.t >= from && r.t < to)
}

/// RMS of y − yr, max |z1 − ẑ1|, max θ and max η over the window: each
/// maximum NaN when one of its rows is ([`nan_max`]), θ and η NaN for an
/// empty window.
fn figures(rows: &[Row], from: f64, to: f64) -> (f64, f64, [f64; 4], f64) {
    let (mut sq, mut n, mut e1) = (0.0, 0usize, 0.0f64);
    let (mut eta, mut theta) = (f64::NEG_INFINITY, [f64::NEG_INFINITY; 4]);
    for r in window(rows, from, to) {
        sq += (r.y - r.yr).powi(2);
        n += 1;
        e1 = nan_max(e1, r.z_err[0].abs());
        eta = nan_max(eta, r.eta);
        theta = std::array::from_fn(|i| nan_max(theta[i], r.theta[i]));
    }
    let none_if_empty = |v: f64| if n == 0 { f64::NAN } else { v };
    (
        (sq / n.max(1) as f64).sqrt(),
        e1,
        theta.map(none_if_empty),
        none_if_empty(eta),
    )
}

/// The response to each of `faults` in the trajectory `with`, against the
/// same windows of `without` (the run without any fault).
pub fn responses(
    with: &[Row],
    without: &[Row],
    faults: &[FaultSpec],
    window_s: f64,
) -> Vec<FaultResponse> {
    let end = with.last().map_or(0.0, |r| r.t) + 1e-9;
    let compare = |from: f64, to: f64| {
        let (a, b) = (figures(with, from, to), figures(without, from, to));
        WindowResponse {
            from,
            to: to.min(end),
            tracking_rms: Versus {
                with_fault: a.0,
                without: b.0,
            },
            motor_angle_error_max: Versus {
                with_fault: a.1,
                without: b.1,
            },
            theta_max: Versus {
                with_fault: a.2,
                without: b.2,
            },
            eta_max: Versus {
                with_fault: a.3,
                without: b.3,
            },
            finite: window(with, from, to).all(|r| {
                r.y.is_finite() && r.u.is_finite() && r.z_hat.iter().all(|v| v.is_finite())
            }),
        }
    };
    faults
        .iter()
        .map(|f| FaultResponse {
            fault: f.to_string(),
            at: f.at,
            window: window_s,
            first: compare(f.at, f.at + window_s),
            rest: compare(f.at + window_s, end),
        })
        .collect()
}
