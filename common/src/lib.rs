//! Control core of the flexible-joint robot loop.
//!
//! Everything the plant process, the controller process and the offline
//! simulation share: the plant of the paper's eq. (52) ([`model`]), the
//! observer coordinates ([`transform`]), the adaptive-gain smooth sliding
//! observer ([`observer`]) and controller ([`controller`]) with their
//! switching functions ([`switching`]) and λ-modification laws ([`adapt`]),
//! the references ([`reference`]), the gain design and the paper's bounds
//! ([`design`]), the per-period [`step`](step::ObserverController::step)
//! that both the offline simulation and the real-time controller call, the
//! offline closed loop ([`sim`]) and the TOML configuration ([`config`]).
//!
//! The control code knows nothing of IPC. See `../shared/design/model.md`
//! for the reading of the paper's equations implemented here.
//!
//! ```
//! use common::config::Config;
//! use common::sim::Simulation;
//!
//! let mut cfg = Config::default();
//! cfg.sim.duration = 1.0;
//! let run = Simulation::new(&cfg).unwrap().run();
//! assert_eq!(run.rows.len(), 1000);
//! assert!(run.rows.iter().all(|r| r.y.is_finite()));
//! ```

pub mod adapt;
pub mod alloc_count;
pub mod channel;
pub mod cli;
pub mod config;
pub mod controller;
pub mod design;
pub mod fault;
pub mod guard;
pub mod integrate;
pub mod model;
pub mod msg;
pub mod observer;
pub mod reference;
pub mod report;
pub mod rt;
pub mod sim;
pub mod stats;
pub mod step;
pub mod switching;
pub mod transform;
pub mod wait;
pub mod watchdog;

/// `eprintln!` that never panics: a loop process whose stderr is gone (its
/// launcher was killed, the pipe closed) must still write its results, not
/// die on "failed printing to stderr".
#[macro_export]
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($arg)*);
    }};
}

/// State vectors of the fourth-order plant and observer.
pub type Vec4 = nalgebra::Vector4<f64>;
